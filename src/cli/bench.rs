//! `sphlab bench timing|accuracy` and `sphlab calibrate`.

use super::SolverArgs;
use super::setup::{check_memory, load_scenario, thread_pool};
use crate::bench::{self, timing::TimingPlan};
use crate::driver::Observer;
use crate::exit::{Error, Outcome, bad_input};
use crate::logging::{self, LogOptions, RerunLogger};
use crate::scenario::calibration::{Calibration, Matching};
use crate::sph::PairLoops;
use clap::{Args, Subcommand, ValueEnum};
use std::path::PathBuf;

/// Benchmarks.
#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// Per-phase time of methods A, B, C (paper Figs. 5–7).
    Timing(TimingArgs),
    /// Dam break against Martin & Moyce (1952): run time against error.
    Accuracy(AccuracyArgs),
    /// The still tank's floor pressure over time, per spacing, method and density-diffusion
    /// form (hydrostatic accuracy).
    Still(StillArgs),
    /// What the skipped work saves: one scene with every skip on and with every skip off.
    Skip(SkipArgs),
    /// Throughput against problem size and threads: particle-steps per second, phase
    /// shares, memory per particle.
    Scaling(ScalingArgs),
    /// The zero-energy-mode study: pressure noise, spectra, cut-off field and cost per
    /// scene and variant (method, the candidate causes' switches, their cures).
    ZeroEnergy(ZeroEnergyArgs),
    /// SPHERIC test 2 (3-D dam break on a box, Kleefsman et al. 2005): water heights H1–H4
    /// and pressures P1–P8 against the experiment, per method and spacing.
    Spheric(SphericArgs),
    /// The gas scenes with exact answers (Sod's shock tube in 3-D, the Sedov–Taylor blast):
    /// L1 errors, shock radius and run time per method and resolution.
    Compressible(CompressibleArgs),
    /// The validation matrix: every combination the panel offers (method × scheme × walls,
    /// and each other option alone) on the still tank, the dam break, SPHERIC test 2 and the
    /// free blob, each figure against its goal; writes OUT/validate.md and
    /// OUT/validate/matrix.json.
    Validate(ValidateArgs),
}

/// Arguments of `sphlab bench validate`.
#[derive(Args, Debug)]
pub struct ValidateArgs {
    /// Rows to run, by name (default: every row; `--list` names them).
    #[arg(long, value_delimiter = ',')]
    pub rows: Vec<String>,
    /// Cases to run: still, dam_break, spheric, blob.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "still,dam_break,spheric,blob"
    )]
    pub cases: Vec<String>,
    /// Overrides for every run, after the row's (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// End of the dam break (s).
    #[arg(long, default_value_t = 1.0, value_parser = positive_seconds)]
    pub dam_end: f64,
    /// The default tests' coarse tier (still tank at 2 cm, dam break at a/8 to 0.5 s unless
    /// --dam-end says otherwise, SPHERIC at 0.0732 m, blob 100 steps), judged by the goals.
    #[arg(long)]
    pub coarse: bool,
    /// Print the rows and their overrides, and run nothing.
    #[arg(long)]
    pub list: bool,
    /// The folder of the shipped scenes.
    #[arg(long, default_value = "scenarios")]
    pub scenarios: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..))]
    pub threads: Option<u16>,
    /// Output folder: OUT/validate.md, OUT/validate/matrix.json, runs in OUT/validate/.runs.
    #[arg(long, default_value = "benches/results")]
    pub out: PathBuf,
    /// Run every run again: ignore the finished runs and the checkpoint of a cut one kept
    /// in OUT/validate/.runs (without it the command skips the first and resumes the second).
    #[arg(long)]
    pub fresh: bool,
    /// Wall-clock seconds between checkpoints of the run in progress.
    #[arg(long, value_name = "SECONDS", default_value_t = bench::store::CHECKPOINT_EVERY, value_parser = positive_seconds)]
    pub checkpoint_every: f64,
}

