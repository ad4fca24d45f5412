//! sphlab: an SPH fluid simulator that compares two neighbour-search methods, constant
//! cut-off radius (`rcut`) and constant number of neighbours (`knn`), after
//! "Neighbor search methods in SPH" (see README.md).
//!
//! Layout: [`neighbors`] (cell grid and both searches, no physics), [`sph`] (kernels,
//! equation of state, forces, walls), [`solver`] (state and the five timed phases),
//! [`scenario`] (scene files), [`cli`] (the `sphlab` command). Logging and the user
//! interface observe the solver from outside.

pub mod analysis;
pub mod bench;
pub mod cli;
pub mod driver;
pub mod logging;
pub mod neighbors;
pub mod par;
pub mod params;
pub mod report;
pub mod scenario;
pub mod signals;
pub mod solver;
pub mod sph;
#[cfg(feature = "viewer")]
pub mod ui;
pub mod vtk;
