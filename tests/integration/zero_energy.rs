//! The zero-energy-mode study's instruments and its cure: the pressure residual and its
//! spectrum find an injected mode at its frequency, and on the sloshing tank the cure
//! (density diffusion) keeps knn's pressure noise low where plain knn's is high.

use sphlab::analysis::spectrum::power_spectrum;
use sphlab::analysis::zero_energy;
use sphlab::bench::zero_energy::{Case, StudyPlan, run_one};
use sphlab::scenario;
use sphlab::solver::Solver;
use std::path::Path;

fn scene(file: &str, sets: &[&str]) -> scenario::Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(file);
    let o: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    scenario::load(&path, &o).expect("scenario loads")
}

/// A checkerboard of pressure oscillating at f on top of the hydrostatic field, sampled at
/// irregular steps: the residual of every tracked particle peaks at f, for both methods.
#[test]
fn the_residual_spectrum_finds_an_injected_mode_at_its_frequency() {
    for method in ["rcut", "knn"] {
        let s = scene(
            "hydrostatic.toml",
            &["spacing=0.01", &format!("neighbors.method={method}")],
        );
        let mut solver = Solver::new(s.setup());
        solver.step().expect("a step builds the lists");
        let dx = solver.spacing;
        let (n, first) = (solver.particles.n_active, solver.particles.pos[0]);
        let sign: Vec<f32> = (0..n)
            .map(|i| {
                let q = ((solver.particles.pos[i] - first) / dx).round();
                if (q.x as i64 + q.y as i64 + q.z as i64) % 2 == 0 {
                    1.0
                } else {
                    -1.0
                }
            })
            .collect();
        let base: Vec<f32> = solver.particles.pressure.clone();
        let f_zem = s.fluid.speed_of_sound as f64 / (2.0 * dx as f64);
        let f = 0.4 * f_zem;
        let tracked: Vec<usize> = (0..n).step_by(n / 8).take(8).collect();
        let mut series = vec![(Vec::new(), Vec::new()); tracked.len()];
        let (mut t, mut k) = (0.0_f64, 1u64);
        while t < 0.1 {
            k = k.wrapping_mul(6364136223846793005).wrapping_add(1);
            t += 3e-5 * (1.0 + ((k >> 40) as f64 / (1u64 << 24) as f64));
            let a = 0.2
                * 1000.0
                * 9.81
                * solver.fluid_height
                * (2.0 * std::f64::consts::PI * f * t).sin() as f32;
            for i in 0..n {
                solver.particles.pressure[i] = base[i] + a * sign[i];
            }
            let inp = zero_energy::input(&solver);
            for (s, &i) in series.iter_mut().zip(&tracked) {
                s.0.push(t);
                s.1.push(zero_energy::residual(&inp, i) as f64);
            }
        }
        for (ts, xs) in &series {
            let peak = power_spectrum(ts, xs).dominant(0.02 * f_zem);
            assert!(
                (peak - f).abs() < 0.03 * f,
                "{method}: residual peaks at {peak:.1} Hz, mode at {f:.1} Hz"
            );
        }
    }
}

fn noise(sets: &str) -> f64 {
    let base = scene("sloshing.toml", &["spacing=0.01"]);
    let plan = StudyPlan {
        scenes: vec![],
        sets: vec![],
        coarsen: 1.0,
        variants: vec![],
        end: Some(0.6),
        tracked: 8,
        record: false,
        store: None,
    };
    let v = Case::parse(&format!("v:{sets}")).unwrap();
    let r = run_one(&base, &v, &plan, Path::new(".")).expect("run");
    assert!(r.failure.is_none(), "{sets}: {:?}", r.failure);
    eprintln!("{sets}: noise {:.3}", r.noise_late);
    r.noise_late
}

/// The README's study: on the sloshing tank at 1 cm, plain knn (the paper's: no density
/// diffusion) has a pressure noise of 0.18 over the second half of 0.6 s, and the cure
/// (Fourtakas' density diffusion, the default) brings it to 0.04; asserted as above 0.12
/// and below 0.06.
#[test]
fn density_diffusion_cures_knns_pressure_noise_on_the_sloshing_tank() {
    let plain = noise("method=knn,diffusion=none");
    let cured = noise("method=knn,diffusion=fourtakas");
    assert!(plain > 0.12, "plain knn's noise {plain}");
    assert!(cured < 0.06, "cured knn's noise {cured}");
}
