//! Lists kept across steps (Verlet lists with a skin; not in the paper, which searches
//! afresh every step).
//!
//! At a *build* the search looks a skin `s` farther than it needs: rcut finds every pair
//! within `rcut + s`, knn every pair within `max(reach_i, reach_j)` with
//! `reach_i = max(rcut_i) + s` (the cut-off at the build, raw and smoothed). Until the
//! points have moved far enough to let a pair in from outside, a step only filters these
//! *kept* candidates:
//!
//! - rcut: a pair outside `rcut + s` at the build is still outside `rcut` while no point has
//!   moved more than `s/2` (pair distances change by at most twice the largest
//!   displacement δ), so the kept lists filtered at `rcut` are exactly the fresh search's.
//! - knn: the N nearest are re-selected from the candidates; every non-candidate is at
//!   least `reach_i − 2δ` away, so when the selected cut-off satisfies
//!   `rcut_i + 2δ < reach_i` for every row the selection is the true N nearest and the union
//!   `r_ij < max(rcut_i, rcut_j)` is complete. The check runs every step on the selected
//!   cut-offs (raw and smoothed); when it fails the step searches afresh. Kept knn lists are
//!   therefore exact N-nearest lists (as with `exact`), whatever the cells.
//!
//! Points are not reordered by cell between builds (collecting runs at builds only), walls
//! never move, and a build is forced by anything that changes what the lists index: other
//! settings, another set of points, walls binned again, a point outside the grid.
use serde::{Deserialize, Serialize};

use super::{Layout, NeighborLists, NeighborSettings, Search};
use glam::Vec3A;
use rayon::prelude::*;

/// What a build's lists were made for; a step may keep them only for the same.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
struct Key {
    settings: NeighborSettings,
    n_dynamic: usize,
    static_offset: usize,
    n_static: usize,
    static_epoch: u64,
}

impl Key {
    fn new(settings: NeighborSettings, layout: Layout, static_epoch: u64) -> Self {
        Key {
            settings,
            n_dynamic: layout.n_dynamic,
            static_offset: layout.static_offset,
            n_static: layout.n_static,
            static_epoch,
        }
    }
}

/// The kept candidate lists and what decides whether a step may use them.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Verlet {
    /// Dynamic candidates of each dynamic point (within the search radius plus the skin).
    pub(crate) fluid: NeighborLists,
    /// Static candidates of each dynamic point.
    pub(crate) walls: NeighborLists,
    /// knn: each point's candidate radius `reach_i` (indexed like the positions; the static
    /// part is the walls' cut-off plus the skin).
    pub(crate) reach: Vec<f32>,
    /// Positions of the dynamic points at the build.
    anchor: Vec<Vec3A>,
    key: Option<Key>,
    /// Largest displacement of a dynamic point since the last build (m), as last checked.
    pub(crate) moved: f32,
    /// Full searches: every step's without a skin, and the solver's first, before step 1.
    pub builds: u64,
    /// Steps whose lists came from the kept candidates.
    pub reuses: u64,
    /// knn steps whose re-selection from the kept candidates failed its check, so that the
    /// step searched afresh (counted in `builds` too).
    pub fallbacks: u64,
}

impl Verlet {
    /// Bytes held (capacity), for memory reports.
    pub fn bytes(&self) -> usize {
        self.fluid.bytes()
            + self.walls.bytes()
            + 4 * self.reach.capacity()
            + 16 * self.anchor.capacity()
    }

    /// Forget the kept lists: the next step searches afresh.
    pub fn invalidate(&mut self) {
        self.key = None;
    }

    /// Record a build for these settings and points (positions `pos[..n_dynamic]`).
    pub(crate) fn built(
        &mut self,
        settings: NeighborSettings,
        layout: Layout,
        static_epoch: u64,
        pos: &[Vec3A],
    ) {
        self.anchor.clear();
        self.anchor.extend_from_slice(&pos[..layout.n_dynamic]);
        self.key = Some(Key::new(settings, layout, static_epoch));
        self.moved = 0.0;
    }

