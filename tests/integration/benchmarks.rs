//! Checks of the benchmark machinery at coarse resolution: the surge front against
//! Martin & Moyce (1952), the calibration fit, and a reduced stability map.

use sphlab::bench::accuracy::{self, MARTIN_MOYCE};
use sphlab::bench::calibrate::fit_cubic;
use sphlab::bench::stress::{self, Sound};
use sphlab::bench::{PAPER_VARIANTS, configure};
use sphlab::driver::{self, Control, End, Series};
use sphlab::scenario;
use sphlab::solver::Solver;
use sphlab::sph::KernelKind;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

#[test]
fn reference_data_parse() {
    let r = accuracy::reference(MARTIN_MOYCE).unwrap();
    assert_eq!(r.front.len(), 15);
    assert_eq!(r.height.len(), 17);
    assert_eq!(r.front[0], (0.41, 1.11));
}

#[test]
fn error_measures_and_shift() {
    // A curve Z = T + 1 against points of Z = T + 1 shifted by 0.3 in T.
    let x: Vec<f64> = (0..100).map(|k| k as f64 * 0.05).collect();
    let y: Vec<f64> = x.iter().map(|t| t + 1.0).collect();
    let refs: Vec<(f64, f64)> = (1..8)
        .map(|k| (k as f64 * 0.5, k as f64 * 0.5 + 1.3))
        .collect();
    let (rms, max, n) = accuracy::errors(&x, &y, &refs, 0.0);
    assert_eq!(n, 7);
    assert!((rms - 0.3).abs() < 1e-9 && (max - 0.3).abs() < 1e-9);
    let (rms, _, _) = accuracy::errors(&x, &y, &refs, 0.3);
    assert!(rms < 1e-9);
}

#[test]
fn cubic_fit_recovers_a_cubic() {
    let pts: Vec<(f64, f64)> = (0..12)
        .map(|k| {
            let x = 1.0 + 0.2 * k as f64;
            (x, 2.0 * x * x * x - 3.0 * x * x + 0.5 * x - 7.0)
        })
        .collect();
    let c = fit_cubic(&pts);
    for (got, want) in c.iter().zip([-7.0, 0.5, -3.0, 2.0]) {
        assert!((got - want).abs() < 1e-6, "{c:?}");
    }
}

/// The surge front of a coarse dam break (8 particles across the column) follows the
/// experiment. Measured here: RMS 0.19 (A) and 0.21 (C) in Z = x/a over the table's 15
/// points, 0.045 and 0.04 once the time origin is shifted by the fitted −0.16…−0.18 in T
/// (the experiment's release was not instantaneous; published SPH comparisons shift by
/// ≈ 0.175). Tolerances: RMS < 0.35 (under three particle spacings, 0.375 in Z at a/8) and
/// < 0.1 with the shift, and the fitted shift must be negative (the simulated front leads).
#[test]
fn coarse_dam_break_front_follows_martin_moyce() {
    let base = scenario::load(
        Path::new("scenarios/dam_break.toml"),
        &["spacing=0.0071438".to_string()],
    )
    .unwrap();
    let refs = accuracy::reference(MARTIN_MOYCE).unwrap();
    for v in [&PAPER_VARIANTS[0], &PAPER_VARIANTS[2]] {
        let mut s = configure(&base, v, 35, 0.0);
        s.neighbors.rcut = None;
        let mut solver = Solver::new(s.setup());
        let ctl = Control {
            end: End::Time(0.2),
            sample_interval: 0.002,
            stop: Arc::new(AtomicBool::new(false)),
        };
        let mut series = Series::for_solver(&solver);
        let o = driver::run(&mut solver, &ctl, &mut series, &mut []);
        assert!(o.completed, "{o:?}");
        let c = accuracy::curves(&s, &series).unwrap();
        let (rms, max, n) = accuracy::errors(&c.big_t, &c.z, &refs.front, 0.0);
        let shift = accuracy::best_shift(&c, &refs);
        let (rms_s, _, _) = accuracy::errors(&c.big_t, &c.z, &refs.front, shift);
        eprintln!(
            "{}: front RMS {rms:.3} (max {max:.3}, {n} points); shift {shift:+.2}: RMS {rms_s:.3}",
            v.label
        );
        assert_eq!(n, refs.front.len(), "the run covers the table");
        assert!(rms < 0.35, "{}: front RMS error {rms}", v.label);
        assert!(
            rms_s < 0.1,
            "{}: front RMS error with the fitted shift {rms_s}",
            v.label
        );
        assert!(shift < 0.0, "{}: fitted shift {shift}", v.label);
    }
}

