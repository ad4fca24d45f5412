//! `sphlab bench validate`: the validation matrix of issue 42 (item 6). Every row of
//! [`crate::scenario::matrix::ROWS`] (every method × scheme × wall condition, and each other
//! option of the panel changed alone) is run on four cases, all on scenes that ship:
//!
//! * `still`: the still tank (`scenarios/hydrostatic.toml`, 1 cm), the floor pressure's mean
//!   and largest deviation from ρ0·g·d over 1–2 s ([`super::still`]);
//! * `dam_break`: the dam break (`scenarios/dam_break.toml`, a/16) to 1 s, the shifted
//!   Martin & Moyce front error ([`super::accuracy`]), the largest kinetic energy, the leaks;
//! * `spheric`: SPHERIC test 2 (0.0366 m) to 0.7 s, P1's first-impact arrival and impulse, the
//!   box top's lowest 10 ms-averaged pressure ([`super::spheric`]);
//! * `blob`: the free swirling blob of the physics tests, inviscid: momentum and energy drift.
//!
//! A run that errors, panics or blows up is a failed case with its reason; the matrix goes
//! on. Runs go through the [`super::store::RunStore`], so a cut matrix resumes and finished
//! runs are read back. [`Tier::coarse`] is the same matrix at the default tests' resolution
//! (`tests/integration/validate.rs`).

use super::store::{self, RunStore};
use super::{accuracy, machine, median, spheric, still};
use crate::driver::{Control, End, Observer};
use crate::neighbors::Method;
use crate::params;
use crate::report::table::Table;
use crate::scenario::matrix::{CaseResult, Figure, Matrix, Row, RowResult};
use crate::scenario::{self, Scenario};
use crate::solver::Solver;
use glam::Vec3A;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// A free cube of 1,000 particles at 1 cm: no walls, no gravity (the physics tests' blob).
pub const FREE_BLOB: &str = r#"
name = "blob"
spacing = 0.01
gravity = [0.0, 0.0, 0.0]
[tank]
min = [0.0, 0.0, 0.0]
max = [0.3, 0.3, 0.3]
walls = false
[fluid]
speed_of_sound = 15.0
alpha = 0.05
initial = "uniform"
[[blocks]]
min = [0.1, 0.1, 0.1]
max = [0.2, 0.2, 0.2]
[time]
end = 1.0
"#;

/// The free blob's velocity field: a swirl about its centre, a compression and a drift, so
/// that every force term acts (the physics tests' momentum field).
pub fn swirl(solver: &mut Solver) {
    let n = solver.particles.n_active;
    for k in 0..n {
        let x = solver.particles.pos[k] - Vec3A::splat(0.15);
        solver.particles.vel[k] =
            Vec3A::new(-x.y, x.x, 0.0) * 20.0 - x * 10.0 + Vec3A::new(0.3, -0.2, 0.1);
    }
}

/// Σ m|v| over the active fluid: the scale of the momentum.
pub fn momentum_scale(solver: &Solver) -> f64 {
    let m = solver.params.mass as f64;
    solver.particles.vel[..solver.particles.n_active]
        .iter()
        .map(|v| m * v.length() as f64)
        .sum()
}

/// Kinetic plus elastic energy of the active fluid (J), the elastic part of `max(ρ, ρ0)` where
/// densities are summed (as the solver's statistics take it): what an inviscid blob without
/// gravity conserves. Computed from the particles, so it holds right after [`swirl`].
pub fn blob_energy(s: &Solver) -> f64 {
    let (p, m) = (&s.particles, s.params.mass as f64);
    let (rho0, b) = (s.params.rho0 as f64, s.params.stiffness() as f64);
    let clamp = s.params.density == crate::sph::DensityMode::Summation
        || s.search.settings.method == Method::KnnSmooth;
    (0..p.n_active)
        .map(|i| {
            let rho = p.rho[i] as f64;
            let rho = if clamp { rho.max(rho0) } else { rho };
            m * (0.5 * p.vel[i].length_squared() as f64
                + crate::solver::stats::elastic_energy(rho, rho0, b))
        })
        .sum()
}

/// A case of the matrix.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Case {
    /// The still tank's floor pressure.
    Still,
    /// The dam break against Martin & Moyce.
    DamBreak,
    /// SPHERIC test 2's first impact.
    Spheric,
    /// The inviscid free blob's momentum and energy.
    Blob,
}

