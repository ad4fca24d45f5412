//! `sphlab bench zero-energy`: the zero-energy-mode study. Scenes × variants (method, cell
//! factor, N, kernel, density diffusion, the candidate causes' switches), and per run: the
//! pressure noise over time, the power spectra of the pressure and of `z_i` of tracked
//! particles (a zero-energy mode peaks near `c/(2·dx)`), the neighbour-count and cut-off
//! histograms, the roughness of the cut-off field, the front error of a dam break, and the
//! cost per step.

use super::{accuracy, machine};
use crate::analysis::spectrum::{Spectrum, power_spectrum};
use crate::analysis::zero_energy;
use crate::driver::{Control, End, Observer};
use crate::report::plot::{self, Line, Scale};
use crate::report::table::Table;
use crate::scenario::{self, Scenario};
use crate::solver::Solver;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// One column of the study: a label and its scenario overrides (registry keys or aliases).
#[derive(Clone, Debug, PartialEq)]
pub struct Case {
    /// Short label (file names, legends).
    pub label: String,
    /// `KEY=VALUE` overrides.
    pub sets: Vec<String>,
}

impl Case {
    /// Parse `label:key=value,key=value`.
    pub fn parse(spec: &str) -> Result<Case, String> {
        let (label, rest) = spec
            .split_once(':')
            .ok_or_else(|| format!("variant `{spec}`: expected LABEL:KEY=VALUE,…"))?;
        let label = label.trim();
        if label.is_empty() || label.contains('/') {
            return Err(format!(
                "variant `{spec}`: the label must be non-empty, without '/'"
            ));
        }
        let sets = rest
            .split(',')
            .filter(|s| !s.trim().is_empty())
            .map(|s| crate::params::resolve_alias(s.trim()))
            .collect();
        Ok(Case {
            label: label.to_string(),
            sets,
        })
    }
}

/// The default columns: the paper's three methods, then each candidate cause's switch on
/// knn at `L = rN`, then constant N the smooth way (`knn_smooth`, whose densities are
/// summed) beside both paper methods with summed densities.
pub fn default_variants() -> Vec<Case> {
    [
        "rcut:method=rcut",
        "knn:method=knn",
        "knn-1.26:method=knn,cell_factor=1.26",
        "knn-mean-cutoff:method=knn,smooth_cutoff=true",
        "knn-gradh:method=knn,grad_h=true",
        "knn-walls-out:method=knn,walls_count=false",
        "knn-wendland:method=knn,kernel=wendland",
        "knn-no-diffusion:method=knn,diffusion=none",
        "rcut-no-diffusion:method=rcut,diffusion=none",
        "rcut-summation:method=rcut,density=summation",
        "knn-summation:method=knn,density=summation",
        "knn_smooth:method=knn_smooth",
    ]
    .iter()
    .map(|s| Case::parse(s).expect("default variants parse"))
    .collect()
}

/// The study's matrix.
#[derive(Clone, Debug)]
pub struct StudyPlan {
    /// Scenario files.
    pub scenes: Vec<PathBuf>,
    /// Overrides for every run (`--set`).
    pub sets: Vec<String>,
    /// Each scene's spacing multiplied by this (2 = coarser, for quick looks).
    pub coarsen: f32,
    /// Variants.
    pub variants: Vec<Case>,
    /// Simulated time of each run (s); `None` = the scene's own end.
    pub end: Option<f64>,
    /// Particles whose pressure and `z_i` are followed for the spectra.
    pub tracked: usize,
    /// Write a recording per run (the study blueprint) into the output folder.
    pub record: bool,
    /// Where runs are kept, to skip the finished and resume a cut one (`None`: run all).
    pub store: Option<super::store::RunStore>,
}

