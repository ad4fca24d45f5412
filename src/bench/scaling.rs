//! `sphlab bench scaling`: throughput of the whole step against problem size and thread
//! count — fluid particle-steps per second, the share of each phase, and memory per
//! particle (the solver's arrays; the process's peak resident set of one run is in
//! `sphlab run --summary`, as `peak_rss_bytes`, since within one process freed memory is
//! reused and a per-configuration peak cannot be told apart).

use super::{Variant, configure, machine, time_steps};
use crate::report::plot::{self, Line, Scale};
use crate::report::table::Table;
use crate::scenario::Scenario;
use crate::solver::{PHASE_NAMES, PhaseTimes, Solver};
use crate::sph::PairLoops;
use std::path::Path;

/// What to measure.
#[derive(Clone, Debug)]
pub struct ScalingPlan {
    /// Target fluid particle counts (the spacing is scaled to reach them).
    pub fluid: Vec<usize>,
    /// Methods.
    pub variants: Vec<Variant>,
    /// Thread counts.
    pub threads: Vec<usize>,
    /// N (rcut matched by eq. 2).
    pub n: usize,
    /// Untimed steps.
    pub warmup: u64,
    /// Timed steps (at least).
    pub steps: u64,
    /// Time at least this long (s): small problems take more steps, so that short steps
    /// are not lost in the machine's noise.
    pub min_time: f64,
    /// Timed rounds per point. The thread counts of a (size, method) take turns, one round
    /// each, stepping in lock-step through the same states, and each keeps its fastest
    /// round: a burst of load from the machine's neighbours then spoils one round of one
    /// thread count, not the speed-up.
    pub rounds: usize,
    /// Time a developed flow: each configuration first runs untimed to this simulated time
    /// (s), kept in OUT/.runs so that the next invocation starts from it; `None` = from rest.
    pub from: Option<f64>,
    /// Ignore the developed states kept in OUT/.runs.
    pub fresh: bool,
    /// Implementations of the pair loops to time (each with every thread count, taking
    /// turns in the rounds); empty = the CPU's fastest only.
    pub pair_loops: Vec<PairLoops>,
}

/// One measured configuration.
#[derive(Clone, Debug)]
pub struct Point {
    /// Variant label.
    pub label: &'static str,
    /// Threads.
    pub threads: usize,
    /// Pair loops.
    pub loops: PairLoops,
    /// Fluid particles.
    pub fluid: usize,
    /// Wall particles.
    pub walls: usize,
    /// Per-step phase times (s).
    pub phases: PhaseTimes,
    /// Bytes held by the solver's arrays.
    pub solver_bytes: usize,
    /// The same, part by part ([`crate::solver::Solver::memory_parts`]).
    pub memory: Vec<(&'static str, usize)>,
    /// Partner-list entries (fluid and wall partners of the fluid rows) at the end: each is
    /// one pair evaluation per pair pass.
    pub pairs: usize,
    /// Pair passes over the lists per step (3 with the split density update: its first half,
    /// the density pass and the force pass; else 2).
    pub passes: usize,
    /// Seconds per step of each round, in the order they ran.
    pub rounds: Vec<f64>,
    /// Share of the steps (warm-up and probe included) whose lists came from a full search
    /// rather than from the kept lists (`neighbors.skin`).
    pub builds: f64,
}

impl Point {
    /// Seconds per step.
    pub fn step(&self) -> f64 {
        self.phases.total()
    }
    /// Fluid particle-steps per second.
    pub fn throughput(&self) -> f64 {
        self.fluid as f64 / self.step()
    }
}

/// One thread count of a (size, method) while its rounds run.
struct Run {
    threads: usize,
    loops: PairLoops,
    pool: rayon::ThreadPool,
    solver: Solver,
    /// Seconds per step of the probe run.
    probe_step: f64,
    /// Per-step phase times of the fastest round so far.
    best: Option<PhaseTimes>,
    /// Seconds per step of each round.
    rounds: Vec<f64>,
}

/// Read a `/proc/self/status` field in kB.
fn status_kb(key: &str) -> Option<usize> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with(key))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// Peak resident set of this process so far (Linux `VmHWM`), in bytes.
pub fn peak_rss_bytes() -> Option<usize> {
    status_kb("VmHWM:").map(|k| 1024 * k)
}

/// The scenario at the spacing that gives about `fluid` fluid particles.
pub fn at_fluid_count(base: &Scenario, base_fluid: usize, fluid: usize) -> Scenario {
    let mut s = base.clone();
    s.spacing = base.spacing * (base_fluid as f32 / fluid as f32).cbrt();
    s
}

