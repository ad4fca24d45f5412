//! The `sphlab` command line.

pub mod bench;
pub mod compare;
pub mod logargs;
pub mod panel;
pub mod run;
pub mod summary;

pub use logargs::LogArgs;

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

/// Exit code for bad input (files, flags, paths), as clap uses for usage errors.
pub const EXIT_BAD_INPUT: i32 = 2;
/// Exit code of a run that blew up.
pub const EXIT_BLEW_UP: i32 = 3;
/// Exit code of a run interrupted by Ctrl-C.
pub const EXIT_INTERRUPTED: i32 = 130;

/// sphlab: SPH with constant cut-off radius vs constant number of neighbours.
#[derive(Parser, Debug)]
#[command(name = "sphlab", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Option<Command>,
}

/// Subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run a scenario, log it to Rerun (a recording in recordings/ unless told otherwise)
    /// and report the five phase times.
    Run(RunArgs),
    /// Run two solvers from the same initial state in lockstep and log both side by side.
    Compare(compare::CompareArgs),
    /// Benchmarks that reproduce the paper's figures.
    #[command(subcommand)]
    Bench(bench::BenchCommand),
    /// Measure the N ↔ rcut relation and fit eq. (3).
    Calibrate(bench::CalibrateArgs),
    /// The stability map: scenario × method × kernel × CFL × speed of sound.
    Stress(bench::StressArgs),
    /// The interactive simulator: the Rerun viewer and a control panel in one window
    /// (also what a bare `sphlab` opens, on scenarios/dam_break.toml).
    Panel(panel::PanelArgs),
}

/// Neighbour method on the command line.
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum MethodArg {
    /// Constant cut-off radius.
    Rcut,
    /// Constant number of neighbours.
    Knn,
}

/// Kernel on the command line.
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum KernelArg {
    /// Cubic B-spline.
    Cubic,
    /// Wendland C2.
    Wendland,
}

/// Options shared by everything that builds a solver from a scenario file.
#[derive(Args, Debug, Clone)]
pub struct SolverArgs {
    /// Scenario file (e.g. scenarios/dam_break.toml).
    pub scenario: PathBuf,
    /// Neighbour search method.
    #[arg(long, value_enum)]
    pub method: Option<MethodArg>,
    /// N, the number of neighbours (knn), the particle itself included.
    #[arg(long, value_name = "N")]
    pub neighbors: Option<usize>,
    /// Constant cut-off radius in metres (rcut); default: matched to N by eq. (2).
    #[arg(long, value_name = "R", allow_negative_numbers = true)]
    pub rcut: Option<f32>,
    /// Cell edge as a multiple of rcut (rcut) or rN (knn); the paper uses 1.0 and 1.26.
    #[arg(long, value_name = "F", allow_negative_numbers = true)]
    pub cell_factor: Option<f32>,
    /// knn: widen the search so that lists equal the true N nearest.
    #[arg(long)]
    pub exact: bool,
    /// Smoothing kernel.
    #[arg(long, value_enum)]
    pub kernel: Option<KernelArg>,
    /// Override any scenario key, e.g. --set fluid.speed_of_sound=30 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

impl SolverArgs {
    /// The flags as scenario overrides, after the `--set` ones so that flags win.
    pub fn overrides(&self) -> Vec<String> {
        let mut o = self.set.clone();
        if let Some(m) = self.method {
            o.push(format!(
                "neighbors.method=\"{}\"",
                if m == MethodArg::Rcut { "rcut" } else { "knn" }
            ));
        }
        if let Some(n) = self.neighbors {
            o.push(format!("neighbors.count={n}"));
        }
        if let Some(r) = self.rcut {
            o.push(format!("neighbors.rcut={}", toml_float(r as f64)));
        }
        if let Some(f) = self.cell_factor {
            o.push(format!("neighbors.cell_factor={}", toml_float(f as f64)));
        }
        if self.exact {
            o.push("neighbors.exact=true".into());
        }
        if let Some(k) = self.kernel {
            o.push(format!(
                "sph.kernel=\"{}\"",
                if k == KernelArg::Cubic {
                    "cubic"
                } else {
                    "wendland"
                }
            ));
        }
        o
    }
}

/// A float as TOML accepts it (`1` would be an integer, `NaN` must be `nan`).
pub fn toml_float(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else if v.is_infinite() {
        if v > 0.0 { "inf".into() } else { "-inf".into() }
    } else if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{v:.1}")
    } else {
        format!("{v}")
    }
}

/// Arguments of `sphlab run`.
#[derive(Args, Debug)]
pub struct RunArgs {
    /// Scenario and solver options.
    #[command(flatten)]
    pub solver: SolverArgs,
    /// End, threads and summary file.
    #[command(flatten)]
    pub control: ControlArgs,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Do the work normally skipped because nothing uses it (retired particles stay
    /// active, walls re-sorted every step, statistics every step, …): only to measure what
    /// the skips save (see `sphlab bench skip`).
    #[arg(long)]
    pub no_skip: bool,
    /// Where and how to log.
    #[command(flatten)]
    pub log: LogArgs,
}

/// When a run ends, on how many threads, and where its summary goes (`run` and `compare`).
#[derive(Args, Debug, Clone, Default)]
pub struct ControlArgs {
    /// End time in seconds (default: the scenario's time.end).
    #[arg(
        long,
        value_name = "T",
        conflicts_with = "steps",
        allow_negative_numbers = true
    )]
    pub end: Option<f64>,
    /// Number of steps (of each run) instead of an end time.
    #[arg(long, value_name = "K")]
    pub steps: Option<u64>,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "T", value_parser = clap::value_parser!(u16).range(1..))]
    pub threads: Option<u16>,
    /// Write a JSON summary (schema in README.md).
    #[arg(long, value_name = "FILE.json")]
    pub summary: Option<PathBuf>,
}

impl ControlArgs {
    /// Check the flags against the scenario before any work: the end condition, the
    /// summary path, the thread pool.
    pub fn prepare(
        &self,
        s: &crate::scenario::Scenario,
    ) -> Result<(crate::driver::End, rayon::ThreadPool), String> {
        let end = run::end_of(s, self.end, self.steps)?;
        if let Some(p) = &self.summary {
            run::check_writable(p, "--summary")?;
        }
        Ok((end, run::thread_pool(self.threads)?))
    }
}

/// Parse the command line and run; returns the exit code.
pub fn main() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { EXIT_BAD_INPUT } else { 0 };
            let _ = e.print();
            return code;
        }
    };
    match cli.command {
        Some(Command::Run(args)) => run::run(args),
        Some(Command::Compare(args)) => compare::compare(args),
        Some(Command::Bench(cmd)) => bench::bench(cmd),
        Some(Command::Calibrate(args)) => bench::calibrate(args),
        Some(Command::Stress(args)) => bench::stress(args),
        Some(Command::Panel(args)) => panel::panel(args),
        None => panel::panel(panel::PanelArgs::default()),
    }
}

/// Print an input error and return the bad-input exit code.
pub fn bad_input(msg: impl std::fmt::Display) -> i32 {
    eprintln!("error: {msg}");
    EXIT_BAD_INPUT
}
