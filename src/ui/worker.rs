//! The solver thread of the interactive simulator. It owns the solver(s) and the recording
//! stream, applies [`Command`]s between steps (a change takes effect at the next step; the
//! particle state carries over), logs every switch as a `TextLog` event, and reports a
//! [`Status`] after every displayed frame and every batch of commands. The GUI only sends
//! commands and reads statuses: it never waits for a step.
//!
//! One *session* is one solver state history: the start, a reset, a newly loaded scenario,
//! and switching side-by-side mode on or off each begin a new session, logged as a new
//! recording (the viewer shows the newest). Turning the record toggle on or off keeps the
//! recording (the new stream reuses its recording id) and only adds or removes the file.

use crate::analysis::zero_energy;
use crate::driver::{Observer, Outcome};
use crate::logging::{self, LogOptions, RerunLogger, level};
use crate::neighbors::{Method, NeighborSettings};
use crate::scenario::{self, Scenario};
use crate::solver::Solver;
use crate::sph::{DensityDiffusion, DensityMode, KernelKind, Slip, SphParams};
use rerun::log::LogMsg;
use rerun::sink::{FileSink, LogSink, SinkFlushError};
use rerun::{RecordingStream, RecordingStreamBuilder};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender, TryRecvError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime};

/// Where the live stream goes (in the app: the embedded viewer's log channel).
pub type LiveSink = Arc<dyn Fn(&[LogMsg]) + Send + Sync>;
/// Called after every status sent (in the app: `egui::Context::request_repaint`).
pub type Notify = Arc<dyn Fn() + Send + Sync>;

/// Entity roots of the two lanes.
pub const LANE_NAMES: [&str; 2] = ["a", "b"];

/// A request from the panel to the solver thread. `lane` is 0 (run A) or 1 (run B, in
/// side-by-side mode). Physical constants apply to every lane.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    /// Neighbour method of a lane.
    SetMethod {
        /// 0 or 1.
        lane: usize,
        /// The new method.
        method: Method,
    },
    /// Cell edge as a multiple of rcut (rcut) or rN (knn).
    SetCellFactor {
        /// 0 or 1.
        lane: usize,
        /// The factor (the paper's presets are 1.0 and 1.26).
        factor: f32,
    },
    /// N and rcut of a lane (matched to each other by the panel).
    SetNeighbors {
        /// 0 or 1.
        lane: usize,
        /// N (knn), the particle itself included.
        count: usize,
        /// The constant cut-off radius (rcut), m.
        rcut: f32,
    },
    /// knn: widen the search so that lists equal the true N nearest.
    SetExact {
        /// 0 or 1.
        lane: usize,
        /// On or off.
        exact: bool,
    },
    /// The smoothing kernel.
    SetKernel(KernelKind),
    /// Continuity or summation density.
    SetDensity(DensityMode),
    /// The density-diffusion form.
    SetDiffusion(DensityDiffusion),
    /// The wall condition of the viscous terms.
    SetSlip(Slip),
    /// Speed of sound c (m/s).
    SetSpeedOfSound(f32),
    /// Artificial viscosity α.
    SetAlpha(f32),
    /// Kinematic viscosity ν (m²/s).
    SetViscosity(f32),
    /// CFL number.
    SetCfl(f32),
    /// Stop stepping.
    Pause,
    /// Step continuously.
    Resume,
    /// One step, then stay paused.
    Step,
    /// Back to the initial state of the scenario (the current settings are kept).
    Reset,
    /// Load another scenario file (its own settings).
    Load(PathBuf),
    /// Steps between displayed (logged) frames.
    StepsPerFrame(u32),
    /// Side-by-side mode on (run B starts as a copy of run A with these neighbour settings)
    /// or off (`None`).
    SideBySide(Option<NeighborSettings>),
    /// Record to an .rrd file (on) or stop and finalise the file (off).
    Record(bool),
    /// Stop the thread (finalises the recording).
    Shutdown,
}

