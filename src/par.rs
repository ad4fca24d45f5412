//! Parallel building blocks: per-bucket counters that threads bump at once (and their
//! exclusive scan) for the cell binning's counting sort, and writes of many threads to
//! distinct slots of one array (the sort's scatter, the solver's wall updates).
//!
//! The sorts built on them are stable, so their output does not depend on the thread
//! count: a thread's rank within a bucket is only a provisional slot, and each bucket's
//! slots are put back into increasing source order afterwards.

use rayon::prelude::*;
use std::marker::PhantomData;
use std::sync::atomic::{AtomicU32, Ordering};

/// Buckets handled by one task of the scan and of the fix-up pass.
pub const BUCKET_BLOCK: usize = 4096;

/// Points handled by one task of the counting passes.
pub const POINT_BLOCK: usize = 2048;

/// Per-bucket counters bumped concurrently. Kept between steps; `Clone` gives empty
/// counters (they are scratch).
#[derive(Debug, Default)]
pub struct Counters(Vec<AtomicU32>);

impl Clone for Counters {
    fn clone(&self) -> Self {
        Counters::default()
    }
}

impl Counters {
    /// `n` counters. They are zero between sorts ([`Counters::take_scan`] clears them), so
    /// only a change of length zeroes them here.
    pub fn fit(&mut self, n: usize) {
        if self.0.len() != n {
            self.0.clear();
            self.0.resize_with(n, AtomicU32::default);
        }
    }

    /// Count one more item in `bucket` and return how many it held before: the item's
    /// provisional rank in the bucket.
    #[inline]
    pub fn bump(&self, bucket: usize) -> u32 {
        self.0[bucket].fetch_add(1, Ordering::Relaxed)
    }

    /// [`Counters::bump`] without the atomic, for a single thread.
    #[inline]
    pub fn bump_mut(&mut self, bucket: usize) -> u32 {
        let c = self.0[bucket].get_mut();
        *c += 1;
        *c - 1
    }

    /// Number of buckets.
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// Whether there are no buckets.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// Exclusive scan of the counts into `start` (`len + 1` entries): bucket `b` owns
    /// `start[b]..start[b + 1]`. Leaves every counter at zero for the next sort, so the
    /// buckets are walked twice per sort, not three times.
    pub fn take_scan(&mut self, start: &mut Vec<u32>, block_sums: &mut Vec<u32>) {
        let n = self.0.len();
        start.resize(n + 1, 0);
        block_sums.clear();
        block_sums.par_extend(
            self.0
                .par_chunks(BUCKET_BLOCK)
                .map(|b| b.iter().map(|c| c.load(Ordering::Relaxed)).sum::<u32>()),
        );
        let mut acc = 0;
        for s in block_sums.iter_mut() {
            let n = *s;
            *s = acc;
            acc += n;
        }
        start[0] = 0;
        start[1..]
            .par_chunks_mut(BUCKET_BLOCK)
            .zip(self.0.par_chunks_mut(BUCKET_BLOCK))
            .zip(block_sums.par_iter())
            .for_each(|((out, cs), &base)| {
                let mut acc = base;
                for (o, c) in out.iter_mut().zip(cs) {
                    acc += std::mem::take(c.get_mut());
                    *o = acc;
                }
            });
    }
}

/// Writes from many threads into distinct slots of one slice.
pub struct DisjointSlots<'a, T> {
    ptr: *mut T,
    len: usize,
    _life: PhantomData<&'a mut [T]>,
}

// SAFETY: the type only hands out writes through `set`, whose contract makes every slot
// written by at most one thread, and its lifetime keeps the slice borrowed.
unsafe impl<T: Send> Send for DisjointSlots<'_, T> {}
unsafe impl<T: Send> Sync for DisjointSlots<'_, T> {}

impl<'a, T> DisjointSlots<'a, T> {
    /// Borrow `slots` for disjoint parallel writes.
    pub fn new(slots: &'a mut [T]) -> Self {
        DisjointSlots {
            ptr: slots.as_mut_ptr(),
            len: slots.len(),
            _life: PhantomData,
        }
    }

    /// Write `value` to slot `k` (bounds-checked).
    ///
    /// # Safety
    /// No other call may write or read slot `k` while the slots are borrowed.
    #[inline]
    pub unsafe fn set(&self, k: usize, value: T) {
        assert!(k < self.len, "slot {k} out of {}", self.len);
        // SAFETY: in bounds (checked) and, by the caller's contract, not shared.
        unsafe { self.ptr.add(k).write(value) }
    }

    /// The slots `range` as a slice.
    ///
    /// # Safety
    /// No other access may overlap `range` while the slice lives.
    #[inline]
    #[allow(clippy::mut_from_ref)] // the caller's contract makes the ranges disjoint
    pub unsafe fn range_mut(&self, range: std::ops::Range<usize>) -> &mut [T] {
        assert!(range.start <= range.end && range.end <= self.len);
        // SAFETY: in bounds (checked) and, by the caller's contract, not shared.
        unsafe { std::slice::from_raw_parts_mut(self.ptr.add(range.start), range.len()) }
    }
}

