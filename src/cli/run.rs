//! `sphlab run`: a headless run with a progress bar, a phase table and a JSON summary.

use super::setup::{
    check_memory, check_solver, check_writable, end_of, load_scenario, thread_pool,
};
use super::summary::print_phase_table;
use super::{LogArgs, RunArgs, summary};
use crate::driver::checkpoint::{self, Checkpoint, Checkpoints};
use crate::driver::{self, Control, End, Series};
use crate::exit::{Error, Outcome, bad_input};
use crate::logging::{self, LogOptions, RerunLogger};
use crate::scenario::Scenario;
use crate::signals;
use crate::solver::Solver;
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What a checkpoint of `sphlab run` keeps of the command line, to rebuild the run.
#[derive(Debug, Serialize, Deserialize)]
struct RunFront {
    /// The scenario file as given, its folder (meshes are found from it), its text at the
    /// start and the overrides.
    scenario_file: PathBuf,
    scenario_dir: PathBuf,
    scenario_text: String,
    overrides: Vec<String>,
    end: End,
    summary: Option<PathBuf>,
    /// The logging flags, with `save` set to the file being written.
    log: LogArgs,
    recording_id: Option<String>,
    vtk: Option<PathBuf>,
    no_skip: bool,
    checkpoint: PathBuf,
    checkpoint_every: f64,
}

/// A run ready to go: fresh, or rebuilt from a checkpoint.
struct Prepared {
    scenario: Scenario,
    solver: Solver,
    series: Series,
    front: RunFront,
    /// The checkpoint's observer states and the step loop's place, when resuming.
    resumed: Option<(Vec<Vec<u8>>, checkpoint::Resume)>,
}

fn checkpoint_interval(x: Option<f64>) -> Result<Option<f64>, Error> {
    match x {
        Some(s) if !(s.is_finite() && s > 0.0) => Err(bad_input(format!(
            "--checkpoint-every must be a number of seconds > 0 (got {s})"
        ))),
        x => Ok(x),
    }
}

/// A fresh run from the scenario file and flags.
fn prepare_fresh(args: &RunArgs) -> Result<(Prepared, rayon::ThreadPool, LogOptions), Error> {
    let sa = args
        .solver()
        .expect("clap requires a scenario without --resume");
    let scenario = load_scenario(&sa)?;
    let shown = sa.scenario.display().to_string();
    if let Err(e) = check_memory(&scenario) {
        return Err(bad_input(format!("{shown}: {e}")));
    }
    let (end, pool, log_opts) = args.control.prepare_with_log(&scenario, &args.log)?;
    let every = checkpoint_interval(args.checkpoint_every)?;
    let method = scenario.neighbors.method.name();
    let checkpoint = args.checkpoint.clone().unwrap_or_else(|| {
        PathBuf::from("recordings").join(format!("{}-{method}.ckpt", scenario.name))
    });
    if every.is_some() || args.checkpoint.is_some() {
        if args.checkpoint.is_none() {
            let _ = std::fs::create_dir_all("recordings");
        }
        check_writable(&checkpoint, "--checkpoint")?;
    }
    let text = std::fs::read_to_string(&sa.scenario).unwrap_or_default();
    let solver = pool.install(|| {
        let mut solver = Solver::new(scenario.setup());
        if args.no_skip {
            solver.skips = crate::solver::Skips::NONE;
        }
        solver
    });
    if let Err(e) = check_solver(&scenario, &solver) {
        return Err(bad_input(format!("{shown}: {e}")));
    }
    let series = Series::for_solver(&solver);
    let front = RunFront {
        scenario_file: sa.scenario.clone(),
        scenario_dir: sa
            .scenario
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default(),
        scenario_text: text,
        overrides: sa.overrides(),
        end,
        summary: args.control.summary.clone(),
        log: args.log.clone(),
        recording_id: None,
        vtk: args.vtk.clone(),
        no_skip: args.no_skip,
        checkpoint,
        checkpoint_every: every.unwrap_or(0.0),
    };
    let p = Prepared {
        scenario,
        solver,
        series,
        front,
        resumed: None,
    };
    Ok((p, pool, log_opts))
}

