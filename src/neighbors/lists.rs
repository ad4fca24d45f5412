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
                .map(|c| 4 * (c.indices.capacity() + c.counts.capacity()))
                .sum::<usize>()
    }

    /// Rebuild the lists for `rows` rows; `fill(row, out)` appends the neighbours of a row.
    pub fn build(&mut self, rows: usize, fill: impl Fn(usize, &mut Vec<u32>) + Sync) {
        let n_chunks = rows.div_ceil(CHUNK_ROWS);
        if self.chunks.len() < n_chunks {
            self.chunks.resize_with(n_chunks, ChunkBuf::default);
        }
        self.chunks[..n_chunks]
            .par_iter_mut()
            .enumerate()
            .for_each(|(c, buf)| {
                buf.indices.clear();
                buf.counts.clear();
                for row in c * CHUNK_ROWS..((c + 1) * CHUNK_ROWS).min(rows) {
                    let before = buf.indices.len();
                    fill(row, &mut buf.indices);
                    buf.counts.push((buf.indices.len() - before) as u32);
                }
            });
        let chunks = &self.chunks[..n_chunks];
        self.offsets.clear();
        self.offsets.push(0);
        let mut acc = 0u32;
        for buf in chunks {
            for &n in &buf.counts {
                acc += n;
                self.offsets.push(acc);
            }
        }
        self.indices.resize(acc as usize, 0);
        scatter(&mut self.indices, chunks);
    }
}

/// Copy the chunk buffers into the global index array, splitting the work recursively so
/// that no per-step allocation is needed.
fn scatter(dst: &mut [u32], chunks: &[ChunkBuf]) {
    if chunks.len() <= 8 {
        let mut at = 0;
        for c in chunks {
            dst[at..at + c.indices.len()].copy_from_slice(&c.indices);
            at += c.indices.len();
        }
        return;
    }
    let mid = chunks.len() / 2;
    let left: usize = chunks[..mid].iter().map(|c| c.indices.len()).sum();
    let (a, b) = dst.split_at_mut(left);
    rayon::join(|| scatter(a, &chunks[..mid]), || scatter(b, &chunks[mid..]));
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
