//! `sphlab bench spheric`: SPHERIC validation test 2 (Kleefsman et al. 2005), the 3-D dam
//! break hitting a box, against the experiment's water heights H1–H4 and pressures P1–P8
//! over 0–6 s, per method and spacing: RMS error (heights as a share of the gauge's measured
//! range), the first impact's peak and arrival time, and plots of every series.
//!
//! Each run's sampled series is kept as CSV beside its metadata, so that `--replot` remakes
//! the tables and plots of runs that took an hour without running them again.

use super::machine;
use crate::driver::{Control, End};
use crate::neighbors::Method;
use crate::report::plot::{self, Line, Panel};
use crate::report::table::Table;
use crate::scenario;
use crate::solver::Solver;
use std::path::{Path, PathBuf};

/// The measured series shipped with sphlab (benches/data/spheric_test2, see its README),
/// compiled in so that the study runs from any folder.
pub const MEASURED: &str = include_str!("../../benches/data/spheric_test2/measured.dat");
/// The benchmark's scenario.
pub const SCENARIO: &str = "scenarios/spheric_dam_obstacle.toml";
/// The water-height gauges.
pub const HEIGHTS: [&str; 4] = ["H1", "H2", "H3", "H4"];
/// The pressure sensors.
pub const PRESSURES: [&str; 8] = ["P1", "P2", "P3", "P4", "P5", "P6", "P7", "P8"];
/// The first impact on the box lies in [0, this] s (P1 peaks at 0.415 s in the experiment;
/// the wave reflected from the far wall returns after 4 s).
pub const FIRST_IMPACT_END: f64 = 1.0;
/// A height gauge is reached when the water there first exceeds this (m).
pub const HEIGHT_ARRIVAL: f64 = 0.02;
/// Window of the centred moving average applied alike to both series for the smoothed peak
/// (s): what remains of the peak once the acoustic ringing of a weakly compressible impact,
/// a few milliseconds long, is averaged out.
pub const SMOOTHING: f64 = 0.01;
/// The wider moving average of the first-impact peak (s), the low-pass filter for a
/// transducer's reading: 20 ms, applied alike to both series.
pub const SMOOTHING_WIDE: f64 = 0.02;
/// The first impact's impulse ∫p dt is taken over this interval (s): from before the water
/// reaches P1 (0.40 s in the experiment) to past its first pressure plateau.
pub const IMPULSE_WINDOW: (f64, f64) = (0.38, 0.60);
/// The pressures' filtered RMS error (10 ms moving average of both series) is taken over this
/// interval (s): from just before the impact to the end of the first run-up on the box.
pub const FILTERED_RMS_WINDOW: (f64, f64) = (0.35, 2.0);
/// The zoomed plot of the first impact spans this interval (s).
pub const IMPACT_PLOT: (f64, f64) = (0.3, 1.0);
/// Sampling interval of the runs' series (s): the experiment's 1 kHz.
pub const SAMPLE_INTERVAL: f64 = 0.001;

/// The experiment's series.
#[derive(Clone, Debug)]
pub struct Experiment {
    /// Sample times (s).
    pub time: Vec<f64>,
    /// Named series, P1–P8 (Pa) then H1–H4 (m).
    pub series: Vec<(String, Vec<f64>)>,
}