/// `sphlab bench validate`.
fn validate(a: ValidateArgs) -> Outcome {
    use crate::bench::validate::{self as v, Case, Plan, Tier, Tolerances};
    use crate::scenario::matrix;
    if a.list {
        for r in matrix::ROWS {
            println!("{:<30} {}", r.name, r.describe());
        }
        return Ok(());
    }
    let rows: Vec<&'static matrix::Row> = if a.rows.is_empty() {
        matrix::ROWS.iter().collect()
    } else {
        let mut rows = Vec::new();
        for name in &a.rows {
            rows.push(matrix::find(name.trim()).ok_or_else(|| {
                bad_input(format!(
                    "--rows: no row `{}`; the rows are {}",
                    name.trim(),
                    matrix::ROWS
                        .iter()
                        .map(|r| r.name)
                        .collect::<Vec<_>>()
                        .join(", ")
                ))
            })?);
        }
        rows
    };
    let mut cases = Vec::new();
    for c in &a.cases {
        cases.push(Case::parse(c).ok_or_else(|| {
            bad_input(format!(
                "--cases: unknown case `{}`; use still, dam_break, spheric, blob",
                c.trim()
            ))
        })?);
    }
    if cases.is_empty() {
        return Err(bad_input("--cases: name at least one case"));
    }
    let mut tier = if a.coarse {
        Tier::coarse()
    } else {
        Tier::full()
    };
    if !a.coarse || a.dam_end != 1.0 {
        tier.dam_end = a.dam_end;
    }
    // Every row's scenes load with its overrides and --set before anything runs.
    let probe = Plan {
        rows: rows.clone(),
        cases: cases.clone(),
        sets: a.set.clone(),
        tier: tier.clone(),
        scenarios: a.scenarios.clone(),
        store: None,
        stop: crate::signals::stop_flag(),
    };
    for r in &rows {
        for scene in [
            "hydrostatic.toml",
            "dam_break.toml",
            "spheric_dam_obstacle.toml",
        ] {
            let mut sets = r.assignments();
            sets.extend(a.set.iter().cloned());
            crate::scenario::load(&a.scenarios.join(scene), &sets)
                .map_err(|e| bad_input(format!("row {}: {e}", r.name)))?;
        }
        v::blob_scenario(r, &a.set).map_err(|e| bad_input(format!("row {}: {e}", r.name)))?;
    }
    let plan = Plan {
        store: Some(
            bench::store::RunStore::new(&a.out.join("validate"), a.fresh).every(a.checkpoint_every),
        ),
        ..probe
    };
    let pool = thread_pool(a.threads)?;
    let threads = pool.current_num_threads();
    let runs = pool.install(|| v::run(&plan));
    let command = std::iter::once("sphlab".to_string())
        .chain(std::env::args().skip(1))
        .collect::<Vec<_>>()
        .join(" ");
    let m = v::matrix(&runs, &Tolerances::goals(), &tier, command);
    let md = v::write(&m, threads, &tier, &a.out).map_err(Error::Failed)?;
    println!("{md}");
    eprintln!(
        "written to {} and {}",
        a.out.join("validate.md").display(),
        a.out.join("validate").join("matrix.json").display()
    );
    println!("{}", v::summary(&m.rows));
    match crate::signals::received() {
        Some((name, code)) => {
            eprintln!("stopped by {name}: the report covers the runs up to that point");
            Err(Error::Interrupted(code))
        }
        None => Ok(()),
    }
}

/// Arguments of `sphlab bench compressible`.
#[derive(Args, Debug)]
pub struct CompressibleArgs {
    /// Methods.
    #[arg(long, value_delimiter = ',', default_value = "rcut,knn,knn_smooth")]
    pub methods: Vec<String>,
    /// The scenes: sod, sedov, energy (the inviscid wave box of the energy tests, 1,000
    /// steps per method, step share and energy update).
    #[arg(long, value_delimiter = ',', default_value = "sod,sedov")]
    pub scenes: Vec<String>,
    /// Energy: the fixed steps as shares of the Courant-0.3 step.
    #[arg(long, value_delimiter = ',', default_value = "1,0.5,0.125")]
    pub energy_steps: Vec<f32>,
    /// Sod: dense-side particles per unit length (144: 93 312 particles).
    #[arg(long, value_delimiter = ',', default_value = "48,72,96,144")]
    pub sod: Vec<usize>,
    /// Sedov: particles per unit length (32: 32 768 particles).
    #[arg(long, value_delimiter = ',', default_value = "24,32,48")]
    pub sedov: Vec<usize>,
    /// N, the neighbour number (rcut: the N-equivalent radius of eq. 2 at the mean
    /// particle volume). The cubic lattice stretched 2× along the tube needs N ≳ 100 with
    /// the cubic spline: at 58 every method's star pressure is 29% high.
    #[arg(long, default_value_t = 120)]
    pub count: usize,
    /// The kernel (cubic or wendland).
    #[arg(long, default_value = "cubic")]
    pub kernel: String,
    /// Sedov's end time (s; the blast reaches R ≈ 0.35 at 0.06 s).
    #[arg(long, default_value_t = 0.06)]
    pub sedov_end: f64,
    /// Sedov: the shock-radius error is taken from this time on (s).
    #[arg(long, default_value_t = 0.01)]
    pub sedov_settle: f64,
    /// Gas constants (keys of the `gas` table: gas.gamma, gas.alpha, gas.beta, gas.alpha_u,
    /// gas.courant).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Worker threads (default: all cores).
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..))]
    pub threads: Option<u16>,
    /// Output folder.
    #[arg(long, default_value = "out/bench-compressible")]
    pub out: PathBuf,
    /// Write OUT/sod-<res>.rrd and OUT/sedov-<res>.rrd at each scene's lowest resolution:
    /// a slab of particles per method, side by side, coloured by density.
    #[arg(long)]
    pub record: bool,
    /// Rewrite the "where constant N wins" tables of OUT/compressible.md from
    /// OUT/compressible.csv, without running.
    #[arg(long)]
    pub replot: bool,
}

