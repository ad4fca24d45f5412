//! Walls made of fixed boundary particles with the pressure extrapolation of Adami, Hu &
//! Adams (2012): a wall particle takes the Shepard average of its fluid neighbours'
//! pressures plus the hydrostatic head between them,
//! `p_w = (Σ p_f W_wf + g·Σ ρ_f (x_w − x_f) W_wf) / Σ W_wf`, and its density from the
//! inverse equation of state. The resulting pressure force keeps fluid out of the walls
//! and gives the right hydrostatic pressure at the wall.

use super::forces::{Fields, PairKernel};
use super::{SphParams, eos};
use crate::neighbors::NeighborLists;
use glam::Vec3A;
use rayon::prelude::*;

/// Compute pressure and density of the walls that have fluid partners: `rows[r]` is the
/// wall particle of row `r` of `lists` (its fluid partners). Results go into `out`
/// (pressure, density) in the same order, for the caller to scatter.
pub fn wall_pressure<P: PairKernel>(
    k: P,
    p: &SphParams,
    f: Fields<'_>,
    lists: &NeighborLists,
    rows: &[u32],
    out: &mut Vec<(f32, f32)>,
) {
    let b = p.stiffness();
    let g = p.gravity;
    out.resize(rows.len(), (0.0, p.rho0));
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
            for &j in lists.row(r) {
                let j = j as usize;
                let d = xw - f.pos[j];
                let wt = k.w(d.length(), cw, f.cutoff[j]);
                sum_w += wt;
                sum_p += f.pressure[j] * wt;
                sum_rho_r += d * (f.rho[j] * wt);
            }
            let pw = if sum_w > 0.0 {
                // Clamped at zero: a wall that pulls fluid towards it would glue splashes on.
                ((sum_p + g.dot(sum_rho_r)) / sum_w).max(0.0)
            } else {
                0.0
            };
            *o = (pw, eos::density(pw, p.rho0, b));
        });
}
