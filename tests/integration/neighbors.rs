//! The fast neighbour searches must equal the O(n²) reference on random and jittered
//! lattice clouds, for rcut and for knn with `exact`, at cell factors 1.0 and 1.26.

use glam::Vec3A;
use proptest::prelude::*;
use sphlab::neighbors::cloud::search_cloud;
use sphlab::neighbors::{Method, NeighborSettings, brute, radius_for_count};

/// `n` points uniformly in a box of edge `edge`.
fn random_cloud(n: usize, edge: f32, seed: u64) -> Vec<Vec3A> {
    let mut s = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407)
        | 1;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 40) as f32 / (1u64 << 24) as f32
    };
    (0..n)
        .map(|_| Vec3A::new(next(), next(), next()) * edge)
        .collect()
}

/// A `k³` lattice of spacing `d` jittered by up to `jitter·d` on each axis.
fn jittered_lattice(k: usize, d: f32, jitter: f32, seed: u64) -> Vec<Vec3A> {
    let noise = random_cloud(k * k * k, 1.0, seed);
    let mut pts = Vec::new();
    for z in 0..k {
        for y in 0..k {
            for x in 0..k {
                let j = noise[pts.len()] * 2.0 - Vec3A::ONE;
                pts.push((Vec3A::new(x as f32, y as f32, z as f32) + j * jitter) * d);
            }
        }
    }
    pts
}

fn settings(
    method: Method,
    n: usize,
    rcut: f32,
    cell_factor: f32,
    exact: bool,
) -> NeighborSettings {
    NeighborSettings {
        method,
        neighbors: n,
        rcut,
        cell_factor,
        exact,
        smooth_cutoff: false,
        walls_count: true,
        skin: 0.0,
    }
}

fn check_rcut(points: &[Vec3A], r: f32, cell_factor: f32) {
    let got = search_cloud(
        points,
        settings(Method::Rcut, 35, r, cell_factor, false),
        1.0,
    );
    let want = brute::rcut(points, r);
    assert_eq!(got.interactions, want, "rcut lists differ from brute force");
    for (i, l) in got.interactions.iter().enumerate() {
        for &j in l {
            assert!(
                got.interactions[j as usize]
                    .binary_search(&(i as u32))
                    .is_ok(),
                "rcut lists not symmetric"
            );
        }
    }
}

fn check_knn_exact(points: &[Vec3A], n: usize, volume: f32, cell_factor: f32) {
    let got = search_cloud(
        points,
        settings(Method::Knn, n, 0.0, cell_factor, true),
        volume,
    );
    let (want, want_cut) = brute::knn(points, n);
    // The lists must be the true N nearest; where two points tie at the N-th distance
    // either may be taken (a jittered lattice can produce exact f32 ties).
    assert_eq!(got.nearest.len(), want.len());
    for (i, (g, w)) in got.nearest.iter().zip(&want).enumerate() {
        let d = |j: &u32| (points[i] - points[*j as usize]).length();
        let tol = 1e-6 * want_cut[i].max(1e-6);
        let differ: Vec<&u32> = g
            .iter()
            .filter(|j| !w.contains(j))
            .chain(w.iter().filter(|j| !g.contains(j)))
            .collect();
        assert!(
            g.len() == w.len() && differ.iter().all(|j| (d(j) - want_cut[i]).abs() <= tol),
            "knn (exact) lists differ from the true N nearest at row {i}: {g:?} vs {w:?}"
        );
    }
    for (a, b) in got.cutoff.iter().zip(&want_cut) {
        assert!((a - b).abs() <= 1e-5 * b.max(1e-6), "cut-off {a} vs {b}");
    }
    let union = brute::union(points, &got.cutoff);
    assert_eq!(
        got.interactions, union,
        "knn interaction sets differ from the union of both directions"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]

    #[test]
    fn rcut_equals_brute_force_on_random_clouds(n in 50usize..600, seed in any::<u64>(), r in 0.08f32..0.25, big in any::<bool>()) {
        let pts = random_cloud(n, 1.0, seed);
        check_rcut(&pts, r, if big { 1.26 } else { 1.0 });
    }

    #[test]
    fn rcut_equals_brute_force_on_jittered_lattices(k in 4usize..10, seed in any::<u64>(), ratio in 1.5f32..2.6, big in any::<bool>()) {
        let d = 0.01;
        let pts = jittered_lattice(k, d, 0.1, seed);
        check_rcut(&pts, ratio * d, if big { 1.26 } else { 1.0 });
    }

    #[test]
    fn knn_exact_equals_brute_force_on_random_clouds(n in 60usize..500, seed in any::<u64>(), nn in 2usize..60, big in any::<bool>()) {
        let pts = random_cloud(n, 1.0, seed);
        check_knn_exact(&pts, nn.min(n), 1.0 / n as f32, if big { 1.26 } else { 1.0 });
    }

    #[test]
    fn knn_exact_equals_brute_force_on_jittered_lattices(k in 5usize..9, seed in any::<u64>(), nn in prop::sample::select(vec![20usize, 35, 55]), big in any::<bool>()) {
        let d = 0.01;
        let pts = jittered_lattice(k, d, 0.1, seed);
        check_knn_exact(&pts, nn, d * d * d, if big { 1.26 } else { 1.0 });
    }
}

