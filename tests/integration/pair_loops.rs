//! The tiled pair loops (`sph::tiles`: AVX-512, AVX2, baseline) against the scalar reference,
//! for both methods, both kernels and every option of the pair passes: the tiled forms agree
//! with each other bit for bit, and with the scalar loops to round-off.

use glam::Vec3A;
use sphlab::scenario;
use sphlab::solver::Solver;
use sphlab::sph::{DensityUpdate, PairLoops};
use std::path::Path;

/// The options of the pair passes, one change from the defaults at a time (plus the two
/// viscosities with both wall conditions).
const OPTIONS: &[&[&str]] = &[
    &[],
    &["sph.density_diffusion=none"],
    &["sph.density_diffusion=molteni"],
    &["sph.density_diffusion=antuono"],
    &["sph.scheme=zhang2017"],
    &["tank.slip=free"],
    // A viscosity far above water's, so that a lost laminar term shows above round-off.
    &["fluid.viscosity=1e-3"],
    &["fluid.viscosity=1e-3", "tank.slip=free"],
    &["sph.scheme=zhang2017", "tank.slip=free"],
    &["sph.density=summation"],
    &["time.density_update=end"],
];

/// A collapsing dam break at 1 cm after 40 steps with the scalar loops.
fn developed(method: &str, kernel: &str, options: &[&str]) -> Solver {
    let mut sets = vec![
        "spacing=0.01".to_string(),
        format!("neighbors.method={method}"),
        format!("sph.kernel={kernel}"),
    ];
    sets.extend(options.iter().map(|s| s.to_string()));
    let s = scenario::load(Path::new("scenarios/dam_break.toml"), &sets).expect("scenario");
    let mut solver = Solver::new(s.setup());
    // knn with summation density: a corner particle's truncated sum starts 46% below ρ0 at
    // this coarse spacing (its pressure is clamped at zero); the pair passes are what is
    // compared here.
    solver.limits.max_density_deviation = 0.9;
    assert!(solver.set_pair_loops(PairLoops::Scalar));
    for _ in 0..40 {
        if let Err(e) = solver.step() {
            panic!("{method}, {kernel}, {options:?}: {e:?}");
        }
    }
    solver
}

/// What one step with `loops` gives from `start`: accelerations, density rates, densities
/// and positions of the fluid. `end`: advance the density once at the end of the step, so that
/// the density rate and the accelerations come from one pass over the same state (with the
/// split update the first half's round-off in ρ goes through the stiff equation of state
/// into the second: with the Riemann scheme's pressure jump, 1 ulp of ρ0 moves a pair's
/// density rate by ≈ 0.01 kg/m³/s at 1 cm).
fn one_step(
    start: &Solver,
    loops: PairLoops,
    end: bool,
) -> (Vec<Vec3A>, Vec<f32>, Vec<f32>, Vec<Vec3A>) {
    let mut s = start.clone();
    assert!(s.set_pair_loops(loops));
    if end {
        s.params.density_update = DensityUpdate::End;
    }
    s.step().expect("no blow-up");
    let p = &s.particles;
    let n = p.n_active;
    (
        p.acc[..n].to_vec(),
        p.drho[..n].to_vec(),
        p.rho[..n].to_vec(),
        p.pos[..n].to_vec(),
    )
}

fn largest(v: impl Iterator<Item = f32>) -> f32 {
    v.fold(0.0, f32::max)
}