impl Experiment {
    /// Read the measured file.
    pub fn read(path: &Path) -> Result<Experiment, String> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            format!(
                "cannot read the measured series `{}` ({e}); leave out --data for the one sphlab ships",
                path.display()
            )
        })?;
        Experiment::parse(&text, &path.display().to_string())
    }

    /// The measured series sphlab ships.
    pub fn shipped() -> Experiment {
        Experiment::parse(MEASURED, "benches/data/spheric_test2/measured.dat")
            .expect("the shipped series parses")
    }

    /// Parse the file's text: a header line, then time, P1–P8, and the height columns, which
    /// the file labels H1 H2 H3 H4 but which hold H3, H2, H1, H4 (see the data's README).
    pub fn parse(text: &str, file: &str) -> Result<Experiment, String> {
        const COLUMNS: [&str; 12] = [
            "P1", "P2", "P3", "P4", "P5", "P6", "P7", "P8", "H3", "H2", "H1", "H4",
        ];
        let mut time = Vec::new();
        let mut cols: Vec<Vec<f64>> = vec![Vec::new(); COLUMNS.len()];
        for (k, line) in text.lines().enumerate().skip(1) {
            if line.trim().is_empty() {
                continue;
            }
            let v: Result<Vec<f64>, _> = line.split_whitespace().map(str::parse).collect();
            match v {
                Ok(v) if v.len() == 1 + COLUMNS.len() => {
                    time.push(v[0]);
                    for (c, x) in cols.iter_mut().zip(&v[1..]) {
                        c.push(*x);
                    }
                }
                _ => {
                    return Err(format!(
                        "{file}, line {}: expected 13 numbers (time, P1–P8, four heights)",
                        k + 1
                    ));
                }
            }
        }
        if time.len() < 100 {
            return Err(format!("{file}: too few rows ({})", time.len()));
        }
        let mut series: Vec<(String, Vec<f64>)> =
            COLUMNS.iter().map(|n| n.to_string()).zip(cols).collect();
        series.sort_by(|a, b| a.0.cmp(&b.0));
        Ok(Experiment { time, series })
    }

    /// One series by name.
    pub fn get(&self, name: &str) -> Option<&[f64]> {
        self.series
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
    }
}

/// Linear interpolation of (t, v) at `x` (clamped at the ends).
fn interp(t: &[f64], v: &[f64], x: f64) -> f64 {
    let k = t.partition_point(|&s| s < x);
    if k == 0 {
        return v[0];
    }
    if k >= t.len() {
        return v[t.len() - 1];
    }
    let (t0, t1) = (t[k - 1], t[k]);
    let w = if t1 > t0 { (x - t0) / (t1 - t0) } else { 0.0 };
    v[k - 1] + w * (v[k] - v[k - 1])
}

/// Centred moving average of (t, v) over `width` seconds.
pub fn moving_average(t: &[f64], v: &[f64], width: f64) -> Vec<f64> {
    let mut prefix = Vec::with_capacity(v.len() + 1);
    prefix.push(0.0);
    for x in v {
        prefix.push(prefix.last().unwrap() + x);
    }
    t.iter()
        .map(|&x| {
            let a = t.partition_point(|&s| s < x - 0.5 * width);
            let b = t.partition_point(|&s| s <= x + 0.5 * width);
            (prefix[b] - prefix[a]) / (b - a).max(1) as f64
        })
        .collect()
}

/// A sampled series: times and values.
type Samples = (Vec<f64>, Vec<f64>);

/// Trapezoidal ∫v dt over [a, b] of the samples inside it.
pub fn integral(t: &[f64], v: &[f64], (a, b): (f64, f64)) -> f64 {
    let mut sum = 0.0;
    for k in 1..t.len().min(v.len()) {
        let (t0, t1) = (t[k - 1], t[k]);
        if t0 >= a && t1 <= b {
            sum += 0.5 * (v[k - 1] + v[k]) * (t1 - t0);
        }
    }
    sum
}

/// How one simulated series compares with the measured one.
#[derive(Clone, Debug, PartialEq)]
pub struct Score {
    /// Probe name.
    pub probe: String,
    /// RMS of simulated − measured over the compared interval, at the measured times.
    pub rms: f64,
    /// Measured range (max − min) over the interval.
    pub range: f64,
    /// Measured peak of the first impact (max over [0, FIRST_IMPACT_END]).
    pub peak_measured: f64,
    /// Simulated peak over the same window.
    pub peak_simulated: f64,
    /// Measured peak over the window after a [`SMOOTHING`] moving average.
    pub peak_measured_smoothed: f64,
    /// Simulated peak after the same moving average.
    pub peak_simulated_smoothed: f64,
    /// Measured peak over the window after a [`SMOOTHING_WIDE`] moving average.
    pub peak_measured_wide: f64,
    /// Simulated peak after the same moving average.
    pub peak_simulated_wide: f64,
    /// Measured impulse ∫p dt over [`IMPULSE_WINDOW`].
    pub impulse_measured: f64,
    /// Simulated impulse over the same interval.
    pub impulse_simulated: f64,
    /// RMS of the difference of the two series after a [`SMOOTHING`] moving average, over
    /// [`FILTERED_RMS_WINDOW`] (at the measured times).
    pub rms_filtered: f64,
    /// First time the measured series reaches its threshold (half its first-impact peak for
    /// a pressure, [`HEIGHT_ARRIVAL`] for a height), if it does.
    pub arrival_measured: Option<f64>,
    /// Same for the simulation, with the measured threshold.
    pub arrival_simulated: Option<f64>,
}