/// What one lane (solver) looks like after the last step.
#[derive(Clone, Debug, PartialEq)]
pub struct LaneStatus {
    /// Entity root (`a` or `b`).
    pub name: String,
    /// Current neighbour settings (used by the next step).
    pub settings: NeighborSettings,
    /// Settings the last step was computed with (`None` before the first step of a session).
    pub stepped_with: Option<NeighborSettings>,
    /// Cell edge of the grid (m).
    pub cell_edge: f32,
    /// Steps taken.
    pub step: u64,
    /// Simulated time (s).
    pub time: f64,
    /// Last time step (s).
    pub dt: f32,
    /// Active fluid particles.
    pub active: usize,
    /// Retired fluid particles.
    pub retired: usize,
    /// The five phase times of the last step (ms).
    pub phases_ms: [f64; 5],
    /// Mean neighbour count.
    pub neighbors_mean: f64,
    /// Mean cut-off radius (m).
    pub cutoff_mean: f64,
    /// Smallest cut-off radius (m).
    pub cutoff_min: f32,
    /// Largest cut-off radius (m).
    pub cutoff_max: f32,
    /// Kinetic energy (J).
    pub kinetic_energy: f64,
    /// RMS of the zero-energy-mode indicator (see [`crate::analysis::zero_energy`]).
    pub pressure_noise: f64,
    /// knn: particles with fewer than N candidates in their 27 cells.
    pub knn_fewer_than_n: usize,
    /// knn: particles whose N-th neighbour is beyond the cell edge.
    pub knn_beyond_cell: usize,
    /// The blow-up that stopped this lane, if any.
    pub blew_up: Option<String>,
}

/// What the solver thread reports.
#[derive(Clone, Debug, PartialEq)]
pub struct Status {
    /// Increases with every status.
    pub seq: u64,
    /// Increases with every new session (start, reset, load, side-by-side on/off).
    pub session: u64,
    /// Commands applied so far.
    pub applied: u64,
    /// Scenario name.
    pub scenario: String,
    /// Scenario file.
    pub scenario_path: PathBuf,
    /// Particle spacing dx (m).
    pub spacing: f32,
    /// Paused?
    pub paused: bool,
    /// Steps per displayed frame.
    pub steps_per_frame: u32,
    /// Steps per wall-clock second of run A (smoothed).
    pub steps_per_second: f64,
    /// Physical constants (the same in every lane).
    pub params: SphParams,
    /// One entry per lane (two in side-by-side mode).
    pub lanes: Vec<LaneStatus>,
    /// The .rrd file being written, if any.
    pub recording: Option<PathBuf>,
    /// The last event (a switch, an error), for the panel.
    pub message: Option<String>,
}

/// How the worker logs and paces.
#[derive(Clone)]
pub struct WorkerOptions {
    /// The scenario file (for names, reloads and the calibration path).
    pub scenario_path: PathBuf,
    /// The live stream (the embedded viewer), if any.
    pub live: Option<LiveSink>,
    /// Record from the start to this file (`--save`).
    pub save: Option<PathBuf>,
    /// Where the record toggle writes (`recordings/`).
    pub recording_dir: PathBuf,
    /// Logger options (density colour range); the frame cadence is the worker's own.
    pub log: LogOptions,
    /// Steps per displayed frame at the start.
    pub steps_per_frame: u32,
    /// At most this many displayed frames per wall-clock second (0 = as fast as possible).
    pub max_frame_rate: f64,
    /// Start paused.
    pub start_paused: bool,
    /// Called after every status.
    pub notify: Option<Notify>,
}

impl WorkerOptions {
    /// Defaults for a scenario file: no live sink, no file, 10 steps per frame, 30 fps.
    pub fn new(scenario_path: impl Into<PathBuf>) -> WorkerOptions {
        WorkerOptions {
            scenario_path: scenario_path.into(),
            live: None,
            save: None,
            recording_dir: PathBuf::from("recordings"),
            log: LogOptions::default(),
            steps_per_frame: 10,
            max_frame_rate: 30.0,
            start_paused: false,
            notify: None,
        }
    }
}

