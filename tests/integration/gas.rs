//! The gas model: the searches across the periodic seams (through the gas solver's images)
//! against brute force with minimum-image distances, knn_smooth's radii against a
//! brute-force solve, a coarse Sod L1 bound for each method, and the total energy and
//! momentum over 1,000 inviscid steps.

use glam::Vec3A;
use sphlab::bench::compressible::{SOD_WINDOW, sod_across, sod_errors};
use sphlab::gas::scenes::{Sod, WaveBox};
use sphlab::gas::{GasParams, GasSolver};
use sphlab::neighbors::{Method, SMOOTH_REACH, brute};
use sphlab::sph::CubicSpline;
use sphlab::sph::springel2002;

const INVISCID: GasParams = GasParams {
    gamma: 5.0 / 3.0,
    alpha: 0.0,
    beta: 2.0,
    alpha_u: 0.0,
    courant: 0.3,
    kernel: sphlab::sph::KernelKind::Cubic,
    fixed_dt: None,
    corrected_energy: false,
};

/// The partners of particle slot `i` as set-up indices (images mapped to their particles).
fn partners(s: &GasSolver, i: usize) -> Vec<u32> {
    let n = s.len();
    let q = &s.search;
    let mut v: Vec<u32> = q
        .interactions
        .row(i)
        .iter()
        .map(|&j| s.id[j as usize])
        .chain(
            q.walls
                .row(i)
                .iter()
                .map(|&j| s.id[q.images[j as usize - n] as usize]),
        )
        .collect();
    v.sort_unstable();
    v
}

/// After a few steps of a jittered, moving box, every method's lists are those of a
/// brute-force search with periodic distances (pairs within 10⁻⁵ of their cut-off may
/// differ: an image's coordinates are rounded), the knn cut-offs are the N-th periodic
/// distances, and knn_smooth's radii solve the h–ρ condition over all particles.
#[test]
fn periodic_lists_match_brute_force() {
    let scene = WaveBox {
        resolution: 10,
        amplitude: 0.3,
        compression: 0.3,
        jitter: 0.4,
        gamma: 5.0 / 3.0,
    };
    let n_count = 30;
    for method in Method::ALL {
        let mut s = GasSolver::new(scene.setup(method, n_count, GasParams::default())).unwrap();
        for _ in 0..5 {
            s.step().unwrap();
        }
        assert!(s.images > 0, "{method:?}: the search ran with images");
        let n = s.len();
        let mut pos = vec![Vec3A::ZERO; n];
        let mut radius = vec![0.0; n];
        for k in 0..n {
            pos[s.id[k] as usize] = s.pos[k];
            radius[s.id[k] as usize] = s.radius[k];
        }
        let bx = s.bx;
        let (_, nth) = brute::knn_periodic(&pos, n_count, &bx);
        let cut: Vec<f32> = match method {
            Method::Rcut => vec![s.search.settings.rcut; n],
            Method::Knn => nth.clone(),
            Method::KnnSmooth => (0..n)
                .map(|i| {
                    let bound = SMOOTH_REACH * nth[i];
                    let mut d: Vec<f32> = (0..n)
                        .filter(|&j| j != i)
                        .map(|j| bx.min_image(pos[i] - pos[j]).length())
                        .filter(|&r| r < bound)
                        .collect();
                    springel2002::solve_row(CubicSpline, n_count as f32, &mut d, nth[i], bound)
                        .radius
                })
                .collect(),
        };
        for i in 0..n {
            assert!(
                (radius[i] - cut[i]).abs() <= 1e-4 * cut[i],
                "{method:?} particle {i}: radius {} against {}",
                radius[i],
                cut[i]
            );
        }
        let want = brute::union_periodic(&pos, &cut, &bx);
        for k in 0..n {
            let i = s.id[k] as usize;
            let got = partners(&s, k);
            for (a, b) in [(&got, &want[i]), (&want[i], &got)] {
                for &j in a.iter().filter(|j| !b.contains(j)) {
                    let j = j as usize;
                    let d = bx.min_image(pos[i] - pos[j]).length();
                    let reach = cut[i].max(cut[j]);
                    assert!(
                        (d / reach - 1.0).abs() < 1e-4,
                        "{method:?}: pair {i}–{j} at {d}, cut-off {reach}"
                    );
                }
            }
        }
    }
}

