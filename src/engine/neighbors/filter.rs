//! The candidate filter: the distance tests that both searches run on every point of the
//! scanned cells, over a structure-of-arrays copy of the cell-ordered positions.
//!
//! These loops are where the searches spend their time (70% of the rcut search before
//! they were vectorised), so they have two implementations with the same results: an
//! AVX-512 one, chosen at run time on CPUs that have it, which tests 16 candidates at once
//! and appends the ones that pass with a compress-store, and a portable scalar one. Both
//! compute `d² = (dx² + dy²) + dz²` in this order and without fused multiply-adds, which is
//! exactly what glam's `Vec3A::length_squared` computes, so the lists are bitwise the same
//! whichever runs (and the same as the brute-force references in [`super::brute`]).
use serde::{Deserialize, Serialize};

use super::Layout;
use glam::Vec3A;
use rayon::prelude::*;
use std::ops::Range;

/// Which implementation of the filter runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Simd {
    /// 16 lanes of AVX-512F.
    Avx512,
    /// One candidate at a time (any CPU).
    Scalar,
}

impl Simd {
    /// The fastest implementation this CPU supports.
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("popcnt")
        {
            return Simd::Avx512;
        }
        Simd::Scalar
    }

    /// This implementation if the CPU supports it, else the scalar one.
    pub fn available(self) -> Self {
        if self == Simd::Avx512 && Simd::detect() != Simd::Avx512 {
            Simd::Scalar
        } else {
            self
        }
    }

    /// Name for reports.
    pub fn name(self) -> &'static str {
        match self {
            Simd::Avx512 => "avx512",
            Simd::Scalar => "scalar",
        }
    }
}

/// One candidate of the knn selection: squared distance and point index. `repr(C)` because
/// the AVX-512 path writes the pairs as interleaved lanes.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    /// Squared distance to the query point.
    pub d2: f32,
    /// Index of the candidate point (cell order).
    pub j: u32,
}

/// The positions, one array per coordinate, and the implementation that tests them.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Filter {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    /// Not saved: a restored search uses what the machine it runs on offers.
    #[serde(skip, default = "Simd::detect")]
    simd: Simd,
    /// The static group held: (grid static epoch, offset, count).
    statics: Option<(u64, usize, usize)>,
}

impl Default for Filter {
    fn default() -> Self {
        Filter {
            x: Vec::new(),
            y: Vec::new(),
            z: Vec::new(),
            simd: Simd::detect(),
            statics: None,
        }
    }
}

impl Filter {
    /// The implementation in use.
    pub fn simd(&self) -> Simd {
        self.simd
    }

    /// Choose the implementation (e.g. the scalar one, to compare). An AVX-512 request on a
    /// CPU without it falls back to the scalar path.
    pub fn set_simd(&mut self, simd: Simd) {
        self.simd = simd.available();
    }

    /// Copy the points of `layout` from `pos` (indexed as the searches index it) into the
    /// coordinate arrays: the dynamic group every time, the static group only when the grid
    /// has binned it again since the last copy (`static_epoch`, [`super::CellGrid::static_epoch`]),
    /// since walls do not move and outnumber the fluid in the tank scenes.
    pub fn load(&mut self, pos: &[Vec3A], layout: Layout, static_epoch: u64) {
        for v in [&mut self.x, &mut self.y, &mut self.z] {
            v.resize(pos.len(), 0.0);
        }
        self.copy(pos, 0..layout.n_dynamic);
        let statics = (static_epoch, layout.static_offset, layout.n_static);
        if self.statics != Some(statics) {
            let s = layout.static_offset;
            self.copy(pos, s..s + layout.n_static);
            self.statics = Some(statics);
        }
    }

    fn copy(&mut self, pos: &[Vec3A], range: std::ops::Range<usize>) {
        const CHUNK: usize = 8192;
        let r = range;
        self.x[r.clone()]
            .par_chunks_mut(CHUNK)
            .zip(self.y[r.clone()].par_chunks_mut(CHUNK))
            .zip(self.z[r.clone()].par_chunks_mut(CHUNK))
            .zip(pos[r].par_chunks(CHUNK))
            .for_each(|(((x, y), z), p)| {
                for (k, p) in p.iter().enumerate() {
                    x[k] = p.x;
                    y[k] = p.y;
                    z[k] = p.z;
                }
            });
    }

    /// Bytes held, for memory reports.
    pub fn bytes(&self) -> usize {
        4 * (self.x.capacity() + self.y.capacity() + self.z.capacity())
    }

    #[inline]
    fn d2(&self, x: Vec3A, j: usize) -> f32 {
        let (dx, dy, dz) = (x.x - self.x[j], x.y - self.y[j], x.z - self.z[j]);
        (dx * dx + dy * dy) + dz * dz
    }

