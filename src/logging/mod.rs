//! Logging a run to the Rerun viewer: [`open_stream`] turns the `--spawn`, `--connect`,
//! `--save` and `--headless` flags into a recording stream, [`RerunLogger`] observes the
//! solver (a [`crate::driver::Observer`]) and logs particles, walls, statistics, phase
//! timings and events under one entity root per run (`rcut`, `knn`, …), and
//! [`blueprint_single`] / [`blueprint_compare`] lay the viewer out.
//!
//! Entities of a run `<run>` (timelines `step` = `solver.step` and `sim_time` = simulated
//! seconds):
//!
//! | entity | archetype | when |
//! |---|---|---|
//! | `<run>` | `ViewCoordinates` (right-handed, z up) | static |
//! | `<run>/particles` | `Points3D` coloured by density (cool-warm over `density_range`), radius ½·dx, plus per-point `density`, `pressure`, `neighbors`, `cutoff` values (`AnyValues`, shown on hover/selection) | every frame |
//! | `<run>/cutoff` | `Points3D` coloured by cut-off radius (viridis over [0.8, 1.6]·rcut) | positions every frame; per-point colours every frame in knn mode, one colour logged once per rcut value in rcut mode, where the radius is constant |
//! | `<run>/walls` | `Points3D`, grey, radius 0.12·dx; the wall layer facing the fluid, inside the computational box, every k-th one above [`MAX_WALL_POINTS`] | static, once |
//! | `<run>/obstacles/<k>` | `Mesh3D`, the obstacle's surface (a box's 12 triangles or the STL), half transparent | static, once |
//! | `<run>/pressure_oscillation` | `Points3D` coloured by `z_i` (see [`crate::analysis::zero_energy`]) over [0, 1] | every frame |
//! | `<run>/energy/kinetic`, `<run>/timing/<phase>` (ms per step, averaged over the steps since the previous frame), `<run>/neighbors/{mean,min,max}`, `<run>/cutoff/{mean,min,max}`, `<run>/density/{min,max}`, `<run>/dt`, `<run>/knn/{fewer_than_n,beyond_cell}`, `<run>/probes/<name>`, `<run>/pressure_noise` | `Scalars` (named by a static `SeriesLines`) | every frame |
//! | `<run>/events` | `TextLog` | blow-up, retirements, end of the run, [`RerunLogger::log_event`] |
//! | `<run>/density_range` | `TextDocument` stating the colour ranges | static, once |
//!
//! A *frame* is logged at the start, then every `every` steps (if `every > 0`) or every
//! `1/fps` simulated seconds, and at the end of the run.

pub mod blueprint;
pub mod colormap;
pub mod sinks;

pub use blueprint::{blueprint_compare, blueprint_single, blueprint_zero_energy, send_blueprint};
pub use sinks::{
    SinkOptions, check_save_path, default_recording_path, open_stream, recording_id, replay_prefix,
};

use crate::analysis::zero_energy;
use crate::driver::{FrameClock, Observer, Outcome};
use crate::neighbors::Method;
use crate::solver::{PHASE_NAMES, Phase, PhaseTimes, Solver, stats::neighbor_count};
use rerun::external::arrow::array::{ArrayRef, Float32Array, UInt32Array};
use rerun::{
    AnyValues, AsComponents, Color, Points3D, RecordingStream, Scalars, SeriesLines, TextDocument,
    TextLog, ViewCoordinates,
};
use std::sync::Arc;

/// How long [`Observer::finished`] waits for the sinks (a viewer that went away must not
/// hang the end of a run; the file sink is done long before).
pub const FLUSH_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(10);

/// Wall particles logged at most (every k-th wall above this).
pub const MAX_WALL_POINTS: usize = 200_000;

/// Cut-off colour range, as multiples of the rcut setting.
pub const CUTOFF_RANGE: (f32, f32) = (0.8, 1.6);

/// Level of an event; the viewer's `TextLogLevel` names.
pub mod level {
    /// Information.
    pub const INFO: &str = "INFO";
    /// Something worth a look.
    pub const WARN: &str = "WARN";
    /// A failure.
    pub const ERROR: &str = "ERROR";
}

/// How often and how the logger logs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LogOptions {
    /// Log a frame every `every` steps; 0 = by `fps`.
    pub every: u64,
    /// Frames per simulated second when `every == 0` (60 = a real-time replay at 60 fps).
    pub fps: f64,
    /// Density colour range (kg/m³), clamped at both ends.
    pub density_range: (f32, f32),
}

