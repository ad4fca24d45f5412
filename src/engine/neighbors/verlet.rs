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

/// What decides whether a step may keep the lists of the last build. The kept candidates
/// themselves are the stored rows of the search's partner lists: each step reorders a row so
/// that its partners come first ([`super::lists::partition_pair`]), so every entry is held
/// once.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Verlet {
    /// knn: each point's candidate radius `reach_i` (indexed like the positions; the static
    /// part is the walls' cut-off plus the skin).
    pub(crate) reach: Vec<f32>,
    /// Positions of the dynamic points at the build (12 bytes each, not 16: read once a
    /// step).
    anchor: Vec<glam::Vec3>,
    key: Option<Key>,
    /// Largest displacement of a dynamic point since the last build (m), as last checked.
    pub(crate) moved: f32,
    /// How much `moved` grew at the last check (m): a guess of a step's largest
    /// displacement, for the knn re-selection's band ([`super::knn::reselect`]). Not saved:
    /// a guess, which the selection does not depend on.
    #[serde(skip)]
    pub(crate) stepped: f32,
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
        4 * self.reach.capacity() + 12 * self.anchor.capacity()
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
        self.anchor
            .extend(pos[..layout.n_dynamic].iter().map(|&x| glam::Vec3::from(x)));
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
                let d = (x - Vec3A::from(a)).length();
                if grid.coords(x).is_some() && d.is_finite() {
                    d
                } else {
                    f32::INFINITY
                }
            })
            .reduce(|| 0.0, f32::max);
        self.stepped = (moved - self.moved).max(0.0);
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

/// Reorder the stored row `row` in place so that the entries `j` with `|x − p_j|² < r2`
/// (`r = r2`, the rcut test) or, with `EITHER`, `< max(r, cutoff[j])²` (the knn union test)
/// come first, each part in its order; returns their number. `spill` is scratch.
#[inline]
fn partition_nearer<const EITHER: bool>(
    pos: &[Vec3A],
    cutoff: &[f32],
    row: &mut [u32],
    x: Vec3A,
    r: f32,
    spill: &mut Vec<u32>,
) -> usize {
    // Branch-free: whether a skin entry is inside the cut-off is unpredictable. Each entry
    // is written at slot `n ≤` its own, which has been read, and to the spill.
    spill.clear();
    spill.reserve(row.len());
    let out = &mut spill.spare_capacity_mut()[..row.len()];
    let (mut n, mut m) = (0, 0);
    for k in 0..row.len() {
        let j = row[k];
        let lim = if EITHER {
            let c = r.max(cutoff[j as usize]);
            c * c
        } else {
            r
        };
        let hit = dist2(x, pos[j as usize]) < lim;
        row[n] = j;
        out[m].write(j);
        n += hit as usize;
        m += !hit as usize;
    }
    // SAFETY: the first `m ≤ row.len()` spare slots were written above.
    unsafe { spill.set_len(m) };
    row[n..].copy_from_slice(spill);
    n
}

/// rcut on kept lists: each dynamic point's stored candidates reordered so that those closer
/// than `rcut` come first and are its partners ([`super::lists::partition_pair`]).
pub(crate) fn keep_within(
    q: &Search<'_>,
    rcut: f32,
    fluid: &mut NeighborLists,
    walls: &mut NeighborLists,
) {
    let pos = q.pos;
    let r2 = rcut * rcut;
    #[cfg(target_arch = "x86_64")]
    if q.filter.simd() == super::filter::Simd::Avx512 {
        super::lists::partition_pair(fluid, walls, q.layout.n_dynamic, |i, kf, kw, spill| {
            let x = pos[i];
            // SAFETY: `Simd::Avx512` is set only on CPUs with AVX-512F and POPCNT; kept
            // entries index `pos`.
            unsafe {
                (
                    kept512::partition::<false>(pos, &[], kf, x, r2, spill),
                    kept512::partition::<false>(pos, &[], kw, x, r2, spill),
                )
            }
        });
        return;
    }
    super::lists::partition_pair(fluid, walls, q.layout.n_dynamic, |i, kf, kw, spill| {
        let x = pos[i];
        (
            partition_nearer::<false>(pos, &[], kf, x, r2, spill),
            partition_nearer::<false>(pos, &[], kw, x, r2, spill),
        )
    });
}

