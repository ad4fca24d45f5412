//! The pair passes over tiles of [`LANES`] partners, vectorised: each row's partners are
//! gathered sixteen at a time into structure-of-arrays tiles (a last tile of at most [`HALF`]
//! as a half tile, on half-width registers), every lane's pair term is plain `f32` arithmetic
//! (which the compiler turns into vector instructions across the lanes), and the terms are
//! summed into sixteen lane accumulators that are added up once per row.
//!
//! The same code is compiled three times and chosen at run time ([`PairLoops`]): for
//! AVX-512, for AVX2 with FMA, and for the baseline instruction set (SSE2 on x86-64).
//! The compiler neither reorders nor contracts `f32` operations, and the summation order
//! is the code's (lane accumulators, then a fixed tree), so the three give bitwise the same
//! numbers, and the results do not depend on the thread count. The scalar loops of
//! [`super::forces`] stay as the reference: they sum each row's terms one after the other,
//! so the tiled sums differ from them by round-off (the tests state the tolerance).
//!
//! Each pair term is written once, in [`super::pair`] (and the diffusion forms in
//! [`super::diffusion`]): both loops call it, and keep only their gathering, masking and
//! summation order (`tests/integration/pair_loops.rs` compares them for every option).

// The lane loops index several tile arrays with one lane number.
#![allow(clippy::needless_range_loop)]

use super::diffusion::Diffusion;
use super::kernel::KernelKind;
use super::pair;
use super::pair::{Continuity, Packed, PairKernel, Partners, Support, self_weight};
use glam::{Vec3A, Vec4};

/// Partners per tile: one AVX-512 register of `f32`, two of AVX2.
pub(crate) const LANES: usize = 16;

/// Partners per half tile: a row's last tile when it holds no more than this many. Its
/// lanes are those of a full tile's first half, so the sums are those of a full tile padded
/// with zeros, at half the loads and arithmetic (knn's rows of about 35 partners end in a
/// tile of two or three).
pub(crate) const HALF: usize = 8;

pub use super::pair::PairLoops;