impl Score {
    /// RMS as a share of the measured range.
    pub fn relative_rms(&self) -> f64 {
        self.rms / self.range.max(1e-300)
    }

    /// Simulated over measured first-impact peak, minus one.
    pub fn peak_error(&self) -> f64 {
        self.peak_simulated / self.peak_measured - 1.0
    }
}

/// Compare the simulated series (t, v) with the measured `probe` over [0, end].
pub fn score(exp: &Experiment, probe: &str, t: &[f64], v: &[f64], end: f64) -> Option<Score> {
    let m = exp.get(probe)?;
    if t.len() < 2 {
        return None;
    }
    let end = end.min(*t.last()?);
    let (mut sq, mut n) = (0.0, 0usize);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (k, &x) in exp.time.iter().enumerate() {
        if x > end {
            break;
        }
        let d = interp(t, v, x) - m[k];
        sq += d * d;
        n += 1;
        lo = lo.min(m[k]);
        hi = hi.max(m[k]);
    }
    if n == 0 {
        return None;
    }
    let window = |tt: &[f64], vv: &[f64]| {
        tt.iter()
            .zip(vv)
            .filter(|(x, _)| **x <= FIRST_IMPACT_END.min(end))
            .map(|(_, y)| *y)
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let peak_measured = window(&exp.time, m);
    let peak_simulated = window(t, v);
    let peak_measured_smoothed = window(&exp.time, &moving_average(&exp.time, m, SMOOTHING));
    let smoothed_sim = moving_average(t, v, SMOOTHING);
    let peak_simulated_smoothed = window(t, &smoothed_sim);
    let peak_measured_wide = window(&exp.time, &moving_average(&exp.time, m, SMOOTHING_WIDE));
    let peak_simulated_wide = window(t, &moving_average(t, v, SMOOTHING_WIDE));
    let smoothed_exp = moving_average(&exp.time, m, SMOOTHING);
    let (fa, fb) = FILTERED_RMS_WINDOW;
    let (mut fsq, mut fnum) = (0.0, 0usize);
    for (k, &x) in exp.time.iter().enumerate() {
        if x >= fa && x <= fb.min(end) {
            let d = interp(t, &smoothed_sim, x) - smoothed_exp[k];
            fsq += d * d;
            fnum += 1;
        }
    }
    let threshold = if probe.starts_with('H') {
        HEIGHT_ARRIVAL
    } else {
        0.5 * peak_measured
    };
    // A height gauge in the reservoir starts wet: no arrival.
    let arrival = |tt: &[f64], vv: &[f64]| {
        if vv.first().is_some_and(|&y| y >= threshold) {
            return None;
        }
        tt.iter()
            .zip(vv)
            .find(|(x, y)| **x <= end && **y >= threshold)
            .map(|(x, _)| *x)
    };
    Some(Score {
        probe: probe.to_string(),
        rms: (sq / n as f64).sqrt(),
        range: hi - lo,
        peak_measured,
        peak_simulated,
        peak_measured_smoothed,
        peak_simulated_smoothed,
        peak_measured_wide,
        peak_simulated_wide,
        impulse_measured: integral(&exp.time, m, IMPULSE_WINDOW),
        impulse_simulated: integral(t, v, IMPULSE_WINDOW),
        rms_filtered: if fnum > 0 {
            (fsq / fnum as f64).sqrt()
        } else {
            f64::NAN
        },
        arrival_measured: arrival(&exp.time, m),
        arrival_simulated: arrival(t, v),
    })
}

/// One run of the benchmark: what ran and its sampled probes.
#[derive(Clone, Debug)]
pub struct Run {
    /// `rcut` or `knn`.
    pub method: String,
    /// Particle spacing (m).
    pub spacing: f32,
    /// Fluid particles.
    pub fluid: usize,
    /// Wall particles (tank and box).
    pub walls: usize,
    /// Steps taken.
    pub steps: u64,
    /// Simulated time reached (s).
    pub end: f64,
    /// Wall-clock time (s).
    pub wall: f64,
    /// Why it stopped early, if it did.
    pub failure: Option<String>,
    /// Sample times (s).
    pub time: Vec<f64>,
    /// The probes' series, by name.
    pub probes: Vec<(String, Vec<f64>)>,
}

impl Run {
    /// Label for legends and file names.
    pub fn label(&self) -> String {
        format!("{} dx={}", self.method, self.spacing)
    }

    fn stem(&self) -> String {
        format!("run-{}-{}", self.method, self.spacing)
    }

    /// One probe's series by name.
    pub fn get(&self, name: &str) -> Option<&[f64]> {
        self.probes
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
    }

    /// Write the series (CSV) and the metadata (JSON) to `dir`.
    pub fn save(&self, dir: &Path) -> Result<(), String> {
        let mut csv = String::from("time");
        for (n, _) in &self.probes {
            csv.push(',');
            csv.push_str(n);
        }
        csv.push('\n');
        for (k, t) in self.time.iter().enumerate() {
            csv.push_str(&format!("{t}"));
            for (_, v) in &self.probes {
                csv.push_str(&format!(",{}", v[k]));
            }
            csv.push('\n');
        }
        let meta = serde_json::json!({
            "method": self.method, "spacing": self.spacing, "fluid": self.fluid,
            "walls": self.walls, "steps": self.steps, "end": self.end, "wall": self.wall,
            "failure": self.failure,
        });
        let w = |name: String, text: String| {
            std::fs::write(dir.join(&name), text)
                .map_err(|e| format!("cannot write {}: {e}", dir.join(&name).display()))
        };
        w(format!("{}.csv", self.stem()), csv)?;
        w(
            format!("{}.json", self.stem()),
            serde_json::to_string_pretty(&meta).expect("serialises"),
        )
    }

    /// Read a run saved by [`Run::save`] (`json` is its metadata file).
    pub fn load(json: &Path) -> Result<Run, String> {
        let bad = |e: String| format!("{}: {e}", json.display());
        let meta: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(json).map_err(|e| bad(e.to_string()))?)
                .map_err(|e| bad(e.to_string()))?;
        let csv_path = json.with_extension("csv");
        let csv = std::fs::read_to_string(&csv_path)
            .map_err(|e| format!("{}: {e}", csv_path.display()))?;
        let mut lines = csv.lines();
        let header: Vec<String> = lines
            .next()
            .unwrap_or("")
            .split(',')
            .map(String::from)
            .collect();
        let mut cols: Vec<Vec<f64>> = vec![Vec::new(); header.len()];
        for l in lines {
            for (c, x) in cols.iter_mut().zip(l.split(',')) {
                c.push(
                    x.parse()
                        .map_err(|_| format!("{}: bad number", csv_path.display()))?,
                );
            }
        }
        let time = cols.first().cloned().unwrap_or_default();
        Ok(Run {
            method: meta["method"].as_str().unwrap_or("?").to_string(),
            spacing: meta["spacing"].as_f64().unwrap_or(0.0) as f32,
            fluid: meta["fluid"].as_u64().unwrap_or(0) as usize,
            walls: meta["walls"].as_u64().unwrap_or(0) as usize,
            steps: meta["steps"].as_u64().unwrap_or(0),
            end: meta["end"].as_f64().unwrap_or(0.0),
            wall: meta["wall"].as_f64().unwrap_or(0.0),
            failure: meta["failure"].as_str().map(String::from),
            time,
            probes: header
                .into_iter()
                .skip(1)
                .zip(cols.into_iter().skip(1))
                .collect(),
        })
    }
}