    /// Append to `out` every `j` in `start..end`, except `skip`, with `|x − p_j|² < r2`
    /// (the rcut test), in increasing order.
    #[inline]
    pub fn within(&self, range: Range<usize>, x: Vec3A, r2: f32, skip: usize, out: &mut Vec<u32>) {
        let (start, end) = (range.start, range.end);
        assert!(end <= self.x.len() && start <= end);
        #[cfg(target_arch = "x86_64")]
        if self.simd == Simd::Avx512 {
            // SAFETY: Avx512 is only set when the CPU has AVX-512F; the range is checked.
            unsafe { avx512::within::<false>(self, &[], start..end, x, r2, skip, out) };
            return;
        }
        for j in start..end {
            if self.d2(x, j) < r2 && j != skip {
                out.push(j as u32);
            }
        }
    }

    /// Append to `out` every `j` in `start..end`, except `skip`, with
    /// `|x − p_j|² < max(ci, cutoff[j])²` (the knn union test), in increasing order.
    #[inline]
    pub fn within_either(
        &self,
        cutoff: &[f32],
        range: Range<usize>,
        x: Vec3A,
        ci: f32,
        skip: usize,
        out: &mut Vec<u32>,
    ) {
        let (start, end) = (range.start, range.end);
        assert!(end <= self.x.len() && end <= cutoff.len() && start <= end);
        #[cfg(target_arch = "x86_64")]
        if self.simd == Simd::Avx512 {
            // SAFETY: as in `within`; `cutoff` covers the range.
            unsafe { avx512::within::<true>(self, cutoff, start..end, x, ci, skip, out) };
            return;
        }
        for (j, &cj) in cutoff.iter().enumerate().take(end).skip(start) {
            let m = ci.max(cj);
            if self.d2(x, j) < m * m && j != skip {
                out.push(j as u32);
            }
        }
    }

    /// Append to `out` the candidates `j` in `start..end`, except `skip`, with
    /// `|x − p_j|² < r2` (every one for an infinite `r2`), with their squared distances, in
    /// increasing order of `j`.
    #[inline]
    pub fn nearer(
        &self,
        range: Range<usize>,
        x: Vec3A,
        r2: f32,
        skip: usize,
        out: &mut Vec<Candidate>,
    ) {
        let (start, end) = (range.start, range.end);
        assert!(end <= self.x.len() && start <= end);
        #[cfg(target_arch = "x86_64")]
        if self.simd == Simd::Avx512 {
            // SAFETY: as in `within`.
            unsafe { avx512::nearer(self, start, end, x, r2, skip, out) };
            return;
        }
        // Branch-free: about a quarter of the block's points pass the knn shortcut's radius,
        // in no predictable order, so each is written to spare capacity and the length
        // advances by the test.
        out.reserve(end - start);
        let spare = &mut out.spare_capacity_mut()[..end - start];
        let mut n = 0;
        for j in start..end {
            let d2 = self.d2(x, j);
            spare[n].write(Candidate { d2, j: j as u32 });
            n += (d2 < r2 && j != skip) as usize;
        }
        let len = out.len() + n;
        // SAFETY: the first `n ≤ end − start` spare slots were written above.
        unsafe { out.set_len(len) };
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) mod avx512 {
    //! The filter on 16 candidates at a time. Masked loads cover the tail of a range (masked
    //! lanes do not touch memory), and `vpcompressd` packs the lanes that pass, in order, in
    //! a register that a masked store appends (`vpcompressd` to memory is microcoded on
    //! Zen 4; on the Intel Xeon the two forms ran equally fast).

    use super::{Candidate, Filter};
    use crate::simd::x86::first;
    use glam::Vec3A;
    use std::arch::x86_64::*;

    /// The lanes of `j..end` that exist (all 16 but at the tail).
    #[inline(always)]
    fn lanes(j: usize, end: usize) -> __mmask16 {
        let rem = end - j;
        if rem >= 16 {
            u16::MAX
        } else {
            (1u16 << rem) - 1
        }
    }

    /// The lane of `skip` in `j..j + 16` cleared.
    #[inline(always)]
    fn without(mask: __mmask16, j: usize, skip: usize) -> __mmask16 {
        let s = skip.wrapping_sub(j);
        if s < 16 { mask & !(1u16 << s) } else { mask }
    }

    /// Squared distances from `(vx, vy, vz)` to the points `j..j + 16` (masked lanes 0).
    ///
    /// # Safety
    /// `j + 16` may pass the end of the arrays only in lanes outside `m`.
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn dist2(
        f: &Filter,
        j: usize,
        m: __mmask16,
        vx: __m512,
        vy: __m512,
        vz: __m512,
    ) -> __m512 {
        // SAFETY: lanes outside `m` are neither read nor faulted on.
        unsafe {
            let dx = _mm512_sub_ps(vx, _mm512_maskz_loadu_ps(m, f.x.as_ptr().add(j)));
            let dy = _mm512_sub_ps(vy, _mm512_maskz_loadu_ps(m, f.y.as_ptr().add(j)));
            let dz = _mm512_sub_ps(vz, _mm512_maskz_loadu_ps(m, f.z.as_ptr().add(j)));
            // (dx² + dy²) + dz², no FMA: the same rounding as the scalar path and glam.
            _mm512_add_ps(
                _mm512_add_ps(_mm512_mul_ps(dx, dx), _mm512_mul_ps(dy, dy)),
                _mm512_mul_ps(dz, dz),
            )
        }
    }

    /// The indices `j..j + 16` (they fit in i32: lists hold u32 indices below 2³¹).
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn iota(j: usize) -> __m512i {
        _mm512_add_epi32(
            _mm512_set1_epi32(j as i32),
            _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15),
        )
    }

