//! Physics checks at coarse resolution: momentum conservation, hydrostatic pressure,
//! a stable dam break with no leaks, determinism.

use crate::support::{FREE_BLOB, run};
use sphlab::bench::validate::{momentum_scale, swirl};

use sphlab::driver::End;
use sphlab::scenario;
use sphlab::solver::Solver;
use std::path::Path;

fn load(file: &str, overrides: &[&str]) -> scenario::Scenario {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    scenario::load(Path::new(file), &o).expect("scenario loads")
}

fn momentum_drift(method: &str) -> (f64, f64) {
    momentum_drift_with(&[format!("neighbors.method=\"{method}\"")])
}

fn momentum_drift_with(sets: &[String]) -> (f64, f64) {
    let s = scenario::load::from_str(FREE_BLOB, "blob.toml", sets).unwrap();
    let mut solver = Solver::new(s.setup());
    // A swirling, compressing velocity field so that every force term acts (the validation
    // matrix's blob case runs the same one).
    swirl(&mut solver);
    let p0 = solver.momentum();
    let scale = momentum_scale(&solver);
    let (outcome, _) = run(&mut solver, End::Steps(200), 0.0);
    assert!(outcome.completed, "{outcome:?}");
    assert_eq!(
        solver.particles.n_active, solver.particles.n_fluid,
        "no particle may leave"
    );
    ((solver.momentum() - p0).length(), scale)
}

#[test]
fn free_blob_conserves_momentum_rcut() {
    let (drift, scale) = momentum_drift("rcut");
    assert!(
        drift < 1e-5 * scale,
        "momentum drift {drift:e} vs scale {scale:e}"
    );
}

/// Each switch of the zero-energy study keeps the pair forces equal and opposite.
#[test]
fn free_blob_conserves_momentum_with_each_zero_energy_switch() {
    for extra in [
        "neighbors.smooth_cutoff=true",
        "sph.grad_h=true",
        "neighbors.walls_count=false",
        "sph.kernel=\"wendland\"",
        "sph.shifting=\"lind2012\"",
    ] {
        let (drift, scale) =
            momentum_drift_with(&["neighbors.method=\"knn\"".to_string(), extra.to_string()]);
        assert!(
            drift < 1e-5 * scale,
            "{extra}: momentum drift {drift:e} vs scale {scale:e}"
        );
    }
}

/// The Riemann scheme of Zhang, Hu & Adams 2017: its interface pressure P* is symmetric in
/// the pair, so with both methods (knn through the symmetrised kernel of eq. 1) every pair acts
/// equally on both particles; the compressing swirl makes its limiter dissipate.
#[test]
fn free_blob_conserves_momentum_with_the_riemann_scheme() {
    for method in ["rcut", "knn"] {
        let (drift, scale) = momentum_drift_with(&[
            format!("neighbors.method=\"{method}\""),
            "sph.scheme=\"zhang2017\"".to_string(),
        ]);
        assert!(
            drift < 1e-5 * scale,
            "{method} zhang2017: momentum drift {drift:e} vs scale {scale:e}"
        );
    }
}

#[test]
fn free_blob_conserves_momentum_knn() {
    // The N-nearest lists are not symmetric; the union lists and the symmetrised kernel of
    // eq. (1) must still make every pair act equally on both particles.
    let (drift, scale) = momentum_drift("knn");
    assert!(
        drift < 1e-5 * scale,
        "momentum drift {drift:e} vs scale {scale:e}"
    );
}

fn hydrostatic(method: &str) {
    let s = load(
        "scenarios/hydrostatic.toml",
        &[
            "spacing=0.01",
            &format!("neighbors.method=\"{method}\""),
            "time.end=0.6",
        ],
    );
    let mut solver = Solver::new(s.setup());
    let (outcome, series) = run(&mut solver, End::Time(0.6), 0.01);
    assert!(outcome.completed, "{outcome:?}");
    let g = 9.81;
    for (name, depth) in [("p_depth_60mm", 0.06), ("p_depth_30mm", 0.03)] {
        let p = series.get(name).unwrap();
        let settled: Vec<f64> = series
            .time
            .iter()
            .zip(p)
            .filter(|(t, _)| **t >= 0.4)
            .map(|(_, v)| *v)
            .collect();
        let mean = settled.iter().sum::<f64>() / settled.len() as f64;
        let want = 1000.0 * g * depth;
        let err = (mean - want).abs() / want;
        assert!(
            err < 0.05,
            "{method}: pressure at {depth} m is {mean:.1} Pa, want {want:.1} Pa ({:.1}% off)",
            100.0 * err
        );
    }
}

