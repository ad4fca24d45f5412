//! Particle shifting after Lind, Xu, Stansby & Rogers (2012), *Incompressible smoothed particle
//! hydrodynamics for free-surface flows: a generalised diffusion-based algorithm for stability
//! and validations for impulsive flows and propagating waves*, J. Comput. Phys. 231, 1499–1523,
//! with the diffusion coefficient of Skillen, Lind, Stansby & Rogers (2013) that makes it
//! independent of the time step's size as weakly compressible codes use it (DualSPHysics'
//! shifting).
//!
//! Each step moves every fluid particle down the gradient of the particle concentration
//! `C_i = Σ_j V_j W_ij`, a Fickian diffusion of the particles that undoes the clustering and
//! the voids along streamlines which pair forces alone leave:
//!
//! `δx_i = −A · h · |v_i| · dt · ∇C_i`, `∇C_i = Σ_j V_j ∇_i W_ij` (fluid and wall partners),
//!
//! with A = `sph.shifting_coefficient` (2 by default, Skillen et al.'s value). At a free surface
//! the concentration falls off outwards and the shift would push particles out of the fluid;
//! Lind et al. keep only its part tangential to the surface there. The surface is found from the
//! divergence of the position, `∇·x_i = −Σ_j V_j x_ij·∇_i W_ij` (3 in a full support in 3-D, about
//! half that at a flat surface): where `∇·x_i < SURFACE_DIVERGENCE` the shift is projected on the
//! plane normal to `n = −∇C_i/|∇C_i|`; where `∇·x_i < SPLASH_DIVERGENCE` (a splash, a
//! droplet) the particle is not shifted. Each shift is capped at `MAX_SHIFT` of the spacing.
//!
//! Velocity and density are not corrected for the displacement (as in Skillen et al.'s and
//! DualSPHysics' weakly compressible shifting): particles keep their mass, so mass and the
//! fluid volume Σ m/ρ are unchanged by the shift itself, and momentum too.

use super::pair::PairKernel;
use crate::neighbors::NeighborLists;
use glam::{Vec3A, Vec4};
use rayon::prelude::*;

/// Below this divergence of the position a particle is in the free-surface layer: its shift is
/// made tangential to the surface.
pub const SURFACE_DIVERGENCE: f32 = 2.5;
/// Below this divergence of the position a particle is a splash: it is not shifted.
pub const SPLASH_DIVERGENCE: f32 = 1.5;
/// The largest shift in a step, as a share of the particle spacing.
pub const MAX_SHIFT: f32 = 0.1;

/// What the shifting pass reads.
#[derive(Clone, Copy)]
pub(crate) struct Inputs<'a> {
    /// Positions and densities of every particle (fluid, then walls), packed.
    pub xr: &'a [Vec4],
    /// Velocities of the fluid.
    pub vel: &'a [Vec3A],
    /// Cut-off radii of every particle.
    pub cutoff: &'a [f32],
    /// Fluid partners.
    pub fluid: &'a NeighborLists,
    /// Wall partners.
    pub walls: &'a NeighborLists,
}

/// The shift of each fluid row `0..out.len()` at the positions of the last force pass. `a`
/// is the coefficient A, `dt` the step, `dx` the spacing, `mass` the particle mass. Returns
/// the number of particles shifted.
pub(crate) fn displacements<P: PairKernel>(
    k: P,
    inp: Inputs<'_>,
    mass: f32,
    a: f32,
    dt: f32,
    dx: f32,
    out: &mut [Vec3A],
) -> usize {
    let cap = MAX_SHIFT * dx;
    out.par_iter_mut()
        .enumerate()
        .with_min_len(256)
        .map(|(i, o)| {
            *o = Vec3A::ZERO;
            let xi = Vec3A::from_vec4(inp.xr[i]);
            if !xi.is_finite() {
                return 0;
            }
            let mut grad_c = Vec3A::ZERO;
            let mut div = 0.0_f32;
            let ci = inp.cutoff[i];
            for list in [inp.fluid, inp.walls] {
                for &j in list.row(i) {
                    let j = j as usize;
                    let b = inp.xr[j];
                    let rij = xi - Vec3A::from_vec4(b);
                    let r2 = rij.length_squared();
                    if r2 <= 0.0 {
                        continue; // coincident points: no well-defined gradient
                    }
                    let r = r2.sqrt();
                    // ∇_i W_ij = x_ij·g with eq. (1)'s kernel for per-particle radii.
                    let g = k.dw(r, ci, inp.cutoff[j]) / r;
                    let vj = mass / b.w;
                    grad_c += rij * (g * vj);
                    div -= r2 * g * vj;
                }
            }
            if div < SPLASH_DIVERGENCE {
                return 0;
            }
            let h = 0.5 * inp.cutoff[i];
            let mut d = grad_c * (-a * h * inp.vel[i].length() * dt);
            if div < SURFACE_DIVERGENCE {
                let n = (-grad_c).normalize_or_zero();
                d -= n * d.dot(n);
            }
            let len = d.length();
            if len > cap {
                d *= cap / len;
            }
            *o = d;
            usize::from(len > 0.0)
        })
        .sum()
}