#[test]
fn smaller_cells_scan_more_rings_and_stay_exact() {
    let pts = random_cloud(400, 1.0, 7);
    check_rcut(&pts, 0.2, 0.5);
    check_rcut(&pts, 0.2, 0.34);
}

/// A knn build first looks within each point's last cut-off (5% wider): whatever those
/// cut-offs hold (the true ones, too small, too large, none), the lists are the same, and
/// the true N nearest.
#[test]
fn knn_builds_do_not_depend_on_the_last_cut_offs() {
    use sphlab::neighbors::cloud::CloudSearch;
    for (k, cell_factor) in [(14, 1.0), (14, 1.26)] {
        let pts = jittered_lattice(k, 0.07, 0.3, 5);
        let v = 0.07_f32.powi(3);
        let mut s = CloudSearch::new(settings(Method::Knn, 35, 0.0, cell_factor, true), v);
        s.run(&pts);
        let first = s.results();
        check_knn_exact(&pts, 35, v, cell_factor);
        let truth = s.cutoff.clone();
        type Guess = fn(f32) -> f32;
        let guesses: [(&str, Guess); 6] = [
            ("the true cut-offs", |c| c),
            ("a little small", |c| 0.97 * c),
            ("half", |c| 0.5 * c),
            ("a little large", |c| 1.04 * c),
            ("far too large", |c| 100.0 * c),
            ("none", |_| f32::NAN),
        ];
        for (what, guess) in guesses {
            let planted: Vec<f32> = truth.iter().map(|&c| guess(c)).collect();
            s.run_guessed(&pts, &planted);
            let again = s.results();
            assert_eq!(
                again.nearest, first.nearest,
                "{what}, cell factor {cell_factor}"
            );
            assert_eq!(again.interactions, first.interactions, "{what}");
            assert_eq!(
                again.cutoff.iter().map(|c| c.to_bits()).collect::<Vec<_>>(),
                first.cutoff.iter().map(|c| c.to_bits()).collect::<Vec<_>>(),
                "{what}"
            );
        }
    }
}

#[test]
fn knn_reports_inexact_particles_and_exact_widens_them() {
    // A sparse cloud with small cells: many N-th neighbours lie beyond L.
    let pts = random_cloud(300, 1.0, 11);
    let v = 1.0 / 300.0;
    let loose = search_cloud(&pts, settings(Method::Knn, 35, 0.0, 1.0, false), v);
    let cell = radius_for_count(35, v);
    let beyond = loose.cutoff.iter().filter(|&&c| c > cell).count();
    assert_eq!(loose.report.beyond_cell, beyond);
    assert!(
        beyond > 0,
        "the test cloud should have particles beyond one cell"
    );
    let exact = search_cloud(&pts, settings(Method::Knn, 35, 0.0, 1.0, true), v);
    assert!(exact.report.widened > 0);
    // Non-exact lists may only be worse than the true N nearest (farther cut-off).
    let (_, true_cut) = brute::knn(&pts, 35);
    for (c, t) in loose.cutoff.iter().zip(&true_cut) {
        assert!(*c >= t - 1e-6);
    }
}

