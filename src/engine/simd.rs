//! Vector loads shared by the neighbour filters and the pair loops: sixteen 16-byte records
//! (a position with a fourth lane, a packed field) at scattered indices, loaded by 128-bit
//! loads and transposed in registers so that lane `l` of output `c` is component `c` of
//! record `l`. Gather instructions are slower on the CPUs measured (see `benches/NOTES.md`).
//!
//! Every function is `unsafe` and `#[inline(always)]`: it uses AVX-512F (or AVX2) and must
//! be inlined into a caller that enables those features and runs only where the CPU has
//! them (a `#[target_feature]` function would not be inlined into a large caller).

#[cfg(target_arch = "x86_64")]
pub(crate) mod x86 {
    use std::arch::x86_64::*;

    /// The mask of the first `count` lanes (0 to 16).
    #[inline(always)]
    pub(crate) fn first(count: usize) -> __mmask16 {
        debug_assert!(count <= 16);
        ((1u32 << count) - 1) as u16
    }

    /// The 4 × 4 transpose inside each 128-bit block of `m` (four registers of four
    /// records): lane `4k + r` of output `c` is component `c` of block `k` of input `r`.
    ///
    /// # Safety
    /// AVX-512F.
    #[inline(always)]
    pub(crate) unsafe fn transpose_512(m: [__m512; 4]) -> [__m512; 4] {
        // SAFETY: register operations only; the caller runs where the CPU has them.
        unsafe {
            let t0 = _mm512_unpacklo_ps(m[0], m[1]);
            let t1 = _mm512_unpackhi_ps(m[0], m[1]);
            let t2 = _mm512_unpacklo_ps(m[2], m[3]);
            let t3 = _mm512_unpackhi_ps(m[2], m[3]);
            let pd = _mm512_castps_pd;
            let ps = _mm512_castpd_ps;
            [
                ps(_mm512_unpacklo_pd(pd(t0), pd(t2))),
                ps(_mm512_unpackhi_pd(pd(t0), pd(t2))),
                ps(_mm512_unpacklo_pd(pd(t1), pd(t3))),
                ps(_mm512_unpackhi_pd(pd(t1), pd(t3))),
            ]
        }
    }

    /// Records `at[0..16]` of `base`, transposed: output `c` holds component `c` of the
    /// sixteen records. Register `r` takes the records `r, 4 + r, 8 + r, 12 + r`, so that
    /// after [`transpose_512`] lane `l` holds record `l`. The indices are read from memory
    /// one by one: a caller whose indices sit in a list should pass the list itself (read
    /// out of a vector register they would cost an extract per lane).
    ///
    /// # Safety
    /// AVX-512F; every `at[l]` indexes a record of four readable `f32` at `base`.
    #[inline(always)]
    pub(crate) unsafe fn load4x16(base: *const [f32; 4], at: &[u32; 16]) -> [__m512; 4] {
        // SAFETY: the records are readable (the caller's); register operations otherwise.
        unsafe {
            let p = |l: usize| base.add(at[l] as usize) as *const f32;
            // No closures around the intrinsics: a closure does not inherit the caller's
            // target features, and the intrinsics would be called out of line.
            let mut m = [_mm512_setzero_ps(); 4];
            for (r, m) in m.iter_mut().enumerate() {
                let v = _mm512_castps128_ps512(_mm_loadu_ps(p(r)));
                let v = _mm512_insertf32x4::<1>(v, _mm_loadu_ps(p(4 + r)));
                let v = _mm512_insertf32x4::<2>(v, _mm_loadu_ps(p(8 + r)));
                *m = _mm512_insertf32x4::<3>(v, _mm_loadu_ps(p(12 + r)));
            }
            transpose_512(m)
        }
    }

