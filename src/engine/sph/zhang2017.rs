//! The Riemann-solver WCSPH of Zhang, Hu & Adams (2017), *A weakly compressible SPH method
//! based on a low-dissipation Riemann solver*, J. Comput. Phys. 335, 605–620, as SPHinXsys
//! ships it (`AcousticRiemannSolver`).
//!
//! Each pair i–j is an acoustic Riemann problem along the unit vector `e = x_ji/r` from i to j,
//! with the left state `(ρ_i, U_L = v_i·e, p_i)` and the right one `(ρ_j, U_R = v_j·e, p_j)`.
//! Linearised, with one impedance ρ0·c0 for the whole fluid, its interface state is
//!
//! - `P* = (p_i + p_j)/2 + ½ ρ0 β (U_L − U_R)`, with the low-dissipation limiter
//!   `β = min(η·max(U_L − U_R, 0), c0)`, η = 3: no dissipation where the pair separates
//!   (an expansion wave), a dissipation growing with the compression and capped at the full
//!   acoustic one;
//! - `U* = (U_L + U_R)/2 + (p_i − p_j)/(2 ρ0 c0)`, unlimited.
//!
//! P* replaces the pair pressure of the momentum equation,
//! `dv_i/dt = −Σ_j m_j 2P*/(ρ_i ρ_j) ∇_i W_ij` (symmetric in i and j: momentum is conserved
//! pair by pair), and U* the velocity of the continuity equation,
//! `dρ_i/dt = 2ρ_i Σ_j V_j (v_i − v*)·∇_i W_ij`, which is the usual `Σ_j m_j v_ij·∇_i W_ij`
//! (taken here in that form, equal to first order in the density ratio) plus the pressure
//! jump `ρ_i Σ_j V_j (p_i − p_j)/(ρ0 c0) (e·∇_i W_ij)`. The two jumps are the scheme's whole
//! numerical dissipation: it takes the place of the artificial viscosity and of the δ-SPH
//! density diffusion. With per-particle cut-offs (knn) `∇_i W_ij` is the symmetrised kernel's
//! of eq. (1), so both sums stay antisymmetric in i and j.
//!
//! The continuity equation's pressure jump is taken without its hydrostatic part,
//! `Δp = p_i − p_j − ρ̄_ij g·x_ij`: a fluid at rest under gravity is no acoustic wave, and
//! where the kernel support is cut (the free surface, the walls) the jump of the hydrostatic
//! gradient would not cancel over the partners and sets the still tank ringing, as the
//! hydrostatic density difference does in δ-SPH's diffusion (Fourtakas et al. 2019 take it
//! out the same way).
//!
//! Walls take part as partners with the pressure extrapolated from the fluid (Adami et al.
//! 2012, hydrostatic head included). In the momentum equation a wall pair's velocity jump is
//! taken along the wall's normal with the wall's velocity, `ΔU = 2(v_i − v_wall)·n`, and its
//! dissipation acts along n, as SPHinXsys solves its wall contacts: a particle sliding along
//! the wall sees no approaching partner ([`super::forces::fluid_forces`]). The slip condition
//! acts through the laminar viscosity only.
use serde::{Deserialize, Serialize};

use super::diffusion::Diffusion;
use super::eos;
use super::pair::Pair;
use glam::Vec3A;

/// η of the low-dissipation limiter.
pub const ETA: f32 = 3.0;

/// `2(P* − P̄) = ρ0 β (U_L − U_R)`, the pressure jump that the limited Riemann solver adds to
/// the pair's `p_i + p_j`; `du = U_L − U_R`, positive when the pair approaches.
#[inline]
pub fn pressure_jump(du: f32, rho0: f32, c0: f32) -> f32 {
    rho0 * du * (ETA * du.max(0.0)).min(c0)
}

/// The Riemann solver's pair coefficient `2P*/(ρ_i ρ_j)`, with the pair's approach along
/// x_ij, `U_L − U_R = −v_ij·x_ij/r`, limited by [`pressure_jump`]. The acceleration is
/// `−m·coef·∇_i W_ij` (the scalar and the tiled force loops both call it).
#[inline(always)]
pub(crate) fn pair_coefficient(q: Pair, rho0: f32, c0: f32) -> f32 {
    let pij = super::pair::pressure_sum(q);
    let du = if q.r2 > 0.0 { -q.vr / q.r2.sqrt() } else { 0.0 };
    (pij + pressure_jump(du, rho0, c0)) / (q.rhoi * q.rhoj)
}

