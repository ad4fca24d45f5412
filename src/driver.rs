//! Running a solver to its end: the step loop, time-series sampling, interruption, and
//! the observer hooks through which loggers watch the solver between steps.

use crate::solver::{BlowUp, Solver};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// When a run ends.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum End {
    /// At this simulated time (s).
    Time(f64),
    /// After this many steps.
    Steps(u64),
}

/// How a run ended.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Outcome {
    /// Reached its end condition.
    pub completed: bool,
    /// Stopped by a blow-up.
    pub blew_up: Option<BlowUp>,
    /// Stopped by the user (Ctrl-C).
    pub interrupted: bool,
    /// Seconds spent in the observers (logging, progress) between steps.
    pub observer_time: f64,
}

/// Something that watches a run between steps (a logger, a GUI feed).
pub trait Observer {
    /// Before the first step.
    fn started(&mut self, _solver: &mut Solver) {}
    /// After every step; `sampled` is true on the steps the series were sampled.
    fn stepped(&mut self, _solver: &mut Solver, _sampled: bool) {}
    /// At the end, whatever the outcome.
    fn finished(&mut self, _solver: &mut Solver, _outcome: &Outcome) {}
}

/// Sampled time series of a run: built-in statistics and the scenario's probes.
#[derive(Clone, Debug, Default)]
pub struct Series {
    /// Column names, in order.
    pub names: Vec<String>,
    /// Sample times (s).
    pub time: Vec<f64>,
    /// One vector per column.
    pub columns: Vec<Vec<f64>>,
}

/// Names of the built-in series, in order.
pub const BUILTIN_SERIES: [&str; 13] = [
    "kinetic_energy",
    "potential_energy",
    "elastic_energy",
    "mean_neighbors",
    "mean_cutoff",
    "density_min",
    "density_max",
    "max_speed",
    "dt",
    "active",
    "retired",
    "knn_fewer_than_n",
    "knn_beyond_cell",
];

impl Series {
    /// Empty series for a solver's statistics and probes.
    pub fn for_solver(solver: &Solver) -> Series {
        let mut names: Vec<String> = BUILTIN_SERIES.iter().map(|s| s.to_string()).collect();
        names.extend(solver.probes.specs().iter().map(|p| p.name().to_string()));
        let columns = vec![Vec::new(); names.len()];
        Series {
            names,
            time: Vec::new(),
            columns,
        }
    }

    /// Record the solver's current state.
    pub fn sample(&mut self, solver: &mut Solver) {
        let probes = solver.evaluate_probes();
        let s = *solver.stats();
        let builtin = [
            s.kinetic_energy,
            s.potential_energy,
            s.elastic_energy,
            s.neighbors_mean,
            s.cutoff_mean,
            s.density_min as f64,
            s.density_max as f64,
            s.max_speed as f64,
            s.dt as f64,
            s.active as f64,
            s.retired as f64,
            s.knn.fewer_than_n as f64,
            s.knn.beyond_cell as f64,
        ];
        self.time.push(solver.time);
        for (col, v) in self
            .columns
            .iter_mut()
            .zip(builtin.into_iter().chain(probes))
        {
            col.push(v);
        }
    }

    /// A column by name.
    pub fn get(&self, name: &str) -> Option<&[f64]> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|k| &self.columns[k][..])
    }
}

/// Run control: the end, the sampling interval and a stop flag (set by Ctrl-C).
#[derive(Clone, Debug)]
pub struct Control {
    /// End condition.
    pub end: End,
    /// Sampling interval (s); 0 = every step.
    pub sample_interval: f64,
    /// Set to stop the run cleanly.
    pub stop: Arc<AtomicBool>,
}

