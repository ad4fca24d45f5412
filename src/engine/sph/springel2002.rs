//! Constant N the smooth way: support radii from the h–ρ condition of Springel & Hernquist
//! (2002, "Cosmological smoothed particle hydrodynamics simulations: the entropy equation",
//! MNRAS 333, 649), with their Ω grad-h terms (also Price 2012, "Smoothed particle
//! hydrodynamics and magnetohydrodynamics", J. Comput. Phys. 231, 759, §2.4).
//!
//! The paper's knn sets `R_i` to the distance of the N-th neighbour, which jumps whenever the
//! neighbours change order. Here `R_i` solves the smooth condition
//!
//! ```text
//! (4π/3)·R_i³·n_i(R_i) = N,    n_i(R) = W(0, R) + Σ_j W(r_ij, R)      (j: fluid and walls)
//! ```
//!
//! so that `R_i` is a differentiable function of the positions: a particle's kernel volume
//! holds N particles on average, weighted by the kernel. For equal masses `ρ_i = m·n_i`, so
//! the condition ties R to the summation density (`∂R_i/∂ρ_i = −R_i/(3ρ_i)`), and the
//! Lagrangian `L = Σ m(v²/2 − e(ρ))` gives (Price 2012, eqs. 33–35)
//!
//! ```text
//! Ω_i      = 1 + R_i/(3 n_i) · Σ_j ∂W(r_ij, R_i)/∂R                      (self term included)
//! dv_i/dt  = −Σ_j m [ p_i/(Ω_i ρ_i²) ∇_i W(r_ij, R_i) + p_j/(Ω_j ρ_j²) ∇_i W(r_ij, R_j) ]
//! ```
//!
//! which conserves momentum pairwise and energy exactly in the time-continuous limit. The
//! solver runs the symmetrised pair pass of eq. (1) with `p/(Ωρ²)` packed in place of
//! `p/ρ²`, and [`add_forces`] adds what separates the two: since
//! `a·dW_i + b·dW_j = (a + b)·½(dW_i + dW_j) + ½(a − b)(dW_i − dW_j)`, the second term.
//! The artificial viscosity keeps the symmetrised gradient (it conserves momentum with any
//! symmetric one). Walls keep their fixed cut-off and Ω = 1.
use serde::{Deserialize, Serialize};

use super::Kernel;
use super::pair::Partners;
use crate::neighbors::NeighborLists;
use glam::{Vec3A, Vec4};
use rayon::prelude::*;
use std::cell::RefCell;
use std::f32::consts::PI;

/// Relative tolerance on `R_i` of the Newton–Raphson iteration (SWIFT uses 1e-4 on h):
/// quadratic convergence makes the last step's error far smaller.
pub const TOLERANCE: f32 = 1e-5;

/// Most iterations of a row (SWIFT's limit).
pub const MAX_ITERATIONS: u32 = 30;

/// What a solve reports.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SolveReport {
    /// Rows whose radius reached the bound of their candidates (too few candidates to hold
    /// N in the kernel-weighted sense).
    pub capped: usize,
    /// Rows that did not converge within [`MAX_ITERATIONS`].
    pub unconverged: usize,
    /// Newton iterations summed over the rows.
    pub iterations: u64,
    /// Rows solved.
    pub rows: u64,
}

impl SolveReport {
    /// The counts of both reports added (e.g. over the steps of a run).
    pub fn merge(self, o: SolveReport) -> SolveReport {
        SolveReport {
            capped: self.capped + o.capped,
            unconverged: self.unconverged + o.unconverged,
            iterations: self.iterations + o.iterations,
            rows: self.rows + o.rows,
        }
    }
}

/// What one row's solve gives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Row {
    /// The support radius `R_i`.
    pub radius: f32,
    /// `n_i(R_i)`, the number density (1/m³).
    pub number_density: f32,
    /// `Ω_i`.
    pub omega: f32,
    /// Iterations taken.
    pub iterations: u32,
    /// The radius is the bound (the condition cannot be met within it).
    pub capped: bool,
    /// No convergence within [`MAX_ITERATIONS`].
    pub unconverged: bool,
}

/// `(4π/3)R³·n(R)`, its derivative in R, `n(R)` and `∂n/∂R`, over the distances `r` (self
/// excluded). A 3-D kernel is `W(r, R) = R⁻³·W(r/R, 1)`, so the count is
/// `(4π/3)·Σ W(q_j, 1)` with `q = r/R`: the kernel is evaluated at unit support (its
/// normalisation folds to constants) and `R³` cancels.
#[inline]
fn count<K: Kernel>(k: K, r: &[f32], radius: f32) -> (f32, f32, f32, f32) {
    let inv = 1.0 / radius;
    let (w0, _) = k.unit(0.0);
    let (mut sw, mut sqdw) = (w0, 0.0_f32);
    for &x in r {
        // Beyond the support both are zero: no branch on the distance.
        let q = x * inv;
        let (w, dw) = k.unit(q);
        sw += w;
        sqdw += q * dw;
    }
    let v = 4.0 / 3.0 * PI;
    let inv3 = inv * inv * inv;
    // ∂/∂R of W(q, 1) is −q·W'(q, 1)/R; of R⁻³·W(q, 1) it is −R⁻⁴(3W + q·W').
    (
        v * sw,
        -v * inv * sqdw,
        inv3 * sw,
        -inv3 * inv * (3.0 * sw + sqdw),
    )
}

