//! Flat (CSR) neighbour lists: one `offsets` array over all rows and the entries, built in
//! parallel in fixed-size chunks of rows whose buffers hold the entries and are kept between
//! steps, so a warmed-up step allocates nothing, copies nothing, and the result does not
//! depend on the thread count.
use serde::{Deserialize, Serialize};

use rayon::prelude::*;

/// Rows handled by one parallel task; fixed so that results are deterministic.
pub(crate) const CHUNK_ROWS: usize = 256;

/// The room of a chunk's buffer: an eighth, as lists change from build to build, and a row's
/// candidates, which the fills reserve before filtering them.
const CHUNK_SLACK: crate::par::Slack = crate::par::Slack { div: 8, extra: 64 };

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct ChunkBuf {
    indices: Vec<u32>,
    counts: Vec<u32>,
}

/// Neighbour lists in compressed sparse row form: one `offsets` array over all rows, the
/// entries either in one flat array or, when built in parallel ([`build_pair`]), in the
/// per-chunk buffers the build filled (`CHUNK_ROWS` rows each, one after the other in the
/// offsets' numbering), so that the entries are held once and never copied.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct NeighborLists {
    offsets: Vec<u32>,
    /// The entries, when not chunked.
    indices: Vec<u32>,
    chunks: Vec<ChunkBuf>,
    /// The first offset of each chunk of rows.
    chunk_base: Vec<u32>,
    /// The entries are in `chunks` (built by [`build_pair`]), not in `indices`.
    #[serde(default)]
    chunked: bool,
}

impl NeighborLists {
    /// Number of rows (query particles).
    pub fn rows(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// Neighbours of row `r` (particle indices, the particle itself excluded).
    // Always inlined: the pair passes call it per row, and as a call it took 1.6–3.2% of
    // the step's samples.
    #[inline(always)]
    pub fn row(&self, r: usize) -> &[u32] {
        let (s, e) = (self.offsets[r], self.offsets[r + 1]);
        if self.chunked {
            let c = r / CHUNK_ROWS;
            let base = self.chunk_base[c];
            &self.chunks[c].indices[(s - base) as usize..(e - base) as usize]
        } else {
            &self.indices[s as usize..e as usize]
        }
    }

    /// Length of row `r`.
    #[inline]
    pub fn row_len(&self, r: usize) -> usize {
        (self.offsets[r + 1] - self.offsets[r]) as usize
    }

    /// All entries, row after row.
    pub fn entries(&self) -> impl Iterator<Item = &u32> {
        let n_chunks = if self.chunked {
            self.rows().div_ceil(CHUNK_ROWS)
        } else {
            0
        };
        let flat: &[u32] = if self.chunked { &[] } else { &self.indices };
        self.chunks[..n_chunks]
            .iter()
            .flat_map(|c| c.indices.iter())
            .chain(flat)
    }

    /// Total number of stored (directed) entries.
    pub fn total(&self) -> usize {
        self.offsets.last().copied().unwrap_or(0) as usize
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
                .map(|c| 4 * (c.indices.capacity() + c.counts.capacity()))
                .sum::<usize>()
    }

    /// Rebuild the lists for `rows` rows; `fill(row, out)` appends the neighbours of a row.
    pub fn build(&mut self, rows: usize, fill: impl Fn(usize, &mut Vec<u32>) + Sync) {
        fill_chunks(self, None, rows, |row, a, _| fill(row, a));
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
        self.chunked = false;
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
    fill_chunks(a, Some(b), rows, fill);
}

/// [`build_pair`], or one list when `b` is `None` (its entries then go to scratch).
fn fill_chunks(
    a: &mut NeighborLists,
    mut b: Option<&mut NeighborLists>,
    rows: usize,
    fill: impl Fn(usize, &mut Vec<u32>, &mut Vec<u32>) + Sync,
) {
    let n_chunks = rows.div_ceil(CHUNK_ROWS);
    for list in [Some(&mut *a), b.as_deref_mut()].into_iter().flatten() {
        if list.chunks.len() < n_chunks {
            list.chunks.resize_with(n_chunks, ChunkBuf::default);
        }
    }
    let run = |c: usize, ba: &mut ChunkBuf, bb: &mut ChunkBuf| {
        for buf in [&mut *ba, &mut *bb] {
            let last = buf.indices.len();
            CHUNK_SLACK.refill(&mut buf.indices, last);
            buf.counts.clear();
        }
        for row in c * CHUNK_ROWS..((c + 1) * CHUNK_ROWS).min(rows) {
            let (na, nb) = (ba.indices.len(), bb.indices.len());
            fill(row, &mut ba.indices, &mut bb.indices);
            ba.counts.push((ba.indices.len() - na) as u32);
            bb.counts.push((bb.indices.len() - nb) as u32);
        }
        CHUNK_SLACK.trim(&mut ba.indices);
        CHUNK_SLACK.trim(&mut bb.indices);
    };
    match b.as_deref_mut() {
        Some(b) => a.chunks[..n_chunks]
            .par_iter_mut()
            .zip(b.chunks[..n_chunks].par_iter_mut())
            .enumerate()
            .for_each(|(c, (ba, bb))| run(c, ba, bb)),
        None => a.chunks[..n_chunks]
            .par_iter_mut()
            .enumerate()
            .for_each(|(c, ba)| run(c, ba, &mut ChunkBuf::default())),
    }
    for list in [Some(a), b].into_iter().flatten() {
        // Each chunk's first offset (a serial pass over chunks, not rows), then the rows'
        // offsets in parallel.
        list.chunk_base.clear();
        let mut acc = 0u32;
        for buf in &list.chunks[..n_chunks] {
            list.chunk_base.push(acc);
            acc += buf.indices.len() as u32;
        }
        list.offsets.resize(rows + 1, 0);
        list.offsets[0] = 0;
        list.offsets[1..]
            .par_chunks_mut(CHUNK_ROWS)
            .zip(list.chunks[..n_chunks].par_iter())
            .zip(list.chunk_base.par_iter())
            .for_each(|((out, buf), &base)| {
                let mut acc = base;
                for (o, &n) in out.iter_mut().zip(&buf.counts) {
                    acc += n;
                    *o = acc;
                }
            });
        list.indices = Vec::new();
        list.chunked = true;
    }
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
