//! Grad-h terms for a cut-off set by the N-th neighbour (Springel & Hernquist 2002,
//! "Cosmological SPH simulations: the entropy equation", adapted to a constant number of
//! neighbours).
//!
//! Eq. (1) evaluates the symmetrised kernel at each particle's cut-off `c_i` but treats `c_i`
//! as a constant, so the scheme is not the one a Lagrangian `L = Σ m(v²/2 − u(ρ))` gives.
//! In the knn method `c_i = |x_i − x_k|` with `k = k(i)` the N-th nearest neighbour, so
//! `∂c_i/∂x_i = ê_i` and `∂c_i/∂x_k = −ê_i` (`ê_i = (x_i − x_k)/c_i`); the Lagrangian then
//! adds, with `ρ_a = m W(0, c_a) + Σ_j m W̄_aj`:
//!
//! ```text
//! ∂ρ_i/∂c_i = m D_i,   D_i = ∂_c W(0, c_i) + ½ Σ_j ∂_c W(r_ij, c_i)          (j: fluid and walls)
//! Λ_i       = Σ_a m (p_a/ρ_a²) ∂ρ_a/∂c_i
//!           = m² [ (p_i/ρ_i²) D_i + ½ Σ_j (p_j/ρ_j²) ∂_c W(r_ij, c_i) ]      (j: fluid)
//! m dv_a/dt += −Λ_a ê_a + Σ_{l : k(l) = a} Λ_l ê_l                          (a pair force i–k(i))
//! dρ_a/dt   += m [ ċ_a D_a + ½ Σ_j ∂_c W(r_aj, c_j) ċ_j ],  ċ_i = ê_i·(v_i − v_k(i))
//! ```
//!
//! The extra force acts along the line between a particle and its N-th neighbour with equal
//! and opposite parts, so linear and angular momentum stay conserved; the density term keeps
//! the continuity density equal to what summation would give as the cut-offs move. Walls
//! keep a fixed cut-off and feel no force. Where a cut-off is floored (fewer than N
//! candidates) it does not follow a neighbour and gets no term.
use serde::{Deserialize, Serialize};

use super::Kernel;
use super::pair::{Fields, Partners};
use crate::neighbors::knn::DirectedLists;
use glam::Vec3A;
use rayon::prelude::*;

/// Run `$body` with `$k` bound to the kernel of `$kind` (a [`Kernel`], not a pair kernel).
macro_rules! with_kernel {
    ($kind:expr, |$k:ident| $body:expr) => {
        match $kind {
            $crate::sph::KernelKind::Cubic => {
                let $k = $crate::sph::CubicSpline;
                $body
            }
            $crate::sph::KernelKind::Wendland => {
                let $k = $crate::sph::WendlandC2;
                $body
            }
        }
    };
}
pub(crate) use with_kernel;

/// Per-particle values of the grad-h terms, kept between steps (no allocation in a step).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub(crate) struct GradH {
    /// The N-th neighbour `k(i)`, or `u32::MAX` where the cut-off does not follow one.
    kth: Vec<u32>,
    /// `ê_i = (x_i − x_k)/c_i`.
    e: Vec<Vec3A>,
    /// `ċ_i`.
    cdot: Vec<f32>,
    /// `D_i`.
    d: Vec<f32>,
    /// `Λ_i`.
    lambda: Vec<f32>,
    /// CSR of the particles whose N-th neighbour each fluid particle is (`k(l) = a`): the
    /// N-th neighbour sits exactly at the cut-off, where the union lists (`r < max(c_i,
    /// c_j)`) may leave the pair out.
    by_kth_start: Vec<u32>,
    by_kth: Vec<u32>,
    fill: Vec<u32>,
    /// The density rate of the terms.
    pub drho: Vec<f32>,
}

