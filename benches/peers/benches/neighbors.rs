//! sphlab's neighbour search against splashsurf_lib and kiddo (see ../README.md).
//!
//! Ids: `<kind>/<size>/<param>/<library>/<threads>`, e.g.
//! `fixed_radius/125k/r2.0d/sphlab_rcut/1t` or `knn/1M/N55/kiddo_nearest_n/2t`; Criterion's
//! positional filter (a regex) selects a subset: `-- 125k`, `-- 'knn/1M'`, `-- '/2t$'`.

use criterion::{BenchmarkGroup, BenchmarkId, Criterion, SamplingMode, measurement::WallTime};
use rayon::{ThreadPool, ThreadPoolBuilder};
use sphlab_peers::{
    Cloud, SphlabKnnNearest, SphlabKnnUnion, SphlabRcut, check_agreement, kiddo_nearest_n,
    kiddo_within, kiddo_within_unsorted, splashsurf_flat, splashsurf_parallel,
};
use splashsurf_lib::neighborhood_search::FlatNeighborhoodList;
use std::hint::black_box;
use std::time::{Duration, Instant};

/// Lattice edges: 50³ = 125 000 and 100³ = 1 000 000 points.
const SIDES: [usize; 2] = [50, 100];
/// Fixed radii, in lattice spacings.
const RADII_D: [f32; 2] = [2.0, 2.4];
/// Neighbour counts of the kNN cases (the point itself included).
const NS: [usize; 2] = [35, 55];
/// Thread counts.
const THREADS: [usize; 2] = [1, 2];

/// Time `iters` runs of `work` inside `pool`. Only the call is timed: its result (kiddo's
/// freshly allocated lists; the others return a count) is dropped after the clock stops.
/// With `prime`, `work` runs once untimed before the first sample, so that the buffers it
/// reuses (sphlab's search objects, splashsurf's lists) are allocated to size, as in a
/// running solver. Filtered-out cases run nothing.
fn timed<T: Send>(
    group: &mut BenchmarkGroup<'_, WallTime>,
    name: &str,
    threads: usize,
    pool: &ThreadPool,
    prime: bool,
    mut work: impl FnMut() -> T + Send,
) {
    let mut primed = !prime;
    group.bench_function(BenchmarkId::new(name, format!("{threads}t")), |b| {
        if !primed {
            drop(pool.install(&mut work));
            primed = true;
        }
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let start = Instant::now();
                let out = pool.install(&mut work);
                total += start.elapsed();
                drop(black_box(out));
            }
            total
        })
    });
}

/// Sampling of a group: 10 samples of flat sampling (the same iteration count in every
/// sample, at least one: a slow case costs ~10 iterations, not the 55 of linear sampling);
/// longer measurement for the 1M lattice.
fn configure(group: &mut BenchmarkGroup<'_, WallTime>, cloud: &Cloud) {
    group.sample_size(10);
    group.sampling_mode(SamplingMode::Flat);
    if cloud.len() >= 1_000_000 {
        group.warm_up_time(Duration::from_secs(2));
        group.measurement_time(Duration::from_secs(8));
    } else {
        group.warm_up_time(Duration::from_secs(1));
        group.measurement_time(Duration::from_secs(3));
    }
}

fn fixed_radius(c: &mut Criterion, cloud: &Cloud, pools: &[(usize, ThreadPool)]) {
    let pv = cloud.particle_volume();
    for rd in RADII_D {
        let r = rd * cloud.spacing;
        let mut group = c.benchmark_group(format!("fixed_radius/{}/r{rd:.1}d", cloud.label()));
        configure(&mut group, cloud);
        for (t, pool) in pools {
            let t = *t;
            // Search objects are made once per case and reused from iteration to
            // iteration, as in the solver.
            let mut s = SphlabRcut::new(r, 1.0, pv);
            timed(&mut group, "sphlab_rcut", t, pool, true, || {
                s.run(&cloud.glam)
            });
            let mut s = SphlabRcut::new(r, 0.5, pv);
            timed(&mut group, "sphlab_rcut_cf0.5", t, pool, true, || {
                s.run(&cloud.glam)
            });
            drop(s);

            let mut lists = Vec::new();
            timed(&mut group, "splashsurf_par", t, pool, true, || {
                splashsurf_parallel(&cloud.nalgebra, r, &mut lists)
            });
            drop(lists);
            if t == 1 {
                // Sequential in splashsurf_lib: one thread only.
                let mut flat = FlatNeighborhoodList::default();
                timed(&mut group, "splashsurf_flat", t, pool, true, || {
                    splashsurf_flat(&cloud.nalgebra, r, &mut flat)
                });
            }

            timed(&mut group, "kiddo_within", t, pool, false, || {
                kiddo_within(&cloud.arrays, r)
            });
            timed(&mut group, "kiddo_within_unsorted", t, pool, false, || {
                kiddo_within_unsorted(&cloud.arrays, r)
            });
        }
        group.finish();
    }
}

fn knn(c: &mut Criterion, cloud: &Cloud, pools: &[(usize, ThreadPool)]) {
    let pv = cloud.particle_volume();
    for n in NS {
        let mut group = c.benchmark_group(format!("knn/{}/N{n}", cloud.label()));
        configure(&mut group, cloud);
        for (t, pool) in pools {
            let t = *t;
            let mut s = SphlabKnnNearest::new(n, pv);
            timed(&mut group, "sphlab_knn_nearest", t, pool, true, || {
                s.run(&cloud.glam)
            });
            drop(s);
            let mut s = SphlabKnnNearest::with_cell_factor(n, 1.26, pv);
            timed(
                &mut group,
                "sphlab_knn_nearest_cf1.26",
                t,
                pool,
                true,
                || s.run(&cloud.glam),
            );
            drop(s);
            let mut s = SphlabKnnUnion::new(n, pv);
            timed(&mut group, "sphlab_knn_union", t, pool, true, || {
                s.run(&cloud.glam)
            });
            drop(s);
            timed(&mut group, "kiddo_nearest_n", t, pool, false, || {
                kiddo_nearest_n(&cloud.arrays, n)
            });
        }
        group.finish();
    }
}

fn main() {
    let mut c = Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3))
        .configure_from_args();
    let pools: Vec<(usize, ThreadPool)> = THREADS
        .iter()
        .map(|&t| (t, ThreadPoolBuilder::new().num_threads(t).build().unwrap()))
        .collect();
    let clouds: Vec<Cloud> = SIDES.iter().map(|&n| Cloud::standard(n)).collect();

    // Untimed: every library must find the same neighbours on the 125k lattice.
    let started = Instant::now();
    pools[pools.len() - 1]
        .1
        .install(|| check_agreement(&clouds[0], &RADII_D, &NS));
    println!(
        "correctness check passed on the {} lattice ({:.1} s)",
        clouds[0].label(),
        started.elapsed().as_secs_f64()
    );

    for cloud in &clouds {
        fixed_radius(&mut c, cloud, &pools);
    }
    for cloud in &clouds {
        knn(&mut c, cloud, &pools);
    }
    c.final_summary();
}