/// What to run.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The scenario file.
    pub scenario: PathBuf,
    /// Spacings (m).
    pub spacings: Vec<f32>,
    /// Methods.
    pub methods: Vec<Method>,
    /// Simulated time (s).
    pub end: Option<f64>,
    /// Overrides for every run.
    pub sets: Vec<String>,
    /// Where runs are kept, to skip the finished and resume a cut one (`None`: run all).
    pub store: Option<super::store::RunStore>,
}

/// Run one method at one spacing to the end (or to a stop signal).
pub fn run_one(plan: &Plan, method: Method, spacing: f32) -> Result<Run, String> {
    let mut sets = plan.sets.clone();
    sets.push(format!("spacing={spacing}"));
    sets.push(format!("neighbors.method={}", method.name()));
    sets.push(format!("output.sample_interval={SAMPLE_INTERVAL}"));
    let s = scenario::load(&plan.scenario, &sets).map_err(|e| e.to_string())?;
    let end = plan.end.unwrap_or(s.time.end);
    let ctl = Control {
        end: End::Time(end),
        sample_interval: s.output.sample_interval,
        stop: crate::signals::stop_flag(),
    };
    let label = format!("{}-{spacing}", method.name());
    let make = || {
        let solver = Solver::new(s.setup());
        eprintln!(
            "spheric: {} dx = {spacing} m: {} fluid + {} wall particles, to {end} s",
            method.name(),
            solver.particles.n_fluid,
            solver.particles.n_wall
        );
        let placed: Vec<String> = solver
            .probes
            .specs()
            .iter()
            .zip(solver.probes.sensor_points())
            .filter_map(|(p, x)| {
                x.map(|x| format!("{} ({:.4}, {:.4}, {:.4})", p.name(), x.x, x.y, x.z))
            })
            .collect();
        if !placed.is_empty() {
            eprintln!(
                "spheric: sensors on the discretised faces: {}",
                placed.join(", ")
            );
        }
        solver
    };
    let f = super::store::run(plan.store.as_ref(), &label, &s, make, &ctl, &mut [])?;
    let (solver, series, o, wall) = (f.solver, f.series, f.outcome, f.wall);
    let failure = o
        .blew_up
        .map(|b| b.to_string())
        .or_else(|| o.interrupted.then(|| "interrupted".to_string()));
    let probes = s
        .probes
        .iter()
        .filter_map(|p| {
            series
                .get(p.name())
                .map(|v| (p.name().to_string(), v.to_vec()))
        })
        .collect();
    Ok(Run {
        method: method.name().to_string(),
        spacing,
        fluid: solver.particles.n_fluid,
        walls: solver.particles.n_wall,
        steps: solver.step,
        end: solver.time,
        wall,
        failure,
        time: series.time.clone(),
        probes,
    })
}

