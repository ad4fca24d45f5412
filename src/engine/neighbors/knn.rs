//! Constant number of neighbours (methods B and C): the N nearest points from the 27 cells
//! around a point, found by partial selection (never a full sort).
//! A point's cut-off radius is the distance to the farthest of its N.
use serde::{Deserialize, Serialize};

use super::filter::{Candidate, Simd};
use super::lists::CHUNK_ROWS;
use super::lists::build_pair;
use super::{CellGrid, KnnReport, NeighborLists, Search};
use glam::Vec3A;
use rayon::prelude::*;

/// The N−1 nearest *other* points of each dynamic row, `stride = N − 1` slots per row.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct DirectedLists {
    stride: usize,
    indices: Vec<u32>,
    lens: Vec<u32>,
    /// The rows' entries are kept (else only their lengths: nothing read them).
    #[serde(default)]
    kept: bool,
}

impl DirectedLists {
    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.lens.len()
    }

    /// The selected neighbours of row `r` (in candidate order; the point itself excluded).
    /// Panics unless the lists were kept ([`super::NeighborSearch::keep_directed`]).
    pub fn row(&self, r: usize) -> &[u32] {
        assert!(
            self.kept,
            "the N-nearest lists were not kept for this search"
        );
        let s = r * self.stride.max(1);
        &self.indices[s..s + self.lens[r] as usize]
    }

    /// Number of selected neighbours of row `r`, the point itself *not* counted.
    #[inline]
    pub fn row_len(&self, r: usize) -> usize {
        self.lens[r] as usize
    }

    /// Bytes held, for memory reports.
    pub fn bytes(&self) -> usize {
        4 * (self.indices.capacity() + self.lens.capacity())
    }
}

/// Per-chunk buffers kept between steps.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Scratch {
    candidates: Vec<Vec<Candidate>>,
    /// Per chunk: the selection's (key, position) pairs ([`select`]).
    #[serde(skip)]
    keys: Vec<Vec<u64>>,
    reports: Vec<KnnReport>,
    cell_max: Vec<f32>,
    smoothed: Vec<f32>,
    excess: Vec<f32>,
}

impl Scratch {
    /// Size the directed lists (stride N−1) and the per-chunk candidates and reports for
    /// `rows` rows (buffers are kept). Returns N−1, the row stride (at least 1) and the
    /// number of chunks.
    /// Without `keep`, the directed lists hold one row's slots per chunk, which every row
    /// of the chunk writes in turn; the returned chunk length is then `sa`.
    fn prepare(
        &mut self,
        directed: &mut DirectedLists,
        rows: usize,
        n: usize,
        keep: bool,
    ) -> (usize, usize, usize, usize) {
        let m = n.saturating_sub(1); // others wanted
        let sa = m.max(1);
        let n_chunks = rows.div_ceil(CHUNK_ROWS);
        directed.stride = m;
        directed.kept = keep;
        let per_chunk = if keep { CHUNK_ROWS * sa } else { sa };
        directed.indices.resize(n_chunks * per_chunk, 0);
        if !keep {
            directed.indices.shrink_to_fit();
        }
        directed.lens.resize(rows, 0);
        if self.candidates.len() < n_chunks {
            self.candidates.resize_with(n_chunks, Vec::new);
        }
        if self.keys.len() < n_chunks {
            self.keys.resize_with(n_chunks, Vec::new);
        }
        self.reports.clear();
        self.reports.resize(n_chunks, KnnReport::default());
        (m, sa, n_chunks, per_chunk)
    }
}

