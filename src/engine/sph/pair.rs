//! The pair vocabulary of the passes, and the pair terms every scheme shares, each written once.
//!
//! The vocabulary: the pair kernels of eq. (1), the fields and partners a pass reads, the pair
//! cache, the packed fields, the choice of loops. Nothing here imports a pass, a scheme or a
//! diffusion form: this module is a leaf of `sph`. A scheme's own pair terms live in its file
//! ([`super::zhang2017`]), a diffusion form's in its paper's ([`super::diffusion`]).
//!
//! The terms: the scalar reference loops of [`super::forces`] and the tiled loops of
//! [`super::tiles`] both call them, and keep only the gathering, the masking and their
//! summation order. Each is plain `f32` arithmetic on one pair, so that in the tiled loops the
//! compiler vectorises it across the lanes; `#[inline(always)]` keeps it free.

use super::kernel::{CubicSpline, Kernel, KernelKind, WendlandC2};
use crate::neighbors::NeighborLists;
use glam::{Vec3A, Vec4};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Which implementation of the pair loops runs (density, continuity and force passes).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PairLoops {
    /// The scalar reference: one pair after the other.
    Scalar,
    /// Tiles with the baseline instruction set (SSE2 on x86-64, 4 lanes per instruction).
    Sse2,
    /// Tiles with AVX2 and FMA (8 lanes).
    Avx2,
    /// Tiles with AVX-512F (16 lanes).
    Avx512,
}

impl PairLoops {
    /// Every implementation, in the order reports list them.
    pub const ALL: [PairLoops; 4] = [
        PairLoops::Scalar,
        PairLoops::Sse2,
        PairLoops::Avx2,
        PairLoops::Avx512,
    ];

    /// The fastest implementation this CPU supports.
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("avx512vl")
                && std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                return PairLoops::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                return PairLoops::Avx2;
            }
        }
        // The baseline tiles are slower than the scalar loops (4 lanes do not pay for the
        // transposition); they stay as the portable form of the tiles.
        PairLoops::Scalar
    }

    /// Whether this CPU can run it.
    pub fn supported(self) -> bool {
        match self {
            PairLoops::Scalar | PairLoops::Sse2 => true,
            PairLoops::Avx2 => matches!(Self::detect(), PairLoops::Avx2 | PairLoops::Avx512),
            PairLoops::Avx512 => Self::detect() == PairLoops::Avx512,
        }
    }

    /// Name for flags and reports.
    pub fn name(self) -> &'static str {
        match self {
            PairLoops::Scalar => "scalar",
            PairLoops::Sse2 => "sse2",
            PairLoops::Avx2 => "avx2",
            PairLoops::Avx512 => "avx512",
        }
    }

    /// Parse a name.
    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|l| l.name() == s)
    }
}

impl Default for PairLoops {
    fn default() -> Self {
        Self::detect()
    }
}