/// One run's measurements.
#[derive(Clone, Debug)]
pub struct StudyRun {
    /// Scene name.
    pub scene: String,
    /// Case label.
    pub variant: String,
    /// Blow-up message, if any.
    pub failure: Option<String>,
    /// Steps taken.
    pub steps: u64,
    /// Solver time per step (ms).
    pub ms_per_step: f64,
    /// `c/(2·dx)` (Hz).
    pub f_zem: f64,
    /// Pressure noise over time: (t, RMS z).
    pub noise: Vec<(f64, f64)>,
    /// Mean pressure noise over the second half of the run.
    pub noise_late: f64,
    /// Spectrum of the tracked particles' signed residual `(p_i − p̃_i)/P` (summed).
    pub z_spectrum: Spectrum,
    /// Spectrum of the tracked particles' pressure (summed).
    pub p_spectrum: Spectrum,
    /// Neighbour counts (interaction partners + 1) at the end.
    pub counts: Vec<u32>,
    /// Cut-off radii over dx at the end.
    pub cutoffs: Vec<f32>,
    /// Mean roughness of the cut-off field over the second half (RMS of
    /// `c_i − ⟨c⟩_i` over the mean cut-off).
    pub roughness: f64,
    /// Front RMS error against Martin & Moyce (in a), for a dam break.
    pub front_error: Option<f64>,
}

impl StudyRun {
    /// Dominant frequency of the residual above 2% of `f_zem`, over `f_zem`.
    pub fn peak_ratio(&self) -> f64 {
        self.z_spectrum.dominant(0.02 * self.f_zem) / self.f_zem
    }
}

/// Follows a run: pressure noise every step, tracked particles' `p` and `z`, the cut-off
/// field's roughness now and then.
#[derive(serde::Serialize, serde::Deserialize)]
struct Watch {
    ids: Vec<u32>,
    index: Vec<u32>,
    z: Vec<f32>,
    t: Vec<f64>,
    noise: Vec<f64>,
    zt: Vec<Vec<(f64, f64)>>,
    pt: Vec<Vec<(f64, f64)>>,
    rough: Vec<(f64, f64)>,
}

impl Watch {
    fn new(solver: &Solver, tracked: usize) -> Watch {
        // The particles nearest a point a quarter of the way into the fluid from its
        // lower back corner: inside the fluid for the whole run in the shipped scenes.
        let p = &solver.particles;
        let n = p.n_active;
        let (mut lo, mut hi) = (p.pos[0], p.pos[0]);
        for x in &p.pos[..n] {
            lo = lo.min(*x);
            hi = hi.max(*x);
        }
        let at = lo + 0.25 * (hi - lo);
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| {
            (p.pos[a] - at)
                .length_squared()
                .total_cmp(&(p.pos[b] - at).length_squared())
        });
        let ids: Vec<u32> = order.iter().take(tracked).map(|&i| p.id[i]).collect();
        Watch {
            zt: vec![Vec::new(); ids.len()],
            pt: vec![Vec::new(); ids.len()],
            ids,
            index: Vec::new(),
            z: Vec::new(),
            t: Vec::new(),
            noise: Vec::new(),
            rough: Vec::new(),
        }
    }

    fn sample(&mut self, s: &Solver) {
        let noise = zero_energy::pressure_noise(s, &mut self.z);
        self.t.push(s.time);
        self.noise.push(noise);
        let p = &s.particles;
        self.index.clear();
        self.index.resize(p.n_fluid.max(1), u32::MAX);
        for (i, &id) in p.id[..p.n_active].iter().enumerate() {
            if let Some(slot) = self.index.get_mut(id as usize) {
                *slot = i as u32;
            }
        }
        let inp = zero_energy::input(s);
        for (k, id) in self.ids.iter().enumerate() {
            let i = self.index.get(*id as usize).copied().unwrap_or(u32::MAX) as usize;
            if i < self.z.len() {
                let r = zero_energy::residual(&inp, i);
                self.zt[k].push((s.time, r as f64));
                self.pt[k].push((s.time, p.pressure[i] as f64));
            }
        }
        if s.step.is_multiple_of(20) {
            self.rough.push((s.time, roughness(s)));
        }
    }
}