/// Replace each dynamic row's cut-off by the weighted mean of its own and its N−1 nearest
/// neighbours' cut-offs, weights `(1 − r²/c_i²)²` (1 for itself): a cut-off that no
/// longer follows one neighbour (the N-th) but the neighbourhood. One pass, from the
/// unsmoothed values, so the result does not depend on the row order.
pub(crate) fn smooth_cutoffs(
    pos: &[Vec3A],
    directed: &DirectedLists,
    cutoff: &mut [f32],
    rows: usize,
    scratch: &mut Scratch,
) {
    let out = &mut scratch.smoothed;
    out.clear();
    out.resize(rows, 0.0);
    let c: &[f32] = cutoff;
    out.par_iter_mut()
        .enumerate()
        .with_min_len(1024)
        .for_each(|(i, o)| {
            let (x, ci) = (pos[i], c[i]);
            let inv = 1.0 / (ci * ci);
            let (mut num, mut den) = (ci, 1.0_f32);
            for &j in directed.row(i) {
                let j = j as usize;
                let q = 1.0 - (x - pos[j]).length_squared() * inv;
                let w = q.max(0.0) * q.max(0.0);
                num += w * c[j];
                den += w;
            }
            *o = num / den;
        });
    cutoff[..rows].copy_from_slice(out);
}

/// Select, for every dynamic row, its N nearest points (itself included, so N−1 others)
/// among the dynamic and static points of its 27 cells, and set its cut-off radius. With
/// `exact`, rows whose N-th neighbour could lie outside the scanned block are widened ring
/// by ring until the list is provably the true N nearest. `skip_far_cells` allows the
/// guaranteed-radius shortcut (same result, less work); without it every row selects from its
/// whole block, as the paper does. `filter` holds the same positions as `pos`. Without
/// `keep` only the rows' lengths are kept in `directed`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn select_nearest(
    q: &Search<'_>,
    n: usize,
    exact: bool,
    keep: bool,
    directed: &mut DirectedLists,
    cutoff: &mut [f32],
    scratch: &mut Scratch,
) -> KnnReport {
    let (grid, pos) = (q.grid, q.pos);
    let (layout, skip_far_cells) = (q.layout, q.skip_far_cells);
    let rows = layout.n_dynamic;
    let (m, sa, n_chunks, per_chunk) = scratch.prepare(directed, rows, n, keep);
    let cell = grid.cell_edge();
    let floor = 1e-3 * cell;
    let simd = q.filter.simd();

    directed
        .indices
        .par_chunks_mut(per_chunk)
        .zip(directed.lens.par_chunks_mut(CHUNK_ROWS))
        .zip(cutoff.par_chunks_mut(CHUNK_ROWS))
        .zip(scratch.candidates[..n_chunks].par_iter_mut())
        .zip(scratch.keys[..n_chunks].par_iter_mut())
        .zip(scratch.reports.par_iter_mut())
        .enumerate()
        .for_each(|(chunk, (((((idx, lens), cut), cand), keys), rep))| {
            for (k, len) in lens.iter_mut().enumerate() {
                let i = chunk * CHUNK_ROWS + k;
                let x = pos[i];
                let c = grid.coords_clamped(x);
                // Fast path: every point nearer than the block's guaranteed radius g lies in
                // the block, so when at least N−1 do, the N−1 nearest are among them and the
                // rest of the block need not be gathered or selected from (with cells of
                // 1.26·rN about three quarters of it). The result is the same as selecting
                // from the whole block, and it is exact. It is tried only where the block's
                // mean density predicts N−1 points within g with a margin, since a failed
                // try costs a second gather (cells of rN, the free surface).
                //
                // The radius tried first is the row's last cut-off (`cutoff` on entry, which
                // follows the particles through the reordering), [`GUESS`] wider, where the
                // block covers it: the N-th distance moves little in a step, and about N
                // candidates are then ranked instead of the whole guaranteed ball.
                let g = grid.guaranteed_radius(x, c, 1);
                cand.clear();
                if skip_far_cells && g.is_finite() && m > 0 {
                    let last = cut[k] * GUESS;
                    let r = if last > 0.0 && last < g {
                        last
                    } else if likely_within(grid, c, g, m, q.walls_count) {
                        g
                    } else {
                        f32::NAN
                    };
                    if r.is_finite() {
                        let r2 = r * r;
                        grid.for_each_run_within(x, c, 1, r, |a, b| {
                            gather(q, (a, b), x, i, r2, cand)
                        });
                        if cand.len() < m {
                            cand.clear();
                        }
                    }
                }
                let mut ring = 1;
                let at = if keep { k * sa } else { 0 };
                let slot = &mut idx[at..at + sa];
                if cand.is_empty() {
                    grid.for_each_run(c, 1, |a, b| gather(q, (a, b), x, i, f32::INFINITY, cand));
                }
                let rc2 = loop {
                    let rc2 = select(cand, m, 0.0, slot, keys, simd);
                    if ring == 1 {
                        rep.fewer_than_n += (cand.len() < m) as usize;
                        rep.beyond_cell += (rc2 > cell * cell) as usize;
                    }
                    if !exact
                        || grid.block_covers_grid(c, ring)
                        || (cand.len() >= m && rc2.sqrt() <= grid.guaranteed_radius(x, c, ring))
                    {
                        break rc2;
                    }
                    if ring == 1 {
                        rep.widened += 1;
                    }
                    ring += 1;
                    grid.for_each_shell_run(c, ring, |a, b| {
                        gather(q, (a, b), x, i, f32::INFINITY, cand)
                    });
                };
                *len = cand.len().min(m) as u32;
                let mut rc = rc2.sqrt().max(floor);
                if cand.len() < m && !grid.block_covers_grid(c, ring) {
                    // Fewer than N in the block: the N-th neighbour lies beyond it, so the
                    // cut-off is at least the block's radius. Without this floor an isolated
                    // pair of droplets would take its own separation as cut-off, and the
                    // shrinking h would collapse the time step (seen in the side gap's jet).
                    rc = rc.max(grid.guaranteed_radius(x, c, ring));
                }
                cut[k] = rc;
                rep.max_cutoff_bits = rep.max_cutoff_bits.max(rc.to_bits());
            }
        });
    scratch
        .reports
        .iter()
        .fold(KnnReport::default(), |acc, r| KnnReport {
            fewer_than_n: acc.fewer_than_n + r.fewer_than_n,
            beyond_cell: acc.beyond_cell + r.beyond_cell,
            widened: acc.widened + r.widened,
            max_cutoff_bits: acc.max_cutoff_bits.max(r.max_cutoff_bits),
        })
}

