//! `sphlab run` and `sphlab compare` on a gas scene (`fluid.model = "gas"`,
//! [`crate::scenario::gas`]): the gas solver with a progress line, the five phases, the
//! errors against the exact solution at the end, a recording (particles coloured by
//! density, energies, phase times) and a JSON summary.

use super::setup::thread_pool;
use super::{CompareArgs, LogArgs, RunArgs};
use crate::bench::compressible::{SOD_WINDOW, sedov_shock_radius, sod_errors};
use crate::exit::{Error, Outcome, bad_input};
use crate::gas::{GasError, GasSolver};
use crate::logging::{self, colormap};
use crate::neighbors::Method;
use crate::scenario::gas::{GasScenario, Scene};
use crate::signals;
use crate::solver::PhaseTimes;
use std::path::Path;
use std::sync::atomic::Ordering;
use std::time::Instant;

/// One gas run and its name in the recording.
struct Lane {
    name: String,
    solver: GasSolver,
    wall: f64,
}

/// The flags a gas scene cannot use, with the reason.
fn refuse(flag: bool, name: &str) -> Result<(), Error> {
    if flag {
        Err(bad_input(format!(
            "{name} is not available for gas scenes (fluid.model = \"gas\"): they run from rest \
             to time.end without checkpoints or ParaView output"
        )))
    } else {
        Ok(())
    }
}

/// How a scene is drawn: the colour range of its densities, and the slab of particles shown
/// (`lo ≤ z < hi`): the tube's first layers (Sod), the plane through the centre (Sedov),
/// since a cube of particles hides its inside.
#[derive(Clone, Copy)]
struct View {
    range: (f32, f32),
    slab: (f32, f32),
}

fn view(s: &GasScenario) -> View {
    match s.scene {
        Scene::Sod { resolution } => View {
            range: (0.1, 1.0),
            slab: (0.0, 2.0 / resolution as f32),
        },
        Scene::Sedov { resolution, .. } => {
            let d = 1.0 / resolution as f32;
            View {
                range: (0.0, 4.0),
                slab: (-d, d),
            }
        }
    }
}

fn open(
    log: &LogArgs,
    name: &str,
) -> Result<(rerun::RecordingStream, Option<std::path::PathBuf>), Error> {
    log.check().map_err(bad_input)?;
    logging::open_stream("sphlab", &log.sinks(), name).map_err(bad_input)
}

fn log_lane(rec: &rerun::RecordingStream, lane: &Lane, v: View) {
    let s = &lane.solver;
    rec.set_time_sequence("step", s.step as i64);
    rec.set_duration_secs("sim_time", s.time);
    let (mut pos, mut col) = (Vec::new(), Vec::new());
    for (p, &r) in s.pos.iter().zip(&s.rho) {
        if p.z >= v.slab.0 && p.z < v.slab.1 {
            pos.push([p.x, p.y, p.z]);
            let [a, b, c] = colormap::viridis(colormap::normalize(r, v.range));
            col.push(rerun::Color::from_rgb(a, b, c));
        }
    }
    let spacing = s.mass.cbrt();
    // A failed write loses frames of the recording, not the run.
    let _ = rec.log(
        format!("{}/particles", lane.name),
        &rerun::Points3D::new(pos)
            .with_colors(col)
            .with_radii([0.3 * spacing]),
    );
    let t = s.totals();
    let _ = rec.log(
        format!("{}/energy/kinetic", lane.name),
        &rerun::Scalars::single(t.kinetic),
    );
    let _ = rec.log(
        format!("{}/energy/thermal", lane.name),
        &rerun::Scalars::single(t.thermal),
    );
    for (ph, v) in s.phases.iter() {
        let _ = rec.log(
            format!("{}/timing/{}", lane.name, ph.name()),
            &rerun::Scalars::single(1e3 * v),
        );
    }
}

/// Load the scene and build one lane per (name, method).
fn lanes(
    path: &Path,
    overrides: &[String],
    runs: &[(String, Method)],
) -> Result<(GasScenario, Vec<Lane>), Error> {
    let s = crate::scenario::gas::load(path, overrides).map_err(bad_input)?;
    let mut out = Vec::new();
    for (name, method) in runs {
        let setup = s.setup(*method).map_err(bad_input)?;
        let solver =
            GasSolver::new(setup).map_err(|e| bad_input(format!("{}: {e}", path.display())))?;
        out.push(Lane {
            name: name.clone(),
            solver,
            wall: 0.0,
        });
    }
    Ok((s, out))
}