/// Solve the condition for one row from the distances to its candidates, starting from
/// `guess`, with `R ≤ bound`. Newton–Raphson runs on `ln count` against `ln R`, whose slope
/// is `3Ω` (the count grows about as R³, so the iteration is nearly linear there); the
/// count is non-decreasing in R, so steps that leave the bracket are replaced by bisection
/// (in `ln R`). `r` is reordered: the distances beyond the bracket are dropped as it
/// shrinks, so later iterations visit fewer.
pub fn solve_row<K: Kernel>(k: K, n: f32, r: &mut [f32], guess: f32, bound: f32) -> Row {
    let mut len = r.len();
    let (mut lo, mut hi) = (0.0_f32, bound);
    let mut x = if guess > 0.0 && guess < bound {
        guess
    } else {
        0.5 * bound
    };
    let ln_n = n.ln();
    let mut iterations = 0;
    let mut converged = false;
    while iterations < MAX_ITERATIONS {
        iterations += 1;
        let (c, dc, _, _) = count(k, &r[..len], x);
        let f = c.ln() - ln_n;
        if f == 0.0 {
            converged = true;
            break;
        }
        if f < 0.0 {
            lo = x;
        } else {
            hi = x;
            // Partners at or beyond `hi` weigh nothing from now on.
            let mut kept = 0;
            for t in 0..len {
                let d = r[t];
                r[kept] = d;
                kept += (d < hi) as usize;
            }
            len = kept;
        }
        // d ln c / d ln R = R·c'/c = 3Ω; where it vanishes (no partner inside R yet) the
        // step assumes the uniform R³ growth.
        let slope = x * dc / c;
        let newton = x * (-f / if slope > 0.1 { slope } else { 3.0 }).exp();
        let next = if newton >= lo && newton <= hi {
            newton
        } else if lo > 0.0 {
            (lo * hi).sqrt()
        } else {
            0.5 * hi
        };
        let step = (next - x).abs();
        x = next;
        if step <= TOLERANCE * x {
            converged = true;
            break;
        }
    }
    let r = &r[..len];
    let (mut c, _, mut s, mut ds) = count(k, r, x);
    // Bisection towards the bound ends a little inside it: the count tells.
    let capped = c < n * (1.0 - 1e-3) && x >= bound * (1.0 - 1e-3);
    if capped {
        x = bound;
        (c, _, s, ds) = count(k, r, x);
    }
    let _ = c;
    Row {
        radius: x,
        number_density: s,
        omega: 1.0 + x * ds / (3.0 * s),
        iterations,
        capped,
        unconverged: !converged,
    }
}

/// Where a solve reads and writes.
pub(crate) struct Solve<'a> {
    /// Positions (fluid, then walls).
    pub pos: &'a [Vec3A],
    /// Candidate partners of each fluid row: fluid and walls.
    pub candidates: (&'a NeighborLists, &'a NeighborLists),
    /// The radius within which each row's candidates are complete (indexed like `pos`).
    pub reach: &'a [f32],
    /// How far inside `reach` the radius must stay (the bound is `reach − slack`).
    pub slack: f32,
}