/// One row of a pair pass, written once and compiled per instruction set by [`run`].
pub(crate) trait RowPass: Sync {
    /// What a row yields.
    type Out;
    /// Row `i`; `gf` and `gw` are its slices of the pair cache (fluid and wall partners), to
    /// fill or to read.
    fn row<G: Gather>(&self, i: usize, gf: &mut [f32], gw: &mut [f32]) -> Self::Out;
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
unsafe fn row_avx512<R: RowPass>(r: &R, i: usize, gf: &mut [f32], gw: &mut [f32]) -> R::Out {
    r.row::<x86::Avx512>(i, gf, gw)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn row_avx2<R: RowPass>(r: &R, i: usize, gf: &mut [f32], gw: &mut [f32]) -> R::Out {
    r.row::<x86::Avx2>(i, gf, gw)
}

/// How a tile's partner fields are loaded and its partial tiles read and written: with the
/// instruction set's vector loads, or one lane after the other.
pub(crate) trait Gather {
    /// `out[c][l] = a[idx[l]][c]`: sixteen 4-vectors transposed into four lanes arrays.
    /// Every index must be below `a.len()`.
    fn gather4(a: &[[f32; 4]], idx: &[u32; LANES]) -> [[f32; LANES]; 4];
    /// [`Gather::gather4`] of two fields at the same indices.
    #[allow(clippy::type_complexity)]
    fn gather4x2(
        a: &[[f32; 4]],
        b: &[[f32; 4]],
        idx: &[u32; LANES],
    ) -> ([[f32; LANES]; 4], [[f32; LANES]; 4]) {
        (Self::gather4(a, idx), Self::gather4(b, idx))
    }
    /// `out[l] = a[idx[l]]`. Every index must be below `a.len()`.
    fn gather1(a: &[f32], idx: &[u32; LANES]) -> [f32; LANES];
    /// `src` (1 to 16 entries) in the first lanes, `fill` in the rest.
    fn load_u32(src: &[u32], fill: u32) -> [u32; LANES];
    /// `src` (1 to 16 entries) in the first lanes, zero in the rest.
    fn load_f32(src: &[f32]) -> [f32; LANES];
    /// The first `dst.len()` lanes (1 to 16) of `v` into `dst`.
    fn store_f32(dst: &mut [f32], v: &[f32; LANES]);
    /// [`Gather::gather4x2`] of a half tile.
    #[allow(clippy::type_complexity)]
    fn gather4x2_half(
        a: &[[f32; 4]],
        b: &[[f32; 4]],
        idx: &[u32; HALF],
    ) -> ([[f32; HALF]; 4], [[f32; HALF]; 4]);
    /// [`Gather::gather1`] of a half tile.
    fn gather1_half(a: &[f32], idx: &[u32; HALF]) -> [f32; HALF];
    /// [`Gather::load_u32`] of a half tile (1 to 8 entries).
    fn load_u32_half(src: &[u32], fill: u32) -> [u32; HALF];
    /// [`Gather::load_f32`] of a half tile (1 to 8 entries).
    fn load_f32_half(src: &[f32]) -> [f32; HALF];
    /// [`Gather::store_f32`] of a half tile (1 to 8 lanes).
    fn store_f32_half(dst: &mut [f32], v: &[f32; HALF]);
}

/// The loads of a tile of `L` lanes ([`LANES`] or [`HALF`]), for code written once for both.
pub(crate) trait Loads<const L: usize> {
    #[allow(clippy::type_complexity)]
    fn tile_gather4x2(
        a: &[[f32; 4]],
        b: &[[f32; 4]],
        idx: &[u32; L],
    ) -> ([[f32; L]; 4], [[f32; L]; 4]);
    fn tile_gather1(a: &[f32], idx: &[u32; L]) -> [f32; L];
    fn tile_load_u32(src: &[u32], fill: u32) -> [u32; L];
    fn tile_load_f32(src: &[f32]) -> [f32; L];
    fn tile_store_f32(dst: &mut [f32], v: &[f32; L]);
}

impl<G: Gather> Loads<LANES> for G {
    #[inline(always)]
    fn tile_gather4x2(
        a: &[[f32; 4]],
        b: &[[f32; 4]],
        idx: &[u32; LANES],
    ) -> ([[f32; LANES]; 4], [[f32; LANES]; 4]) {
        <G as Gather>::gather4x2(a, b, idx)
    }
    #[inline(always)]
    fn tile_gather1(a: &[f32], idx: &[u32; LANES]) -> [f32; LANES] {
        <G as Gather>::gather1(a, idx)
    }
    #[inline(always)]
    fn tile_load_u32(src: &[u32], fill: u32) -> [u32; LANES] {
        <G as Gather>::load_u32(src, fill)
    }
    #[inline(always)]
    fn tile_load_f32(src: &[f32]) -> [f32; LANES] {
        <G as Gather>::load_f32(src)
    }
    #[inline(always)]
    fn tile_store_f32(dst: &mut [f32], v: &[f32; LANES]) {
        <G as Gather>::store_f32(dst, v)
    }
}

impl<G: Gather> Loads<HALF> for G {
    #[inline(always)]
    fn tile_gather4x2(
        a: &[[f32; 4]],
        b: &[[f32; 4]],
        idx: &[u32; HALF],
    ) -> ([[f32; HALF]; 4], [[f32; HALF]; 4]) {
        G::gather4x2_half(a, b, idx)
    }
    #[inline(always)]
    fn tile_gather1(a: &[f32], idx: &[u32; HALF]) -> [f32; HALF] {
        G::gather1_half(a, idx)
    }
    #[inline(always)]
    fn tile_load_u32(src: &[u32], fill: u32) -> [u32; HALF] {
        G::load_u32_half(src, fill)
    }
    #[inline(always)]
    fn tile_load_f32(src: &[f32]) -> [f32; HALF] {
        G::load_f32_half(src)
    }
    #[inline(always)]
    fn tile_store_f32(dst: &mut [f32], v: &[f32; HALF]) {
        G::store_f32_half(dst, v)
    }
}

/// Lane after lane, any width.
mod plain {
    #[inline(always)]
    pub(super) fn gather4<const L: usize>(a: &[[f32; 4]], idx: &[u32; L]) -> [[f32; L]; 4] {
        let mut out = [[0.0; L]; 4];
        for l in 0..L {
            let p = a[idx[l] as usize];
            for c in 0..4 {
                out[c][l] = p[c];
            }
        }
        out
    }
    #[inline(always)]
    pub(super) fn gather1<const L: usize>(a: &[f32], idx: &[u32; L]) -> [f32; L] {
        std::array::from_fn(|l| a[idx[l] as usize])
    }
    // Fixed trip counts with selects: a loop to `src.len()` would become a call of memcpy.
    #[inline(always)]
    pub(super) fn load_u32<const L: usize>(src: &[u32], fill: u32) -> [u32; L] {
        let last = src.len() - 1;
        std::array::from_fn(|l| if l <= last { src[l.min(last)] } else { fill })
    }
    #[inline(always)]
    pub(super) fn load_f32<const L: usize>(src: &[f32]) -> [f32; L] {
        let last = src.len() - 1;
        std::array::from_fn(|l| if l <= last { src[l.min(last)] } else { 0.0 })
    }
    #[inline(always)]
    pub(super) fn store_f32<const L: usize>(dst: &mut [f32], v: &[f32; L]) {
        let last = dst.len() - 1;
        for l in 0..L {
            if l <= last {
                dst[l.min(last)] = v[l];
            }
        }
    }
}

/// Lane after lane (any CPU).
pub(crate) struct Plain;

impl Gather for Plain {
    #[inline(always)]
    fn gather4(a: &[[f32; 4]], idx: &[u32; LANES]) -> [[f32; LANES]; 4] {
        plain::gather4(a, idx)
    }
    #[inline(always)]
    fn gather1(a: &[f32], idx: &[u32; LANES]) -> [f32; LANES] {
        plain::gather1(a, idx)
    }
    #[inline(always)]
    fn load_u32(src: &[u32], fill: u32) -> [u32; LANES] {
        plain::load_u32(src, fill)
    }
    #[inline(always)]
    fn load_f32(src: &[f32]) -> [f32; LANES] {
        plain::load_f32(src)
    }
    #[inline(always)]
    fn store_f32(dst: &mut [f32], v: &[f32; LANES]) {
        plain::store_f32(dst, v)
    }
    #[inline(always)]
    fn gather4x2_half(
        a: &[[f32; 4]],
        b: &[[f32; 4]],
        idx: &[u32; HALF],
    ) -> ([[f32; HALF]; 4], [[f32; HALF]; 4]) {
        (plain::gather4(a, idx), plain::gather4(b, idx))
    }
    #[inline(always)]
    fn gather1_half(a: &[f32], idx: &[u32; HALF]) -> [f32; HALF] {
        plain::gather1(a, idx)
    }
    #[inline(always)]
    fn load_u32_half(src: &[u32], fill: u32) -> [u32; HALF] {
        plain::load_u32(src, fill)
    }
    #[inline(always)]
    fn load_f32_half(src: &[f32]) -> [f32; HALF] {
        plain::load_f32(src)
    }
    #[inline(always)]
    fn store_f32_half(dst: &mut [f32], v: &[f32; HALF]) {
        plain::store_f32(dst, v)
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    //! The gathers, loads and stores of the AVX-512 and AVX2 tiles. Every function here is
    //! `unsafe` because it uses those instructions: call it only where the CPU has them. They
    //! are inlined (not `#[target_feature]` functions, which the compiler would not inline
    //! into a large caller) into `row_avx512` and `row_avx2`, which enable the features.
    use super::{Gather, HALF, LANES};
    use crate::simd::x86 as simd;
    use std::arch::x86_64::*;

    /// 512-bit registers: 4-vectors by 128-bit loads and a transpose, single values by
    /// `vgatherdps`, partial tiles by masked loads and stores.
    pub(crate) struct Avx512;
    /// The same on 256-bit registers, two halves per tile.
    pub(crate) struct Avx2;

    /// Panics unless every index is in bounds (the gathers below do not check them): one
    /// vector compare, where a scalar fold would cost a compare and a move per lane.
    #[inline(always)]
    unsafe fn check_512(idx: &[u32; LANES], len: usize) {
        // SAFETY: `idx` is 16 readable `u32`; register operations otherwise.
        let out = unsafe {
            let v = _mm512_loadu_si512(idx.as_ptr() as *const _);
            let lim = _mm512_set1_epi32(len.min(u32::MAX as usize) as u32 as i32);
            _mm512_cmpge_epu32_mask(v, lim)
        };
        if out != 0 || len > u32::MAX as usize {
            out_of_bounds(idx, len);
        }
    }

    /// [`check_512`] on 256-bit registers: every lane is at most `len − 1`.
    #[inline(always)]
    unsafe fn check_256(idx: &[u32; LANES], len: usize) {
        if len == 0 || len > u32::MAX as usize {
            out_of_bounds(idx, len);
        }
        // SAFETY: as in `check_512`.
        let all = unsafe {
            let lim = _mm256_set1_epi32((len - 1) as u32 as i32);
            let mut all = -1;
            for h in 0..2 {
                let v = _mm256_loadu_si256(idx.as_ptr().add(8 * h) as *const _);
                let ok = _mm256_cmpeq_epi32(_mm256_max_epu32(v, lim), lim);
                all &= _mm256_movemask_epi8(ok);
            }
            all
        };
        if all != -1 {
            out_of_bounds(idx, len);
        }
    }

    #[cold]
    #[inline(never)]
    fn out_of_bounds(idx: &[u32], len: usize) -> ! {
        let max = idx.iter().fold(0, |m, &j| m.max(j));
        panic!("pair index {max} out of {len}");
    }

    /// Sixteen 4-vectors by 128-bit loads and a transpose ([`crate::simd`]), after the
    /// bounds check.
    #[inline(always)]
    unsafe fn gather4_512(a: &[[f32; 4]], idx: &[u32; LANES]) -> [[f32; LANES]; 4] {
        // SAFETY: as the caller's.
        unsafe { check_512(idx, a.len()) };
        let mut out = [[0.0_f32; LANES]; 4];
        // SAFETY: every index is below `a.len()` (checked above), so every load reads inside
        // `a`; the stores go to arrays of 16 lanes.
        unsafe {
            for (o, v) in out.iter_mut().zip(simd::load4x16(a.as_ptr(), idx)) {
                _mm512_storeu_ps(o.as_mut_ptr(), v);
            }
        }
        out
    }

    #[inline(always)]
    unsafe fn gather1_512(a: &[f32], idx: &[u32; LANES]) -> [f32; LANES] {
        // SAFETY: as the caller's.
        unsafe { check_512(idx, a.len()) };
        let mut out = [0.0_f32; LANES];
        // SAFETY: as in `gather4_512`.
        unsafe {
            let j = _mm512_loadu_si512(idx.as_ptr() as *const _);
            _mm512_storeu_ps(out.as_mut_ptr(), _mm512_i32gather_ps::<4>(j, a.as_ptr()));
        }
        out
    }

    /// [`gather4_512`] of two fields.
    #[inline(always)]
    #[allow(clippy::type_complexity)]
    unsafe fn gather4x2_512(
        a: &[[f32; 4]],
        b: &[[f32; 4]],
        idx: &[u32; LANES],
    ) -> ([[f32; LANES]; 4], [[f32; LANES]; 4]) {
        // SAFETY: as the caller's.
        unsafe { check_512(idx, a.len().min(b.len())) };
        let (mut oa, mut ob) = ([[0.0_f32; LANES]; 4], [[0.0_f32; LANES]; 4]);
        // SAFETY: as in `gather4_512`, for both fields.
        unsafe {
            let (ma, mb) = simd::load4x16x2(a.as_ptr(), b.as_ptr(), idx);
            for c in 0..4 {
                _mm512_storeu_ps(oa[c].as_mut_ptr(), ma[c]);
                _mm512_storeu_ps(ob[c].as_mut_ptr(), mb[c]);
            }
        }
        (oa, ob)
    }

    /// [`gather4_512`] in two halves of eight partners.
    #[inline(always)]
    unsafe fn gather4_256(a: &[[f32; 4]], idx: &[u32; LANES]) -> [[f32; LANES]; 4] {
        // SAFETY: as the caller's.
        unsafe { check_256(idx, a.len()) };
        let mut out = [[0.0_f32; LANES]; 4];
        // SAFETY: as in `gather4_512`.
        unsafe {
            for h in 0..2 {
                let m = simd::load4x8(a.as_ptr(), &idx[8 * h..]);
                for (o, v) in out.iter_mut().zip(m) {
                    _mm256_storeu_ps(o.as_mut_ptr().add(8 * h), v);
                }
            }
        }
        out
    }

    /// [`gather4x2_512`] in two halves of eight partners.
    #[inline(always)]
    #[allow(clippy::type_complexity)]
    unsafe fn gather4x2_256(
        a: &[[f32; 4]],
        b: &[[f32; 4]],
        idx: &[u32; LANES],
    ) -> ([[f32; LANES]; 4], [[f32; LANES]; 4]) {
        // SAFETY: as the caller's.
        unsafe { check_256(idx, a.len().min(b.len())) };
        let (mut oa, mut ob) = ([[0.0_f32; LANES]; 4], [[0.0_f32; LANES]; 4]);
        // SAFETY: as in `gather4_512`, for both fields.
        unsafe {
            for h in 0..2 {
                let (ma, mb) = simd::load4x8x2(a.as_ptr(), b.as_ptr(), &idx[8 * h..]);
                for c in 0..4 {
                    _mm256_storeu_ps(oa[c].as_mut_ptr().add(8 * h), ma[c]);
                    _mm256_storeu_ps(ob[c].as_mut_ptr().add(8 * h), mb[c]);
                }
            }
        }
        (oa, ob)
    }

    #[inline(always)]
    unsafe fn gather1_256(a: &[f32], idx: &[u32; LANES]) -> [f32; LANES] {
        // SAFETY: as the caller's.
        unsafe { check_256(idx, a.len()) };
        let mut out = [0.0_f32; LANES];
        // SAFETY: as in `gather4_512`.
        unsafe {
            for half in 0..2 {
                let j = _mm256_loadu_si256(idx.as_ptr().add(8 * half) as *const _);
                let g = _mm256_i32gather_ps::<4>(a.as_ptr(), j);
                _mm256_storeu_ps(out.as_mut_ptr().add(8 * half), g);
            }
        }
        out
    }

    /// The mask of the first `n` lanes (1 to 16).
    #[inline(always)]
    fn first(n: usize) -> u16 {
        assert!((1..=LANES).contains(&n));
        (u32::MAX >> (32 - n)) as u16
    }

    #[inline(always)]
    unsafe fn load_u32_512(src: &[u32], fill: u32) -> [u32; LANES] {
        let mut out = [0_u32; LANES];
        // SAFETY: the mask covers the first `src.len()` lanes only; masked lanes are not read.
        unsafe {
            let v = _mm512_mask_loadu_epi32(
                _mm512_set1_epi32(fill as i32),
                first(src.len()),
                src.as_ptr() as *const i32,
            );
            _mm512_storeu_si512(out.as_mut_ptr() as *mut _, v);
        }
        out
    }

    #[inline(always)]
    unsafe fn load_f32_512(src: &[f32]) -> [f32; LANES] {
        let mut out = [0.0_f32; LANES];
        // SAFETY: as in `load_u32_512`.
        unsafe {
            let v = _mm512_maskz_loadu_ps(first(src.len()), src.as_ptr());
            _mm512_storeu_ps(out.as_mut_ptr(), v);
        }
        out
    }

    #[inline(always)]
    unsafe fn store_f32_512(dst: &mut [f32], v: &[f32; LANES]) {
        // SAFETY: the mask covers the first `dst.len()` lanes only; masked lanes are not
        // written.
        unsafe {
            _mm512_mask_storeu_ps(
                dst.as_mut_ptr(),
                first(dst.len()),
                _mm512_loadu_ps(v.as_ptr()),
            )
        }
    }

    /// AVX2's masks: lane l of half `h` is on when `8h + l < n`.
    #[inline(always)]
    unsafe fn mask_256(n: usize, h: usize) -> __m256i {
        // SAFETY: register operations only; the caller runs where the CPU has them.
        unsafe {
            let lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
            let left = _mm256_set1_epi32(n as i32 - 8 * h as i32);
            _mm256_cmpgt_epi32(left, lanes)
        }
    }

    #[inline(always)]
    unsafe fn load_u32_256(src: &[u32], fill: u32) -> [u32; LANES] {
        let n = src.len();
        assert!((1..=LANES).contains(&n));
        let mut out = [fill; LANES];
        for h in 0..2 {
            // SAFETY: only the lanes below `n` are read (the mask); the addresses of the
            // others are never touched, so pointing past `src` is fine (`wrapping_add`).
            unsafe {
                let m = mask_256(n, h);
                let p = src.as_ptr().wrapping_add(8 * h) as *const i32;
                let v = _mm256_maskload_epi32(p, m);
                let keep = _mm256_loadu_si256(out.as_ptr().add(8 * h) as *const _);
                let v = _mm256_blendv_epi8(keep, v, m);
                _mm256_storeu_si256(out.as_mut_ptr().add(8 * h) as *mut _, v);
            }
        }
        out
    }

    #[inline(always)]
    unsafe fn load_f32_256(src: &[f32]) -> [f32; LANES] {
        let n = src.len();
        assert!((1..=LANES).contains(&n));
        let mut out = [0.0_f32; LANES];
        for h in 0..2 {
            // SAFETY: as in `load_u32_256`.
            unsafe {
                let v = _mm256_maskload_ps(src.as_ptr().wrapping_add(8 * h), mask_256(n, h));
                _mm256_storeu_ps(out.as_mut_ptr().add(8 * h), v);
            }
        }
        out
    }

    #[inline(always)]
    unsafe fn store_f32_256(dst: &mut [f32], v: &[f32; LANES]) {
        let n = dst.len();
        assert!((1..=LANES).contains(&n));
        for h in 0..2 {
            // SAFETY: only the lanes below `n` are written (the mask).
            unsafe {
                let x = _mm256_loadu_ps(v.as_ptr().add(8 * h));
                _mm256_maskstore_ps(dst.as_mut_ptr().wrapping_add(8 * h), mask_256(n, h), x);
            }
        }
    }

    /// [`check_256`] of a half tile.
    #[inline(always)]
    unsafe fn check_half(idx: &[u32; HALF], len: usize) {
        if len == 0 || len > u32::MAX as usize {
            out_of_bounds(idx, len);
        }
        // SAFETY: as in `check_512`.
        let all = unsafe {
            let lim = _mm256_set1_epi32((len - 1) as u32 as i32);
            let v = _mm256_loadu_si256(idx.as_ptr() as *const _);
            _mm256_movemask_epi8(_mm256_cmpeq_epi32(_mm256_max_epu32(v, lim), lim))
        };
        if all != -1 {
            out_of_bounds(idx, len);
        }
    }

    /// Eight 4-vectors of two fields by 128-bit loads and a transpose, after the bounds
    /// check (both instruction sets).
    #[inline(always)]
    #[allow(clippy::type_complexity)]
    unsafe fn gather4x2_half(
        a: &[[f32; 4]],
        b: &[[f32; 4]],
        idx: &[u32; HALF],
    ) -> ([[f32; HALF]; 4], [[f32; HALF]; 4]) {
        // SAFETY: as the caller's.
        unsafe { check_half(idx, a.len().min(b.len())) };
        let (mut oa, mut ob) = ([[0.0_f32; HALF]; 4], [[0.0_f32; HALF]; 4]);
        // SAFETY: as in `gather4_512`, for both fields.
        unsafe {
            let (ma, mb) = simd::load4x8x2(a.as_ptr(), b.as_ptr(), idx);
            for c in 0..4 {
                _mm256_storeu_ps(oa[c].as_mut_ptr(), ma[c]);
                _mm256_storeu_ps(ob[c].as_mut_ptr(), mb[c]);
            }
        }
        (oa, ob)
    }

    #[inline(always)]
    unsafe fn gather1_half(a: &[f32], idx: &[u32; HALF]) -> [f32; HALF] {
        // SAFETY: as the caller's.
        unsafe { check_half(idx, a.len()) };
        let mut out = [0.0_f32; HALF];
        // SAFETY: as in `gather4_512`.
        unsafe {
            let j = _mm256_loadu_si256(idx.as_ptr() as *const _);
            _mm256_storeu_ps(out.as_mut_ptr(), _mm256_i32gather_ps::<4>(a.as_ptr(), j));
        }
        out
    }

    /// The mask of the first `n` lanes (1 to 8) of a half tile.
    #[inline(always)]
    fn first_half(n: usize) -> u8 {
        assert!((1..=HALF).contains(&n));
        (u32::MAX >> (32 - n)) as u8
    }

    #[inline(always)]
    unsafe fn load_u32_half_512(src: &[u32], fill: u32) -> [u32; HALF] {
        let mut out = [0_u32; HALF];
        // SAFETY: the mask covers the first `src.len()` lanes only; masked lanes are not read.
        unsafe {
            let v = _mm256_mask_loadu_epi32(
                _mm256_set1_epi32(fill as i32),
                first_half(src.len()),
                src.as_ptr() as *const i32,
            );
            _mm256_storeu_si256(out.as_mut_ptr() as *mut _, v);
        }
        out
    }

    #[inline(always)]
    unsafe fn load_f32_half_512(src: &[f32]) -> [f32; HALF] {
        let mut out = [0.0_f32; HALF];
        // SAFETY: as in `load_u32_half_512`.
        unsafe {
            let v = _mm256_maskz_loadu_ps(first_half(src.len()), src.as_ptr());
            _mm256_storeu_ps(out.as_mut_ptr(), v);
        }
        out
    }

    #[inline(always)]
    unsafe fn store_f32_half_512(dst: &mut [f32], v: &[f32; HALF]) {
        // SAFETY: the mask covers the first `dst.len()` lanes only.
        unsafe {
            _mm256_mask_storeu_ps(
                dst.as_mut_ptr(),
                first_half(dst.len()),
                _mm256_loadu_ps(v.as_ptr()),
            )
        }
    }

    #[inline(always)]
    unsafe fn load_u32_half_256(src: &[u32], fill: u32) -> [u32; HALF] {
        let n = src.len();
        assert!((1..=HALF).contains(&n));
        let mut out = [0_u32; HALF];
        // SAFETY: only the lanes below `n` are read (the mask).
        unsafe {
            let m = mask_256(n, 0);
            let v = _mm256_maskload_epi32(src.as_ptr() as *const i32, m);
            let v = _mm256_blendv_epi8(_mm256_set1_epi32(fill as i32), v, m);
            _mm256_storeu_si256(out.as_mut_ptr() as *mut _, v);
        }
        out
    }

    #[inline(always)]
    unsafe fn load_f32_half_256(src: &[f32]) -> [f32; HALF] {
        let n = src.len();
        assert!((1..=HALF).contains(&n));
        let mut out = [0.0_f32; HALF];
        // SAFETY: as in `load_u32_half_256`.
        unsafe {
            let v = _mm256_maskload_ps(src.as_ptr(), mask_256(n, 0));
            _mm256_storeu_ps(out.as_mut_ptr(), v);
        }
        out
    }

    #[inline(always)]
    unsafe fn store_f32_half_256(dst: &mut [f32], v: &[f32; HALF]) {
        let n = dst.len();
        assert!((1..=HALF).contains(&n));
        // SAFETY: only the lanes below `n` are written (the mask).
        unsafe {
            let x = _mm256_loadu_ps(v.as_ptr());
            _mm256_maskstore_ps(dst.as_mut_ptr(), mask_256(n, 0), x);
        }
    }

    impl Gather for Avx512 {
        #[inline(always)]
        fn gather4(a: &[[f32; 4]], idx: &[u32; LANES]) -> [[f32; LANES]; 4] {
            // SAFETY: `Avx512` is only used by `row_avx512`, which runs where the CPU has
            // AVX-512F.
            unsafe { gather4_512(a, idx) }
        }
        #[inline(always)]
        fn gather4x2(
            a: &[[f32; 4]],
            b: &[[f32; 4]],
            idx: &[u32; LANES],
        ) -> ([[f32; LANES]; 4], [[f32; LANES]; 4]) {
            // SAFETY: as above.
            unsafe { gather4x2_512(a, b, idx) }
        }
        #[inline(always)]
        fn gather1(a: &[f32], idx: &[u32; LANES]) -> [f32; LANES] {
            // SAFETY: as above.
            unsafe { gather1_512(a, idx) }
        }
        #[inline(always)]
        fn load_u32(src: &[u32], fill: u32) -> [u32; LANES] {
            // SAFETY: as above.
            unsafe { load_u32_512(src, fill) }
        }
        #[inline(always)]
        fn load_f32(src: &[f32]) -> [f32; LANES] {
            // SAFETY: as above.
            unsafe { load_f32_512(src) }
        }
        #[inline(always)]
        fn store_f32(dst: &mut [f32], v: &[f32; LANES]) {
            // SAFETY: as above.
            unsafe { store_f32_512(dst, v) }
        }
        #[inline(always)]
        fn gather4x2_half(
            a: &[[f32; 4]],
            b: &[[f32; 4]],
            idx: &[u32; HALF],
        ) -> ([[f32; HALF]; 4], [[f32; HALF]; 4]) {
            // SAFETY: as above.
            unsafe { gather4x2_half(a, b, idx) }
        }
        #[inline(always)]
        fn gather1_half(a: &[f32], idx: &[u32; HALF]) -> [f32; HALF] {
            // SAFETY: as above.
            unsafe { gather1_half(a, idx) }
        }
        #[inline(always)]
        fn load_u32_half(src: &[u32], fill: u32) -> [u32; HALF] {
            // SAFETY: as above.
            unsafe { load_u32_half_512(src, fill) }
        }
        #[inline(always)]
        fn load_f32_half(src: &[f32]) -> [f32; HALF] {
            // SAFETY: as above.
            unsafe { load_f32_half_512(src) }
        }
        #[inline(always)]
        fn store_f32_half(dst: &mut [f32], v: &[f32; HALF]) {
            // SAFETY: as above.
            unsafe { store_f32_half_512(dst, v) }
        }
    }

    impl Gather for Avx2 {
        #[inline(always)]
        fn gather4(a: &[[f32; 4]], idx: &[u32; LANES]) -> [[f32; LANES]; 4] {
            // SAFETY: `Avx2` is only used by `row_avx2`, which runs where the CPU has AVX2.
            unsafe { gather4_256(a, idx) }
        }
        #[inline(always)]
        fn gather4x2(
            a: &[[f32; 4]],
            b: &[[f32; 4]],
            idx: &[u32; LANES],
        ) -> ([[f32; LANES]; 4], [[f32; LANES]; 4]) {
            // SAFETY: as above.
            unsafe { gather4x2_256(a, b, idx) }
        }
        #[inline(always)]
        fn gather1(a: &[f32], idx: &[u32; LANES]) -> [f32; LANES] {
            // SAFETY: as above.
            unsafe { gather1_256(a, idx) }
        }
        #[inline(always)]
        fn load_u32(src: &[u32], fill: u32) -> [u32; LANES] {
            // SAFETY: as above.
            unsafe { load_u32_256(src, fill) }
        }
        #[inline(always)]
        fn load_f32(src: &[f32]) -> [f32; LANES] {
            // SAFETY: as above.
            unsafe { load_f32_256(src) }
        }
        #[inline(always)]
        fn store_f32(dst: &mut [f32], v: &[f32; LANES]) {
            // SAFETY: as above.
            unsafe { store_f32_256(dst, v) }
        }
        #[inline(always)]
        fn gather4x2_half(
            a: &[[f32; 4]],
            b: &[[f32; 4]],
            idx: &[u32; HALF],
        ) -> ([[f32; HALF]; 4], [[f32; HALF]; 4]) {
            // SAFETY: as above.
            unsafe { gather4x2_half(a, b, idx) }
        }
        #[inline(always)]
        fn gather1_half(a: &[f32], idx: &[u32; HALF]) -> [f32; HALF] {
            // SAFETY: as above.
            unsafe { gather1_half(a, idx) }
        }
        #[inline(always)]
        fn load_u32_half(src: &[u32], fill: u32) -> [u32; HALF] {
            // SAFETY: as above.
            unsafe { load_u32_half_256(src, fill) }
        }
        #[inline(always)]
        fn load_f32_half(src: &[f32]) -> [f32; HALF] {
            // SAFETY: as above.
            unsafe { load_f32_half_256(src) }
        }
        #[inline(always)]
        fn store_f32_half(dst: &mut [f32], v: &[f32; HALF]) {
            // SAFETY: as above.
            unsafe { store_f32_half_256(dst, v) }
        }
    }
}

/// Row `i` of `r` with the instruction set of `loops` (`Scalar` runs the tiles with the
/// baseline set: the scalar reference is another function).
#[inline]
pub(crate) fn run<R: RowPass>(
    loops: PairLoops,
    r: &R,
    i: usize,
    gf: &mut [f32],
    gw: &mut [f32],
) -> R::Out {
    match loops {
        // SAFETY: `PairLoops::Avx512` and `Avx2` are only run where `supported` (the solver
        // checks when they are set), so the CPU has the features the functions enable.
        #[cfg(target_arch = "x86_64")]
        PairLoops::Avx512 => unsafe { row_avx512(r, i, gf, gw) },
        #[cfg(target_arch = "x86_64")]
        PairLoops::Avx2 => unsafe { row_avx2(r, i, gf, gw) },
        _ => r.row::<Plain>(i, gf, gw),
    }
}

/// The sum of the lane accumulators, in a fixed order.
#[inline(always)]
fn hsum(a: &[f32; LANES]) -> f32 {
    let mut h = [0.0_f32; 8];
    for l in 0..8 {
        h[l] = a[l] + a[l + 8];
    }
    let q = [h[0] + h[4], h[1] + h[5], h[2] + h[6], h[3] + h[7]];
    (q[0] + q[2]) + (q[1] + q[3])
}

/// A field of 16-byte vectors seen as four `f32` each (a `Vec3A`'s fourth lane is padding,
/// read and left unused).
trait Lanes4: Copy {
    fn as_lanes(a: &[Self]) -> &[[f32; 4]];
}

const _: () = assert!(std::mem::size_of::<Vec3A>() == 16 && std::mem::size_of::<Vec4>() == 16);

impl Lanes4 for Vec4 {
    #[inline(always)]
    fn as_lanes(a: &[Self]) -> &[[f32; 4]] {
        // SAFETY: `Vec4` is four `f32` (16 bytes, checked above), aligned at least as
        // `[f32; 4]`.
        unsafe { std::slice::from_raw_parts(a.as_ptr() as *const [f32; 4], a.len()) }
    }
}

impl Lanes4 for Vec3A {
    #[inline(always)]
    fn as_lanes(a: &[Self]) -> &[[f32; 4]] {
        // SAFETY: `Vec3A` is a 16-byte SIMD vector of four `f32` lanes (checked above), every
        // lane initialised, aligned to 16.
        unsafe { std::slice::from_raw_parts(a.as_ptr() as *const [f32; 4], a.len()) }
    }
}

/// A tile of `L` partners ([`LANES`], or [`HALF`] for a short last tile): their indices
/// (padded with the row itself) and packed fields.
struct Tile<const L: usize> {
    /// Partners in the tile (the rest is padding).
    n: usize,
    idx: [u32; L],
    x: [f32; L],
    y: [f32; L],
    z: [f32; L],
    w: [f32; L],
    /// Second packed vector (velocity and, in the force pass, `p/ρ²`).
    u: [f32; L],
    v: [f32; L],
    s: [f32; L],
    q: [f32; L],
    /// Partners' cut-off radii (per-particle kernels only).
    c: [f32; L],
    /// Kernel gradient factors of the pair cache (zero in the padding).
    g: [f32; L],
}

impl<const L: usize> Tile<L> {
    /// Gather partners `js` of row `i`: `a[j]`, `b[j]`, the cut-off when `cut`, and the cached
    /// gradients `gs` when `cached`.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn gather<G: Loads<L>, A: Lanes4, B: Lanes4>(
        i: usize,
        js: &[u32],
        a: &[A],
        b: &[B],
        cutoff: &[f32],
        cut: bool,
        gs: &[f32],
        cached: bool,
    ) -> Self {
        let n = js.len();
        let idx = G::tile_load_u32(js, i as u32);
        // A full tile's gathers read the indices from the list itself: read out of the
        // register `idx` they would cost an extract per lane.
        let at: &[u32; L] = match js.try_into() {
            Ok(full) => full,
            Err(_) => &idx,
        };
        let g = if cached {
            G::tile_load_f32(gs)
        } else {
            [0.0; L]
        };
        let ([x, y, z, w], [u, v, s, q]) = G::tile_gather4x2(A::as_lanes(a), B::as_lanes(b), at);
        let c = if cut {
            G::tile_gather1(cutoff, at)
        } else {
            [0.0; L]
        };
        Tile {
            n,
            idx,
            x,
            y,
            z,
            w,
            u,
            v,
            s,
            q,
            c,
            g,
        }
    }
}

/// Kernel-summation density of a row (fills the pair cache): [`super::forces::summation_density`]
/// in tiles.
pub(crate) struct Summation<'a, P> {
    /// Pair kernel.
    pub k: P,
    /// Kernel kind (for the self-contribution).
    pub kind: KernelKind,
    /// Particle mass.
    pub mass: f32,
    /// Positions (and densities), packed.
    pub xr: &'a [Vec4],
    /// Cut-offs and partners.
    pub support: Support<'a>,
}

impl<P: PairKernel> Summation<'_, P> {
    #[inline(always)]
    fn list<G: Gather>(
        &self,
        i: usize,
        xi: Vec4,
        ci: f32,
        js: &[u32],
        gs: &mut [f32],
        acc: &mut [f32; LANES],
    ) {
        // Kept gradients (`gs` empty otherwise): one slice per tile.
        let mut gcs = gs.chunks_mut(LANES);
        for jc in js.chunks(LANES) {
            let gc = gcs.next().unwrap_or_default();
            if jc.len() <= HALF {
                self.tile::<G, HALF>(i, xi, ci, jc, gc, acc);
            } else {
                self.tile::<G, LANES>(i, xi, ci, jc, gc, acc);
            }
        }
    }