#[test]
fn tiled_pair_loops_agree_with_the_scalar_reference_for_every_option() {
    let tiled: Vec<PairLoops> = [PairLoops::Sse2, PairLoops::Avx2, PairLoops::Avx512]
        .into_iter()
        .filter(|l| l.supported())
        .collect();
    let mut worst = (0.0_f32, 0.0_f32, 0.0_f32);
    for method in ["rcut", "knn"] {
        for kernel in ["cubic", "wendland"] {
            for options in OPTIONS {
                let case = format!("{method}, {kernel}, {options:?}");
                let start = developed(method, kernel, options);
                let (acc, drho, _, _) = one_step(&start, PairLoops::Scalar, true);
                let (_, _, rho, _) = one_step(&start, PairLoops::Scalar, false);
                let a_scale = largest(acc.iter().map(|a| a.length()));
                let d_scale = largest(drho.iter().map(|d| d.abs()));
                let first = one_step(&start, tiled[0], false);
                for &loops in &tiled {
                    let (ta, td, tr, tp) = one_step(&start, loops, false);
                    // Every tiled form: the same numbers, bit for bit.
                    let bits = |v: &[Vec3A]| -> Vec<u32> {
                        v.iter()
                            .flat_map(|a| a.to_array().map(f32::to_bits))
                            .collect()
                    };
                    assert_eq!(bits(&ta), bits(&first.0), "{case}: {loops} accelerations");
                    assert_eq!(
                        td.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                        first.1.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                        "{case}: {loops} density rates"
                    );
                    assert_eq!(bits(&tp), bits(&first.3), "{case}: {loops} positions");
                    // Against the scalar loops: the summation order only.
                    let (ta, td, _, _) = one_step(&start, loops, true);
                    let ea = largest(acc.iter().zip(&ta).map(|(a, b)| (*a - *b).length()));
                    let ed = largest(drho.iter().zip(&td).map(|(a, b)| (a - b).abs()));
                    let er = largest(rho.iter().zip(&tr).map(|(a, b)| (a - b).abs() / a));
                    // Summation density: the densities' round-off (a few ulps of ρ0) goes
                    // through the stiff equation of state, Δp = c²Δρ ≈ 0.02 Pa, and the
                    // pressure terms m·Δp/ρ²·|∇W| ≈ 7e-4 m/s² per pair at 1 cm add up over a
                    // row to ≈ 2e-4 of the largest acceleration; continuity density only moves
                    // by dt·Δ(dρ/dt).
                    let tol = if options.contains(&"sph.density=summation") {
                        1e-3
                    } else {
                        1e-4
                    };
                    assert!(
                        ea <= tol * a_scale,
                        "{case}: {loops} accelerations differ by {ea} (scale {a_scale})"
                    );
                    assert!(
                        ed <= 1e-4 * d_scale.max(1e-3),
                        "{case}: {loops} density rates differ by {ed} (scale {d_scale})"
                    );
                    assert!(
                        er <= 1e-6,
                        "{case}: {loops} densities differ by {er} relative"
                    );
                    worst.0 = worst.0.max(ea / a_scale);
                    worst.1 = worst.1.max(ed / d_scale.max(1e-3));
                    worst.2 = worst.2.max(er);
                }
            }
        }
    }
    eprintln!(
        "tiled against scalar, largest relative differences: acceleration {:.1e}, density rate {:.1e}, density {:.1e}",
        worst.0, worst.1, worst.2
    );
}

/// The bytes of the pair cache after a step of `start` with `loops`.
fn pair_cache_after_a_step(start: &Solver, loops: PairLoops) -> usize {
    let mut s = start.clone();
    assert!(s.set_pair_loops(loops));
    s.step().expect("no blow-up");
    let parts = s.memory_parts();
    parts
        .iter()
        .find(|(name, _)| *name == "pair cache")
        .unwrap()
        .1
}

/// A uniform kernel's gradients are evaluated afresh in every tiled pass, so rcut holds no
/// pair cache with the tiles (the accuracy test above shows the same numbers); the
/// symmetrised kernel (knn) and the scalar reference keep them.
#[test]
fn tiles_keep_the_pair_cache_only_for_the_symmetrised_kernel() {
    for method in ["rcut", "knn"] {
        let start = developed(method, "cubic", &[]);
        assert!(
            pair_cache_after_a_step(&start, PairLoops::Scalar) > 0,
            "{method}"
        );
        for loops in [PairLoops::Sse2, PairLoops::Avx2, PairLoops::Avx512] {
            if !loops.supported() {
                continue;
            }
            let bytes = pair_cache_after_a_step(&start, loops);
            if method == "rcut" {
                assert_eq!(bytes, 0, "{method}, {loops}");
            } else {
                assert!(bytes > 0, "{method}, {loops}");
            }
        }
    }
}

#[test]
fn tiled_pair_loops_do_not_depend_on_the_thread_count() {
    for method in ["rcut", "knn"] {
        thread_count_free(method);
    }
}

fn thread_count_free(method: &str) {
    let start = developed(method, "cubic", &[]);
    let loops = PairLoops::detect();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut s = start.clone();
            s.set_pair_loops(loops);
            for _ in 0..5 {
                s.step().unwrap();
            }
            let p = &s.particles;
            p.pos[..p.n_active]
                .iter()
                .chain(&p.vel[..p.n_active])
                .flat_map(|a| a.to_array().map(f32::to_bits))
                .chain(p.rho[..p.n_active].iter().map(|r| r.to_bits()))
                .collect::<Vec<u32>>()
        })
    };
    assert_eq!(run(1), run(2), "{method}, {loops}: 1 thread against 2");
}