#[test]
fn hydrostatic_pressure_rcut() {
    hydrostatic("rcut");
}

#[test]
fn hydrostatic_pressure_knn() {
    hydrostatic("knn");
}

fn dam_break(method: &str) {
    let s = load(
        "scenarios/dam_break.toml",
        &[
            "spacing=0.0071438",
            &format!("neighbors.method=\"{method}\""),
        ],
    );
    let mut solver = Solver::new(s.setup());
    let e0 = solver.stats().kinetic_energy + solver.stats().potential_energy;
    let pe0 = solver.stats().potential_energy;
    let (outcome, series) = run(&mut solver, End::Time(1.0), 0.005);
    assert!(outcome.completed, "{method}: {outcome:?}");
    assert_eq!(
        solver.escaped, 0,
        "{method}: particles leaked through the walls"
    );
    let p = &solver.particles;
    let (lo, hi) = (solver.geometry.tank_min, solver.geometry.tank_max);
    for x in p.fluid_positions() {
        assert!(x.is_finite());
        assert!(x.x > lo.x - 0.5 * solver.spacing && x.x < hi.x + 0.5 * solver.spacing);
        assert!(x.y > lo.y - 0.5 * solver.spacing && x.y < hi.y + 0.5 * solver.spacing);
        assert!(x.z > lo.z - 0.5 * solver.spacing);
    }
    // Kinetic energy comes only from the potential energy released: KE + PE never exceeds
    // the initial total by more than a small fraction of the energy available.
    let ke = series.get("kinetic_energy").unwrap();
    let pe = series.get("potential_energy").unwrap();
    let available = pe0 - pe.iter().cloned().fold(f64::MAX, f64::min);
    assert!(available > 0.0);
    for (k, pe) in ke.iter().zip(pe) {
        assert!(k.is_finite());
        assert!(
            k + pe <= e0 + 0.02 * available,
            "{method}: energy grew: KE {k} + PE {pe} > E0 {e0}"
        );
    }
    assert!(
        ke.iter().cloned().fold(0.0, f64::max) > 0.1 * available,
        "the dam did not break"
    );
}

#[test]
fn dam_break_coarse_rcut() {
    dam_break("rcut");
}

#[test]
fn dam_break_coarse_knn() {
    dam_break("knn");
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    for method in ["rcut", "knn"] {
        let s = load(
            "scenarios/dam_break.toml",
            &[
                "spacing=0.0071438",
                &format!("neighbors.method=\"{method}\""),
            ],
        );
        let state = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut solver = Solver::new(s.setup());
                run(&mut solver, End::Steps(60), 0.0);
                let st = *solver.stats();
                let p = &solver.particles;
                (p.pos.clone(), p.vel.clone(), p.rho.clone(), st)
            })
        };
        let (a, b, c) = (state(1), state(2), state(2));
        assert!(a == b, "{method}: 1 thread vs 2");
        assert!(b == c, "{method}: 2 threads, twice");
    }
}

#[test]
fn switching_method_mid_run_carries_the_state_over() {
    let s = load("scenarios/dam_break.toml", &["spacing=0.0071438"]);
    let mut solver = Solver::new(s.setup());
    run(&mut solver, End::Steps(50), 0.0);
    let ke = solver.stats().kinetic_energy;
    let mut st = solver.search.settings;
    st.method = sphlab::neighbors::Method::Knn;
    st.cell_factor = 1.26;
    solver.set_neighbors(st);
    solver.step().unwrap();
    assert_eq!(
        solver.search.settings.method,
        sphlab::neighbors::Method::Knn
    );
    assert!((solver.stats().kinetic_energy - ke).abs() < 0.2 * ke + 1e-9);
    assert!(solver.stats().neighbors_min >= 2);
    run(&mut solver, End::Steps(100), 0.0);
    assert_eq!(solver.escaped, 0);
}