/// A run rebuilt from its checkpoint; the flags that may be given again override it.
fn prepare_resume(
    args: &RunArgs,
    file: &Path,
) -> Result<(Prepared, rayon::ThreadPool, LogOptions), Error> {
    if !args.flags.overrides.is_empty() {
        return Err(bad_input(
            "--resume continues the run as it was set up: give no parameter flags with it",
        ));
    }
    let ck = Checkpoint::read(file).map_err(bad_input)?;
    let mut front: RunFront = serde_json::from_slice(&ck.front).map_err(|e| {
        bad_input(format!(
            "`{}` is not a checkpoint of `sphlab run` ({e})",
            file.display()
        ))
    })?;
    let scenario = crate::scenario::load::from_str_in(
        &front.scenario_text,
        &front.scenario_file.display().to_string(),
        &front.overrides,
        &front.scenario_dir,
    )
    .map_err(|e| bad_input(format!("the checkpoint's scenario: {e}")))?;
    if args.control.end.is_some() || args.control.steps.is_some() {
        front.end = end_of(&scenario, args.control.end, args.control.steps)?;
    }
    if let Some(p) = &args.control.summary {
        check_writable(p, "--summary")?;
        front.summary = Some(p.clone());
    }
    if let Some(every) = checkpoint_interval(args.checkpoint_every)? {
        front.checkpoint_every = every;
    }
    front.checkpoint = args
        .checkpoint
        .clone()
        .unwrap_or_else(|| file.to_path_buf());
    let pool = thread_pool(args.control.threads)?;
    let log_opts = front.log.check().map_err(bad_input)?;
    let resume = ck.resume();
    let p = Prepared {
        scenario,
        solver: ck.solver,
        series: ck.series,
        front,
        resumed: Some((ck.observers, resume)),
    };
    Ok((p, pool, log_opts))
}

/// Where `--resume` keeps a recording while it copies the part up to the checkpoint.
fn part_of(file: &Path) -> PathBuf {
    let mut moved = file.as_os_str().to_owned();
    moved.push(".part");
    PathBuf::from(moved)
}

/// Open the recording of a run; a resumed one first takes up the part of its file written
/// up to the checkpoint. Returns the logger and the file.
fn open_logger(
    p: &mut Prepared,
    log_opts: LogOptions,
) -> Result<Option<(RerunLogger, Option<PathBuf>)>, Error> {
    let method = p.solver.search.settings.method.name();
    let name = format!("{}-{method}", p.scenario.name);
    let Some((states, _)) = &p.resumed else {
        let Some((rec, file)) = p.front.log.open_file(&name, None).map_err(bad_input)? else {
            return Ok(None);
        };
        if let Err(e) = logging::send_blueprint(&rec, &logging::blueprint_single(method)) {
            eprintln!("warning: {e}");
        }
        p.front.recording_id = logging::recording_id(&rec);
        // A resumed run writes the same file.
        if file.is_some() {
            p.front.log.save = file.clone();
        }
        let logger = RerunLogger::new(rec, method, log_opts).with_file(file.clone());
        return Ok(Some((logger, file)));
    };
    // The observers are the progress bar, then the logger.
    let saved = states
        .get(1)
        .map(|s| logging::SavedLogger::decode(s))
        .transpose()
        .map_err(bad_input)?;
    // The file the checkpoint measured: `FILE.part` when an earlier resume was cut before
    // its first checkpoint (it moved FILE there), else FILE, which moves there now.
    let mut part = None;
    if let (Some(file), Some(bytes)) = (
        p.front.log.save.clone(),
        saved.as_ref().and_then(|s| s.file_bytes),
    ) {
        let moved = part_of(&file);
        if !moved.exists() {
            std::fs::rename(&file, &moved).map_err(|e| {
                bad_input(format!(
                    "cannot continue the recording `{}` ({e}): resume needs it as the run left it",
                    file.display()
                ))
            })?;
        }
        part = Some((moved, bytes));
    }
    let id = p.front.recording_id.clone();
    let Some((rec, file)) = p.front.log.open_file(&name, id).map_err(bad_input)? else {
        return Ok(None);
    };
    if let Some((moved, bytes)) = &part {
        let n = logging::replay_prefix(moved, *bytes, &rec).map_err(bad_input)?;
        err!(
            "sphlab: the recording continues from the checkpoint ({n} messages kept from {})",
            moved.display()
        );
    }
    let logger = RerunLogger::new(rec, method, log_opts).with_file(file.clone());
    Ok(Some((logger, file)))
}

