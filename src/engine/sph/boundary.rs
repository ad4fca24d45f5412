//! Walls made of fixed boundary particles with the pressure extrapolation of Adami, Hu &
//! Adams (2012): a wall particle takes the Shepard average of its fluid neighbours'
//! pressures plus the hydrostatic head between them,
//! `p_w = (Σ p_f W_wf + g·Σ ρ_f (x_w − x_f) W_wf) / Σ W_wf`, and its density from the
//! inverse equation of state. The resulting pressure force keeps fluid out of the walls
//! and gives the right hydrostatic pressure at the wall.
//!
//! For no-slip walls with laminar viscosity the same pass extrapolates the velocity it sees,
//! `v_w = 2·v_wall − Σ v_f W_wf / Σ W_wf` (Adami, Hu & Adams 2012; the walls are at rest).
use serde::{Deserialize, Serialize};

use super::pair::{Fields, PairKernel};
use super::{Slip, SphParams, eos};
use crate::neighbors::NeighborLists;
use glam::Vec3A;
use rayon::prelude::*;

/// What the fluid sees of one wall particle.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub(crate) struct WallState {
    /// Pressure (Pa).
    pub pressure: f32,
    /// Density from the equation of state at the unclamped extrapolated pressure (kg/m³).
    pub density: f32,
    /// Velocity seen by the laminar viscosity (zero for free-slip walls and with ν = 0).
    pub velocity: Vec3A,
}

