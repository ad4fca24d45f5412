//! `sphlab run`: a headless run with a progress bar, a phase table and a JSON summary.

use super::{EXIT_BLEW_UP, RunArgs, SolverArgs, bad_input, summary};
use crate::driver::{self, Control, End, Series};
use crate::logging::{self, RerunLogger};
use crate::scenario::{self, Scenario};
use crate::signals;
use crate::solver::Solver;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::Path;
use std::time::Instant;

/// Bytes a particle needs, measured on the dam break (particles, lists, grid, scratch).
pub const BYTES_PER_PARTICLE: f64 = 600.0;

/// Load and validate the scenario of `args`, with flags applied.
pub fn load_scenario(args: &SolverArgs) -> Result<Scenario, String> {
    scenario::load(&args.scenario, &args.overrides()).map_err(|e| e.to_string())
}

/// Refuse scenes that would not fit in memory, with the estimate.
pub fn check_memory(s: &Scenario) -> Result<(), String> {
    let n = scenario::build::estimate_particles(s);
    let need = n * BYTES_PER_PARTICLE;
    if let Some(avail) = available_memory()
        && need > 0.8 * avail
    {
        return Err(format!(
            "key `spacing`: the scene would hold about {n:.3e} particles and need about {:.1} GiB, \
                 more than the {:.1} GiB of memory available; use a larger spacing",
            need / 2f64.powi(30),
            avail / 2f64.powi(30)
        ));
    }
    Ok(())
}

fn available_memory() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}

/// Check after building that the settings make sense for this particle count.
pub fn check_solver(s: &Scenario, solver: &Solver) -> Result<(), String> {
    let total = solver.particles.n_fluid + solver.particles.n_wall;
    if s.neighbors.method == crate::neighbors::Method::Knn && s.neighbors.count > total {
        return Err(format!(
            "key `neighbors.count`: N = {} is larger than the {} particles of the scene",
            s.neighbors.count, total
        ));
    }
    Ok(())
}

/// Check that an output file can be written, before any work is done.
pub fn check_writable(path: &Path, what: &str) -> Result<(), String> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !dir.is_dir() {
        return Err(format!(
            "{what} `{}`: the folder `{}` does not exist; create it or choose another path",
            path.display(),
            dir.display()
        ));
    }
    if path.is_dir() {
        return Err(format!(
            "{what} `{}` is a folder; give a file name",
            path.display()
        ));
    }
    let existed = path.exists();
    match std::fs::OpenOptions::new()
        .append(true)
        .create(true)
        .open(path)
    {
        Ok(_) => {
            if !existed {
                let _ = std::fs::remove_file(path);
            }
            Ok(())
        }
        Err(e) => Err(format!(
            "{what} `{}` cannot be written: {e}",
            path.display()
        )),
    }
}

/// A thread pool of the requested size (or rayon's default).
pub fn thread_pool(threads: Option<u16>) -> Result<rayon::ThreadPool, String> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(t) = threads {
        b = b.num_threads(t as usize);
    }
    b.build()
        .map_err(|e| format!("cannot start {threads:?} threads: {e}"))
}

/// The end condition from the flags or the scenario.
pub fn end_of(s: &Scenario, end: Option<f64>, steps: Option<u64>) -> Result<End, String> {
    match (end, steps) {
        (_, Some(0)) => Err("--steps must be at least 1".into()),
        (_, Some(k)) => Ok(End::Steps(k)),
        (Some(t), _) if !(t.is_finite() && t > 0.0) => {
            Err(format!("--end must be a time > 0 in seconds (got {t})"))
        }
        (Some(t), _) => Ok(End::Time(t)),
        (None, None) => Ok(End::Time(s.time.end)),
    }
}

/// Print the five phases: total seconds, ms per step and share.
pub fn print_phase_table(solver: &Solver) {
    let steps = solver.step.max(1) as f64;
    let total = solver.totals.total().max(1e-300);
    out!(
        "{:<14} {:>10} {:>12} {:>7}",
        "phase",
        "total s",
        "ms/step",
        "share"
    );
    for (ph, t) in solver.totals.iter() {
        out!(
            "{:<14} {:>10.3} {:>12.4} {:>6.1}%",
            ph.name(),
            t,
            1e3 * t / steps,
            100.0 * t / total
        );
    }
    out!(
        "{:<14} {:>10.3} {:>12.4} {:>6.1}%",
        "total",
        total,
        1e3 * total / steps,
        100.0
    );
}