/// How much wider than a row's last cut-off a build first looks for its N nearest (see
/// [`select_nearest`]); a row whose N-th distance grew more since the last step gathers its
/// whole block.
const GUESS: f32 = 1.05;

/// Lists kept across steps ([`super::verlet`]): select each dynamic row's N−1 nearest from
/// its kept candidates (the stored rows of `kept_fluid`, and of `kept_walls` when walls
/// count) and set its cut-off radius, as [`select_nearest`] does from the cells. Returns the report and the largest
/// `rcut_i − reach_i` over the rows (infinite for a row with fewer than N−1 candidates):
/// the caller compares it with the displacements since the candidates were found, which
/// decides whether the selection is provably the true N nearest. `prefilter` is `s − 2δ`
/// (skin less twice the largest displacement since the build) less a rounding margin;
/// `keep` as in [`select_nearest`].
///
/// `band` is a guess of how far a row's N-th distance has moved since the last step: each
/// row looks for it within `band` of its last cut-off (`cutoff` on entry) and ranks only the
/// candidates there ([`select`]), falling back to the whole row where the guess was
/// wrong, so the selection is the same whatever the guess; only its cost depends on it.
#[allow(clippy::too_many_arguments)]
pub(crate) fn reselect(
    q: &Search<'_>,
    kept_fluid: &NeighborLists,
    kept_walls: &NeighborLists,
    n: usize,
    reach: &[f32],
    prefilter: f32,
    band: f32,
    keep: bool,
    directed: &mut DirectedLists,
    cutoff: &mut [f32],
    scratch: &mut Scratch,
) -> (KnnReport, f32) {
    let (grid, pos) = (q.grid, q.pos);
    let rows = q.layout.n_dynamic;
    let (m, sa, n_chunks, per_chunk) = scratch.prepare(directed, rows, n, keep);
    scratch.excess.clear();
    scratch.excess.resize(n_chunks, f32::NEG_INFINITY);
    let cell = grid.cell_edge();
    let floor = 1e-3 * cell;
    let simd = q.filter.simd();
    directed
        .indices
        .par_chunks_mut(per_chunk)
        .zip(directed.lens.par_chunks_mut(CHUNK_ROWS))
        .zip(cutoff[..rows].par_chunks_mut(CHUNK_ROWS))
        .zip(scratch.candidates[..n_chunks].par_iter_mut())
        .zip(scratch.keys[..n_chunks].par_iter_mut())
        .zip(scratch.reports.par_iter_mut())
        .zip(scratch.excess.par_iter_mut())
        .enumerate()
        .for_each(
            |(chunk, ((((((idx, lens), cut), cand), keys), rep), excess))| {
                for (k, len) in lens.iter_mut().enumerate() {
                    let i = chunk * CHUNK_ROWS + k;
                    let x = pos[i];
                    // The N nearest now lie within `reach_i − s + 2δ` (the N−1 nearest at the
                    // build were within `reach_i − s` and each pair has closed by at most 2δ):
                    // only the candidates within it are selected from, unless fewer than N−1 are.
                    let pre = reach[i] - prefilter;
                    // The N-th distance is looked for within `band` of the last cut-off:
                    // candidates beyond `hi` are not gathered unless fewer than N−1 are nearer.
                    let (lo, hi) = (cut[k] - band, (cut[k] + band).min(pre));
                    let (pre2, hi2) = (pre * pre, hi * hi);
                    cand.clear();
                    let gather = |row: &[u32], cand: &mut Vec<Candidate>, r2: f32| {
                        #[cfg(target_arch = "x86_64")]
                        if simd == Simd::Avx512 {
                            // SAFETY: `Simd::Avx512` is set only on CPUs with AVX-512F and
                            // POPCNT; kept entries index `pos`.
                            unsafe { super::verlet::kept512::candidates(pos, row, x, r2, cand) };
                            return;
                        }
                        cand.reserve(row.len());
                        let spare = &mut cand.spare_capacity_mut()[..row.len()];
                        let mut n = 0;
                        for &j in row {
                            let d2 = super::verlet::dist2(x, pos[j as usize]);
                            spare[n].write(Candidate { d2, j });
                            n += (d2 <= r2) as usize;
                        }
                        let len = cand.len() + n;
                        // SAFETY: the first `n ≤ row.len()` spare slots were written above.
                        unsafe { cand.set_len(len) };
                    };
                    gather(kept_fluid.stored_row(i), cand, hi2);
                    if q.walls_count {
                        gather(kept_walls.stored_row(i), cand, hi2);
                    }
                    if cand.len() < m && hi < pre {
                        cand.clear();
                        gather(kept_fluid.stored_row(i), cand, pre2);
                        if q.walls_count {
                            gather(kept_walls.stored_row(i), cand, pre2);
                        }
                    }
                    if cand.len() < m {
                        cand.clear();
                        gather(kept_fluid.stored_row(i), cand, f32::INFINITY);
                        if q.walls_count {
                            gather(kept_walls.stored_row(i), cand, f32::INFINITY);
                        }
                    }
                    let at = if keep { k * sa } else { 0 };
                    let lo2 = if lo > 0.0 { lo * lo } else { 0.0 };
                    let rc2 = select(cand, m, lo2, &mut idx[at..at + sa], keys, simd);
                    *len = cand.len().min(m) as u32;
                    let rc = rc2.sqrt().max(floor);
                    cut[k] = rc;
                    rep.fewer_than_n += (cand.len() < m) as usize;
                    rep.beyond_cell += (rc2 > cell * cell) as usize;
                    rep.max_cutoff_bits = rep.max_cutoff_bits.max(rc.to_bits());
                    *excess = if cand.len() < m {
                        f32::INFINITY
                    } else {
                        excess.max(rc - reach[i])
                    };
                }
            },
        );
    let report = scratch
        .reports
        .iter()
        .fold(KnnReport::default(), |acc, r| KnnReport {
            fewer_than_n: acc.fewer_than_n + r.fewer_than_n,
            beyond_cell: acc.beyond_cell + r.beyond_cell,
            widened: 0,
            max_cutoff_bits: acc.max_cutoff_bits.max(r.max_cutoff_bits),
        });
    let excess = scratch
        .excess
        .iter()
        .fold(f32::NEG_INFINITY, |a, &b| a.max(b));
    (report, excess)
}

