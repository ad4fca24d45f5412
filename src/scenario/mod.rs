//! Scenario files (`scenarios/*.toml`): the tank and its openings, fluid blocks, fluid
//! constants, neighbour settings, SPH options, time control and probes. Unknown keys are
//! rejected; every value is checked before a run starts (see [`validate`]).

pub mod build;
pub mod calibration;
pub(crate) mod error;
pub mod gas;
pub mod keys;
pub mod load;
pub mod matrix;
pub mod obstacles;
pub(crate) mod validate;

use crate::neighbors::Method;
use crate::params;
use crate::solver::{Opening, Probe};
use crate::sph::{
    DensityDiffusion, DensityMode, DensityUpdate, KernelKind, Scheme, Shifting, Slip,
};
use serde::{Deserialize, Serialize};

pub use error::ScenarioError;
pub use load::{apply_override, load};

/// A whole scenario.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name, used in output file names.
    pub name: String,
    /// One line for humans.
    #[serde(default)]
    pub description: String,
    /// Particle spacing dx (m); particle volume is dx³.
    pub spacing: f32,
    /// Gravity vector (m/s²), z up.
    #[serde(default = "default_gravity")]
    pub gravity: [f32; 3],
    /// The tank.
    pub tank: Tank,
    /// Computational box; particles that leave it are retired. Default: the tank and its
    /// walls, with headroom above an open tank.
    #[serde(default)]
    pub domain: Option<BoxSpec>,
    /// Fluid properties.
    #[serde(default)]
    pub fluid: Fluid,
    /// Fluid blocks filled with particles on the lattice of spacing dx.
    #[serde(default)]
    pub blocks: Vec<BoxSpec>,
    /// Neighbour search settings.
    #[serde(default)]
    pub neighbors: Neighbors,
    /// SPH options.
    #[serde(default)]
    pub sph: Sph,
    /// Time control.
    pub time: Time,
    /// Output sampling.
    #[serde(default)]
    pub output: Output,
    /// Probes recorded over time.
    #[serde(default)]
    pub probes: Vec<Probe>,
    /// Solid bodies inside the tank (boxes, STL meshes), made of wall particles.
    #[serde(default)]
    pub obstacles: Vec<Obstacle>,
}

/// A solid body inside the tank, sampled into wall particles on the fluid's lattice (see
/// [`obstacles`]).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Obstacle {
    /// An axis-aligned box.
    Box {
        /// Lower corner (m).
        min: [f32; 3],
        /// Upper corner (m).
        max: [f32; 3],
    },
    /// A closed triangle mesh read from an STL file (binary or ASCII).
    Mesh {
        /// The STL file; a relative path is taken from the scenario file's folder.
        file: std::path::PathBuf,
        /// Factor applied to the file's coordinates (e.g. 0.001 for a mesh in mm).
        #[serde(default = "unit_scale")]
        scale: f32,
        /// Added to the scaled coordinates (m).
        #[serde(default)]
        offset: [f32; 3],
    },
}

fn unit_scale() -> f32 {
    1.0
}

fn default_gravity() -> [f32; 3] {
    [0.0, 0.0, -9.81]
}

/// An axis-aligned box.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BoxSpec {
    /// Lower corner (m).
    pub min: [f32; 3],
    /// Upper corner (m).
    pub max: [f32; 3],
}

/// The tank: the interior box, whether it has a lid, wall thickness and openings.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Tank {
    /// Interior lower corner (m).
    pub min: [f32; 3],
    /// Interior upper corner (m); dimensions are rounded to whole spacings.
    pub max: [f32; 3],
    /// Whether the top is closed.
    #[serde(default)]
    pub lid: bool,
    /// Layers of wall particles; 0 = enough for a full kernel support.
    #[serde(default)]
    pub layers: usize,
    /// Rectangular openings in the side walls or floor.
    #[serde(default)]
    pub openings: Vec<Opening>,
    /// Set false for a scene with no walls at all (a free blob).
    #[serde(default = "yes")]
    pub walls: bool,
    /// Wall condition of the viscous terms: `free` (no tangential drag) or `no_slip`.
    #[serde(default = "default_slip")]
    pub slip: Slip,
}

