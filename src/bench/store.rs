//! Long benchmarks that survive a kill: each run of `bench spheric`, `bench accuracy`,
//! `bench still` and `bench zero-energy` is checkpointed into `OUT/.runs/` while it runs and
//! kept there when it ends, so that the same command started again skips the runs that
//! finished and resumes the one that was cut (bitwise, see [`crate::driver::checkpoint`]).
//!
//! A run is found again by its key: its label and a hash of everything that decides its
//! result — the scenario after overrides, the end, the sampling interval — and of the
//! sphlab binary itself (its size and modification time), so that a changed set-up or a
//! rebuilt sphlab never reuses a stale run. `--fresh` ignores what is stored.

use crate::driver::checkpoint::{self, Checkpoint, Checkpoints};
use crate::driver::{Control, Observer, Outcome, Series};
use crate::scenario::Scenario;
use crate::solver::Solver;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Wall-clock seconds between checkpoints of a benchmark run.
pub const CHECKPOINT_EVERY: f64 = 120.0;

/// How a run of [`RunStore::run`] came about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Origin {
    /// Run from the start.
    Fresh,
    /// Continued from the checkpoint of a cut run.
    Resumed,
    /// Read back: it had finished before.
    Stored,
}

/// What a stored run keeps beside its state.
#[derive(Debug, Serialize, Deserialize)]
struct Front {
    outcome: Outcome,
    /// Wall seconds of the run (summed over its parts when resumed).
    wall: f64,
}

/// A run's state, series and outcome.
pub struct Finished {
    /// The solver at the end.
    pub solver: Solver,
    /// Its series.
    pub series: Series,
    /// How it ended.
    pub outcome: Outcome,
    /// Wall seconds it took (over all its parts).
    pub wall: f64,
    /// Fresh, resumed or stored.
    pub origin: Origin,
}

/// Where a benchmark keeps its runs.
#[derive(Clone, Debug)]
pub struct RunStore {
    dir: PathBuf,
    fresh: bool,
    every: f64,
    build: u64,
}

fn fnv1a(h: u64, bytes: &[u8]) -> u64 {
    bytes
        .iter()
        .fold(h, |h, &b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3))
}

/// The identity of this sphlab build: its executable's size and modification time.
fn build_id() -> u64 {
    let meta = std::env::current_exe().and_then(std::fs::metadata).ok();
    let (len, mtime) = meta
        .map(|m| {
            let t = m
                .modified()
                .ok()
                .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
                .map_or(0, |d| d.as_nanos());
            (m.len(), t)
        })
        .unwrap_or((0, 0));
    let h = fnv1a(0xcbf2_9ce4_8422_2325, &len.to_le_bytes());
    fnv1a(h, &mtime.to_le_bytes())
}

impl RunStore {
    /// The store of the benchmark writing into `out`; `fresh` ignores (and replaces) what
    /// it holds.
    pub fn new(out: &Path, fresh: bool) -> RunStore {
        RunStore {
            dir: out.join(".runs"),
            fresh,
            every: CHECKPOINT_EVERY,
            build: build_id(),
        }
    }

    /// The same store with checkpoints every `every` wall seconds.
    pub fn every(mut self, every: f64) -> RunStore {
        self.every = every;
        self
    }

    /// The file stem of a run: its label (made safe for a file name) and the hash of its
    /// set-up, the end and sampling of `ctl`, and the build.
    pub fn key(&self, label: &str, s: &Scenario, ctl: &Control) -> String {
        let text = toml::to_string(s).unwrap_or_default();
        let mut h = fnv1a(0xcbf2_9ce4_8422_2325, text.as_bytes());
        h = fnv1a(
            h,
            format!("{:?} {}", ctl.end, ctl.sample_interval).as_bytes(),
        );
        h = fnv1a(h, &self.build.to_le_bytes());
        let safe: String = label
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        format!("{safe}-{h:016x}")
    }

    fn paths(&self, key: &str) -> (PathBuf, PathBuf) {
        (
            self.dir.join(format!("{key}.ckpt")),
            self.dir.join(format!("{key}.done")),
        )
    }

