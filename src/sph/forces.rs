//! The "force-density" phase: densities (summation or continuity), the momentum equation
//! with a symmetric pressure gradient and viscosity, and δ-SPH density diffusion.
//!
//! With per-particle cut-off radii (`knn`) the kernel and its gradient are symmetrised,
//! `W_ij = (W(r_ij, rcut_i) + W(r_ij, rcut_j))/2` (paper eq. 1), so that `∇_i W_ij = −∇_j W_ji`
//! and every pair exerts equal and opposite forces.

use super::kernel::{CubicSpline, Kernel, KernelKind, WendlandC2};
use super::timestep::StepBounds;
use super::{DensityMode, SphParams, eos};
use crate::neighbors::NeighborLists;
use crate::neighbors::lists::CHUNK_ROWS;
use glam::Vec3A;
use rayon::prelude::*;

/// A kernel evaluated for a pair, given both cut-off radii.
pub trait PairKernel: Copy + Send + Sync {
    /// `W_ij`.
    fn w(&self, r: f32, ci: f32, cj: f32) -> f32;
    /// `dW_ij/dr`.
    fn dw(&self, r: f32, ci: f32, cj: f32) -> f32;
}

/// One global cut-off radius (rcut): one kernel evaluation per pair.
#[derive(Clone, Copy, Debug)]
pub struct Uniform<K>(pub K, pub f32);

impl<K: Kernel> PairKernel for Uniform<K> {
    #[inline]
    fn w(&self, r: f32, _: f32, _: f32) -> f32 {
        self.0.w(r, self.1)
    }
    #[inline]
    fn dw(&self, r: f32, _: f32, _: f32) -> f32 {
        self.0.dw_dr(r, self.1)
    }
}

/// Per-particle cut-off radii (knn): the symmetrised kernel of eq. (1).
#[derive(Clone, Copy, Debug)]
pub struct Symmetrised<K>(pub K);

impl<K: Kernel> PairKernel for Symmetrised<K> {
    #[inline]
    fn w(&self, r: f32, ci: f32, cj: f32) -> f32 {
        0.5 * (self.0.w(r, ci) + self.0.w(r, cj))
    }
    #[inline]
    fn dw(&self, r: f32, ci: f32, cj: f32) -> f32 {
        0.5 * (self.0.dw_dr(r, ci) + self.0.dw_dr(r, cj))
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
pub fn self_weight(kind: KernelKind, cutoff: f32) -> f32 {
    match kind {
        KernelKind::Cubic => CubicSpline.w(0.0, cutoff),
        KernelKind::Wendland => WendlandC2.w(0.0, cutoff),
    }
}

/// Read-only particle fields, indexed like the neighbour lists (fluid first, walls from
/// `wall_offset` on).
#[derive(Clone, Copy)]
pub struct Fields<'a> {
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
    /// First wall index.
    pub wall_offset: usize,
}

/// The fluid and wall partners of each fluid particle.
#[derive(Clone, Copy)]
pub struct Partners<'a> {
    /// Fluid partners.
    pub fluid: &'a NeighborLists,
    /// Wall partners.
    pub walls: &'a NeighborLists,
}

impl Partners<'_> {
    /// Visit the partners of fluid particle `i`: `f(j, is_wall)`.
    #[inline]
    pub fn each(&self, i: usize, mut f: impl FnMut(usize, bool)) {
        for &j in self.fluid.row(i) {
            f(j as usize, false);
        }
        for &j in self.walls.row(i) {
            f(j as usize, true);
        }
    }
}

/// Kernel-summation density of the first `rho.len()` (fluid) rows.
#[allow(clippy::too_many_arguments)]
pub fn summation_density<P: PairKernel>(
    k: P,
    kind: KernelKind,
    mass: f32,
    pos: &[Vec3A],
    cutoff: &[f32],
    lists: Partners<'_>,
    rho: &mut [f32],
) {
    rho.par_iter_mut()
        .enumerate()
        .with_min_len(CHUNK_ROWS)
        .for_each(|(i, out)| {
            let (xi, ci) = (pos[i], cutoff[i]);
            let mut sum = self_weight(kind, ci);
            lists.each(i, |j, _| {
                let r = (xi - pos[j]).length();
                sum += k.w(r, ci, cutoff[j]);
            });
            *out = mass * sum;
        });
}

/// Pressures of the fluid from the equation of state.
pub fn fluid_pressure(p: &SphParams, rho: &[f32], pressure: &mut [f32]) {
    let b = p.stiffness();
    let clamp = p.density == DensityMode::Summation;
    pressure
        .par_iter_mut()
        .zip(rho.par_iter())
        .with_min_len(4096)
        .for_each(|(pr, &r)| {
            let r = if clamp { r.max(p.rho0) } else { r };
            *pr = eos::pressure(r, p.rho0, b);
        });
}

