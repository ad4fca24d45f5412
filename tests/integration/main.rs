//! sphlab's integration tests, one binary (`cargo test --test integration`), one module per
//! concern; `cargo test --test integration neighbors::` runs one module. What each module
//! checks is listed in tests/README.md.

mod common;
mod support;

mod benchmarks;
mod checkpoint;
mod cli_errors;
mod cli_recording;
mod consistency;
mod fuzz_scenarios;
mod gas;
mod knn_smooth;
mod layering;
mod logging;
mod neighbors;
mod obstacles;
mod pair_loops;
mod panel;
mod physics;
mod readme;
mod validate;
mod vtk;
mod zero_energy;