/// Whether the block of 27 cells around `c`, at its mean density, holds 1.25·m points
/// within `g` of a point of `c`.
#[inline]
fn likely_within(grid: &CellGrid, c: [usize; 3], g: f32, m: usize, walls: bool) -> bool {
    let mut n = 0;
    grid.for_each_run(c, 1, |a, b| {
        n += grid.dyn_range(a, b).len();
        if walls {
            n += grid.static_range(a, b).len();
        }
    });
    let dims = grid.dims();
    let cells: usize = (0..3)
        .map(|a| (c[a] + 1).min(dims[a] - 1) - c[a].saturating_sub(1) + 1)
        .product();
    let volume = cells as f32 * grid.cell_edge().powi(3);
    n as f32 * (4.0 / 3.0 * std::f32::consts::PI * g * g * g) >= 1.25 * m as f32 * volume
}

/// Append the points of cells `a..=b` (dynamic and static) with squared distance below `r2`
/// (all of them for `r2 = ∞`), except `skip`, as candidates.
#[inline]
fn gather(
    q: &Search<'_>,
    (a, b): (usize, usize),
    x: Vec3A,
    skip: usize,
    r2: f32,
    cand: &mut Vec<Candidate>,
) {
    let off = q.layout.static_offset;
    q.filter.nearer(q.grid.dyn_range(a, b), x, r2, skip, cand);
    if q.walls_count {
        let r = q.grid.static_range(a, b);
        q.filter
            .nearer(off + r.start..off + r.end, x, r2, usize::MAX, cand);
    }
}