/// knn on kept lists: each dynamic point's stored candidates reordered so that those `j`
/// with `r_ij < max(rcut_i, rcut_j)` come first and are its partners.
pub(crate) fn keep_union(
    q: &Search<'_>,
    cutoff: &[f32],
    fluid: &mut NeighborLists,
    walls: &mut NeighborLists,
) {
    let pos = q.pos;
    assert!(cutoff.len() >= pos.len());
    #[cfg(target_arch = "x86_64")]
    if q.filter.simd() == super::filter::Simd::Avx512 {
        super::lists::partition_pair(fluid, walls, q.layout.n_dynamic, |i, kf, kw, spill| {
            let (x, ci) = (pos[i], cutoff[i]);
            // SAFETY: as in `keep_within`; `cutoff` is as long as `pos`.
            unsafe {
                (
                    kept512::partition::<true>(pos, cutoff, kf, x, ci, spill),
                    kept512::partition::<true>(pos, cutoff, kw, x, ci, spill),
                )
            }
        });
        return;
    }
    super::lists::partition_pair(fluid, walls, q.layout.n_dynamic, |i, kf, kw, spill| {
        let (x, ci) = (pos[i], cutoff[i]);
        (
            partition_nearer::<true>(pos, cutoff, kf, x, ci, spill),
            partition_nearer::<true>(pos, cutoff, kw, x, ci, spill),
        )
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

    /// [`super::partition_nearer`] on sixteen entries at a time.
    ///
    /// # Safety
    /// AVX-512F and POPCNT; every entry of `row` is below `pos.len()` (and `cutoff.len()`
    /// with `EITHER`).
    #[target_feature(enable = "avx512f,popcnt")]
    pub(crate) unsafe fn partition<const EITHER: bool>(
        pos: &[Vec3A],
        cutoff: &[f32],
        row: &mut [u32],
        x: Vec3A,
        r: f32,
        spill: &mut Vec<u32>,
    ) -> usize {
        spill.clear();
        spill.reserve(row.len());
        let len = row.len();
        let p = row.as_mut_ptr();
        let sp = spill.as_mut_ptr();
        let (mut n, mut m) = (0, 0);
        let vr = _mm512_set1_ps(r);
        let mut at = 0;
        while at < len {
            let count = (len - at).min(16);
            let live = first(count);
            // SAFETY: `at + count ≤ len`; indices in bounds (the caller's). The sixteen
            // entries are in registers before the stores, which write slots `n .. n + hits`
            // of the row with `n ≤ at` (entries already read) and `m .. m + misses` of the
            // spill's `len` reserved slots.
            unsafe {
                let chunk = std::slice::from_raw_parts(p.add(at), count);
                let (d2, j) = dist2_16(pos, chunk, count, x);
                let lim = if EITHER {
                    let c = _mm512_mask_i32gather_ps::<4>(
                        _mm512_setzero_ps(),
                        live,
                        j,
                        cutoff.as_ptr(),
                    );
                    // max(c_j, ci): the second operand wins on NaN, as `f32::max(ci, c_j)`
                    // keeps ci when c_j is NaN.
                    let c = _mm512_max_ps(c, vr);
                    _mm512_mul_ps(c, c)
                } else {
                    vr
                };
                let hit = _mm512_mask_cmp_ps_mask::<_CMP_LT_OQ>(live, d2, lim);
                let miss = live & !hit;
                let (h, o) = (hit.count_ones() as usize, miss.count_ones() as usize);
                _mm512_mask_storeu_epi32(
                    p.add(n).cast(),
                    first(h),
                    _mm512_maskz_compress_epi32(hit, j),
                );
                _mm512_mask_storeu_epi32(
                    sp.add(m).cast(),
                    first(o),
                    _mm512_maskz_compress_epi32(miss, j),
                );
                n += h;
                m += o;
            }
            at += count;
        }
        // SAFETY: the first `m ≤ len` slots of the spill were written; the row's slots
        // from `n` on are `m` long.
        unsafe {
            spill.set_len(m);
            std::ptr::copy_nonoverlapping(sp, p.add(n), m);
        }
        n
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The kept rows' partitions, scalar and AVX-512, against the definition: the passing
    /// entries first and the others behind, each part in its order, for rows of every
    /// length up to four tiles, the rcut test and knn's union test (NaN cut-offs among
    /// them), bitwise the same on both paths.
    #[test]
    fn partitions_put_the_entries_within_reach_first_in_their_order() {
        let mut s = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        };
        let n = 500;
        let unit = |v: u64| (v % 1_000_000) as f32 * 1e-6;
        let pos: Vec<Vec3A> = (0..n)
            .map(|_| Vec3A::new(unit(next()), unit(next()), unit(next())))
            .collect();
        let cutoff: Vec<f32> = (0..n)
            .map(|k| {
                if k % 37 == 0 {
                    f32::NAN
                } else {
                    0.2 + 0.3 * unit(next())
                }
            })
            .collect();
        let mut spill = Vec::new();
        for case in 0..600 {
            let len = case % 70;
            let row: Vec<u32> = (0..len).map(|_| (next() % n as u64) as u32).collect();
            let x = pos[case % n];
            let r = 0.1 + 0.4 * unit(next());
            for either in [false, true] {
                let lim = |j: u32| {
                    if either {
                        let c = r.max(cutoff[j as usize]);
                        c * c
                    } else {
                        r * r
                    }
                };
                let (pass, rest): (Vec<u32>, Vec<u32>) = row
                    .iter()
                    .partition(|&&j| dist2(x, pos[j as usize]) < lim(j));
                let want: Vec<u32> = pass.iter().chain(&rest).copied().collect();
                let rr = if either { r } else { r * r };
                let mut got = row.clone();
                let k = if either {
                    partition_nearer::<true>(&pos, &cutoff, &mut got, x, rr, &mut spill)
                } else {
                    partition_nearer::<false>(&pos, &cutoff, &mut got, x, rr, &mut spill)
                };
                assert_eq!(
                    (k, &got),
                    (pass.len(), &want),
                    "case {case}, either {either}"
                );
                #[cfg(target_arch = "x86_64")]
                if super::super::filter::Simd::detect() == super::super::filter::Simd::Avx512 {
                    let mut got = row.clone();
                    // SAFETY: the CPU has AVX-512F (and POPCNT); entries index `pos` and
                    // `cutoff`.
                    let k = unsafe {
                        if either {
                            kept512::partition::<true>(&pos, &cutoff, &mut got, x, rr, &mut spill)
                        } else {
                            kept512::partition::<false>(&pos, &cutoff, &mut got, x, rr, &mut spill)
                        }
                    };
                    assert_eq!((k, &got), (pass.len(), &want), "avx512: case {case}");
                }
            }
        }
    }
}