impl GradH {
    /// Find each fluid particle's N-th neighbour, `ê`, `ċ` and `D`, and the density rate
    /// of the terms into [`GradH::drho`]. `f` must hold positions, velocities and
    /// cut-offs of fluid and walls; `n` fluid rows.
    pub(crate) fn density_rate<K: Kernel>(
        &mut self,
        k: K,
        mass: f32,
        f: &Fields<'_>,
        lists: Partners<'_>,
        directed: &DirectedLists,
        n: usize,
    ) {
        self.kth.resize(n, u32::MAX);
        self.e.resize(n, Vec3A::ZERO);
        self.cdot.resize(n, 0.0);
        self.d.resize(n, 0.0);
        self.drho.resize(n, 0.0);
        (
            &mut self.kth[..n],
            &mut self.e[..n],
            &mut self.cdot[..n],
            &mut self.d[..n],
        )
            .into_par_iter()
            .enumerate()
            .with_min_len(512)
            .for_each(|(i, (kth, e, cdot, d))| {
                let (xi, ci) = (f.pos[i], f.cutoff[i]);
                let far = directed
                    .row(i)
                    .iter()
                    .map(|&j| (j, (xi - f.pos[j as usize]).length()))
                    .max_by(|a, b| a.1.total_cmp(&b.1));
                (*kth, *e, *cdot) = match far {
                    Some((j, r)) if r > 0.0 && (r - ci).abs() <= 1e-4 * ci => {
                        let ej = (xi - f.pos[j as usize]) / r;
                        (j, ej, ej.dot(f.vel[i] - f.vel[j as usize]))
                    }
                    _ => (u32::MAX, Vec3A::ZERO, 0.0),
                };
                let mut sum = 0.0;
                for list in [lists.fluid, lists.walls] {
                    for &j in list.row(i) {
                        sum += k.dw_dsupport((xi - f.pos[j as usize]).length(), ci);
                    }
                }
                *d = k.dw_dsupport(0.0, ci) + 0.5 * sum;
            });
        let (cdot, d) = (&self.cdot, &self.d);
        self.drho[..n]
            .par_iter_mut()
            .enumerate()
            .with_min_len(512)
            .for_each(|(i, out)| {
                let xi = f.pos[i];
                let mut sum = 0.0;
                for &j in lists.fluid.row(i) {
                    let j = j as usize;
                    if cdot[j] != 0.0 {
                        let r = (xi - f.pos[j]).length();
                        sum += k.dw_dsupport(r, f.cutoff[j]) * cdot[j];
                    }
                }
                *out = mass * (cdot[i] * d[i] + 0.5 * sum);
            });
    }

    /// Add the terms' accelerations to `acc` (fluid rows), from the densities and pressures
    /// in `f` and the geometry of the last [`GradH::density_rate`].
    pub(crate) fn add_forces<K: Kernel>(
        &mut self,
        k: K,
        mass: f32,
        f: &Fields<'_>,
        lists: Partners<'_>,
        acc: &mut [Vec3A],
    ) {
        let n = acc.len();
        self.lambda.resize(n, 0.0);
        let d = &self.d;
        let pr = |j: usize| f.pressure[j] / (f.rho[j] * f.rho[j]);
        self.lambda[..n]
            .par_iter_mut()
            .enumerate()
            .with_min_len(512)
            .for_each(|(i, l)| {
                let (xi, ci) = (f.pos[i], f.cutoff[i]);
                let mut sum = 0.0;
                for &j in lists.fluid.row(i) {
                    let j = j as usize;
                    sum += pr(j) * k.dw_dsupport((xi - f.pos[j]).length(), ci);
                }
                *l = mass * mass * (pr(i) * d[i] + 0.5 * sum);
            });
        // Invert k(l) (serial counting sort, O(n), deterministic).
        let (start, by, fill) = (&mut self.by_kth_start, &mut self.by_kth, &mut self.fill);
        start.clear();
        start.resize(n + 1, 0);
        for &k in &self.kth[..n] {
            if (k as usize) < n {
                start[k as usize + 1] += 1;
            }
        }
        for a in 0..n {
            start[a + 1] += start[a];
        }
        by.clear();
        by.resize(start[n] as usize, 0);
        fill.clear();
        fill.extend_from_slice(&start[..n]);
        for (l, &k) in self.kth[..n].iter().enumerate() {
            if (k as usize) < n {
                by[fill[k as usize] as usize] = l as u32;
                fill[k as usize] += 1;
            }
        }
        let (lambda, e) = (&self.lambda, &self.e);
        let (start, by) = (&self.by_kth_start, &self.by_kth);
        let inv_m = 1.0 / mass;
        acc.par_iter_mut()
            .enumerate()
            .with_min_len(512)
            .for_each(|(a, out)| {
                let mut force = -lambda[a] * e[a];
                for &l in &by[start[a] as usize..start[a + 1] as usize] {
                    let l = l as usize;
                    force += lambda[l] * e[l];
                }
                *out += force * inv_m;
            });
    }
}