    /// [`load4x16`] of two fields at the same indices: each index is read and scaled once
    /// for both loads (with two separate calls the compiler keeps sixteen scaled indices
    /// live, runs out of registers and extracts half of them from a vector again).
    ///
    /// # Safety
    /// As [`load4x16`], for both `a` and `b`.
    #[inline(always)]
    pub(crate) unsafe fn load4x16x2(
        a: *const [f32; 4],
        b: *const [f32; 4],
        at: &[u32; 16],
    ) -> ([__m512; 4], [__m512; 4]) {
        // SAFETY: as in `load4x16`.
        unsafe {
            let mut ma = [_mm512_setzero_ps(); 4];
            let mut mb = [_mm512_setzero_ps(); 4];
            for r in 0..4 {
                let mut va = _mm512_setzero_ps();
                let mut vb = _mm512_setzero_ps();
                for k in 0..4 {
                    let j = at[4 * k + r] as usize;
                    let xa = _mm_loadu_ps(a.add(j) as *const f32);
                    let xb = _mm_loadu_ps(b.add(j) as *const f32);
                    (va, vb) = match k {
                        0 => (_mm512_castps128_ps512(xa), _mm512_castps128_ps512(xb)),
                        1 => (
                            _mm512_insertf32x4::<1>(va, xa),
                            _mm512_insertf32x4::<1>(vb, xb),
                        ),
                        2 => (
                            _mm512_insertf32x4::<2>(va, xa),
                            _mm512_insertf32x4::<2>(vb, xb),
                        ),
                        _ => (
                            _mm512_insertf32x4::<3>(va, xa),
                            _mm512_insertf32x4::<3>(vb, xb),
                        ),
                    };
                }
                ma[r] = va;
                mb[r] = vb;
            }
            (transpose_512(ma), transpose_512(mb))
        }
    }

    /// [`transpose_512`] on 256-bit registers.
    ///
    /// # Safety
    /// AVX.
    #[inline(always)]
    pub(crate) unsafe fn transpose_256(m: [__m256; 4]) -> [__m256; 4] {
        // SAFETY: register operations only; the caller runs where the CPU has them.
        unsafe {
            let t0 = _mm256_unpacklo_ps(m[0], m[1]);
            let t1 = _mm256_unpackhi_ps(m[0], m[1]);
            let t2 = _mm256_unpacklo_ps(m[2], m[3]);
            let t3 = _mm256_unpackhi_ps(m[2], m[3]);
            let pd = _mm256_castps_pd;
            let ps = _mm256_castpd_ps;
            [
                ps(_mm256_unpacklo_pd(pd(t0), pd(t2))),
                ps(_mm256_unpackhi_pd(pd(t0), pd(t2))),
                ps(_mm256_unpacklo_pd(pd(t1), pd(t3))),
                ps(_mm256_unpackhi_pd(pd(t1), pd(t3))),
            ]
        }
    }

    /// [`load4x16x2`] on 256-bit registers: records `at[0..8]` of two fields.
    ///
    /// # Safety
    /// AVX; as [`load4x16`] for eight indices, for both `a` and `b`.
    #[inline(always)]
    pub(crate) unsafe fn load4x8x2(
        a: *const [f32; 4],
        b: *const [f32; 4],
        at: &[u32],
    ) -> ([__m256; 4], [__m256; 4]) {
        debug_assert!(at.len() >= 8);
        // SAFETY: as in `load4x16`.
        unsafe {
            let mut ma = [_mm256_setzero_ps(); 4];
            let mut mb = [_mm256_setzero_ps(); 4];
            for r in 0..4 {
                let (j0, j1) = (
                    *at.get_unchecked(r) as usize,
                    *at.get_unchecked(4 + r) as usize,
                );
                let va = _mm256_castps128_ps256(_mm_loadu_ps(a.add(j0) as *const f32));
                let vb = _mm256_castps128_ps256(_mm_loadu_ps(b.add(j0) as *const f32));
                ma[r] = _mm256_insertf128_ps::<1>(va, _mm_loadu_ps(a.add(j1) as *const f32));
                mb[r] = _mm256_insertf128_ps::<1>(vb, _mm_loadu_ps(b.add(j1) as *const f32));
            }
            (transpose_256(ma), transpose_256(mb))
        }
    }

    /// [`load4x16`] on 256-bit registers: records `at[0..8]`.
    ///
    /// # Safety
    /// AVX; as [`load4x16`] for eight indices.
    #[inline(always)]
    pub(crate) unsafe fn load4x8(base: *const [f32; 4], at: &[u32]) -> [__m256; 4] {
        debug_assert!(at.len() >= 8);
        // SAFETY: as in `load4x16`.
        unsafe {
            let p = |l: usize| base.add(*at.get_unchecked(l) as usize) as *const f32;
            let mut m = [_mm256_setzero_ps(); 4];
            for (r, m) in m.iter_mut().enumerate() {
                let v = _mm256_castps128_ps256(_mm_loadu_ps(p(r)));
                *m = _mm256_insertf128_ps::<1>(v, _mm_loadu_ps(p(4 + r)));
            }
            transpose_256(m)
        }
    }
}