impl Default for LogOptions {
    fn default() -> Self {
        LogOptions {
            every: 0,
            fps: 60.0,
            density_range: (995.0, 1005.0),
        }
    }
}

/// Logs a run to a Rerun recording stream under the entity root `run`.
pub struct RerunLogger {
    rec: RecordingStream,
    run: String,
    opts: LogOptions,
    /// Clocks and counters: what a checkpoint keeps.
    state: LoggerState,
    noise: Vec<f32>,
    /// The .rrd file the stream writes, if any: a checkpoint notes how much of it is written.
    file: Option<std::path::PathBuf>,
}

/// A logger's clocks and counters.
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
struct LoggerState {
    clock: FrameClock,
    phase_sum: PhaseTimes,
    phase_steps: u64,
    last_retired: usize,
    /// rcut (method, value) for which the constant cut-off colouring was logged.
    constant_cutoff: Option<f32>,
    statics_done: bool,
    errors: usize,
}

/// What a checkpoint keeps of a [`RerunLogger`]: its clocks and counters, and the bytes of
/// the recording file written up to the checkpoint (the resumed run keeps those).
#[derive(Debug, serde::Serialize, serde::Deserialize)]
pub struct SavedLogger {
    state: LoggerState,
    /// Bytes of the recording file at the checkpoint.
    pub file_bytes: Option<u64>,
}

impl SavedLogger {
    /// Decode what [`Observer::save`] gave.
    pub fn decode(state: &[u8]) -> Result<SavedLogger, String> {
        bincode::deserialize(state).map_err(|e| format!("the logger's saved state: {e}"))
    }
}

fn rgb(c: [u8; 3]) -> Color {
    Color::from_rgb(c[0], c[1], c[2])
}

fn xyz(p: &glam::Vec3A) -> [f32; 3] {
    [p.x, p.y, p.z]
}

impl RerunLogger {
    /// A logger for `rec`; `run` is the entity root (default: the method name).
    pub fn new(rec: RecordingStream, run: impl Into<String>, opts: LogOptions) -> RerunLogger {
        RerunLogger {
            rec,
            run: run.into().trim_matches('/').to_string(),
            opts,
            state: LoggerState {
                clock: FrameClock::new(opts.every, opts.fps),
                phase_sum: PhaseTimes::default(),
                phase_steps: 0,
                last_retired: 0,
                constant_cutoff: None,
                statics_done: false,
                errors: 0,
            },
            noise: Vec::new(),
            file: None,
        }
    }

    /// Note the .rrd file the stream writes, so that checkpoints record its length.
    pub fn with_file(mut self, file: Option<std::path::PathBuf>) -> RerunLogger {
        self.file = file;
        self
    }

    /// The entity root.
    pub fn run(&self) -> &str {
        &self.run
    }

    /// The recording stream.
    pub fn stream(&self) -> &RecordingStream {
        &self.rec
    }

    /// The `z_i` of the last logged frame (see [`crate::analysis::zero_energy`]).
    pub fn last_oscillation(&self) -> &[f32] {
        &self.noise
    }

    fn path(&self, leaf: &str) -> String {
        format!("{}/{leaf}", self.run)
    }

    fn check(&mut self, r: rerun::RecordingStreamResult<()>) {
        if let Err(e) = r {
            if self.state.errors == 0 {
                eprintln!("sphlab: rerun logging failed: {e}");
            }
            self.state.errors += 1;
        }
    }

    fn set_time(&self, solver: &Solver) {
        self.rec.set_time_sequence("step", solver.step as i64);
        self.rec.set_duration_secs("sim_time", solver.time);
    }

    /// Log an event (e.g. a method or parameter switched from the GUI) at the solver's
    /// current step; `level` is one of [`level`]'s names ("INFO", "WARN", "ERROR", …).
    pub fn log_event(&mut self, solver: &Solver, text: &str, level: &str) {
        self.set_time(solver);
        let r = self.rec.log(
            self.path("events"),
            &TextLog::new(text.to_string()).with_level(level.to_string()),
        );
        self.check(r);
    }

    fn scalar(&mut self, leaf: &str, v: f64) {
        let r = self.rec.log(self.path(leaf), &Scalars::single(v));
        self.check(r);
    }

