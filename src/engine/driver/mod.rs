//! Running a solver to its end: the step loop, time-series sampling, interruption, and
//! the observer hooks through which loggers watch the solver between steps.

use serde::{Deserialize, Serialize};
pub mod checkpoint;
pub(crate) mod params;

use crate::solver::{BlowUp, Solver};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// When a run ends.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum End {
    /// At this simulated time (s).
    Time(f64),
    /// After this many steps.
    Steps(u64),
}

/// How a run ended.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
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
    /// Its own state, for a checkpoint (see [`checkpoint`]); nothing by default.
    fn save(&mut self) -> Vec<u8> {
        Vec::new()
    }
    /// Take up the state `save` gave, instead of `started`, when a run resumes from a
    /// checkpoint.
    fn restore(&mut self, _state: &[u8], _solver: &mut Solver) -> Result<(), RestoreError> {
        Ok(())
    }
}

/// Why an observer could not take up the state it saved in a checkpoint: the observer's own
/// account (observers live in the front ends, which word it).
#[derive(Clone, Debug, PartialEq)]
pub struct RestoreError(pub String);

impl std::fmt::Display for RestoreError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for RestoreError {}

impl From<String> for RestoreError {
    fn from(s: String) -> Self {
        RestoreError(s)
    }
}

/// When an observer that writes frames (the Rerun logger, the VTK series) writes one: at the
/// start, then every `every` steps (if `every > 0`) or every `1/fps` simulated seconds, and at
/// the end of the run.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct FrameClock {
    every: u64,
    fps: f64,
    next_time: f64,
    last_step: Option<u64>,
}

impl FrameClock {
    /// A frame every `every` steps, or `fps` frames per simulated second when `every == 0`.
    pub fn new(every: u64, fps: f64) -> FrameClock {
        FrameClock {
            every,
            fps,
            next_time: f64::NEG_INFINITY,
            last_step: None,
        }
    }

    /// Whether a frame is due after this step.
    pub fn due(&self, solver: &Solver) -> bool {
        if self.every > 0 {
            solver.step.is_multiple_of(self.every)
        } else {
            solver.time >= self.next_time - 1e-12
        }
    }

    /// Whether the last frame was written at this step (the end's frame is then skipped).
    pub fn written_at(&self, step: u64) -> bool {
        self.last_step == Some(step)
    }

    /// Note a frame written now, and schedule the next.
    pub fn wrote(&mut self, solver: &Solver) {
        self.last_step = Some(solver.step);
        if self.every > 0 {
            return;
        }
        let dt = if self.fps > 0.0 { 1.0 / self.fps } else { 0.0 };
        self.next_time = if self.next_time.is_finite() && dt > 0.0 {
            let mut t = self.next_time;
            while t <= solver.time + 1e-12 {
                t += dt;
            }
            t
        } else {
            solver.time + dt
        };
    }
}

/// Sampled time series of a run: built-in statistics and the scenario's probes.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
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

/// One solver of a run: its series (if it keeps one) and its observers.
pub struct Lane<'a> {
    /// The solver.
    pub solver: &'a mut Solver,
    /// Its sampled series; `None` = not sampled (the panel).
    pub series: Option<&'a mut Series>,
    /// Its observers.
    pub observers: Vec<&'a mut dyn Observer>,
}

/// What one call of [`Stepper::step`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Stepped {
    /// The lane that stepped.
    pub lane: usize,
    /// Its series was sampled.
    pub sampled: bool,
    /// The step blew up (the lane's outcome holds the reason).
    pub blew_up: bool,
}

/// The one step loop of sphlab: `run`, `compare` and the panel all advance their solvers
/// through it. Several lanes go in lockstep by simulated time (the one behind steps next),
/// so that their frames line up on the `sim_time` timeline; each lane's series is sampled
/// by one rule, and the time spent in observers is counted.
#[derive(Clone, Debug)]
pub struct Stepper {
    end: Option<End>,
    interval: f64,
    next_sample: Vec<f64>,
    /// Per lane: the outcome so far.
    pub outcomes: Vec<Outcome>,
}

