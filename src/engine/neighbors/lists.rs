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
    /// A partition's scratch: the entries of a row that move behind its first part.
    #[serde(skip)]
    spill: Vec<u32>,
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
    /// After a [`partition_pair`], each row is the first part of a longer stored row (lists
    /// kept across steps: the partners within reach first, the rest of the candidates
    /// behind): the stored rows' offsets, `rows + 1` in the chunks' numbering, while
    /// `offsets` numbers the rows' entries only. Empty otherwise.
    #[serde(default)]
    stored: Vec<u32>,
    /// After a partition, the first offset of each chunk of rows in `offsets`' numbering.
    #[serde(default)]
    row_base: Vec<u32>,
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
            let at = if self.stored.is_empty() {
                s
            } else {
                self.stored[r]
            };
            let from = (at - self.chunk_base[c]) as usize;
            &self.chunks[c].indices[from..from + (e - s) as usize]
        } else {
            &self.indices[s as usize..e as usize]
        }
    }

    /// The whole stored row `r`: [`Self::row`] and, after a [`partition_pair`], the
    /// entries behind it.
    #[inline]
    pub(crate) fn stored_row(&self, r: usize) -> &[u32] {
        if self.stored.is_empty() {
            return self.row(r);
        }
        let c = r / CHUNK_ROWS;
        let base = self.chunk_base[c];
        &self.chunks[c].indices
            [(self.stored[r] - base) as usize..(self.stored[r + 1] - base) as usize]
    }

    /// Length of row `r`.
    #[inline]
    pub fn row_len(&self, r: usize) -> usize {
        (self.offsets[r + 1] - self.offsets[r]) as usize
    }

    /// All entries, row after row.
    pub fn entries(&self) -> impl Iterator<Item = &u32> {
        (0..self.rows()).flat_map(move |r| self.row(r).iter())
    }

    /// Total number of the rows' (directed) entries: after a partition, of their first parts.
    pub fn total(&self) -> usize {
        self.offsets.last().copied().unwrap_or(0) as usize
    }

    /// The CSR offsets (`rows + 1` entries).
    pub fn offsets(&self) -> &[u32] {
        &self.offsets
    }

    /// Bytes held by the lists (capacity), for memory reports.
    pub fn bytes(&self) -> usize {
        4 * (self.offsets.capacity()
            + self.indices.capacity()
            + self.chunk_base.capacity()
            + self.stored.capacity()
            + self.row_base.capacity())
            + self
                .chunks
                .iter()
                .map(|c| 4 * (c.indices.capacity() + c.spill.capacity()))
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
        self.stored.clear();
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
        list.offsets.resize(rows + 1, 0);
        list.offsets[0] = 0;
    }
    // Each row's end, counted from its chunk's start, goes to its offset; the chunks' starts
    // are added once all are filled.
    let run = |c: usize, ba: &mut ChunkBuf, bb: &mut ChunkBuf, ea: &mut [u32], eb: &mut [u32]| {
        for buf in [&mut *ba, &mut *bb] {
            let last = buf.indices.len();
            CHUNK_SLACK.refill(&mut buf.indices, last);
        }
        let first = c * CHUNK_ROWS;
        for row in first..((c + 1) * CHUNK_ROWS).min(rows) {
            fill(row, &mut ba.indices, &mut bb.indices);
            ea[row - first] = ba.indices.len() as u32;
            if let Some(e) = eb.get_mut(row - first) {
                *e = bb.indices.len() as u32;
            }
        }
        CHUNK_SLACK.trim(&mut ba.indices);
        CHUNK_SLACK.trim(&mut bb.indices);
    };
    match b.as_deref_mut() {
        Some(b) => a.chunks[..n_chunks]
            .par_iter_mut()
            .zip(b.chunks[..n_chunks].par_iter_mut())
            .zip(a.offsets[1..].par_chunks_mut(CHUNK_ROWS))
            .zip(b.offsets[1..].par_chunks_mut(CHUNK_ROWS))
            .enumerate()
            .for_each(|(c, (((ba, bb), ea), eb))| run(c, ba, bb, ea, eb)),
        None => a.chunks[..n_chunks]
            .par_iter_mut()
            .zip(a.offsets[1..].par_chunks_mut(CHUNK_ROWS))
            .enumerate()
            .for_each(|(c, (ba, ea))| run(c, ba, &mut ChunkBuf::default(), ea, &mut [])),
    }
    for list in [Some(a), b].into_iter().flatten() {
        // Each chunk's first offset (a serial pass over chunks, not rows).
        list.chunk_base.clear();
        let mut acc = 0u32;
        for buf in &list.chunks[..n_chunks] {
            list.chunk_base.push(acc);
            acc += buf.indices.len() as u32;
        }
        add_bases(&mut list.offsets, &list.chunk_base);
        list.indices = Vec::new();
        list.chunked = true;
        list.stored.clear();
    }
}

/// Add each chunk's base to the offsets of its rows (`offsets[1..]`, which hold the rows'
/// ends counted from their chunk's start).
fn add_bases(offsets: &mut [u32], bases: &[u32]) {
    offsets[1..]
        .par_chunks_mut(CHUNK_ROWS)
        .zip(bases.par_iter())
        .for_each(|(ends, &base)| ends.iter_mut().for_each(|e| *e += base));
}