/// `sphlab bench compressible`.
fn compressible(a: CompressibleArgs) -> Outcome {
    if a.replot {
        return match bench::compressible::replot(&a.out) {
            Ok(md) => {
                println!("{md}");
                Ok(())
            }
            Err(e) => Err(bad_input(e)),
        };
    }
    let mut methods = Vec::new();
    for m in &a.methods {
        methods.push(crate::neighbors::Method::parse(m).ok_or_else(|| {
            bad_input(format!(
                "--methods: unknown method `{}`; use rcut, knn, knn_smooth",
                m.trim()
            ))
        })?);
    }
    if methods.is_empty() {
        return Err(bad_input("--methods: name at least one method"));
    }
    if a.sod.iter().any(|&r| r < 16 || r % 2 != 0) || a.sedov.iter().any(|&r| r < 8) {
        return Err(bad_input(
            "--sod takes even resolutions of at least 16, --sedov resolutions of at least 8",
        ));
    }
    if !(2..=400).contains(&a.count) {
        return Err(bad_input("--count: give N between 2 and 400"));
    }
    let kernel = match a.kernel.trim() {
        "cubic" => crate::sph::KernelKind::Cubic,
        "wendland" => crate::sph::KernelKind::Wendland,
        k => {
            return Err(bad_input(format!(
                "--kernel: unknown kernel `{k}`; use cubic or wendland"
            )));
        }
    };
    let mut params = crate::gas::GasParams {
        kernel,
        ..Default::default()
    };
    for kv in &a.set {
        let (k, v) = kv.split_once('=').ok_or_else(|| {
            bad_input(format!("--set `{kv}`: write KEY=VALUE, e.g. gas.alpha=0.5"))
        })?;
        params
            .set(k.trim(), v)
            .map_err(|e| bad_input(format!("--set: {e}")))?;
    }
    if !(a.sedov_end.is_finite() && a.sedov_end > 0.0 && a.sedov_settle >= 0.0) {
        return Err(bad_input(
            "--sedov-end must be > 0 s and --sedov-settle ≥ 0 s",
        ));
    }
    if a.energy_steps
        .iter()
        .any(|&f| !(f.is_finite() && f > 0.0 && f <= 1.0))
    {
        return Err(bad_input(
            "--energy-steps: give shares of the Courant step in (0, 1], e.g. 1,0.5,0.125",
        ));
    }
    for sc in &a.scenes {
        if !["sod", "sedov", "energy"].contains(&sc.trim()) {
            return Err(bad_input(format!(
                "--scenes: unknown scene `{sc}`; use sod, sedov, energy"
            )));
        }
    }
    let has = |name: &str| a.scenes.iter().any(|s| s.trim() == name);
    let plan = bench::compressible::Plan {
        methods,
        sod: if has("sod") {
            a.sod.clone()
        } else {
            Vec::new()
        },
        sedov: if has("sedov") {
            a.sedov.clone()
        } else {
            Vec::new()
        },
        count: a.count,
        params,
        sedov_end: a.sedov_end,
        sedov_settle: a.sedov_settle,
        record: a.record,
        energy: if has("energy") {
            a.energy_steps.clone()
        } else {
            Vec::new()
        },
    };
    let pool = thread_pool(a.threads)?;
    let threads = pool.current_num_threads();
    written(
        pool.install(|| bench::compressible::run(&plan, threads, &a.out)),
        &a.out,
    )
}

/// Arguments of `sphlab bench spheric`.
#[derive(Args, Debug)]
pub struct SphericArgs {
    /// The benchmark's scenario.
    #[arg(long, default_value = bench::spheric::SCENARIO)]
    pub scenario: PathBuf,
    /// Particle spacings (m); the default pair runs in minutes and in about an hour on
    /// 2 cores (0.0366 m = twice the benchmark's reference 0.0183 m).
    #[arg(long, value_delimiter = ',', default_value = "0.0366,0.0229")]
    pub spacings: Vec<f32>,
    /// Methods.
    #[arg(long, value_delimiter = ',', default_value = "rcut,knn")]
    pub methods: Vec<String>,
    /// Simulated time (s; default the scenario's 6 s).
    #[arg(long)]
    pub end: Option<f64>,
    /// Overrides for every run.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// The measured series (default: the one sphlab ships, benches/data/spheric_test2).
    #[arg(long, value_name = "FILE")]
    pub data: Option<PathBuf>,
    /// Remake the tables and plots from the runs saved in --out, without running.
    #[arg(long)]
    pub replot: bool,
    /// Worker threads (default: all cores).
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..))]
    pub threads: Option<u16>,
    /// Output folder.
    #[arg(long, default_value = "out/bench-spheric")]
    pub out: PathBuf,
    /// Run every run again: ignore the finished runs and the checkpoint of a cut one kept
    /// in OUT/.runs (without it the command skips the first and resumes the second).
    #[arg(long)]
    pub fresh: bool,
    /// Wall-clock seconds between checkpoints of the run in progress (a kill loses at most
    /// this much of it).
    #[arg(long, value_name = "SECONDS", default_value_t = bench::store::CHECKPOINT_EVERY, value_parser = positive_seconds)]
    pub checkpoint_every: f64,
}

/// A number of seconds > 0.
fn positive_seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        _ => Err(format!("`{s}` is not a number of seconds > 0")),
    }
}

/// `sphlab bench spheric`.
fn spheric(a: SphericArgs) -> Outcome {
    use crate::bench::spheric;
    let exp = match &a.data {
        Some(path) => {
            spheric::Experiment::read(path).map_err(|e| bad_input(format!("--data: {e}")))?
        }
        None => spheric::Experiment::shipped(),
    };
    if a.replot {
        return written(spheric::replot(&exp, &a.out), &a.out);
    }
    let mut methods = Vec::new();
    for m in &a.methods {
        match crate::neighbors::Method::parse(m) {
            Some(m) => methods.push(m),
            None => {
                return Err(bad_input(format!(
                    "--methods: `{m}` is not a method (rcut, knn)"
                )));
            }
        }
    }
    if a.spacings.is_empty() || a.spacings.iter().any(|&d| !(d.is_finite() && d > 0.0)) {
        return Err(bad_input(
            "--spacings: give spacings in metres, each > 0, e.g. 0.0366,0.0229",
        ));
    }
    if a.end.is_some_and(|e| !(e.is_finite() && e > 0.0)) {
        return Err(bad_input("--end must be > 0 s"));
    }
    for &dx in &a.spacings {
        let mut sets = a.set.clone();
        sets.push(format!("spacing={dx}"));
        match crate::scenario::load(&a.scenario, &sets) {
            Ok(s) => {
                if let Err(e) = check_memory(&s) {
                    return Err(bad_input(format!("--spacings {dx}: {e}")));
                }
            }
            Err(e) => return Err(bad_input(e)),
        }
    }
    let plan = spheric::Plan {
        scenario: a.scenario.clone(),
        spacings: a.spacings.clone(),
        methods,
        end: a.end,
        sets: a.set.clone(),
        store: Some(bench::store::RunStore::new(&a.out, a.fresh).every(a.checkpoint_every)),
    };
    let pool = thread_pool(a.threads)?;
    let threads = pool.current_num_threads();
    written(
        pool.install(|| spheric::run(&plan, &exp, &a.out, threads)),
        &a.out,
    )?;
    // A stop signal ends the plan after saving the run it stopped and the report so far.
    match crate::signals::received() {
        Some((name, code)) => {
            eprintln!("stopped by {name}: the report covers the runs up to that point");
            Err(Error::Interrupted(code))
        }
        None => Ok(()),
    }
}