/// `sphlab run`.
pub fn run(args: RunArgs) -> Outcome {
    if args.resume.is_none()
        && let Some(p) = &args.scenario
        && crate::scenario::gas::is_gas_file(p)
    {
        return super::gas::run(&args, p);
    }
    let (mut p, pool, log_opts) = match &args.resume {
        Some(file) => prepare_resume(&args, file)?,
        None => prepare_fresh(&args)?,
    };
    let threads = pool.current_num_threads();
    pool.install(|| {
        let st = p.solver.search.settings;
        eprintln!(
            "sphlab: {} — {} fluid + {} wall particles, method {} (N = {}, rcut = {:.5} m, cell factor {}), {} thread(s)",
            p.scenario.name,
            p.solver.particles.n_fluid,
            p.solver.particles.n_wall,
            st.method.name(),
            st.neighbors,
            st.rcut,
            st.cell_factor,
            threads
        );
        if p.resumed.is_some() {
            eprintln!(
                "sphlab: resuming at step {} (t = {:.4} s) from {}",
                p.solver.step,
                p.solver.time,
                args.resume.as_deref().unwrap_or(Path::new("")).display()
            );
        }
        let end = p.front.end;
        let ctl = Control {
            end,
            sample_interval: p.scenario.output.sample_interval,
            stop: signals::stop_flag(),
        };
        let (mut logger, part) = match open_logger(&mut p, log_opts)? {
            Some((l, f)) => (Some(l), f),
            None => (None, None),
        };
        let mut vtk = match &p.front.vtk {
            Some(dir) => {
                match crate::vtk::VtkSeries::create(dir, &p.scenario.name, log_opts.every, log_opts.fps) {
                    Ok(v) => Some(v),
                    Err(e) => return Err(bad_input(e)),
                }
            }
            None => None,
        };
        let mut bar = Progress::new(end, args.quiet);
        let mut checkpoints = (p.front.checkpoint_every > 0.0).then(|| {
            Checkpoints::new(
                p.front.checkpoint.clone(),
                p.front.checkpoint_every,
                serde_json::to_vec(&p.front).expect("the run's flags serialise"),
            )
        });
        let start = Instant::now();
        let start_step = p.solver.step;
        let outcome = {
            let mut observers: Vec<&mut dyn driver::Observer> = vec![&mut bar];
            if let Some(l) = logger.as_mut() {
                observers.push(l);
            }
            if let Some(v) = vtk.as_mut() {
                observers.push(v);
            }
            let resume = match &p.resumed {
                Some((states, resume)) => {
                    if states.len() != observers.len() {
                        return Err(bad_input("the checkpoint's observers do not match the run's"));
                    }
                    for (o, s) in observers.iter_mut().zip(states) {
                        o.restore(s, &mut p.solver).map_err(bad_input)?;
                    }
                    // The recording now holds the part up to the checkpoint: a checkpoint
                    // at once measures it, and the moved copy can go.
                    if let Some(c) = checkpoints.as_mut() {
                        c.wall_before = resume.wall;
                        c.write_now(&p.solver, &p.series, *resume, &mut observers);
                    }
                    if let (Some(c), Some(file)) = (&checkpoints, &part)
                        && c.error.is_none()
                    {
                        let _ = std::fs::remove_file(part_of(file));
                    }
                    Some(*resume)
                }
                None => None,
            };
            checkpoint::run(
                &mut p.solver,
                &ctl,
                &mut p.series,
                &mut observers,
                checkpoints.as_mut(),
                resume,
            )
        };
        let wall = start.elapsed().as_secs_f64();
        bar.finish();
        // Dropping the last handle of the stream writes the .rrd footer.
        drop(logger);
        if checkpoints.is_none()
            && let Some(file) = &part
        {
            // Without checkpoints the resumed recording is whole once written.
            let _ = std::fs::remove_file(part_of(file));
        }
        if let Some(v) = &vtk {
            err!(
                "ParaView series: {} frame(s), open {}",
                v.frames(),
                v.index_path().display()
            );
        }
        let solver = &mut p.solver;
        let series = &p.series;
        let scenario = &p.scenario;
        // The summary before anything is printed: after SIGHUP the terminal may be gone.
        if let Some(path) = &p.front.summary {
            let mut json = summary::summary(scenario, solver, series, &outcome, wall, threads);
            if p.resumed.is_some() {
                // The wall time is this process's: so are the steps it ran.
                json["resumed_at_step"] = serde_json::json!(start_step);
                json["steps_per_second"] =
                    serde_json::json!((solver.step - start_step) as f64 / wall.max(1e-12));
            }
            let text = serde_json::to_string_pretty(&json).expect("summary serialises");
            if let Err(e) = std::fs::write(path, text) {
                return Err(Error::Failed(format!(
                    "cannot write the summary `{}`: {e}",
                    path.display()
                )));
            }
            err!("summary written to {}", path.display());
        }
        if let Some(c) = &checkpoints {
            match &c.error {
                Some(e) => err!("sphlab: {e}"),
                None => err!(
                    "checkpoint: {} written, the last at step {}; continue with: sphlab run --resume {}",
                    c.written,
                    solver.step,
                    c.path.display()
                ),
            }
        }
        out!(
            "{} steps, t = {:.4} s, {:.2} s wall, {:.1} steps/s, {} active / {} retired / {} escaped",
            solver.step,
            solver.time,
            wall,
            (solver.step - start_step) as f64 / wall.max(1e-12),
            solver.particles.n_active,
            solver.retired,
            solver.escaped
        );
        print_phase_table(solver);
        out!(
            "logging and progress between steps: {:.3} s ({:.1}% of the step time)",
            outcome.observer_time,
            100.0 * outcome.observer_time / solver.totals.total().max(1e-12)
        );
        if let Some(b) = &outcome.blew_up {
            return Err(Error::BlewUp(b.to_string()));
        }
        if let Some(e) = vtk.as_ref().and_then(|v| v.error()) {
            return Err(Error::Failed(format!(
                "the ParaView series is incomplete: {e}"
            )));
        }
        if let Some(e) = checkpoints.as_ref().and_then(|c| c.error.clone()) {
            return Err(Error::Failed(e.to_string()));
        }
        if outcome.interrupted {
            err!(
                "interrupted at step {} (t = {:.4} s) by {}; the recording and the summary are complete up to that step",
                solver.step,
                solver.time,
                signals::name()
            );
            return Err(Error::Interrupted(signals::exit_code()));
        }
        Ok(())
    })
}

