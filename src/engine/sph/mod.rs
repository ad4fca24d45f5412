//! Weakly compressible SPH physics: kernels, the equation of state, the density and force
//! passes, the wall treatment and the time-step criteria. Nothing here knows how
//! neighbours were found; it receives flat interaction lists.

pub(crate) mod boundary;
pub mod diffusion;
pub mod eos;
pub(crate) mod forces;
pub(crate) mod grad_h;
pub mod kernel;
pub mod lind2012;
pub mod monaghan1997;
pub(crate) mod pair;
pub(crate) mod params;
pub mod price2008;
pub mod springel2002;
pub mod tiles;
pub(crate) mod timestep;
pub mod zhang2017;

use glam::Vec3A;
use serde::{Deserialize, Serialize};

pub use diffusion::DensityDiffusion;
pub use kernel::{CubicSpline, Kernel, KernelKind, WendlandC2};
pub use tiles::PairLoops;

/// How densities are obtained.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum DensityMode {
    /// Integrate the continuity equation `dρ/dt = Σ m_j v_ij·∇W_ij` (the default: free-surface
    /// particles keep their density instead of losing it to a truncated kernel sum).
    #[default]
    Continuity,
    /// Kernel summation `ρ_i = Σ m_j W_ij` (pressure from `max(ρ, ρ0)` so that the deficient
    /// sums at the free surface do not pull particles together).
    Summation,
}

impl DensityMode {
    /// Name used in files, flags and summaries.
    pub fn name(self) -> &'static str {
        match self {
            DensityMode::Continuity => "continuity",
            DensityMode::Summation => "summation",
        }
    }
}

/// How a step advances the density of the continuity equation (`time.density_update`), within
/// the velocity Verlet (kick-drift-kick) step `v += ½dt·a; x += dt·v; forces; v += ½dt·a`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DensityUpdate {
    /// Time-symmetric: half a step at the old positions before the drift and half at the new
    /// ones after it, both with the half-step velocities,
    /// `ρ += ½dt·D(x^n, v^½); x += dt·v^½; ρ += ½dt·D(x^{n+1}, v^½)`. ρ is then a second
    /// position-like variable of the Verlet step: second order and time-reversible (up to the
    /// dissipative terms). The first half reuses the kernel gradients of the last force pass.
    #[default]
    Split,
    /// The whole step at the new positions, `ρ += dt·D(x^{n+1}, v^½)`: first order in the
    /// ρ–x coupling (the error is ½dt²·∂D/∂x·v per step), symplectic in the ρ–v acoustic pair;
    /// one pair pass fewer.
    End,
}

impl DensityUpdate {
    /// Name used in files, flags and summaries.
    pub fn name(self) -> &'static str {
        match self {
            DensityUpdate::Split => "split",
            DensityUpdate::End => "end",
        }
    }
}

/// The wall condition of the laminar viscosity (`tank.slip`). The numerical dissipation (the
/// artificial viscosity, the Riemann solver's jump) sees each wall particle move as the fluid
/// particle's mirror image in the wall's inward normal n, `v_w = v_i − 2(v_i·n)n`, whatever
/// the condition: it damps only the approach along n and never brakes a flow along a wall.
/// With ν = 0 there is no tangential stress, and both conditions give the same flow.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Slip {
    /// Free slip: the laminar term has no fluid–wall pairs.
    Free,
    /// No slip: the laminar term sees each wall particle moving with the velocity
    /// `2·v_wall − ṽ`, ṽ the Shepard average of its fluid neighbours' velocities (Adami, Hu &
    /// Adams 2012), which makes the fluid velocity vanish at the wall face. The default: the
    /// physical condition of a viscous fluid.
    #[default]
    NoSlip,
}

impl Slip {
    /// Name used in files, flags and summaries.
    pub fn name(self) -> &'static str {
        match self {
            Slip::Free => "free",
            Slip::NoSlip => "no_slip",
        }
    }
}

/// The numerical scheme of the pair terms (`sph.scheme`): where the dissipation that keeps
/// weakly compressible SPH stable comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Scheme {
    /// The symmetric pressure gradient with Monaghan's artificial viscosity (`fluid.alpha`)
    /// and δ-SPH density diffusion (`sph.density_diffusion`).
    #[default]
    DeltaSph,
    /// The low-dissipation Riemann solver of Zhang, Hu & Adams 2017 ([`zhang2017`]): its
    /// pressure and velocity jumps replace the artificial viscosity and the density diffusion.
    Zhang2017,
}

impl Scheme {
    /// Name used in files, flags and summaries.
    pub fn name(self) -> &'static str {
        match self {
            Scheme::DeltaSph => "delta_sph",
            Scheme::Zhang2017 => "zhang2017",
        }
    }
}

/// Particle shifting (`sph.shifting`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Shifting {
    /// Particles move with their velocity only.
    #[default]
    None,
    /// Fickian shifting down the concentration gradient with a tangential free-surface
    /// treatment (Lind et al. 2012, Skillen et al. 2013: [`lind2012`]).
    Lind2012,
}

impl Shifting {
    /// Name used in files, flags and summaries.
    pub fn name(self) -> &'static str {
        match self {
            Shifting::None => "none",
            Shifting::Lind2012 => "lind2012",
        }
    }
}

/// Physical and numerical constants of a run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SphParams {
    /// Rest density ρ0 (kg/m³).
    pub rho0: f32,
    /// Speed of sound c (m/s).
    pub speed_of_sound: f32,
    /// Monaghan artificial viscosity α (0 = off).
    pub alpha: f32,
    /// Kinematic viscosity ν for laminar (Morris) viscosity, m²/s (0 = off).
    pub viscosity: f32,
    /// Gravity (m/s²), z up.
    pub gravity: Vec3A,
    /// Kernel.
    pub kernel: KernelKind,
    /// Density by continuity or summation.
    pub density: DensityMode,
    /// How the continuity equation's density is advanced within a step.
    pub density_update: DensityUpdate,
    /// The pair scheme: δ-SPH with artificial viscosity, or the Riemann solver.
    pub scheme: Scheme,
    /// Particle shifting.
    pub shifting: Shifting,
    /// The coefficient A of the shifting.
    pub shifting_coefficient: f32,
    /// The density-diffusion form of the continuity equation (δ-SPH scheme).
    pub diffusion: DensityDiffusion,
    /// δ of the density diffusion.
    pub delta: f32,
    /// knn: the grad-h terms of a cut-off set by the N-th neighbour ([`grad_h`]).
    pub grad_h: bool,
    /// What the viscous terms see at a wall.
    pub slip: Slip,
    /// CFL number of the adaptive step.
    pub cfl: f32,
    /// Fixed time step (s); `None` = adaptive.
    pub fixed_dt: Option<f32>,
    /// Particle mass (kg), the same for all particles.
    pub mass: f32,
}

impl SphParams {
    /// Tait stiffness `B = ρ0·c²/γ`.
    pub fn stiffness(&self) -> f32 {
        eos::stiffness(self.rho0, self.speed_of_sound)
    }
}
