//! Running a solver in a test: to an end condition, sampling its series, no observers.

use sphlab::driver::{self, Control, End, Outcome, Series};
use sphlab::solver::Solver;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// Run `solver` to `end`, sampling every `sample` seconds (0 = every step).
pub fn run(solver: &mut Solver, end: End, sample: f64) -> (Outcome, Series) {
    let ctl = Control {
        end,
        sample_interval: sample,
        stop: Arc::new(AtomicBool::new(false)),
    };
    let mut series = Series::for_solver(solver);
    let outcome = driver::run(solver, &ctl, &mut series, &mut []);
    (outcome, series)
}

/// A free cube of 1,000 particles at 1 cm: no walls, no gravity (physics, knn_smooth and the
/// validation matrix's blob case, which ships it).
pub use sphlab::bench::validate::FREE_BLOB;