/// Sod's shock tube at coarse resolution (24 dense particles per unit length, 15 552
/// particles, N = 120): L1(ρ) at t = 0.2 over |x| < 0.5 below 0.03 for every method
/// (measured 0.022 rcut, 0.023 knn, 0.020 knn_smooth; at N = 58, where the stretched lattice
/// spoils the star state, rcut's is 0.031 already at resolution 48).
#[test]
fn coarse_sod_l1_per_method() {
    let sod = Sod {
        resolution: 24,
        across: sod_across(24),
        gamma: 1.4,
    };
    for method in Method::ALL {
        let mut s = GasSolver::new(sod.setup(method, 120, GasParams::default())).unwrap();
        s.run_to(0.2).unwrap();
        let e = sod_errors(&s, SOD_WINDOW);
        assert!(e.particles > 7_000, "{e:?}");
        assert!(e.rho < 0.03, "{method:?}: L1(rho) {}", e.rho);
        assert!(e.v < 0.06 && e.p < 0.045, "{method:?}: {e:?}");
    }
}

/// The wave box of the energy tests: shear and sound waves, inviscid, on a jittered lattice.
const WAVES: WaveBox = WaveBox::CONSERVATION;

/// The largest relative change of the total energy over 1,000 steps of `share` of the
/// Courant-0.3 step, and the momentum within 10⁻⁵ of Σm|v| all along.
fn energy_drift(share: f32, corrected: bool) -> (f64, f64) {
    let p = GasParams {
        corrected_energy: corrected,
        ..INVISCID
    };
    let mut s = GasSolver::new(WAVES.setup(Method::KnnSmooth, 58, p)).unwrap();
    let dt = s.dt * share;
    s.params.fixed_dt = Some(dt);
    s.dt = dt;
    let e0 = s.totals();
    let scale: f64 = s
        .vel
        .iter()
        .map(|v| s.mass as f64 * v.length() as f64)
        .sum();
    let mut worst: f64 = 0.0;
    for _ in 0..1000 {
        s.step().unwrap();
        let e = s.totals();
        worst = worst.max((e.energy() / e0.energy() - 1.0).abs());
        for a in 0..3 {
            assert!(
                (e.momentum[a] - e0.momentum[a]).abs() < 1e-5 * scale,
                "momentum {:?} from {:?}",
                e.momentum,
                e0.momentum
            );
        }
    }
    (worst, e0.kinetic / e0.energy())
}

/// knn_smooth with its grad-h terms, inviscid, in a periodic box of shear and sound waves:
/// the total energy stays within 10⁻⁵ of its start over 1,000 steps of one eighth of the
/// Courant-0.3 step (4.9·10⁻⁶ measured), the momentum to round-off.
#[test]
fn inviscid_energy_over_1000_steps() {
    let (drift, kinetic) = energy_drift(0.125, false);
    assert!(kinetic > 0.02, "the flow carries energy");
    assert!(drift < 1e-5, "relative energy error {drift:e}");
}

/// At the full Courant-0.3 step the predicted energy update drifts (10⁻¹ over 1,000 steps:
/// its work does not pair with the accelerations); `gas.energy_update = "corrected"` takes
/// the second half kick's rate at the end-of-step velocities, and the error stays below
/// 5·10⁻⁴ (3.0·10⁻⁴ measured), at least 100× below the predicted one (337× measured).
#[test]
fn the_corrected_energy_update_does_not_drift() {
    let (predicted, _) = energy_drift(1.0, false);
    let (corrected, _) = energy_drift(1.0, true);
    assert!(corrected < 5e-4, "corrected: {corrected:e}");
    assert!(
        predicted > 100.0 * corrected,
        "predicted {predicted:e}, corrected {corrected:e}"
    );
}

/// The default energy update (issue 42 item 5) conserves the total energy to 10⁻³ over
/// 1,000 inviscid steps at the full Courant-0.3 step: the registry's default of
/// `gas.energy_update` is the corrected update (3.0·10⁻⁴ measured).
#[test]
fn the_default_energy_update_conserves_energy_at_the_default_step() {
    let default = GasParams::default();
    assert!(
        default.corrected_energy,
        "the default update is the corrected one"
    );
    let (drift, _) = energy_drift(1.0, default.corrected_energy);
    assert!(drift < 1e-3, "the default update: {drift:e}");
}

fn sphlab(args: &[&str]) -> (i32, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_sphlab"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("binary runs");
    let text =
        String::from_utf8_lossy(&out.stderr).to_string() + &String::from_utf8_lossy(&out.stdout);
    (out.status.code().unwrap_or(-1), text)
}