/// Run the plan (each run saved to `out` as it ends), then write the report.
pub fn run(plan: &Plan, exp: &Experiment, out: &Path, threads: usize) -> Result<String, String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let mut runs = Vec::new();
    for &dx in &plan.spacings {
        for &m in &plan.methods {
            let r = run_one(plan, m, dx)?;
            r.save(out)?;
            let stopped = r.failure.as_deref() == Some("interrupted");
            runs.push(r);
            if stopped {
                return report(exp, &runs, out, threads);
            }
        }
    }
    report(exp, &runs, out, threads)
}

/// Remake the report from the runs saved in `out`.
pub fn replot(exp: &Experiment, out: &Path) -> Result<String, String> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(out)
        .map_err(|e| format!("{}: {e}", out.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension().is_some_and(|x| x == "json")
                && p.file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with("run-"))
        })
        .collect();
    files.sort();
    let mut runs: Vec<Run> = files
        .iter()
        .map(|f| Run::load(f))
        .collect::<Result<_, _>>()?;
    runs.sort_by(|a, b| {
        b.spacing
            .total_cmp(&a.spacing)
            .then_with(|| a.method.cmp(&b.method))
    });
    if runs.is_empty() {
        return Err(format!("no saved runs (run-*.json) in {}", out.display()));
    }
    report(exp, &runs, out, 0)
}