/// Step every lane to `end` in lockstep by simulated time (the one behind steps next),
/// logging each step; a stop signal ends the runs at the next step.
fn drive(
    lanes: &mut [Lane],
    end: f64,
    steps: Option<u64>,
    rec: &rerun::RecordingStream,
    v: View,
    quiet: bool,
) -> Result<bool, GasError> {
    let stop = signals::stop_flag();
    for l in lanes.iter() {
        let _ = rec.log_static(l.name.clone(), &rerun::ViewCoordinates::RIGHT_HAND_Z_UP());
        log_lane(rec, l, v);
    }
    let mut last_report = Instant::now();
    loop {
        if stop.load(Ordering::Relaxed) {
            return Ok(false);
        }
        let Some(k) = (0..lanes.len())
            .filter(|&k| {
                let s = &lanes[k].solver;
                s.time < end - 1e-12 && steps.is_none_or(|n| s.step < n)
            })
            .min_by(|&a, &b| lanes[a].solver.time.total_cmp(&lanes[b].solver.time))
        else {
            return Ok(true);
        };
        let lane = &mut lanes[k];
        let s = &mut lane.solver;
        s.dt = s.dt.min((end - s.time) as f32);
        let t0 = Instant::now();
        s.step()?;
        lane.wall += t0.elapsed().as_secs_f64();
        log_lane(rec, lane, v);
        if !quiet && last_report.elapsed().as_secs_f64() > 2.0 {
            eprintln!(
                "sphlab: {} at t = {:.4} of {end} (step {})",
                lane.name, lane.solver.time, lane.solver.step
            );
            last_report = Instant::now();
        }
    }
}

fn print_phases(name: &str, totals: &PhaseTimes, steps: u64) {
    let steps = steps.max(1) as f64;
    let total = totals.total().max(1e-300);
    println!(
        "{name}: {:<14} {:>10} {:>12} {:>7}",
        "phase", "total s", "ms/step", "share"
    );
    for (ph, t) in totals.iter() {
        println!(
            "{name}: {:<14} {:>10.3} {:>12.4} {:>6.1}%",
            ph.name(),
            t,
            1e3 * t / steps,
            100.0 * t / total
        );
    }
}

/// What a lane reports at the end, printed and in the summary.
fn report(s: &GasScenario, lane: &Lane, threads: usize) -> serde_json::Value {
    let g = &lane.solver;
    let t = g.totals();
    print_phases(&lane.name, &g.totals, g.step);
    let mut v = serde_json::json!({
        "name": lane.name,
        "method": g.method().name(),
        "neighbors": g.search.settings.neighbors,
        "particles": g.len(),
        "steps": g.step,
        "sim_time": g.time,
        "wall_time": lane.wall,
        "threads": threads,
        "phases": g.totals.iter().map(|(p, x)| (p.name().to_string(), serde_json::json!(x))).collect::<serde_json::Map<_, _>>(),
        "energy": { "kinetic": t.kinetic, "thermal": t.thermal, "momentum": t.momentum },
    });
    match s.scene {
        Scene::Sod { .. } => {
            let e = sod_errors(g, SOD_WINDOW);
            println!(
                "{}: Sod at t = {:.4}: L1 over |x| < {SOD_WINDOW}: rho {:.4e}, v {:.4e}, p {:.4e}, u {:.4e} ({} particles)",
                lane.name, g.time, e.rho, e.v, e.p, e.u, e.particles
            );
            v["sod"] = serde_json::json!({
                "l1_rho": e.rho, "l1_v": e.v, "l1_p": e.p, "l1_u": e.u, "mse_rho": e.mse_rho,
                "particles": e.particles,
            });
        }
        Scene::Sedov { resolution, energy } => {
            let r = sedov_shock_radius(g, 1.0 / resolution as f32);
            let exact =
                crate::analysis::sedov1959::Sedov::new(g.params.gamma as f64, energy as f64, 1.0)
                    .map_or(f64::NAN, |x| x.shock_radius(g.time));
            println!(
                "{}: Sedov at t = {:.4}: shock radius {r:.4} against {exact:.4} ({:+.2}%)",
                lane.name,
                g.time,
                100.0 * (r / exact - 1.0)
            );
            v["sedov"] = serde_json::json!({ "shock_radius": r, "exact": exact });
        }
    }
    v
}

fn write_summary(path: Option<&Path>, v: &serde_json::Value) -> Result<(), Error> {
    if let Some(p) = path {
        let text = serde_json::to_string_pretty(v).expect("a summary serialises");
        std::fs::write(p, text)
            .map_err(|e| Error::Failed(format!("cannot write {}: {e}", p.display())))?;
    }
    Ok(())
}

fn finish(ok: Result<bool, GasError>) -> Outcome {
    match ok {
        Ok(true) => Ok(()),
        Ok(false) => Err(Error::Interrupted(signals::exit_code())),
        Err(e) => Err(Error::BlewUp(e.to_string())),
    }
}