    /// Log a spectrum of the whole run (power over frequency, Hz) as a static bar chart at
    /// `<run>/<leaf>`: it is shown whatever the time cursor.
    pub fn log_spectrum(&mut self, leaf: &str, freq: &[f64], power: &[f64]) {
        let f: Vec<f32> = freq.iter().map(|&x| x as f32).collect();
        let p: Vec<f32> = power.iter().map(|&x| x as f32).collect();
        let chart = rerun::BarChart::new(p.as_slice()).with_abscissa(f.as_slice());
        let r = self.rec.log_static(self.path(leaf), &chart);
        self.check(r);
    }

    fn name_series(&mut self, leaf: &str) {
        let name = format!("{} {}", self.run, leaf.replace('/', " "));
        let r = self
            .rec
            .log_static(self.path(leaf), &SeriesLines::new().with_names([name]));
        self.check(r);
    }

    fn log_statics(&mut self, solver: &Solver) {
        self.state.statics_done = true;
        let r = self
            .rec
            .log_static(self.run.clone(), &ViewCoordinates::RIGHT_HAND_Z_UP());
        self.check(r);

        // Walls: only the layer that faces the fluid (the deeper layers hide the view and
        // say nothing new), inside the computational box, subsampled above MAX_WALL_POINTS.
        let g = &solver.geometry;
        let (lo, hi) = (g.domain_lo, g.domain_hi);
        let (tlo, thi) = (g.tank_min, g.tank_max);
        let dx = solver.spacing;
        let inside: Vec<[f32; 3]> = solver
            .particles
            .wall_positions()
            .iter()
            .filter(|p| p.cmpge(lo).all() && p.cmple(hi).all())
            .filter(|p| {
                let out = (tlo - **p).max(**p - thi).max(glam::Vec3A::ZERO);
                out.max_element() < dx
            })
            .map(xyz)
            .collect();
        let stride = inside.len().div_ceil(MAX_WALL_POINTS).max(1);
        let walls: Vec<[f32; 3]> = inside.into_iter().step_by(stride).collect();
        let r = self.rec.log_static(
            self.path("walls"),
            &Points3D::new(walls)
                .with_colors([Color::from_rgb(150, 150, 150)])
                .with_radii([0.12 * solver.spacing]),
        );
        self.check(r);

        // Obstacles: their surfaces, flat-shaded, half transparent over their wall particles.
        for (k, (_, tris)) in g.obstacles.iter().enumerate() {
            let pos: Vec<[f32; 3]> = tris.iter().flatten().map(|v| v.to_array()).collect();
            let normals: Vec<[f32; 3]> = tris
                .iter()
                .flat_map(|t| {
                    let n = (t[1] - t[0]).cross(t[2] - t[0]).normalize_or_zero();
                    [n.to_array(); 3]
                })
                .collect();
            let idx: Vec<[u32; 3]> = (0..tris.len() as u32)
                .map(|t| [3 * t, 3 * t + 1, 3 * t + 2])
                .collect();
            let mesh = rerun::Mesh3D::new(pos)
                .with_triangle_indices(idx)
                .with_vertex_normals(normals)
                .with_albedo_factor(rerun::Rgba32::from_unmultiplied_rgba(190, 150, 90, 160));
            let r = self
                .rec
                .log_static(self.path(&format!("obstacles/{k}")), &mesh);
            self.check(r);
        }

        let (dlo, dhi) = self.opts.density_range;
        let rc = solver.search.settings.rcut;
        let text = format!(
            "# Colour ranges of `{run}`\n\n\
             * `{run}/particles`: density, cool-warm (blue → grey → red) over [{dlo}, {dhi}] kg/m³, clamped.\n\
             * `{run}/cutoff`: cut-off radius, viridis over [{:.5}, {:.5}] m = [{}, {}] × rcut ({rc:.5} m), clamped.\n\
             * `{run}/pressure_oscillation`: z = |p − p̃| / (ρ0 g H), viridis over [0, 1].\n\
             * walls: grey{}.\n",
            CUTOFF_RANGE.0 * rc,
            CUTOFF_RANGE.1 * rc,
            CUTOFF_RANGE.0,
            CUTOFF_RANGE.1,
            if stride > 1 {
                format!(", every {stride}th wall particle")
            } else {
                String::new()
            },
            run = self.run,
        );
        let r = self.rec.log_static(
            self.path("density_range"),
            &TextDocument::from_markdown(text),
        );
        self.check(r);

        let mut leaves: Vec<String> = vec![
            "energy/kinetic".into(),
            "neighbors/mean".into(),
            "neighbors/min".into(),
            "neighbors/max".into(),
            "cutoff/mean".into(),
            "cutoff/min".into(),
            "cutoff/max".into(),
            "density/min".into(),
            "density/max".into(),
            "dt".into(),
            "knn/fewer_than_n".into(),
            "knn/beyond_cell".into(),
            "pressure_noise".into(),
        ];
        leaves.extend(PHASE_NAMES.iter().map(|p| format!("timing/{p}")));
        leaves.extend(
            solver
                .probes
                .specs()
                .iter()
                .map(|p| format!("probes/{}", p.name())),
        );
        for l in &leaves {
            self.name_series(l);
        }
    }