    /// One tile of `L` lanes, summed into the first `L` accumulators.
    #[inline(always)]
    fn tile<G: Loads<L>, const L: usize>(
        &self,
        i: usize,
        xi: Vec4,
        ci: f32,
        jc: &[u32],
        gc: &mut [f32],
        acc: &mut [f32; LANES],
    ) {
        let cutoff = self.support.cutoff;
        let t = Tile::<L>::gather::<G, _, _>(
            i,
            jc,
            self.xr,
            self.xr,
            cutoff,
            P::PER_PARTICLE,
            gc,
            false,
        );
        let mut g = [0.0_f32; L];
        for l in 0..L {
            let (rx, ry, rz) = (xi.x - t.x[l], xi.y - t.y[l], xi.z - t.z[l]);
            let r = ((rx * rx + ry * ry) + rz * rz).sqrt();
            let (w, dw) = self.k.w_dw(r, ci, t.c[l]);
            let live = l < t.n;
            g[l] = if live && r > 0.0 { dw / r } else { 0.0 };
            acc[l] += if live { w } else { 0.0 };
        }
        if P::KEEPS_GRADIENTS {
            G::tile_store_f32(gc, &g);
        }
    }
}

impl<P: PairKernel> RowPass for Summation<'_, P> {
    type Out = f32;
    #[inline(always)]
    fn row<G: Gather>(&self, i: usize, gf: &mut [f32], gw: &mut [f32]) -> f32 {
        let (xi, ci) = (self.xr[i], self.support.cutoff[i]);
        let lists = self.support.lists;
        let mut acc = [0.0_f32; LANES];
        self.list::<G>(i, xi, ci, lists.fluid.row(i), gf, &mut acc);
        self.list::<G>(i, xi, ci, lists.walls.row(i), gw, &mut acc);
        self.mass * (self_weight(self.kind, ci) + hsum(&acc))
    }
}

