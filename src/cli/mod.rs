//! The `sphlab` command line.

/// `println!` that does not panic when stdout is gone (a terminal closed by SIGHUP): the
/// run's end must still write its summary and exit with its code.
macro_rules! out {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

/// `eprintln!` that does not panic when stderr is gone.
macro_rules! err {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($t)*);
    }};
}

pub mod bench;
pub mod compare;
pub mod gas;
pub mod logargs;
pub mod panel;
pub mod run;
pub mod setup;
pub mod summary;

pub use logargs::LogArgs;

use crate::exit::{self, Error, Outcome};
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

/// sphlab: SPH with constant cut-off radius vs constant number of neighbours.
#[derive(Parser, Debug)]
#[command(name = "sphlab", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Option<Command>,
    /// With no command (the panel): the memory the embedded viewer may hold (as
    /// `sphlab panel --memory-limit`).
    #[arg(long, value_name = "LIMIT", value_parser = panel::MemoryLimit::parse)]
    pub memory_limit: Option<panel::MemoryLimit>,
}

/// Subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run a scenario, log it to Rerun (a recording in recordings/ unless told otherwise)
    /// and report the five phase times.
    Run(RunArgs),
    /// Run two solvers from the same initial state in lockstep and log both side by side.
    Compare(CompareArgs),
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
    /// List every scenario parameter: key, meaning, unit, default, range, whether it may
    /// change live (the registry that validation, flags and the panel read).
    Params(ParamsArgs),
}

/// Arguments of `sphlab params`.
#[derive(Args, Debug)]
pub struct ParamsArgs {
    /// Print the README's Markdown table instead.
    #[arg(long)]
    pub markdown: bool,
}

/// Options shared by everything that builds a solver from a scenario file.
#[derive(Args, Debug, Clone)]
pub struct SolverArgs {
    /// Scenario file (e.g. scenarios/dam_break.toml).
    pub scenario: PathBuf,
    /// The registry's shorthand flags (`--method`, `--neighbors`, `--rcut`, …).
    #[command(flatten)]
    pub flags: ParamFlags,
    /// Override any scenario key, e.g. --set fluid.speed_of_sound=30 (repeatable; see
    /// `sphlab params`).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

impl SolverArgs {
    /// Options for a scenario file with no flags.
    pub fn file(scenario: PathBuf, set: Vec<String>) -> SolverArgs {
        SolverArgs {
            scenario,
            flags: ParamFlags::default(),
            set,
        }
    }

    /// The flags as scenario overrides, after the `--set` ones so that flags win.
    pub fn overrides(&self) -> Vec<String> {
        let mut o = self.set.clone();
        o.extend(self.flags.overrides.iter().cloned());
        o
    }
}

/// The shorthand flags of the parameters that declare one ([`crate::params::Param::flag`]),
/// as `KEY=VALUE` overrides.
#[derive(Debug, Clone, Default)]
pub struct ParamFlags {
    /// The overrides, in registry order.
    pub overrides: Vec<String>,
}

impl clap::FromArgMatches for ParamFlags {
    fn from_arg_matches(m: &clap::ArgMatches) -> Result<Self, clap::Error> {
        let mut f = ParamFlags::default();
        f.update_from_arg_matches(m)?;
        Ok(f)
    }

    fn update_from_arg_matches(&mut self, m: &clap::ArgMatches) -> Result<(), clap::Error> {
        use crate::params::{Range, Value};
        for p in crate::params::ALL {
            let Some(id) = p.flag else { continue };
            let v = match p.range {
                Range::Flag => m.get_flag(id).then_some(Value::Flag(true)),
                Range::Real { .. } => m.get_one::<f64>(id).map(|x| Value::Real(*x)),
                Range::Integer { .. } => m.get_one::<i64>(id).map(|x| Value::Integer(*x)),
                Range::Choice(_) => m.get_one::<String>(id).map(|x| Value::Choice(x.clone())),
            };
            if let Some(v) = v {
                self.overrides.push(format!("{}={}", p.key, v.to_toml()));
            }
        }
        Ok(())
    }
}

impl Args for ParamFlags {
    fn augment_args(mut cmd: clap::Command) -> clap::Command {
        use crate::params::Range;
        use clap::builder::{PossibleValue, PossibleValuesParser};
        for p in crate::params::ALL {
            let Some(id) = p.flag else { continue };
            let help = if p.unit.is_empty() {
                p.description.to_string()
            } else {
                format!("{} ({})", p.description, p.unit)
            };
            let arg = clap::Arg::new(id).long(id).help(help);
            let arg = match p.range {
                Range::Flag => arg.action(clap::ArgAction::SetTrue),
                Range::Real { .. } => arg
                    .value_name("X")
                    .allow_negative_numbers(true)
                    .value_parser(clap::value_parser!(f64)),
                Range::Integer { .. } => arg
                    .value_name("N")
                    .allow_negative_numbers(true)
                    .value_parser(clap::value_parser!(i64)),
                Range::Choice(cs) => {
                    arg.value_name("NAME")
                        .value_parser(PossibleValuesParser::new(
                            cs.iter().map(|c| PossibleValue::new(c.name).help(c.label)),
                        ))
                }
            };
            cmd = cmd.arg(arg);
        }
        cmd
    }

