//! `sphlab bench still`: hydrostatic accuracy over time. The still tank at several spacings,
//! for each neighbour method and density-diffusion form: how far the floor pressure strays
//! from ρ0·g·d over the run, during the start-up transient and after it.

use super::machine;
use crate::driver::{Control, End, Series};
use crate::neighbors::Method;
use crate::report::plot::{self, Line, Scale};
use crate::report::table::Table;
use crate::scenario::Scenario;
use crate::solver::Solver;
use crate::sph::DensityDiffusion;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// The matrix of `bench still`.
#[derive(Clone, Debug)]
pub struct StillPlan {
    /// Particle spacings (m).
    pub spacings: Vec<f32>,
    /// Neighbour methods.
    pub methods: Vec<Method>,
    /// Density-diffusion forms.
    pub forms: Vec<DensityDiffusion>,
    /// Simulated time of each run (s).
    pub end: f64,
    /// The start-up transient: deviations are reported before and after this time (s).
    pub settle: f64,
    /// Where runs are kept, to skip the finished and resume a cut one (`None`: run all).
    pub store: Option<super::store::RunStore>,
}

/// One run's floor pressure against ρ0·g·d.
#[derive(Clone, Debug)]
pub struct StillResult {
    /// Spacing (m).
    pub spacing: f32,
    /// Method.
    pub method: Method,
    /// Density-diffusion form.
    pub form: DensityDiffusion,
    /// ρ0·g·d (Pa).
    pub expected: f64,
    /// Largest |p/ρ0gd − 1| before `settle`.
    pub early: f64,
    /// Largest |p/ρ0gd − 1| from `settle` on.
    pub settled: f64,
    /// p/ρ0gd at the end.
    pub last: f64,
    /// Steps and wall time (s).
    pub steps: u64,
    /// Wall time (s).
    pub wall: f64,
    /// (t, p/ρ0gd).
    pub curve: Vec<(f64, f64)>,
    /// The blow-up, if the run did not complete.
    pub failure: Option<String>,
}

/// ρ0·g·d (Pa, d the solver's fluid height) and the floor pressure over it, (t, p/ρ0gd), from
/// a run's `floor_pressure` series.
pub fn floor_curve(
    s: &Scenario,
    solver: &Solver,
    series: &Series,
) -> Result<(f64, Vec<(f64, f64)>), String> {
    let g = solver.params.gravity.length() as f64;
    let expected = s.fluid.density as f64 * g * solver.fluid_height as f64;
    let p = series
        .get("floor_pressure")
        .ok_or("the scenario needs a pressure probe named `floor_pressure` on the floor")?;
    let curve = series
        .time
        .iter()
        .zip(p)
        .map(|(&t, &v)| (t, v / expected))
        .collect();
    Ok((expected, curve))
}

/// Run the matrix on `base` (a still tank with a `floor_pressure` probe on the floor); write
/// `still.{csv,md}` and `still.png`; return the Markdown.
pub fn run(
    base: &Scenario,
    plan: &StillPlan,
    threads: usize,
    out: &Path,
) -> Result<String, String> {
    if !base.probes.iter().any(|p| p.name() == "floor_pressure") {
        return Err(format!(
            "scenario `{}` needs a pressure probe named `floor_pressure` on the floor",
            base.name
        ));
    }
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let mut results = Vec::new();
    for &dx in &plan.spacings {
        for &method in &plan.methods {
            for &form in &plan.forms {
                let mut s = base.clone();
                s.spacing = dx;
                s.neighbors.method = method;
                s.sph.density_diffusion = form;
                let ctl = Control {
                    end: End::Time(plan.end),
                    sample_interval: 0.01,
                    stop: Arc::new(AtomicBool::new(false)),
                };
                let label = format!("{dx}-{}-{}", method.name(), form.name());
                let make = || Solver::new(s.setup());
                let f = super::store::run(plan.store.as_ref(), &label, &s, make, &ctl, &mut [])?;
                let (solver, series, o, wall) = (f.solver, f.series, f.outcome, f.wall);
                let (expected, curve) = floor_curve(&s, &solver, &series)?;
                let dev = |keep: &dyn Fn(f64) -> bool| {
                    curve
                        .iter()
                        .filter(|(t, _)| keep(*t))
                        .map(|(_, v)| (v - 1.0).abs())
                        .fold(0.0, f64::max)
                };
                let r = StillResult {
                    spacing: dx,
                    method,
                    form,
                    expected,
                    early: dev(&|t| t < plan.settle),
                    settled: dev(&|t| t >= plan.settle),
                    last: curve.last().map_or(f64::NAN, |c| c.1),
                    steps: solver.step,
                    wall,
                    curve,
                    failure: o.blew_up.map(|b| b.to_string()),
                };
                eprintln!(
                    "bench still: dx {dx} {} {}: within {:.2}% from {} s on ({:.2}% before), {:.4} at the end; {} steps, {wall:.0} s",
                    method.name(),
                    form.name(),
                    100.0 * r.settled,
                    plan.settle,
                    100.0 * r.early,
                    r.last,
                    r.steps
                );
                results.push(r);
            }
        }
    }
    let mut t = Table::new(&[
        "spacing_m",
        "method",
        "density_diffusion",
        "rho0_g_d_Pa",
        "max_dev_pct_before_settle",
        "max_dev_pct_after_settle",
        "p_over_rho0gd_at_end",
        "steps",
        "wall_s",
        "outcome",
    ]);
    for r in &results {
        t.row(vec![
            r.spacing.to_string(),
            r.method.name().into(),
            r.form.name().into(),
            format!("{:.1}", r.expected),
            format!("{:.2}", 100.0 * r.early),
            format!("{:.2}", 100.0 * r.settled),
            format!("{:.4}", r.last),
            r.steps.to_string(),
            format!("{:.0}", r.wall),
            r.failure
                .clone()
                .map_or("completed".into(), |f| f.replace(',', ";")),
        ]);
    }
    t.write(out, "still").map_err(|e| e.to_string())?;
    plot::lines(
        &out.join("still.png"),
        "still tank: floor pressure over rho0 g d",
        "time (s)",
        "p_floor / (rho0 g d)",
        &results
            .iter()
            .map(|r| Line {
                label: format!("dx {} {} {}", r.spacing, r.method.name(), r.form.name()),
                points: r.curve.clone(),
                markers: false,
            })
            .collect::<Vec<_>>(),
        Scale::Linear,
    )?;
    let md = format!(
        "# bench still: {} floor pressure against ρ0·g·d\n\nMachine: {}; {threads} thread(s); each run {} s, \
         deviations before and after t = {} s (the start-up transient).\n\n{}\n",
        base.name,
        machine(),
        plan.end,
        plan.settle,
        t.markdown()
    );
    std::fs::write(out.join("still.md"), &md).map_err(|e| e.to_string())?;
    Ok(md)
}