/// The stable counting sort's scatter and fix-up: item `i` (of bucket `bucket[i]`, with the
/// provisional rank `rank[i]` from [`Counters::bump`]) goes to `out[start[bucket] + rank]`,
/// then every bucket's slots are sorted, so that `out` lists each bucket's items in
/// increasing order, the same for any thread count. `key` (scratch) receives the bucket of
/// each slot. `in_order` says the ranks were handed out in increasing item order (by one
/// thread), so no bucket needs the fix-up.
pub fn scatter_stable(
    bucket: &[u32],
    rank: &[u32],
    start: &[u32],
    out: &mut [u32],
    key: &mut Vec<u32>,
    in_order: bool,
) {
    assert_eq!(bucket.len(), rank.len());
    assert_eq!(out.len(), *start.last().unwrap_or(&0) as usize);
    key.resize(out.len(), 0);
    {
        let (slots, keys) = (
            DisjointSlots::new(&mut *out),
            DisjointSlots::new(&mut key[..]),
        );
        bucket
            .par_chunks(POINT_BLOCK)
            .zip(rank.par_chunks(POINT_BLOCK))
            .enumerate()
            .for_each(|(b, (bs, rs))| {
                for (k, (&c, &r)) in bs.iter().zip(rs).enumerate() {
                    let slot = (start[c as usize] + r) as usize;
                    debug_assert!(slot < start[c as usize + 1] as usize);
                    // SAFETY: the counters hand out each rank of a bucket once, so the slots
                    // `start[c] + rank` are distinct.
                    unsafe {
                        slots.set(slot, (b * POINT_BLOCK + k) as u32);
                        keys.set(slot, c);
                    }
                }
            });
    }
    if !in_order {
        sort_buckets(start, key, out);
    }
}

/// Sort the slots of every non-empty bucket (`out[start[b]..start[b + 1]]`, `key[slot]` the
/// bucket of a slot): the fix-up that makes a scatter by provisional ranks stable. Work is
/// in proportion to the slots, not the buckets (many cells are empty), in parallel over
/// blocks of slots; a bucket belongs to the block holding its first slot.
pub fn sort_buckets(start: &[u32], key: &[u32], out: &mut [u32]) {
    assert_eq!(key.len(), out.len());
    let slots = DisjointSlots::new(out);
    key.par_chunks(POINT_BLOCK)
        .enumerate()
        .for_each(|(blk, ks)| {
            let first = blk * POINT_BLOCK;
            for (k, &c) in ks.iter().enumerate() {
                let at = first + k;
                if at > 0 && key[at - 1] == c {
                    continue; // not the bucket's first slot
                }
                let range = start[c as usize] as usize..start[c as usize + 1] as usize;
                debug_assert_eq!(range.start, at);
                // SAFETY: buckets are disjoint ranges of slots, and each is touched only by
                // the block holding its first slot.
                let s = unsafe { slots.range_mut(range) };
                // Ranks follow the source order except where two threads met in a bucket.
                if !s.is_sorted() {
                    s.sort_unstable();
                }
            }
        });
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The parallel sort equals a serial stable sort by bucket, whatever the thread count.
    #[test]
    fn parallel_counting_sort_is_the_stable_sort() {
        let mut s = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        };
        for (n, buckets) in [(0, 1), (1, 3), (5000, 7), (20000, 9000), (50000, 5)] {
            // Mostly sorted input, as the cell ids of last step's order are, with strays.
            let bucket: Vec<u32> = (0..n)
                .map(|i| {
                    let b = (i * buckets / n.max(1)) as u64;
                    (if next() % 10 == 0 { next() } else { b } % buckets as u64) as u32
                })
                .collect();
            let mut want: Vec<u32> = (0..n as u32).collect();
            want.sort_by_key(|&i| bucket[i as usize]);
            for threads in [1, 2, 3] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                let got = pool.install(|| {
                    let mut counts = Counters::default();
                    let (mut start, mut sums, mut key) = (Vec::new(), Vec::new(), Vec::new());
                    let mut out = vec![0; n];
                    // Twice with the same counters: the scan must leave them at zero.
                    for _ in 0..2 {
                        counts.fit(buckets);
                        let rank: Vec<u32> = bucket
                            .par_iter()
                            .map(|&b| counts.bump(b as usize))
                            .collect();
                        counts.take_scan(&mut start, &mut sums);
                        scatter_stable(&bucket, &rank, &start, &mut out, &mut key, false);
                    }
                    for b in 0..buckets {
                        let count = bucket.iter().filter(|&&x| x as usize == b).count();
                        assert_eq!((start[b + 1] - start[b]) as usize, count);
                    }
                    out
                });
                assert_eq!(got, want, "n = {n}, {threads} threads");
            }
            // Ranks handed out against the item order, as racing threads may: the fix-up
            // must restore the stable order.
            let mut counts = Counters::default();
            counts.fit(buckets);
            let mut rank = vec![0; n];
            for i in (0..n).rev() {
                rank[i] = counts.bump(bucket[i] as usize);
            }
            let (mut start, mut sums, mut key) = (Vec::new(), Vec::new(), Vec::new());
            counts.take_scan(&mut start, &mut sums);
            let mut out = vec![0; n];
            scatter_stable(&bucket, &rank, &start, &mut out, &mut key, false);
            assert_eq!(out, want, "n = {n}, reversed ranks");
        }
    }
}