#[test]
fn knn_with_fewer_candidates_than_n_counts_them() {
    let pts = random_cloud(40, 1.0, 3);
    let r = search_cloud(&pts, settings(Method::Knn, 35, 0.0, 0.3, false), 1.0 / 40.0);
    assert!(r.report.fewer_than_n > 0);
    assert!(r.nearest.iter().all(|l| l.len() <= 34));
}

/// The paper's knn (no `exact`): the N−1 nearest among the points of the 27 cells around a
/// point, and interaction partners `r_ij < max(c_i, c_j)` among the same 27 cells. Checked
/// against a brute-force reference restricted to those cells, so that the trimmed cell
/// visits and the guaranteed-radius shortcut of the selection change nothing.
#[test]
fn paper_knn_equals_the_27_cell_reference() {
    use sphlab::neighbors::cloud::CloudSearch;
    for (seed, nn, cell_factor) in [(5, 20, 1.0), (6, 35, 1.0), (7, 35, 1.26), (8, 55, 1.26)] {
        let pts = random_cloud(700, 1.0, seed);
        let mut cs = CloudSearch::new(
            settings(Method::Knn, nn, 0.0, cell_factor, false),
            1.0 / 700.0,
        );
        cs.run(&pts);
        let grid = &cs.search.grid;
        let cells: Vec<[usize; 3]> = cs.sorted.iter().map(|&p| grid.coords_clamped(p)).collect();
        let near = |a: [usize; 3], b: [usize; 3]| (0..3).all(|k| a[k].abs_diff(b[k]) <= 1);
        let m = nn - 1;
        let mut compared = 0;
        for (i, &x) in cs.sorted.iter().enumerate() {
            let block: Vec<usize> = (0..pts.len())
                .filter(|&j| j != i && near(cells[i], cells[j]))
                .collect();
            let mut union: Vec<u32> = block
                .iter()
                .filter(|&&j| {
                    let c = cs.cutoff[i].max(cs.cutoff[j]);
                    (x - cs.sorted[j]).length_squared() < c * c
                })
                .map(|&j| j as u32)
                .collect();
            union.sort_unstable();
            let mut got: Vec<u32> = cs.search.interactions.row(i).to_vec();
            got.sort_unstable();
            assert_eq!(got, union, "interaction partners of point {i} (N = {nn})");
            if block.len() < m {
                continue;
            }
            let mut d: Vec<(f32, u32)> = block
                .iter()
                .map(|&j| ((x - cs.sorted[j]).length_squared(), j as u32))
                .collect();
            d.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut want: Vec<u32> = d[..m].iter().map(|e| e.1).collect();
            want.sort_unstable();
            let mut nearest = cs.search.directed.row(i).to_vec();
            nearest.sort_unstable();
            assert_eq!(nearest, want, "N nearest of point {i} (N = {nn})");
            let rc = d[m - 1].0.sqrt();
            assert!(
                (cs.cutoff[i] - rc).abs() <= 1e-5 * rc,
                "cut-off of point {i}"
            );
            compared += 1;
        }
        assert!(
            compared > 500,
            "too few points with N candidates: {compared}"
        );
    }
}

/// The scalar candidate filter and the one this CPU selects (AVX-512 where it has it) give
/// the same lists, cut-offs and reports in both methods, including the paper's knn.
#[test]
fn scalar_and_vector_filters_give_the_same_lists() {
    use sphlab::neighbors::cloud::CloudSearch;
    use sphlab::neighbors::filter::Simd;
    let pts = jittered_lattice(14, 0.1, 0.3, 11);
    let v = 1e-3;
    for s in [
        settings(Method::Rcut, 35, 0.2, 1.0, false),
        settings(Method::Rcut, 35, 0.24, 0.5, false),
        settings(Method::Knn, 35, 0.0, 1.0, true),
        settings(Method::Knn, 55, 0.0, 1.26, true),
        settings(Method::Knn, 35, 0.0, 1.0, false),
    ] {
        let run = |simd: Simd| {
            let mut cs = CloudSearch::new(s, v);
            cs.search.filter.set_simd(simd);
            cs.run(&pts);
            assert_eq!(cs.search.filter.simd(), simd.available());
            cs.results()
        };
        let (a, b) = (run(Simd::Scalar), run(Simd::detect()));
        assert_eq!(a.interactions, b.interactions, "{s:?}");
        assert_eq!(a.nearest, b.nearest, "{s:?}");
        assert_eq!(a.cutoff, b.cutoff, "{s:?}");
        assert_eq!(a.report, b.report, "{s:?}");
    }
}