/// A reduced stability map: a moderate CFL completes for both methods, an absurd one is
/// detected as a blow-up (with step, particle and cause) rather than crashing. The falling
/// column at dx = 1 cm over 0.3 s: CFL 2.0 blew up at t = 0.02 s (rcut) and 0.25 s (knn) when
/// measured (the still tank no longer does at CFL 2 since the split density update).
#[test]
fn reduced_stability_map() {
    let s = scenario::load(
        Path::new("scenarios/dam_break.toml"),
        &["spacing=0.01".to_string()],
    )
    .unwrap();
    let plan = stress::StressPlan {
        scenarios: vec![(s, 0.3)],
        variants: PAPER_VARIANTS[..2].to_vec(),
        kernels: vec![KernelKind::Cubic],
        cfls: vec![0.2, 2.0],
        sounds: vec![Sound::Paper],
    };
    let dir = tempfile::tempdir().unwrap();
    let (md, results) = stress::run(&plan, 2, dir.path()).unwrap();
    assert_eq!(results.len(), 4);
    for r in &results {
        if r.cfl == 0.2 {
            assert!(r.completed, "{r:?}");
            assert!(r.sane(), "{r:?}");
            assert_eq!(r.escaped, 0);
            assert!(r.max_density_dev < 0.05);
        } else {
            let f = r.failure.as_deref().expect("CFL 2.0 must blow up");
            assert!(
                f.contains("blew up at step") && f.contains("likely cause"),
                "{f}"
            );
        }
    }
    for v in &PAPER_VARIANTS[..2] {
        assert_eq!(
            stress::largest_stable_cfl(&results, v, KernelKind::Cubic, &plan.cfls),
            Some(0.2)
        );
    }
    assert!(md.contains("Largest stable CFL"));
    assert!(dir.path().join("stress.csv").exists());
}

/// "Stable" is not "sane": a run that completed with a density deviation above 3× the one at
/// the sweep's smallest CFL, or a pressure noise above 0.25, is marked; one that blew up is
/// neither; the largest sane CFL is read from the sane runs only.
#[test]
fn the_stress_map_marks_runs_that_completed_outside_the_physical_band() {
    let run = |cfl: f32, dev: f64, noise: f64, completed: bool| stress::StressResult {
        scenario: "dam_break".into(),
        variant: PAPER_VARIANTS[0],
        kernel: KernelKind::Cubic,
        cfl,
        c: 15.0,
        completed,
        failure: (!completed).then(|| "blew up".into()),
        max_density_dev: dev,
        escaped: 0,
        max_speed_ratio: 1.0,
        energy_drift: 0.0,
        pressure_noise: noise,
        steps: 10,
        wall: 1.0,
        insane: None,
    };
    let mut r = vec![
        run(0.2, 0.010, 0.05, true),
        run(0.4, 0.029, 0.05, true), // 2.9×: sane
        run(0.6, 0.031, 0.05, true), // 3.1×: not sane
        run(0.8, 0.012, 0.30, true), // noisy: not sane
        run(1.0, 0.500, f64::NAN, false),
    ];
    stress::judge_sanity(&mut r);
    let sane: Vec<bool> = r.iter().map(|x| x.sane()).collect();
    assert_eq!(sane, [true, true, false, false, false]);
    assert!(
        r[2].insane
            .as_deref()
            .unwrap()
            .contains("density deviation")
    );
    assert!(r[3].insane.as_deref().unwrap().contains("pressure noise"));
    assert!(r[4].insane.is_none() && !r[4].stable());
    assert!(r[3].stable(), "a noisy run still completed");
}