impl Case {
    /// Every case, in the order they run.
    pub const ALL: [Case; 4] = [Case::Still, Case::DamBreak, Case::Spheric, Case::Blob];

    /// The name in tables and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Case::Still => "still",
            Case::DamBreak => "dam_break",
            Case::Spheric => "spheric",
            Case::Blob => "blob",
        }
    }

    /// The case of a name.
    pub fn parse(name: &str) -> Option<Case> {
        Case::ALL.into_iter().find(|c| c.name() == name.trim())
    }
}

/// Resolutions and ends of one tier.
#[derive(Clone, Debug)]
pub struct Tier {
    /// `full` or `coarse`.
    pub name: &'static str,
    /// Still tank: spacing (m), end (s), and the start of the measured window (s).
    pub still_spacing: f32,
    /// End of the still tank's run (s).
    pub still_end: f64,
    /// The floor pressure is measured from this time to the end (s).
    pub still_from: f64,
    /// Dam break spacing (m; `None`: the scene's a/16).
    pub dam_spacing: Option<f32>,
    /// Dam break end (s).
    pub dam_end: f64,
    /// SPHERIC spacing (m).
    pub spheric_spacing: f32,
    /// SPHERIC end (s).
    pub spheric_end: f64,
    /// Steps of the free blob.
    pub blob_steps: u64,
}

impl Tier {
    /// The goals' resolutions (issue 42).
    pub fn full() -> Tier {
        Tier {
            name: "full",
            still_spacing: 0.01,
            still_end: 2.0,
            still_from: 1.0,
            dam_spacing: None,
            dam_end: 1.0,
            spheric_spacing: 0.0366,
            spheric_end: 0.7,
            blob_steps: 300,
        }
    }

    /// The default tests' tier: the still tank at 2 cm over 1–1.5 s, the dam break at a/8 to
    /// 0.5 s, SPHERIC at twice the spacing (0.0732 m), the blob for 100 steps.
    pub fn coarse() -> Tier {
        Tier {
            name: "coarse",
            still_spacing: 0.02,
            still_end: 1.5,
            still_from: 1.0,
            dam_spacing: Some(0.007_143_75),
            dam_end: 0.5,
            spheric_spacing: 0.0732,
            spheric_end: 0.7,
            blob_steps: 100,
        }
    }
}

/// The tolerances figures are judged by.
#[derive(Clone, Debug)]
pub struct Tolerances {
    /// |mean p/ρ0gd − 1| over the window.
    pub still_mean: f64,
    /// Largest |p/ρ0gd − 1| over the window.
    pub still_max: f64,
    /// Shifted front RMS error (a), every row.
    pub front: f64,
    /// The same for the rows with the default wall condition.
    pub front_default_walls: f64,
    /// |KE_max / median − 1|.
    pub ke_median: f64,
    /// |P1 arrival − measured| (s).
    pub arrival: f64,
    /// |P1 impulse / measured − 1|.
    pub impulse: f64,
    /// The box top's lowest 10 ms-averaged pressure (Pa), at least this.
    pub top: f64,
    /// Momentum drift over the largest Σ m|v|.
    pub momentum: f64,
}

impl Tolerances {
    /// The goals of issue 42.
    pub fn goals() -> Tolerances {
        Tolerances {
            still_mean: 0.01,
            still_max: 0.015,
            front: 0.065,
            front_default_walls: 0.05,
            ke_median: 0.10,
            arrival: 0.010,
            impulse: 0.15,
            top: -5000.0,
            momentum: 1e-5,
        }
    }
}

/// What to run.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The rows.
    pub rows: Vec<&'static Row>,
    /// The cases.
    pub cases: Vec<Case>,
    /// Overrides for every run (after the row's).
    pub sets: Vec<String>,
    /// Resolutions and ends.
    pub tier: Tier,
    /// The folder of the shipped scenes (`scenarios`).
    pub scenarios: PathBuf,
    /// Where runs are kept (`None`: run all from the start).
    pub store: Option<RunStore>,
    /// Stops a run at its next step (and the matrix after it).
    pub stop: Arc<AtomicBool>,
}

