//! Applying the panel's commands between steps: parameter changes through the registry,
//! pause and step, reset, load, side by side, record.

use super::*;
use crate::logging::level;
use crate::neighbors::NeighborSettings;
use crate::params::{self, Param, Value};
use crate::scenario::{self, Scenario};
use crate::solver::Solver;
use std::path::PathBuf;

use super::lane::LiveRun;

impl Thread {
    pub(super) fn new_lane(scenario: Scenario) -> LiveRun {
        LiveRun {
            solver: Solver::new(scenario.setup()),
            scenario,
            logger: None,
            live: None,
            stepped_with: None,
            blew_up: None,
            noise: 0.0,
        }
    }

    /// Apply parameter changes to one lane or all; the changes are checked against the
    /// registry and the scenario's validation first, and a refused change leaves every
    /// lane as it was.
    pub(super) fn set(&mut self, lane: Option<usize>, changes: &[(&'static Param, Value)]) {
        let targets: Vec<usize> = match lane {
            Some(k) if k < self.lanes.len() => vec![k],
            Some(_) => return,
            None => (0..self.lanes.len()).collect(),
        };
        let mut updated = Vec::new();
        for &k in &targets {
            let l = &self.lanes[k];
            let mut changes = changes.to_vec();
            // knn's N cannot exceed the particles there are.
            let total = l.solver.particles.n_fluid + l.solver.particles.n_wall;
            for (p, v) in &mut changes {
                if p.key == params::COUNT.key
                    && let Value::Integer(n) = v
                {
                    *n = (*n).clamp(1, total.max(2) as i64);
                }
            }
            match crate::scenario::validate::with(&l.scenario, &changes) {
                Ok(s) => updated.push((k, s)),
                Err(e) => {
                    self.message = Some(format!("ignored: {e}"));
                    return;
                }
            }
        }
        let dx = self.dx();
        let what = changes
            .iter()
            .map(|(p, v)| {
                let unit = if p.unit.is_empty() {
                    String::new()
                } else {
                    format!(" {}", p.unit)
                };
                format!("{} to {v}{unit}", p.label)
            })
            .collect::<Vec<_>>()
            .join(", ");
        for (k, s) in updated {
            let l = &mut self.lanes[k];
            let old = l.solver.search.settings;
            let new = s.neighbor_settings();
            let mut text = format!("switched {what} at step {}", l.solver.step);
            if new != old {
                l.solver.set_neighbors(new);
                text = format!(
                    "switched neighbour search at step {}: {} → {}",
                    l.solver.step,
                    describe(&old, dx),
                    describe(&new, dx)
                );
            }
            let p = s.sph_params();
            if p != l.solver.params {
                l.solver.set_params(p);
            }
            l.scenario = s;
            l.event(&text, level::INFO);
            self.message = Some(if targets.len() == 1 && self.lanes.len() == 2 {
                format!("{}: {text}", LANE_NAMES[k])
            } else {
                text
            });
        }
    }

    pub(super) fn apply(&mut self, cmd: Request) {
        self.applied += 1;
        match cmd {
            Request::Set { lane, changes } => self.set(lane, &changes),
            Request::Pause => {
                self.paused = true;
                self.pending_steps = 0;
            }
            Request::Resume => {
                if self.lanes.iter().any(|l| l.blew_up.is_some()) {
                    self.message = Some("a run blew up: reset or load a scenario first".into());
                } else {
                    self.paused = false;
                }
            }
            Request::Step => {
                self.paused = true;
                self.pending_steps += 1;
            }
            Request::StepsPerFrame(k) => self.steps_per_frame = k.max(1),
            Request::Reset => self.reset(None),
            Request::Load(path) => match scenario::load(&path, &[]) {
                Ok(s) => self.reset(Some((s, path))),
                Err(e) => self.message = Some(e.to_string()),
            },
            Request::SideBySide(b) => self.side_by_side(b),
            Request::Record(on) => {
                if on != self.record {
                    self.record = on;
                    // Same recording id: the viewer keeps one recording; only the file changes.
                    self.attach_loggers(false);
                    self.message = Some(match &self.recording {
                        Some(p) => format!("recording to {}", p.display()),
                        None if on => self.message.clone().unwrap_or_default(),
                        None => "recording stopped; the file is complete".into(),
                    });
                }
            }
            Request::Shutdown => self.quit = true,
        }
    }

    pub(super) fn reset(&mut self, load: Option<(Scenario, PathBuf)>) {
        self.finish_loggers();
        let loaded = load.is_some();
        let mut scenarios: Vec<Scenario> = match load {
            Some((s, p)) => {
                self.base = s.clone();
                self.path = p;
                vec![s; self.lanes.len()]
            }
            None => self.lanes.iter().map(|l| l.scenario.clone()).collect(),
        };
        if loaded && scenarios.len() == 2 {
            // Run B of a new scenario: the other method.
            let mut st = scenarios[0].neighbor_settings();
            st.method = st.method.other();
            scenarios[1] = scenarios[0].with_neighbor_settings(st);
        }
        self.lanes = scenarios.into_iter().map(Thread::new_lane).collect();
        self.pending_steps = 0;
        self.new_session();
        self.message = Some(if loaded {
            format!("loaded {}", self.path.display())
        } else {
            "reset to the initial state".into()
        });
    }

    pub(super) fn side_by_side(&mut self, b: Option<NeighborSettings>) {
        match b {
            Some(st) if self.lanes.len() == 1 => {
                self.finish_loggers();
                let a = &self.lanes[0];
                let mut solver = a.solver.clone();
                solver.set_neighbors(st);
                let lane = LiveRun {
                    scenario: a.scenario.with_neighbor_settings(st),
                    solver,
                    logger: None,
                    live: None,
                    stepped_with: None,
                    blew_up: a.blew_up.clone(),
                    noise: 0.0,
                };
                self.lanes.push(lane);
                self.new_session();
                self.message = Some(format!(
                    "side by side from step {}: b = {}",
                    self.lanes[0].solver.step,
                    describe(&st, self.dx())
                ));
            }
            None if self.lanes.len() == 2 => {
                self.finish_loggers();
                self.lanes.truncate(1);
                self.new_session();
                self.message = Some("side by side off".into());
            }
            _ => {}
        }
    }
}