/// The solver's lists, walls included, against an O(n²) search over the fluid and every wall
/// particle after 30 steps of a coarse dam break (the fluid off its lattice and pressed on
/// the walls): rcut on 27 cells and on smaller cells (more rings), and exact knn, where walls
/// count towards N. The walls' lists must be the transpose of the fluid's wall partners.
#[test]
fn solver_lists_with_walls_equal_brute_force() {
    use sphlab::solver::Solver;
    for (method, cf, exact) in [
        ("rcut", "1.0", false),
        ("rcut", "0.5", false),
        ("knn", "1.0", true),
        ("knn", "1.26", true),
    ] {
        let s = sphlab::scenario::load(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/dam_break.toml"),
            &[
                "spacing=0.0095".to_string(),
                format!("neighbors.method=\"{method}\""),
                format!("neighbors.cell_factor={cf}"),
                format!("neighbors.exact={exact}"),
            ],
        )
        .unwrap();
        let mut solver = Solver::new(s.setup());
        solver.keep_nearest_lists(); // the test reads the N nearest
        for _ in 0..30 {
            solver.step().unwrap();
        }
        let (p, sr) = (&solver.particles, &solver.search);
        let n = p.n_active;
        let walls = p.n_fluid..p.n_fluid + p.n_wall;
        let (x, c, knn) = (&p.pos, &p.cutoff, method == "knn");
        let mut wall_pairs = 0;
        for i in 0..n {
            let d2 = |j: usize| (x[i] - x[j]).length_squared();
            let near = |j: usize| {
                let r = if knn {
                    c[i].max(c[j])
                } else {
                    sr.settings.rcut
                };
                d2(j) < r * r
            };
            let (want_f, want_w) = brute_partners(i, n, walls.clone(), near);
            let got_f = sorted(sr.interactions.row(i));
            let got_w = sorted(sr.walls.row(i));
            assert_eq!(got_f, want_f, "{method} {cf}: fluid partners of {i}");
            assert_eq!(got_w, want_w, "{method} {cf}: wall partners of {i}");
            wall_pairs += want_w.len();
            if knn {
                // The N − 1 nearest among fluid and walls; the cut-off is the farthest.
                let m = sr.settings.neighbors - 1;
                let mut d: Vec<(f32, u32)> = (0..n)
                    .filter(|&j| j != i)
                    .chain(walls.clone())
                    .map(|j| (d2(j), j as u32))
                    .collect();
                d.sort_by(|a, b| a.0.total_cmp(&b.0));
                let rc = d[m - 1].0.sqrt();
                assert!(
                    (c[i] - rc).abs() <= 1e-5 * rc,
                    "{method} {cf}: cut-off of {i}: {} vs {rc}",
                    c[i]
                );
                if d[m - 1].0 < d[m].0 {
                    // No tie at the N-th place (walls sit on a lattice).
                    let mut want: Vec<u32> = d[..m].iter().map(|e| e.1).collect();
                    let mut got = sr.directed.row(i).to_vec();
                    want.sort_unstable();
                    got.sort_unstable();
                    assert_eq!(got, want, "{method} {cf}: N nearest of {i}, walls included");
                }
            }
        }
        assert!(
            wall_pairs > 1000,
            "{method}: only {wall_pairs} fluid–wall pairs"
        );
        for (k, &w) in sr.wall_rows.iter().enumerate() {
            let want: Vec<u32> = (0..n as u32)
                .filter(|&i| sr.walls.row(i as usize).contains(&w))
                .collect();
            assert_eq!(sr.wall_lists.row(k), &want[..], "{method} {cf}: wall {w}");
        }
    }
}