/// What a case measured.
#[derive(Clone, Debug, PartialEq)]
pub enum Figures {
    /// Mean and largest of p/ρ0gd − 1 over the window (mean signed).
    Still {
        /// Mean of p/ρ0gd − 1.
        mean: f64,
        /// Largest |p/ρ0gd − 1|.
        max: f64,
    },
    /// The dam break.
    Dam {
        /// Shifted front RMS error (a).
        front: f64,
        /// Largest kinetic energy (J).
        ke_max: f64,
        /// Particles through a wall.
        escaped: usize,
    },
    /// SPHERIC test 2.
    Spheric {
        /// First sample of P1 above 2 kPa (s).
        arrival: Option<f64>,
        /// The same in the measured series.
        arrival_measured: Option<f64>,
        /// ∫P1 dt over the impulse window (Pa·s).
        impulse: f64,
        /// The measured one.
        impulse_measured: f64,
        /// Lowest 10 ms-averaged pressure of P5–P8 (Pa).
        top_min: f64,
    },
    /// The free blob.
    Blob {
        /// Largest |p − p0| over the largest Σ m|v|.
        momentum: f64,
        /// Largest |E − E0| / E0 of kinetic plus elastic energy.
        energy: f64,
    },
}

/// One case of one row, as run.
#[derive(Clone, Debug)]
pub struct CaseRun {
    /// The case.
    pub case: Case,
    /// What it measured (`None` when it gave nothing: an error, a panic).
    pub figures: Option<Figures>,
    /// Why it did not complete.
    pub failure: Option<String>,
    /// Wall seconds.
    pub wall: f64,
    /// Steps.
    pub steps: u64,
}

/// One row, as run.
#[derive(Clone, Debug)]
pub struct RowRun {
    /// The row.
    pub row: &'static Row,
    /// Its cases.
    pub cases: Vec<CaseRun>,
}

fn stopped(plan: &Plan) -> bool {
    plan.stop.load(std::sync::atomic::Ordering::Relaxed)
}

/// Run the plan, row by row; a stop ends it after the run it cut (which is left out).
pub fn run(plan: &Plan) -> Vec<RowRun> {
    let mut out = Vec::new();
    'rows: for row in &plan.rows {
        let mut cases = Vec::new();
        for &case in &plan.cases {
            let r = run_case(plan, row, case);
            if stopped(plan) {
                if !cases.is_empty() {
                    out.push(RowRun { row, cases });
                }
                break 'rows;
            }
            eprintln!(
                "validate: {} {}: {}; {} steps, {:.1} s",
                row.name,
                case.name(),
                describe(&r),
                r.steps,
                r.wall
            );
            cases.push(r);
        }
        out.push(RowRun { row, cases });
    }
    out
}

fn describe(r: &CaseRun) -> String {
    let mut s = match &r.figures {
        Some(Figures::Still { mean, max }) => format!(
            "floor mean {:+.2}%, largest {:.2}%",
            100.0 * mean,
            100.0 * max
        ),
        Some(Figures::Dam {
            front,
            ke_max,
            escaped,
        }) => format!("front {front:.4} a, KE max {ke_max:.4} J, escaped {escaped}"),
        Some(Figures::Spheric {
            arrival,
            impulse,
            impulse_measured,
            top_min,
            ..
        }) => format!(
            "P1 arrival {}, impulse {:+.1}%, box top min {:.2} kPa",
            arrival.map_or("none".into(), |a| format!("{a:.3} s")),
            100.0 * (impulse / impulse_measured - 1.0),
            top_min / 1e3
        ),
        Some(Figures::Blob { momentum, energy }) => {
            format!("momentum drift {momentum:.2e}, energy drift {energy:.2e}")
        }
        None => String::new(),
    };
    if let Some(f) = &r.failure {
        if !s.is_empty() {
            s.push_str("; ");
        }
        s.push_str("FAILED: ");
        s.push_str(f);
    }
    s
}

/// Run one case of one row; an error or a panic is a failed case.
pub fn run_case(plan: &Plan, row: &Row, case: Case) -> CaseRun {
    let t0 = std::time::Instant::now();
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| match case {
        Case::Still => run_still(plan, row),
        Case::DamBreak => run_dam(plan, row),
        Case::Spheric => run_spheric(plan, row),
        Case::Blob => run_blob(plan, row),
    }));
    match result {
        Ok(Ok(r)) => r,
        Ok(Err(e)) => CaseRun {
            case,
            figures: None,
            failure: Some(format!("error: {e}")),
            wall: t0.elapsed().as_secs_f64(),
            steps: 0,
        },
        Err(p) => {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "(no message)".into());
            CaseRun {
                case,
                figures: None,
                failure: Some(format!("panicked: {msg}")),
                wall: t0.elapsed().as_secs_f64(),
                steps: 0,
            }
        }
    }
}