/// Arguments of `sphlab bench zero-energy`.
#[derive(Args, Debug)]
pub struct ZeroEnergyArgs {
    /// Scenario files.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "scenarios/side_gap.toml,scenarios/dam_break.toml,scenarios/sloshing.toml"
    )]
    pub scenes: Vec<PathBuf>,
    /// A variant, LABEL:KEY=VALUE,… with registry keys or their short names (repeatable;
    /// default: rcut, knn, knn at 1.26, and knn with each switch: smooth_cutoff, grad_h,
    /// walls_count=false, kernel=wendland, diffusion=none; rcut with diffusion=none).
    #[arg(long = "variant", value_name = "LABEL:KEY=VALUE,...")]
    pub variants: Vec<String>,
    /// Overrides for every run.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Multiply each scene's spacing by this (2 = a quick, coarse look).
    #[arg(long, default_value_t = 1.0)]
    pub coarsen: f32,
    /// Simulated time of each run (s; default: each scene's own end).
    #[arg(long)]
    pub end: Option<f64>,
    /// Particles followed for the spectra.
    #[arg(long, default_value_t = 32)]
    pub tracked: usize,
    /// Also write a recording per run (the study's viewer layout) into the output folder.
    #[arg(long)]
    pub record: bool,
    /// Worker threads (default: all cores).
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..))]
    pub threads: Option<u16>,
    /// Output folder.
    #[arg(long, default_value = "out/bench-zero-energy")]
    pub out: PathBuf,
    /// Run every run again: ignore the finished runs and the checkpoint of a cut one kept
    /// in OUT/.runs (without it the command skips the first and resumes the second).
    #[arg(long)]
    pub fresh: bool,
    /// Wall-clock seconds between checkpoints of the run in progress (a kill loses at most
    /// this much of it).
    #[arg(long, value_name = "SECONDS", default_value_t = bench::store::CHECKPOINT_EVERY, value_parser = positive_seconds)]
    pub checkpoint_every: f64,
}

/// `sphlab bench zero-energy`.
fn zero_energy(a: ZeroEnergyArgs) -> Outcome {
    use crate::bench::zero_energy::{Case, StudyPlan, default_variants};
    let variants = if a.variants.is_empty() {
        default_variants()
    } else {
        match a.variants.iter().map(|v| Case::parse(v)).collect() {
            Ok(v) => v,
            Err(e) => return Err(bad_input(format!("--variant: {e}"))),
        }
    };
    if !(a.coarsen.is_finite() && a.coarsen > 0.0) {
        return Err(bad_input("--coarsen must be a number > 0"));
    }
    if a.end.is_some_and(|e| !(e.is_finite() && e > 0.0)) {
        return Err(bad_input("--end must be > 0 s"));
    }
    if a.tracked == 0 {
        return Err(bad_input("--tracked must be at least 1"));
    }
    for s in &a.scenes {
        if let Err(e) = crate::scenario::load(s, &a.set) {
            return Err(bad_input(e));
        }
    }
    let plan = StudyPlan {
        scenes: a.scenes.clone(),
        sets: a.set.clone(),
        coarsen: a.coarsen,
        variants,
        end: a.end,
        tracked: a.tracked,
        record: a.record,
        // A recorded run is not resumed: its recording would need continuing too.
        store: (!a.record)
            .then(|| bench::store::RunStore::new(&a.out, a.fresh).every(a.checkpoint_every)),
    };
    let pool = thread_pool(a.threads)?;
    let threads = pool.current_num_threads();
    written(
        pool.install(|| crate::bench::zero_energy::run(&plan, threads, &a.out)),
        &a.out,
    )
}

