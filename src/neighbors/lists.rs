//! Flat (CSR) neighbour lists: one `offsets` array and one `indices` array, built in
//! parallel in fixed-size chunks of rows whose buffers are kept between steps, so a warmed-up
//! step allocates nothing and the result does not depend on the thread count.

use rayon::prelude::*;

/// Rows handled by one parallel task; fixed so that results are deterministic.
pub const CHUNK_ROWS: usize = 256;

#[derive(Clone, Debug, Default)]
struct ChunkBuf {
    indices: Vec<u32>,
    counts: Vec<u32>,
    second: Vec<u32>,
    second_counts: Vec<u32>,
}

/// Neighbour lists in compressed sparse row form.
#[derive(Clone, Debug, Default)]
pub struct NeighborLists {
    offsets: Vec<u32>,
    indices: Vec<u32>,
    chunks: Vec<ChunkBuf>,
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
        4 * (self.offsets.capacity() + self.indices.capacity())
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
pub fn build_pair(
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
        list.offsets.clear();
        list.offsets.push(0);
        let mut acc = 0u32;
        for buf in chunks {
            for &n in if second {
                &buf.second_counts
            } else {
                &buf.counts
            } {
                acc += n;
                list.offsets.push(acc);
            }
        }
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
}
