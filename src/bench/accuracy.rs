//! `sphlab bench accuracy`: the dam break against Martin & Moyce (1952), n² = 2, at several
//! resolutions for methods A, B and C: wall time against error, and the kinetic-energy
//! curves of the methods (paper Fig. 4).
//!
//! Surge front Z = x/a against T = t·√(2g/a); residual column height H = h/(2a) against
//! τ = t·√(g/a). Errors are RMS and max over the table's points, the simulation linearly
//! interpolated. The release instant of the experiment is uncertain, so a time shift of the
//! simulation is also fitted (on Z, applied to both) and the errors are reported with and
//! without it.
//!
//! Self-convergence: each run's curves (front, column height, kinetic energy, floor
//! pressure) are also compared with the finest run of the same variant, and the observed
//! order of convergence is taken between successive resolutions.

use super::{VARIANTS, Variant, configure, machine};
use crate::driver::{Control, End, Series};
use crate::report::plot::{self, Line, Scale};
use crate::report::table::Table;
use crate::scenario::Scenario;
use crate::solver::Solver;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// The Martin & Moyce data shipped with sphlab.
pub const MARTIN_MOYCE: &str = include_str!("../../benches/data/martin_moyce_1952.csv");

/// Experimental points: surge front (T, Z) and column height (τ, H).
#[derive(Clone, Debug, Default)]
pub struct Reference {
    /// (T, Z).
    pub front: Vec<(f64, f64)>,
    /// (τ, H).
    pub height: Vec<(f64, f64)>,
}

/// Parse the reference CSV (`series,T,value`, `#` comments).
pub fn reference(text: &str) -> Result<Reference, String> {
    let mut r = Reference::default();
    for (k, line) in text.lines().enumerate() {
        let l = line.trim();
        if l.is_empty() || l.starts_with('#') || l.starts_with("series") {
            continue;
        }
        let f: Vec<&str> = l.split(',').collect();
        let num = |s: &str| {
            s.trim()
                .parse::<f64>()
                .map_err(|e| format!("reference line {}: {e}", k + 1))
        };
        if f.len() != 3 {
            return Err(format!("reference line {}: expected series,T,value", k + 1));
        }
        let p = (num(f[1])?, num(f[2])?);
        match f[0] {
            "surge_front" => r.front.push(p),
            "column_height" => r.height.push(p),
            other => {
                return Err(format!(
                    "reference line {}: unknown series `{other}`",
                    k + 1
                ));
            }
        }
    }
    Ok(r)
}

/// Linear interpolation of a sampled curve (None outside it).
pub fn interp(x: &[f64], y: &[f64], at: f64) -> Option<f64> {
    let k = x.partition_point(|&v| v < at);
    if k == 0 || k >= x.len() {
        return (k < x.len() && x[k] == at).then(|| y[k]);
    }
    let w = (at - x[k - 1]) / (x[k] - x[k - 1]).max(1e-300);
    Some(y[k - 1] + w * (y[k] - y[k - 1]))
}

/// RMS and max absolute difference between a curve and reference points, the curve's
/// abscissa shifted by `shift`; points outside the curve are skipped.
pub fn errors(x: &[f64], y: &[f64], refs: &[(f64, f64)], shift: f64) -> (f64, f64, usize) {
    let mut sum = 0.0;
    let mut max: f64 = 0.0;
    let mut n = 0;
    for &(t, v) in refs {
        if let Some(s) = interp(x, y, t + shift) {
            let d = (s - v).abs();
            sum += d * d;
            max = max.max(d);
            n += 1;
        }
    }
    ((sum / n.max(1) as f64).sqrt(), max, n)
}

/// Nondimensional curves of a run: (T, Z) and (τ, H).
pub struct Curves {
    /// T = t·√(2g/a).
    pub big_t: Vec<f64>,
    /// Z = x/a.
    pub z: Vec<f64>,
    /// τ = t·√(g/a).
    pub tau: Vec<f64>,
    /// H = h/(2a).
    pub h: Vec<f64>,
}

