//! δ-SPH density diffusion: a term added to the continuity equation,
//! `D_i = δ·h·c·Σ_j ψ_ij (x_ji·∇_i W_ij)/r_ij² · V_j`, that damps the high-frequency density
//! (and pressure) noise of weakly compressible SPH. The published forms differ in ψ_ij:
//!
//! - [`molteni2009`] (Molteni & Colagrossi 2009): `ψ_ij = 2(ρ_j − ρ_i)`. It is not zero on a
//!   hydrostatic density field wherever the kernel support is cut off (the free surface, the
//!   layer next to a wall it does not see): there it moves density down the hydrostatic
//!   gradient, at rest.
//! - [`antuono2010`] (Antuono, Colagrossi, Marrone & Molteni 2010): the renormalised δ-SPH,
//!   `ψ_ij = 2(ρ_j − ρ_i) − (⟨∇ρ⟩^L_i + ⟨∇ρ⟩^L_j)·x_ji`, with the renormalised density
//!   gradient `⟨∇ρ⟩^L_i = L_i Σ_j (ρ_j − ρ_i)∇_i W_ij V_j`, `L_i = (Σ_j x_ji ⊗ ∇_i W_ij V_j)⁻¹`:
//!   zero for any linear density field, truncated support or not.
//! - [`fourtakas2019`] (Fourtakas, Dominguez, Vacondio & Rogers 2019, DualSPHysics' DDT):
//!   `ψ_ij = 2[(ρ_j − ρ_i) − (ρ^H_j − ρ^H_i)]`, the hydrostatic part of the density difference
//!   taken out. The published form writes `ρ^H_j − ρ^H_i = ρ0[(1 + ρ0 g·x_ji/B)^{1/γ} − 1]`,
//!   the equation of state's slope taken at ρ0; here it is the hydrostatic balance
//!   `Δp = ρ̄ g·x_ji` through the equation of state's slope at both particles,
//!   `Δρ^H = ρ̄ g·x_ji·(1/c_i² + 1/c_j²)/2` with `c² = dp/dρ = c0²(ρ/ρ0)^{γ−1}`: the same term to
//!   first order, without a `powf` per pair, and zero (to the trapezoid rule's third-order
//!   error) on a hydrostatic column at any depth.
//!
//! Which partners take part: fluid ones always. Wall particles take part in
//! [`fourtakas2019`] only: their density comes from the Adami pressure extrapolation, which
//! includes the hydrostatic head, so their hydrostatic-corrected difference with the fluid is
//! zero at rest and the layer next to a wall gets a full support. In the two other forms a
//! wall's density difference is mostly hydrostatic and would pump density into the floor
//! layer, so walls are left out as in Molteni & Colagrossi's original.

use super::eos;
use super::pair::PairKernel;
use crate::neighbors::NeighborLists;
use glam::{Mat3A, Vec3A, Vec4};
use rayon::prelude::*;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// The density-diffusion form of the continuity equation (`sph.density_diffusion`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum DensityDiffusion {
    /// No diffusion term.
    None,
    /// Molteni & Colagrossi (2009), `ψ = 2(ρ_j − ρ_i)`.
    Molteni,
    /// Antuono et al. (2010), renormalised gradients.
    Antuono,
    /// Fourtakas et al. (2019), hydrostatic-corrected (the default: see the README).
    #[default]
    Fourtakas,
}

impl DensityDiffusion {
    /// Every form, in the order files and the panel list them.
    pub const ALL: [DensityDiffusion; 4] = [
        DensityDiffusion::None,
        DensityDiffusion::Molteni,
        DensityDiffusion::Antuono,
        DensityDiffusion::Fourtakas,
    ];

    /// Name used in files, flags and summaries.
    pub fn name(self) -> &'static str {
        match self {
            DensityDiffusion::None => "none",
            DensityDiffusion::Molteni => "molteni",
            DensityDiffusion::Antuono => "antuono",
            DensityDiffusion::Fourtakas => "fourtakas",
        }
    }

    /// The model's paper, for labels.
    pub fn citation(self) -> &'static str {
        match self {
            DensityDiffusion::None => "off",
            DensityDiffusion::Molteni => "Molteni & Colagrossi 2009",
            DensityDiffusion::Antuono => "Antuono et al. 2010",
            DensityDiffusion::Fourtakas => "Fourtakas et al. 2019",
        }
    }

    /// Parse a name.
    pub fn from_name(s: &str) -> Option<DensityDiffusion> {
        Self::ALL.into_iter().find(|d| d.name() == s)
    }
}