/// Arguments of `sphlab bench scaling`.
#[derive(Args, Debug)]
pub struct ScalingArgs {
    /// Scenario and shared options.
    #[command(flatten)]
    pub solver: SolverArgs,
    /// Fluid particle counts to reach by scaling the spacing.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "10000,30000,100000,300000,1000000"
    )]
    pub fluid: Vec<usize>,
    /// Variants to time (A = rcut, B = knn L = rN, C = knn L = 1.26 rN, S = knn_smooth L = rN).
    #[arg(long, value_delimiter = ',', default_value = "A,B")]
    pub variants: Vec<String>,
    /// Thread counts.
    #[arg(long = "thread-counts", value_delimiter = ',', default_value = "1,2")]
    pub thread_counts: Vec<usize>,
    /// N (rcut matched by eq. 2).
    #[arg(long, default_value_t = 35)]
    pub n: usize,
    /// Untimed steps.
    #[arg(long, default_value_t = 5)]
    pub warmup: u64,
    /// Timed steps (at least).
    #[arg(long, default_value_t = 20)]
    pub steps: u64,
    /// Time each point for at least this long (s), taking more steps for small problems.
    #[arg(long, default_value_t = 3.0)]
    pub min_time: f64,
    /// Timed rounds per point: the thread counts take turns and each keeps its fastest
    /// round, so that a burst of load elsewhere on the machine does not skew the speed-up.
    #[arg(long, default_value_t = 1)]
    pub rounds: usize,
    /// Time a developed flow: first run each configuration untimed to this simulated time
    /// (s; e.g. 0.2 on the dam break, where the front hits the far wall and lists rebuild
    /// often). The states are kept in OUT/.runs for the next invocation.
    #[arg(long, value_name = "T", value_parser = positive_seconds)]
    pub from: Option<f64>,
    /// Run the developed states again instead of reading them from OUT/.runs.
    #[arg(long)]
    pub fresh: bool,
    /// Implementations of the pair loops to time, e.g. `scalar,avx512`: `scalar` (the
    /// reference), `sse2`, `avx2` or `avx512` (tiles of 16 partners). Each is timed with every
    /// thread count, taking turns in the rounds. Default: the CPU's fastest.
    #[arg(long = "pair-loops", value_delimiter = ',', value_parser = pair_loops)]
    pub pair_loops: Vec<PairLoops>,
    /// Output folder.
    #[arg(long, default_value = "out/bench-scaling")]
    pub out: PathBuf,
}

/// Arguments of `sphlab bench skip`.
#[derive(Args, Debug)]
pub struct SkipArgs {
    /// Scenario (e.g. scenarios/side_gap.toml) and shared options.
    #[command(flatten)]
    pub solver: SolverArgs,
    /// Simulated time of each run (s).
    #[arg(long, default_value_t = 0.6)]
    pub end: f64,
    /// Steps averaged into one point of the cost series.
    #[arg(long, default_value_t = 100)]
    pub bin: u64,
    /// Do not log: time the solver alone (by default each run is recorded to
    /// OUT/skips-on.rrd and OUT/skips-off.rrd, so that the logging skips count).
    #[arg(long)]
    pub headless: bool,
    /// Worker threads (default: all cores).
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..))]
    pub threads: Option<u16>,
    /// Output folder.
    #[arg(long, default_value = "out/bench-skip")]
    pub out: PathBuf,
}

/// How N and rcut are matched.
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum MatchArg {
    /// Eq. (2).
    Theory,
    /// The stored calibration of the scenario (`sphlab calibrate`).
    Empirical,
}

/// Arguments of `sphlab bench timing`.
#[derive(Args, Debug)]
pub struct TimingArgs {
    /// Scenario and shared options.
    #[command(flatten)]
    pub solver: SolverArgs,
    /// N values of the per-phase comparison (Fig. 6).
    #[arg(long, value_delimiter = ',', default_value = "35,55")]
    pub detail: Vec<usize>,
    /// N values of the ratio sweep (Fig. 7).
    #[arg(long, value_delimiter = ',', default_value = "20,30,40,50,60,70,80")]
    pub sweep: Vec<usize>,
    /// Timed steps per repeat.
    #[arg(long, default_value_t = 100)]
    pub steps: u64,
    /// Untimed steps first.
    #[arg(long, default_value_t = 20)]
    pub warmup: u64,
    /// Repeats (median and spread are reported).
    #[arg(long, default_value_t = 3)]
    pub repeats: usize,
    /// Also time the neighbour search over a whole run (Fig. 5).
    #[arg(long)]
    pub whole_run: bool,
    /// Search as the paper does: every cell of the 27 scanned, every knn row selected from
    /// its whole block (sphlab skips the cells out of reach; the lists are the same).
    #[arg(long)]
    pub paper_search: bool,
    /// Match N and rcut by eq. (2) or by the stored calibration.
    #[arg(long = "match", value_enum, default_value = "theory")]
    pub matching: MatchArg,
    /// Worker threads (default: all cores).
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..))]
    pub threads: Option<u16>,
    /// Output folder.
    #[arg(long, default_value = "out/bench-timing")]
    pub out: PathBuf,
}

/// Arguments of `sphlab bench accuracy`.
#[derive(Args, Debug)]
pub struct AccuracyArgs {
    /// Scenario (default the dam break) and shared options.
    #[command(flatten)]
    pub solver: SolverArgs,
    /// Particles across the column width a (the finest is the self-convergence reference).
    #[arg(long, value_delimiter = ',', default_value = "8,12,16,24,32")]
    pub resolutions: Vec<usize>,
    /// Variants to run (A = rcut, B = knn L = rN, C = knn L = 1.26 rN, S = knn_smooth L = rN).
    #[arg(long, value_delimiter = ',', default_value = "A,B,C")]
    pub variants: Vec<String>,
    /// Worker threads (default: all cores).
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..))]
    pub threads: Option<u16>,
    /// Output folder.
    #[arg(long, default_value = "out/bench-accuracy")]
    pub out: PathBuf,
    /// Run every run again: ignore the finished runs and the checkpoint of a cut one kept
    /// in OUT/.runs (without it the command skips the first and resumes the second).
    #[arg(long)]
    pub fresh: bool,
    /// Wall-clock seconds between checkpoints of the run in progress (a kill loses at most
    /// this much of it).
    #[arg(long, value_name = "SECONDS", default_value_t = bench::store::CHECKPOINT_EVERY, value_parser = positive_seconds)]
    pub checkpoint_every: f64,
    /// Only redraw OUT/pareto.png from OUT/accuracy.csv of an earlier run.
    #[arg(long)]
    pub replot: bool,
}