/// Width `a` of the column: the first block's extent along x.
pub fn column_width(s: &Scenario) -> f64 {
    s.blocks
        .first()
        .map(|b| (b.max[0] - b.min[0]) as f64)
        .unwrap_or(1.0)
}

/// The curves from a run's series (probes `surge_front` and `column_height`).
pub fn curves(s: &Scenario, series: &Series) -> Result<Curves, String> {
    let a = column_width(s);
    let g = (s.gravity.iter().map(|x| x * x).sum::<f32>() as f64).sqrt();
    let front = series
        .get("surge_front")
        .ok_or("the scenario needs a `surge_front` probe")?;
    let height = series
        .get("column_height")
        .ok_or("the scenario needs a `column_height` probe")?;
    Ok(Curves {
        big_t: series
            .time
            .iter()
            .map(|t| t * (2.0 * g / a).sqrt())
            .collect(),
        z: front.iter().map(|x| x / a).collect(),
        tau: series.time.iter().map(|t| t * (g / a).sqrt()).collect(),
        h: height.iter().map(|x| x / (2.0 * a)).collect(),
    })
}

/// The shift of T (in units of T) minimising the RMS error of Z, searched over ±0.6.
pub fn best_shift(c: &Curves, r: &Reference) -> f64 {
    let mut best = (f64::INFINITY, 0.0);
    for k in -60..=60 {
        let s = k as f64 * 0.01;
        let (rms, _, n) = errors(&c.big_t, &c.z, &r.front, s);
        if n == r.front.len() && rms < best.0 {
            best = (rms, s);
        }
    }
    best.1
}

/// The fitted shift of T and the RMS error of Z with it (in units of a): the "shifted front"
/// measure of the accuracy study and of the validation matrix.
pub fn shifted_front_error(c: &Curves, r: &Reference) -> (f64, f64) {
    let shift = best_shift(c, r);
    (shift, errors(&c.big_t, &c.z, &r.front, shift).0)
}

/// One run's result.
pub struct RunResult {
    /// Variant.
    pub variant: Variant,
    /// Particles across the column width.
    pub resolution: usize,
    /// Fluid particles.
    pub particles: usize,
    /// Steps.
    pub steps: u64,
    /// Fluid particles that leaked through a wall.
    pub escaped: usize,
    /// Wall time (s).
    pub wall: f64,
    /// (RMS, max) of Z and of H without shift.
    pub err: [(f64, f64); 2],
    /// Fitted shift of T, and (RMS, max) of Z and H with it.
    pub shift: f64,
    /// Errors with the shift.
    pub err_shifted: [(f64, f64); 2],
    /// Kinetic energy series (t, KE).
    pub ke: Vec<(f64, f64)>,
    /// The run's curves for the self-convergence errors.
    pub curves: SelfCurves,
    /// RMS difference from the finest run of the variant: Z, H, KE/KE_max, p/(ρ0·g·2a);
    /// `None` for the finest run itself.
    pub self_err: Option<[f64; 4]>,
    /// `None` when the run completed; else the blow-up that stopped it (the errors are
    /// then over the reference points before it, counted in `compared`).
    pub stopped: Option<String>,
    /// Reference points compared (Z, H) and available (Z, H).
    pub compared: [(usize, usize); 2],
}