/// The shipped gas scenes run from `sphlab run` (Sod with its L1 errors in the summary) and
/// `sphlab compare` (two methods in one valid recording, the Sedov radius in the summary).
#[test]
fn gas_scenes_run_and_compare_from_the_command_line() {
    let dir = tempfile::tempdir().unwrap();
    let summary = dir.path().join("sod.json");
    let (code, text) = sphlab(&[
        "run",
        "scenarios/sod.toml",
        "--headless",
        "--quiet",
        "--set",
        "scene.resolution=24",
        "--summary",
        summary.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{text}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    assert_eq!(v["model"], "gas");
    assert_eq!(v["method"], "knn_smooth");
    let l1 = v["sod"]["l1_rho"].as_f64().unwrap();
    assert!(l1 > 0.0 && l1 < 0.03, "L1(rho) {l1}");
    assert_eq!(v["outcome"]["completed"], true);

    let rrd = dir.path().join("sedov.rrd");
    let summary = dir.path().join("sedov.json");
    let (code, text) = sphlab(&[
        "compare",
        "scenarios/sedov.toml",
        "--set",
        "scene.resolution=12",
        "--end",
        "0.01",
        "--a",
        "method=rcut",
        "--b",
        "method=knn",
        "--save",
        rrd.to_str().unwrap(),
        "--summary",
        summary.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{text}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    for run in ["a", "b"] {
        let r = v[run]["sedov"]["shock_radius"].as_f64().unwrap();
        assert!(r > 0.0, "{run}: {v}");
    }
    assert_eq!(v["a"]["method"], "rcut");
    assert_eq!(v["b"]["method"], "knn");
    assert!(std::fs::metadata(&rrd).unwrap().len() > 0);
    if let Ok(out) = std::process::Command::new("rerun")
        .args(["rrd", "verify", rrd.to_str().unwrap()])
        .output()
    {
        assert!(out.status.success(), "rerun rrd verify: {out:?}");
    }
}

/// Bad input to a gas scene: one message naming the file and the key, exit code 2, and the
/// commands that take liquid scenes only say which commands run it.
#[test]
fn bad_gas_input_is_refused_with_the_key() {
    for (args, needles) in [
        (
            vec!["run", "scenarios/sod.toml", "--set", "gas.gamma=0.5"],
            vec!["scenarios/sod.toml", "gas.gamma", "(1, 3]"],
        ),
        (
            vec![
                "run",
                "scenarios/sod.toml",
                "--set",
                "gas.energy_update=\"later\"",
            ],
            vec!["gas.energy_update", "predicted, corrected"],
        ),
        (
            vec!["run", "scenarios/sod.toml", "--set", "scene.colour=1"],
            vec!["scenarios/sod.toml", "colour"],
        ),
        (
            vec!["run", "scenarios/sod.toml", "--set", "scene.resolution=25"],
            vec!["scene.resolution", "even"],
        ),
        (
            vec!["run", "scenarios/sedov.toml", "--rcut", "0.1"],
            vec!["scenarios/sedov.toml", "rcut"],
        ),
        (
            vec!["run", "scenarios/sod.toml", "--set", "neighbors.count=1"],
            vec!["neighbors.count"],
        ),
        (
            vec!["run", "scenarios/sod.toml", "--vtk", "out/x"],
            vec!["--vtk", "gas"],
        ),
        (
            vec!["panel", "scenarios/sod.toml"],
            vec!["gas scene", "sphlab run"],
        ),
        (
            vec!["bench", "still", "scenarios/sod.toml"],
            vec!["gas scene", "sphlab run"],
        ),
        (
            vec![
                "compare",
                "scenarios/sod.toml",
                "--a",
                "method=rcut",
                "--b",
                "cfl=0.1",
            ],
            vec!["cfl", "method"],
        ),
    ] {
        let (code, text) = sphlab(&args);
        assert_eq!(code, 2, "{args:?}: {text}");
        for n in needles {
            assert!(text.contains(n), "{args:?}: `{n}` not in: {text}");
        }
        assert!(!text.contains("panicked"), "{args:?}: {text}");
    }
}

/// The study's key table of the gas scenes lists every gas parameter with the default its
/// declaration gives, so the document cannot drift from the registry.
#[test]
fn the_gas_key_table_is_the_declarations() {
    let doc = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/results/compressible.md"),
    )
    .unwrap();
    for p in sphlab::gas::params::ALL {
        let default = match p.default {
            sphlab::param::Fallback::Real(x) => format!("{x:?}").trim_end_matches(".0").to_string(),
            sphlab::param::Fallback::Choice(c) => format!("`{c}`"),
            _ => unreachable!("gas parameters have defaults"),
        };
        let row = doc
            .lines()
            .find(|l| l.starts_with(&format!("| `{}` |", p.key)))
            .unwrap_or_else(|| panic!("no row for `{}`", p.key));
        let cell = row.split('|').nth(2).unwrap().trim();
        assert!(
            cell == default || cell == format!("{default}.0"),
            "`{}`: the table says {cell}, the declaration {default}",
            p.key
        );
    }
}