/// The Riemann solver's wall term of a fluid–wall pair (SPHinXsys' `Contact<Wall>`): the
/// pressure sum `p_i + p_w` along `∇_i W_ij`, and the pressure jump of the approach along the
/// wall's inward normal n, `ΔU = −2 v_i·n` (walls at rest), along n with the gradient's
/// magnitude. Returns `(f_p, f_d)`: the acceleration is `−∇_i W_ij·f_p − n·f_d`.
/// `sn = 2 v_i·n`, `rg = r_ij·g_ij = dW/dr`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn wall_terms(
    m: f32,
    pij: f32,
    sn: f32,
    rhoi: f32,
    rhoj: f32,
    rg: f32,
    rho0: f32,
    c0: f32,
) -> (f32, f32) {
    let inv = m / (rhoi * rhoj);
    let jump = pressure_jump(-sn, rho0, c0);
    (pij * inv, jump * inv * rg)
}

/// The continuity equation's Riemann term, `ρ_i V_j (p_i − p_j)/(ρ0 c0) (e·∇_i W_ij)`, as a
/// form of the density pass; fluid and wall partners.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct Zhang2017 {
    /// ρ0.
    pub rho0: f32,
    /// Stiffness B of the equation of state.
    pub stiffness: f32,
    /// 1/(ρ0 c0).
    pub inv_impedance: f32,
    /// Gravity (m/s²): the hydrostatic part of the pressure jump is left out.
    pub gravity: Vec3A,
}

impl Zhang2017 {
    #[inline]
    fn pressure(&self, rho: f32) -> f32 {
        eos::pressure(rho, self.rho0, self.stiffness)
    }
}

impl Diffusion for Zhang2017 {
    const WALLS: bool = true;
    /// `p_i`.
    type Row = f32;
    #[inline]
    fn row(&self, _: usize, rho_i: f32) -> f32 {
        self.pressure(rho_i)
    }
    #[inline]
    fn psi(&self, _: f32, _: usize, _: usize, _: f32, _: f32, _: Vec3A) -> f32 {
        0.0 // not a ψ form: `term` is the whole contribution
    }
    #[inline]
    fn term(
        &self,
        p_i: f32,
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
        self.term3(p_i, i, j, rho_i, rho_j, x_ji.to_array(), g_ij, h, dc, mass)
    }
    #[inline(always)]
    fn term3(
        &self,
        p_i: f32,
        _: usize,
        _: usize,
        rho_i: f32,
        rho_j: f32,
        x: [f32; 3],
        g_ij: f32,
        _: f32,
        _: f32,
        mass: f32,
    ) -> f32 {
        // e·∇_i W_ij = (x_ji/r)·(−x_ji g) = −r g, so the term is ρ_i V_j Δp/(ρ0c0)·(−r g)·(−1):
        // with dW/dr < 0 a higher pressure at i lowers its density. (r as `Vec3A::length`
        // computes it, so that both loops give the same term.)
        let r = ((x[0] * x[0] + x[1] * x[1]) + x[2] * x[2]).sqrt();
        // p_i − p_j less its hydrostatic part ρ̄ g·x_ij (x = x_ji = −x_ij).
        let g = self.gravity;
        let gx_ij = -((g.x * x[0] + g.y * x[1]) + g.z * x[2]);
        let dp = p_i - self.pressure(rho_j) - 0.5 * (rho_i + rho_j) * gx_ij;
        rho_i * (mass / rho_j) * dp * self.inv_impedance * r * g_ij
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_limiter_dissipates_compression_only_and_caps_at_the_acoustic_jump() {
        let (rho0, c0) = (1000.0, 20.0);
        assert_eq!(pressure_jump(-1.0, rho0, c0), 0.0); // expansion
        assert_eq!(pressure_jump(0.0, rho0, c0), 0.0);
        // Small compression: ρ0·η·du², quadratic like the von Neumann–Richtmyer term.
        assert!((pressure_jump(0.1, rho0, c0) - rho0 * ETA * 0.01).abs() < 1e-3);
        // Strong compression: the full acoustic jump ρ0·c0·du.
        assert!((pressure_jump(10.0, rho0, c0) - rho0 * c0 * 10.0).abs() < 1e-2);
    }

    #[test]
    fn the_continuity_term_lowers_the_density_of_the_higher_pressure() {
        let z = Zhang2017 {
            rho0: 1000.0,
            stiffness: eos::stiffness(1000.0, 20.0),
            inv_impedance: 1.0 / (1000.0 * 20.0),
            gravity: Vec3A::ZERO,
        };
        let (ri, rj) = (1001.0, 1000.0);
        let pi = z.row(0, ri);
        // dW/dr < 0, so g < 0.
        let t = z.term(pi, 0, 1, ri, rj, Vec3A::X * 0.01, -50.0, 0.0, 0.0, 1e-3);
        assert!(t < 0.0, "{t}");
        assert_eq!(
            z.term(
                z.row(0, rj),
                0,
                1,
                rj,
                rj,
                Vec3A::X * 0.01,
                -50.0,
                0.0,
                0.0,
                1e-3
            ),
            0.0
        );
    }
}