/// The skips leave out work, not physics: with nothing leaving the domain, a run with every
/// skip off (walls re-sorted each step, statistics every step, exit markers kept) ends in
/// exactly the same state, and its lazily computed statistics equal the eager ones.
#[test]
fn skips_do_not_change_the_results() {
    // rcut, and knn with cells of rN and of 1.26·rN: the far-cell skip changes which cells
    // are scanned and, in knn, which candidates are selected from.
    for (method, cell_factor) in [("rcut", "1.0"), ("knn", "1.0"), ("knn", "1.26")] {
        let s = load(
            "scenarios/dam_break.toml",
            &[
                "spacing=0.005",
                &format!("neighbors.method=\"{method}\""),
                &format!("neighbors.cell_factor={cell_factor}"),
            ],
        );
        let mut on = Solver::new(s.setup());
        let mut off = Solver::new(s.setup());
        off.skips = sphlab::solver::Skips::NONE;
        for k in 0..150 {
            if k == 75 {
                // A new cell edge half-way re-bins the walls: the search must then use
                // their new cell order (the skip keeps the walls' copy between binnings).
                for sv in [&mut on, &mut off] {
                    let mut ns = sv.search.settings;
                    ns.cell_factor *= 1.3;
                    sv.set_neighbors(ns);
                }
            }
            on.step().unwrap();
            off.step().unwrap();
        }
        assert_eq!(
            on.particles.pos, off.particles.pos,
            "{method} {cell_factor}"
        );
        assert_eq!(
            on.particles.rho, off.particles.rho,
            "{method} {cell_factor}"
        );
        assert_eq!(
            on.particles.vel, off.particles.vel,
            "{method} {cell_factor}"
        );
        assert_eq!(on.step, 150);
        assert_eq!(
            on.particles.cutoff, off.particles.cutoff,
            "{method} {cell_factor}"
        );
        assert_eq!(on.stats(), off.stats(), "{method} {cell_factor}");
        assert!(on.stats().kinetic_energy > 0.0);
    }
}

/// Retiring: side-gap particles that leave the domain stop being computed (skips on), and
/// stay active when retiring is switched off.
#[test]
fn leaving_particles_are_retired_only_with_the_skip() {
    let s = load("scenarios/side_gap.toml", &["spacing=0.01"]);
    let mut on = Solver::new(s.setup());
    let mut off = Solver::new(s.setup());
    off.skips = sphlab::solver::Skips::NONE;
    let n = on.particles.n_fluid;
    while on.time < 0.5 {
        on.step().unwrap();
    }
    while off.time < 0.5 {
        off.step().unwrap();
    }
    assert!(on.retired > 0, "nothing left the domain by t = 0.5 s");
    assert_eq!(on.particles.n_active + on.retired + on.escaped, n);
    assert_eq!(off.retired, 0);
    assert_eq!(off.particles.n_active + off.escaped, n);
}

/// Statistics are computed lazily from the last step's neighbour lists; reading them after
/// a switch of method (before the next step) must describe that step, not index lists the
/// new method has not built yet.
#[test]
fn statistics_read_after_a_switch_describe_the_last_step() {
    let s = load("scenarios/dam_break.toml", &["spacing=0.0095"]);
    let mut solver = Solver::new(s.setup());
    for _ in 0..5 {
        solver.step().unwrap();
    }
    let before = *solver.clone().stats();
    let mut knn = solver.search.settings;
    knn.method = sphlab::neighbors::Method::Knn;
    solver.set_neighbors(knn);
    assert_eq!(*solver.stats(), before);
    solver.step().unwrap();
    assert_eq!(solver.stats().neighbors_min, 35);
}

/// Σ m/ρ over the active fluid: the volume the particles stand for.
fn fluid_volume(s: &Solver) -> f64 {
    let p = &s.particles;
    p.rho[..p.n_active]
        .iter()
        .map(|&r| s.params.mass as f64 / r as f64)
        .sum()
}