/// Compute pressure, density and (no-slip) velocity of the walls that have fluid partners:
/// `rows[r]` is the wall particle of row `r` of `lists` (its fluid partners). Results go
/// into `out` in the same order, for the caller to scatter.
pub(crate) fn wall_pressure<P: PairKernel>(
    k: P,
    p: &SphParams,
    f: Fields<'_>,
    lists: &NeighborLists,
    rows: &[u32],
    out: &mut Vec<WallState>,
) {
    let b = p.stiffness();
    let g = p.gravity;
    let no_slip = p.slip == Slip::NoSlip && p.viscosity > 0.0;
    out.resize(
        rows.len(),
        WallState {
            pressure: 0.0,
            density: p.rho0,
            velocity: Vec3A::ZERO,
        },
    );
    out.par_iter_mut()
        .zip(rows.par_iter())
        .enumerate()
        .with_min_len(256)
        .for_each(|(r, (o, &w))| {
            let w = w as usize;
            let (xw, cw) = (f.pos[w], f.cutoff[w]);
            let mut sum_w = 0.0_f32;
            let mut sum_p = 0.0_f32;
            let mut sum_rho_r = Vec3A::ZERO;
            let mut sum_v = Vec3A::ZERO;
            for &j in lists.row(r) {
                let j = j as usize;
                let d = xw - f.pos[j];
                let wt = k.w(d.length(), cw, f.cutoff[j]);
                sum_w += wt;
                sum_p += f.pressure[j] * wt;
                sum_rho_r += d * (f.rho[j] * wt);
                if no_slip {
                    sum_v += f.vel[j] * wt;
                }
            }
            let extrapolated = if sum_w > 0.0 {
                (sum_p + g.dot(sum_rho_r)) / sum_w
            } else {
                0.0
            };
            // The pressure is clamped at zero: a wall that pulls fluid towards it would glue
            // splashes on. The density is not: it only enters the density diffusion, which
            // must see the hydrostatic field continued into the wall, also above the surface.
            let pw = extrapolated.max(0.0);
            let velocity = if no_slip && sum_w > 0.0 {
                -sum_v / sum_w
            } else {
                Vec3A::ZERO
            };
            *o = WallState {
                pressure: pw,
                density: eos::density(extrapolated, p.rho0, b),
                velocity,
            };
        });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbors::brute;
    use crate::sph::pair::Uniform;
    use crate::sph::{CubicSpline, DensityDiffusion, eos};

    fn params(slip: Slip) -> SphParams {
        SphParams {
            rho0: 1000.0,
            speed_of_sound: 20.0,
            alpha: 0.02,
            viscosity: 1.0e-6, // the no-slip velocity is extrapolated for the laminar term only
            gravity: Vec3A::new(0.0, 0.0, -9.81),
            kernel: Default::default(),
            density: Default::default(),
            density_update: Default::default(),
            scheme: Default::default(),
            shifting: Default::default(),
            shifting_coefficient: 2.0,
            diffusion: DensityDiffusion::Fourtakas,
            delta: 0.1,
            grad_h: false,
            slip,
            cfl: 0.2,
            fixed_dt: None,
            mass: 1.0e-3,
        }
    }

    /// Fluid on a 1 cm lattice above z = 0 (7 × 7 × 4 sites), water `depth` deep with
    /// hydrostatic pressure, moving at `u`; one wall particle half a spacing below the floor's
    /// face, under the middle. Returns what the wall gets.
    fn wall_under(depth: f32, u: Vec3A, slip: Slip) -> WallState {
        let dx = 0.01_f32;
        let support = 2.0 * dx;
        let mut pos: Vec<Vec3A> = (0..196)
            .map(|k| {
                let (i, j, l) = (k % 7, (k / 7) % 7, k / 49);
                Vec3A::new(i as f32 - 3.0, j as f32 - 3.0, l as f32 + 0.5) * dx
            })
            .collect();
        let nf = pos.len();
        pos.push(Vec3A::new(0.0, 0.0, -0.5 * dx));
        let p = params(slip);
        let g = 9.81;
        let pressure: Vec<f32> = pos.iter().map(|x| 1000.0 * g * (depth - x.z)).collect();
        let rho: Vec<f32> = pressure
            .iter()
            .map(|&q| eos::density(q, 1000.0, p.stiffness()))
            .collect();
        let mut vel = vec![u; nf];
        vel.push(Vec3A::ZERO);
        let cutoff = vec![support; pos.len()];
        let rows = brute::rcut(&pos, support);
        let fluid_of_wall: Vec<u32> = rows[nf]
            .iter()
            .copied()
            .filter(|&j| (j as usize) < nf)
            .collect();
        assert!(fluid_of_wall.len() >= 9, "{} partners", fluid_of_wall.len());
        let mut lists = NeighborLists::default();
        lists.build(1, |_, out| out.extend_from_slice(&fluid_of_wall));
        let f = Fields {
            pos: &pos,
            vel: &vel,
            rho: &rho,
            pressure: &pressure,
            cutoff: &cutoff,
        };
        let mut out = Vec::new();
        wall_pressure(
            Uniform(CubicSpline, support),
            &p,
            f,
            &lists,
            &[nf as u32],
            &mut out,
        );
        out[0]
    }

    #[test]
    fn adamis_extrapolation_gives_the_hydrostatic_wall_pressure_and_mirrors_the_velocity() {
        let u = Vec3A::new(0.3, -0.1, 0.05);
        // Fluid densities vary by 0.1%: the head Σρ_f g·(x_w − x_f) is exact to that.
        let w = wall_under(0.1, u, Slip::NoSlip);
        let exact = 1000.0 * 9.81 * (0.1 + 0.005);
        assert!(
            (w.pressure / exact - 1.0).abs() < 2e-3,
            "{} vs {exact}",
            w.pressure
        );
        assert!(
            (w.density - eos::density(w.pressure, 1000.0, params(Slip::NoSlip).stiffness())).abs()
                < 1e-3
        );
        // No slip: 2·v_wall − ṽ with the wall at rest and uniform fluid velocity: −u.
        assert!((w.velocity + u).length() < 1e-5, "{}", w.velocity);
        // Free slip: the viscous terms do not use an extrapolated velocity.
        assert_eq!(wall_under(0.1, u, Slip::Free).velocity, Vec3A::ZERO);
    }

    #[test]
    fn a_wall_under_tension_pushes_nothing_but_keeps_the_continued_density() {
        // Fluid "above" a surface below it: the extrapolation is negative.
        let w = wall_under(-0.05, Vec3A::ZERO, Slip::NoSlip);
        assert_eq!(w.pressure, 0.0);
        assert!(w.density < 1000.0, "{}", w.density);
    }
}