impl std::fmt::Display for PairLoops {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A kernel evaluated for a pair, given both cut-off radii.
pub trait PairKernel: Copy + Send + Sync {
    /// Whether the kernel reads the partner's cut-off (per-particle radii): the tiled loops
    /// gather it only then.
    const PER_PARTICLE: bool;
    /// Whether the tiled passes keep each pair's kernel gradient factor in the
    /// [`PairCache`] from the pass that evaluates it to the passes that read it. A uniform
    /// kernel's factor is evaluated afresh in every pass instead: a square root, a division
    /// and a polynomial per lane cost about what storing and streaming back four bytes per
    /// pair cost, and the cache was a quarter of rcut's memory at 1M particles. The
    /// symmetrised kernel's factor costs two kernel evaluations, so it is kept (evaluated,
    /// knn's force-density phase ran 1.1–1.24× slower; `benches/NOTES.md`). The scalar
    /// reference always keeps it.
    const KEEPS_GRADIENTS: bool;
    /// `W_ij`.
    fn w(&self, r: f32, ci: f32, cj: f32) -> f32;
    /// `dW_ij/dr`.
    fn dw(&self, r: f32, ci: f32, cj: f32) -> f32;
    /// Both at once.
    fn w_dw(&self, r: f32, ci: f32, cj: f32) -> (f32, f32);
    /// Mean smoothing length of a pair, `h = (rcut_i + rcut_j)/4`; `cj` is only called
    /// for per-particle radii, so the uniform kernel never loads the neighbour's cut-off.
    fn h(&self, ci: f32, cj: impl FnOnce() -> f32) -> f32;
}

/// One global cut-off radius (rcut): one kernel evaluation per pair.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Uniform<K>(pub K, pub f32);

impl<K: Kernel> PairKernel for Uniform<K> {
    const PER_PARTICLE: bool = false;
    const KEEPS_GRADIENTS: bool = false;
    #[inline]
    fn w(&self, r: f32, _: f32, _: f32) -> f32 {
        self.0.w(r, self.1)
    }
    #[inline]
    fn dw(&self, r: f32, _: f32, _: f32) -> f32 {
        self.0.dw_dr(r, self.1)
    }
    #[inline]
    fn w_dw(&self, r: f32, _: f32, _: f32) -> (f32, f32) {
        self.0.w_and_dw(r, self.1)
    }
    #[inline]
    fn h(&self, _: f32, _: impl FnOnce() -> f32) -> f32 {
        0.5 * self.1
    }
}

/// Per-particle cut-off radii (knn): the symmetrised kernel of eq. (1).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Symmetrised<K>(pub K);

impl<K: Kernel> PairKernel for Symmetrised<K> {
    const PER_PARTICLE: bool = true;
    const KEEPS_GRADIENTS: bool = true;
    #[inline]
    fn w(&self, r: f32, ci: f32, cj: f32) -> f32 {
        0.5 * (self.0.w(r, ci) + self.0.w(r, cj))
    }
    #[inline]
    fn dw(&self, r: f32, ci: f32, cj: f32) -> f32 {
        0.5 * (self.0.dw_dr(r, ci) + self.0.dw_dr(r, cj))
    }
    #[inline]
    fn w_dw(&self, r: f32, ci: f32, cj: f32) -> (f32, f32) {
        let (wi, di) = self.0.w_and_dw(r, ci);
        let (wj, dj) = self.0.w_and_dw(r, cj);
        (0.5 * (wi + wj), 0.5 * (di + dj))
    }
    #[inline]
    fn h(&self, ci: f32, cj: impl FnOnce() -> f32) -> f32 {
        0.25 * (ci + cj())
    }
}

/// Run `f` with the pair kernel matching the kernel kind and the cut-off mode.
#[macro_export]
#[doc(hidden)]
macro_rules! with_pair_kernel {
    ($kind:expr, $uniform:expr, |$k:ident| $body:expr) => {
        match ($kind, $uniform) {
            ($crate::sph::KernelKind::Cubic, Some(r)) => {
                let $k = $crate::sph::pair::Uniform($crate::sph::CubicSpline, r);
                $body
            }
            ($crate::sph::KernelKind::Wendland, Some(r)) => {
                let $k = $crate::sph::pair::Uniform($crate::sph::WendlandC2, r);
                $body
            }
            ($crate::sph::KernelKind::Cubic, None) => {
                let $k = $crate::sph::pair::Symmetrised($crate::sph::CubicSpline);
                $body
            }
            ($crate::sph::KernelKind::Wendland, None) => {
                let $k = $crate::sph::pair::Symmetrised($crate::sph::WendlandC2);
                $body
            }
        }
    };
}

/// Self-contribution `W(0, rcut_i)` of a particle to its own density.
#[inline]
pub(crate) fn self_weight(kind: KernelKind, cutoff: f32) -> f32 {
    match kind {
        KernelKind::Cubic => CubicSpline.w(0.0, cutoff),
        KernelKind::Wendland => WendlandC2.w(0.0, cutoff),
    }
}

/// Read-only particle fields, indexed like the neighbour lists (fluid first, then walls).
#[derive(Clone, Copy)]
pub(crate) struct Fields<'a> {
    /// Positions.
    pub pos: &'a [Vec3A],
    /// Velocities (zero for walls).
    pub vel: &'a [Vec3A],
    /// Densities.
    pub rho: &'a [f32],
    /// Pressures.
    pub pressure: &'a [f32],
    /// Cut-off radii.
    pub cutoff: &'a [f32],
}