/// Reorder, in place, each stored row of two lists built together by [`build_pair`] over
/// `rows` rows, and make each row its first part: `f(row, a_stored, b_stored, spill)`
/// reorders the row's stored entries of `a` and of `b` and returns how many of each come
/// first (`spill` is scratch). The stored rows keep every entry, so the next partition (a
/// step on lists kept across steps) chooses again among all of them: one list holds both
/// the kept candidates and the partners, each entry once. Rows are handled in fixed chunks,
/// so the result does not depend on the thread count; nothing is allocated once warm.
pub(crate) fn partition_pair(
    a: &mut NeighborLists,
    b: &mut NeighborLists,
    rows: usize,
    f: impl Fn(usize, &mut [u32], &mut [u32], &mut Vec<u32>) -> (usize, usize) + Sync,
) {
    let n_chunks = rows.div_ceil(CHUNK_ROWS);
    for list in [&mut *a, &mut *b] {
        assert!(
            list.chunked && list.rows() == rows,
            "a partition needs lists built in chunks over its rows"
        );
        if list.stored.is_empty() {
            list.stored.extend_from_slice(&list.offsets);
        }
    }
    let (sa, sb) = (&a.stored, &b.stored);
    let (ba, bb) = (&a.chunk_base, &b.chunk_base);
    a.chunks[..n_chunks]
        .par_iter_mut()
        .zip(b.chunks[..n_chunks].par_iter_mut())
        .zip(a.offsets[1..].par_chunks_mut(CHUNK_ROWS))
        .zip(b.offsets[1..].par_chunks_mut(CHUNK_ROWS))
        .enumerate()
        .for_each(|(c, (((ca, cb), ea), eb))| {
            let (mut ta, mut tb) = (0, 0);
            let first = c * CHUNK_ROWS;
            for row in first..first + ea.len() {
                let ra = (sa[row] - ba[c]) as usize..(sa[row + 1] - ba[c]) as usize;
                let rb = (sb[row] - bb[c]) as usize..(sb[row + 1] - bb[c]) as usize;
                let (na, nb) = (ra.len(), rb.len());
                let (la, lb) = f(row, &mut ca.indices[ra], &mut cb.indices[rb], &mut ca.spill);
                assert!(
                    la <= na && lb <= nb,
                    "a row's first part is longer than the row"
                );
                ta += la as u32;
                tb += lb as u32;
                ea[row - first] = ta;
                eb[row - first] = tb;
            }
        });
    for list in [a, b] {
        // The rows' ends count from their chunk's start; each chunk's total is its last.
        list.row_base.clear();
        let mut acc = 0u32;
        for c in 0..n_chunks {
            list.row_base.push(acc);
            acc += list.offsets[((c + 1) * CHUNK_ROWS).min(rows)];
        }
        add_bases(&mut list.offsets, &list.row_base);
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

    /// A partition makes each row the entries that pass, in their stored order, keeps every
    /// stored entry behind them for the next partition, numbers the rows' entries for
    /// values aligned with them, and a build afterwards starts afresh.
    #[test]
    fn partitions_choose_the_rows_among_all_stored_entries() {
        let (mut a, mut b) = (NeighborLists::default(), NeighborLists::default());
        let rows = 3 * CHUNK_ROWS + 17;
        let stored_a = |row: usize| {
            (0..row % 40)
                .map(|k| (7 * row + k) as u32)
                .collect::<Vec<_>>()
        };
        let stored_b = |row: usize| {
            (0..row % 9)
                .map(|k| (row + 100 * k) as u32)
                .collect::<Vec<_>>()
        };
        build_pair(&mut a, &mut b, rows, |row, oa, ob| {
            oa.extend(stored_a(row));
            ob.extend(stored_b(row));
        });
        // Stable partition by a predicate on the entry; `stored` is the full row.
        let part = |keep: &dyn Fn(u32) -> bool, row: &mut [u32], spill: &mut Vec<u32>| {
            spill.clear();
            spill.extend(row.iter().copied().filter(|&j| !keep(j)));
            let first: Vec<u32> = row.iter().copied().filter(|&j| keep(j)).collect();
            row[..first.len()].copy_from_slice(&first);
            row[first.len()..].copy_from_slice(spill);
            first.len()
        };
        for modulus in [3u32, 2, 5] {
            let keep = move |j: u32| j.is_multiple_of(modulus);
            partition_pair(&mut a, &mut b, rows, |_, ra, rb, spill| {
                (part(&keep, ra, spill), part(&keep, rb, spill))
            });
            let mut total = 0;
            for r in 0..rows {
                let mut want: Vec<u32> = stored_a(r).into_iter().filter(|&j| keep(j)).collect();
                // Entries keep their order among those that pass only up to the earlier
                // partitions' reordering: compare as sets, and the stored row as a set too.
                let mut got = a.row(r).to_vec();
                got.sort_unstable();
                want.sort_unstable();
                assert_eq!(got, want, "row {r}, modulus {modulus}");
                let mut all = a.stored_row(r).to_vec();
                all.sort_unstable();
                assert_eq!(all, stored_a(r), "stored row {r}");
                assert_eq!(a.row(r), &a.stored_row(r)[..a.row_len(r)]);
                let want_b = stored_b(r).into_iter().filter(|&j| keep(j)).count();
                assert_eq!(b.row_len(r), want_b);
                assert!(b.row(r).iter().all(|&j| keep(j)));
                assert_eq!(a.offsets()[r] as usize, total);
                total += a.row_len(r);
            }
            assert_eq!(a.total(), total);
            assert_eq!(a.entries().count(), total);
        }
        // A rebuild's rows are its entries again.
        build_pair(&mut a, &mut b, 10, |row, oa, _| oa.extend([row as u32, 1]));
        assert_eq!(a.rows(), 10);
        assert_eq!(a.row(9), &[9, 1][..]);
        assert_eq!(a.stored_row(9), &[9, 1][..]);
        assert_eq!(b.total(), 0);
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