/// The handle of a running solver thread. Dropping it stops the thread and finalises the
/// recording.
pub struct Worker {
    /// Commands to the thread.
    pub tx: Sender<Command>,
    /// Statuses from the thread.
    pub rx: Receiver<Status>,
    handle: Option<JoinHandle<()>>,
    latest: Option<Status>,
}

impl Worker {
    /// Start the solver thread on a (validated) scenario.
    pub fn spawn(scenario: Scenario, opts: WorkerOptions) -> Worker {
        let (tx, crx) = mpsc::channel();
        let (stx, rx) = mpsc::channel();
        let handle = std::thread::Builder::new()
            .name("sphlab-solver".into())
            .spawn(move || {
                let mut w = Thread::new(scenario, opts, stx);
                w.run(crx);
            })
            .expect("spawn the solver thread");
        Worker {
            tx,
            rx,
            handle: Some(handle),
            latest: None,
        }
    }

    /// Send a command (ignored if the thread has ended).
    pub fn send(&self, cmd: Command) {
        let _ = self.tx.send(cmd);
    }

    /// The newest status received so far (drains the channel, never blocks).
    pub fn latest(&mut self) -> Option<&Status> {
        while let Ok(s) = self.rx.try_recv() {
            self.latest = Some(s);
        }
        self.latest.as_ref()
    }