    /// Whether lists built for `settings` over `layout` may still serve the points `pos`
    /// with a skin of `skin` metres: same settings and points, every point inside the grid
    /// and no point moved `s/2` or more since the build. Sets [`Verlet::moved`].
    pub(crate) fn may_keep(
        &mut self,
        q: &Search<'_>,
        settings: NeighborSettings,
        static_epoch: u64,
        skin: f32,
    ) -> bool {
        if skin <= 0.0 || self.key != Some(Key::new(settings, q.layout, static_epoch)) {
            return false;
        }
        let grid = q.grid;
        let n = q.layout.n_dynamic;
        // Non-finite or outside the grid counts as infinitely far: the point must be
        // retired or re-binned, which only a build does.
        let moved = q.pos[..n]
            .par_iter()
            .zip(self.anchor.par_iter())
            .with_min_len(4096)
            .map(|(&x, &a)| {
                let d = (x - a).length();
                if grid.coords(x).is_some() && d.is_finite() {
                    d
                } else {
                    f32::INFINITY
                }
            })
            .reduce(|| 0.0, f32::max);
        self.moved = moved;
        2.0 * moved < skin * (1.0 - MARGIN)
    }

    /// The test a knn re-selection must pass: `rcut_i + 2δ < reach_i` for every row, given
    /// `excess = max_i (rcut_i − reach_i)`.
    pub(crate) fn selection_holds(&self, excess: f32, skin: f32) -> bool {
        excess + 2.0 * self.moved < -MARGIN * skin
    }
}

/// Relative margin on the skin tests, far above the rounding of the f32 distances.
const MARGIN: f32 = 1e-3;

/// `|x − p|²` rounded as the candidate filter rounds it (`(dx² + dy²) + dz²`, no fused
/// multiply-add), so that a kept list filtered here equals a fresh search's as a set. Kept
/// lists read the positions array (one 16-byte load per candidate) rather than the
/// filter's coordinate arrays (three scattered loads).
#[inline(always)]
pub(crate) fn dist2(x: Vec3A, p: Vec3A) -> f32 {
    let d = x - p;
    (d.x * d.x + d.y * d.y) + d.z * d.z
}

/// Append the entries `j` of `kept` with `|x − p_j|² < r2` to `out`, in their order.
#[inline]
fn keep_nearer(pos: &[Vec3A], kept: &[u32], x: Vec3A, r2: f32, out: &mut Vec<u32>) {
    // Branch-free: whether a skin entry is inside rcut is unpredictable.
    out.reserve(kept.len());
    let spare = &mut out.spare_capacity_mut()[..kept.len()];
    let mut n = 0;
    for &j in kept {
        spare[n].write(j);
        n += (dist2(x, pos[j as usize]) < r2) as usize;
    }
    let len = out.len() + n;
    // SAFETY: the first `n ≤ kept.len()` spare slots were written above.
    unsafe { out.set_len(len) };
}

/// Append the entries `j` of `kept` with `|x − p_j|² < max(ci, cutoff[j])²` to `out`, in
/// their order.
#[inline]
fn keep_nearer_either(
    pos: &[Vec3A],
    cutoff: &[f32],
    kept: &[u32],
    x: Vec3A,
    ci: f32,
    out: &mut Vec<u32>,
) {
    out.reserve(kept.len());
    let spare = &mut out.spare_capacity_mut()[..kept.len()];
    let mut n = 0;
    for &j in kept {
        let j = j as usize;
        let m = ci.max(cutoff[j]);
        spare[n].write(j as u32);
        n += (dist2(x, pos[j]) < m * m) as usize;
    }
    let len = out.len() + n;
    // SAFETY: as in `keep_nearer`.
    unsafe { out.set_len(len) };
}

