//! Flat (CSR) neighbour lists: one `offsets` array and one `indices` array, built in
//! parallel in fixed-size chunks of rows whose buffers are kept between steps, so a warmed-up
//! step allocates nothing and the result does not depend on the thread count.
use serde::{Deserialize, Serialize};

use rayon::prelude::*;

/// Rows handled by one parallel task; fixed so that results are deterministic.
pub(crate) const CHUNK_ROWS: usize = 256;

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct ChunkBuf {
    indices: Vec<u32>,
    counts: Vec<u32>,
    second: Vec<u32>,
    second_counts: Vec<u32>,
}

/// Neighbour lists in compressed sparse row form.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct NeighborLists {
    offsets: Vec<u32>,
    indices: Vec<u32>,
    chunks: Vec<ChunkBuf>,
    /// Scratch: the first offset of each chunk of rows.
    chunk_base: Vec<u32>,
}

impl NeighborLists {
    /// Number of rows (query particles).
    pub fn rows(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// Neighbours of row `r` (particle indices, the particle itself excluded).
    #[inline]
    pub fn row(&self, r: usize) -> &[u32] {
        &self.indices[self.offsets[r] as usize..self.offsets[r + 1] as usize]
    }

    /// Length of row `r`.
    #[inline]
    pub fn row_len(&self, r: usize) -> usize {
        (self.offsets[r + 1] - self.offsets[r]) as usize
    }

    /// All entries, row after row.
    pub fn indices_flat(&self) -> &[u32] {
        &self.indices
    }

    /// Total number of stored (directed) entries.
    pub fn total(&self) -> usize {
        self.indices.len()
    }

    /// The CSR offsets (`rows + 1` entries).
    pub fn offsets(&self) -> &[u32] {
        &self.offsets
    }

    /// Bytes held by the lists (capacity), for memory reports.
    pub fn bytes(&self) -> usize {
        4 * (self.offsets.capacity() + self.indices.capacity() + self.chunk_base.capacity())
            + self
                .chunks
                .iter()
                .map(|c| {
                    4 * (c.indices.capacity()
                        + c.counts.capacity()
                        + c.second.capacity()
                        + c.second_counts.capacity())
                })
                .sum::<usize>()
    }

    /// Rebuild the lists for `rows` rows; `fill(row, out)` appends the neighbours of a row.
    pub fn build(&mut self, rows: usize, fill: impl Fn(usize, &mut Vec<u32>) + Sync) {
        let mut unused = NeighborLists::default();
        build_pair(self, &mut unused, rows, |row, a, _| fill(row, a));
    }

    /// Set the offsets from per-row counts and return the index array (of the total
    /// length) for the caller to fill; used for transposed lists.
    pub fn set_from_counts(&mut self, counts: impl Iterator<Item = u32>) -> &mut Vec<u32> {
        self.offsets.clear();
        self.offsets.push(0);
        let mut acc = 0;
        for c in counts {
            acc += c;
            self.offsets.push(acc);
        }
        self.indices.resize(acc as usize, 0);
        &mut self.indices
    }
}

/// Rebuild two lists over the same rows in one pass: `fill(row, a, b)` appends row `row`'s
/// entries of list `a` and of list `b` (e.g. fluid partners and wall partners).
pub(crate) fn build_pair(
    a: &mut NeighborLists,
    b: &mut NeighborLists,
    rows: usize,
    fill: impl Fn(usize, &mut Vec<u32>, &mut Vec<u32>) + Sync,
) {
    let n_chunks = rows.div_ceil(CHUNK_ROWS);
    if a.chunks.len() < n_chunks {
        a.chunks.resize_with(n_chunks, ChunkBuf::default);
    }
    a.chunks[..n_chunks]
        .par_iter_mut()
        .enumerate()
        .for_each(|(c, buf)| {
            buf.indices.clear();
            buf.counts.clear();
            buf.second.clear();
            buf.second_counts.clear();
            for row in c * CHUNK_ROWS..((c + 1) * CHUNK_ROWS).min(rows) {
                let (na, nb) = (buf.indices.len(), buf.second.len());
                fill(row, &mut buf.indices, &mut buf.second);
                buf.counts.push((buf.indices.len() - na) as u32);
                buf.second_counts.push((buf.second.len() - nb) as u32);
            }
        });
    let all = std::mem::take(&mut a.chunks);
    let chunks = &all[..n_chunks];
    for (list, second) in [(&mut *b, true), (&mut *a, false)] {
        // Each chunk's first offset (a serial pass over chunks, not rows), then the rows'
        // offsets in parallel.
        list.chunk_base.clear();
        let mut acc = 0u32;
        for buf in chunks {
            list.chunk_base.push(acc);
            acc += if second {
                buf.second.len()
            } else {
                buf.indices.len()
            } as u32;
        }
        list.offsets.resize(rows + 1, 0);
        list.offsets[0] = 0;
        list.offsets[1..]
            .par_chunks_mut(CHUNK_ROWS)
            .zip(chunks.par_iter())
            .zip(list.chunk_base.par_iter())
            .for_each(|((out, buf), &base)| {
                let counts = if second {
                    &buf.second_counts
                } else {
                    &buf.counts
                };
                let mut acc = base;
                for (o, &n) in out.iter_mut().zip(counts) {
                    acc += n;
                    *o = acc;
                }
            });
        list.indices.resize(acc as usize, 0);
    }
    scatter(&mut a.indices, chunks, false);
    scatter(&mut b.indices, chunks, true);
    a.chunks = all;
}

/// Copy the chunk buffers into the global index array, splitting the work recursively so
/// that no per-step allocation is needed.
fn scatter(dst: &mut [u32], chunks: &[ChunkBuf], second: bool) {
    fn src(c: &ChunkBuf, second: bool) -> &[u32] {
        if second { &c.second } else { &c.indices }
    }
    if chunks.len() <= 8 {
        let mut at = 0;
        for c in chunks {
            let s = src(c, second);
            dst[at..at + s.len()].copy_from_slice(s);
            at += s.len();
        }
        return;
    }
    let mid = chunks.len() / 2;
    let left: usize = chunks[..mid].iter().map(|c| src(c, second).len()).sum();
    let (a, b) = dst.split_at_mut(left);
    rayon::join(
        || scatter(a, &chunks[..mid], second),
        || scatter(b, &chunks[mid..], second),
    );
}

/// Visit the rows `0..out.len()` of two lists over the same rows in parallel:
/// `f(row, a_entries, b_entries, out)` gets the row's slice of `va` (values aligned with the
/// entries of `a`, e.g. a kernel gradient per pair), its slice of `vb` and its output slot.
/// Splits recursively into blocks of [`CHUNK_ROWS`] rows: deterministic, no allocation.
pub(crate) fn par_rows<T, F>(
    a: &NeighborLists,
    b: &NeighborLists,
    va: &mut [f32],
    vb: &mut [f32],
    out: &mut [T],
    f: &F,
) where
    T: Send,
    F: Fn(usize, &mut [f32], &mut [f32], &mut T) + Sync,
{
    assert!(out.len() <= a.rows() && out.len() <= b.rows());
    assert!(va.len() == a.total() && vb.len() == b.total());
    let rows = out.len();
    let (ea, eb) = (a.offsets[rows] as usize, b.offsets[rows] as usize);
    par_rows_from(a, b, 0, &mut va[..ea], &mut vb[..eb], out, f);
}

fn par_rows_from<T, F>(
    a: &NeighborLists,
    b: &NeighborLists,
    first: usize,
    va: &mut [f32],
    vb: &mut [f32],
    out: &mut [T],
    f: &F,
) where
    T: Send,
    F: Fn(usize, &mut [f32], &mut [f32], &mut T) + Sync,
{
    let rows = out.len();
    if rows <= CHUNK_ROWS {
        let (mut va, mut vb) = (va, vb);
        for (k, o) in out.iter_mut().enumerate() {
            let row = first + k;
            let (ra, rb) = (a.row_len(row), b.row_len(row));
            let (ha, ta) = std::mem::take(&mut va).split_at_mut(ra);
            let (hb, tb) = std::mem::take(&mut vb).split_at_mut(rb);
            f(row, ha, hb, o);
            va = ta;
            vb = tb;
        }
        return;
    }
    // Split on a block boundary so that the blocks do not depend on the thread count.
    let mid = (rows / 2).div_ceil(CHUNK_ROWS) * CHUNK_ROWS;
    let sa = (a.offsets[first + mid] - a.offsets[first]) as usize;
    let sb = (b.offsets[first + mid] - b.offsets[first]) as usize;
    let (va0, va1) = va.split_at_mut(sa);
    let (vb0, vb1) = vb.split_at_mut(sb);
    let (o0, o1) = out.split_at_mut(mid);
    rayon::join(
        || par_rows_from(a, b, first, va0, vb0, o0, f),
        || par_rows_from(a, b, first + mid, va1, vb1, o1, f),
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csr_matches_the_fill_function() {
        let mut l = NeighborLists::default();
        let f = |row: usize, out: &mut Vec<u32>| out.extend((0..row % 7).map(|k| (row + k) as u32));
        l.build(2000, f);
        assert_eq!(l.rows(), 2000);
        for r in 0..2000 {
            let want: Vec<u32> = (0..r % 7).map(|k| (r + k) as u32).collect();
            assert_eq!(l.row(r), &want[..]);
        }
        // A smaller rebuild reuses buffers and stays correct.
        l.build(10, f);
        assert_eq!(l.rows(), 10);
        assert_eq!(l.row(9), &[9, 10][..]);
    }

    #[test]
    fn par_rows_hands_each_row_its_own_entries() {
        let mut a = NeighborLists::default();
        let mut b = NeighborLists::default();
        a.build(3000, |row, out| out.extend((0..row % 5).map(|k| k as u32)));
        b.build(3000, |row, out| out.extend((0..row % 3).map(|k| k as u32)));
        let mut va = vec![0.0; a.total()];
        let mut vb = vec![0.0; b.total()];
        let mut out = vec![0usize; 2999];
        par_rows(&a, &b, &mut va, &mut vb, &mut out, &|row, ea, eb, o| {
            assert_eq!((ea.len(), eb.len()), (row % 5, row % 3));
            ea.iter_mut().for_each(|v| *v = row as f32);
            eb.iter_mut().for_each(|v| *v = -(row as f32));
            *o = row;
        });
        assert!(out.iter().enumerate().all(|(k, &r)| k == r));
        for r in 0..2999 {
            let (s, e) = (a.offsets()[r] as usize, a.offsets()[r + 1] as usize);
            assert!(va[s..e].iter().all(|&v| v == r as f32));
            let (s, e) = (b.offsets()[r] as usize, b.offsets()[r + 1] as usize);
            assert!(vb[s..e].iter().all(|&v| v == -(r as f32)));
        }
    }
}