/// The overrides of a run: the case's own, the row's (every matrix key), the plan's.
fn sets(plan: &Plan, row: &Row, own: &[String]) -> Vec<String> {
    let mut v = own.to_vec();
    v.extend(row.assignments());
    v.extend(plan.sets.iter().cloned());
    v
}

fn control(plan: &Plan, end: End, sample: f64) -> Control {
    Control {
        end,
        sample_interval: sample,
        stop: plan.stop.clone(),
    }
}

fn blow_up(o: &crate::driver::Outcome) -> Option<String> {
    o.blew_up.as_ref().map(|b| b.to_string())
}

fn run_still(plan: &Plan, row: &Row) -> Result<CaseRun, String> {
    let t = &plan.tier;
    let sets = sets(plan, row, &[format!("spacing={}", t.still_spacing)]);
    let s = scenario::load(&plan.scenarios.join("hydrostatic.toml"), &sets)
        .map_err(|e| e.to_string())?;
    let ctl = control(plan, End::Time(t.still_end), 0.01);
    let label = format!("still-{}", row.name);
    let f = store::run(
        plan.store.as_ref(),
        &label,
        &s,
        || Solver::new(s.setup()),
        &ctl,
        &mut [],
    )?;
    let (_, curve) = still::floor_curve(&s, &f.solver, &f.series)?;
    let window: Vec<f64> = curve
        .iter()
        .filter(|(tt, _)| *tt >= t.still_from - 1e-9)
        .map(|(_, v)| v - 1.0)
        .collect();
    let figures = (!window.is_empty()).then(|| Figures::Still {
        mean: window.iter().sum::<f64>() / window.len() as f64,
        max: window.iter().fold(0.0, |m: f64, v| m.max(v.abs())),
    });
    Ok(CaseRun {
        case: Case::Still,
        failure: blow_up(&f.outcome).or_else(|| {
            figures
                .is_none()
                .then(|| format!("the run ended before {} s", t.still_from))
        }),
        figures,
        wall: f.wall,
        steps: f.solver.step,
    })
}

fn run_dam(plan: &Plan, row: &Row) -> Result<CaseRun, String> {
    let t = &plan.tier;
    let own: Vec<String> = t
        .dam_spacing
        .map(|dx| format!("spacing={dx}"))
        .into_iter()
        .collect();
    let sets = sets(plan, row, &own);
    let s =
        scenario::load(&plan.scenarios.join("dam_break.toml"), &sets).map_err(|e| e.to_string())?;
    let ctl = control(plan, End::Time(t.dam_end), 0.002);
    let label = format!("dam-{}", row.name);
    let f = store::run(
        plan.store.as_ref(),
        &label,
        &s,
        || Solver::new(s.setup()),
        &ctl,
        &mut [],
    )?;
    let refs = accuracy::reference(accuracy::MARTIN_MOYCE)?;
    let c = accuracy::curves(&s, &f.series)?;
    let (_, front) = accuracy::shifted_front_error(&c, &refs);
    let ke_max = f
        .series
        .get("kinetic_energy")
        .unwrap_or(&[])
        .iter()
        .cloned()
        .fold(0.0, f64::max);
    Ok(CaseRun {
        case: Case::DamBreak,
        figures: Some(Figures::Dam {
            front,
            ke_max,
            escaped: f.solver.escaped,
        }),
        failure: blow_up(&f.outcome),
        wall: f.wall,
        steps: f.solver.step,
    })
}

/// P1's first impact is reached at the first sample above this (Pa).
pub const ARRIVAL_PRESSURE: f64 = 2000.0;

/// The first time a series exceeds `threshold`.
pub fn first_above(t: &[f64], v: &[f64], threshold: f64) -> Option<f64> {
    t.iter()
        .zip(v)
        .find(|(_, y)| **y > threshold)
        .map(|(x, _)| *x)
}

