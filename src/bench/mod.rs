//! Benchmarks that reproduce the paper: the N ↔ rcut calibration (§4, Fig. 1, eqs. 2–3),
//! per-phase timing of methods A, B and C (Figs. 5–7) and run time against error on the dam
//! break (Martin & Moyce 1952). Benchmarks measure; tests assert.

pub mod accuracy;
pub mod calibrate;
pub mod compressible;
pub mod scaling;
pub mod skip;
pub mod spheric;
pub mod still;
pub mod store;
pub mod stress;
pub mod timing;
pub mod validate;
pub mod zero_energy;

use crate::neighbors::Method;
use crate::scenario::Scenario;
use crate::solver::{PhaseTimes, Solver};

/// One of the paper's three configurations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Variant {
    /// The paper's letter.
    pub label: &'static str,
    /// Neighbour method.
    pub method: Method,
    /// Cell factor.
    pub cell_factor: f32,
}

/// A = constant rcut, B = constant N with L = rN, C = constant N with L = 1.26·rN.
pub const PAPER_VARIANTS: [Variant; 3] = [
    Variant {
        label: "A",
        method: Method::Rcut,
        cell_factor: 1.0,
    },
    Variant {
        label: "B",
        method: Method::Knn,
        cell_factor: 1.0,
    },
    Variant {
        label: "C",
        method: Method::Knn,
        cell_factor: 1.26,
    },
];

/// The paper's variants, then S = constant N the smooth way (knn_smooth) with L = rN.
pub const VARIANTS: [Variant; 4] = [
    PAPER_VARIANTS[0],
    PAPER_VARIANTS[1],
    PAPER_VARIANTS[2],
    Variant {
        label: "S",
        method: Method::KnnSmooth,
        cell_factor: 1.0,
    },
];

impl Variant {
    /// "A (rcut, L = rcut)" etc.
    pub fn describe(&self) -> String {
        match self.method {
            Method::Rcut => format!("{} (rcut, L = {}·rcut)", self.label, self.cell_factor),
            Method::Knn => format!("{} (knn, L = {}·rN)", self.label, self.cell_factor),
            Method::KnnSmooth => {
                format!("{} (knn_smooth, L = {}·rN)", self.label, self.cell_factor)
            }
        }
    }
}

/// The scenario with this variant, N and rcut.
pub fn configure(base: &Scenario, v: &Variant, n: usize, rcut: f32) -> Scenario {
    let mut s = base.clone();
    s.neighbors.method = v.method;
    s.neighbors.cell_factor = v.cell_factor;
    s.neighbors.count = n;
    s.neighbors.rcut = Some(rcut);
    s
}

/// Step `warmup` steps, then time `steps` steps; returns the per-step phase times (s).
/// Stops early (and says so) on a blow-up.
pub fn time_steps(solver: &mut Solver, warmup: u64, steps: u64) -> Result<PhaseTimes, String> {
    for _ in 0..warmup {
        solver.step().map_err(|b| b.to_string())?;
    }
    let before = solver.totals;
    for _ in 0..steps {
        solver.step().map_err(|b| b.to_string())?;
    }
    let after = solver.totals;
    Ok(PhaseTimes::from_fn(|p| {
        (after[p] - before[p]) / steps.max(1) as f64
    }))
}

/// Median of a sample (mean of the middle two for even sizes).
pub fn median(v: &[f64]) -> f64 {
    let mut s: Vec<f64> = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    let n = s.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

/// Minimum and maximum of a sample.
pub fn spread(v: &[f64]) -> (f64, f64) {
    v.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
            (lo.min(x), hi.max(x))
        })
}

/// The machine, for reports: CPU model and core count.
pub fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let filter = crate::neighbors::filter::Simd::detect().name();
    format!("{cpu}, {cores} cores, {filter} candidate filter")
}