/// The fluid and wall partners of each fluid particle.
#[derive(Clone, Copy)]
pub(crate) struct Partners<'a> {
    /// Fluid partners.
    pub fluid: &'a NeighborLists,
    /// Wall partners.
    pub walls: &'a NeighborLists,
}

/// The support of each fluid particle's kernel: its cut-off radius and its partners.
#[derive(Clone, Copy)]
pub(crate) struct Support<'a> {
    /// Cut-off radius of every particle (fluid, then walls).
    pub cutoff: &'a [f32],
    /// The partner lists.
    pub lists: Partners<'a>,
}

/// Per-pair values kept from the density pass for the force pass: the kernel gradient
/// factor `g_ij = (dW_ij/dr)/r_ij`, so that `∇_i W_ij = x_ij·g_ij`, aligned with the entries
/// of the fluid and wall lists. Positions do not change between the two passes, so the
/// kernel is evaluated once per pair and step where it is kept (see
/// [`PairKernel::KEEPS_GRADIENTS`]; otherwise the cache is empty).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub(crate) struct PairCache {
    /// `g_ij` of the fluid partners.
    pub fluid: Vec<f32>,
    /// `g_ij` of the wall partners.
    pub walls: Vec<f32>,
}

impl PairCache {
    /// Size the cache for the current lists (buffers are kept).
    pub(crate) fn fit(&mut self, lists: Partners<'_>) {
        // A sixteenth: the lists' totals change a little at every build, and a growth
        // reallocates the whole cache.
        let slack = crate::par::Slack { div: 16, extra: 0 };
        slack.resize(&mut self.fluid, lists.fluid.total(), 0.0);
        slack.resize(&mut self.walls, lists.walls.total(), 0.0);
    }

    /// Whether the passes of kernel `P` run by `loops` keep the gradients here (see
    /// [`PairKernel::KEEPS_GRADIENTS`]).
    pub(crate) fn kept<P: PairKernel>(loops: PairLoops) -> bool {
        loops == PairLoops::Scalar || P::KEEPS_GRADIENTS
    }

    /// Whether the cache is sized for `lists` (a pass may read it only then).
    pub(crate) fn holds(&self, lists: Partners<'_>) -> bool {
        self.fluid.len() == lists.fluid.total() && self.walls.len() == lists.walls.total()
    }

    /// Give the buffers back (the passes that run evaluate the gradients afresh).
    pub(crate) fn release(&mut self) {
        *self = Self::default();
    }

    /// Bytes held.
    pub(crate) fn bytes(&self) -> usize {
        4 * (self.fluid.capacity() + self.walls.capacity())
    }
}

/// The neighbour fields a pair loop reads, packed so that one pair costs two 16-byte loads:
/// `xr[j] = (x_j, ρ_j)` and `vp[j] = (v_j, p_j/ρ_j²)`, indexed like the particles.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub(crate) struct Packed {
    /// Position and density.
    pub xr: Vec<Vec4>,
    /// Velocity and `p/ρ²`.
    pub vp: Vec<Vec4>,
}

impl Packed {
    /// Size for `n` particles (buffers are kept).
    pub(crate) fn fit(&mut self, n: usize) {
        self.xr.resize(n, Vec4::ZERO);
        self.vp.resize(n, Vec4::ZERO);
    }

    /// Pack positions and densities of `range`.
    pub(crate) fn pack_xr(&mut self, range: std::ops::Range<usize>, pos: &[Vec3A], rho: &[f32]) {
        let s = range.start;
        self.xr[range.clone()]
            .par_iter_mut()
            .enumerate()
            .with_min_len(4096)
            .for_each(|(k, o)| *o = pos[s + k].extend(rho[s + k]));
    }

    /// Bytes held.
    pub(crate) fn bytes(&self) -> usize {
        16 * (self.xr.capacity() + self.vp.capacity())
    }
}

#[inline]
pub(crate) fn xyz(v: Vec4) -> Vec3A {
    Vec3A::from_vec4(v)
}