/// `sphlab run` on a gas scene.
pub fn run(args: &RunArgs, path: &Path) -> Outcome {
    refuse(args.vtk.is_some(), "--vtk")?;
    refuse(
        args.checkpoint_every.is_some() || args.checkpoint.is_some(),
        "--checkpoint-every / --checkpoint",
    )?;
    refuse(args.no_skip, "--no-skip")?;
    let mut overrides = args.set.clone();
    overrides.extend(args.flags.overrides.iter().cloned());
    let file = crate::scenario::gas::load(path, &overrides).map_err(bad_input)?;
    let method = file.neighbors.method;
    let pool = thread_pool(args.control.threads)?;
    let threads = pool.current_num_threads();
    pool.install(|| {
        let (s, mut lanes) = lanes(path, &overrides, &[(method.name().to_string(), method)])?;
        let end = args.control.end.unwrap_or(s.time.end);
        if !(end.is_finite() && end > 0.0) {
            return Err(bad_input(format!("--end {end}: give an end time > 0 s")));
        }
        eprintln!(
            "sphlab: {} — {} gas particles, method {} (N = {}), to t = {end}, {threads} thread(s)",
            s.name,
            lanes[0].solver.len(),
            method.name(),
            s.neighbors.count
        );
        let (rec, file) = open(&args.log, &format!("{}-{}", s.name, method.name()))?;
        let ok = drive(
            &mut lanes,
            end,
            args.control.steps,
            &rec,
            view(&s),
            args.quiet,
        );
        let v = report(&s, &lanes[0], threads);
        let mut v = v;
        v["scenario"] = serde_json::json!(s.name);
        v["model"] = serde_json::json!("gas");
        v["outcome"] = serde_json::json!({
            "completed": matches!(ok, Ok(true)),
            "interrupted": matches!(ok, Ok(false)),
            "blew_up": ok.as_ref().err().map(|e| e.to_string()),
        });
        drop(rec);
        if let Some(f) = file {
            eprintln!(
                "sphlab: recording written to {} (open with `rerun {}`)",
                f.display(),
                f.display()
            );
        }
        write_summary(args.control.summary.as_deref(), &v)?;
        finish(ok)
    })
}

/// `KEY=VALUE,...` of `compare --a/--b` for a gas scene: `method=`, `name=`.
fn lane_of(spec: &str, default_name: &str) -> Result<(String, Method), Error> {
    let mut name = None;
    let mut method = None;
    for kv in spec.split(',').filter(|s| !s.trim().is_empty()) {
        let (k, v) = kv
            .split_once('=')
            .ok_or_else(|| bad_input(format!("`{kv}`: write KEY=VALUE")))?;
        let v = v.trim().trim_matches('"');
        match k.trim() {
            "method" | "neighbors.method" => {
                method = Some(Method::parse(v).ok_or_else(|| {
                    bad_input(format!("`{kv}`: unknown method; use rcut, knn, knn_smooth"))
                })?)
            }
            "name" => name = Some(v.to_string()),
            other => {
                return Err(bad_input(format!(
                    "`{other}`: a gas scene's runs differ by `method` (and `name`); set shared keys with --set"
                )));
            }
        }
    }
    let method = method.ok_or_else(|| bad_input(format!("`{spec}`: give method=…")))?;
    Ok((
        name.unwrap_or_else(|| {
            if default_name.is_empty() {
                method.name().to_string()
            } else {
                default_name.to_string()
            }
        }),
        method,
    ))
}

/// `sphlab compare` on a gas scene: two methods from the same initial state, in lockstep
/// by simulated time, into one recording.
pub fn compare(args: &CompareArgs, path: &Path) -> Outcome {
    let overrides = args.solver.overrides();
    let a = lane_of(&args.a, "")?;
    let mut b = lane_of(&args.b, "")?;
    if b.0 == a.0 {
        b.0 = format!("{}_b", b.0);
    }
    let pool = thread_pool(args.control.threads)?;
    let threads = pool.current_num_threads();
    pool.install(|| {
        let (s, mut lanes) = lanes(path, &overrides, &[a.clone(), b.clone()])?;
        let end = args.control.end.unwrap_or(s.time.end);
        if !(end.is_finite() && end > 0.0) {
            return Err(bad_input(format!("--end {end}: give an end time > 0 s")));
        }
        eprintln!(
            "sphlab: {} — {} gas particles, {} against {}, to t = {end}, {threads} thread(s)",
            s.name,
            lanes[0].solver.len(),
            a.0,
            b.0
        );
        let (rec, file) = open(&args.log, &format!("{}-compare", s.name))?;
        let ok = drive(&mut lanes, end, args.control.steps, &rec, view(&s), false);
        let ra = report(&s, &lanes[0], threads);
        let rb = report(&s, &lanes[1], threads);
        let ratio = (lanes[1].wall / lanes[1].solver.step.max(1) as f64)
            / (lanes[0].wall / lanes[0].solver.step.max(1) as f64).max(1e-300);
        println!("step time {} / {}: {ratio:.3}", b.0, a.0);
        drop(rec);
        if let Some(f) = file {
            eprintln!("sphlab: recording written to {} (open with `rerun {}`)", f.display(), f.display());
        }
        let v = serde_json::json!({ "scenario": s.name, "model": "gas", "a": ra, "b": rb, "step_time_ratio_b_over_a": ratio });
        write_summary(args.control.summary.as_deref(), &v)?;
        finish(ok)
    })
}