    /// Wait until a status satisfies `pred` (or `timeout` passes); returns it.
    pub fn wait_for(
        &mut self,
        timeout: Duration,
        pred: impl Fn(&Status) -> bool,
    ) -> Option<Status> {
        let end = Instant::now() + timeout;
        if let Some(s) = self.latest()
            && pred(s)
        {
            return Some(s.clone());
        }
        loop {
            let left = end.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return None;
            }
            match self.rx.recv_timeout(left) {
                Ok(s) => {
                    let ok = pred(&s);
                    self.latest = Some(s);
                    if ok {
                        return self.latest.clone();
                    }
                }
                Err(_) => return None,
            }
        }
    }

    /// A command sender and the status receiver, for a GUI that polls them itself; the
    /// worker keeps a sender so that [`Worker::shutdown`] still works.
    pub fn take_channels(&mut self) -> (Sender<Command>, Receiver<Status>) {
        let (_, dead) = mpsc::channel();
        (self.tx.clone(), std::mem::replace(&mut self.rx, dead))
    }

    /// Stop the thread and wait for it (the recording is finalised when this returns).
    pub fn shutdown(&mut self) {
        let _ = self.tx.send(Command::Shutdown);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// A log sink feeding the live viewer and, optionally, a file.
struct PanelSink {
    live: Option<LiveSink>,
    file: Option<FileSink>,
}

impl LogSink for PanelSink {
    fn send(&self, msg: LogMsg) {
        if let Some(live) = &self.live {
            live(std::slice::from_ref(&msg));
        }
        if let Some(f) = &self.file {
            f.send(msg);
        }
    }

    fn send_all(&self, messages: Vec<LogMsg>) {
        if let Some(live) = &self.live {
            live(&messages);
        }
        if let Some(f) = &self.file {
            f.send_all(messages);
        }
    }

    fn flush_blocking(&self, timeout: Duration) -> Result<(), SinkFlushError> {
        match &self.file {
            Some(f) => LogSink::flush_blocking(f, timeout),
            None => Ok(()),
        }
    }
}

struct Lane {
    solver: Solver,
    logger: Option<RerunLogger>,
    stepped_with: Option<NeighborSettings>,
    blew_up: Option<String>,
    noise: f64,
}

impl Lane {
    fn event(&mut self, text: &str, lvl: &str) {
        if let Some(l) = &mut self.logger {
            l.log_event(&self.solver, text, lvl);
        }
    }

    fn frame(&mut self) {
        match &mut self.logger {
            Some(l) => {
                l.log_frame(&mut self.solver);
                self.noise = zero_energy::rms(l.last_oscillation());
            }
            None => {
                let mut z = Vec::new();
                self.noise = zero_energy::pressure_noise(&self.solver, &mut z);
            }
        }
    }

    fn status(&mut self, name: &str) -> LaneStatus {
        let st = *self.solver.stats();
        let s = &self.solver;
        LaneStatus {
            name: name.to_string(),
            settings: s.search.settings,
            stepped_with: self.stepped_with,
            cell_edge: s.search.grid.cell_edge(),
            step: s.step,
            time: s.time,
            dt: st.dt,
            active: s.particles.n_active,
            retired: s.retired,
            phases_ms: s.phases.0.map(|t| 1e3 * t),
            neighbors_mean: st.neighbors_mean,
            cutoff_mean: st.cutoff_mean,
            cutoff_min: st.cutoff_min,
            cutoff_max: st.cutoff_max,
            kinetic_energy: st.kinetic_energy,
            pressure_noise: self.noise,
            knn_fewer_than_n: st.knn.fewer_than_n,
            knn_beyond_cell: st.knn.beyond_cell,
            blew_up: self.blew_up.clone(),
        }
    }
}

/// One-line description of neighbour settings, for events.
pub fn describe(s: &NeighborSettings, dx: f32) -> String {
    let v = dx * dx * dx;
    match s.method {
        Method::Rcut => format!(
            "rcut (rcut = {:.5} m, cell factor {})",
            s.rcut, s.cell_factor
        ),
        Method::Knn => format!(
            "knn (N = {}, rN = {:.5} m, cell factor {}{})",
            s.neighbors,
            s.r_n(v),
            s.cell_factor,
            if s.exact { ", exact" } else { "" }
        ),
    }
}

struct Thread {
    base: Scenario,
    path: PathBuf,
    opts: WorkerOptions,
    lanes: Vec<Lane>,
    params: SphParams,
    paused: bool,
    pending_steps: u32,
    steps_per_frame: u32,
    session: u64,
    recording_id: String,
    record: bool,
    recording: Option<PathBuf>,
    files_written: u32,
    applied: u64,
    seq: u64,
    sps: f64,
    message: Option<String>,
    status_tx: Sender<Status>,
    quit: bool,
}

impl Thread {
    fn new(scenario: Scenario, opts: WorkerOptions, status_tx: Sender<Status>) -> Thread {
        let solver = Solver::from_scenario(&scenario);
        let params = solver.params;
        let record = opts.save.is_some();
        let mut t = Thread {
            path: opts.scenario_path.clone(),
            base: scenario,
            paused: opts.start_paused,
            pending_steps: 0,
            steps_per_frame: opts.steps_per_frame.max(1),
            opts,
            lanes: vec![Lane {
                solver,
                logger: None,
                stepped_with: None,
                blew_up: None,
                noise: 0.0,
            }],
            params,
            session: 0,
            recording_id: String::new(),
            record,
            recording: None,
            files_written: 0,
            applied: 0,
            seq: 0,
            sps: 0.0,
            message: None,
            status_tx,
            quit: false,
        };
        t.new_session();
        t
    }

    fn dx(&self) -> f32 {
        self.lanes[0].solver.spacing
    }

    /// The next file of the record toggle: `--save` first, then numbered siblings of it,
    /// or `recording_dir/<scenario>-panel-<time>.rrd`.
    fn next_file(&mut self) -> Result<PathBuf, String> {
        self.files_written += 1;
        let k = self.files_written;
        let p = match &self.opts.save {
            Some(p) if k == 1 => p.clone(),
            Some(p) => {
                let stem = p.file_stem().and_then(|s| s.to_str()).unwrap_or("panel");
                p.with_file_name(format!("{stem}-{k}.rrd"))
            }
            None => {
                std::fs::create_dir_all(&self.opts.recording_dir).map_err(|e| {
                    format!("cannot create {}: {e}", self.opts.recording_dir.display())
                })?;
                logging::sinks::default_recording_path(
                    &self.opts.recording_dir,
                    &format!("{}-panel", self.base.name),
                    SystemTime::now(),
                )
            }
        };
        logging::check_save_path(&p)?;
        Ok(p)
    }

    /// Open a stream for the current recording id (`fresh`: a new recording, with its
    /// properties) and the current record setting.
    fn open_stream(&mut self, fresh: bool) -> Option<RecordingStream> {
        self.recording = None;
        let file = if self.record {
            match self.next_file() {
                Ok(p) => match FileSink::new(&p) {
                    Ok(f) => {
                        self.recording = Some(p);
                        Some(f)
                    }
                    Err(e) => {
                        self.message = Some(format!("cannot record to {}: {e}", p.display()));
                        None
                    }
                },
                Err(e) => {
                    self.message = Some(e);
                    None
                }
            }
        } else {
            None
        };
        if file.is_none() {
            self.record = false;
        }
        if self.opts.live.is_none() && file.is_none() {
            return None;
        }
        let name = format!("{} (panel, session {})", self.base.name, self.session);
        let rec = RecordingStreamBuilder::new("sphlab")
            .recording_id(self.recording_id.clone())
            .recording_name(name)
            .send_properties(fresh)
            .buffered();
        let rec = match rec {
            Ok(r) => r,
            Err(e) => {
                self.message = Some(format!("cannot open the recording stream: {e}"));
                return None;
            }
        };
        rec.set_sink(Box::new(PanelSink {
            live: self.opts.live.clone(),
            file,
        }));
        Some(rec)
    }

    fn blueprint(&self) -> rerun::blueprint::Blueprint {
        if self.lanes.len() == 2 {
            logging::blueprint_compare(LANE_NAMES[0], LANE_NAMES[1])
        } else {
            logging::blueprint_single(LANE_NAMES[0])
        }
    }

    /// Give every lane a logger on a (new) stream and log the statics and a first frame.
    fn attach_loggers(&mut self, fresh: bool) {
        // Drop the old loggers first: their stream's last handle finalises its file.
        for l in &mut self.lanes {
            l.logger = None;
        }
        let rec = self.open_stream(fresh);
        if let Some(r) = &rec
            && let Err(e) = logging::send_blueprint(r, &self.blueprint())
        {
            self.message = Some(e);
        }
        let opts = LogOptions {
            every: u64::MAX, // frames are logged by the worker, not by step count
            ..self.opts.log
        };
        for (k, l) in self.lanes.iter_mut().enumerate() {
            l.logger = rec
                .clone()
                .map(|r| RerunLogger::new(r, LANE_NAMES[k], opts));
            if let Some(lg) = &mut l.logger {
                lg.started(&mut l.solver);
            }
        }
    }

    fn new_session(&mut self) {
        self.session += 1;
        let nanos = SystemTime::now()
            .duration_since(SystemTime::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        self.recording_id = format!(
            "sphlab-panel-{}-{nanos}-{}",
            std::process::id(),
            self.session
        );
        self.attach_loggers(true);
        for l in &mut self.lanes {
            l.frame_noise_if_unlogged();
        }
    }

    fn finish_loggers(&mut self) {
        let outcome = Outcome {
            completed: true,
            ..Outcome::default()
        };
        for l in &mut self.lanes {
            if let Some(lg) = &mut l.logger {
                lg.finished(&mut l.solver, &outcome);
            }
            l.logger = None;
        }
    }

    /// The scenario with the current settings of lane `k`, for a reset.
    fn scenario_with(&self, k: usize) -> Scenario {
        let mut s = self.base.clone();
        let st = self.lanes[k].solver.search.settings;
        s.neighbors.method = st.method;
        s.neighbors.count = st.neighbors;
        s.neighbors.rcut = Some(st.rcut);
        s.neighbors.cell_factor = st.cell_factor;
        s.neighbors.exact = st.exact;
        let p = &self.params;
        s.sph.kernel = p.kernel;
        s.sph.density = p.density;
        s.sph.density_diffusion = p.diffusion;
        s.sph.delta = p.delta;
        s.tank.slip = p.slip;
        s.time.density_update = p.density_update;
        s.fluid.speed_of_sound = p.speed_of_sound;
        s.fluid.alpha = p.alpha;
        s.fluid.viscosity = p.viscosity;
        s.time.cfl = p.cfl;
        s
    }

    fn new_lane(solver: Solver) -> Lane {
        Lane {
            solver,
            logger: None,
            stepped_with: None,
            blew_up: None,
            noise: 0.0,
        }
    }

    fn lane_mut(&mut self, lane: usize) -> Option<&mut Lane> {
        self.lanes.get_mut(lane)
    }

    fn switch_neighbors(&mut self, lane: usize, f: impl FnOnce(&mut NeighborSettings)) {
        let dx = self.dx();
        let Some(l) = self.lane_mut(lane) else {
            return;
        };
        let old = l.solver.search.settings;
        let mut new = old;
        f(&mut new);
        if new == old {
            return;
        }
        if new.method == Method::Knn {
            let total = l.solver.particles.n_fluid + l.solver.particles.n_wall;
            new.neighbors = new.neighbors.clamp(2, total.max(2));
        }
        if !(new.rcut.is_finite() && new.rcut > 0.0 && new.cell_factor.is_finite())
            || new.cell_factor < 0.5
        {
            self.message = Some("ignored: rcut must be > 0 and the cell factor ≥ 0.5".into());
            return;
        }
        l.solver.set_neighbors(new);
        let text = format!(
            "switched neighbour search at step {}: {} → {}",
            l.solver.step,
            describe(&old, dx),
            describe(&new, dx)
        );
        l.event(&text, level::INFO);
        self.message = Some(format!("{}: {text}", LANE_NAMES[lane]));
    }

    fn switch_params(&mut self, what: &str, f: impl FnOnce(&mut SphParams)) {
        let mut p = self.params;
        f(&mut p);
        if p == self.params {
            return;
        }
        let valid = p.speed_of_sound.is_finite()
            && p.speed_of_sound > 0.0
            && p.alpha >= 0.0
            && p.viscosity >= 0.0
            && p.cfl > 0.0
            && p.cfl <= 1.0;
        if !valid {
            self.message = Some(format!("ignored {what}: out of range"));
            return;
        }
        self.params = p;
        let mut text = String::new();
        for l in &mut self.lanes {
            l.solver.set_params(p);
            text = format!("switched {what} at step {}", l.solver.step);
            l.event(&text, level::INFO);
        }
        self.message = Some(text);
    }

    fn apply(&mut self, cmd: Command) {
        self.applied += 1;
        match cmd {
            Command::SetMethod { lane, method } => {
                self.switch_neighbors(lane, |s| s.method = method)
            }
            Command::SetCellFactor { lane, factor } => {
                self.switch_neighbors(lane, |s| s.cell_factor = factor)
            }
            Command::SetNeighbors { lane, count, rcut } => self.switch_neighbors(lane, |s| {
                s.neighbors = count;
                s.rcut = rcut;
            }),
            Command::SetExact { lane, exact } => self.switch_neighbors(lane, |s| s.exact = exact),
            Command::SetKernel(k) => {
                self.switch_params(&format!("kernel to {}", k.name()), |p| p.kernel = k)
            }
            Command::SetDensity(d) => {
                self.switch_params(&format!("density to {}", d.name()), |p| p.density = d)
            }
            Command::SetDiffusion(d) => self
                .switch_params(&format!("density diffusion to {}", d.name()), |p| {
                    p.diffusion = d
                }),
            Command::SetSlip(w) => {
                self.switch_params(&format!("wall slip to {}", w.name()), |p| p.slip = w)
            }
            Command::SetSpeedOfSound(c) => self
                .switch_params(&format!("speed of sound to {c} m/s"), |p| {
                    p.speed_of_sound = c
                }),
            Command::SetAlpha(a) => {
                self.switch_params(&format!("artificial viscosity α to {a}"), |p| p.alpha = a)
            }
            Command::SetViscosity(v) => self
                .switch_params(&format!("kinematic viscosity ν to {v} m²/s"), |p| {
                    p.viscosity = v
                }),
            Command::SetCfl(c) => self.switch_params(&format!("CFL to {c}"), |p| p.cfl = c),
            Command::Pause => {
                self.paused = true;
                self.pending_steps = 0;
            }
            Command::Resume => {
                if self.lanes.iter().any(|l| l.blew_up.is_some()) {
                    self.message = Some("a run blew up: reset or load a scenario first".into());
                } else {
                    self.paused = false;
                }
            }
            Command::Step => {
                self.paused = true;
                self.pending_steps += 1;
            }
            Command::StepsPerFrame(k) => self.steps_per_frame = k.max(1),
            Command::Reset => self.reset(None),
            Command::Load(path) => match scenario::load(&path, &[]) {
                Ok(s) => self.reset(Some((s, path))),
                Err(e) => self.message = Some(e.to_string()),
            },
            Command::SideBySide(b) => self.side_by_side(b),
            Command::Record(on) => {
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
            Command::Shutdown => self.quit = true,
        }
    }

    fn reset(&mut self, load: Option<(Scenario, PathBuf)>) {
        self.finish_loggers();
        let loaded = load.is_some();
        let scenarios: Vec<Scenario> = match load {
            Some((s, p)) => {
                self.base = s.clone();
                self.path = p;
                vec![s; self.lanes.len()]
            }
            None => (0..self.lanes.len())
                .map(|k| self.scenario_with(k))
                .collect(),
        };
        self.lanes = scenarios
            .iter()
            .map(|s| Thread::new_lane(Solver::from_scenario(s)))
            .collect();
        if loaded && self.lanes.len() == 2 {
            // Run B of a new scenario: the other method.
            let mut st = self.lanes[0].solver.search.settings;
            st.method = match st.method {
                Method::Rcut => Method::Knn,
                Method::Knn => Method::Rcut,
            };
            self.lanes[1].solver.set_neighbors(st);
        }
        self.params = self.lanes[0].solver.params;
        self.pending_steps = 0;
        self.new_session();
        self.message = Some(if loaded {
            format!("loaded {}", self.path.display())
        } else {
            "reset to the initial state".into()
        });
    }

    fn side_by_side(&mut self, b: Option<NeighborSettings>) {
        match b {
            Some(st) if self.lanes.len() == 1 => {
                self.finish_loggers();
                let mut solver = self.lanes[0].solver.clone();
                solver.set_neighbors(st);
                let mut lane = Thread::new_lane(solver);
                lane.blew_up = self.lanes[0].blew_up.clone();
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

    /// Drain the commands that are waiting; `wait` = block up to that long for the first.
    fn poll(&mut self, rx: &Receiver<Command>, wait: Option<Duration>) -> bool {
        let mut any = false;
        if let Some(w) = wait {
            match rx.recv_timeout(w) {
                Ok(c) => {
                    self.apply(c);
                    any = true;
                }
                Err(RecvTimeoutError::Timeout) => return false,
                Err(RecvTimeoutError::Disconnected) => {
                    self.quit = true;
                    return false;
                }
            }
        }
        loop {
            match rx.try_recv() {
                Ok(c) => {
                    self.apply(c);
                    any = true;
                    if self.quit {
                        break;
                    }
                }
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => {
                    self.quit = true;
                    break;
                }
            }
        }
        any
    }

    /// One step of the lane that is behind in simulated time (lockstep, as `compare`).
    fn step_once(&mut self) {
        let k = if self.lanes.len() == 2
            && self.lanes[1].blew_up.is_none()
            && self.lanes[1].solver.time < self.lanes[0].solver.time
        {
            1
        } else {
            0
        };
        let l = &mut self.lanes[k];
        if l.blew_up.is_some() {
            self.paused = true;
            return;
        }
        let used = l.solver.search.settings;
        let result = l.solver.step();
        l.stepped_with = Some(used);
        if let Some(lg) = &mut l.logger {
            lg.stepped(&mut l.solver, false);
        }
        if let Err(b) = result {
            let text = b.to_string();
            l.event(&text, level::ERROR);
            l.blew_up = Some(text.clone());
            self.message = Some(format!(
                "{} blew up: {text} — reset or load a scenario",
                LANE_NAMES[k]
            ));
            self.paused = true;
            self.pending_steps = 0;
        }
    }

    fn send_status(&mut self) {
        self.seq += 1;
        let lanes = self
            .lanes
            .iter_mut()
            .enumerate()
            .map(|(k, l)| l.status(LANE_NAMES[k]))
            .collect();
        let s = Status {
            seq: self.seq,
            session: self.session,
            applied: self.applied,
            scenario: self.base.name.clone(),
            scenario_path: self.path.clone(),
            spacing: self.dx(),
            paused: self.paused,
            steps_per_frame: self.steps_per_frame,
            steps_per_second: self.sps,
            params: self.params,
            lanes,
            recording: self.recording.clone(),
            message: self.message.clone(),
        };
        let _ = self.status_tx.send(s);
        if let Some(n) = &self.opts.notify {
            n();
        }
    }

    fn run(&mut self, rx: Receiver<Command>) {
        self.send_status();
        let mut last_frame = Instant::now();
        while !self.quit {
            let idle = self.paused && self.pending_steps == 0;
            let changed = if idle {
                self.poll(&rx, Some(Duration::from_millis(200)))
            } else {
                self.poll(&rx, None)
            };
            if self.quit {
                break;
            }
            if self.paused && self.pending_steps == 0 {
                if changed {
                    self.send_status();
                }
                continue;
            }
            // One displayed frame: K steps (or the pending single steps), commands applied
            // between steps, then one logged frame per lane and a status.
            let single = self.paused;
            let target = if single { 1 } else { self.steps_per_frame };
            let start = Instant::now();
            let steps_a0 = self.lanes[0].solver.step;
            let mut k = 0;
            while k < target && !self.quit {
                if k > 0 {
                    self.poll(&rx, None);
                    if self.paused && !single {
                        break;
                    }
                }
                let before = self.lanes[0].solver.step;
                self.step_once();
                // Run B catches up with A in simulated time before A steps again.
                while self.lanes.len() == 2
                    && self.lanes[1].blew_up.is_none()
                    && self.lanes[1].solver.time < self.lanes[0].solver.time
                    && self.lanes[0].blew_up.is_none()
                {
                    self.step_once();
                }
                if self.lanes[0].solver.step > before || self.lanes[0].blew_up.is_some() {
                    k += 1;
                }
                if self.lanes.iter().any(|l| l.blew_up.is_some()) {
                    break;
                }
            }
            if single {
                self.pending_steps = self.pending_steps.saturating_sub(1);
            }
            let elapsed = start.elapsed().as_secs_f64();
            let steps = (self.lanes[0].solver.step - steps_a0) as f64;
            if steps > 0.0 && elapsed > 0.0 {
                let now = steps / elapsed;
                self.sps = if self.sps > 0.0 {
                    0.8 * self.sps + 0.2 * now
                } else {
                    now
                };
            }
            for l in &mut self.lanes {
                l.frame();
            }
            self.send_status();
            // Pace the displayed frames; commands that arrive meanwhile are applied at once.
            if self.opts.max_frame_rate > 0.0 && !self.paused {
                let period = Duration::from_secs_f64(1.0 / self.opts.max_frame_rate);
                loop {
                    let left = period.saturating_sub(last_frame.elapsed());
                    if left.is_zero() || self.quit || self.paused {
                        break;
                    }
                    if self.poll(&rx, Some(left)) {
                        self.send_status();
                    }
                }
            }
            last_frame = Instant::now();
        }
        self.finish_loggers();
        self.send_status();
    }
}

impl Lane {
    fn frame_noise_if_unlogged(&mut self) {
        if self.logger.is_none() {
            let mut z = Vec::new();
            self.noise = zero_energy::pressure_noise(&self.solver, &mut z);
        } else if let Some(l) = &self.logger {
            self.noise = zero_energy::rms(l.last_oscillation());
        }
    }
}

/// Is this a scenario file (`*.toml`) that `scenarios/` lists?
pub fn list_scenarios(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().and_then(|e| e.to_str()) == Some("toml"))
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}