/// The measured P1's first sample above [`ARRIVAL_PRESSURE`] and its impulse over
/// [`spheric::IMPULSE_WINDOW`].
pub fn measured_impact() -> (Option<f64>, f64) {
    let exp = spheric::Experiment::shipped();
    let p1 = exp.get("P1").expect("the measured series has P1");
    (
        first_above(&exp.time, p1, ARRIVAL_PRESSURE),
        spheric::integral(&exp.time, p1, spheric::IMPULSE_WINDOW),
    )
}

fn run_spheric(plan: &Plan, row: &Row) -> Result<CaseRun, String> {
    let t = &plan.tier;
    let settings = row.settings();
    let method = settings
        .iter()
        .find(|(p, _)| p.key == params::METHOD.key)
        .and_then(|(_, v)| Method::parse(&v.to_string()))
        .ok_or("the row names no method")?;
    let sp = spheric::Plan {
        scenario: plan.scenarios.join("spheric_dam_obstacle.toml"),
        spacings: vec![t.spheric_spacing],
        methods: vec![method],
        end: Some(t.spheric_end),
        sets: sets(plan, row, &[]),
        store: plan.store.clone(),
    };
    let r = spheric::run_one(&sp, method, t.spheric_spacing)?;
    let p1 = r.get("P1").ok_or("the scene has no P1")?;
    let (arrival_measured, impulse_measured) = measured_impact();
    let top_min = spheric::PRESSURES[4..]
        .iter()
        .filter_map(|p| r.get(p))
        .flat_map(|v| spheric::moving_average(&r.time, v, spheric::SMOOTHING))
        .fold(f64::INFINITY, f64::min);
    Ok(CaseRun {
        case: Case::Spheric,
        figures: Some(Figures::Spheric {
            arrival: first_above(&r.time, p1, ARRIVAL_PRESSURE),
            arrival_measured,
            impulse: spheric::integral(&r.time, p1, spheric::IMPULSE_WINDOW),
            impulse_measured,
            top_min,
        }),
        failure: r.failure.clone(),
        wall: r.wall,
        steps: r.steps,
    })
}

/// The blob's momentum watch: the initial momentum, the largest drift and scale so far.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct BlobWatch {
    p0: [f64; 3],
    drift: f64,
    scale: f64,
    e0: f64,
    energy: f64,
}

impl Observer for BlobWatch {
    fn started(&mut self, s: &mut Solver) {
        self.p0 = s.momentum().to_array();
        self.scale = momentum_scale(s);
        self.e0 = blob_energy(s);
    }
    fn stepped(&mut self, s: &mut Solver, _sampled: bool) {
        let d = (s.momentum() - glam::DVec3::from_array(self.p0)).length();
        self.drift = self.drift.max(d);
        self.scale = self.scale.max(momentum_scale(s));
        self.energy = self.energy.max((blob_energy(s) - self.e0).abs());
    }
    fn save(&mut self) -> Vec<u8> {
        serde_json::to_vec(self).expect("serialises")
    }
    fn restore(
        &mut self,
        state: &[u8],
        _solver: &mut Solver,
    ) -> Result<(), crate::driver::RestoreError> {
        *self = serde_json::from_slice(state).map_err(|e| e.to_string())?;
        Ok(())
    }
}

/// The free blob of a row: inviscid (α = 0, ν = 0), the row's options, the plan's overrides.
pub fn blob_scenario(row: &Row, extra: &[String]) -> Result<Scenario, String> {
    let mut sets = row.assignments();
    sets.push("fluid.alpha=0.0".into());
    sets.push("fluid.viscosity=0.0".into());
    sets.extend(extra.iter().cloned());
    scenario::load::from_str(FREE_BLOB, "blob.toml", &sets).map_err(|e| e.to_string())
}

