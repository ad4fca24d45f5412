//! The sphlab engine: a weakly compressible SPH solver with the two neighbour searches of
//! "Neighbor search methods in SPH", constant cut-off radius (`rcut`) and constant number of
//! neighbours (`knn`), timed in the paper's five phases. It takes plain data
//! ([`solver::Setup`]) and knows nothing of scenario files, loggers or user interfaces: the
//! `sphlab` crate's front ends build it and observe it between steps.
//!
//! Entry points: [`solver::Solver::new`] builds a solver from a [`solver::Setup`];
//! [`driver::run`] and [`driver::Stepper`] run one or several to an end, sampling their
//! series and calling [`driver::Observer`]s between steps; [`params::ALL`] lists every
//! parameter with its description, unit, default and range.
//!
//! Layers, each importing only those below it (a test of the `sphlab` crate checks this):
//!
//! 1. [`par`] (parallel building blocks), [`param`] (what a parameter declaration is) and
//!    `simd` (the vector loads of scattered records that the filters and pair loops share);
//! 2. [`neighbors`]: the cell grid (`collecting`) and both searches (`neighbors`), no physics;
//! 3. [`sph`]: kernels, equation of state, the density and force passes, walls, diffusion;
//! 4. [`solver`]: particle state, set-up and the step with its five timed phases;
//! 5. [`driver`] (the step loop), [`analysis`] (the zero-energy indicator, spectra, exact
//!    solutions) and [`gas`] (the ideal-gas model in a periodic box, with its own step);
//! 6. [`params`]: the registry that collects each module's parameter declarations.

pub mod par;
pub mod param;
pub(crate) mod simd;

pub mod neighbors;

pub mod sph;

pub mod solver;

pub mod analysis;
pub mod driver;
pub mod gas;

pub mod params;