    /// Run one keyed run to the end of `ctl`: read back when it finished before, resumed
    /// from its checkpoint when it was cut, else built by `make` and run from the start.
    /// The observers' state is saved and restored with the run's (a stored run gives them
    /// their state at its end, without their `finished` being called again).
    pub fn run(
        &self,
        key: &str,
        make: impl FnOnce() -> Solver,
        ctl: &Control,
        observers: &mut [&mut dyn Observer],
    ) -> Result<Finished, String> {
        std::fs::create_dir_all(&self.dir)
            .map_err(|e| format!("cannot create {}: {e}", self.dir.display()))?;
        let (ckpt, done) = self.paths(key);
        if !self.fresh
            && done.exists()
            && let Some(f) = read_finished(&done, observers)
        {
            return Ok(f);
        }
        let resumed = (!self.fresh && ckpt.exists())
            .then(|| Checkpoint::read(&ckpt))
            .and_then(|r| match r {
                Ok(c) => Some(c),
                Err(e) => {
                    eprintln!("sphlab: {e}; the run starts again");
                    None
                }
            });
        let (mut solver, mut series, resume, wall_before, origin) = match resumed {
            Some(c) => {
                let r = c.resume();
                let wall = c.wall;
                let Checkpoint {
                    mut solver,
                    series,
                    observers: states,
                    ..
                } = c;
                for (o, s) in observers.iter_mut().zip(&states) {
                    o.restore(s, &mut solver).map_err(|e| e.to_string())?;
                }
                eprintln!(
                    "sphlab: {key}: resuming at step {} (t = {:.4} s) from {}",
                    solver.step,
                    solver.time,
                    ckpt.display()
                );
                (solver, series, Some(r), wall, Origin::Resumed)
            }
            None => {
                let s = make();
                let series = Series::for_solver(&s);
                (s, series, None, 0.0, Origin::Fresh)
            }
        };
        // The wall time so far rides in each checkpoint, so a resumed run reports its
        // whole cost.
        let mut cks = Checkpoints::new(ckpt.clone(), self.every, Vec::new());
        cks.wall_before = wall_before;
        let t0 = Instant::now();
        let outcome = checkpoint::run(
            &mut solver,
            ctl,
            &mut series,
            observers,
            Some(&mut cks),
            resume,
        );
        let wall = wall_before + t0.elapsed().as_secs_f64();
        if let Some(e) = &cks.error {
            eprintln!("sphlab: {e} (the run goes on without)");
        }
        if !outcome.interrupted {
            // Finished (completed or blown up): kept as a result, its checkpoint removed.
            let front = Front {
                outcome: outcome.clone(),
                wall,
            };
            let c = Checkpoint {
                solver,
                series,
                next_sample: 0.0,
                observer_time: outcome.observer_time,
                wall,
                observers: observers.iter_mut().map(|o| o.save()).collect(),
                front: serde_json::to_vec(&front).expect("the outcome serialises"),
            };
            if let Err(e) = c.write(&done) {
                eprintln!("sphlab: {e}: the run will not be skipped next time");
            }
            let _ = std::fs::remove_file(&ckpt);
            return Ok(Finished {
                solver: c.solver,
                series: c.series,
                outcome,
                wall,
                origin,
            });
        }
        Ok(Finished {
            solver,
            series,
            outcome,
            wall,
            origin,
        })
    }
}

/// A finished run read back, its observers given their state at its end; `None` (and a
/// note) when the file cannot be used.
fn read_finished(done: &Path, observers: &mut [&mut dyn Observer]) -> Option<Finished> {
    let c = match Checkpoint::read(done) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("sphlab: {e}; the run starts again");
            return None;
        }
    };
    let front: Front = serde_json::from_slice(&c.front).ok()?;
    let mut solver = c.solver;
    for (o, s) in observers.iter_mut().zip(&c.observers) {
        if let Err(e) = o.restore(s, &mut solver) {
            eprintln!("sphlab: {}: {e}; the run starts again", done.display());
            return None;
        }
    }
    eprintln!(
        "sphlab: {}: finished before, read back (delete it or pass --fresh to run it again)",
        done.display()
    );
    Some(Finished {
        solver,
        series: c.series,
        outcome: front.outcome,
        wall: front.wall,
        origin: Origin::Stored,
    })
}

/// Run one run through `store` (keyed by `label` and the scenario `s` it was built from), or
/// straight from the start without one.
pub fn run(
    store: Option<&RunStore>,
    label: &str,
    s: &Scenario,
    make: impl FnOnce() -> Solver,
    ctl: &Control,
    observers: &mut [&mut dyn Observer],
) -> Result<Finished, String> {
    if let Some(st) = store {
        return st.run(&st.key(label, s, ctl), make, ctl, observers);
    }
    let mut solver = make();
    let mut series = Series::for_solver(&solver);
    let t0 = Instant::now();
    let outcome = checkpoint::run(&mut solver, ctl, &mut series, observers, None, None);
    Ok(Finished {
        solver,
        series,
        outcome,
        wall: t0.elapsed().as_secs_f64(),
        origin: Origin::Fresh,
    })
}