fn run_blob(plan: &Plan, row: &Row) -> Result<CaseRun, String> {
    let s = blob_scenario(row, &plan.sets)?;
    let ctl = control(plan, End::Steps(plan.tier.blob_steps), 0.0);
    let mut watch = BlobWatch::default();
    let make = || {
        let mut solver = Solver::new(s.setup());
        swirl(&mut solver);
        solver
    };
    // The label names the velocity field, which the scenario does not hold.
    let label = format!("blob-swirl-{}", row.name);
    let f = store::run(
        plan.store.as_ref(),
        &label,
        &s,
        make,
        &ctl,
        &mut [&mut watch],
    )?;
    let energy = watch.energy / watch.e0.abs().max(1e-300);
    let left = f.solver.particles.n_fluid - f.solver.particles.n_active;
    Ok(CaseRun {
        case: Case::Blob,
        figures: Some(Figures::Blob {
            momentum: watch.drift / watch.scale.max(1e-300),
            energy,
        }),
        failure: blow_up(&f.outcome)
            .or_else(|| (left > 0).then(|| format!("{left} particles left the domain"))),
        wall: f.wall,
        steps: f.solver.step,
    })
}

fn pct(x: f64) -> String {
    format!("{:.2}%", 100.0 * x)
}

fn check(name: &str, value: f64, shown: String, tolerance: String, pass: bool) -> Figure {
    Figure {
        name: name.into(),
        value: value.is_finite().then_some(value),
        shown,
        tolerance,
        pass: Some(pass && value.is_finite()),
    }
}

/// The median of the rows' largest kinetic energies in the dam break.
pub fn ke_median(runs: &[RowRun]) -> f64 {
    let v: Vec<f64> = runs
        .iter()
        .flat_map(|r| &r.cases)
        .filter_map(|c| match c.figures {
            Some(Figures::Dam { ke_max, .. }) if ke_max.is_finite() => Some(ke_max),
            _ => None,
        })
        .collect();
    median(&v)
}

/// Judge every figure; the kinetic energy against the median of all rows in `runs`.
pub fn evaluate(runs: &[RowRun], tol: &Tolerances) -> Vec<RowResult> {
    let ke_med = ke_median(runs);
    runs.iter()
        .map(|r| {
            let cases: Vec<CaseResult> = r
                .cases
                .iter()
                .map(|c| {
                    let figures = figures(r.row, c, tol, ke_med);
                    let pass = c.failure.is_none()
                        && c.figures.is_some()
                        && figures.iter().all(|f| f.pass != Some(false));
                    CaseResult {
                        case: c.case.name().into(),
                        wall_s: c.wall,
                        steps: c.steps,
                        failure: c.failure.clone(),
                        figures,
                        pass,
                    }
                })
                .collect();
            RowResult {
                row: r.row.name.into(),
                overrides: r.row.describe(),
                pass: cases.iter().all(|c| c.pass),
                cases,
            }
        })
        .collect()
}

/// A figure whose tolerance is infinite is stated, not judged (the coarse tier's SPHERIC).
fn judged(mut f: Figure, tol: f64) -> Figure {
    if tol.is_infinite() {
        f.pass = None;
        f.tolerance = String::new();
    }
    f
}

