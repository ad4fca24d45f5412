//! Weakly compressible SPH physics: kernels, the equation of state, the density and force
//! passes, the wall treatment and the time-step criteria. Nothing here knows how
//! neighbours were found; it receives flat interaction lists.

pub mod boundary;
pub mod eos;
pub mod forces;
pub mod kernel;
pub mod timestep;

use glam::Vec3A;
use serde::{Deserialize, Serialize};

pub use kernel::{CubicSpline, Kernel, KernelKind, WendlandC2};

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

/// Physical and numerical constants of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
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
    /// δ-SPH density diffusion coefficient (Molteni & Colagrossi); 0 = off.
    pub delta: f32,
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