/// Run the plan; write `scaling.{csv,md}`, `scaling.png` and `threads.md`.
pub fn run(base: &Scenario, plan: &ScalingPlan, out: &Path) -> Result<String, String> {
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let base_fluid = Solver::new(base.setup()).particles.n_fluid;
    let mut points = Vec::new();
    for &target in &plan.fluid {
        let s0 = at_fluid_count(base, base_fluid, target);
        for v in &plan.variants {
            let rcut = crate::scenario::calibration::Matching::Theory.rcut_for(&s0, plan.n);
            let s = configure(&s0, v, plan.n, rcut);
            let start = match plan.from {
                Some(t) => Some(developed(&s, v.label, target, t, plan, out)?),
                None => None,
            };
            let mut runs = Vec::new();
            let all_loops = if plan.pair_loops.is_empty() {
                vec![PairLoops::detect()]
            } else {
                plan.pair_loops.clone()
            };
            for (&threads, &loops) in plan
                .threads
                .iter()
                .flat_map(|t| all_loops.iter().map(move |l| (t, l)))
            {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .map_err(|e| e.to_string())?;
                let mut solver = match &start {
                    Some(s) => s.clone(),
                    None => pool.install(|| Solver::new(s.setup())),
                };
                if !solver.set_pair_loops(loops) {
                    return Err(format!("this CPU cannot run the {loops} pair loops"));
                }
                // A first sample sets how many steps fill `min_time`.
                let probe =
                    pool.install(|| time_steps(&mut solver, plan.warmup, plan.steps.min(5)))?;
                runs.push(Run {
                    threads,
                    loops,
                    pool,
                    solver,
                    probe_step: probe.total().max(1e-9),
                    best: None,
                    rounds: Vec::new(),
                });
            }
            // The same steps for every thread count (those of the fastest), so that they
            // time the same states.
            let per = runs.iter().map(|r| r.probe_step).fold(f64::MAX, f64::min);
            let steps = plan.steps.max((plan.min_time / per).ceil() as u64);
            for _ in 0..plan.rounds.max(1) {
                for r in &mut runs {
                    let phases = r.pool.install(|| time_steps(&mut r.solver, 0, steps))?;
                    let total = |p: &PhaseTimes| p.total();
                    r.rounds.push(total(&phases));
                    if r.best.is_none_or(|b| total(&phases) < total(&b)) {
                        r.best = Some(phases);
                    }
                }
            }
            for r in runs {
                let t = r.threads;
                let p = Point {
                    label: v.label,
                    threads: t,
                    loops: r.loops,
                    fluid: r.solver.particles.n_fluid,
                    walls: r.solver.particles.n_wall,
                    phases: r.best.expect("at least one round"),
                    solver_bytes: r.solver.memory_bytes(),
                    memory: r.solver.memory_parts().to_vec(),
                    pairs: r.solver.search.interactions.total() + r.solver.search.walls.total(),
                    passes: {
                        let sp = &r.solver.params;
                        let split = sp.density == crate::sph::DensityMode::Continuity
                            && sp.density_update == crate::sph::DensityUpdate::Split;
                        if split { 3 } else { 2 }
                    },
                    rounds: r.rounds,
                    builds: {
                        let v = &r.solver.search.verlet;
                        v.builds as f64 / (v.builds + v.reuses).max(1) as f64
                    },
                };
                let phase_ms: Vec<String> = p
                    .phases
                    .iter()
                    .map(|(ph, x)| format!("{} {:.3}", ph.name(), 1e3 * x))
                    .collect();
                eprintln!(
                    "bench scaling: {} fluid + {} walls, {}, {t} thread(s), {} pair loops: {:.2} ms/step ({} ms), {:.2} M fluid particle-steps/s",
                    p.fluid,
                    p.walls,
                    v.label,
                    p.loops,
                    1e3 * p.step(),
                    phase_ms.join(", "),
                    1e-6 * p.throughput()
                );
                points.push(p);
            }
        }
    }
    report(base, plan, &points, out)
}