/// Run the matrix and write `accuracy.{csv,md}`, `pareto.png`, `fronts.png`, `energy.png`.
pub fn run(
    base: &Scenario,
    resolutions: &[usize],
    variants: &[Variant],
    threads: usize,
    out: &Path,
    store: Option<&super::store::RunStore>,
) -> Result<String, String> {
    let mut resolutions = resolutions.to_vec();
    resolutions.sort_unstable();
    resolutions.dedup();
    let resolutions = &resolutions[..];
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let refs = reference(MARTIN_MOYCE)?;
    let a = column_width(base);
    let g = (base.gravity.iter().map(|x| x * x).sum::<f32>() as f64).sqrt();
    let t_front = refs.front.iter().map(|p| p.0).fold(0.0, f64::max) / (2.0 * g / a).sqrt();
    let t_height = refs.height.iter().map(|p| p.0).fold(0.0, f64::max) / (g / a).sqrt();
    let end = 1.1 * t_front.max(t_height) + 0.02;
    let mut results = Vec::new();
    let mut front_lines = Vec::new();
    for &res in resolutions {
        for v in variants {
            let mut s = configure(base, v, base.neighbors.count, 0.0);
            s.neighbors.rcut = None; // matched to N by eq. (2) at each resolution
            s.spacing = (a / res as f64) as f32;
            s.output.sample_interval = end / 400.0;
            let ctl = Control {
                end: End::Time(end),
                sample_interval: end / 400.0,
                stop: Arc::new(AtomicBool::new(false)),
            };
            let label = format!("a{res}-{}", v.label);
            let f = super::store::run(store, &label, &s, || Solver::new(s.setup()), &ctl, &mut [])?;
            let (solver, series, o, wall) = (f.solver, f.series, f.outcome, f.wall);
            // A blow-up is a result, not an error: it is reported in the table, and the
            // errors are taken over the reference points the run reached.
            let stopped = o.blew_up.map(|b| {
                eprintln!("bench accuracy: a/{res} {}: {b}", v.label);
                format!(
                    "blew up at t = {:.3} s: {} = {:.3} (limit {})",
                    b.time, b.quantity, b.value, b.limit
                )
            });
            let c = curves(&s, &series)?;
            let ez = errors(&c.big_t, &c.z, &refs.front, 0.0);
            let eh = errors(&c.tau, &c.h, &refs.height, 0.0);
            let (shift, _) = shifted_front_error(&c, &refs);
            let ezs = errors(&c.big_t, &c.z, &refs.front, shift);
            let ehs = errors(&c.tau, &c.h, &refs.height, shift / 2f64.sqrt());
            eprintln!(
                "bench accuracy: a/{res} {}: {} particles, {} steps, {wall:.1} s; Z rms {:.3}, H rms {:.3}; shift {shift:+.2}: Z rms {:.3}",
                v.label, solver.particles.n_fluid, solver.step, ez.0, eh.0, ezs.0
            );
            if res == *resolutions.last().unwrap() {
                front_lines.push(Line {
                    label: format!("{} a/{res}", v.describe()),
                    points: c.big_t.iter().copied().zip(c.z.iter().copied()).collect(),
                    markers: false,
                });
            }
            results.push(RunResult {
                variant: *v,
                resolution: res,
                particles: solver.particles.n_fluid,
                steps: solver.step,
                escaped: solver.escaped,
                wall,
                err: [(ez.0, ez.1), (eh.0, eh.1)],
                shift,
                err_shifted: [(ezs.0, ezs.1), (ehs.0, ehs.1)],
                stopped,
                compared: [(ez.2, refs.front.len()), (eh.2, refs.height.len())],
                ke: series
                    .time
                    .iter()
                    .copied()
                    .zip(series.get("kinetic_energy").unwrap().iter().copied())
                    .collect(),
                curves: SelfCurves::of(&s, &series, &c),
                self_err: None,
            });
        }
    }
    let finest = *resolutions.last().unwrap();
    for v in variants {
        let Some(fi) = results
            .iter()
            .position(|r| r.variant == *v && r.resolution == finest)
        else {
            continue;
        };
        let reference = results[fi].curves.clone();
        // The front and the column height over the experiment's window (the front runs
        // along the floor until T = 3.33, before it reaches the far wall), the energy and the
        // floor pressure over the whole run.
        let window = [
            refs.front.iter().map(|p| p.0).fold(0.0, f64::max),
            refs.height.iter().map(|p| p.0).fold(0.0, f64::max),
            f64::INFINITY,
            f64::INFINITY,
        ];
        for r in results.iter_mut() {
            if r.variant == *v && r.resolution != finest {
                r.self_err = Some(r.curves.difference(&reference, window));
            }
        }
    }
    let mut t = Table::new(&[
        "resolution (a/dx)",
        "variant",
        "particles",
        "steps",
        "wall_s",
        "Z_rms",
        "Z_max",
        "H_rms",
        "H_max",
        "shift_T",
        "Z_rms_shifted",
        "H_rms_shifted",
        "points compared (Z, H)",
        "leaked",
        "ended",
    ]);
    for r in &results {
        t.row(vec![
            r.resolution.to_string(),
            r.variant.label.into(),
            r.particles.to_string(),
            r.steps.to_string(),
            format!("{:.1}", r.wall),
            format!("{:.3}", r.err[0].0),
            format!("{:.3}", r.err[0].1),
            format!("{:.3}", r.err[1].0),
            format!("{:.3}", r.err[1].1),
            format!("{:+.2}", r.shift),
            format!("{:.3}", r.err_shifted[0].0),
            format!("{:.3}", r.err_shifted[1].0),
            format!(
                "{}/{}, {}/{}",
                r.compared[0].0, r.compared[0].1, r.compared[1].0, r.compared[1].1
            ),
            r.escaped.to_string(),
            r.stopped.clone().unwrap_or_else(|| "completed".into()),
        ]);
    }
    t.write(out, "accuracy").map_err(|e| e.to_string())?;
    let pts: Vec<ParetoPoint> = results
        .iter()
        .map(|r| ParetoPoint {
            variant: r.variant.label.to_string(),
            wall: r.wall,
            err: r.err[0].0,
            err_shifted: r.err_shifted[0].0,
        })
        .collect();
    pareto_plot(&pts, &out.join("pareto.png"))?;
    front_lines.push(Line {
        label: "Martin & Moyce (1952)".into(),
        points: refs.front.clone(),
        markers: true,
    });
    plot::lines(
        &out.join("fronts.png"),
        "surge front Z = x/a against T = t·sqrt(2g/a)",
        "T",
        "Z",
        &front_lines,
        Scale::Linear,
    )?;
    // Fig. 4: kinetic energy of the methods at the finest resolution.
    let fin: Vec<&RunResult> = results.iter().filter(|r| r.resolution == finest).collect();
    let a_ke = &fin[0].ke;
    let scale = a_ke.iter().map(|p| p.1).fold(0.0, f64::max).max(1e-300);
    let mut diffs = Vec::new();
    for r in &fin[1..] {
        let d =
            r.ke.iter()
                .zip(a_ke)
                .map(|(b, a)| (b.1 - a.1).abs() / scale)
                .fold(0.0, f64::max);
        diffs.push((r.variant.label, fin[0].variant.label, d));
    }
    plot::lines(
        &out.join("energy.png"),
        &format!("kinetic energy, dam break a/{finest} (paper Fig. 4)"),
        "time (s)",
        "kinetic energy (J)",
        &fin.iter()
            .map(|r| Line {
                label: r.variant.describe(),
                points: r.ke.clone(),
                markers: false,
            })
            .collect::<Vec<_>>(),
        Scale::Linear,
    )?;
    let mut md = format!(
        "# bench accuracy: {} against Martin & Moyce (1952)\n\nMachine: {}; {threads} thread(s); runs to t = {end:.3} s. \
         Errors are RMS/max over the table's points; `shift_T` is the fitted time shift of the simulation (in T units) and \
         the `_shifted` columns the errors with it.\n\n{}\n",
        base.name,
        machine(),
        t.markdown()
    );
    for (l, first, d) in &diffs {
        md += &format!(
            "Kinetic energy, largest difference of {l} from {first} (relative to {first}'s maximum) at a/{finest}: {:.2}%\n\n",
            100.0 * d
        );
    }
    md += &convergence_report(&results, variants, out)?;
    std::fs::write(out.join("accuracy.md"), &md).map_err(|e| e.to_string())?;
    Ok(md)
}