impl std::fmt::Display for DensityDiffusion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl Serialize for DensityDiffusion {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

const NAMES: &[&str] = &["none", "molteni", "antuono", "fourtakas"];

impl<'de> Deserialize<'de> for DensityDiffusion {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = DensityDiffusion;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(r#""none", "molteni", "antuono" or "fourtakas""#)
            }
            // Files of sphlab 0.1 wrote a switch: `true` was Molteni's form.
            fn visit_bool<E: serde::de::Error>(self, v: bool) -> Result<Self::Value, E> {
                Ok(if v {
                    DensityDiffusion::Molteni
                } else {
                    DensityDiffusion::None
                })
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Self::Value, E> {
                DensityDiffusion::from_name(v).ok_or_else(|| E::unknown_variant(v, NAMES))
            }
        }
        // A binary checkpoint is not self-describing: it holds the name.
        if d.is_human_readable() {
            d.deserialize_any(V)
        } else {
            d.deserialize_str(V)
        }
    }
}

/// One form of ψ_ij, evaluated inside the continuity pass.
pub trait Diffusion: Copy + Send + Sync {
    /// Whether the term is evaluated at all.
    const ON: bool = true;
    /// Whether wall partners take part.
    const WALLS: bool;
    /// What the form needs of particle i, computed once per row.
    type Row: Copy;
    /// The row values of particle i.
    fn row(&self, i: usize, rho_i: f32) -> Self::Row;
    /// `ψ_ij` for partner j (`x_ji = x_j − x_i`).
    fn psi(&self, row: Self::Row, i: usize, j: usize, rho_i: f32, rho_j: f32, x_ji: Vec3A) -> f32;
    /// The pair's whole term of `dρ_i/dt`, given `g_ij = (dW_ij/dr)/r` (so that
    /// `x_ji·∇_i W_ij / r² = −g_ij`), the pair's smoothing length `h`, `δ·c` and the particle
    /// mass: the δ-SPH term `δ h c ψ_ij (−g_ij) m/ρ_j`. A form that is not a ψ_ij (the Riemann
    /// solver's pressure jump, [`crate::sph::zhang2017`]) replaces it.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn term(
        &self,
        row: Self::Row,
        i: usize,
        j: usize,
        rho_i: f32,
        rho_j: f32,
        x_ji: Vec3A,
        g_ij: f32,
        h: f32,
        dc: f32,
        mass: f32,
    ) -> f32 {
        dc * h * self.psi(row, i, j, rho_i, rho_j, x_ji) * (-g_ij) * (mass / rho_j)
    }
    /// [`Diffusion::term`] with `x_ji` as three components: the tiled pair loops
    /// ([`crate::sph::tiles`]) keep each lane's arithmetic in plain `f32`, which the compiler
    /// vectorises across lanes. Forms whose ψ reads `x_ji` override it with the same
    /// arithmetic in components.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn term3(
        &self,
        row: Self::Row,
        i: usize,
        j: usize,
        rho_i: f32,
        rho_j: f32,
        x_ji: [f32; 3],
        g_ij: f32,
        h: f32,
        dc: f32,
        mass: f32,
    ) -> f32 {
        self.term(
            row,
            i,
            j,
            rho_i,
            rho_j,
            Vec3A::from_array(x_ji),
            g_ij,
            h,
            dc,
            mass,
        )
    }
}

/// No diffusion.
#[derive(Clone, Copy, Debug)]
pub struct Off;

impl Diffusion for Off {
    const ON: bool = false;
    const WALLS: bool = false;
    type Row = ();
    #[inline]
    fn row(&self, _: usize, _: f32) {}
    #[inline]
    fn psi(&self, _: (), _: usize, _: usize, _: f32, _: f32, _: Vec3A) -> f32 {
        0.0
    }
}

/// Molteni & Colagrossi (2009).
pub mod molteni2009 {
    use super::*;

    /// `ψ_ij = 2(ρ_j − ρ_i)`, fluid partners only.
    #[derive(Clone, Copy, Debug)]
    pub struct Molteni2009;