/// The continuity equation's rate of a row with the density term of `D`:
/// [`super::forces::density_rate`] in tiles (`CACHED`: the gradients are read from the pair
/// cache instead of evaluated and stored).
pub(crate) struct DensityRate<'a, P, D, const CACHED: bool> {
    /// Pair kernel.
    pub k: P,
    /// Density diffusion form (or the Riemann term).
    pub diffusion: D,
    /// Particle mass.
    pub mass: f32,
    /// `δ·c0`.
    pub dc: f32,
    /// What the pass reads.
    pub c: Continuity<'a>,
}

impl<P: PairKernel, D: Diffusion, const CACHED: bool> DensityRate<'_, P, D, CACHED> {
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn list<G: Gather, const DIFFUSE: bool>(
        &self,
        i: usize,
        xi: Vec4,
        vi: Vec3A,
        ci: f32,
        drow: D::Row,
        js: &[u32],
        gs: &mut [f32],
        acc: &mut [f32; LANES],
    ) {
        // The gradients are read (`CACHED`), or evaluated and stored, only where the kernel
        // keeps them (`gs` is empty otherwise): one slice per tile.
        let mut gcs = gs.chunks_mut(LANES);
        for jc in js.chunks(LANES) {
            let gc = gcs.next().unwrap_or_default();
            if jc.len() <= HALF {
                self.tile::<G, HALF, DIFFUSE>(i, xi, vi, ci, drow, jc, gc, acc);
            } else {
                self.tile::<G, LANES, DIFFUSE>(i, xi, vi, ci, drow, jc, gc, acc);
            }
        }
    }

    /// One tile of `L` lanes, summed into the first `L` accumulators.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn tile<G: Loads<L>, const L: usize, const DIFFUSE: bool>(
        &self,
        i: usize,
        xi: Vec4,
        vi: Vec3A,
        ci: f32,
        drow: D::Row,
        jc: &[u32],
        gc: &mut [f32],
        acc: &mut [f32; LANES],
    ) {
        let c = &self.c;
        let m = self.mass;
        let (read, store) = (CACHED && P::KEEPS_GRADIENTS, !CACHED && P::KEEPS_GRADIENTS);
        let t =
            Tile::<L>::gather::<G, _, _>(i, jc, c.xr, c.vel, c.cutoff, P::PER_PARTICLE, gc, read);
        let mut g = [0.0_f32; L];
        for l in 0..L {
            let (rx, ry, rz) = (xi.x - t.x[l], xi.y - t.y[l], xi.z - t.z[l]);
            let live = l < t.n;
            let gij = if read {
                t.g[l]
            } else {
                let r2 = (rx * rx + ry * ry) + rz * rz;
                let r = r2.sqrt();
                let gij = self.k.dw(r, ci, t.c[l]) / r;
                // Coincident points: no well-defined gradient.
                if live && r2 > 0.0 { gij } else { 0.0 }
            };
            g[l] = gij;
            let dv = ((vi.x - t.u[l]) * rx + (vi.y - t.v[l]) * ry) + (vi.z - t.s[l]) * rz;
            let mut term = pair::continuity(m, dv, gij);
            if DIFFUSE {
                let h = self.k.h(ci, || t.c[l]);
                let j = t.idx[l] as usize;
                let x_ji = [-rx, -ry, -rz];
                term += self
                    .diffusion
                    .term3(drow, i, j, xi.w, t.w[l], x_ji, gij, h, self.dc, m);
            }
            acc[l] += if live { term } else { 0.0 };
        }
        if store {
            G::tile_store_f32(gc, &g);
        }
    }
}