/// Arguments of `sphlab bench still`.
#[derive(Args, Debug)]
pub struct StillArgs {
    /// Scenario (a still tank with a `floor_pressure` probe) and shared options.
    #[command(flatten)]
    pub solver: SolverArgs,
    /// Particle spacings (m).
    #[arg(long, value_delimiter = ',', default_value = "0.005,0.0025")]
    pub spacings: Vec<f32>,
    /// Neighbour methods.
    #[arg(long, value_delimiter = ',', default_value = "rcut,knn")]
    pub methods: Vec<String>,
    /// Density-diffusion forms.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "none,molteni,antuono,fourtakas"
    )]
    pub forms: Vec<String>,
    /// Simulated time of each run (s).
    #[arg(long = "duration", default_value_t = 3.0)]
    pub duration: f64,
    /// End of the start-up transient (s): deviations are reported before and after it.
    #[arg(long, default_value_t = 1.0)]
    pub settle: f64,
    /// Worker threads (default: all cores).
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..))]
    pub threads: Option<u16>,
    /// Output folder.
    #[arg(long, default_value = "out/bench-still")]
    pub out: PathBuf,
    /// Run every run again: ignore the finished runs and the checkpoint of a cut one kept
    /// in OUT/.runs (without it the command skips the first and resumes the second).
    #[arg(long)]
    pub fresh: bool,
    /// Wall-clock seconds between checkpoints of the run in progress (a kill loses at most
    /// this much of it).
    #[arg(long, value_name = "SECONDS", default_value_t = bench::store::CHECKPOINT_EVERY, value_parser = positive_seconds)]
    pub checkpoint_every: f64,
}

/// `sphlab bench still`.
fn still(a: StillArgs) -> Outcome {
    let s = load_scenario(&a.solver)?;
    if a.spacings.is_empty() || a.spacings.iter().any(|d| !(d.is_finite() && *d > 0.0)) {
        return Err(bad_input(
            "--spacings: give spacings > 0 in metres, e.g. 0.005,0.0025",
        ));
    }
    if !(a.duration.is_finite() && a.duration > 0.0 && a.settle.is_finite() && a.settle >= 0.0) {
        return Err(bad_input("--duration must be > 0 s and --settle ≥ 0 s"));
    }
    let mut methods = Vec::new();
    for m in &a.methods {
        match crate::neighbors::Method::parse(m) {
            Some(method) => methods.push(method),
            None => {
                return Err(bad_input(format!(
                    "--methods: unknown method `{}`; use rcut, knn, knn_smooth",
                    m.trim()
                )));
            }
        }
    }
    let mut forms = Vec::new();
    for f in &a.forms {
        match crate::sph::DensityDiffusion::from_name(f.trim()) {
            Some(d) => forms.push(d),
            None => {
                return Err(bad_input(format!(
                    "--forms: unknown density diffusion `{f}`; use none, molteni, antuono, fourtakas"
                )));
            }
        }
    }
    if methods.is_empty() || forms.is_empty() {
        return Err(bad_input(
            "--methods and --forms: name at least one of each",
        ));
    }
    let plan = bench::still::StillPlan {
        spacings: a.spacings.clone(),
        methods,
        forms,
        end: a.duration,
        settle: a.settle,
        store: Some(bench::store::RunStore::new(&a.out, a.fresh).every(a.checkpoint_every)),
    };
    let pool = thread_pool(a.threads)?;
    let threads = pool.current_num_threads();
    written(
        pool.install(|| bench::still::run(&s, &plan, threads, &a.out)),
        &a.out,
    )
}

/// Arguments of `sphlab calibrate`.
#[derive(Args, Debug)]
pub struct CalibrateArgs {
    /// Scenario and shared options.
    #[command(flatten)]
    pub solver: SolverArgs,
    /// N values of the constant-N series.
    #[arg(long, value_delimiter = ',', default_value = "20,30,40,50,60,70,80")]
    pub n_values: Vec<usize>,
    /// Cut-off radii of the constant-rcut series, in spacings.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "1.6,1.8,2.0,2.2,2.4,2.6,2.8,3.0"
    )]
    pub rcut_spacings: Vec<f64>,
    /// Simulated time of each run (s); the second half is averaged.
    #[arg(long, default_value_t = 0.2)]
    pub time: f64,
    /// Worker threads (default: all cores).
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..))]
    pub threads: Option<u16>,
    /// Output folder for the CSV and the plot.
    #[arg(long, default_value = "out/calibration")]
    pub out: PathBuf,
}

/// A study's report: its Markdown on stdout, where its files went on stderr.
fn written(report: Result<String, String>, out: &std::path::Path) -> Outcome {
    let md = report.map_err(Error::Failed)?;
    println!("{md}");
    eprintln!("written to {}", out.display());
    Ok(())
}