/// rcut on kept lists: the candidates of each dynamic point closer than `rcut`, in their
/// kept order.
pub(crate) fn keep_within(
    q: &Search<'_>,
    rcut: f32,
    kept: (&NeighborLists, &NeighborLists),
    fluid: &mut NeighborLists,
    walls: &mut NeighborLists,
) {
    let pos = q.pos;
    let r2 = rcut * rcut;
    let (kf, kw) = kept;
    #[cfg(target_arch = "x86_64")]
    if q.filter.simd() == super::filter::Simd::Avx512 {
        super::lists::build_pair(fluid, walls, q.layout.n_dynamic, |i, out, out_w| {
            let x = pos[i];
            // SAFETY: `Simd::Avx512` is set only on CPUs with AVX-512F and POPCNT; kept
            // entries index `pos`.
            unsafe {
                kept512::keep::<false>(pos, &[], kf.row(i), x, r2, out);
                kept512::keep::<false>(pos, &[], kw.row(i), x, r2, out_w);
            }
        });
        return;
    }
    super::lists::build_pair(fluid, walls, q.layout.n_dynamic, |i, out, out_w| {
        let x = pos[i];
        keep_nearer(pos, kf.row(i), x, r2, out);
        keep_nearer(pos, kw.row(i), x, r2, out_w);
    });
}

/// knn on kept lists: the candidates `j` of each dynamic point with
/// `r_ij < max(rcut_i, rcut_j)`, in their kept order.
pub(crate) fn keep_union(
    q: &Search<'_>,
    cutoff: &[f32],
    kept: (&NeighborLists, &NeighborLists),
    fluid: &mut NeighborLists,
    walls: &mut NeighborLists,
) {
    let pos = q.pos;
    let (kf, kw) = kept;
    #[cfg(target_arch = "x86_64")]
    if q.filter.simd() == super::filter::Simd::Avx512 {
        assert!(cutoff.len() >= pos.len());
        super::lists::build_pair(fluid, walls, q.layout.n_dynamic, |i, out, out_w| {
            let (x, ci) = (pos[i], cutoff[i]);
            // SAFETY: as in `keep_within`; `cutoff` is as long as `pos`.
            unsafe {
                kept512::keep::<true>(pos, cutoff, kf.row(i), x, ci, out);
                kept512::keep::<true>(pos, cutoff, kw.row(i), x, ci, out_w);
            }
        });
        return;
    }
    super::lists::build_pair(fluid, walls, q.layout.n_dynamic, |i, out, out_w| {
        let (x, ci) = (pos[i], cutoff[i]);
        keep_nearer_either(pos, cutoff, kf.row(i), x, ci, out);
        keep_nearer_either(pos, cutoff, kw.row(i), x, ci, out_w);
    });
}

#[cfg(target_arch = "x86_64")]
pub(crate) mod kept512 {
    //! The kept lists' distance tests on sixteen candidates at a time: the candidates'
    //! positions by 128-bit loads and a transpose (the kept entries are scattered indices),
    //! the same `(dx² + dy²) + dz²` without fused multiply-adds as [`super::dist2`], so the
    //! lists are bitwise those of the scalar loops.
    use crate::neighbors::filter::Candidate;
    use crate::simd::x86::{self as simd, first};
    use glam::Vec3A;
    use std::arch::x86_64::*;

    /// The squared distances from `x` to the points `idx[..16]` (lanes past `live` are
    /// computed from point 0 and must be masked by the caller), and the indices.
    ///
    /// # Safety
    /// AVX-512F; every index of `idx[..live]` is below `pos.len()`, which is not empty.
    #[inline(always)]
    unsafe fn dist2_16(pos: &[Vec3A], idx: &[u32], live: usize, x: Vec3A) -> (__m512, __m512i) {
        let mut j = [0u32; 16];
        // SAFETY: the masked load reads `idx[..live]` only (a copy of variable length would
        // call memcpy); every index is in `pos` (missing lanes read point 0).
        unsafe {
            let v = _mm512_maskz_loadu_epi32(first(live), idx.as_ptr().cast());
            _mm512_storeu_si512(j.as_mut_ptr().cast(), v);
            // A full chunk's loads read the indices from the list itself.
            let at: &[u32; 16] = match idx.try_into() {
                Ok(full) => full,
                Err(_) => &j,
            };
            let [px, py, pz, _] = simd::load4x16(pos.as_ptr().cast(), at);
            let dx = _mm512_sub_ps(_mm512_set1_ps(x.x), px);
            let dy = _mm512_sub_ps(_mm512_set1_ps(x.y), py);
            let dz = _mm512_sub_ps(_mm512_set1_ps(x.z), pz);
            let d2 = _mm512_add_ps(
                _mm512_add_ps(_mm512_mul_ps(dx, dx), _mm512_mul_ps(dy, dy)),
                _mm512_mul_ps(dz, dz),
            );
            (d2, v)
        }
    }