/// Write the points of the `m` nearest candidates into `out`, in candidate order, and return
/// the m-th smallest squared distance; with no more than `m` candidates, all of them and the
/// largest. Candidates tied at the m-th distance are taken in candidate order, so the
/// selection is "the m smallest `(d², position)`", the same whichever path runs (`simd`)
/// and on any number of threads. `cand` is left as it is, so that more candidates may be
/// appended and the selection run again; `keys` is scratch.
///
/// Up to [`RANKED`] candidates (the kept lists' rows) on AVX-512, each candidate's rank is
/// counted against the others in registers, branch-free; otherwise a partial sort of the
/// `(d², position)` keys as integers finds the m-th. `lo2` is a guess below the m-th
/// smallest d² (0: none): the ranking counts only against the candidates at or beyond it,
/// as fewer than m are nearer (else it counts against all), so the result does not depend
/// on it, only the cost.
#[inline]
fn select(
    cand: &[Candidate],
    m: usize,
    lo2: f32,
    out: &mut [u32],
    keys: &mut Vec<u64>,
    simd: Simd,
) -> f32 {
    if m == 0 {
        return 0.0;
    }
    if cand.len() <= m {
        for (o, c) in out.iter_mut().zip(cand) {
            *o = c.j;
        }
        return cand.iter().fold(0.0, |acc, c| acc.max(c.d2));
    }
    #[cfg(target_arch = "x86_64")]
    if simd == Simd::Avx512 && cand.len() <= RANKED {
        // SAFETY: `Simd::Avx512` is set only on CPUs with AVX-512F (and POPCNT, which every
        // AVX-512 CPU has: `Simd::detect`); 0 < m < len ≤ RANKED
        // and `out` has room for m.
        return unsafe { ranked::select(cand, m, lo2, &mut out[..m]) };
    }
    let _ = (simd, lo2);
    // Squared distances are non-negative, so their bit patterns order as the values do.
    let key = |p: usize, c: &Candidate| ((c.d2.to_bits() as u64) << 32) | p as u64;
    keys.clear();
    keys.extend(cand.iter().enumerate().map(|(p, c)| key(p, c)));
    let (_, &mut t, _) = keys.select_nth_unstable(m - 1);
    let mut w = 0;
    for (p, c) in cand.iter().enumerate() {
        if key(p, c) <= t {
            out[w] = c.j;
            w += 1;
        }
    }
    debug_assert_eq!(w, m);
    f32::from_bits((t >> 32) as u32)
}

