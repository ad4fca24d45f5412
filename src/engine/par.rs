//! Parallel building blocks: per-bucket counters that threads bump at once (and their
//! exclusive scan) for the cell binning's counting sort, and writes of many threads to
//! distinct slots of one array (the sort's scatter, the solver's wall updates).
//!
//! The sorts built on them are stable, so their output does not depend on the thread
//! count: a thread's rank within a bucket is only a provisional slot, and each bucket's
//! slots are put back into increasing source order afterwards.
//!
//! And [`with_warm_workers`], which keeps a pool's workers from falling asleep between the
//! parallel loops of one solver step, and [`Slack`], the bounded growth of the buffers
//! that threads fill and keep from step to step.

use rayon::prelude::*;
use std::marker::PhantomData;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::time::{Duration, Instant};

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
    /// buckets are walked twice per sort, not three times. `serial` keeps it on the calling
    /// thread.
    pub fn take_scan(&mut self, start: &mut Vec<u32>, block_sums: &mut Vec<u32>, serial: bool) {
        let n = self.0.len();
        let split = min_len(serial);
        start.resize(n + 1, 0);
        block_sums.clear();
        block_sums.par_extend(
            self.0
                .par_chunks(BUCKET_BLOCK)
                .with_min_len(split)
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
            .with_min_len(split)
            .for_each(|((out, cs), &base)| {
                let mut acc = base;
                for (o, c) in out.iter_mut().zip(cs) {
                    acc += std::mem::take(c.get_mut());
                    *o = acc;
                }
            });
    }
}

/// The `with_min_len` that keeps a parallel iterator on the calling thread when `serial`.
fn min_len(serial: bool) -> usize {
    if serial { usize::MAX } else { 1 }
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

/// A warm worker that has found no work for this long gives up and returns to rayon's
/// own idling: this bounds what a keeper can cost, and it is what frees a keeper that was
/// stolen on top of work its `f` waits for (two calls running at once on one pool).
pub const WARM_IDLE_LIMIT: Duration = Duration::from_millis(1);

/// Run `f` (which forks parallel loops on the current pool) with the pool's other workers
/// kept awake until it returns.
///
/// An idle rayon worker spins briefly, then sleeps; between two parallel loops of a step
/// a serial stretch of some tens of µs is enough to put it to sleep, and on a virtual
/// machine waking it takes 30–50 µs more, while the calling thread runs the next loop
/// alone. Here each other worker instead runs a task that keeps stealing `f`'s work (and
/// spins while there is none) until `f` is done, or until it has been idle for
/// [`WARM_IDLE_LIMIT`]: one wake-up per call, not one per loop. The calling thread never
/// runs such a task itself, and on one thread `f` just runs.
pub fn with_warm_workers<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    let Some(caller) = rayon::current_thread_index() else {
        // Not on a pool's worker (e.g. the viewer's stepping thread): move onto one of the
        // global pool's, as its parallel loops would for each loop.
        return rayon::scope(|_| with_warm_workers(f));
    };
    let threads = rayon::current_num_threads();
    if threads < 2 {
        return f();
    }
    let done = AtomicBool::new(false);
    rayon::in_place_scope(|s| {
        for _ in 1..threads {
            s.spawn(|_| {
                // A worker that pops its own keeper (e.g. while waiting in a join) would
                // spin on top of the work it waits for: it returns at once instead.
                if rayon::current_thread_index() == Some(caller) {
                    return;
                }
                let mut idle_since = None;
                while !done.load(Ordering::Acquire) {
                    if rayon::yield_now() == Some(rayon::Yield::Executed) {
                        idle_since = None;
                        continue;
                    }
                    let now = Instant::now();
                    if now - *idle_since.get_or_insert(now) > WARM_IDLE_LIMIT {
                        return;
                    }
                    std::hint::spin_loop();
                }
            });
        }
        let r = f();
        done.store(true, Ordering::Release);
        r
    })
}