    impl Diffusion for Molteni2009 {
        const WALLS: bool = false;
        type Row = ();
        #[inline]
        fn row(&self, _: usize, _: f32) {}
        #[inline]
        fn psi(&self, _: (), _: usize, _: usize, rho_i: f32, rho_j: f32, _: Vec3A) -> f32 {
            2.0 * (rho_j - rho_i)
        }
    }
}

/// Antuono, Colagrossi, Marrone & Molteni (2010): the renormalised δ-SPH.
pub mod antuono2010 {
    use super::*;

    /// `ψ_ij = 2(ρ_j − ρ_i) − (⟨∇ρ⟩^L_i + ⟨∇ρ⟩^L_j)·x_ji`, fluid partners only; `grad` holds the
    /// renormalised gradients of [`renormalised_gradient`].
    #[derive(Clone, Copy, Debug)]
    pub struct Antuono2010<'a> {
        /// `⟨∇ρ⟩^L` of every fluid particle.
        pub grad: &'a [Vec3A],
    }

    impl Diffusion for Antuono2010<'_> {
        const WALLS: bool = false;
        type Row = Vec3A;
        #[inline]
        fn row(&self, i: usize, _: f32) -> Vec3A {
            self.grad[i]
        }
        #[inline]
        fn psi(&self, gi: Vec3A, _: usize, j: usize, rho_i: f32, rho_j: f32, x_ji: Vec3A) -> f32 {
            2.0 * (rho_j - rho_i) - (gi + self.grad[j]).dot(x_ji)
        }
    }

    /// Smallest `det(Σ x_ji ⊗ ∇W_ij V_j)` that is inverted (≈ 1 in a full support, ≈ ½ at a
    /// flat free surface); below it (a droplet of a few particles) the gradient is taken as
    /// zero and the form falls back to Molteni's for that particle.
    pub const MIN_DET: f32 = 1e-2;

    /// The renormalised density gradients `⟨∇ρ⟩^L_i` of the fluid rows `0..grad.len()` over
    /// their fluid partners; `xr` holds positions and densities, `mass` the particle mass.
    pub fn renormalised_gradient<P: PairKernel>(
        k: P,
        mass: f32,
        xr: &[Vec4],
        cutoff: &[f32],
        fluid: &NeighborLists,
        grad: &mut [Vec3A],
    ) {
        grad.par_iter_mut()
            .enumerate()
            .with_min_len(256)
            .for_each(|(i, out)| {
                let (xi, rho_i, ci) = (Vec3A::from_vec4(xr[i]), xr[i].w, cutoff[i]);
                let mut m = Mat3A::ZERO;
                let mut b = Vec3A::ZERO;
                for &j in fluid.row(i) {
                    let j = j as usize;
                    let (xj, rho_j) = (Vec3A::from_vec4(xr[j]), xr[j].w);
                    let rij = xi - xj;
                    let r = rij.length();
                    if r <= 0.0 {
                        continue;
                    }
                    let gw = rij * (k.dw(r, ci, cutoff[j]) / r * (mass / rho_j)); // ∇_i W_ij V_j
                    // x_ji ⊗ ∇W: column c is x_ji·(∇W)_c.
                    m += Mat3A::from_cols(-rij * gw.x, -rij * gw.y, -rij * gw.z);
                    b += gw * (rho_j - rho_i);
                }
                let det = m.determinant();
                *out = if det > MIN_DET {
                    m.inverse() * b
                } else {
                    Vec3A::ZERO
                };
            });
    }
}

/// Fourtakas, Dominguez, Vacondio & Rogers (2019): the hydrostatic-corrected δ-SPH.
pub mod fourtakas2019 {
    use super::*;

    /// `ψ_ij = 2[(ρ_j − ρ_i) − ρ̄ g·x_ji (1/c_i² + 1/c_j²)/2]`, fluid and wall partners.
    #[derive(Clone, Copy, Debug)]
    pub struct Fourtakas2019 {
        /// ρ0.
        pub rho0: f32,
        /// 1/c0².
        pub inv_c0_sq: f32,
        /// Gravity.
        pub gravity: Vec3A,
    }

    impl Fourtakas2019 {
        /// `1/c² = (ρ0/ρ)^{γ−1}/c0²`, the inverse slope of the Tait equation of state, from
        /// `1/ρ`.
        #[inline(always)]
        fn inv_c_sq(&self, inv_rho: f32) -> f32 {
            debug_assert_eq!(eos::GAMMA, 7.0);
            let y = self.rho0 * inv_rho;
            let y3 = y * y * y;
            y3 * y3 * self.inv_c0_sq
        }