/// Particle shifting (Lind et al. 2012) on the coarse dam break to 0.2 s (the surge has not
/// reached the far wall, whose run-up a shift changes), both methods: particles are moved (the
/// runs with and without it differ), nothing leaks and no particle is lost, so mass is kept, and
/// the fluid volume Σ m/ρ stays within 0.5% of the run without shifting; the free surface does
/// not swell: the highest particle (the top of the collapsing column) stands within half a
/// spacing of the run without shifting.
#[test]
fn lind2012_shifting_keeps_mass_and_volume_on_the_dam_break() {
    for method in ["rcut", "knn"] {
        let state = |shifting: &str| {
            let s = load(
                "scenarios/dam_break.toml",
                &[
                    "spacing=0.0071438",
                    &format!("neighbors.method=\"{method}\""),
                    &format!("sph.shifting=\"{shifting}\""),
                ],
            );
            let mut solver = Solver::new(s.setup());
            let (o, _) = run(&mut solver, End::Time(0.2), 0.0);
            assert!(o.completed, "{method} {shifting}: {o:?}");
            solver
        };
        let (plain, shifted) = (state("none"), state("lind2012"));
        let (a, b) = (&plain.particles, &shifted.particles);
        assert_eq!(shifted.escaped, 0, "{method}: leaked with shifting");
        assert_eq!(a.n_fluid, b.n_fluid, "{method}: fluid particles lost");
        assert_eq!(a.n_active, b.n_active, "{method}: particles retired");
        assert!(a.pos != b.pos, "{method}: shifting moved nothing");
        let (va, vb) = (fluid_volume(&plain), fluid_volume(&shifted));
        eprintln!(
            "{method}: volume {va:.6e} without shifting, {vb:.6e} with ({:+.3}%)",
            100.0 * (vb / va - 1.0)
        );
        assert!(
            (vb / va - 1.0).abs() < 0.005,
            "{method}: volume {vb} with shifting against {va}"
        );
        let top = |p: &sphlab::solver::Particles| {
            p.pos[..p.n_active]
                .iter()
                .map(|x| x.z)
                .fold(f32::NEG_INFINITY, f32::max)
        };
        let (ta, tb) = (top(a), top(b));
        eprintln!("{method}: highest particle {ta:.4} m without shifting, {tb:.4} m with");
        assert!(
            tb < ta + 0.5 * plain.spacing,
            "{method}: the surface swelled with shifting ({tb} against {ta})"
        );
    }
}

/// With free-slip walls no particle leaks through a wall of the coarse dam break (a/8) to 0.6 s
/// (past the far wall's impact and run-up), both methods, both schemes. The run-up at the far wall reaches the rim of the open tank at
/// about 0.4 s and spills over the side walls' top corners: those particles pass above the top
/// row of wall particles and count as over the top, not as leaks.
#[test]
fn free_slip_walls_do_not_leak_on_the_dam_break() {
    for scheme in ["delta_sph", "zhang2017"] {
        for method in ["rcut", "knn"] {
            let s = load(
                "scenarios/dam_break.toml",
                &[
                    "spacing=0.0071438",
                    "tank.slip=\"free\"",
                    &format!("neighbors.method=\"{method}\""),
                    &format!("sph.scheme=\"{scheme}\""),
                ],
            );
            let mut solver = Solver::new(s.setup());
            let (o, _) = run(&mut solver, End::Time(0.6), 0.0);
            assert!(o.completed, "{scheme} {method}: {o:?}");
            eprintln!(
                "{scheme} {method}: escaped {}, over the top {}",
                solver.escaped, solver.over_top
            );
            assert_eq!(
                solver.escaped, 0,
                "{scheme} {method}: leaked with free slip"
            );
        }
    }
}

/// The largest kinetic energy of the coarse dam break (a/8) to 0.3 s with `sets`.
fn largest_kinetic_energy(sets: &[&str]) -> f64 {
    let mut all = vec!["spacing=0.0071438"];
    all.extend_from_slice(sets);
    let s = load("scenarios/dam_break.toml", &all);
    let mut solver = Solver::new(s.setup());
    let (o, series) = run(&mut solver, End::Time(0.3), 0.002);
    assert!(o.completed, "{sets:?}: {o:?}");
    assert_eq!(solver.escaped, 0, "{sets:?}: leaked");
    series
        .get("kinetic_energy")
        .expect("the kinetic energy is sampled")
        .iter()
        .copied()
        .fold(0.0, f64::max)
}