fn figures(row: &Row, c: &CaseRun, tol: &Tolerances, ke_med: f64) -> Vec<Figure> {
    match &c.figures {
        None => Vec::new(),
        Some(Figures::Still { mean, max }) => vec![
            check(
                "floor mean",
                *mean,
                format!("{:+.2}%", 100.0 * mean),
                format!("within ±{}", pct(tol.still_mean)),
                mean.abs() <= tol.still_mean,
            ),
            check(
                "floor largest",
                *max,
                pct(*max),
                format!("≤ {}", pct(tol.still_max)),
                *max <= tol.still_max,
            ),
        ],
        Some(Figures::Dam {
            front,
            ke_max,
            escaped,
        }) => {
            let mut v = vec![check(
                "front",
                *front,
                format!("{front:.4} a"),
                format!("≤ {} a", tol.front),
                *front <= tol.front,
            )];
            if row.default_walls() && tol.front_default_walls.is_finite() {
                v.push(check(
                    "front, default walls",
                    *front,
                    format!("{front:.4} a"),
                    format!("≤ {} a", tol.front_default_walls),
                    *front <= tol.front_default_walls,
                ));
            }
            let rel = ke_max / ke_med - 1.0;
            v.push(check(
                "KE max",
                rel,
                format!("{ke_max:.4} J ({:+.1}%)", 100.0 * rel),
                format!(
                    "within ±{:.0}% of the median {ke_med:.4} J",
                    100.0 * tol.ke_median
                ),
                rel.abs() <= tol.ke_median,
            ));
            v.push(check(
                "escaped",
                *escaped as f64,
                escaped.to_string(),
                "= 0".into(),
                *escaped == 0,
            ));
            v
        }
        Some(Figures::Spheric {
            arrival,
            arrival_measured,
            impulse,
            impulse_measured,
            top_min,
        }) => {
            let m = arrival_measured.unwrap_or(f64::NAN);
            let d = arrival.map_or(f64::NAN, |a| a - m);
            let rel = impulse / impulse_measured - 1.0;
            vec![
                judged(
                    check(
                        "P1 arrival",
                        d,
                        arrival.map_or("none".into(), |a| format!("{a:.3} s ({:+.0} ms)", 1e3 * d)),
                        format!("within ±{:.0} ms of {m:.3} s", 1e3 * tol.arrival),
                        d.abs() <= tol.arrival,
                    ),
                    tol.arrival,
                ),
                judged(
                    check(
                        "P1 impulse",
                        rel,
                        format!("{impulse:.0} Pa·s ({:+.1}%)", 100.0 * rel),
                        format!(
                            "within ±{:.0}% of {impulse_measured:.0} Pa·s",
                            100.0 * tol.impulse
                        ),
                        rel.abs() <= tol.impulse,
                    ),
                    tol.impulse,
                ),
                judged(
                    check(
                        "box top min",
                        *top_min,
                        format!("{:.2} kPa", top_min / 1e3),
                        format!("≥ {} kPa", tol.top / 1e3),
                        *top_min >= tol.top,
                    ),
                    tol.top,
                ),
            ]
        }
        Some(Figures::Blob { momentum, energy }) => vec![
            check(
                "momentum drift",
                *momentum,
                format!("{momentum:.2e}"),
                format!("< {:.0e}", tol.momentum),
                *momentum < tol.momentum,
            ),
            Figure {
                name: "energy drift".into(),
                value: energy.is_finite().then_some(*energy),
                shown: format!("{energy:.2e}"),
                tolerance: String::new(),
                pass: None,
            },
        ],
    }
}

/// The commit of the working tree (`git rev-parse --short HEAD`, `+dirty` with changes to
/// tracked files), or `unknown`.
pub fn commit() -> String {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    match git(&["rev-parse", "--short", "HEAD"]) {
        Some(c) => {
            let dirty = git(&["status", "--porcelain", "--untracked-files=no"])
                .is_some_and(|s| !s.is_empty());
            if dirty { format!("{c}+dirty") } else { c }
        }
        None => "unknown".into(),
    }
}

/// "N rows pass, M fail".
pub fn summary(rows: &[RowResult]) -> String {
    let pass = rows.iter().filter(|r| r.pass).count();
    format!("validate: {pass} rows pass, {} fail", rows.len() - pass)
}

fn verdict(pass: bool) -> &'static str {
    if pass { "PASS" } else { "FAIL" }
}