impl<P: PairKernel, D: Diffusion, const CACHED: bool> RowPass for DensityRate<'_, P, D, CACHED> {
    type Out = f32;
    #[inline(always)]
    fn row<G: Gather>(&self, i: usize, gf: &mut [f32], gw: &mut [f32]) -> f32 {
        let c = &self.c;
        let (xi, vi, ci) = (c.xr[i], c.vel[i], c.cutoff[i]);
        let drow = self.diffusion.row(i, xi.w);
        let mut acc = [0.0_f32; LANES];
        let (fluid, walls) = (c.lists.fluid.row(i), c.lists.walls.row(i));
        if D::ON {
            self.list::<G, true>(i, xi, vi, ci, drow, fluid, gf, &mut acc);
        } else {
            self.list::<G, false>(i, xi, vi, ci, drow, fluid, gf, &mut acc);
        }
        if D::ON && D::WALLS {
            self.list::<G, true>(i, xi, vi, ci, drow, walls, gw, &mut acc);
        } else {
            self.list::<G, false>(i, xi, vi, ci, drow, walls, gw, &mut acc);
        }
        hsum(&acc)
    }
}

/// The momentum equation of a row, gravity left out: [`super::forces::fluid_forces`]'s pair
/// sum in tiles (δ-SPH's pair pressure, or the Riemann solver's when `RIEMANN`).
pub(crate) struct Forces<'a, P, const RIEMANN: bool> {
    /// Pair kernel.
    pub k: P,
    /// Particle mass.
    pub mass: f32,
    /// ρ0.
    pub rho0: f32,
    /// c0.
    pub c0: f32,
    /// Artificial viscosity α.
    pub alpha: f32,
    /// Kinematic viscosity ν.
    pub nu: f32,
    /// Packed fields.
    pub packed: &'a Packed,
    /// Cut-off radii.
    pub cutoff: &'a [f32],
    /// Partners.
    pub lists: Partners<'a>,
    /// Kernel gradient factors of the fluid partners (pair cache; empty, and evaluated
    /// afresh, where the kernel does not keep them).
    pub gf: &'a [f32],
    /// Kernel gradient factors of the wall partners.
    pub gw: &'a [f32],
}