/// The Riemann scheme with no-slip walls does not brake the dam break: its largest kinetic
/// energy is within 10% of the default δ-SPH scheme's (rcut and knn, a/8, to 0.3 s). With the
/// wall pairs' velocity jump taken along e_ij with the no-slip wall velocity, a particle
/// sliding along the floor saw an approaching partner in every oblique pair and the limiter
/// turned the slip into a pressure jump: 37% less (rcut, 0.0665 J against 0.1060 J).
#[test]
fn the_riemann_scheme_with_no_slip_walls_does_not_brake_the_dam_break() {
    for method in ["rcut", "knn"] {
        let m = format!("neighbors.method=\"{method}\"");
        let delta = largest_kinetic_energy(&[&m, "tank.slip=\"no_slip\""]);
        let riemann =
            largest_kinetic_energy(&[&m, "tank.slip=\"no_slip\"", "sph.scheme=\"zhang2017\""]);
        eprintln!(
            "{method}: largest kinetic energy {delta:.4} J (delta_sph), {riemann:.4} J (zhang2017)"
        );
        assert!(
            (riemann / delta - 1.0).abs() < 0.10,
            "{method}: zhang2017 with no-slip walls {riemann:.4} J against delta_sph {delta:.4} J"
        );
    }
}

/// Free slip without the last leak (issue 42 item 3, open): the dam break at the scene's own
/// a/16 (8,192 fluid particles) to 1 s with free-slip walls, both methods, the default scheme
/// and the Riemann one: no particle escapes through a wall (those that spill over the open
/// top's rim count as over the top, not as leaks). It fails today: knn with δ-SPH lets 20
/// particles through (measured by `sphlab bench validate`, row `knn-delta_sph-no_slip`, which
/// with ν = 0 is the same flow); rcut lets none through. A clamp of the fluid–wall pair
/// pressure at zero stopped the creep but took the wall's push from a particle in tension
/// next to a pressurised wall, and the default dam break blew up at the impact (t = 0.313 s).
/// Long tier (about 4 × 3 min on 2 threads in the test build).
#[test]
#[ignore = "long tier, and failing: knn leaks 20 particles at a/16 over 1 s (issue 42 item 3 open)"]
fn free_slip_walls_do_not_leak_at_a_16_over_1_s() {
    for scheme in ["delta_sph", "zhang2017"] {
        for method in ["rcut", "knn"] {
            let s = load(
                "scenarios/dam_break.toml",
                &[
                    "tank.slip=\"free\"",
                    &format!("neighbors.method=\"{method}\""),
                    &format!("sph.scheme=\"{scheme}\""),
                ],
            );
            let mut solver = Solver::new(s.setup());
            assert_eq!(solver.particles.n_fluid, 8192, "the scene's a/16");
            let (o, _) = run(&mut solver, End::Time(1.0), 0.0);
            assert!(o.completed, "{scheme} {method}: {o:?}");
            eprintln!(
                "{scheme} {method} a/16: escaped {}, over the top {}",
                solver.escaped, solver.over_top
            );
            assert_eq!(
                solver.escaped, 0,
                "{scheme} {method}: leaked with free slip"
            );
        }
    }
}

/// A particle that goes through a wall is counted as escaped and recorded with the time, its
/// identity, where it was past the wall, its velocity, acceleration and pressure
/// (`Solver::leaks`, the summary's
/// `particles.leaks`), so that a leak can be found: here one put below the floor's first row
/// of wall particles before the first step.
#[test]
fn a_leak_is_recorded_with_where_and_when() {
    let s = load("scenarios/dam_break.toml", &["spacing=0.0071438"]);
    let mut solver = Solver::new(s.setup());
    let dx = solver.spacing;
    let id = solver.particles.id[0];
    let x = solver.particles.pos[0];
    solver.particles.pos[0] = glam::Vec3A::new(x.x, x.y, -dx);
    solver.particles.vel[0] = glam::Vec3A::new(0.0, 0.0, -0.1);
    let (o, _) = run(&mut solver, End::Steps(3), 0.0);
    assert!(o.completed, "{o:?}");
    assert_eq!(solver.escaped, 1);
    assert_eq!(solver.leaks.len(), 1, "{:?}", solver.leaks);
    let leak = solver.leaks[0];
    assert_eq!(leak.id, id);
    assert!(leak.pos[2] < -0.5 * dx, "{leak:?}");
    assert!(leak.vel[2] < 0.0, "{leak:?}");
    assert!(leak.time > 0.0 && leak.time <= solver.time, "{leak:?}");
    assert!(
        leak.pressure.is_finite() && leak.acc.iter().all(|a| a.is_finite()),
        "{leak:?}"
    );
}