/// Tables (Markdown and CSV) and plots of the runs against the experiment.
pub fn report(
    exp: &Experiment,
    runs: &[Run],
    out: &Path,
    threads: usize,
) -> Result<String, String> {
    let mut runs_t = Table::new(&[
        "method",
        "dx (m)",
        "fluid",
        "walls",
        "steps",
        "reached (s)",
        "wall (s)",
        "status",
    ]);
    let mut heights = Table::new(&[
        "method",
        "dx (m)",
        "H1 RMS",
        "H2 RMS",
        "H3 RMS",
        "H4 RMS",
        "worst",
        "arrival H3 (s)",
        "arrival H2",
        "arrival H1",
    ]);
    let mut press = Table::new(&[
        "method",
        "dx (m)",
        "P1 peak (kPa)",
        "P1 error",
        "P1 10 ms peak",
        "P1 10 ms error",
        "P1 arrival (s)",
        "P3 peak",
        "P5 peak",
        "P7 peak",
        "RMS P1–P4 (kPa)",
        "RMS P5–P8 (kPa)",
    ]);
    let f = |x: f64, d: usize| {
        if x.is_finite() {
            format!("{x:.d$}")
        } else {
            "–".into()
        }
    };
    let opt = |x: Option<f64>| x.map_or("–".to_string(), |v| format!("{v:.3}"));
    let mut measured_row = None;
    for r in runs {
        let sc = |p: &str| r.get(p).and_then(|v| score(exp, p, &r.time, v, r.end));
        runs_t.row(vec![
            r.method.clone(),
            format!("{}", r.spacing),
            r.fluid.to_string(),
            r.walls.to_string(),
            r.steps.to_string(),
            f(r.end, 3),
            f(r.wall, 0),
            r.failure.clone().unwrap_or_else(|| "completed".into()),
        ]);
        let hs: Vec<Option<Score>> = HEIGHTS.iter().map(|h| sc(h)).collect();
        let rel = |s: &Option<Score>| s.as_ref().map_or(f64::NAN, Score::relative_rms);
        let worst = hs.iter().map(rel).fold(f64::NEG_INFINITY, f64::max);
        let mut row = vec![r.method.clone(), format!("{}", r.spacing)];
        row.extend(hs.iter().map(|s| format!("{}%", f(100.0 * rel(s), 1))));
        row.push(format!("{}%", f(100.0 * worst, 1)));
        for k in [2, 1, 0] {
            row.push(match &hs[k] {
                Some(s) => format!("{} ({})", opt(s.arrival_simulated), opt(s.arrival_measured)),
                None => "–".into(),
            });
        }
        heights.row(row);
        let ps: Vec<Option<Score>> = PRESSURES.iter().map(|p| sc(p)).collect();
        let peak = |k: usize| ps[k].as_ref().map_or(f64::NAN, |s| s.peak_simulated / 1e3);
        let rms = |r: std::ops::Range<usize>| {
            let v: Vec<f64> = ps[r].iter().flatten().map(|s| s.rms * s.rms).collect();
            (v.iter().sum::<f64>() / v.len().max(1) as f64).sqrt() / 1e3
        };
        if measured_row.is_none() && ps[0].is_some() {
            let m = |k: usize| ps[k].as_ref().map_or(f64::NAN, |s| s.peak_measured / 1e3);
            measured_row = Some(vec![
                "measured".into(),
                "".into(),
                f(m(0), 1),
                "".into(),
                f(
                    ps[0]
                        .as_ref()
                        .map_or(f64::NAN, |s| s.peak_measured_smoothed / 1e3),
                    1,
                ),
                "".into(),
                opt(ps[0].as_ref().and_then(|s| s.arrival_measured)),
                f(m(2), 1),
                f(m(4), 1),
                f(m(6), 1),
                "".into(),
                "".into(),
            ]);
        }
        press.row(vec![
            r.method.clone(),
            format!("{}", r.spacing),
            f(peak(0), 1),
            ps[0]
                .as_ref()
                .map_or("–".into(), |s| format!("{:+.0}%", 100.0 * s.peak_error())),
            f(
                ps[0]
                    .as_ref()
                    .map_or(f64::NAN, |s| s.peak_simulated_smoothed / 1e3),
                1,
            ),
            ps[0].as_ref().map_or("–".into(), |s| {
                format!(
                    "{:+.0}%",
                    100.0 * (s.peak_simulated_smoothed / s.peak_measured_smoothed - 1.0)
                )
            }),
            opt(ps[0].as_ref().and_then(|s| s.arrival_simulated)),
            f(peak(2), 1),
            f(peak(4), 1),
            f(peak(6), 1),
            f(rms(0..4), 2),
            f(rms(4..8), 2),
        ]);
    }
    if let Some(m) = measured_row {
        press.row(m);
    }
    // The first impact on P1 as a transducer reads it: peaks after the two moving averages,
    // the impulse, and the filtered RMS error of P1–P4.
    let mut impact = Table::new(&[
        "method",
        "dx (m)",
        "P1 10 ms peak (kPa)",
        "P1 20 ms peak (kPa)",
        "P1 20 ms error",
        "P1 impulse (Pa·s)",
        "P1 impulse error",
        "P1–P4 10 ms RMS (kPa)",
        "P5–P8 10 ms min (kPa)",
    ]);
    let mut impact_measured = None;
    for r in runs {
        let sc = |p: &str| r.get(p).and_then(|v| score(exp, p, &r.time, v, r.end));
        let ps: Vec<Option<Score>> = PRESSURES.iter().map(|p| sc(p)).collect();
        let Some(p1) = ps[0].as_ref() else { continue };
        let filtered = {
            let v: Vec<f64> = ps[0..4]
                .iter()
                .flatten()
                .map(|s| s.rms_filtered * s.rms_filtered)
                .collect();
            (v.iter().sum::<f64>() / v.len().max(1) as f64).sqrt() / 1e3
        };
        // The box top's lowest 10 ms-averaged pressure after the impact (t ≥ 0.35 s).
        let top_min = |series: &dyn Fn(&str) -> Option<Samples>| {
            PRESSURES[4..]
                .iter()
                .filter_map(|p| series(p))
                .flat_map(|(t, v)| {
                    let m = moving_average(&t, &v, SMOOTHING);
                    t.into_iter()
                        .zip(m)
                        .filter(|(t, _)| *t >= FILTERED_RMS_WINDOW.0 && *t <= r.end)
                        .map(|(_, v)| v)
                        .collect::<Vec<f64>>()
                })
                .fold(f64::INFINITY, f64::min)
                / 1e3
        };
        let sim_top = top_min(&|p| r.get(p).map(|v| (r.time.clone(), v.to_vec())));
        if impact_measured.is_none() {
            let exp_top = top_min(&|p| {
                exp.get(p).map(|v| {
                    let keep: Vec<usize> = (0..exp.time.len())
                        .filter(|&k| exp.time[k] <= r.end)
                        .collect();
                    (
                        keep.iter().map(|&k| exp.time[k]).collect(),
                        keep.iter().map(|&k| v[k]).collect(),
                    )
                })
            });
            impact_measured = Some(vec![
                "measured".into(),
                "".into(),
                f(p1.peak_measured_smoothed / 1e3, 1),
                f(p1.peak_measured_wide / 1e3, 1),
                "".into(),
                f(p1.impulse_measured, 0),
                "".into(),
                "".into(),
                f(exp_top, 1),
            ]);
        }
        impact.row(vec![
            r.method.clone(),
            format!("{}", r.spacing),
            f(p1.peak_simulated_smoothed / 1e3, 1),
            f(p1.peak_simulated_wide / 1e3, 1),
            format!(
                "{:+.0}%",
                100.0 * (p1.peak_simulated_wide / p1.peak_measured_wide - 1.0)
            ),
            f(p1.impulse_simulated, 0),
            format!(
                "{:+.0}%",
                100.0 * (p1.impulse_simulated / p1.impulse_measured - 1.0)
            ),
            f(filtered, 2),
            f(sim_top, 1),
        ]);
    }
    if let Some(m) = impact_measured {
        impact.row(m);
    }
    for (t, stem) in [
        (&runs_t, "runs"),
        (&heights, "heights"),
        (&press, "pressures"),
        (&impact, "impact"),
    ] {
        t.write(out, &format!("spheric_{stem}"))
            .map_err(|e| format!("{}: {e}", out.display()))?;
    }
    plots(exp, runs, out)?;
    let mut md = format!(
        "SPHERIC test 2 (Kleefsman et al. 2005) against the experiment, 0–{:.1} s; {}{}\n\n",
        runs.iter().map(|r| r.end).fold(0.0, f64::max),
        machine(),
        if threads > 0 {
            format!(", {threads} thread(s)")
        } else {
            String::new()
        }
    );
    md.push_str(&runs_t.markdown());
    md.push_str(
        "\nWater heights: RMS error over the run as a share of the gauge's measured range; \
         arrival (first > 2 cm) simulated (measured), s.\n\n",
    );
    md.push_str(&heights.markdown());
    md.push_str(
        "\nPressures: the first impact's peak over 0–1 s and its error against the measured \
         peak, raw (1 ms samples) and after a 10 ms centred moving average of both series; the \
         arrival (first reaching half the measured peak); the RMS error over the run.\n\n",
    );
    md.push_str(&press.markdown());
    md.push_str(&format!(
        "\nThe first impact as a transducer reads it: P1's peak over 0–1 s after a 10 ms and a \
         20 ms centred moving average of both series (the error against the measured 20 ms \
         peak); the impulse ∫p dt over {}–{} s; the RMS error of P1–P4 after the 10 ms average \
         over {}–{} s; the lowest 10 ms-averaged pressure of the box top (P5–P8) from {} s on. \
         `spheric_impact.png` shows P1–P4 over {}–{} s, 10 ms-averaged, the experiment on top.\n\n",
        IMPULSE_WINDOW.0,
        IMPULSE_WINDOW.1,
        FILTERED_RMS_WINDOW.0,
        FILTERED_RMS_WINDOW.1,
        FILTERED_RMS_WINDOW.0,
        IMPACT_PLOT.0,
        IMPACT_PLOT.1
    ));
    md.push_str(&impact.markdown());
    std::fs::write(out.join("spheric.md"), &md).map_err(|e| format!("{}: {e}", out.display()))?;
    Ok(md)
}