/// The self-convergence table (`convergence.{csv,md}`), its plot (`convergence.png`) and
/// the Pareto plot of wall time against the self-convergence error of the front
/// (`pareto_self.png`); returns the Markdown section.
fn convergence_report(
    results: &[RunResult],
    variants: &[Variant],
    out: &Path,
) -> Result<String, String> {
    const NAMES: [&str; 4] = ["Z", "H", "KE", "p_floor"];
    let mut t = Table::new(&[
        "variant",
        "resolution (a/dx)",
        "wall_s",
        "Z_self_rms",
        "order_Z",
        "H_self_rms",
        "order_H",
        "KE_self_rms",
        "order_KE",
        "p_self_rms",
        "order_p",
    ]);
    let mut conv_lines = Vec::new();
    let mut pareto = Vec::new();
    for v in variants {
        let runs: Vec<&RunResult> = results
            .iter()
            .filter(|r| r.variant == *v && r.self_err.is_some())
            .collect();
        for (k, r) in runs.iter().enumerate() {
            let e = r.self_err.unwrap();
            let order = |q: usize| -> String {
                runs.get(k + 1)
                    .map(|n| {
                        observed_order(e[q], n.self_err.unwrap()[q], r.resolution, n.resolution)
                    })
                    .map_or("".into(), |p| format!("{p:.2}"))
            };
            t.row(vec![
                v.label.into(),
                r.resolution.to_string(),
                format!("{:.1}", r.wall),
                format!("{:.4}", e[0]),
                order(0),
                format!("{:.4}", e[1]),
                order(1),
                format!("{:.4}", e[2]),
                order(2),
                format!("{:.4}", e[3]),
                order(3),
            ]);
        }
        for (q, name) in NAMES.iter().enumerate() {
            conv_lines.push(Line {
                label: format!("{} {name}", v.label),
                points: runs
                    .iter()
                    .map(|r| (r.resolution as f64, r.self_err.unwrap()[q]))
                    .collect(),
                markers: true,
            });
        }
        pareto.push(Line {
            label: format!("{}, front against the finest run", v.describe()),
            points: runs
                .iter()
                .map(|r| (r.wall, r.self_err.unwrap()[0]))
                .collect(),
            markers: true,
        });
        pareto.push(Line {
            label: format!("{}, front against Martin & Moyce (shifted)", v.describe()),
            points: results
                .iter()
                .filter(|r| r.variant == *v)
                .map(|r| (r.wall, r.err_shifted[0].0))
                .collect(),
            markers: true,
        });
    }
    if t.is_empty() {
        return Ok(String::from(
            "Self-convergence needs at least two resolutions.\n",
        ));
    }
    t.write(out, "convergence").map_err(|e| e.to_string())?;
    convergence_plots(&conv_lines, &pareto, out)?;
    Ok(format!(
        "## Self-convergence\n\nRMS difference of each run's curves from the finest run of its variant over the \
         finest run's samples: surge front Z(T) and column height H(τ) over the experiment's window (T ≤ 3.33, τ ≤ 7.4: \
         the front runs along the floor, before it reaches the far wall), kinetic energy over the finest run's maximum and \
         floor pressure over ρ0·g·2a over the whole run; `order_*` is the observed order ln(e_k/e_k+1)/ln(r_k+1/r_k) between a \
         resolution and the next.\n\n{}\n",
        t.markdown()
    ))
}