/// The coarse dam break and a `bench scaling` plan of about 300 fluid particles, method A.
fn tiny_scaling(
    threads: Vec<usize>,
    rounds: usize,
    from: Option<f64>,
) -> (
    sphlab::scenario::Scenario,
    sphlab::bench::scaling::ScalingPlan,
) {
    let s = scenario::load(
        Path::new("scenarios/dam_break.toml"),
        &["spacing=0.02".into()],
    )
    .unwrap();
    let plan = sphlab::bench::scaling::ScalingPlan {
        fluid: vec![300],
        variants: PAPER_VARIANTS[..1].to_vec(),
        threads,
        n: 35,
        warmup: 1,
        steps: 2,
        min_time: 0.0,
        rounds,
        from,
        fresh: false,
        pair_loops: Vec::new(),
    };
    (s, plan)
}

/// `bench scaling` with rounds: both thread counts are measured, the report says how many
/// rounds ran, and every point has a positive step time and speed-up.
#[test]
fn scaling_with_rounds_reports_every_thread_count() {
    use sphlab::bench::scaling;
    let (s, plan) = tiny_scaling(vec![1, 2], 2, None);
    let out = tempfile::tempdir().unwrap();
    let md = scaling::run(&s, &plan, out.path()).unwrap();
    assert!(md.contains("2 round(s)"), "{md}");
    assert!(md.contains("from rest"), "{md}");
    let threads = std::fs::read_to_string(out.path().join("threads.md")).unwrap();
    let rows: Vec<&str> = threads.lines().filter(|l| l.contains("| A |")).collect();
    assert_eq!(rows.len(), 1, "{threads}");
    // fluid, method, pair loops, 1-thread and 2-thread ms, speed-up, the rounds' median
    // speed-up and their range (lo–hi), then one speed-up per phase.
    let cells: Vec<f64> = rows[0]
        .trim_matches('|')
        .split('|')
        .skip(3)
        .flat_map(|c| c.split('–'))
        .map(|c| c.trim().parse().unwrap())
        .collect();
    assert_eq!(cells.len(), 3 + 1 + 2 + 5, "{threads}");
    assert!(cells.iter().all(|x| *x > 0.0 && x.is_finite()), "{threads}");
    let (median, lo, hi) = (cells[3], cells[4], cells[5]);
    assert!(lo <= median && median <= hi, "{threads}");
}

/// `bench scaling --from T` times a developed flow: the points start at t = T (the state is
/// kept in OUT/.runs and read back by the next invocation), and the report says so.
#[test]
fn scaling_from_a_developed_flow_starts_at_that_time_and_keeps_the_state() {
    use sphlab::bench::scaling;
    let (s, plan) = tiny_scaling(vec![1], 1, Some(0.05));
    let out = tempfile::tempdir().unwrap();
    let md = scaling::run(&s, &plan, out.path()).unwrap();
    assert!(md.contains("steps start at t = 0.05 s"), "{md}");
    let kept: Vec<_> = std::fs::read_dir(out.path().join(".runs"))
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.path().extension().is_some_and(|x| x == "done"))
        .collect();
    assert_eq!(kept.len(), 1, "the developed state is kept");
    // Again: the same table of particles, read from the kept state.
    let md2 = scaling::run(&s, &plan, out.path()).unwrap();
    let rows = |m: &str| {
        m.lines()
            .filter(|l| l.contains("| A |"))
            .map(|l| l.split('|').take(3).collect::<String>())
            .collect::<Vec<_>>()
    };
    assert!(!rows(&md).is_empty(), "{md}");
    assert_eq!(rows(&md), rows(&md2));
}
