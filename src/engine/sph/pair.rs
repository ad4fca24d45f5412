//! The pair terms of the momentum and continuity equations, each written once.
//!
//! The scalar reference loops of [`super::forces`] and the tiled loops of [`super::tiles`] both
//! call these functions: the loops keep only the gathering, the masking and their summation
//! order. Every function is plain `f32` arithmetic on one pair, so that in the tiled loops the
//! compiler vectorises it across the lanes; `#[inline(always)]` keeps it free. The operations
//! are in the order the loops wrote them before, so the results are bitwise the same.
//!
//! Nothing here imports a pass: this is the pair vocabulary that the passes share.

use super::zhang2017;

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

/// The Riemann solver's pair coefficient ([`zhang2017`]): `2P*/(ρ_i ρ_j)`, with the pair's
/// approach along x_ij, `U_L − U_R = −v_ij·x_ij/r`, limited by
/// [`zhang2017::pressure_jump`]. The acceleration is `−m·coef·∇_i W_ij`.
#[inline(always)]
pub(crate) fn riemann(q: Pair, rho0: f32, c0: f32) -> f32 {
    let pij = pressure_sum(q);
    let du = if q.r2 > 0.0 { -q.vr / q.r2.sqrt() } else { 0.0 };
    (pij + zhang2017::pressure_jump(du, rho0, c0)) / (q.rhoi * q.rhoj)
}

/// The Riemann solver's wall term of a fluid–wall pair (SPHinXsys' `Contact<Wall>`): the
/// pressure sum `p_i + p_w` along `∇_i W_ij`, and the pressure jump of the approach along the
/// wall's inward normal n, `ΔU = −2 v_i·n` (walls at rest), along n with the gradient's
/// magnitude. Returns `(f_p, f_d)`: the acceleration is `−∇_i W_ij·f_p − n·f_d`.
/// `sn = 2 v_i·n`, `rg = r_ij·g_ij = dW/dr`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn riemann_wall(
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
    let jump = zhang2017::pressure_jump(-sn, rho0, c0);
    (pij * inv, jump * inv * rg)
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

    /// The artificial viscosity acts on approaching pairs only; the Riemann jump likewise.
    #[test]
    fn dissipation_acts_on_approach_only() {
        let apart = pair(1e-3);
        assert_eq!(delta_sph(apart, 0.1, 15.0), 3e-3);
        assert!(delta_sph(pair(-1e-3), 0.1, 15.0) > 3e-3);
        let still = riemann(pair(0.0), 1000.0, 15.0);
        assert_eq!(riemann(apart, 1000.0, 15.0), still);
        assert!(riemann(pair(-1e-3), 1000.0, 15.0) > still);
        assert_eq!(still, pressure_sum(pair(0.0)) / (1000.0 * 1010.0));
    }
}