impl Observer for Watch {
    fn started(&mut self, s: &mut Solver) {
        self.sample(s);
    }
    fn stepped(&mut self, s: &mut Solver, _sampled: bool) {
        self.sample(s);
    }
    fn save(&mut self) -> Vec<u8> {
        bincode::serialize(self).expect("the watch serialises")
    }
    fn restore(
        &mut self,
        state: &[u8],
        _s: &mut Solver,
    ) -> Result<(), crate::driver::RestoreError> {
        *self = bincode::deserialize(state).map_err(|e| format!("the watch's saved state: {e}"))?;
        Ok(())
    }
}

/// RMS of `c_i − ⟨c⟩_i` over the mean cut-off, `⟨c⟩_i` the Shepard kernel average of the
/// cut-offs over i's partners (the indicator's own average, applied to the cut-off field).
pub fn roughness(s: &Solver) -> f64 {
    let p = &s.particles;
    let n = p.n_active;
    if n == 0 {
        return 0.0;
    }
    let mean = p.cutoff[..n].iter().map(|&c| c as f64).sum::<f64>() / n as f64;
    let mut inp = zero_energy::input(s);
    inp.pressure = &p.cutoff;
    inp.scale = mean as f32;
    let mut z = Vec::new();
    zero_energy::oscillation(&inp, &mut z)
}

fn spectrum_of(series: &[Vec<(f64, f64)>]) -> Spectrum {
    let mut sum = Spectrum::default();
    for s in series.iter().filter(|s| s.len() >= 8) {
        let (t, x): (Vec<f64>, Vec<f64>) = s.iter().copied().unzip();
        sum.accumulate(&power_spectrum(&t, &x));
    }
    sum
}