fn yes() -> bool {
    params::WALLS.default_flag()
}

fn default_slip() -> Slip {
    params::SLIP.default_choice()
}

fn default_density_update() -> DensityUpdate {
    params::DENSITY_UPDATE.default_choice()
}

/// How the fluid starts.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum Initial {
    /// Densities in hydrostatic balance with each block's own top (the default).
    #[default]
    Hydrostatic,
    /// All densities equal ρ0.
    Uniform,
}

/// Fluid constants.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Fluid {
    /// Rest density ρ0 (kg/m³).
    pub density: f32,
    /// Speed of sound c (m/s); the paper uses 15 instead of 1500.
    pub speed_of_sound: f32,
    /// Monaghan artificial viscosity α.
    pub alpha: f32,
    /// Kinematic viscosity ν (m²/s) for laminar viscosity; 0 = off.
    pub viscosity: f32,
    /// Initial density field.
    pub initial: Initial,
    /// Initial velocity (m/s).
    pub velocity: [f32; 3],
}

impl Default for Fluid {
    fn default() -> Self {
        Fluid {
            density: params::FLUID_DENSITY.default_real() as f32,
            speed_of_sound: params::SPEED_OF_SOUND.default_real() as f32,
            alpha: params::ALPHA.default_real() as f32,
            viscosity: params::VISCOSITY.default_real() as f32,
            initial: params::INITIAL.default_choice(),
            velocity: [0.0; 3],
        }
    }
}

/// Neighbour search settings.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Neighbors {
    /// `rcut` or `knn`.
    pub method: Method,
    /// N for knn (the particle itself counted); also sets rcut when `rcut` is absent.
    pub count: usize,
    /// Constant cut-off radius (m); absent = matched to `count` by eq. (2).
    pub rcut: Option<f32>,
    /// Cell edge as a multiple of rcut (rcut) or rN (knn).
    pub cell_factor: f32,
    /// knn: widen the search so lists equal the true N nearest.
    pub exact: bool,
    /// knn: smooth the cut-off field over the N nearest.
    pub smooth_cutoff: bool,
    /// knn: walls count towards N.
    pub walls_count: bool,
    /// Skin of the lists kept across steps, as a share of rcut (rcut) or rN (knn); 0 = none.
    pub skin: f32,
}

impl Default for Neighbors {
    fn default() -> Self {
        Neighbors {
            method: params::METHOD.default_choice(),
            count: params::COUNT.default_integer() as usize,
            rcut: None,
            cell_factor: params::CELL_FACTOR.default_real() as f32,
            exact: params::EXACT.default_flag(),
            smooth_cutoff: params::SMOOTH_CUTOFF.default_flag(),
            walls_count: params::WALLS_COUNT.default_flag(),
            skin: params::SKIN.default_real() as f32,
        }
    }
}

/// SPH options.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Sph {
    /// Kernel.
    pub kernel: KernelKind,
    /// Density by continuity (default) or summation.
    pub density: DensityMode,
    /// Pair scheme: `delta_sph` or `zhang2017` (the Riemann solver).
    pub scheme: Scheme,
    /// Particle shifting: `none` or `lind2012`.
    pub shifting: Shifting,
    /// The coefficient A of the shifting.
    pub shifting_coefficient: f32,
    /// δ-SPH density-diffusion form: `none`, `molteni`, `antuono` or `fourtakas`.
    pub density_diffusion: DensityDiffusion,
    /// δ of the density diffusion.
    pub delta: f32,
    /// knn: the grad-h terms of a cut-off set by the N-th neighbour.
    pub grad_h: bool,
}