/// Lists kept across steps (`neighbors.skin`, Verlet lists) against an O(n²) search at every
/// step of a coarse dam break in motion: for rcut, the lists within rcut; for knn, the true N
/// nearest (kept lists are exact whatever `exact` says), the cut-off at the N-th, its
/// smoothed field and the union lists built on the solver's cut-offs; the walls' lists the
/// transpose. Builds and reuses must both have happened, and the run must not depend on the
/// thread count. Long tier (`--include-ignored`): all six settings; the default tier runs two
/// of them ([`kept_lists_equal_brute_force_at_every_step_rcut_and_knn`]).
#[test]
#[ignore = "long tier (4 min): cargo test -- --include-ignored"]
fn kept_lists_equal_brute_force_at_every_step() {
    let configs: &[(&str, &[&str])] = &[
        ("rcut", &["neighbors.method=\"rcut\"", "neighbors.skin=0.1"]),
        (
            "rcut skin 0.4",
            &["neighbors.method=\"rcut\"", "neighbors.skin=0.4"],
        ),
        ("knn", &["neighbors.method=\"knn\"", "neighbors.skin=0.1"]),
        (
            "knn 1.26",
            &[
                "neighbors.method=\"knn\"",
                "neighbors.skin=0.2",
                "neighbors.cell_factor=1.26",
            ],
        ),
        (
            "knn smoothed",
            &[
                "neighbors.method=\"knn\"",
                "neighbors.skin=0.1",
                "neighbors.smooth_cutoff=true",
            ],
        ),
        (
            "knn walls out",
            &[
                "neighbors.method=\"knn\"",
                "neighbors.skin=0.1",
                "neighbors.walls_count=false",
            ],
        ),
    ];
    kept_lists_against_brute_force(configs);
}

/// [`kept_lists_equal_brute_force_at_every_step`] for rcut at the wide skin and knn at cell
/// factor 1.26, the settings whose lists are kept longest and whose cells are largest.
#[test]
fn kept_lists_equal_brute_force_at_every_step_rcut_and_knn() {
    kept_lists_against_brute_force(&[
        (
            "rcut skin 0.4",
            &["neighbors.method=\"rcut\"", "neighbors.skin=0.4"],
        ),
        (
            "knn 1.26",
            &[
                "neighbors.method=\"knn\"",
                "neighbors.skin=0.2",
                "neighbors.cell_factor=1.26",
            ],
        ),
    ]);
}

fn kept_lists_against_brute_force(configs: &[(&str, &[&str])]) {
    use sphlab::solver::Solver;
    for (label, sets) in configs {
        let mut overrides = vec!["spacing=0.0095".to_string()];
        overrides.extend(sets.iter().map(|s| s.to_string()));
        let s = sphlab::scenario::load(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/dam_break.toml"),
            &overrides,
        )
        .unwrap();
        let mut solver = Solver::new(s.setup());
        solver.keep_nearest_lists(); // the test reads the N nearest
        for step in 0..300 {
            solver.step().unwrap();
            check_solver_lists(&solver, &format!("{label}, step {step}"));
        }
        let v = &solver.search.verlet;
        assert!(
            v.builds >= 3 && v.reuses >= 100,
            "{label}: {} builds, {} steps on kept lists",
            v.builds,
            v.reuses
        );
        let state = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut solver = Solver::new(s.setup());
                solver.keep_nearest_lists(); // the test reads the N nearest
                for _ in 0..80 {
                    solver.step().unwrap();
                }
                let p = &solver.particles;
                (p.pos.clone(), p.vel.clone(), p.rho.clone())
            })
        };
        assert!(state(1) == state(2), "{label}: 1 thread vs 2");
    }
}

/// The O(n²) partners of row `i`: the fluid rows `0..n` other than `i`, and the walls,
/// for which `near` holds, in index order.
fn brute_partners(
    i: usize,
    n: usize,
    walls: std::ops::Range<usize>,
    near: impl Fn(usize) -> bool,
) -> (Vec<u32>, Vec<u32>) {
    let fluid = (0..n).filter(|&j| j != i && near(j)).map(|j| j as u32);
    let walls = walls.filter(|&w| near(w)).map(|w| w as u32);
    (fluid.collect(), walls.collect())
}