/// `sphlab bench …`.
pub fn bench(cmd: BenchCommand) -> Outcome {
    match cmd {
        BenchCommand::Timing(a) => {
            let s = load_scenario(&a.solver)?;
            let matching = match a.matching {
                MatchArg::Theory => Matching::Theory,
                MatchArg::Empirical => {
                    match Calibration::load(&Calibration::path_for(&a.solver.scenario)) {
                        Ok(c) => Matching::Empirical(c),
                        Err(e) => return Err(bad_input(e)),
                    }
                }
            };
            if a.steps == 0 || a.repeats == 0 || a.detail.iter().chain(&a.sweep).any(|&n| n < 2) {
                return Err(bad_input(
                    "--steps and --repeats must be ≥ 1 and every N ≥ 2",
                ));
            }
            let pool = thread_pool(a.threads)?;
            let plan = TimingPlan {
                detail: a.detail.clone(),
                sweep: a.sweep.clone(),
                warmup: a.warmup,
                steps: a.steps,
                repeats: a.repeats,
                whole_run: a.whole_run,
                paper_search: a.paper_search,
            };
            let threads = pool.current_num_threads();
            written(
                pool.install(|| bench::timing::run(&s, &matching, &plan, threads, &a.out)),
                &a.out,
            )
        }
        BenchCommand::Skip(a) => skip(a),
        BenchCommand::Still(a) => still(a),
        BenchCommand::ZeroEnergy(a) => zero_energy(a),
        BenchCommand::Spheric(a) => spheric(a),
        BenchCommand::Compressible(a) => compressible(a),
        BenchCommand::Validate(a) => validate(a),
        BenchCommand::Scaling(a) => scaling(a),
        BenchCommand::Accuracy(a) if a.replot => match bench::accuracy::replot(&a.out) {
            Ok(()) => {
                eprintln!("redrawn {}", a.out.join("pareto.png").display());
                Ok(())
            }
            Err(e) => Err(bad_input(e)),
        },
        BenchCommand::Accuracy(a) => {
            let s = load_scenario(&a.solver)?;
            if a.resolutions.is_empty() || a.resolutions.iter().any(|&r| r < 4) {
                return Err(bad_input(
                    "--resolutions: give particles across the column, each ≥ 4, e.g. 10,15,20,30",
                ));
            }
            let pool = thread_pool(a.threads)?;
            let threads = pool.current_num_threads();
            let variants = variants(&a.variants).map_err(bad_input)?;
            written(
                pool.install(|| {
                    let store =
                        bench::store::RunStore::new(&a.out, a.fresh).every(a.checkpoint_every);
                    bench::accuracy::run(
                        &s,
                        &a.resolutions,
                        &variants,
                        threads,
                        &a.out,
                        Some(&store),
                    )
                }),
                &a.out,
            )
        }
    }
}

/// `sphlab calibrate`.
pub fn calibrate(a: CalibrateArgs) -> Outcome {
    let s = load_scenario(&a.solver)?;
    if !(a.time.is_finite() && a.time > 0.0)
        || a.n_values.iter().any(|&n| n < 2)
        || a.rcut_spacings.iter().any(|&r| r.is_nan() || r <= 0.5)
    {
        return Err(bad_input(
            "--time must be > 0, every N ≥ 2 and every rcut > 0.5 spacings",
        ));
    }
    let pool = thread_pool(a.threads)?;
    let store = Calibration::path_for(&a.solver.scenario);
    match pool.install(|| {
        bench::calibrate::calibrate(&s, &a.n_values, &a.rcut_spacings, a.time, &a.out, &store)
    }) {
        Ok(c) => {
            let k = c.coefficients_si;
            let p = c.coefficients_per_spacing;
            println!(
                "N = {:.4e}·rcut³ {:+.4e}·rcut² {:+.4e}·rcut {:+.3}   (rcut in m, dx = {} m)",
                k[3], k[2], k[1], k[0], c.spacing
            );
            println!(
                "N = {:.4}·ρ³ {:+.4}·ρ² {:+.4}·ρ {:+.3}   (ρ = rcut/dx)",
                p[3], p[2], p[1], p[0]
            );
            println!(
                "stored in {} (used by --match empirical); table and plot in {}",
                store.display(),
                a.out.display()
            );
            Ok(())
        }
        Err(e) => Err(Error::Failed(e.to_string())),
    }
}

/// Arguments of `sphlab stress`.
#[derive(Args, Debug)]
pub struct StressArgs {
    /// Scenario files (default: the three shipped scenes).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "scenarios/dam_break.toml,scenarios/hydrostatic.toml,scenarios/side_gap.toml"
    )]
    pub scenarios: Vec<PathBuf>,
    /// CFL numbers to sweep.
    #[arg(long, value_delimiter = ',', default_value = "0.2,0.4,0.6,0.8,1.0,1.2")]
    pub cfl: Vec<f32>,
    /// Simulated time of each run (default: 1 s for the dam break and the side gap, time for
    /// the surge to hit the far wall and slosh back; 3 s for the still tank).
    #[arg(long)]
    pub end: Option<f64>,
    /// Only method A and B, the cubic kernel and the paper's speed of sound (a quick map).
    #[arg(long)]
    pub quick: bool,
    /// Speeds of sound: `paper` (15 m/s) and `10sqrtgh` (10·√(g·H), H the fluid height).
    #[arg(long, value_delimiter = ',', default_value = "paper,10sqrtgh")]
    pub sounds: Vec<String>,
    /// Override scenario keys of every scene (e.g. --set spacing=0.007).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Worker threads (default: all cores).
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..))]
    pub threads: Option<u16>,
    /// Output folder.
    #[arg(long, default_value = "out/stress")]
    pub out: PathBuf,
}