impl<P: PairKernel, const RIEMANN: bool> Forces<'_, P, RIEMANN> {
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn list<G: Gather, const MIRRORED: bool, const VISCOUS: bool>(
        &self,
        i: usize,
        xi: Vec4,
        vi: Vec4,
        ci: f32,
        js: &[u32],
        gs: &[f32],
        acc: &mut [[f32; LANES]; 3],
    ) {
        let mut gcs = gs.chunks(LANES);
        for jc in js.chunks(LANES) {
            let gc = gcs.next().unwrap_or_default();
            if jc.len() <= HALF {
                self.tile::<G, HALF, MIRRORED, VISCOUS>(i, xi, vi, ci, jc, gc, acc);
            } else {
                self.tile::<G, LANES, MIRRORED, VISCOUS>(i, xi, vi, ci, jc, gc, acc);
            }
        }
    }

    /// One tile of `L` lanes, summed into the first `L` accumulators.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn tile<G: Loads<L>, const L: usize, const MIRRORED: bool, const VISCOUS: bool>(
        &self,
        i: usize,
        xi: Vec4,
        vi: Vec4,
        ci: f32,
        jc: &[u32],
        gc: &[f32],
        acc: &mut [[f32; LANES]; 3],
    ) {
        let (m, rho0, c0, alpha, nu) = (self.mass, self.rho0, self.c0, self.alpha, self.nu);
        let (xr, vp) = (&self.packed.xr[..], &self.packed.vp[..]);
        let (rhoi, pi_term) = (xi.w, vi.w);
        let read = P::KEEPS_GRADIENTS;
        let t = Tile::<L>::gather::<G, _, _>(i, jc, xr, vp, self.cutoff, P::PER_PARTICLE, gc, read);
        for l in 0..L {
            let (rx, ry, rz) = (xi.x - t.x[l], xi.y - t.y[l], xi.z - t.z[l]);
            let r2 = (rx * rx + ry * ry) + rz * rz;
            // Zero for coincident points and in the padding (the row itself); evaluated
            // as the density pass did, so bitwise the factor it would have kept.
            let gij = if read {
                t.g[l]
            } else {
                let r = r2.sqrt();
                let gij = self.k.dw(r, ci, t.c[l]) / r;
                if r2 > 0.0 { gij } else { 0.0 }
            };
            let (gx, gy, gz) = (rx * gij, ry * gij, rz * gij);
            let rhoj = t.w[l];
            // A wall partner's `vp` holds its normal n: it moves as i's mirror image in n
            // (see `forces::fluid_forces`).
            let sn = if MIRRORED {
                2.0 * ((vi.x * t.u[l] + vi.y * t.v[l]) + vi.z * t.s[l])
            } else {
                0.0
            };
            let (wx, wy, wz) = if MIRRORED {
                (t.u[l] * sn, t.v[l] * sn, t.s[l] * sn)
            } else {
                (vi.x - t.u[l], vi.y - t.v[l], vi.z - t.s[l])
            };
            let q = pair::Pair {
                rhoi,
                rhoj,
                pi_term,
                pj_term: t.q[l],
                r2,
                vr: (wx * rx + wy * ry) + wz * rz,
                h: self.k.h(ci, || t.c[l]),
            };
            let (mut fx, mut fy, mut fz) = if RIEMANN && MIRRORED {
                let pij = pair::pressure_sum(q);
                let rg = r2.sqrt() * gij;
                let (fp, fd) = super::zhang2017::wall_terms(m, pij, sn, rhoi, rhoj, rg, rho0, c0);
                (
                    -(gx * fp + t.u[l] * fd),
                    -(gy * fp + t.v[l] * fd),
                    -(gz * fp + t.s[l] * fd),
                )
            } else {
                let coef = if RIEMANN {
                    super::zhang2017::pair_coefficient(q, rho0, c0)
                } else {
                    pair::delta_sph(q, alpha, c0)
                };
                let f = m * coef;
                (-(gx * f), -(gy * f), -(gz * f))
            };
            if VISCOUS {
                let xg = (rx * gx + ry * gy) + rz * gz;
                let s = pair::laminar(m, nu, rhoi, rhoj, xg, r2, q.h);
                fx += wx * s;
                fy += wy * s;
                fz += wz * s;
            }
            let live = l < t.n;
            acc[0][l] += if live { fx } else { 0.0 };
            acc[1][l] += if live { fy } else { 0.0 };
            acc[2][l] += if live { fz } else { 0.0 };
        }
    }
}