/// Run one scene with one variant.
pub fn run_one(
    base: &Scenario,
    v: &Case,
    plan: &StudyPlan,
    out: &Path,
) -> Result<StudyRun, String> {
    let text = toml::to_string(base).map_err(|e| e.to_string())?;
    let s = scenario::load::from_str(&text, &base.name, &v.sets)
        .map_err(|e| format!("variant `{}`: {e}", v.label))?;
    let ctl = Control {
        end: End::Time(plan.end.unwrap_or(s.time.end)),
        sample_interval: s.output.sample_interval.max(0.002),
        stop: Arc::new(AtomicBool::new(false)),
    };
    let first = Solver::new(s.setup());
    // The tracked particles are chosen on the initial state (a resumed or stored run
    // restores the watch as it was).
    let mut watch = Watch::new(&first, plan.tracked);
    let mut logger = if plan.record {
        let path = out.join(format!("{}-{}.rrd", s.name, v.label));
        let sinks = crate::logging::SinkOptions {
            save: Some(path),
            ..Default::default()
        };
        let (rec, _) = crate::logging::open_stream("sphlab", &sinks, &s.name)?;
        crate::logging::send_blueprint(&rec, &crate::logging::blueprint_zero_energy(&v.label))?;
        Some(crate::logging::RerunLogger::new(
            rec,
            &v.label,
            crate::logging::LogOptions::default(),
        ))
    } else {
        None
    };
    let label = format!("{}-{}", s.name, v.label);
    let store = plan.store.as_ref().filter(|_| !plan.record);
    let f = match &mut logger {
        Some(l) => super::store::run(store, &label, &s, || first, &ctl, &mut [&mut watch, l])?,
        None => super::store::run(store, &label, &s, || first, &ctl, &mut [&mut watch])?,
    };
    let (solver, series, o) = (f.solver, f.series, f.outcome);
    let f_zem = s.fluid.speed_of_sound as f64 / (2.0 * s.spacing as f64);
    let z_spectrum = spectrum_of(&watch.zt);
    if let Some(l) = &mut logger {
        l.log_spectrum("spectrum/residual", &z_spectrum.freq, &z_spectrum.power);
    }
    drop(logger);
    let half = watch.t.last().copied().unwrap_or(0.0) / 2.0;
    let late: Vec<f64> = watch
        .t
        .iter()
        .zip(&watch.noise)
        .filter(|(t, _)| **t >= half)
        .map(|(_, n)| *n)
        .collect();
    let mean = |v: &[f64]| {
        if v.is_empty() {
            f64::NAN
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    let rough_late: Vec<f64> = watch
        .rough
        .iter()
        .filter(|(t, _)| *t >= half)
        .map(|(_, r)| *r)
        .collect();
    let sr = &solver.search;
    let n = solver.particles.n_active;
    let counts = (0..n)
        .map(|i| (sr.interactions.row_len(i) + sr.walls.row_len(i)) as u32 + 1)
        .collect();
    let cutoffs = solver.particles.cutoff[..n]
        .iter()
        .map(|c| c / s.spacing)
        .collect();
    let front_error = if s.probes.iter().any(|p| p.name() == "surge_front") {
        let refs = accuracy::reference(accuracy::MARTIN_MOYCE)?;
        let c = accuracy::curves(&s, &series)?;
        Some(accuracy::errors(&c.big_t, &c.z, &refs.front, 0.0).0)
    } else {
        None
    };
    // Stride the noise curve for the plots and tables: a few thousand points suffice.
    let stride = (watch.t.len() / 2000).max(1);
    Ok(StudyRun {
        scene: s.name.clone(),
        variant: v.label.clone(),
        failure: o.blew_up.map(|b| b.to_string()),
        steps: solver.step,
        ms_per_step: 1e3 * solver.totals.total() / solver.step.max(1) as f64,
        f_zem,
        noise: watch
            .t
            .iter()
            .zip(&watch.noise)
            .step_by(stride)
            .map(|(t, n)| (*t, *n))
            .collect(),
        noise_late: mean(&late),
        p_spectrum: spectrum_of(&watch.pt),
        z_spectrum,
        counts,
        cutoffs,
        roughness: mean(&rough_late),
        front_error,
    })
}

fn histogram(values: impl Iterator<Item = f64>, lo: f64, hi: f64, bins: usize) -> Vec<(f64, f64)> {
    let mut h = vec![0.0_f64; bins];
    let mut total: f64 = 0.0;
    for v in values {
        let k = (((v - lo) / (hi - lo)) * bins as f64).floor();
        if k >= 0.0 && (k as usize) < bins {
            h[k as usize] += 1.0;
        }
        total += 1.0;
    }
    let w = (hi - lo) / bins as f64;
    h.iter()
        .enumerate()
        .map(|(k, c)| (lo + (k as f64 + 0.5) * w, c / total.max(1.0)))
        .collect()
}

fn stats(v: &[f32]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let m = v.iter().map(|&x| x as f64).sum::<f64>() / n;
    let var = v.iter().map(|&x| (x as f64 - m).powi(2)).sum::<f64>() / n;
    (m, var.sqrt())
}

/// Run the study; write `zero_energy.{csv,md}` and per scene `noise_*.png`,
/// `spectrum_*.png`, `histograms_*.png`; return the Markdown.
pub fn run(plan: &StudyPlan, threads: usize, out: &Path) -> Result<String, String> {
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let mut tab = Table::new(&[
        "scene",
        "variant",
        "outcome",
        "steps",
        "ms/step",
        "noise (2nd half)",
        "noise max",
        "residual peak f/f_zem",
        "residual power ≥ f_zem/4",
        "p power ≥ f_zem/4",
        "N mean",
        "N min–max",
        "rcut/dx mean ± sd",
        "cut-off roughness",
        "front RMS (a)",
    ]);
    let mut runs = Vec::new();
    for path in &plan.scenes {
        let mut base = scenario::load(path, &plan.sets).map_err(|e| e.to_string())?;
        base.spacing *= plan.coarsen;
        scenario::validate::validate(&base)
            .map_err(|(k, m)| format!("{}: {k}: {m}", path.display()))?;
        for v in &plan.variants {
            eprintln!("bench zero-energy: {} / {} …", base.name, v.label);
            let r = run_one(&base, v, plan, out)?;
            let (nm, _) = stats(&r.counts.iter().map(|&c| c as f32).collect::<Vec<_>>());
            let (cm, cs) = stats(&r.cutoffs);
            let nmax = r.noise.iter().map(|x| x.1).fold(0.0, f64::max);
            eprintln!(
                "  {} steps, {:.2} ms/step, noise {:.3} (max {:.3}), z peak {:.2} f_zem",
                r.steps,
                r.ms_per_step,
                r.noise_late,
                nmax,
                r.peak_ratio()
            );
            tab.row(vec![
                r.scene.clone(),
                r.variant.clone(),
                r.failure.clone().unwrap_or_else(|| "completed".into()),
                r.steps.to_string(),
                format!("{:.2}", r.ms_per_step),
                format!("{:.3}", r.noise_late),
                format!("{nmax:.3}"),
                format!("{:.2}", r.peak_ratio()),
                format!("{:.2}", r.z_spectrum.share_above(0.25 * r.f_zem)),
                format!("{:.2}", r.p_spectrum.share_above(0.25 * r.f_zem)),
                format!("{nm:.1}"),
                format!(
                    "{}–{}",
                    r.counts.iter().min().unwrap_or(&0),
                    r.counts.iter().max().unwrap_or(&0)
                ),
                format!("{cm:.2} ± {cs:.2}"),
                format!("{:.4}", r.roughness),
                r.front_error.map_or("—".into(), |e| format!("{e:.3}")),
            ]);
            runs.push(r);
        }
    }
    tab.write(out, "zero_energy").map_err(|e| e.to_string())?;
    let mut scenes: Vec<String> = runs.iter().map(|r| r.scene.clone()).collect();
    scenes.dedup();
    for scene in &scenes {
        let rs: Vec<&StudyRun> = runs.iter().filter(|r| &r.scene == scene).collect();
        // One line per variant in each of the scene's four plots.
        let per_variant =
            |name: &str,
             title: &str,
             axes: (&str, &str),
             scale: Scale,
             points: &dyn Fn(&StudyRun) -> Vec<(f64, f64)>| {
                let lines: Vec<Line> = rs
                    .iter()
                    .map(|r| Line {
                        label: r.variant.clone(),
                        points: points(r),
                        markers: false,
                    })
                    .collect();
                plot::lines(
                    &out.join(format!("{name}_{scene}.png")),
                    &format!("{scene}: {title}"),
                    axes.0,
                    axes.1,
                    &lines,
                    scale,
                )
            };
        per_variant(
            "noise",
            "pressure noise (RMS of z_i)",
            ("t (s)", "pressure noise"),
            Scale::Linear,
            &|r| r.noise.clone(),
        )?;
        per_variant(
            "spectrum",
            "power of the pressure residual p_i − p̃_i of tracked particles",
            ("f / (c / 2dx)", "power (normalised)"),
            Scale::LogLog,
            &|r| {
                let total: f64 = r.z_spectrum.power.iter().sum::<f64>().max(1e-300);
                r.z_spectrum
                    .freq
                    .iter()
                    .zip(&r.z_spectrum.power)
                    .map(|(f, p)| (f / r.f_zem, p / total))
                    .filter(|(_, p)| *p > 0.0)
                    .collect()
            },
        )?;
        per_variant(
            "histograms",
            "cut-off radius at the end",
            ("rcut_i / dx", "share of particles"),
            Scale::Linear,
            &|r| histogram(r.cutoffs.iter().map(|&c| c as f64), 1.0, 4.0, 60),
        )?;
        per_variant(
            "neighbors",
            "interaction partners + 1 at the end",
            ("neighbours", "share of particles"),
            Scale::Linear,
            &|r| histogram(r.counts.iter().map(|&c| c as f64), 0.0, 120.0, 60),
        )?;
    }
    let md = format!(
        "# bench zero-energy\n\nMachine: {}; {threads} thread(s); spacing × {}; pressure noise = \
         RMS of z_i = |p_i − p̃_i|/(ρ0 g H) every step; spectra of the residual (p_i − p̃_i)/(ρ0 g H) \
         and of p of {} tracked particles (Hann window, trend removed); f_zem = c/(2·dx); roughness = RMS of \
         rcut_i − its Shepard average over its partners, over the mean cut-off (second half); \
         front RMS unshifted against Martin & Moyce.\n\n{}\n",
        machine(),
        plan.coarsen,
        plan.tracked,
        tab.markdown()
    );
    std::fs::write(out.join("zero_energy.md"), &md).map_err(|e| e.to_string())?;
    Ok(md)
}