/// Every gauge and sensor against the experiment: `spheric_heights.png` (H1–H4) and
/// `spheric_pressures.png` (P1–P8).
fn plots(exp: &Experiment, runs: &[Run], out: &Path) -> Result<(), String> {
    let end = runs.iter().map(|r| r.end).fold(0.0, f64::max);
    let panel = |name: &str, scale: f64, unit: &str| {
        let mut lines = Vec::new();
        if let Some(m) = exp.get(name) {
            lines.push(Line {
                label: "experiment".into(),
                points: exp
                    .time
                    .iter()
                    .zip(m)
                    .filter(|(t, _)| **t <= end)
                    .map(|(t, v)| (*t, v * scale))
                    .collect(),
                markers: false,
            });
        }
        for r in runs {
            if let Some(v) = r.get(name) {
                lines.push(Line {
                    label: r.label(),
                    points: r.time.iter().zip(v).map(|(t, v)| (*t, v * scale)).collect(),
                    markers: false,
                });
            }
        }
        Panel {
            title: name.to_string(),
            ylabel: unit.to_string(),
            lines,
        }
    };
    let hs: Vec<Panel> = HEIGHTS
        .iter()
        .map(|h| panel(h, 1.0, "water height (m)"))
        .collect();
    plot::grid(&out.join("spheric_heights.png"), "t (s)", &hs, 2)?;
    let ps: Vec<Panel> = PRESSURES
        .iter()
        .map(|p| panel(p, 1e-3, "pressure (kPa)"))
        .collect();
    plot::grid(&out.join("spheric_pressures.png"), "t (s)", &ps, 2)?;
    // The first impact zoomed, 10 ms-averaged, the experiment drawn last (on top).
    let (a, b) = IMPACT_PLOT;
    let zoom = |t: &[f64], v: &[f64]| -> Vec<(f64, f64)> {
        t.iter()
            .zip(moving_average(t, v, SMOOTHING))
            .filter(|(t, _)| **t >= a && **t <= b)
            .map(|(t, v)| (*t, v * 1e-3))
            .collect()
    };
    let zs: Vec<Panel> = PRESSURES[..4]
        .iter()
        .map(|name| {
            let mut lines: Vec<Line> = runs
                .iter()
                .filter_map(|r| {
                    r.get(name).map(|v| Line {
                        label: r.label(),
                        points: zoom(&r.time, v),
                        markers: false,
                    })
                })
                .collect();
            if let Some(m) = exp.get(name) {
                lines.push(Line {
                    label: "experiment".into(),
                    points: zoom(&exp.time, m),
                    markers: false,
                });
            }
            Panel {
                title: format!("{name}, 10 ms average"),
                ylabel: "pressure (kPa)".into(),
                lines,
            }
        })
        .collect();
    plot::grid(&out.join("spheric_impact.png"), "t (s)", &zs, 2)
}
