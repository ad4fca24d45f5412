//! The "force-density" phase: densities (summation or continuity), the momentum equation
//! with a symmetric pressure gradient and viscosity, and δ-SPH density diffusion
//! ([`super::diffusion`]).
//!
//! With per-particle cut-off radii (`knn`) the kernel and its gradient are symmetrised,
//! `W_ij = (W(r_ij, rcut_i) + W(r_ij, rcut_j))/2` (paper eq. 1), so that `∇_i W_ij = −∇_j W_ji`
//! and every pair exerts equal and opposite forces.
//!
//! Each pass takes a [`PairLoops`]: its scalar loops here are the reference, the others run the
//! same pair terms over tiles of 16 partners ([`super::tiles`]).
use serde::{Deserialize, Serialize};

use super::diffusion::{self, DensityDiffusion, Diffusion};
use super::kernel::{CubicSpline, Kernel, KernelKind, WendlandC2};
use super::pair;
use super::tiles::{self, PairLoops};
use super::timestep::StepBounds;
use super::{Scheme, Slip, SphParams, eos};
use crate::neighbors::NeighborLists;
use crate::neighbors::lists::{CHUNK_ROWS, par_rows};
use glam::{Vec3A, Vec4};
use rayon::prelude::*;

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
                let $k = $crate::sph::forces::Uniform($crate::sph::CubicSpline, r);
                $body
            }
            ($crate::sph::KernelKind::Wendland, Some(r)) => {
                let $k = $crate::sph::forces::Uniform($crate::sph::WendlandC2, r);
                $body
            }
            ($crate::sph::KernelKind::Cubic, None) => {
                let $k = $crate::sph::forces::Symmetrised($crate::sph::CubicSpline);
                $body
            }
            ($crate::sph::KernelKind::Wendland, None) => {
                let $k = $crate::sph::forces::Symmetrised($crate::sph::WendlandC2);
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
fn xyz(v: Vec4) -> Vec3A {
    Vec3A::from_vec4(v)
}

/// `f(i, fluid gradients, wall gradients, out)` over the fluid rows in parallel, each row
/// with its slices of the pair cache.
fn pair_rows<F>(lists: Partners<'_>, cache: &mut PairCache, out: &mut [f32], f: &F)
where
    F: Fn(usize, &mut [f32], &mut [f32], &mut f32) + Sync,
{
    par_rows(
        lists.fluid,
        lists.walls,
        &mut cache.fluid,
        &mut cache.walls,
        out,
        f,
    );
}

/// [`pair_rows`] when the passes keep the gradients (`cache` sized for the lists), or else
/// each row with empty slices (`cache` released).
fn rows_with_cache<P: PairKernel, F>(
    loops: PairLoops,
    lists: Partners<'_>,
    cache: &mut PairCache,
    out: &mut [f32],
    f: &F,
) where
    F: Fn(usize, &mut [f32], &mut [f32], &mut f32) + Sync,
{
    if PairCache::kept::<P>(loops) {
        cache.fit(lists);
        pair_rows(lists, cache, out, f);
    } else {
        cache.release();
        out.par_iter_mut()
            .enumerate()
            .with_min_len(256)
            .for_each(|(i, o)| f(i, &mut [], &mut [], o));
    }
}

/// Kernel-summation density of the fluid rows `0..rho.len()`; also fills `cache`.
/// `xr` must hold the positions.
#[allow(clippy::too_many_arguments)]
pub(crate) fn summation_density<P: PairKernel>(
    loops: PairLoops,
    k: P,
    kind: KernelKind,
    mass: f32,
    xr: &[Vec4],
    support: Support<'_>,
    cache: &mut PairCache,
    rho: &mut [f32],
) {
    let Support { cutoff, lists } = support;
    if loops != PairLoops::Scalar {
        let pass = tiles::Summation {
            k,
            kind,
            mass,
            xr,
            support,
        };
        let row = |i: usize, gf: &mut [f32], gw: &mut [f32], out: &mut f32| {
            *out = tiles::run(loops, &pass, i, gf, gw);
        };
        rows_with_cache::<P, _>(loops, lists, cache, rho, &row);
        return;
    }
    cache.fit(lists);
    let row = |i: usize, gf: &mut [f32], gw: &mut [f32], out: &mut f32| {
        let (xi, ci) = (xyz(xr[i]), cutoff[i]);
        let mut sum = self_weight(kind, ci);
        for (list, g) in [(lists.fluid, gf), (lists.walls, gw)] {
            for (&j, g) in list.row(i).iter().zip(g.iter_mut()) {
                let j = j as usize;
                let r = (xi - xyz(xr[j])).length();
                let (w, dw) = k.w_dw(r, ci, cutoff[j]);
                sum += w;
                *g = if r > 0.0 { dw / r } else { 0.0 };
            }
        }
        *out = mass * sum;
    };
    pair_rows(lists, cache, rho, &row);
}

/// Pressures of the fluid from the equation of state, and `vp` packed for the force pass:
/// `(v, p/ρ²)`, or `(v, p/(Ωρ²))` with the grad-h factors `omega` of
/// [`super::springel2002`]. `summation`: the pressure is that of `max(ρ, ρ0)`, so that the
/// deficient sums at a free surface do not pull particles together.
pub(crate) fn fluid_pressure(
    p: &SphParams,
    summation: bool,
    omega: Option<&[f32]>,
    rho: &[f32],
    vel: &[Vec3A],
    pressure: &mut [f32],
    vp: &mut [Vec4],
) {
    let b = p.stiffness();
    let clamp = summation;
    pressure
        .par_iter_mut()
        .zip(vp.par_iter_mut())
        .enumerate()
        .with_min_len(4096)
        .for_each(|(i, (pr, o))| {
            let r = rho[i];
            let re = if clamp { r.max(p.rho0) } else { r };
            *pr = eos::pressure(re, p.rho0, b);
            let om = omega.map_or(1.0, |o| o[i]);
            *o = vel[i].extend(*pr / (om * r * r));
        });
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

/// [`density_rate`] with the density-diffusion form of `p`; `grad` is scratch for the
/// renormalised gradients of [`diffusion::antuono2010`].
///
/// With `cached` the kernel gradients are read from `cache` (filled by the last pass over the
/// same lists and positions) instead of evaluated and stored.
#[allow(clippy::too_many_arguments)]
pub(crate) fn continuity_rate<P: PairKernel>(
    loops: PairLoops,
    k: P,
    p: &SphParams,
    c: Continuity<'_>,
    cache: &mut PairCache,
    grad: &mut Vec<Vec3A>,
    drho: &mut [f32],
    cached: bool,
) {
    #[allow(clippy::too_many_arguments)]
    fn rate<P: PairKernel, D: Diffusion>(
        loops: PairLoops,
        k: P,
        d: D,
        p: &SphParams,
        c: Continuity<'_>,
        cache: &mut PairCache,
        drho: &mut [f32],
        cached: bool,
    ) {
        if cached {
            density_rate::<P, D, true>(loops, k, d, p, c, cache, drho)
        } else {
            density_rate::<P, D, false>(loops, k, d, p, c, cache, drho)
        }
    }
    if p.scheme == Scheme::Zhang2017 {
        let form = super::zhang2017::Zhang2017 {
            rho0: p.rho0,
            stiffness: p.stiffness(),
            inv_impedance: 1.0 / (p.rho0 * p.speed_of_sound),
            gravity: p.gravity,
        };
        return rate(loops, k, form, p, c, cache, drho, cached);
    }
    match p.diffusion {
        DensityDiffusion::None => rate(loops, k, diffusion::Off, p, c, cache, drho, cached),
        DensityDiffusion::Molteni => rate(
            loops,
            k,
            diffusion::molteni2009::Molteni2009,
            p,
            c,
            cache,
            drho,
            cached,
        ),
        DensityDiffusion::Antuono => {
            grad.resize(drho.len(), Vec3A::ZERO);
            diffusion::antuono2010::renormalised_gradient(
                k,
                p.mass,
                c.xr,
                c.cutoff,
                c.lists.fluid,
                &mut grad[..],
            );
            let form = diffusion::antuono2010::Antuono2010 { grad: &grad[..] };
            rate(loops, k, form, p, c, cache, drho, cached)
        }
        DensityDiffusion::Fourtakas => {
            let form = diffusion::fourtakas2019::Fourtakas2019 {
                rho0: p.rho0,
                inv_c0_sq: 1.0 / (p.speed_of_sound * p.speed_of_sound),
                gravity: p.gravity,
            };
            rate(loops, k, form, p, c, cache, drho, cached)
        }
    }
}

/// Continuity-equation density rate of the fluid rows `0..drho.len()`, with the δ-SPH
/// density diffusion of form `D` (see [`super::diffusion`]):
/// `dρ_i/dt = Σ m_j v_ij·∇W_ij + δ h c Σ ψ_ij (x_ji·∇W_ij)/r² · m_j/ρ_j`.
/// Fills `cache` with the kernel gradient factors (reads them from it when `CACHED`); `xr`
/// must hold positions and densities.
///
/// The solver evaluates it with the half-step velocities and advances ρ with the positions
/// (not with the velocities), which keeps the ρ–v acoustic coupling symplectic; kicking ρ
/// together with v would integrate it by forward Euler and let surface particles blow up
/// within a few hundred steps (see [`super::DensityUpdate`]).
pub(crate) fn density_rate<P: PairKernel, D: Diffusion, const CACHED: bool>(
    loops: PairLoops,
    k: P,
    diffusion: D,
    p: &SphParams,
    c: Continuity<'_>,
    cache: &mut PairCache,
    drho: &mut [f32],
) {
    let Continuity {
        xr,
        vel,
        cutoff,
        lists,
    } = c;
    let m = p.mass;
    let dc = p.delta * p.speed_of_sound;
    if loops != PairLoops::Scalar {
        let pass = tiles::DensityRate::<P, D, CACHED> {
            k,
            diffusion,
            mass: m,
            dc,
            c,
        };
        let row = |i: usize, gf: &mut [f32], gw: &mut [f32], out: &mut f32| {
            *out = tiles::run(loops, &pass, i, gf, gw);
        };
        if CACHED && P::KEEPS_GRADIENTS {
            pair_rows(lists, cache, drho, &row); // read, sized by the pass that filled it
        } else {
            rows_with_cache::<P, _>(loops, lists, cache, drho, &row);
        }
        return;
    }
    if !CACHED {
        cache.fit(lists);
    }
    let row = |i: usize, gf: &mut [f32], gw: &mut [f32], out: &mut f32| {
        let (a, vi, ci) = (xr[i], vel[i], cutoff[i]);
        let (xi, rhoi) = (xyz(a), a.w);
        let drow = diffusion.row(i, rhoi);
        let mut d = 0.0_f32;
        for (wall, list, g) in [(false, lists.fluid, gf), (true, lists.walls, gw)] {
            let diffuse = D::ON && (!wall || D::WALLS);
            for (&j, g) in list.row(i).iter().zip(g.iter_mut()) {
                let j = j as usize;
                let b = xr[j];
                let rij = xi - xyz(b);
                let gij = if CACHED {
                    *g // zero for coincident points
                } else {
                    let r2 = rij.length_squared();
                    if r2 <= 0.0 {
                        *g = 0.0; // coincident points: no well-defined gradient
                        continue;
                    }
                    let r = r2.sqrt();
                    let gij = k.dw(r, ci, cutoff[j]) / r;
                    *g = gij;
                    gij
                };
                // v_ij·∇W_ij with ∇W_ij = rij·g.
                d += pair::continuity(m, (vi - vel[j]).dot(rij), gij);
                if diffuse {
                    let h = k.h(ci, || cutoff[j]);
                    d += diffusion.term(drow, i, j, rhoi, b.w, -rij, gij, h, dc, m);
                }
            }
        }
        *out = d;
    };
    pair_rows(lists, cache, drho, &row);
}

/// Accelerations of the fluid rows `0..acc.len()`: symmetric pressure gradient, Monaghan
/// artificial viscosity (or the Riemann solver's pressure jump), laminar viscosity and
/// gravity, from the packed fields and the kernel gradients of `cache`. Returns the bounds
/// that set the next time step. `bounds` is per-chunk scratch kept by the caller.
///
/// A wall partner's `vp` holds its inward unit normal n (and `p/ρ²`): the dissipative terms
/// see it move as i's mirror image in n, so only the approach along n is relative, whatever
/// the slip condition (a numerical dissipation has no business braking a flow along a wall).
/// With the Riemann scheme the wall's pressure jump is taken along n with the wall's velocity,
/// `ΔU = 2(v_i − v_wall)·n`, and acts along n, as SPHinXsys solves its wall contacts. No slip
/// acts through the laminar viscosity alone, [`wall_viscosity`] with `wall_vel`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn fluid_forces<P: PairKernel>(
    loops: PairLoops,
    k: P,
    p: &SphParams,
    packed: &Packed,
    support: Support<'_>,
    cache: &PairCache,
    wall_vel: &[Vec3A],
    acc: &mut [Vec3A],
    bounds: &mut Vec<StepBounds>,
) -> StepBounds {
    let b = match p.scheme {
        Scheme::DeltaSph => {
            pair_forces::<P, false>(loops, k, p, packed, support, cache, acc, bounds)
        }
        Scheme::Zhang2017 => {
            pair_forces::<P, true>(loops, k, p, packed, support, cache, acc, bounds)
        }
    };
    if p.slip == Slip::NoSlip && p.viscosity > 0.0 {
        wall_viscosity(k, p, packed, support, cache, wall_vel, acc);
    }
    b
}

/// No-slip walls with laminar viscosity: Morris et al.'s term for each fluid–wall pair with the
/// wall velocity `wall_vel[j]` (indexed like the particles) of Adami et al. (`2v_wall − ṽ`), which makes the fluid
/// velocity vanish at the wall face. One code for every [`PairLoops`]: wall pairs are few.
fn wall_viscosity<P: PairKernel>(
    k: P,
    p: &SphParams,
    packed: &Packed,
    support: Support<'_>,
    cache: &PairCache,
    wall_vel: &[Vec3A],
    acc: &mut [Vec3A],
) {
    let Support { cutoff, lists } = support;
    let (xr, vp) = (&packed.xr, &packed.vp);
    let (m, nu) = (p.mass, p.viscosity);
    let cached = cache.holds(lists) && !cache.walls.is_empty();
    acc.par_iter_mut()
        .enumerate()
        .with_min_len(256)
        .for_each(|(i, a)| {
            let (xa, ci) = (xr[i], cutoff[i]);
            let (xi, rhoi, vi) = (xyz(xa), xa.w, xyz(vp[i]));
            let start = lists.walls.offsets()[i] as usize;
            let mut sum = Vec3A::ZERO;
            for (n, &j) in lists.walls.row(i).iter().enumerate() {
                let j = j as usize;
                let xb = xr[j];
                let rij = xi - xyz(xb);
                let r2 = rij.length_squared();
                if r2 <= 0.0 {
                    continue;
                }
                let gij = if cached {
                    cache.walls[start + n]
                } else {
                    let r = r2.sqrt();
                    k.dw(r, ci, cutoff[j]) / r
                };
                let h = k.h(ci, || cutoff[j]);
                sum += (vi - wall_vel[j]) * pair::laminar(m, nu, rhoi, xb.w, r2 * gij, r2, h);
            }
            *a += sum;
        });
}

/// [`fluid_forces`] with the pair pressure of δ-SPH (`p_i/ρ_i² + p_j/ρ_j²` and the artificial
/// viscosity) or of the Riemann solver (`RIEMANN`: `2P*/(ρ_i ρ_j)`, [`super::zhang2017`]).
#[allow(clippy::too_many_arguments)]
fn pair_forces<P: PairKernel, const RIEMANN: bool>(
    loops: PairLoops,
    k: P,
    p: &SphParams,
    packed: &Packed,
    support: Support<'_>,
    cache: &PairCache,
    acc: &mut [Vec3A],
    bounds: &mut Vec<StepBounds>,
) -> StepBounds {
    let Support { cutoff, lists } = support;
    let rho0 = p.rho0;
    let n = acc.len();
    let n_chunks = n.div_ceil(CHUNK_ROWS);
    bounds.clear();
    bounds.resize(n_chunks, StepBounds::empty());
    let m = p.mass;
    let c0 = p.speed_of_sound;
    let alpha = p.alpha;
    let nu = p.viscosity;
    let g = p.gravity;
    let (xr, vp) = (&packed.xr, &packed.vp);
    let tiled = tiles::Forces::<P, RIEMANN> {
        k,
        mass: m,
        rho0,
        c0,
        alpha,
        nu,
        packed,
        cutoff,
        lists,
        gf: &cache.fluid,
        gw: &cache.walls,
    };
    // The scalar reference of `tiles::Forces`: the pair sum of row i without gravity.
    let reference = |i: usize| {
        let (xa, va, ci) = (xr[i], vp[i], cutoff[i]);
        let (xi, rhoi, vi, pi_term) = (xyz(xa), xa.w, xyz(va), va.w);
        let mut a = Vec3A::ZERO;
        for (list, gs, wall) in [
            (lists.fluid, &cache.fluid[..], false),
            (lists.walls, &cache.walls[..], true),
        ] {
            let start = list.offsets()[i] as usize;
            let row = list.row(i);
            for (&j, &gij) in row.iter().zip(&gs[start..start + row.len()]) {
                let j = j as usize;
                let (xb, vb) = (xr[j], vp[j]);
                let rij = xi - xyz(xb);
                let r2 = rij.length_squared();
                let grad = rij * gij; // zero for coincident points
                let rhoj = xb.w;
                // A wall particle moves as i's mirror image in its normal n: only the
                // normal part of i's velocity is relative (no tangential drag).
                let sn = if wall { 2.0 * vi.dot(xyz(vb)) } else { 0.0 };
                let vij = if wall { xyz(vb) * sn } else { vi - xyz(vb) };
                let q = pair::Pair {
                    rhoi,
                    rhoj,
                    pi_term,
                    pj_term: vb.w,
                    r2,
                    vr: vij.dot(rij),
                    h: k.h(ci, || cutoff[j]),
                };
                if RIEMANN && wall {
                    let pij = pair::pressure_sum(q);
                    let (fp, fd) =
                        pair::riemann_wall(m, pij, sn, rhoi, rhoj, r2.sqrt() * gij, rho0, c0);
                    a -= grad * fp + xyz(vb) * fd;
                    continue;
                }
                let coef = if RIEMANN {
                    pair::riemann(q, rho0, c0)
                } else {
                    pair::delta_sph(q, alpha, c0)
                };
                a -= grad * (m * coef);
                // Laminar viscosity; walls: `wall_viscosity`.
                if nu > 0.0 && !wall {
                    a += vij * pair::laminar(m, nu, rhoi, rhoj, rij.dot(grad), r2, q.h);
                }
            }
        }
        a
    };
    acc.par_chunks_mut(CHUNK_ROWS)
        .zip(bounds.par_iter_mut())
        .enumerate()
        .for_each(|(chunk, (acc, bound))| {
            for (k_local, a_out) in acc.iter_mut().enumerate() {
                let i = chunk * CHUNK_ROWS + k_local;
                let mut a = if loops == PairLoops::Scalar {
                    reference(i)
                } else {
                    tiles::run(loops, &tiled, i, &mut [], &mut [])
                };
                let (vi, ci) = (xyz(vp[i]), cutoff[i]);
                a += g;
                *a_out = a;
                bound.max_accel = bound.max_accel.max(a.length());
                bound.max_speed = bound.max_speed.max(vi.length());
                bound.min_h = bound.min_h.min(0.5 * ci);
            }
        });
    bounds.iter().fold(StepBounds::empty(), |x, &y| x.merge(y))
}