impl Stepper {
    /// A stepper for these lanes, without touching them (the panel starts its observers
    /// itself); `end` = `None` runs until told otherwise.
    pub fn new(lanes: &[Lane<'_>], end: Option<End>, sample_interval: f64) -> Stepper {
        Stepper {
            end,
            interval: sample_interval,
            next_sample: lanes
                .iter()
                .map(|l| l.solver.time + sample_interval)
                .collect(),
            outcomes: vec![Outcome::default(); lanes.len()],
        }
    }

    /// A stepper that has sampled each lane's initial state and started its observers.
    pub fn start(lanes: &mut [Lane<'_>], end: Option<End>, sample_interval: f64) -> Stepper {
        let mut st = Stepper::new(lanes, end, sample_interval);
        for (k, l) in lanes.iter_mut().enumerate() {
            if let Some(s) = l.series.as_deref_mut() {
                s.sample(l.solver);
            }
            let t = std::time::Instant::now();
            for o in l.observers.iter_mut() {
                o.started(l.solver);
            }
            st.outcomes[k].observer_time += t.elapsed().as_secs_f64();
        }
        st
    }

    /// Whether a solver has reached the end condition.
    pub fn done(&self, s: &Solver) -> bool {
        match self.end {
            Some(End::Time(t)) => s.time >= t - 1e-12,
            Some(End::Steps(n)) => s.step >= n,
            None => false,
        }
    }

    /// The lane that steps next: the one behind in simulated time among those neither done
    /// nor blown up (the first on a tie).
    pub fn next_lane(&self, lanes: &[Lane<'_>]) -> Option<usize> {
        lanes
            .iter()
            .enumerate()
            .filter(|(k, l)| self.outcomes[*k].blew_up.is_none() && !self.done(l.solver))
            .min_by(|a, b| a.1.solver.time.total_cmp(&b.1.solver.time))
            .map(|(k, _)| k)
    }

    /// Advance the lane behind by one step: sample its series when due, notify its
    /// observers. `None` when every lane is done or blew up.
    pub fn step(&mut self, lanes: &mut [Lane<'_>]) -> Option<Stepped> {
        let k = self.next_lane(lanes)?;
        let l = &mut lanes[k];
        let result = l.solver.step();
        let last = self.done(l.solver) || result.is_err();
        let sampled = last || self.interval == 0.0 || l.solver.time >= self.next_sample[k] - 1e-12;
        if sampled {
            if let Some(s) = l.series.as_deref_mut() {
                s.sample(l.solver);
            }
            while self.interval > 0.0 && self.next_sample[k] <= l.solver.time + 1e-12 {
                self.next_sample[k] += self.interval;
            }
        }
        let t = std::time::Instant::now();
        for o in l.observers.iter_mut() {
            o.stepped(l.solver, sampled);
        }
        let o = &mut self.outcomes[k];
        o.observer_time += t.elapsed().as_secs_f64();
        let blew_up = result.is_err();
        if let Err(b) = result {
            o.blew_up = Some(b);
        }
        Some(Stepped {
            lane: k,
            sampled,
            blew_up,
        })
    }

    /// End the run: settle each lane's outcome and notify its observers.
    pub fn finish(mut self, lanes: &mut [Lane<'_>], interrupted: bool) -> Vec<Outcome> {
        let failed = self.outcomes.iter().any(|o| o.blew_up.is_some());
        for (k, l) in lanes.iter_mut().enumerate() {
            let done = self.done(l.solver);
            let o = &mut self.outcomes[k];
            o.interrupted = interrupted;
            o.completed = !failed && !interrupted && done;
            let t = std::time::Instant::now();
            for obs in l.observers.iter_mut() {
                obs.finished(l.solver, o);
            }
            o.observer_time += t.elapsed().as_secs_f64();
        }
        self.outcomes
    }
}

/// Run several solvers in lockstep to the end condition; all stop when one blows up or
/// the stop flag is set.
pub fn run_lockstep(lanes: &mut [Lane<'_>], ctl: &Control) -> Vec<Outcome> {
    let mut st = Stepper::start(lanes, Some(ctl.end), ctl.sample_interval);
    let mut interrupted = false;
    loop {
        if ctl.stop.load(Ordering::Relaxed) {
            interrupted = true;
            break;
        }
        match st.step(lanes) {
            None => break,
            Some(s) if s.blew_up => break,
            Some(_) => {}
        }
    }
    st.finish(lanes, interrupted)
}

/// Run `solver` to the end condition, sampling `series` and notifying `observers` (the
/// step loop of [`checkpoint::run`], without checkpoints).
pub fn run(
    solver: &mut Solver,
    ctl: &Control,
    series: &mut Series,
    observers: &mut [&mut dyn Observer],
) -> Outcome {
    checkpoint::run(solver, ctl, series, observers, None, None)
}