/// The stable counting sort's scatter and fix-up: item `i` (of bucket `bucket[i]`, with the
/// provisional rank `rank[i]` from [`Counters::bump`]) goes to `out[start[bucket] + rank]`,
/// then every bucket's slots are sorted, so that `out` lists each bucket's items in
/// increasing order, the same for any thread count. `key` (scratch) receives the bucket of
/// each slot. `serial` says the ranks were handed out in increasing item order (by one
/// thread), so no bucket needs the fix-up, and keeps the scatter on the calling thread.
pub fn scatter_stable(
    bucket: &[u32],
    rank: &[u32],
    start: &[u32],
    out: &mut [u32],
    key: &mut Vec<u32>,
    serial: bool,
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
            .with_min_len(min_len(serial))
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
    if !serial {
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

    fn par_sum(n: u64) -> u64 {
        (0..n).into_par_iter().map(|k| k % 7).sum()
    }

    /// Loops with serial gaps between them, as in a step.
    fn gappy_work() -> u64 {
        (0..20)
            .map(|k| {
                std::thread::sleep(Duration::from_micros(200 * (k % 3)));
                par_sum(20_000)
            })
            .sum()
    }

    #[test]
    fn warm_workers_give_the_result_of_f_anywhere() {
        let want: u64 = 20 * (0..20_000u64).map(|k| k % 7).sum::<u64>();
        // Outside any pool (the global one is used), and on pools of 1 to 3 threads.
        assert_eq!(with_warm_workers(gappy_work), want);
        for threads in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            assert_eq!(pool.install(|| with_warm_workers(gappy_work)), want);
            // Nested, and from inside a parallel loop.
            let nested = pool.install(|| with_warm_workers(|| with_warm_workers(gappy_work)));
            assert_eq!(nested, want);
            let inner: Vec<u64> = pool.install(|| {
                (0..4)
                    .into_par_iter()
                    .map(|_| with_warm_workers(gappy_work))
                    .collect()
            });
            assert!(inner.iter().all(|&v| v == want));
        }
    }

    /// Two calls at once on one pool can each have a keeper stolen on top of work the
    /// other waits for; the idle limit must free them rather than deadlock.
    #[test]
    fn concurrent_warm_calls_on_one_pool_finish() {
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(2)
                .build()
                .unwrap();
            let sums = pool.install(|| {
                (0..100)
                    .map(|_| {
                        let (a, b) = rayon::join(
                            || with_warm_workers(gappy_work),
                            || with_warm_workers(gappy_work),
                        );
                        a + b
                    })
                    .sum::<u64>()
            });
            let _ = tx.send(sums);
        });
        let want = 200 * 20 * (0..20_000u64).map(|k| k % 7).sum::<u64>();
        let got = rx
            .recv_timeout(Duration::from_secs(120))
            .expect("concurrent with_warm_workers calls deadlocked");
        assert_eq!(got, want);
    }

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
                        counts.take_scan(&mut start, &mut sums, false);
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
            counts.take_scan(&mut start, &mut sums, false);
            let mut out = vec![0; n];
            scatter_stable(&bucket, &rank, &start, &mut out, &mut key, false);
            assert_eq!(out, want, "n = {n}, reversed ranks");
        }
    }
}

/// How much room a buffer kept from step to step holds beyond its contents. `Vec`'s own
/// growth doubles the capacity, so a list that grew by one entry past its capacity would
/// hold twice its entries until the run ends; a kept buffer instead starts each fill with
/// room for its last contents plus a `1/div` part and `extra` entries, and is trimmed back
/// to that room when a fill left it with more than the room's own room.
#[derive(Clone, Copy, Debug)]
pub struct Slack {
    /// The room's part beyond the contents, `1/div` of them.
    pub div: usize,
    /// Entries of room beyond that (a fill that reserves a row's worth before filtering it
    /// needs that much at the end).
    pub extra: usize,
}

impl Slack {
    /// The capacity a buffer of `len` entries is given.
    #[inline]
    pub fn room(self, len: usize) -> usize {
        len + len / self.div + self.extra
    }

    /// Empty `v` for a new fill, with room for the `last` entries it held before (none
    /// reserved after an empty fill: a scratch buffer that is never filled never allocates).
    #[inline]
    pub fn refill<T>(self, v: &mut Vec<T>, last: usize) {
        v.clear();
        if last > 0 {
            v.reserve_exact(self.room(last));
        }
    }

    /// After a fill: back to [`Slack::room`] when the buffer holds more than the room's own
    /// room, as after a fill that outgrew the room and doubled it. Contents that shrank a
    /// little keep their buffer: the buffers are refilled at every step, and trimming each
    /// small change would reallocate and copy them at every step.
    #[inline]
    pub fn trim<T>(self, v: &mut Vec<T>) {
        let room = self.room(v.len());
        if v.capacity() > self.room(room) {
            v.shrink_to(room);
        }
    }

    /// `v.resize(len, fill)`, growing to [`Slack::room`] instead of doubling.
    #[inline]
    pub fn resize<T: Clone>(self, v: &mut Vec<T>, len: usize, fill: T) {
        if len > v.capacity() {
            v.reserve_exact(self.room(len) - v.len());
        }
        v.resize(len, fill);
        self.trim(v);
    }
}

#[cfg(test)]
mod slack_tests {
    use super::Slack;

    #[test]
    fn kept_buffers_hold_a_bounded_room_beyond_their_contents() {
        let s = Slack { div: 8, extra: 16 };
        let mut v: Vec<u32> = Vec::new();
        // Growth one entry past the capacity, as a list that changes a little every build.
        for len in (1000..3000).step_by(7) {
            s.resize(&mut v, len, 0);
            assert_eq!(v.len(), len);
            assert!(
                v.capacity() <= s.room(s.room(len)),
                "{len}: {}",
                v.capacity()
            );
        }
        // A fill that grew by `Vec`'s doubling is trimmed back to the room; one that shrank
        // a little keeps its buffer.
        let mut w: Vec<u32> = Vec::new();
        s.refill(&mut w, 100);
        for k in 0..1100 {
            w.push(k); // one at a time, as a fill pushes
        }
        assert!(w.capacity() > s.room(1100));
        s.trim(&mut w);
        assert_eq!(w.capacity(), s.room(1100));
        // A buffer that was never filled does not allocate.
        let mut never: Vec<u32> = Vec::new();
        s.refill(&mut never, 0);
        assert_eq!(never.capacity(), 0);
        // The next fill starts with room for the last contents.
        let last = w.len();
        s.refill(&mut w, last);
        assert!(w.is_empty() && w.capacity() == s.room(1100));
        w.extend(0..1050);
        s.trim(&mut w);
        assert_eq!(w.capacity(), s.room(1100));
        // Shrinking contents give the room back too.
        s.resize(&mut v, 10, 0);
        assert!(v.capacity() <= s.room(s.room(10)));
    }
}