    /// The three coordinates of `x`, each in all 16 lanes.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn splat3(x: Vec3A) -> (__m512, __m512, __m512) {
        (
            _mm512_set1_ps(x.x),
            _mm512_set1_ps(x.y),
            _mm512_set1_ps(x.z),
        )
    }

    /// Append every `j` in `start..end`, except `skip`, whose squared distance is below `r`
    /// (already squared: the rcut test) or, with `EITHER`, below `max(r, cutoff[j])²` (the
    /// knn union test).
    ///
    /// # Safety
    /// The CPU has AVX-512F; `start <= end <= f.x.len()`, and with `EITHER`
    /// `end <= cutoff.len()`.
    #[target_feature(enable = "avx512f,popcnt")]
    pub(super) unsafe fn within<const EITHER: bool>(
        f: &Filter,
        cutoff: &[f32],
        range: std::ops::Range<usize>,
        x: Vec3A,
        r: f32,
        skip: usize,
        out: &mut Vec<u32>,
    ) {
        let (start, end) = (range.start, range.end);
        out.reserve(end - start);
        let base = out.len();
        let (vx, vy, vz) = splat3(x);
        let vr = _mm512_set1_ps(r);
        let mut n = 0;
        let mut j = start;
        while j < end {
            let m = lanes(j, end);
            // SAFETY: the lanes of `m` lie in `start..end` (and in `cutoff` with `EITHER`);
            // the compress-store writes `popcnt(hit) ≤ end − j` slots, within the reserved
            // capacity.
            unsafe {
                let d2 = dist2(f, j, m, vx, vy, vz);
                let r2 = if EITHER {
                    // max(cutoff_j, ci): the second operand wins on NaN, as
                    // `f32::max(ci, c_j)` keeps ci when c_j is NaN.
                    let c = _mm512_max_ps(_mm512_maskz_loadu_ps(m, cutoff.as_ptr().add(j)), vr);
                    _mm512_mul_ps(c, c)
                } else {
                    vr
                };
                let hit = without(_mm512_mask_cmp_ps_mask::<_CMP_LT_OQ>(m, d2, r2), j, skip);
                let count = hit.count_ones() as usize;
                // Compress in a register, store the first `count` lanes under a mask: a
                // compress-store to memory is microcoded on Zen 4.
                _mm512_mask_storeu_epi32(
                    out.as_mut_ptr().add(base + n).cast(),
                    first(count),
                    _mm512_maskz_compress_epi32(hit, iota(j)),
                );
                n += count;
            }
            j += 16;
        }
        // SAFETY: the first `n` slots past `base` were written.
        unsafe { out.set_len(base + n) };
    }

    /// Store the lanes of `hit` as (d², j) pairs at `dst`, in lane order; writes 16 whole
    /// pairs (the passing ones first).
    ///
    /// # Safety
    /// AVX-512F; `dst` has room for 16 candidates.
    #[inline(always)]
    pub(crate) unsafe fn store_candidates(
        dst: *mut Candidate,
        hit: __mmask16,
        d2: __m512,
        j: __m512i,
    ) {
        // SAFETY: register operations and two 64-byte stores into the caller's room.
        unsafe {
            // Interleave d² (table a) and j (table b) into pairs: lanes 0..8 and 8..16.
            let lo = _mm512_setr_epi32(0, 16, 1, 17, 2, 18, 3, 19, 4, 20, 5, 21, 6, 22, 7, 23);
            let hi =
                _mm512_setr_epi32(8, 24, 9, 25, 10, 26, 11, 27, 12, 28, 13, 29, 14, 30, 15, 31);
            let d = _mm512_maskz_compress_ps(hit, d2);
            let i = _mm512_castsi512_ps(_mm512_maskz_compress_epi32(hit, j));
            let dst = dst.cast::<f32>();
            _mm512_storeu_ps(dst, _mm512_permutex2var_ps(d, lo, i));
            _mm512_storeu_ps(dst.add(16), _mm512_permutex2var_ps(d, hi, i));
        }
    }

    /// # Safety
    /// As [`within`] without `EITHER`.
    #[target_feature(enable = "avx512f,popcnt")]
    pub(super) unsafe fn nearer(
        f: &Filter,
        start: usize,
        end: usize,
        x: Vec3A,
        r2: f32,
        skip: usize,
        out: &mut Vec<Candidate>,
    ) {
        // Each step stores 16 whole pairs (the passing ones first), so keep 16 spare slots.
        out.reserve(end - start + 16);
        let base = out.len();
        let (vx, vy, vz) = splat3(x);
        let vr2 = _mm512_set1_ps(r2);
        let mut n = 0;
        let mut j = start;
        while j < end {
            let m = lanes(j, end);
            // SAFETY: loads as in `within`; the two 64-byte stores write slots
            // `base + n .. base + n + 16`, and `n ≤ j − start`, so within the capacity.
            unsafe {
                let d2 = dist2(f, j, m, vx, vy, vz);
                let hit = without(_mm512_mask_cmp_ps_mask::<_CMP_LT_OQ>(m, d2, vr2), j, skip);
                store_candidates(out.as_mut_ptr().add(base + n), hit, d2, iota(j));
                n += hit.count_ones() as usize;
            }
            j += 16;
        }
        // SAFETY: the first `n` slots past `base` hold the passing pairs.
        unsafe { out.set_len(base + n) };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud(n: usize, seed: u64) -> Vec<Vec3A> {
        let mut s = seed;
        let mut next = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 40) as f32 / (1u64 << 24) as f32
        };
        (0..n).map(|_| Vec3A::new(next(), next(), next())).collect()
    }

    /// Both implementations give the lists of the plain glam test, for every range length
    /// (every tail of the 16 lanes), with and without the point itself in range, and with a
    /// NaN position.
    #[test]
    fn both_paths_equal_the_glam_test() {
        let mut pos = cloud(300, 0x9E37_79B9_7F4A_7C15);
        pos[77] = Vec3A::new(f32::NAN, 0.5, 0.5);
        let cutoff: Vec<f32> = (0..pos.len())
            .map(|k| 0.1 + 0.3 * ((k * 37) % 11) as f32 / 11.0)
            .collect();
        let mut filters = Vec::new();
        for simd in [Simd::Scalar, Simd::detect()] {
            let mut f = Filter::default();
            f.set_simd(simd);
            let layout = Layout {
                n_dynamic: pos.len(),
                static_offset: pos.len(),
                n_static: 0,
            };
            f.load(&pos, layout, 0);
            filters.push(f);
        }
        for trial in 0..200 {
            let i = (trial * 13) % pos.len();
            let x = pos[i];
            let start = (trial * 7) % 120;
            let end = (start + trial % 70).min(pos.len());
            let r = 0.2 + 0.4 * (trial % 5) as f32 / 5.0;
            let want_within: Vec<u32> = (start..end)
                .filter(|&j| j != i && (x - pos[j]).length_squared() < r * r)
                .map(|j| j as u32)
                .collect();
            let ci = cutoff[i];
            let want_either: Vec<u32> = (start..end)
                .filter(|&j| {
                    let m = ci.max(cutoff[j]);
                    j != i && (x - pos[j]).length_squared() < m * m
                })
                .map(|j| j as u32)
                .collect();
            let r2 = if trial % 4 == 0 { f32::INFINITY } else { r * r };
            let want_nearer: Vec<(u32, u32)> = (start..end)
                .filter_map(|j| {
                    let d2 = (x - pos[j]).length_squared();
                    (j != i && d2 < r2).then_some((d2.to_bits(), j as u32))
                })
                .collect();
            for f in &filters {
                // Lists are appended to, so start each from a non-empty vector.
                let mut got = vec![u32::MAX];
                f.within(start..end, x, r * r, i, &mut got);
                assert_eq!(&got[1..], &want_within[..], "{:?} within", f.simd());
                let mut got = vec![u32::MAX];
                f.within_either(&cutoff, start..end, x, ci, i, &mut got);
                assert_eq!(&got[1..], &want_either[..], "{:?} either", f.simd());
                let mut got = vec![Candidate { d2: -1.0, j: 0 }];
                f.nearer(start..end, x, r2, i, &mut got);
                let got: Vec<(u32, u32)> = got[1..].iter().map(|c| (c.d2.to_bits(), c.j)).collect();
                assert_eq!(got, want_nearer, "{:?} nearer", f.simd());
            }
        }
    }
}