/// The largest row [`select`] ranks in registers (four of sixteen lanes): most kept rows
/// after the pre-filter. (Six registers, for 96, ran no faster.)
const RANKED: usize = 64;

#[cfg(target_arch = "x86_64")]
mod ranked {
    //! [`super::select`] by ranks: the rank of candidate `l` is the number of candidates
    //! with a smaller d², counted for sixteen candidates at a time against each candidate in
    //! turn (one compare and one masked add a register); the candidates of rank below `m`
    //! are the selection, and where several tie at the m-th distance only the first of them
    //! in candidate order are kept.
    use super::{Candidate, RANKED};
    use std::arch::x86_64::*;

    const REGS: usize = RANKED / 16;

    /// # Safety
    /// The CPU has AVX-512F and POPCNT; `0 < m < cand.len() ≤ RANKED`, `out.len() == m`.
    #[target_feature(enable = "avx512f,popcnt")]
    pub(super) unsafe fn select(cand: &[Candidate], m: usize, lo2: f32, out: &mut [u32]) -> f32 {
        // SAFETY: the features are enabled here; the bounds are the caller's.
        unsafe {
            match cand.len().div_ceil(16) {
                1 => select_in::<1>(cand, m, lo2, out),
                2 => select_in::<2>(cand, m, lo2, out),
                3 => select_in::<3>(cand, m, lo2, out),
                _ => select_in::<REGS>(cand, m, lo2, out),
            }
        }
    }