    fn augment_args_for_update(cmd: clap::Command) -> clap::Command {
        Self::augment_args(cmd)
    }
}

/// Arguments of `sphlab compare`.
#[derive(Args, Debug)]
pub struct CompareArgs {
    /// Scenario and the options both runs share.
    #[command(flatten)]
    pub solver: SolverArgs,
    /// Settings of run A as KEY=VALUE pairs separated by commas (default: method=rcut).
    /// Keys are scenario keys (`neighbors.cell_factor`) or their short names (method, n,
    /// rcut, cell_factor, exact, kernel, diffusion, slip, c, cfl, …: `sphlab params` lists
    /// them); `name=` sets the entity name.
    #[arg(long, value_name = "KEY=VALUE,...", default_value = "method=rcut")]
    pub a: String,
    /// Settings of run B, as for --a (default: method=knn).
    #[arg(long, value_name = "KEY=VALUE,...", default_value = "method=knn")]
    pub b: String,
    /// End, threads and summary file ({"a": …, "b": …, "kinetic_energy_max_rel_diff": …}).
    #[command(flatten)]
    pub control: ControlArgs,
    /// Where and how to log.
    #[command(flatten)]
    pub log: LogArgs,
}

/// Arguments of `sphlab run`.
#[derive(Args, Debug)]
pub struct RunArgs {
    /// Scenario file (e.g. scenarios/dam_break.toml); none with --resume.
    #[arg(required_unless_present = "resume")]
    pub scenario: Option<PathBuf>,
    /// The registry's shorthand flags (`--method`, `--neighbors`, `--rcut`, …).
    #[command(flatten)]
    pub flags: ParamFlags,
    /// Override any scenario key, e.g. --set fluid.speed_of_sound=30 (repeatable; see
    /// `sphlab params`).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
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
    /// Also write the fluid as a ParaView time series into this folder: DIR/<scenario>.pvd
    /// indexing one VTU file per frame (the --log-every / --log-fps cadence), and the walls in
    /// DIR/<scenario>_walls.vtu.
    #[arg(long, value_name = "DIR")]
    pub vtk: Option<PathBuf>,
    /// Write a checkpoint of the whole state every SECONDS of wall-clock time, and when the
    /// run ends or is stopped: `sphlab run --resume FILE` continues from it, bitwise as if
    /// uninterrupted. A kill loses at most the interval.
    #[arg(long, value_name = "SECONDS")]
    pub checkpoint_every: Option<f64>,
    /// The checkpoint file (default: recordings/<scenario>-<method>.ckpt).
    #[arg(long, value_name = "FILE.ckpt")]
    pub checkpoint: Option<PathBuf>,
    /// Continue the run saved in this checkpoint: its scenario, flags, recording, ParaView
    /// series and summary carry on. --threads, --quiet, --end/--steps (a later end),
    /// --summary, --checkpoint-every and --checkpoint may be given again.
    #[arg(long, value_name = "FILE.ckpt", conflicts_with_all = [
        "scenario", "set", "no_skip", "vtk", "spawn", "connect", "save", "headless",
        "log_every", "log_fps", "density_range",
    ])]
    pub resume: Option<PathBuf>,
}

impl RunArgs {
    /// A run of a scenario file with `--set` overrides and default flags.
    pub fn file(scenario: PathBuf, set: Vec<String>) -> RunArgs {
        RunArgs {
            scenario: Some(scenario),
            flags: ParamFlags::default(),
            set,
            control: ControlArgs::default(),
            quiet: false,
            no_skip: false,
            log: LogArgs::default(),
            vtk: None,
            checkpoint_every: None,
            checkpoint: None,
            resume: None,
        }
    }

    /// The scenario and its overrides (`None` with --resume).
    pub fn solver(&self) -> Option<SolverArgs> {
        self.scenario.as_ref().map(|s| SolverArgs {
            scenario: s.clone(),
            flags: self.flags.clone(),
            set: self.set.clone(),
        })
    }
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
    /// [`ControlArgs::prepare`] and the logging flags checked, as `run` and `compare` need
    /// them before any work.
    pub fn prepare_with_log(
        &self,
        s: &crate::scenario::Scenario,
        log: &LogArgs,
    ) -> Result<
        (
            crate::driver::End,
            rayon::ThreadPool,
            crate::logging::LogOptions,
        ),
        Error,
    > {
        let (end, pool) = self.prepare(s)?;
        Ok((end, pool, log.check().map_err(exit::bad_input)?))
    }

    /// Check the flags against the scenario before any work: the end condition, the
    /// summary path, the thread pool.
    pub fn prepare(
        &self,
        s: &crate::scenario::Scenario,
    ) -> Result<(crate::driver::End, rayon::ThreadPool), Error> {
        let end = setup::end_of(s, self.end, self.steps)?;
        if let Some(p) = &self.summary {
            setup::check_writable(p, "--summary")?;
        }
        Ok((end, setup::thread_pool(self.threads)?))
    }
}

/// Parse the command line and run; returns the exit code ([`crate::exit`]).
pub fn main() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() {
                exit::BAD_INPUT
            } else {
                exit::OK
            };
            let _ = e.print();
            return code;
        }
    };
    exit::exit_code(dispatch(cli))
}

/// Run one command.
fn dispatch(cli: Cli) -> Outcome {
    match cli.command {
        Some(Command::Run(args)) => run::run(args),
        Some(Command::Compare(args)) => compare::compare(args),
        Some(Command::Bench(cmd)) => bench::bench(cmd),
        Some(Command::Calibrate(args)) => bench::calibrate(args),
        Some(Command::Stress(args)) => bench::stress(args),
        Some(Command::Panel(args)) => panel::panel(args),
        Some(Command::Params(args)) => {
            if args.markdown {
                print!("{}", crate::params::markdown());
            } else {
                print!("{}", crate::params::text());
            }
            Ok(())
        }
        None => {
            let mut args = panel::PanelArgs::default();
            if let Some(m) = cli.memory_limit {
                args.memory_limit = m;
            }
            panel::panel(args)
        }
    }
}