    fn cutoff_points(&self, solver: &Solver) -> Points3D {
        let p = &solver.particles;
        let n = p.n_active;
        let rc = solver.search.settings.rcut;
        let range = (CUTOFF_RANGE.0 * rc, CUTOFF_RANGE.1 * rc);
        let pts = Points3D::new(p.pos[..n].iter().map(xyz)).with_radii([0.5 * solver.spacing]);
        if solver.search.settings.method == Method::Rcut {
            // One radius for all: a single colour, not one per particle.
            pts.with_colors([rgb(colormap::viridis(colormap::normalize(rc, range)))])
        } else {
            pts.with_colors(
                p.cutoff[..n]
                    .iter()
                    .map(|&c| rgb(colormap::viridis(colormap::normalize(c, range)))),
            )
        }
    }

    /// Log one frame of the solver's current state.
    pub fn log_frame(&mut self, solver: &mut Solver) {
        if !self.state.statics_done {
            self.log_statics(solver);
        }
        // The probes' time goes into the `stats` phase of this step: count it too.
        let before = solver.phases[Phase::Stats];
        let probes = solver.evaluate_probes();
        if self.state.phase_steps > 0 {
            self.state.phase_sum[Phase::Stats] += solver.phases[Phase::Stats] - before;
        }
        self.set_time(solver);
        let run = self.run.clone();
        let p = &solver.particles;
        let n = p.n_active;
        let radius = 0.5 * solver.spacing;

        // Particles coloured by density, with per-point values.
        let dr = self.opts.density_range;
        let points = Points3D::new(p.pos[..n].iter().map(xyz))
            .with_colors(
                p.rho[..n]
                    .iter()
                    .map(|&r| rgb(colormap::coolwarm(colormap::normalize(r, dr)))),
            )
            .with_radii([radius]);
        let nb: Vec<u32> = (0..n).map(|i| neighbor_count(&solver.search, i)).collect();
        let values = AnyValues::default()
            .with_component_from_data(
                "density",
                Arc::new(Float32Array::from(p.rho[..n].to_vec())) as ArrayRef,
            )
            .with_component_from_data(
                "pressure",
                Arc::new(Float32Array::from(p.pressure[..n].to_vec())) as ArrayRef,
            )
            .with_component_from_data("neighbors", Arc::new(UInt32Array::from(nb)) as ArrayRef)
            .with_component_from_data(
                "cutoff",
                Arc::new(Float32Array::from(p.cutoff[..n].to_vec())) as ArrayRef,
            );
        let r = self.rec.log(
            format!("{run}/particles"),
            &[&points as &dyn AsComponents, &values],
        );
        self.check(r);

        // Cut-off colouring: per frame in knn mode, once per rcut value in rcut mode.
        let settings = solver.search.settings;
        let log_cutoff = match settings.method {
            Method::Knn | Method::KnnSmooth => {
                self.state.constant_cutoff = None;
                true
            }
            Method::Rcut => {
                self.state.constant_cutoff != Some(settings.rcut)
                    || !solver.skips.constant_cutoff_once
            }
        };
        if log_cutoff {
            let pts = self.cutoff_points(solver);
            let r = self.rec.log(format!("{run}/cutoff"), &pts);
            self.check(r);
            if settings.method == Method::Rcut {
                self.state.constant_cutoff = Some(settings.rcut);
            }
        } else {
            // rcut, unchanged: the points move, their (single) cut-off colour stays.
            let pts = Points3D::update_fields().with_positions(p.pos[..n].iter().map(xyz));
            let r = self.rec.log(format!("{run}/cutoff"), &pts);
            self.check(r);
        }

        // Zero-energy-mode indicator.
        let noise = zero_energy::pressure_noise(solver, &mut self.noise);
        let pts = Points3D::new(solver.particles.pos[..n].iter().map(xyz))
            .with_colors(self.noise.iter().map(|&z| rgb(colormap::viridis(z))))
            .with_radii([radius]);
        let r = self.rec.log(format!("{run}/pressure_oscillation"), &pts);
        self.check(r);

        // Statistics.
        let s = *solver.stats();
        self.scalar("energy/kinetic", s.kinetic_energy);
        self.scalar("neighbors/mean", s.neighbors_mean);
        self.scalar("neighbors/min", s.neighbors_min as f64);
        self.scalar("neighbors/max", s.neighbors_max as f64);
        self.scalar("cutoff/mean", s.cutoff_mean);
        self.scalar("cutoff/min", s.cutoff_min as f64);
        self.scalar("cutoff/max", s.cutoff_max as f64);
        self.scalar("density/min", s.density_min as f64);
        self.scalar("density/max", s.density_max as f64);
        self.scalar("dt", s.dt as f64);
        self.scalar("knn/fewer_than_n", s.knn.fewer_than_n as f64);
        self.scalar("knn/beyond_cell", s.knn.beyond_cell as f64);
        self.scalar("pressure_noise", noise);
        let names: Vec<String> = solver
            .probes
            .specs()
            .iter()
            .map(|p| p.name().to_string())
            .collect();
        for (name, v) in names.iter().zip(probes) {
            self.scalar(&format!("probes/{name}"), v);
        }

        // Phase timings, averaged over the steps since the previous frame.
        if self.state.phase_steps > 0 {
            let k = self.state.phase_steps as f64;
            let avg = self.state.phase_sum;
            for (ph, t) in avg.iter() {
                self.scalar(&format!("timing/{}", ph.name()), 1e3 * t / k);
            }
        }
        self.state.phase_sum = PhaseTimes::default();
        self.state.phase_steps = 0;

        // Retirements since the previous frame.
        if solver.retired > self.state.last_retired {
            let text = format!(
                "{} particle(s) retired (left the domain or the tank); {} in total, {} active",
                solver.retired - self.state.last_retired,
                solver.retired,
                solver.particles.n_active
            );
            self.state.last_retired = solver.retired;
            self.log_event(solver, &text, level::INFO);
        }
        self.state.clock.wrote(solver);
    }
}