    /// [`select`] with the candidates in `R` registers.
    #[inline(always)]
    unsafe fn select_in<const R: usize>(
        cand: &[Candidate],
        m: usize,
        lo2: f32,
        out: &mut [u32],
    ) -> f32 {
        let n = cand.len();
        let p = cand.as_ptr() as *const i32;
        // SAFETY (whole body): register operations, loads of lanes inside `cand` (masked
        // lanes are not read), and stores of at most m lanes into `out`.
        unsafe {
            // Even lanes of two registers of (d², j) pairs are the keys, odd lanes the points.
            let even = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
            let odd = _mm512_setr_epi32(1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 25, 27, 29, 31);
            let max = _mm512_set1_epi32(-1);
            let mut key = [max; R];
            let mut pts = [_mm512_setzero_si512(); R];
            let mut live = [0u16; R];
            for r in 0..R {
                let half = |h: usize| {
                    let first = 16 * r + 8 * h; // candidate
                    let count = n.saturating_sub(first).min(8);
                    ((1u32 << (2 * count)) - 1) as u16
                };
                let a = _mm512_maskz_loadu_epi32(half(0), p.add(32 * r));
                let b = _mm512_maskz_loadu_epi32(half(1), p.add(32 * r + 16));
                live[r] = ((1u32 << n.saturating_sub(16 * r).min(16)) - 1) as u16;
                // Missing candidates get the largest key: never nearer than a real one.
                key[r] =
                    _mm512_mask_blend_epi32(live[r], max, _mm512_permutex2var_epi32(a, even, b));
                pts[r] = _mm512_permutex2var_epi32(a, odd, b);
            }
            // The candidates nearer than the guess are selected for certain when fewer than
            // m are; the others (the band) are ranked against each other, from the count of
            // those nearer. Their keys go to `band`, padded by a register's worth.
            let vlo = _mm512_set1_epi32(lo2.to_bits() as i32);
            let mut near = [0u16; R];
            let mut inside = 0;
            for r in 0..R {
                near[r] = _mm512_mask_cmplt_epu32_mask(live[r], key[r], vlo);
                inside += near[r].count_ones() as usize;
            }
            if inside >= m {
                near = [0; R];
                inside = 0;
            }
            let mut band = [0u32; RANKED + 16];
            let mut nb = 0;
            for r in 0..R {
                let b = live[r] & !near[r];
                _mm512_storeu_si512(
                    band.as_mut_ptr().add(nb).cast(),
                    _mm512_maskz_compress_epi32(b, key[r]),
                );
                nb += b.count_ones() as usize;
            }
            let one = _mm512_set1_epi32(1);
            let mut rank = [_mm512_set1_epi32(inside as i32); R];
            for &k in &band[..nb] {
                let ki = _mm512_set1_epi32(k as i32);
                for r in 0..R {
                    let nearer = _mm512_cmpgt_epu32_mask(key[r], ki); // k_i < k_l
                    rank[r] = _mm512_mask_add_epi32(rank[r], nearer, rank[r], one);
                }
            }
            let vm = _mm512_set1_epi32(m as i32);
            let mut sel = [0u16; R];
            let mut total = 0;
            for r in 0..R {
                sel[r] = near[r] | _mm512_mask_cmplt_epu32_mask(live[r] & !near[r], rank[r], vm);
                total += sel[r].count_ones() as usize;
            }
            let mut rc2 = 0u32;
            for r in 0..R {
                rc2 = rc2.max(_mm512_mask_reduce_max_epu32(sel[r], key[r]));
            }
            if total > m {
                // Ties at the m-th distance: all of them have rank below m. Keep those
                // nearer, and of the tied the first in candidate order.
                let t = _mm512_set1_epi32(rc2 as i32);
                let mut need = m;
                for r in 0..R {
                    need -= _mm512_mask_cmplt_epu32_mask(sel[r], key[r], t).count_ones() as usize;
                }
                for r in 0..R {
                    let mut tied = _mm512_mask_cmpeq_epu32_mask(sel[r], key[r], t);
                    let mut keep = 0u16;
                    while tied != 0 && need > 0 {
                        let low = tied & tied.wrapping_neg();
                        keep |= low;
                        tied &= !low;
                        need -= 1;
                    }
                    sel[r] = (sel[r] & !_mm512_mask_cmpeq_epu32_mask(sel[r], key[r], t)) | keep;
                }
            }
            let mut w = 0;
            for r in 0..R {
                let count = sel[r].count_ones() as usize;
                // Compressed in a register and stored under a mask of the first `count`
                // lanes: a compress-store to memory is microcoded on Zen 4.
                _mm512_mask_storeu_epi32(
                    out.as_mut_ptr().add(w).cast(),
                    ((1u32 << count) - 1) as u16,
                    _mm512_maskz_compress_epi32(sel[r], pts[r]),
                );
                w += count;
            }
            debug_assert_eq!(w, m);
            f32::from_bits(rc2)
        }
    }
}