/// A list row in index order.
fn sorted(row: &[u32]) -> Vec<u32> {
    let mut v = row.to_vec();
    v.sort_unstable();
    v
}

/// The solver's current lists against an O(n²) search (see the test above).
fn check_solver_lists(solver: &sphlab::solver::Solver, label: &str) {
    use sphlab::neighbors::Method;
    let (p, sr) = (&solver.particles, &solver.search);
    let n = p.n_active;
    let walls = p.n_fluid..p.n_fluid + p.n_wall;
    let (x, c) = (&p.pos, &p.cutoff);
    let st = sr.settings;
    let knn = st.method == Method::Knn;
    let pv = solver.particle_volume();
    let rn = st.r_n(pv);
    for i in 0..n {
        let d2 = |j: usize| (x[i] - x[j]).length_squared();
        let near = |j: usize| {
            let r = if knn { c[i].max(c[j]) } else { st.rcut };
            d2(j) < r * r
        };
        let (want_f, want_w) = brute_partners(i, n, walls.clone(), near);
        let got_f = sorted(sr.interactions.row(i));
        let got_w = sorted(sr.walls.row(i));
        assert_eq!(got_f, want_f, "{label}: fluid partners of {i}");
        assert_eq!(got_w, want_w, "{label}: wall partners of {i}");
        if knn {
            // The true N − 1 nearest (walls among them when they count), searched within a
            // radius that holds them.
            let m = st.neighbors - 1;
            let reach = 4.0 * rn;
            let pool = (0..n)
                .filter(|&j| j != i)
                .chain(walls.clone().filter(|_| st.walls_count));
            let mut d: Vec<(f32, u32)> = pool
                .map(|j| (d2(j), j as u32))
                .filter(|e| e.0 < reach * reach)
                .collect();
            assert!(d.len() > m, "{label}: fewer than N within 4 rN of {i}");
            d.sort_by(|a, b| a.0.total_cmp(&b.0));
            let rc = d[m - 1].0.sqrt();
            let mut got = sr.directed.row(i).to_vec();
            got.sort_unstable();
            if d[m - 1].0 < d[m].0 {
                let mut want: Vec<u32> = d[..m].iter().map(|e| e.1).collect();
                want.sort_unstable();
                assert_eq!(got, want, "{label}: N nearest of {i}");
            }
            let raw = got
                .iter()
                .fold(0.0_f32, |a, &j| a.max(d2(j as usize)))
                .sqrt();
            assert!(
                (raw - rc).abs() <= 1e-6 * rc,
                "{label}: N-th neighbour of {i} at {raw}, true {rc}"
            );
            if st.smooth_cutoff {
                // The smoothed field from the raw cut-offs of i and its N − 1 nearest; the raw
                // ones are not kept, so they are recomputed here.
                let raw_of = |k: usize| {
                    sr.directed
                        .row(k)
                        .iter()
                        .fold(0.0_f32, |a, &j| {
                            a.max((x[k] - x[j as usize]).length_squared())
                        })
                        .sqrt()
                };
                let ci = raw_of(i);
                let (mut num, mut den) = (ci, 1.0_f32);
                for &j in &got {
                    let j = j as usize;
                    let q = (1.0 - d2(j) / (ci * ci)).max(0.0);
                    let cj = if j < n { raw_of(j) } else { rn };
                    num += q * q * cj;
                    den += q * q;
                }
                let want = num / den;
                assert!(
                    (c[i] - want).abs() <= 1e-5 * want,
                    "{label}: smoothed cut-off of {i}: {} vs {want}",
                    c[i]
                );
            } else {
                assert!(
                    (c[i] - rc).abs() <= 1e-6 * rc,
                    "{label}: cut-off of {i}: {} vs {rc}",
                    c[i]
                );
            }
        }
    }
    for (k, &w) in sr.wall_rows.iter().enumerate() {
        let want: Vec<u32> = (0..n as u32)
            .filter(|&i| sr.walls.row(i as usize).contains(&w))
            .collect();
        assert_eq!(sr.wall_lists.row(k), &want[..], "{label}: wall {w}");
    }
}