/// What the continuity pass reads.
#[derive(Clone, Copy)]
pub(crate) struct Continuity<'a> {
    /// Positions and densities, packed.
    pub xr: &'a [Vec4],
    /// Velocities.
    pub vel: &'a [Vec3A],
    /// Cut-off radii.
    pub cutoff: &'a [f32],
    /// Fluid and wall partners.
    pub lists: Partners<'a>,
}

/// What the momentum terms read of a pair i–j, besides the scheme's constants.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Pair {
    /// ρ_i and ρ_j (kg/m³).
    pub rhoi: f32,
    pub rhoj: f32,
    /// `p_i/ρ_i²` and `p_j/ρ_j²`.
    pub pi_term: f32,
    pub pj_term: f32,
    /// `|x_ij|²` (m²).
    pub r2: f32,
    /// `v_ij·x_ij` (m²/s), negative when the pair approaches.
    pub vr: f32,
    /// The pair's smoothing length (m).
    pub h: f32,
}

/// The softening `ε = 0.01 h²` of the viscous denominators `r² + ε`.
#[inline(always)]
pub(crate) fn softening(h: f32) -> f32 {
    0.01 * h * h
}

/// δ-SPH's pair coefficient: the symmetric pressure gradient `p_i/ρ_i² + p_j/ρ_j²` (it conserves
/// momentum pair by pair) plus Monaghan's (1992) artificial viscosity
/// `−α c0 μ_ij/ρ̄_ij`, `μ_ij = h·min(v_ij·x_ij, 0)/(r² + ε)`, which acts only on approaching pairs
/// (`min` instead of a branch: the sign of `v·x` is unpredictable). The acceleration is
/// `−m·coef·∇_i W_ij`.
#[inline(always)]
pub(crate) fn delta_sph(q: Pair, alpha: f32, c0: f32) -> f32 {
    let mut coef = q.pi_term + q.pj_term;
    if alpha > 0.0 {
        // One division: μ_ij over ρ̄_ij.
        let den = (q.r2 + softening(q.h)) * (0.5 * (q.rhoi + q.rhoj));
        coef += -alpha * c0 * (q.h * q.vr.min(0.0)) / den;
    }
    coef
}

/// `p_i + p_j`, from the packed `p/ρ²` and the densities.
#[inline(always)]
pub(crate) fn pressure_sum(q: Pair) -> f32 {
    q.pi_term * q.rhoi * q.rhoi + q.pj_term * q.rhoj * q.rhoj
}

/// Morris et al.'s (1997) laminar viscosity factor `s`: the acceleration is `s·v_ij`, with
/// `s = m ν (ρ_i + ρ_j)/(ρ_i ρ_j) · (x_ij·∇_i W_ij)/(r² + ε)`; `xg = x_ij·∇_i W_ij`. The fluid
/// pairs and the no-slip wall pairs (with Adami's wall velocity) both use it.
#[inline(always)]
pub(crate) fn laminar(m: f32, nu: f32, rhoi: f32, rhoj: f32, xg: f32, r2: f32, h: f32) -> f32 {
    m * nu * (rhoi + rhoj) / (rhoi * rhoj) * xg / (r2 + softening(h))
}

/// The continuity equation's pair term `m v_ij·∇_i W_ij`, with `vx = v_ij·x_ij` and the
/// gradient factor `g_ij` (`∇_i W_ij = x_ij·g_ij`).
#[inline(always)]
pub(crate) fn continuity(m: f32, vx: f32, gij: f32) -> f32 {
    m * vx * gij
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pair(vr: f32) -> Pair {
        Pair {
            rhoi: 1000.0,
            rhoj: 1010.0,
            pi_term: 1e-3,
            pj_term: 2e-3,
            r2: 1e-4,
            vr,
            h: 0.01,
        }
    }

    /// The artificial viscosity acts on approaching pairs only.
    #[test]
    fn dissipation_acts_on_approach_only() {
        let apart = pair(1e-3);
        assert_eq!(delta_sph(apart, 0.1, 15.0), 3e-3);
        assert!(delta_sph(pair(-1e-3), 0.1, 15.0) > 3e-3);
    }
}