impl Default for Sph {
    fn default() -> Self {
        Sph {
            kernel: params::KERNEL.default_choice(),
            density: params::DENSITY.default_choice(),
            scheme: params::SCHEME.default_choice(),
            shifting: params::SHIFTING.default_choice(),
            shifting_coefficient: params::SHIFTING_COEFFICIENT.default_real() as f32,
            density_diffusion: params::DENSITY_DIFFUSION.default_choice(),
            delta: params::DELTA.default_real() as f32,
            grad_h: params::GRAD_H.default_flag(),
        }
    }
}

/// Time control.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Time {
    /// End time (s).
    pub end: f64,
    /// CFL number of the adaptive step.
    #[serde(default = "default_cfl")]
    pub cfl: f32,
    /// Fixed time step (s); absent = adaptive.
    #[serde(default)]
    pub dt: Option<f32>,
    /// How a step advances the continuity equation's density: `split` (time-symmetric) or
    /// `end` (first order).
    #[serde(default = "default_density_update")]
    pub density_update: DensityUpdate,
}

fn default_cfl() -> f32 {
    params::CFL.default_real() as f32
}

/// Output sampling of the time series.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Output {
    /// Interval (s) between samples of the summary's time series and probes; 0 = every step.
    pub sample_interval: f64,
}

impl Default for Output {
    fn default() -> Self {
        Output {
            sample_interval: params::SAMPLE_INTERVAL.default_real(),
        }
    }
}

impl Scenario {
    /// The constant cut-off radius: as given, or matched to N by eq. (2).
    pub fn resolved_rcut(&self) -> f32 {
        self.neighbors.rcut.unwrap_or_else(|| {
            crate::neighbors::radius_for_count(self.neighbors.count, self.particle_volume())
        })
    }

    /// The neighbour settings the scenario asks for, rcut resolved.
    pub fn neighbor_settings(&self) -> crate::neighbors::NeighborSettings {
        crate::neighbors::NeighborSettings {
            method: self.neighbors.method,
            neighbors: self.neighbors.count,
            rcut: self.resolved_rcut(),
            cell_factor: self.neighbors.cell_factor,
            exact: self.neighbors.exact,
            smooth_cutoff: self.neighbors.smooth_cutoff,
            walls_count: self.neighbors.walls_count,
            skin: self.neighbors.skin,
        }
    }

    /// The scenario with these neighbour settings (rcut given explicitly).
    pub fn with_neighbor_settings(&self, st: crate::neighbors::NeighborSettings) -> Scenario {
        // Destructured in full, so that a setting added to the search cannot be left out here
        // (smooth_cutoff and walls_count once were, and side-by-side run B lost them).
        let crate::neighbors::NeighborSettings {
            method,
            neighbors,
            rcut,
            cell_factor,
            exact,
            smooth_cutoff,
            walls_count,
            skin,
        } = st;
        let mut s = self.clone();
        s.neighbors = Neighbors {
            method,
            count: neighbors,
            rcut: Some(rcut),
            cell_factor,
            exact,
            smooth_cutoff,
            walls_count,
            skin,
        };
        s
    }

    /// The solver's physical parameters.
    pub fn sph_params(&self) -> crate::sph::SphParams {
        crate::sph::SphParams {
            rho0: self.fluid.density,
            speed_of_sound: self.fluid.speed_of_sound,
            alpha: self.fluid.alpha,
            viscosity: self.fluid.viscosity,
            gravity: glam::Vec3A::from(self.gravity),
            kernel: self.sph.kernel,
            density: self.sph.density,
            density_update: self.time.density_update,
            scheme: self.sph.scheme,
            shifting: self.sph.shifting,
            shifting_coefficient: self.sph.shifting_coefficient,
            diffusion: self.sph.density_diffusion,
            delta: self.sph.delta,
            grad_h: self.sph.grad_h,
            slip: self.tank.slip,
            cfl: self.time.cfl,
            fixed_dt: self.time.dt,
            mass: self.fluid.density * self.particle_volume(),
        }
    }

    /// Particle volume dx³.
    pub fn particle_volume(&self) -> f32 {
        self.spacing * self.spacing * self.spacing
    }
}