/// Run `solver` to the end condition, sampling `series` and notifying `observers`.
pub fn run(
    solver: &mut Solver,
    ctl: &Control,
    series: &mut Series,
    observers: &mut [&mut dyn Observer],
) -> Outcome {
    let mut outcome = Outcome::default();
    series.sample(solver);
    for o in observers.iter_mut() {
        o.started(solver);
    }
    let mut next_sample = solver.time + ctl.sample_interval;
    let done = |s: &Solver| match ctl.end {
        End::Time(t) => s.time >= t - 1e-12,
        End::Steps(n) => s.step >= n,
    };
    while !done(solver) {
        if ctl.stop.load(Ordering::Relaxed) {
            outcome.interrupted = true;
            break;
        }
        let result = solver.step();
        let last = done(solver) || result.is_err();
        let sampled = last || solver.time >= next_sample - 1e-12;
        if sampled {
            series.sample(solver);
            while next_sample <= solver.time + 1e-12 {
                next_sample += ctl.sample_interval.max(1e-300);
                if ctl.sample_interval == 0.0 {
                    next_sample = solver.time;
                    break;
                }
            }
        }
        let t = std::time::Instant::now();
        for o in observers.iter_mut() {
            o.stepped(solver, sampled);
        }
        outcome.observer_time += t.elapsed().as_secs_f64();
        if let Err(b) = result {
            outcome.blew_up = Some(b);
            break;
        }
    }
    outcome.completed = outcome.blew_up.is_none() && !outcome.interrupted;
    let t = std::time::Instant::now();
    for o in observers.iter_mut() {
        o.finished(solver, &outcome);
    }
    outcome.observer_time += t.elapsed().as_secs_f64();
    outcome
}

/// One run of a lockstep pair: its solver, series and observers.
pub struct Lane<'a> {
    /// The solver.
    pub solver: &'a mut Solver,
    /// Its sampled series.
    pub series: &'a mut Series,
    /// Its observers.
    pub observers: Vec<&'a mut dyn Observer>,
}

/// Run several solvers in lockstep by simulated time (the one behind steps next), so that
/// their frames line up on the `sim_time` timeline. Stops all when one blows up or the
/// stop flag is set.
pub fn run_lockstep(lanes: &mut [Lane<'_>], ctl: &Control) -> Vec<Outcome> {
    let mut outcomes = vec![Outcome::default(); lanes.len()];
    let mut next_sample = vec![0.0; lanes.len()];
    for (k, l) in lanes.iter_mut().enumerate() {
        l.series.sample(l.solver);
        for o in l.observers.iter_mut() {
            o.started(l.solver);
        }
        next_sample[k] = l.solver.time + ctl.sample_interval;
    }
    let done = |s: &Solver| match ctl.end {
        End::Time(t) => s.time >= t - 1e-12,
        End::Steps(n) => s.step >= n,
    };
    let mut failed = false;
    loop {
        let behind = lanes
            .iter()
            .enumerate()
            .filter(|(_, l)| !done(l.solver))
            .min_by(|a, b| a.1.solver.time.total_cmp(&b.1.solver.time))
            .map(|(k, _)| k);
        let Some(k) = behind else { break };
        if ctl.stop.load(Ordering::Relaxed) {
            outcomes.iter_mut().for_each(|o| o.interrupted = true);
            break;
        }
        let l = &mut lanes[k];
        let result = l.solver.step();
        let last = done(l.solver) || result.is_err();
        let sampled = last || l.solver.time >= next_sample[k] - 1e-12 || ctl.sample_interval == 0.0;
        if sampled {
            l.series.sample(l.solver);
            while next_sample[k] <= l.solver.time + 1e-12 && ctl.sample_interval > 0.0 {
                next_sample[k] += ctl.sample_interval;
            }
        }
        for o in l.observers.iter_mut() {
            o.stepped(l.solver, sampled);
        }
        if let Err(b) = result {
            outcomes[k].blew_up = Some(b);
            failed = true;
            break;
        }
    }
    for (k, l) in lanes.iter_mut().enumerate() {
        let o = &mut outcomes[k];
        o.completed = !failed && !o.interrupted && done(l.solver);
        for obs in l.observers.iter_mut() {
            obs.finished(l.solver, o);
        }
    }
    outcomes
}