        /// ψ_ij with `x_ji` in components (`g·x_ji` summed as `Vec3A::dot` sums it, so
        /// both pair loops get the same ψ), given `1/ρ_j`.
        #[inline(always)]
        fn psi3(&self, inv_ci: f32, rho_i: f32, rho_j: f32, inv_rho_j: f32, x: [f32; 3]) -> f32 {
            let g = self.gravity;
            let dp_h = 0.5 * (rho_i + rho_j) * ((g.x * x[0] + g.y * x[1]) + g.z * x[2]);
            let drho_h = dp_h * 0.5 * (inv_ci + self.inv_c_sq(inv_rho_j));
            2.0 * ((rho_j - rho_i) - drho_h)
        }

        /// The whole term, both pair loops: one division per pair (`1/ρ_j` serves `1/c_j²`
        /// and the volume `m/ρ_j`).
        #[inline(always)]
        #[allow(clippy::too_many_arguments)]
        fn term_of(
            &self,
            inv_ci: f32,
            rho_i: f32,
            rho_j: f32,
            x: [f32; 3],
            g_ij: f32,
            h: f32,
            dc: f32,
            mass: f32,
        ) -> f32 {
            let inv_rho_j = 1.0 / rho_j;
            let psi = self.psi3(inv_ci, rho_i, rho_j, inv_rho_j, x);
            dc * h * psi * (-g_ij) * (mass * inv_rho_j)
        }
    }