/// The Markdown report: the summary table, one table per case, the failures.
pub fn markdown(m: &Matrix, threads: usize, tier: &Tier) -> String {
    let mut md = String::from(
        "# Validation matrix: every combination the panel offers\n\n[← results](README.md)\n\n",
    );
    md += &format!(
        "`{}`\n\nCommit {}; {}; {threads} thread(s); tier `{}` (still tank at {} m over {}–{} s, \
         dam break at {} to {} s, SPHERIC test 2 at {} m to {} s, the free blob {} steps).\n\n",
        m.command,
        m.commit,
        m.machine,
        m.tier,
        tier.still_spacing,
        tier.still_from,
        tier.still_end,
        tier.dam_spacing
            .map_or("a/16".to_string(), |d| format!("{d} m")),
        tier.dam_end,
        tier.spheric_spacing,
        tier.spheric_end,
        tier.blob_steps,
    );
    md += "Each row is run with every matrix key given (the row's value, else the registry's \
           default), so a row is the same combination on every scene; the SPHERIC scene's own \
           `zhang2017` and free slip are overridden like the rest. The kinetic energy is judged \
           against the median of the rows run. A run that errors, panics or blows up fails its \
           case with the reason.\n\n";
    md += &format!("**{}.**\n\n", summary(&m.rows));
    let cases: Vec<String> = {
        let mut v: Vec<String> = Vec::new();
        for r in &m.rows {
            for c in &r.cases {
                if !v.contains(&c.case) {
                    v.push(c.case.clone());
                }
            }
        }
        v
    };
    let mut head = vec!["row".to_string(), "overrides".to_string()];
    head.extend(cases.iter().cloned());
    head.push("verdict".into());
    head.push("wall (s)".into());
    let h: Vec<&str> = head.iter().map(String::as_str).collect();
    let mut t = Table::new(&h);
    for r in &m.rows {
        let mut cells = vec![format!("`{}`", r.row), r.overrides.clone()];
        for c in &cases {
            cells.push(
                r.cases
                    .iter()
                    .find(|x| &x.case == c)
                    .map_or("–".into(), |x| verdict(x.pass).to_string()),
            );
        }
        cells.push(verdict(r.pass).into());
        cells.push(format!(
            "{:.0}",
            r.cases.iter().map(|c| c.wall_s).sum::<f64>()
        ));
        t.row(cells);
    }
    md += &t.markdown();
    for case in &cases {
        md += &format!("\n## {case}\n\n");
        let mut names: Vec<(String, String)> = Vec::new();
        for r in &m.rows {
            for c in r.cases.iter().filter(|c| &c.case == case) {
                for f in &c.figures {
                    if !names.iter().any(|(n, _)| n == &f.name) {
                        names.push((f.name.clone(), f.tolerance.clone()));
                    }
                }
            }
        }
        let mut head = vec!["row".to_string()];
        head.extend(names.iter().map(|(n, tol)| {
            if tol.is_empty() {
                format!("{n} (stated)")
            } else {
                format!("{n} ({tol})")
            }
        }));
        head.extend(["steps", "wall (s)", "verdict"].map(String::from));
        let h: Vec<&str> = head.iter().map(String::as_str).collect();
        let mut t = Table::new(&h);
        for r in &m.rows {
            for c in r.cases.iter().filter(|c| &c.case == case) {
                let mut cells = vec![format!("`{}`", r.row)];
                for (n, _) in &names {
                    cells.push(
                        c.figures
                            .iter()
                            .find(|f| &f.name == n)
                            .map_or("–".into(), |f| match f.pass {
                                Some(true) => f.shown.clone(),
                                Some(false) => format!("**{}** ✗", f.shown),
                                None => f.shown.clone(),
                            }),
                    );
                }
                cells.push(c.steps.to_string());
                cells.push(format!("{:.1}", c.wall_s));
                cells.push(match &c.failure {
                    Some(f) => format!("FAIL: {}", f.replace('|', "/")),
                    None => verdict(c.pass).into(),
                });
                t.row(cells);
            }
        }
        md += &t.markdown();
    }
    let failing: Vec<String> = m
        .rows
        .iter()
        .filter_map(|r| {
            let f: Vec<String> = r
                .cases
                .iter()
                .filter(|c| !c.pass)
                .map(|c| {
                    let single = RowResult {
                        cases: vec![c.clone()],
                        ..RowResult::default()
                    };
                    single.first_failure().unwrap_or_else(|| c.case.clone())
                })
                .collect();
            (!f.is_empty()).then(|| format!("- `{}`: {}", r.row, f.join("; ")))
        })
        .collect();
    if !failing.is_empty() {
        md += "\n## What fails\n\n";
        md += &failing.join("\n");
        md.push('\n');
    }
    md
}

/// Write `OUT/validate.md` and `OUT/validate/matrix.json`; return the Markdown.
pub fn write(m: &Matrix, threads: usize, tier: &Tier, out: &Path) -> Result<String, String> {
    let dir = out.join("validate");
    std::fs::create_dir_all(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let md = markdown(m, threads, tier);
    let w = |p: PathBuf, text: &str| {
        std::fs::write(&p, text).map_err(|e| format!("cannot write {}: {e}", p.display()))
    };
    w(out.join("validate.md"), &md)?;
    let mut json = serde_json::to_string_pretty(m).expect("the matrix serialises");
    json.push('\n');
    w(dir.join("matrix.json"), &json)?;
    Ok(md)
}

/// The matrix of these runs, with the command line, commit and machine.
pub fn matrix(runs: &[RowRun], tol: &Tolerances, tier: &Tier, command: String) -> Matrix {
    Matrix {
        commit: commit(),
        command,
        machine: machine(),
        tier: tier.name.into(),
        rows: evaluate(runs, tol),
    }
}