/// A knn re-selection that cannot be proved to be the N nearest falls back to a fresh
/// search within the same step: on the dam break with a wide skin, where the surge's
/// leading rows grow their cut-off towards the kept candidates' reach, the fallback runs
/// and every step's lists (after it too) equal the brute-force N nearest.
#[test]
fn a_failed_knn_reselection_falls_back_to_a_fresh_search() {
    use sphlab::solver::Solver;
    let s = sphlab::scenario::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/dam_break.toml"),
        &[
            "spacing=0.0095".to_string(),
            "neighbors.method=\"knn\"".to_string(),
            "neighbors.skin=0.6".to_string(),
        ],
    )
    .unwrap();
    let mut solver = Solver::new(s.setup());
    solver.keep_nearest_lists(); // the test reads the N nearest
    let mut checked_after_fallback = 0;
    for step in 0..400 {
        let before = solver.search.verlet.fallbacks;
        solver.step().unwrap();
        if solver.search.verlet.fallbacks > before || step % 10 == 0 {
            check_solver_lists(&solver, &format!("knn skin 0.6, step {step}"));
            checked_after_fallback += (solver.search.verlet.fallbacks > before) as usize;
        }
    }
    let v = &solver.search.verlet;
    assert!(
        v.fallbacks >= 1,
        "no fallback in 400 steps ({} builds, {} reuses)",
        v.builds,
        v.reuses
    );
    assert!(v.reuses >= 100, "{} reuses", v.reuses);
    assert_eq!(checked_after_fallback as u64, v.fallbacks);
}

/// Switching the method between steps gives the new method's lists, cut-offs and forces at
/// once: the next step (its first kick, the split update's first half) is the one a run
/// with those settings from the start takes. At a fixed dt, a run switched before its first
/// step equals one built with the other method, to the rounding of sums taken in another
/// order; each way.
#[test]
fn a_switch_before_a_step_is_the_new_methods_step() {
    use sphlab::solver::Solver;
    let load = |method: &str| {
        sphlab::scenario::load(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/dam_break.toml"),
            &[
                "spacing=0.0143".to_string(),
                format!("neighbors.method=\"{method}\""),
                "time.dt=2e-4".to_string(),
            ],
        )
        .unwrap()
    };
    // A switch to knn_smooth sums the densities at once, as its own start does; a switch away
    // from it carries the summed densities over (the state is kept), so it is not compared.
    for (from, to) in [
        ("rcut", "knn"),
        ("knn", "rcut"),
        ("knn", "knn_smooth"),
        ("rcut", "knn_smooth"),
    ] {
        let target = load(to);
        let mut switched = Solver::new(load(from).setup());
        switched.set_neighbors(target.neighbor_settings());
        let mut direct = Solver::new(target.setup());
        for _ in 0..20 {
            switched.step().unwrap();
            direct.step().unwrap();
        }
        let (a, b) = (&switched.particles, &direct.particles);
        let n = a.n_active;
        assert_eq!(n, b.n_active);
        // By particle: the two may order particles within a cell differently (each was
        // sorted from another order), which only changes the order of the sums.
        let by_id = |p: &sphlab::solver::Particles| {
            let mut v: Vec<(u32, glam::Vec3A, f32)> =
                (0..n).map(|i| (p.id[i], p.pos[i], p.rho[i])).collect();
            v.sort_by_key(|e| e.0);
            v
        };
        let (a, b) = (by_id(a), by_id(b));
        let dx = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x.1 - y.1).length())
            .fold(0.0, f32::max);
        let drho = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x.2 - y.2).abs())
            .fold(0.0, f32::max);
        // Measured: 0 and 6.6e-10 m, densities equal; with the old lists in the first step
        // 2.3e-6 m and 0.028 kg/m³.
        assert!(dx < 1e-7, "{from} → {to}: positions differ by {dx:e} m");
        assert!(
            drho < 1e-3,
            "{from} → {to}: densities differ by {drho:e} kg/m³"
        );
    }
}