    impl Diffusion for Fourtakas2019 {
        const WALLS: bool = true;
        type Row = f32;
        #[inline]
        fn row(&self, _: usize, rho_i: f32) -> f32 {
            self.inv_c_sq(1.0 / rho_i)
        }
        #[inline]
        fn psi(&self, inv_ci: f32, _: usize, _: usize, rho_i: f32, rho_j: f32, x_ji: Vec3A) -> f32 {
            self.psi3(inv_ci, rho_i, rho_j, 1.0 / rho_j, x_ji.to_array())
        }
        #[inline]
        fn term(
            &self,
            inv_ci: f32,
            _: usize,
            _: usize,
            rho_i: f32,
            rho_j: f32,
            x_ji: Vec3A,
            g_ij: f32,
            h: f32,
            dc: f32,
            mass: f32,
        ) -> f32 {
            self.term_of(inv_ci, rho_i, rho_j, x_ji.to_array(), g_ij, h, dc, mass)
        }
        #[inline(always)]
        fn term3(
            &self,
            inv_ci: f32,
            _: usize,
            _: usize,
            rho_i: f32,
            rho_j: f32,
            x: [f32; 3],
            g_ij: f32,
            h: f32,
            dc: f32,
            mass: f32,
        ) -> f32 {
            self.term_of(inv_ci, rho_i, rho_j, x, g_ij, h, dc, mass)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::antuono2010::{Antuono2010, renormalised_gradient};
    use super::fourtakas2019::Fourtakas2019;
    use super::molteni2009::Molteni2009;
    use super::*;
    use crate::neighbors::brute;
    use crate::sph::pair::{Symmetrised, Uniform};
    use crate::sph::{CubicSpline, eos};

    /// A 9 × 9 × 9 lattice at spacing 1 with the density `rho(x)`; the lists hold every pair
    /// within `support`.
    fn lattice(rho: impl Fn(Vec3A) -> f32, support: f32) -> (Vec<Vec4>, NeighborLists) {
        let pts: Vec<Vec3A> = (0..729)
            .map(|k| Vec3A::new((k % 9) as f32, ((k / 9) % 9) as f32, (k / 81) as f32))
            .collect();
        let rows = brute::rcut(&pts, support);
        let mut lists = NeighborLists::default();
        lists.build(pts.len(), |i, out| out.extend_from_slice(&rows[i]));
        let xr = pts.iter().map(|p| p.extend(rho(*p))).collect();
        (xr, lists)
    }

    const CENTRE: usize = 4 + 4 * 9 + 4 * 81;
    const CORNER_ROW: usize = 0;

    #[test]
    fn antuonos_renormalised_gradient_is_exact_on_a_linear_field_even_where_cut_off() {
        let a = Vec3A::new(0.3, -0.2, 0.5);
        let rho = |x: Vec3A| 1000.0 + a.dot(x);
        let support = 2.0;
        let (xr, lists) = lattice(rho, support);
        let cutoff = vec![support; xr.len()];
        let mut grad = vec![Vec3A::ZERO; xr.len()];
        renormalised_gradient(
            Uniform(CubicSpline, support),
            1000.0,
            &xr,
            &cutoff,
            &lists,
            &mut grad,
        );
        // Interior and at the lattice's corner (an eighth of the support): the gradient.
        for i in [CENTRE, CORNER_ROW, 40] {
            assert!(
                (grad[i] - a).length() < 1e-3 * a.length(),
                "row {i}: {} against {a}",
                grad[i]
            );
        }
        // So ψ vanishes on every pair, where Molteni's does not.
        let d = Antuono2010 { grad: &grad };
        for i in [CENTRE, CORNER_ROW] {
            let row = d.row(i, xr[i].w);
            for &j in lists.row(i) {
                let j = j as usize;
                let x_ji = Vec3A::from_vec4(xr[j]) - Vec3A::from_vec4(xr[i]);
                let psi = d.psi(row, i, j, xr[i].w, xr[j].w, x_ji);
                assert!(psi.abs() < 2e-3, "ψ_{i},{j} = {psi}");
                let m = Molteni2009.psi((), i, j, xr[i].w, xr[j].w, x_ji);
                assert!((m - 2.0 * a.dot(x_ji)).abs() < 1e-3, "Molteni ψ = {m}");
            }
        }
        // The symmetrised kernel of eq. (1) with per-particle cut-offs: still exact inside.
        let cut: Vec<f32> = (0..xr.len()).map(|k| 1.9 + 0.002 * k as f32).collect();
        renormalised_gradient(
            Symmetrised(CubicSpline),
            1000.0,
            &xr,
            &cut,
            &lists,
            &mut grad,
        );
        assert!(
            (grad[CENTRE] - a).length() < 1e-3 * a.length(),
            "{}",
            grad[CENTRE]
        );
    }

    #[test]
    fn fourtakas_psi_vanishes_on_a_hydrostatic_column_and_not_on_a_disturbed_one() {
        let (rho0, c0, g) = (1000.0_f32, 20.0_f32, 9.81_f32);
        let b = rho0 * c0 * c0 / eos::GAMMA;
        let depth = 0.5;
        let d = Fourtakas2019 {
            rho0,
            inv_c0_sq: 1.0 / (c0 * c0),
            gravity: Vec3A::new(0.0, 0.0, -g),
        };
        // The column in balance, dp/dz = −ρg, the pair's step by the trapezoid rule (f64):
        // p(ρ_j) = p(ρ_i) + ρ̄ g (z_i − z_j). (`eos::hydrostatic_density` starts a run from
        // p = ρ0 g d, which differs by (ρ − ρ0)/ρ0 ≈ 1%.)
        let p = |r: f64| b as f64 * ((r / rho0 as f64).powi(7) - 1.0);
        let r_of_p = |q: f64| rho0 as f64 * (q / b as f64 + 1.0).powf(1.0 / 7.0);
        for (zi, zj) in [(0.0_f32, 0.01_f32), (0.2, 0.19), (0.45, 0.47)] {
            let ri = eos::hydrostatic_density(depth - zi, rho0, g, b) as f64;
            let mut rj = ri;
            for _ in 0..50 {
                rj = r_of_p(p(ri) + 0.5 * (ri + rj) * g as f64 * (zi - zj) as f64);
            }
            let (ri, rj) = (ri as f32, rj as f32);
            let x_ji = Vec3A::new(0.003, 0.0, zj - zi);
            let row = d.row(0, ri);
            let psi = d.psi(row, 0, 1, ri, rj, x_ji);
            // Against the density difference it removes (≈ 0.5 kg/m³ per cm here).
            let scale = (rj - ri).abs();
            assert!(
                psi.abs() < 1e-3 * scale,
                "z {zi}–{zj}: ψ = {psi}, Δρ = {scale}"
            );
            // A disturbance of 1% of the difference is kept.
            let psi = d.psi(row, 0, 1, ri, rj + 0.01 * scale, x_ji);
            assert!((psi - 0.02 * scale).abs() < 2e-3 * scale, "ψ = {psi}");
        }
    }
}