/// Seconds between progress lines when stderr is not a terminal.
const PROGRESS_LINE_EVERY: f64 = 5.0;

/// The progress: a bar on a terminal, otherwise (a pipe, a log file, CI, `nohup`) a line
/// every few seconds, so that a run without a terminal still shows it is working.
struct Progress {
    bar: ProgressBar,
    end: End,
    /// Start and time of the last line, when printing lines.
    lines: Option<(Instant, Instant)>,
}

impl Progress {
    fn new(end: End, quiet: bool) -> Self {
        let len = match end {
            End::Time(_) => 1000,
            End::Steps(k) => k,
        };
        let terminal = std::io::stderr().is_terminal();
        let bar = if quiet || !terminal {
            ProgressBar::hidden()
        } else {
            ProgressBar::new(len)
        };
        bar.set_style(
            ProgressStyle::with_template("{bar:40} {percent:>3}% {msg} [{elapsed_precise}<{eta}]")
                .expect("valid template"),
        );
        let lines = (!quiet && !terminal).then(|| (Instant::now(), Instant::now()));
        Progress { bar, end, lines }
    }

    fn finish(&self) {
        self.bar.finish_and_clear();
    }

    /// Fraction of the run done.
    fn done(&self, s: &Solver) -> f64 {
        match self.end {
            End::Time(t) => s.time / t,
            End::Steps(k) => s.step as f64 / k as f64,
        }
        .clamp(0.0, 1.0)
    }
}

impl driver::Observer for Progress {
    fn stepped(&mut self, s: &mut Solver, _sampled: bool) {
        if !s.step.is_multiple_of(16) {
            return;
        }
        let done = self.done(s);
        if let Some((start, last)) = &mut self.lines {
            if last.elapsed().as_secs_f64() >= PROGRESS_LINE_EVERY {
                *last = Instant::now();
                let el = start.elapsed().as_secs_f64();
                let eta = if done > 0.0 {
                    el * (1.0 - done) / done
                } else {
                    0.0
                };
                err!(
                    "sphlab: step {} t = {:.4} s, {:.1}% done, {:.0} s elapsed, about {:.0} s to go",
                    s.step,
                    s.time,
                    100.0 * done,
                    el,
                    eta
                );
            }
            return;
        }
        self.bar
            .set_position((done * self.bar.length().unwrap_or(1000) as f64) as u64);
        let ke = s.stats().kinetic_energy;
        self.bar
            .set_message(format!("step {} t={:.3}s KE={ke:.3e}J", s.step, s.time));
    }
}