/// Continuity-equation density rate of the fluid rows `0..drho.len()`, with δ-SPH
/// diffusion between fluid particles when `delta > 0`:
/// `dρ_i/dt = Σ m_j v_ij·∇W_ij + δ h c Σ 2(ρ_j − ρ_i)(x_ji·∇W_ij)/r² · m_j/ρ_j`.
///
/// The solver evaluates it with the half-step velocities at the new positions and advances
/// ρ with the positions (not with the velocities), which keeps the ρ–v acoustic coupling
/// symplectic; kicking ρ together with v would integrate it by forward Euler and let
/// surface particles blow up within a few hundred steps.
pub fn density_rate<P: PairKernel>(
    k: P,
    p: &SphParams,
    f: Fields<'_>,
    lists: Partners<'_>,
    drho: &mut [f32],
) {
    let m = p.mass;
    let c0 = p.speed_of_sound;
    let delta = p.delta;
    drho.par_iter_mut()
        .enumerate()
        .with_min_len(CHUNK_ROWS)
        .for_each(|(i, out)| {
            let (xi, vi, rhoi, ci) = (f.pos[i], f.vel[i], f.rho[i], f.cutoff[i]);
            let mut d = 0.0_f32;
            lists.each(i, |j, wall| {
                let rij = xi - f.pos[j];
                let r2 = rij.length_squared();
                if r2 <= 0.0 {
                    return;
                }
                let cj = f.cutoff[j];
                let r = r2.sqrt();
                let dw = k.dw(r, ci, cj);
                // v_ij·∇W_ij with ∇W_ij = rij·dw/r.
                d += m * (vi - f.vel[j]).dot(rij) * (dw / r);
                // δ-SPH diffusion between fluid particles only (walls carry no meaningful
                // density gradient). x_ji·∇W_ij = −r·dw.
                if delta > 0.0 && !wall {
                    let h = 0.25 * (ci + cj);
                    d += delta * h * c0 * 2.0 * (f.rho[j] - rhoi) * (-dw / r) * (m / f.rho[j]);
                }
            });
            *out = d;
        });
}

/// Accelerations of the fluid rows `0..acc.len()`: symmetric pressure gradient, Monaghan
/// artificial viscosity, laminar viscosity and gravity. Returns the bounds that set the
/// next time step. `bounds` is per-chunk scratch kept by the caller.
pub fn fluid_forces<P: PairKernel>(
    k: P,
    p: &SphParams,
    f: Fields<'_>,
    lists: Partners<'_>,
    acc: &mut [Vec3A],
    bounds: &mut Vec<StepBounds>,
) -> StepBounds {
    let n = acc.len();
    let n_chunks = n.div_ceil(CHUNK_ROWS);
    bounds.clear();
    bounds.resize(n_chunks, StepBounds::empty());
    let m = p.mass;
    let c0 = p.speed_of_sound;
    let alpha = p.alpha;
    let nu = p.viscosity;
    let g = p.gravity;
    acc.par_chunks_mut(CHUNK_ROWS)
        .zip(bounds.par_iter_mut())
        .enumerate()
        .for_each(|(chunk, (acc, bound))| {
            for (k_local, a_out) in acc.iter_mut().enumerate() {
                let i = chunk * CHUNK_ROWS + k_local;
                let (xi, vi, rhoi, pi, ci) =
                    (f.pos[i], f.vel[i], f.rho[i], f.pressure[i], f.cutoff[i]);
                let pi_term = pi / (rhoi * rhoi);
                let mut a = Vec3A::ZERO;
                lists.each(i, |j, _| {
                    let rij = xi - f.pos[j];
                    let r2 = rij.length_squared();
                    if r2 <= 0.0 {
                        return; // coincident points exert no well-defined force
                    }
                    let cj = f.cutoff[j];
                    let r = r2.sqrt();
                    let grad = rij * (k.dw(r, ci, cj) / r);
                    let (rhoj, pj) = (f.rho[j], f.pressure[j]);
                    let vij = vi - f.vel[j];
                    let vr = vij.dot(rij);
                    let h = 0.25 * (ci + cj); // mean smoothing length, h = rcut/2
                    let eps = 0.01 * h * h;
                    // Symmetric pressure gradient (conserves momentum pairwise).
                    let mut coef = pi_term + pj / (rhoj * rhoj);
                    // Monaghan artificial viscosity, acting only on approaching pairs.
                    if alpha > 0.0 && vr < 0.0 {
                        let mu = h * vr / (r2 + eps);
                        coef += -alpha * c0 * mu / (0.5 * (rhoi + rhoj));
                    }
                    a -= grad * (m * coef);
                    // Laminar viscosity (Morris et al. 1997).
                    if nu > 0.0 {
                        let s = m * nu * (rhoi + rhoj) / (rhoi * rhoj) * rij.dot(grad) / (r2 + eps);
                        a += vij * s;
                    }
                });
                a += g;
                *a_out = a;
                bound.max_accel = bound.max_accel.max(a.length());
                bound.max_speed = bound.max_speed.max(vi.length());
                bound.min_h = bound.min_h.min(0.5 * ci);
            }
        });
    bounds.iter().fold(StepBounds::empty(), |x, &y| x.merge(y))
}