thread_local! {
    /// A row's candidate distances, kept per worker thread (no allocation in a warm step).
    static DISTANCES: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

/// Solve every fluid row `0..radius.len()`: `radius` holds the starting guesses and receives
/// `R_i`; `rho` receives the summation density `m·n_i` at `R_i` and `omega` receives `Ω_i`.
pub(crate) fn solve<K: Kernel>(
    k: K,
    n: usize,
    mass: f32,
    s: Solve<'_>,
    radius: &mut [f32],
    rho: &mut [f32],
    omega: &mut [f32],
) -> SolveReport {
    let target = n as f32;
    let (fluid, walls) = s.candidates;
    radius
        .par_iter_mut()
        .zip(rho.par_iter_mut())
        .zip(omega.par_iter_mut())
        .enumerate()
        .with_min_len(256)
        .map(|(i, ((rad, rho), om))| {
            let x = s.pos[i];
            let bound = s.reach[i] - s.slack;
            let row = DISTANCES.with_borrow_mut(|d| {
                d.clear();
                // Candidates beyond the bound cannot be partners of this row's kernel.
                for &j in fluid.stored_row(i).iter().chain(walls.stored_row(i)) {
                    let r = (x - s.pos[j as usize]).length();
                    if r < bound {
                        d.push(r);
                    }
                }
                solve_row(k, target, &mut d[..], *rad, bound)
            });
            *rad = row.radius;
            *rho = mass * row.number_density;
            *om = row.omega;
            SolveReport {
                capped: row.capped as usize,
                unconverged: row.unconverged as usize,
                iterations: row.iterations as u64,
                rows: 1,
            }
        })
        .reduce(SolveReport::default, SolveReport::merge)
}

/// Add to `acc` (fluid rows) the part of the grad-h pressure force that the symmetrised
/// pass leaves out: `−Σ_j m·½(P_i − P_j)(dW(r, R_i) − dW(r, R_j))·x_ij/r` with
/// `P = p/(Ωρ²)` as packed in `vp.w`. Antisymmetric in i and j, so momentum stays
/// conserved pairwise.
pub(crate) fn add_forces<K: Kernel>(
    k: K,
    mass: f32,
    xr: &[Vec4],
    vp: &[Vec4],
    cutoff: &[f32],
    lists: Partners<'_>,
    acc: &mut [Vec3A],
) {
    acc.par_iter_mut()
        .enumerate()
        .with_min_len(256)
        .for_each(|(i, out)| {
            let (xi, pi) = (Vec3A::from_vec4(xr[i]), vp[i].w);
            let inv_i = 1.0 / cutoff[i];
            let inv_i4 = (inv_i * inv_i) * (inv_i * inv_i);
            let mut a = Vec3A::ZERO;
            for &j in lists.fluid.row(i).iter().chain(lists.walls.row(i)) {
                let j = j as usize;
                let rij = xi - Vec3A::from_vec4(xr[j]);
                let r2 = rij.length_squared();
                if r2 <= 0.0 {
                    continue;
                }
                let r = r2.sqrt();
                let inv_j = 1.0 / cutoff[j];
                let inv_j4 = (inv_j * inv_j) * (inv_j * inv_j);
                // dW/dr(r, R) = R⁻⁴·W'(r/R, 1): one division per pair for both kernels.
                let dw = inv_i4 * k.unit(r * inv_i).1 - inv_j4 * k.unit(r * inv_j).1;
                a -= rij * ((pi - vp[j].w) * dw / r);
            }
            *out += a * (0.5 * mass);
        });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sph::{CubicSpline, WendlandC2};

    /// Distances of a cubic lattice of unit spacing to its origin point, self excluded.
    fn lattice(reach: f32) -> Vec<f32> {
        let k = reach.ceil() as i32;
        let mut r = Vec::new();
        for x in -k..=k {
            for y in -k..=k {
                for z in -k..=k {
                    let d = ((x * x + y * y + z * z) as f32).sqrt();
                    if d > 0.0 && d < reach {
                        r.push(d);
                    }
                }
            }
        }
        r
    }

    /// In a unit lattice the kernel sum is close to 1 per unit volume, so the radius is
    /// close to rN of eq. (2); the condition holds at the result, Ω is near 1 and the
    /// iteration converges from a poor guess.
    #[test]
    fn lattice_radius_meets_the_condition() {
        let r = lattice(6.0);
        for n in [35.0_f32, 57.0, 100.0] {
            let r_n = (3.0 * n / (4.0 * PI)).cbrt();
            for (row, kernel) in [
                (
                    solve_row(CubicSpline, n, &mut r.clone(), 0.6 * r_n, 6.0),
                    "cubic",
                ),
                (
                    solve_row(WendlandC2, n, &mut r.clone(), 1.4 * r_n, 6.0),
                    "wendland",
                ),
            ] {
                assert!(!row.capped && !row.unconverged, "{kernel} N {n}: {row:?}");
                let got = 4.0 / 3.0 * PI * row.radius.powi(3) * row.number_density;
                assert!((got - n).abs() < 1e-3 * n, "{kernel} N {n}: count {got}");
                assert!((row.radius / r_n - 1.0).abs() < 0.05, "{kernel}: {row:?}");
                assert!((row.omega - 1.0).abs() < 0.1, "{kernel}: {row:?}");
                assert!(row.iterations <= 8, "{kernel}: {row:?}");
            }
        }
    }

    /// With too few candidates the radius stops at the bound and the row says so.
    #[test]
    fn too_few_candidates_cap_the_radius() {
        let mut r = lattice(2.0); // 32 points
        let row = solve_row(CubicSpline, 100.0, &mut r, 1.5, 2.5);
        assert!(row.capped, "{row:?}");
        assert_eq!(row.radius, 2.5);
    }

    /// Ω is the derivative the grad-h terms need: `Ω = 1 − (∂R/∂ρ)·Σ m ∂W/∂R` with
    /// `R ∝ ρ^{-1/3}`, i.e. `d ln(count)/d ln R / 3` at fixed positions.
    #[test]
    fn omega_is_the_log_derivative_of_the_count() {
        let r = lattice(6.0);
        let row = solve_row(CubicSpline, 57.0, &mut r.clone(), 2.0, 6.0);
        let c = |x: f32| count(CubicSpline, &r, x).0 as f64;
        let (x, h) = (row.radius as f64, 1e-3 * row.radius as f64);
        let dlog = (c((x + h) as f32).ln() - c((x - h) as f32).ln()) / (2.0 * h / x);
        assert!(
            (dlog / 3.0 - row.omega as f64).abs() < 1e-3,
            "{dlog} {row:?}"
        );
    }
}