/// The state of a configuration at simulated time `t`: run untimed on all cores through the
/// benchmarks' run store, so that a second invocation (or one cut and started again) takes it
/// from OUT/.runs instead of running it again.
fn developed(
    s: &Scenario,
    label: &str,
    target: usize,
    t: f64,
    plan: &ScalingPlan,
    out: &Path,
) -> Result<Solver, String> {
    use crate::driver::{Control, End};
    let store = super::store::RunStore::new(out, plan.fresh);
    let ctl = Control {
        end: End::Time(t),
        sample_interval: t,
        stop: crate::signals::stop_flag(),
    };
    let key = store.key(&format!("{label}-{target}-to-{t}"), s, &ctl);
    let f = store.run(&key, || Solver::new(s.setup()), &ctl, &mut [])?;
    if let Some(b) = f.outcome.blew_up {
        return Err(format!("the run to the developed flow blew up: {b}"));
    }
    if f.outcome.interrupted {
        return Err(format!(
            "stopped on the way to t = {t} s at t = {:.4} s; run again to resume",
            f.solver.time
        ));
    }
    eprintln!(
        "bench scaling: {label} at t = {:.4} s ({} steps, {:.0} s to get there)",
        f.solver.time, f.solver.step, f.wall
    );
    Ok(f.solver)
}

/// The force-density phase's time over its pair evaluations, per core: the phase's seconds
/// per step × threads / (list entries × pair passes). The phase's other work (packing, the
/// equation of state, the wall pressures) is counted in, so this is an upper bound.
fn pair_pass_ns(p: &Point) -> f64 {
    1e9 * p.phases[crate::solver::Phase::ForceDensity] * p.threads as f64
        / (p.pairs.max(1) as f64 * p.passes as f64)
}