impl Observer for RerunLogger {
    fn started(&mut self, solver: &mut Solver) {
        self.state.last_retired = solver.retired;
        self.log_event(
            solver,
            &format!(
                "start: {} active fluid particles, {} wall particles, method {}",
                solver.particles.n_active,
                solver.particles.n_wall,
                solver.search.settings.method.name()
            ),
            level::INFO,
        );
        self.log_frame(solver);
    }

    fn stepped(&mut self, solver: &mut Solver, _sampled: bool) {
        self.state.phase_sum += solver.phases;
        self.state.phase_steps += 1;
        if self.state.clock.due(solver) {
            self.log_frame(solver);
        }
    }

    fn finished(&mut self, solver: &mut Solver, outcome: &Outcome) {
        if !self.state.clock.written_at(solver.step) {
            self.log_frame(solver);
        }
        if let Some(b) = &outcome.blew_up {
            self.log_event(solver, &b.to_string(), level::ERROR);
        } else if outcome.interrupted {
            self.log_event(solver, "interrupted", level::WARN);
        } else {
            self.log_event(
                solver,
                &format!(
                    "run completed at step {} (t = {:.6} s)",
                    solver.step, solver.time
                ),
                level::INFO,
            );
        }
        if let Err(e) = self.rec.flush_with_timeout(FLUSH_TIMEOUT) {
            eprintln!("sphlab: flushing the recording: {e}");
        }
    }

    fn save(&mut self) -> Vec<u8> {
        // Everything logged so far reaches the file before its length is taken: the resumed
        // run keeps exactly the frames up to the checkpoint.
        let file_bytes = self.file.as_ref().and_then(|f| {
            if let Err(e) = self.rec.flush_with_timeout(FLUSH_TIMEOUT) {
                eprintln!("sphlab: flushing the recording for a checkpoint: {e}");
            }
            std::fs::metadata(f).ok().map(|m| m.len())
        });
        let s = SavedLogger {
            state: self.state,
            file_bytes,
        };
        bincode::serialize(&s).expect("the logger's state serialises")
    }

    fn restore(
        &mut self,
        state: &[u8],
        _solver: &mut Solver,
    ) -> Result<(), crate::driver::RestoreError> {
        let s = SavedLogger::decode(state)?;
        self.state = s.state;
        // What was logged once lives in the part of the file the resumed run keeps; a run
        // without that file (a live viewer only) logs it again.
        if s.file_bytes.is_none() {
            self.state.constant_cutoff = None;
            self.state.statics_done = false;
        }
        Ok(())
    }
}