/// Draw `convergence.png` (self-convergence errors against resolution) and
/// `pareto_self.png` (wall time against the front's errors).
fn convergence_plots(conv: &[Line], pareto: &[Line], out: &Path) -> Result<(), String> {
    plot::lines(
        &out.join("convergence.png"),
        "self-convergence: RMS difference from the finest run",
        "resolution a/dx",
        "RMS difference (Z, H, KE/KE_max, p/(rho0 g 2a))",
        conv,
        Scale::LogLog,
    )?;
    plot::lines(
        &out.join("pareto_self.png"),
        "dam break: wall time against front error",
        "wall time (s)",
        "RMS error of Z = x/a",
        pareto,
        Scale::LogLog,
    )
}

/// Redraw `convergence.png` and `pareto_self.png` from the `convergence.csv` and
/// `accuracy.csv` in `dir` (of one run, or rows of several runs appended to each other).
fn replot_convergence(dir: &Path) -> Result<(), String> {
    let read = |name: &str| -> Result<Vec<Vec<String>>, String> {
        let path = dir.join(name);
        let text = std::fs::read_to_string(&path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        Ok(text
            .lines()
            .filter(|l| !l.trim().is_empty())
            .map(|l| l.split(',').map(|c| c.trim().to_string()).collect())
            .collect())
    };
    let conv = read("convergence.csv")?;
    let acc = read("accuracy.csv")?;
    let col = |rows: &[Vec<String>], name: &str| {
        rows.first()
            .and_then(|h| h.iter().position(|c| c == name))
            .ok_or_else(|| format!("{}: no column `{name}`", dir.display()))
    };
    let num = |row: &[String], c: usize| row.get(c).and_then(|v| v.parse::<f64>().ok());
    let (cv, cr, cw) = (
        col(&conv, "variant")?,
        col(&conv, "resolution (a/dx)")?,
        col(&conv, "wall_s")?,
    );
    const COLS: [(&str, &str); 4] = [
        ("Z_self_rms", "Z"),
        ("H_self_rms", "H"),
        ("KE_self_rms", "KE"),
        ("p_self_rms", "p_floor"),
    ];
    let (av, aw, az) = (
        col(&acc, "variant")?,
        col(&acc, "wall_s")?,
        col(&acc, "Z_rms_shifted")?,
    );
    let (mut lines, mut pareto) = (Vec::new(), Vec::new());
    for v in &VARIANTS {
        let rows: Vec<&Vec<String>> = conv.iter().skip(1).filter(|r| r[cv] == v.label).collect();
        if rows.is_empty() {
            continue;
        }
        for (name, short) in COLS {
            let c = col(&conv, name)?;
            lines.push(Line {
                label: format!("{} {short}", v.label),
                points: rows
                    .iter()
                    .filter_map(|r| Some((num(r, cr)?, num(r, c)?)))
                    .collect(),
                markers: true,
            });
        }
        pareto.push(Line {
            label: format!("{}, front against the finest run", v.describe()),
            points: rows
                .iter()
                .filter_map(|r| Some((num(r, cw)?, num(r, col(&conv, "Z_self_rms").ok()?)?)))
                .collect(),
            markers: true,
        });
        pareto.push(Line {
            label: format!("{}, front against Martin & Moyce (shifted)", v.describe()),
            points: acc
                .iter()
                .skip(1)
                .filter(|r| r[av] == v.label)
                .filter_map(|r| Some((num(r, aw)?, num(r, az)?)))
                .collect(),
            markers: true,
        });
    }
    convergence_plots(&lines, &pareto, dir)
}

/// Observed order of convergence between errors `e1` at resolution `r1` and `e2` at `r2`.
pub fn observed_order(e1: f64, e2: f64, r1: usize, r2: usize) -> f64 {
    (e1 / e2).ln() / (r2 as f64 / r1 as f64).ln()
}

/// A run's curves on its own sample times: (T, Z), (τ, H), (t, KE), (t, p_floor/(ρ0 g 2a)).
#[derive(Clone, Debug, Default)]
pub struct SelfCurves {
    /// (abscissa, value) of Z, H, KE and the floor pressure.
    pub series: [(Vec<f64>, Vec<f64>); 4],
}

impl SelfCurves {
    fn of(s: &Scenario, series: &Series, c: &Curves) -> SelfCurves {
        let a = column_width(s);
        let g = (s.gravity.iter().map(|x| x * x).sum::<f32>() as f64).sqrt();
        let p_scale = s.fluid.density as f64 * g * 2.0 * a;
        let ke = series.get("kinetic_energy").unwrap_or(&[]).to_vec();
        let p = series
            .get("floor_pressure")
            .map(|p| p.iter().map(|v| v / p_scale).collect())
            .unwrap_or_default();
        SelfCurves {
            series: [
                (c.big_t.clone(), c.z.clone()),
                (c.tau.clone(), c.h.clone()),
                (series.time.clone(), ke),
                (series.time.clone(), p),
            ],
        }
    }

    /// RMS difference of each curve from `fine`'s, at `fine`'s sample points within both
    /// runs and up to `until[q]` on the curve's abscissa; the kinetic energy relative to
    /// `fine`'s largest.
    pub fn difference(&self, fine: &SelfCurves, until: [f64; 4]) -> [f64; 4] {
        let mut e = [f64::NAN; 4];
        for q in 0..4 {
            let (fx, fy) = &fine.series[q];
            let (x, y) = &self.series[q];
            let scale = if q == 2 {
                fy.iter().cloned().fold(0.0, f64::max).max(1e-300)
            } else {
                1.0
            };
            let (mut sum, mut n) = (0.0, 0usize);
            for (&t, &v) in fx.iter().zip(fy).filter(|(t, _)| **t <= until[q]) {
                if let Some(s) = interp(x, y, t) {
                    sum += ((s - v) / scale).powi(2);
                    n += 1;
                }
            }
            if n > 0 {
                e[q] = (sum / n as f64).sqrt();
            }
        }
        e
    }
}

/// One run on the Pareto plot.
#[derive(Clone, Debug)]
pub struct ParetoPoint {
    /// Variant label (A, B, C).
    pub variant: String,
    /// Wall time (s).
    pub wall: f64,
    /// RMS error of Z without a time shift.
    pub err: f64,
    /// RMS error of Z with the fitted shift.
    pub err_shifted: f64,
}

/// Wall time against the front error, with and without the fitted time shift, one series
/// per variant (log-log).
pub fn pareto_plot(pts: &[ParetoPoint], path: &Path) -> Result<(), String> {
    let mut lines = Vec::new();
    for v in &VARIANTS {
        for (shifted, tag) in [(false, "no shift"), (true, "fitted shift")] {
            lines.push(Line {
                label: format!("{}, {tag}", v.describe()),
                points: pts
                    .iter()
                    .filter(|p| p.variant == v.label)
                    .map(|p| (p.wall, if shifted { p.err_shifted } else { p.err }))
                    .collect(),
                markers: true,
            });
        }
    }
    plot::lines(
        path,
        "dam break: wall time against surge-front error (Martin & Moyce 1952)",
        "wall time (s)",
        "RMS error of Z = x/a",
        &lines,
        Scale::LogLog,
    )
}

/// Redraw `pareto.png` (and, when the run wrote `convergence.csv`, `convergence.png` and
/// `pareto_self.png`) from the CSV files of an earlier run in `dir`.
pub fn replot(dir: &Path) -> Result<(), String> {
    if dir.join("convergence.csv").exists() {
        replot_convergence(dir)?;
    }
    let path = dir.join("accuracy.csv");
    let text = std::fs::read_to_string(&path).map_err(|e| {
        format!(
            "cannot read {}: {e}; run `sphlab bench accuracy` first",
            path.display()
        )
    })?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or_else(|| format!("{}: no column `{name}`", path.display()))
    };
    let (cv, cw, ce, cs) = (
        col("variant")?,
        col("wall_s")?,
        col("Z_rms")?,
        col("Z_rms_shifted")?,
    );
    let mut pts = Vec::new();
    for (k, l) in lines.enumerate() {
        // The columns used come before any quoted cell, so a plain split finds them.
        let f: Vec<&str> = l.split(',').collect();
        let num = |c: usize| -> Result<f64, String> {
            f.get(c).and_then(|s| s.trim().parse().ok()).ok_or_else(|| {
                format!(
                    "{}: line {}: column {c} is not a number",
                    path.display(),
                    k + 2
                )
            })
        };
        pts.push(ParetoPoint {
            variant: f.get(cv).unwrap_or(&"").to_string(),
            wall: num(cw)?,
            err: num(ce)?,
            err_shifted: num(cs)?,
        });
    }
    pareto_plot(&pts, &dir.join("pareto.png"))
}