/// `sphlab stress`.
pub fn stress(a: StressArgs) -> Outcome {
    let mut scenes = Vec::new();
    for p in &a.scenarios {
        let s = crate::scenario::load(p, &a.set).map_err(bad_input)?;
        let end = a.end.unwrap_or(if s.name.contains("hydrostatic") {
            3.0
        } else {
            1.0
        });
        scenes.push((s, end));
    }
    if a.cfl.is_empty()
        || a.cfl
            .iter()
            .any(|c| !(c.is_finite() && *c > 0.0 && *c <= 2.0))
    {
        return Err(bad_input(
            "--cfl: give CFL numbers in (0, 2], e.g. 0.2,0.4,0.8",
        ));
    }
    if a.end.is_some_and(|e| !(e.is_finite() && e > 0.0)) {
        return Err(bad_input("--end must be a time > 0 in seconds"));
    }
    let mut plan = bench::stress::StressPlan::full(scenes, a.cfl.clone());
    let mut sounds = Vec::new();
    for name in &a.sounds {
        match name.trim() {
            "paper" => sounds.push(bench::stress::Sound::Paper),
            "10sqrtgh" => sounds.push(bench::stress::Sound::TenSqrtGh),
            other => {
                return Err(bad_input(format!(
                    "--sounds: unknown speed of sound `{other}`; use paper or 10sqrtgh"
                )));
            }
        }
    }
    if sounds.is_empty() {
        return Err(bad_input("--sounds: name paper, 10sqrtgh or both"));
    }
    plan.sounds = sounds;
    if a.quick {
        plan.variants.truncate(2);
        plan.kernels.truncate(1);
        plan.sounds.truncate(1);
    }
    let pool = thread_pool(a.threads)?;
    let threads = pool.current_num_threads();
    written(
        pool.install(|| bench::stress::run(&plan, threads, &a.out))
            .map(|(md, _)| md),
        &a.out,
    )
}

/// `sphlab bench skip`.
fn skip(a: SkipArgs) -> Outcome {
    let s = load_scenario(&a.solver)?;
    if !(a.end.is_finite() && a.end > 0.0) || a.bin == 0 {
        return Err(bad_input("--end must be > 0 s and --bin ≥ 1 step"));
    }
    let pool = thread_pool(a.threads)?;
    let threads = pool.current_num_threads();
    let out = a.out.clone();
    let headless = a.headless;
    let observer = |label: &'static str, _skips| -> Result<Option<Box<dyn Observer>>, String> {
        if headless {
            return Ok(None);
        }
        std::fs::create_dir_all(&out)
            .map_err(|e| format!("cannot create {}: {e}", out.display()))?;
        let file = out.join(format!("{}.rrd", label.replace(' ', "-")));
        let sinks = logging::SinkOptions {
            save: Some(file),
            ..logging::SinkOptions::default()
        };
        let (rec, _) = logging::open_stream("sphlab", &sinks, label)?;
        Ok(Some(Box::new(RerunLogger::new(
            rec,
            "skip",
            LogOptions::default(),
        ))))
    };
    written(
        pool.install(|| bench::skip::run(&s, a.end, a.bin, threads, &a.out, observer)),
        &a.out,
    )
}

/// The variants named by `--variants` (the paper's A, B, C, and S = knn_smooth).
fn variants(names: &[String]) -> Result<Vec<bench::Variant>, String> {
    if names.is_empty() {
        return Err("--variants: name at least one of A, B, C, S".into());
    }
    names
        .iter()
        .map(|name| {
            bench::VARIANTS
                .iter()
                .find(|v| v.label.eq_ignore_ascii_case(name.trim()))
                .copied()
                .ok_or_else(|| format!("--variants: unknown variant `{name}`; use A, B, C or S"))
        })
        .collect()
}

/// Parse a `--pair-loops` entry: a name the CPU can run.
fn pair_loops(s: &str) -> Result<PairLoops, String> {
    let l = PairLoops::from_name(s)
        .ok_or_else(|| format!("unknown pair loops `{s}`: give scalar, sse2, avx2 or avx512"))?;
    if !l.supported() {
        return Err(format!(
            "this CPU cannot run the {s} pair loops (it runs up to {})",
            PairLoops::detect()
        ));
    }
    Ok(l)
}

/// `sphlab bench scaling`.
fn scaling(a: ScalingArgs) -> Outcome {
    let s = load_scenario(&a.solver)?;
    let variants = variants(&a.variants).map_err(bad_input)?;
    if a.fluid.is_empty() || a.fluid.iter().any(|&n| n < 100) {
        return Err(bad_input(
            "--fluid: give fluid particle counts of at least 100, e.g. 10000,100000",
        ));
    }
    if a.thread_counts.is_empty() || a.thread_counts.contains(&0) {
        return Err(bad_input(
            "--thread-counts: give thread counts ≥ 1, e.g. 1,2",
        ));
    }
    if a.n < 2 || a.steps == 0 || a.rounds == 0 || !(a.min_time.is_finite() && a.min_time >= 0.0) {
        return Err(bad_input(
            "--n must be ≥ 2, --steps ≥ 1, --rounds ≥ 1 and --min-time ≥ 0 s",
        ));
    }
    let plan = bench::scaling::ScalingPlan {
        fluid: a.fluid.clone(),
        variants,
        threads: a.thread_counts.clone(),
        n: a.n,
        warmup: a.warmup,
        steps: a.steps,
        min_time: a.min_time,
        rounds: a.rounds,
        from: a.from,
        fresh: a.fresh,
        pair_loops: a.pair_loops.clone(),
    };
    written(bench::scaling::run(&s, &plan, &a.out), &a.out)
}