fn report(
    base: &Scenario,
    plan: &ScalingPlan,
    pts: &[Point],
    out: &Path,
) -> Result<String, String> {
    let io = |e: std::io::Error| format!("cannot write to {}: {e}", out.display());
    let mut header = vec![
        "fluid",
        "walls",
        "method",
        "threads",
        "pair loops",
        "ms/step",
        "M fluid particle-steps/s",
        "µs per particle-step",
    ];
    let shares: Vec<String> = PHASE_NAMES.iter().map(|p| format!("{p} %")).collect();
    header.extend(shares.iter().map(|s| s.as_str()));
    header.push("list builds %");
    header.push("solver B/particle");
    header.push("pairs per fluid particle");
    header.push("force-density ns per pair-pass per core");
    let mut tab = Table::new(&header);
    for p in pts {
        let total = p.step();
        let n_all = (p.fluid + p.walls).max(1);
        let mut row = vec![
            p.fluid.to_string(),
            p.walls.to_string(),
            p.label.to_string(),
            p.threads.to_string(),
            p.loops.to_string(),
            format!("{:.2}", 1e3 * total),
            format!("{:.2}", 1e-6 * p.throughput()),
            format!("{:.3}", 1e6 * total / p.fluid.max(1) as f64),
        ];
        row.extend(
            p.phases
                .iter()
                .map(|(_, x)| format!("{:.0}", 100.0 * x / total)),
        );
        row.push(format!("{:.0}", 100.0 * p.builds));
        row.push(format!("{:.0}", p.solver_bytes as f64 / n_all as f64));
        row.push(format!("{:.1}", p.pairs as f64 / p.fluid.max(1) as f64));
        row.push(format!("{:.2}", pair_pass_ns(p)));
        tab.row(row);
    }
    tab.write(out, "scaling").map_err(io)?;
    // Thread speed-up, where both 1 and the largest thread count were measured.
    let tmax = plan.threads.iter().copied().max().unwrap_or(1);
    let tn = format!("{tmax} threads ms/step");
    let mut sp_header = vec![
        "fluid",
        "method",
        "pair loops",
        "1 thread ms/step",
        &tn,
        "speed-up",
        "speed-up per round: median",
        "per round: range",
    ];
    // Per phase, to show which part of the step does not scale.
    let phase_cols: Vec<String> = PHASE_NAMES.iter().map(|p| format!("{p} ×")).collect();
    sp_header.extend(phase_cols.iter().map(|s| s.as_str()));
    let mut sp = Table::new(&sp_header);
    for p1 in pts.iter().filter(|p| p.threads == 1) {
        if let Some(pn) = pts.iter().find(|p| {
            p.threads == tmax
                && p.label == p1.label
                && p.fluid == p1.fluid
                && p.loops == p1.loops
                && tmax > 1
        }) {
            // Each round's pair ran back to back, so a slow spell of the machine that
            // spans a round spoils its ratio less than it spoils the fastest rounds.
            let paired: Vec<f64> = p1
                .rounds
                .iter()
                .zip(&pn.rounds)
                .map(|(a, b)| a / b.max(1e-12))
                .collect();
            let (lo, hi) = super::spread(&paired);
            let mut row = vec![
                p1.fluid.to_string(),
                p1.label.to_string(),
                p1.loops.to_string(),
                format!("{:.2}", 1e3 * p1.step()),
                format!("{:.2}", 1e3 * pn.step()),
                ratio(p1.step() / pn.step()),
                ratio(super::median(&paired)),
                format!("{}–{}", ratio(lo), ratio(hi)),
            ];
            row.extend(
                p1.phases
                    .iter()
                    .map(|(ph, a)| ratio(a / pn.phases[ph].max(1e-12))),
            );
            sp.row(row);
        }
    }
    sp.write(out, "threads").map_err(io)?;
    let mut lines = Vec::new();
    let mut loops: Vec<PairLoops> = pts.iter().map(|p| p.loops).collect();
    loops.dedup();
    for v in &plan.variants {
        for &t in &plan.threads {
            for &l in &loops {
                let points: Vec<(f64, f64)> = pts
                    .iter()
                    .filter(|p| p.label == v.label && p.threads == t && p.loops == l)
                    .map(|p| (p.fluid as f64, 1e6 * p.step() / p.fluid as f64))
                    .collect();
                let label = if loops.len() > 1 {
                    format!("{}, {t} thread(s), {l}", v.label)
                } else {
                    format!("{}, {t} thread(s)", v.label)
                };
                lines.push(Line {
                    label,
                    points,
                    markers: true,
                });
            }
        }
    }
    plot::lines(
        &out.join("scaling.png"),
        &format!("{}: time per fluid particle-step", base.name),
        "fluid particles",
        "µs per particle-step",
        &lines,
        Scale::LogLog,
    )?;
    let md = format!(
        "# bench scaling: {}\n\nMachine: {}; N = {}; {}; {} warm-up + at least {} timed steps and \
         at least {:.0} s of stepping per point and round; {} round(s), the thread counts of a \
         size and method taking turns, each point the fastest of its rounds (the threads table \
         also gives the median and range of the speed-ups of the rounds, each from a pair of \
         rounds run back to back); phase shares in % of the step; solver bytes per particle: \
         the arrays the solver holds, over fluid and wall particles.\n\n{}\n\n## Threads\n\n{}\n",
        base.name,
        machine(),
        plan.n,
        match plan.from {
            Some(t) => format!("a developed flow: each point's steps start at t = {t} s"),
            None => "from rest".to_string(),
        },
        plan.warmup,
        plan.steps,
        plan.min_time,
        plan.rounds.max(1),
        tab.markdown(),
        sp.markdown()
    );
    std::fs::write(out.join("scaling.md"), &md).map_err(io)?;
    // Where the bytes are: per particle (fluid and walls), part by part.
    let parts: Vec<&str> = pts
        .first()
        .map(|p| p.memory.iter().map(|(n, _)| *n).collect())
        .unwrap_or_default();
    let mut header = vec!["fluid", "walls", "method", "threads", "total"];
    header.extend(&parts);
    let mut mem = Table::new(&header);
    for p in pts {
        let n_all = (p.fluid + p.walls).max(1) as f64;
        let mut row = vec![
            p.fluid.to_string(),
            p.walls.to_string(),
            p.label.to_string(),
            p.threads.to_string(),
            format!("{:.0}", p.solver_bytes as f64 / n_all),
        ];
        row.extend(
            p.memory
                .iter()
                .map(|(_, b)| format!("{:.1}", *b as f64 / n_all)),
        );
        mem.row(row);
    }
    let mem_md = format!(
        "# bench scaling: the solver's bytes per particle, part by part\n\nCapacities of the \
         arrays at the end of each point, over fluid and wall particles ({}).\n\n{}\n",
        base.name,
        mem.markdown()
    );
    std::fs::write(out.join("memory.md"), mem_md).map_err(io)?;
    Ok(md)
}

/// A speed-up with two decimals, or three significant digits below 0.1: a tiny run's phase
/// can be 0.004× as fast on two threads (a worker's wake-up), and "0.00" would read as no
/// time at all.
fn ratio(x: f64) -> String {
    if x >= 0.1 || x <= 0.0 || !x.is_finite() {
        format!("{x:.2}")
    } else {
        let d = (-x.log10().floor()) as usize + 2;
        format!("{x:.d$}")
    }
}

#[cfg(test)]
mod tests {
    use super::ratio;

    #[test]
    fn small_speed_ups_keep_three_significant_digits() {
        assert_eq!(ratio(1.934), "1.93");
        assert_eq!(ratio(0.5), "0.50");
        assert_eq!(ratio(0.0123), "0.0123");
        assert_eq!(ratio(0.004), "0.00400");
        assert_eq!(ratio(0.0), "0.00");
    }
}