    /// Append the entries `j` of `kept` with `|x − p_j|² < r2` (`r` = r2, the rcut test) or,
    /// with `EITHER`, `< max(r, cutoff[j])²` (the knn union test), in their order.
    ///
    /// # Safety
    /// AVX-512F and POPCNT; every entry of `kept` is below `pos.len()` (and `cutoff.len()`
    /// with `EITHER`).
    #[target_feature(enable = "avx512f,popcnt")]
    pub(crate) unsafe fn keep<const EITHER: bool>(
        pos: &[Vec3A],
        cutoff: &[f32],
        kept: &[u32],
        x: Vec3A,
        r: f32,
        out: &mut Vec<u32>,
    ) {
        out.reserve(kept.len());
        let base = out.len();
        let mut n = 0;
        let vr = _mm512_set1_ps(r);
        for chunk in kept.chunks(16) {
            let live = first(chunk.len());
            // SAFETY: indices in bounds (the caller's); the masked store writes
            // `count ≤ chunk.len()` slots of the reserved capacity.
            unsafe {
                let (d2, j) = dist2_16(pos, chunk, chunk.len(), x);
                let lim = if EITHER {
                    let c = _mm512_mask_i32gather_ps::<4>(
                        _mm512_setzero_ps(),
                        live,
                        j,
                        cutoff.as_ptr(),
                    );
                    // max(c_j, ci): the second operand wins on NaN, as `f32::max(ci, c_j)`
                    // keeps ci when c_j is NaN.
                    let m = _mm512_max_ps(c, vr);
                    _mm512_mul_ps(m, m)
                } else {
                    vr
                };
                let hit = _mm512_mask_cmp_ps_mask::<_CMP_LT_OQ>(live, d2, lim);
                let count = hit.count_ones() as usize;
                _mm512_mask_storeu_epi32(
                    out.as_mut_ptr().add(base + n).cast(),
                    first(count),
                    _mm512_maskz_compress_epi32(hit, j),
                );
                n += count;
            }
        }
        // SAFETY: the first `n` slots past `base` were written.
        unsafe { out.set_len(base + n) };
    }

    /// Append `(d², j)` for the entries `j` of `kept` with `|x − p_j|² ≤ r2`, in their order.
    ///
    /// # Safety
    /// AVX-512F and POPCNT; every entry of `kept` is below `pos.len()`.
    #[target_feature(enable = "avx512f,popcnt")]
    pub(crate) unsafe fn candidates(
        pos: &[Vec3A],
        kept: &[u32],
        x: Vec3A,
        r2: f32,
        out: &mut Vec<Candidate>,
    ) {
        // Each chunk stores 16 whole pairs (the passing ones first): 16 spare slots.
        out.reserve(kept.len() + 16);
        let base = out.len();
        let mut n = 0;
        let vr2 = _mm512_set1_ps(r2);
        for chunk in kept.chunks(16) {
            let live = first(chunk.len());
            // SAFETY: indices in bounds (the caller's); the two 64-byte stores write slots
            // `base + n .. base + n + 16` with `n ≤` the entries before this chunk, within
            // the capacity reserved.
            unsafe {
                let (d2, j) = dist2_16(pos, chunk, chunk.len(), x);
                let hit = _mm512_mask_cmp_ps_mask::<_CMP_LE_OQ>(live, d2, vr2);
                let dst = out.as_mut_ptr().add(base + n);
                crate::neighbors::filter::avx512::store_candidates(dst, hit, d2, j);
                n += hit.count_ones() as usize;
            }
        }
        // SAFETY: the first `n` slots past `base` hold the passing pairs.
        unsafe { out.set_len(base + n) };
    }
}