impl<P: PairKernel, const RIEMANN: bool> RowPass for Forces<'_, P, RIEMANN> {
    type Out = Vec3A;
    #[inline(always)]
    fn row<G: Gather>(&self, i: usize, _: &mut [f32], _: &mut [f32]) -> Vec3A {
        let (xi, vi, ci) = (self.packed.xr[i], self.packed.vp[i], self.cutoff[i]);
        let mut acc = [[0.0_f32; LANES]; 3];
        let (fluid, walls) = (self.lists.fluid, self.lists.walls);
        let (fs, ws) = (fluid.offsets()[i] as usize, walls.offsets()[i] as usize);
        let (fj, wj) = (fluid.row(i), walls.row(i));
        let (fg, wg) = if P::KEEPS_GRADIENTS {
            (&self.gf[fs..fs + fj.len()], &self.gw[ws..ws + wj.len()])
        } else {
            (&[][..], &[][..])
        };
        let viscous = self.nu > 0.0;
        if viscous {
            self.list::<G, false, true>(i, xi, vi, ci, fj, fg, &mut acc);
        } else {
            self.list::<G, false, false>(i, xi, vi, ci, fj, fg, &mut acc);
        }
        // Walls: mirrored, and their laminar viscosity (no slip) is `forces::wall_viscosity`.
        self.list::<G, true, false>(i, xi, vi, ci, wj, wg, &mut acc);
        Vec3A::new(hsum(&acc[0]), hsum(&acc[1]), hsum(&acc[2]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every instruction set's gathers, masked loads and stores equal the lane-by-lane ones,
    /// for every tile length.
    fn same_as_plain<G: Gather>() {
        let a: Vec<[f32; 4]> = (0..100)
            .map(|k| std::array::from_fn(|c| (4 * k + c) as f32 * 0.5))
            .collect();
        let flat: Vec<f32> = (0..100).map(|k| k as f32 * 0.25).collect();
        let all: Vec<u32> = (0..LANES as u32).map(|l| (37 * l + 11) % 100).collect();
        for n in 1..=LANES {
            let js = &all[..n];
            let idx = Plain::load_u32(js, 7);
            assert_eq!(G::load_u32(js, 7), idx, "n = {n}");
            assert_eq!(&idx[..n], js);
            assert!(idx[n..].iter().all(|&j| j == 7));
            assert_eq!(G::gather4(&a, &idx), Plain::gather4(&a, &idx), "n = {n}");
            let b: Vec<[f32; 4]> = a.iter().map(|p| p.map(|c| -c)).collect();
            let two = (Plain::gather4(&a, &idx), Plain::gather4(&b, &idx));
            assert_eq!(G::gather4x2(&a, &b, &idx), two, "n = {n}");
            assert_eq!(
                G::gather1(&flat, &idx),
                Plain::gather1(&flat, &idx),
                "n = {n}"
            );
            let src = &flat[3..3 + n];
            assert_eq!(G::load_f32(src), Plain::load_f32(src), "n = {n}");
            let v: [f32; LANES] = std::array::from_fn(|l| l as f32 + 1.0);
            let (mut d1, mut d2) = (vec![-1.0; n + 2], vec![-1.0; n + 2]);
            G::store_f32(&mut d1[1..1 + n], &v);
            Plain::store_f32(&mut d2[1..1 + n], &v);
            assert_eq!(d1, d2, "n = {n}");
            assert_eq!(d1[0], -1.0);
            assert_eq!(d1[n + 1], -1.0);
            if n <= HALF {
                same_half_as_plain::<G>(&a, &flat, js);
            }
        }
    }

    /// The half tile's loads equal the lane-by-lane ones (1 to 8 entries).
    fn same_half_as_plain<G: Gather>(a: &[[f32; 4]], flat: &[f32], js: &[u32]) {
        let n = js.len();
        let idx = G::load_u32_half(js, 7);
        assert_eq!(idx, Plain::load_u32_half(js, 7), "n = {n}");
        assert_eq!(&idx[..n], js);
        assert!(idx[n..].iter().all(|&j| j == 7));
        let b: Vec<[f32; 4]> = a.iter().map(|p| p.map(|c| -c)).collect();
        assert_eq!(
            G::gather4x2_half(a, &b, &idx),
            Plain::gather4x2_half(a, &b, &idx),
            "n = {n}"
        );
        assert_eq!(G::gather1_half(flat, &idx), Plain::gather1_half(flat, &idx));
        let src = &flat[3..3 + n];
        assert_eq!(G::load_f32_half(src), Plain::load_f32_half(src), "n = {n}");
        assert!(G::load_f32_half(src)[n..].iter().all(|&x| x == 0.0));
        let v: [f32; HALF] = std::array::from_fn(|l| l as f32 + 1.0);
        let (mut d1, mut d2) = (vec![-1.0; n + 2], vec![-1.0; n + 2]);
        G::store_f32_half(&mut d1[1..1 + n], &v);
        Plain::store_f32_half(&mut d2[1..1 + n], &v);
        assert_eq!(d1, d2, "n = {n}");
        assert_eq!((d1[0], d1[n + 1]), (-1.0, -1.0));
    }

    /// Run the check `$f::<G>` for every `Gather` this CPU has, each with its instruction
    /// set enabled, as the solver runs them.
    macro_rules! on_every_gather {
        ($f:ident) => {{
            $f::<Plain>();
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
                fn avx512() {
                    $f::<x86::Avx512>();
                }
                #[target_feature(enable = "avx2,fma")]
                fn avx2() {
                    $f::<x86::Avx2>();
                }
                if PairLoops::Avx512.supported() {
                    // SAFETY: the CPU has the features (checked).
                    unsafe { avx512() };
                }
                if PairLoops::Avx2.supported() {
                    // SAFETY: as above.
                    unsafe { avx2() };
                }
            }
        }};
    }

    #[test]
    fn gathers_and_masked_loads_equal_the_lane_by_lane_ones() {
        on_every_gather!(same_as_plain);
    }

    /// Every instruction set's gathers refuse an index past the field, in any lane, and
    /// accept the last one.
    fn refuses_out_of_bounds<G: Gather>() {
        let a = vec![[1.0_f32; 4]; 40];
        let flat = vec![1.0_f32; 40];
        for lane in 0..LANES {
            for (bad, refused) in [(39, false), (40, true), (u32::MAX, true)] {
                let mut idx = [3_u32; LANES];
                idx[lane] = bad;
                let g4 = std::panic::catch_unwind(|| G::gather4(&a, &idx)).is_err();
                let g42 = std::panic::catch_unwind(|| G::gather4x2(&a, &a, &idx)).is_err();
                assert_eq!(g42, refused, "lane {lane}, index {bad}");
                let g1 = std::panic::catch_unwind(|| G::gather1(&flat, &idx)).is_err();
                assert_eq!((g4, g1), (refused, refused), "lane {lane}, index {bad}");
                if lane < HALF {
                    let mut half = [3_u32; HALF];
                    half[lane] = bad;
                    let h42 = std::panic::catch_unwind(|| G::gather4x2_half(&a, &a, &half));
                    let h1 = std::panic::catch_unwind(|| G::gather1_half(&flat, &half));
                    assert_eq!(h42.is_err(), refused, "half, lane {lane}, index {bad}");
                    assert_eq!(h1.is_err(), refused, "half, lane {lane}, index {bad}");
                }
            }
        }
    }

    #[test]
    fn gathers_refuse_indices_out_of_bounds() {
        on_every_gather!(refuses_out_of_bounds);
    }

    #[test]
    fn the_fallback_is_the_scalar_reference_and_names_round_trip() {
        for l in PairLoops::ALL {
            assert_eq!(PairLoops::from_name(l.name()), Some(l));
        }
        assert!(PairLoops::detect().supported());
        assert_ne!(PairLoops::detect(), PairLoops::Sse2);
    }
}