/// `sphlab run`.
pub fn run(args: RunArgs) -> i32 {
    let scenario = match load_scenario(&args.solver) {
        Ok(s) => s,
        Err(e) => return bad_input(e),
    };
    if let Err(e) = check_memory(&scenario) {
        return bad_input(format!("{}: {e}", args.solver.scenario.display()));
    }
    let (end, pool, log_opts) = match args.control.prepare_with_log(&scenario, &args.log) {
        Ok(x) => x,
        Err(e) => return bad_input(e),
    };
    let threads = pool.current_num_threads();
    pool.install(|| {
        let mut solver = Solver::from_scenario(&scenario);
        if args.no_skip {
            solver.skips = crate::solver::Skips::NONE;
        }
        if let Err(e) = check_solver(&scenario, &solver) {
            return bad_input(format!("{}: {e}", args.solver.scenario.display()));
        }
        let st = solver.search.settings;
        eprintln!(
            "sphlab: {} — {} fluid + {} wall particles, method {} (N = {}, rcut = {:.5} m, cell factor {}), {} thread(s)",
            scenario.name,
            solver.particles.n_fluid,
            solver.particles.n_wall,
            st.method.name(),
            st.neighbors,
            st.rcut,
            st.cell_factor,
            threads
        );
        let ctl = Control {
            end,
            sample_interval: scenario.output.sample_interval,
            stop: signals::stop_flag(),
        };
        let method = st.method.name();
        let mut logger = match args.log.open(&format!("{}-{method}", scenario.name)) {
            Ok(Some(rec)) => {
                if let Err(e) = logging::send_blueprint(&rec, &logging::blueprint_single(method)) {
                    eprintln!("warning: {e}");
                }
                Some(RerunLogger::new(rec, method, log_opts))
            }
            Ok(None) => None,
            Err(e) => return bad_input(e),
        };
        let mut vtk = match &args.vtk {
            Some(dir) => {
                let opts = args.log.check().unwrap_or_default();
                match crate::vtk::VtkSeries::create(dir, &scenario.name, opts.every, opts.fps) {
                    Ok(v) => Some(v),
                    Err(e) => return bad_input(e),
                }
            }
            None => None,
        };
        let mut series = Series::for_solver(&solver);
        let mut bar = Progress::new(end, args.quiet);
        let start = Instant::now();
        let outcome = {
            let mut observers: Vec<&mut dyn driver::Observer> = vec![&mut bar];
            if let Some(l) = logger.as_mut() {
                observers.push(l);
            }
            if let Some(v) = vtk.as_mut() {
                observers.push(v);
            }
            driver::run(&mut solver, &ctl, &mut series, &mut observers)
        };
        let wall = start.elapsed().as_secs_f64();
        bar.finish();
        // Dropping the last handle of the stream writes the .rrd footer.
        drop(logger);
        if let Some(v) = &vtk {
            err!(
                "ParaView series: {} frame(s), open {}",
                v.frames(),
                v.index_path().display()
            );
        }
        // The summary before anything is printed: after SIGHUP the terminal may be gone.
        if let Some(path) = &args.control.summary {
            let json = summary::summary(&scenario, &mut solver, &series, &outcome, wall, threads);
            let text = serde_json::to_string_pretty(&json).expect("summary serialises");
            if let Err(e) = std::fs::write(path, text) {
                err!("error: cannot write the summary `{}`: {e}", path.display());
                return 1;
            }
            err!("summary written to {}", path.display());
        }
        out!(
            "{} steps, t = {:.4} s, {:.2} s wall, {:.1} steps/s, {} active / {} retired / {} escaped",
            solver.step,
            solver.time,
            wall,
            solver.step as f64 / wall.max(1e-12),
            solver.particles.n_active,
            solver.retired,
            solver.escaped
        );
        print_phase_table(&solver);
        out!(
            "logging and progress between steps: {:.3} s ({:.1}% of the step time)",
            outcome.observer_time,
            100.0 * outcome.observer_time / solver.totals.total().max(1e-12)
        );
        if let Some(b) = &outcome.blew_up {
            err!("error: {b}");
            return EXIT_BLEW_UP;
        }
        if let Some(e) = vtk.as_ref().and_then(|v| v.error()) {
            err!("error: the ParaView series is incomplete: {e}");
            return 1;
        }
        if outcome.interrupted {
            err!(
                "interrupted at step {} (t = {:.4} s) by {}; the recording and the summary are complete up to that step",
                solver.step,
                solver.time,
                signals::name()
            );
            return signals::exit_code();
        }
        0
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