/// Fill `fluid` and `walls` with the symmetric interaction sets
/// `{ j : r_ij < max(rcut_i, rcut_j) }` of the dynamic points, split by group. With
/// `rings == 1` (the paper's 27 cells) this is exactly the union of both directions of the
/// N-nearest relation; the `exact` option may scan more rings. With `skip_far_cells` a cell
/// of the block is scanned only if its box is nearer than `max(rcut_i, largest cut-off in
/// the cell)`; without, every cell of the block is. The lists are the same.
pub(crate) fn union_lists(
    q: &Search<'_>,
    cutoff: &[f32],
    rings: usize,
    scratch: &mut Scratch,
    fluid: &mut NeighborLists,
    walls: &mut NeighborLists,
) {
    let (grid, pos, filter) = (q.grid, q.pos, q.filter);
    let (layout, skip_far_cells) = (q.layout, q.skip_far_cells);
    let static_cut = if layout.n_static > 0 {
        cutoff[layout.static_offset]
    } else {
        0.0
    };
    // The largest cut-off in each cell: a cell is scanned only if its box is nearer than
    // max(rcut_i, that), so that no pair with r_ij < max(rcut_i, rcut_j) is missed. Not
    // needed (and not computed) when every cell is scanned.
    if skip_far_cells {
        scratch.cell_max.resize(grid.num_cells(), 0.0);
        scratch
            .cell_max
            .par_iter_mut()
            .enumerate()
            .with_min_len(1024)
            .for_each(|(id, m)| {
                let r = grid.dyn_range(id, id);
                let d = cutoff[r].iter().fold(0.0_f32, |a, &c| a.max(c));
                *m = if grid.static_count(id) == 0 {
                    d
                } else if q.static_cutoffs_vary {
                    let s = grid.static_range(id, id);
                    let s = layout.static_offset + s.start..layout.static_offset + s.end;
                    cutoff[s].iter().fold(d, |a, &c| a.max(c))
                } else {
                    d.max(static_cut)
                };
            });
    }
    let cell_max = &scratch.cell_max;
    let off = layout.static_offset;
    build_pair(fluid, walls, layout.n_dynamic, |i, out, out_w| {
        let x = pos[i];
        let ci = cutoff[i];
        let c = grid.coords_clamped(x);
        let mut scan = |a: usize, b: usize| {
            let r = grid.dyn_range(a, b);
            filter.within_either(cutoff, r, x, ci, i, out);
            let r = grid.static_range(a, b);
            filter.within_either(cutoff, off + r.start..off + r.end, x, ci, usize::MAX, out_w);
        };
        if skip_far_cells {
            let reach2 = |id: usize| {
                let reach = ci.max(cell_max[id]);
                reach * reach
            };
            grid.for_each_run_reaching(x, c, rings, reach2, &mut scan);
        } else {
            grid.for_each_run(c, rings, &mut scan);
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `select` against a full sort: the m smallest `(d², position)` in candidate order and
    /// the m-th distance, for the ranked and the partial-sort paths alike; with ties and
    /// without, rows short and long.
    #[test]
    fn select_takes_the_m_nearest_in_candidate_order() {
        let mut s = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        };
        let mut keys = Vec::new();
        for case in 0..4000 {
            let mut len = 1 + (next() % 120) as usize;
            let m = 1 + (next() % 70) as usize;
            if case % 4 == 1 {
                // A few more candidates than m: bands narrow enough to be ranked alone.
                len = m + 1 + (next() % 14) as usize;
            }
            // Few distinct values in some cases (ties at the m-th), many in others.
            let levels = if case % 3 == 0 { 5 } else { 1 << 20 };
            let cand: Vec<Candidate> = (0..len)
                .map(|_| Candidate {
                    d2: (next() % levels) as f32 * 1e-3,
                    j: (next() % 1_000_000) as u32,
                })
                .collect();
            let mut order: Vec<usize> = (0..len).collect();
            order.sort_by(|&a, &b| cand[a].d2.total_cmp(&cand[b].d2).then(a.cmp(&b)));
            let take = len.min(m);
            let mut chosen = order[..take].to_vec();
            chosen.sort();
            let want: Vec<u32> = chosen.iter().map(|&p| cand[p].j).collect();
            let want_rc2 = cand[order[take - 1]].d2;
            for simd in [Simd::Scalar, Simd::detect()] {
                let mut out = vec![u32::MAX; m];
                let rc2 = select(&cand, m, 0.0, &mut out, &mut keys, simd);
                assert_eq!(rc2, want_rc2, "case {case} ({simd:?}): len {len}, m {m}");
                assert_eq!(&out[..take], &want[..], "case {case} ({simd:?})");
                // The banded selection, whatever its guess: too low, close below, at the
                // m-th distance (ties there), just above it, far above.
                let below = |k: usize| cand[order[take.saturating_sub(1 + k)]].d2;
                let guesses = [0.0, 0.5, 0.99, 1.0, 1.0001, 3.0].map(|f| want_rc2 * f);
                for lo2 in guesses.into_iter().chain([0, 1, 3].map(below)) {
                    let f = lo2 / want_rc2;
                    let mut out = vec![u32::MAX; m];
                    let rc2 = select(&cand, m, lo2, &mut out, &mut keys, simd);
                    assert_eq!(rc2, want_rc2, "case {case} banded at {f}: len {len}, m {m}");
                    assert_eq!(&out[..take], &want[..], "case {case} banded at {f}");
                }
            }
        }
    }
}
