//! Mutated scenario files never make sphlab panic: each either loads (and then builds and
//! steps) or is refused with a message naming the file; and the binary, run on mutated files
//! with random flags, exits 0, 2 or 3, never by a panic, an abort or a signal.

use proptest::prelude::*;
use sphlab::scenario::{self, build::estimate_particles};
use sphlab::solver::Solver;
use std::panic::{AssertUnwindSafe, catch_unwind};

/// Every shipped scene, the STL one (its mesh found from `scenarios/`) included.
const SHIPPED: [&str; 6] = [
    include_str!("../../scenarios/dam_break.toml"),
    include_str!("../../scenarios/side_gap.toml"),
    include_str!("../../scenarios/hydrostatic.toml"),
    include_str!("../../scenarios/spheric_dam_obstacle.toml"),
    include_str!("../../scenarios/sloshing.toml"),
    include_str!("../../scenarios/dam_break_cylinder.toml"),
];

const NUMBERS: [&str; 12] = [
    "0",
    "-0.0",
    "-1",
    "1e30",
    "-1e30",
    "nan",
    "inf",
    "-inf",
    "1e-30",
    "123456789",
    "\"x\"",
    "[]",
];

/// Apply one mutation chosen by `kind` and `seed` to the text.
fn mutate(text: &str, kind: u8, seed: u64) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let pick = |n: usize| (seed as usize) % n.max(1);
    if text.is_empty() {
        // An earlier mutation truncated the file to nothing: nothing left to mutate.
        return String::new();
    }
    match kind % 6 {
        // Flip a byte.
        0 => {
            let mut b = text.as_bytes().to_vec();
            let k = pick(b.len());
            b[k] = (seed >> 8) as u8;
            String::from_utf8_lossy(&b).into_owned()
        }
        // Delete a line.
        1 => {
            let k = pick(lines.len());
            lines
                .iter()
                .enumerate()
                .filter(|(i, _)| *i != k)
                .map(|(_, l)| *l)
                .collect::<Vec<_>>()
                .join("\n")
        }
        // Duplicate a line (duplicate keys).
        2 => {
            let k = pick(lines.len());
            let mut v = lines.clone();
            v.insert(k, lines[k]);
            v.join("\n")
        }
        // Replace the value of a `key = value` line by an extreme value.
        3 | 4 => {
            let assigns: Vec<usize> = lines
                .iter()
                .enumerate()
                .filter(|(_, l)| l.contains(" = ") && !l.trim_start().starts_with('#'))
                .map(|(i, _)| i)
                .collect();
            if assigns.is_empty() {
                return text.to_string();
            }
            let k = assigns[pick(assigns.len())];
            let key = lines[k].split(" = ").next().unwrap();
            let val = NUMBERS[(seed >> 16) as usize % NUMBERS.len()];
            let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
            v[k] = format!("{key} = {val}");
            v.join("\n")
        }
        // Truncate the file, at a character boundary (a flipped byte may have left a
        // multi-byte replacement character).
        _ => {
            let mut k = pick(text.len());
            while !text.is_char_boundary(k) {
                k -= 1;
            }
            text[..k].to_string()
        }
    }
}

fn check(text: &str) {
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
        match scenario::load::from_str_in(text, "mutated.toml", &[], &dir) {
            Ok(s) => {
                // Only step scenes small enough for a test; the CLI refuses huge ones up front.
                if estimate_particles(&s) < 20_000.0 {
                    let mut solver = Solver::new(s.setup());
                    for _ in 0..3 {
                        if solver.step().is_err() {
                            break;
                        }
                    }
                }
            }
            Err(e) => {
                let m = e.to_string();
                assert!(
                    m.starts_with("mutated.toml"),
                    "message does not name the file: {m}"
                );
            }
        }
    }));
    assert!(outcome.is_ok(), "panicked on:\n{text}");
}

proptest! {
    // 10,000 cases: about 9 s on 2 cores (most mutations are refused before a build).
    #![proptest_config(ProptestConfig { cases: 10_000, ..ProptestConfig::default() })]

    #[test]
    fn mutated_scenarios_never_panic(which in 0usize..SHIPPED.len(), kinds in prop::collection::vec((any::<u8>(), any::<u64>()), 1..4)) {
        let mut text = SHIPPED[which].to_string();
        for (k, s) in kinds {
            text = mutate(&text, k, s);
        }
        check(&text);
    }
}

#[test]
fn every_numeric_key_accepts_or_rejects_every_extreme_value() {
    for base in SHIPPED {
        let lines: Vec<&str> = base.lines().collect();
        for (k, l) in lines.iter().enumerate() {
            if !l.contains(" = ") || l.trim_start().starts_with('#') {
                continue;
            }
            let key = l.split(" = ").next().unwrap();
            for val in NUMBERS {
                let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
                v[k] = format!("{key} = {val}");
                check(&v.join("\n"));
            }
        }
    }
}

/// Flags the binary fuzz draws from, each with values valid and not.
const FLAGS: [(&str, &[&str]); 12] = [
    ("--method", &["rcut", "knn", "octree", ""]),
    ("--neighbors", &["1", "35", "0", "-3", "100000", "x"]),
    ("--rcut", &["0.01", "0", "-1", "1e30", "nan"]),
    ("--cell-factor", &["1.26", "0.5", "0", "4.1", "inf"]),
    ("--skin", &["0", "0.1", "1", "2", "-0.1"]),
    ("--kernel", &["cubic", "wendland", "gauss"]),
    ("--threads", &["1", "2", "0", "65536"]),
    ("--end", &["0.001", "0", "-1", "nan"]),
    (
        "--set",
        &[
            "sph.scheme=\"zhang2017\"",
            "sph.shifting=\"lind2012\"",
            "tank.slip=\"free\"",
            "time.cfl=3",
            "fluid.speed_of_sound=0",
            "sph.grad_h=true",
            "nokey",
            "neighbors.smooth_cutoff=true",
        ],
    ),
    ("--density-range", &["995,1005", "1005,995", "a,b", ""]),
    ("--log-every", &["1", "0", "-1"]),
    ("--exact", &[]),
];

/// A small deterministic generator (SplitMix64), so that a failing case can be rerun.
fn next(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// `cases` runs of the binary on mutated shipped scenes with random flags, 2 steps each,
/// headless: each must exit 0 (ran), 2 (bad input, with a message) or 3 (blew up), never
/// panic, abort or die by a signal. Returns the count per exit code.
fn fuzz_binary(cases: usize, seed: u64) -> [usize; 4] {
    use std::process::{Command, Stdio};
    let dir = tempfile::tempdir().unwrap();
    let scenes = dir.path().join("scenarios");
    std::fs::create_dir_all(scenes.join("meshes")).unwrap();
    std::fs::copy(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/meshes/cylinder.stl"),
        scenes.join("meshes/cylinder.stl"),
    )
    .unwrap();
    let mut rng = seed;
    let mut counts = [0; 4];
    for case in 0..cases {
        let mut text = SHIPPED[case % SHIPPED.len()].to_string();
        // No mutation in a third of the cases: the flags alone are then on trial.
        for _ in 0..next(&mut rng) % 3 {
            let (k, s) = (next(&mut rng) as u8, next(&mut rng));
            text = mutate(&text, k, s);
        }
        let file = scenes.join(format!("case{case}.toml"));
        std::fs::write(&file, &text).unwrap();
        let mut args: Vec<String> = vec!["run".into(), file.display().to_string()];
        for _ in 0..next(&mut rng) % 3 {
            let (flag, values) = FLAGS[next(&mut rng) as usize % FLAGS.len()];
            args.push(flag.into());
            if !values.is_empty() {
                args.push(values[next(&mut rng) as usize % values.len()].into());
            }
        }
        args.extend(["--steps", "2", "--headless", "--quiet"].map(String::from));
        let mut child = Command::new(env!("CARGO_BIN_EXE_sphlab"))
            .args(&args)
            .current_dir(dir.path())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let started = std::time::Instant::now();
        let status = loop {
            if let Some(s) = child.try_wait().unwrap() {
                break s;
            }
            if started.elapsed().as_secs() > 120 {
                let _ = child.kill();
                panic!("case {case} ran over 2 minutes: sphlab {args:?}\n{text}");
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
        };
        let out = child.wait_with_output().unwrap();
        let msg = String::from_utf8_lossy(&out.stderr).to_string()
            + &String::from_utf8_lossy(&out.stdout);
        let code = status.code();
        assert!(
            matches!(code, Some(0 | 2 | 3)) && !msg.contains("panicked"),
            "case {case}: exit {code:?} (a signal when None): sphlab {args:?}\n{msg}\n--- scenario:\n{text}"
        );
        if code != Some(0) {
            assert!(
                !msg.trim().is_empty(),
                "case {case}: exit {code:?} without a message"
            );
        }
        counts[code.unwrap() as usize] += 1;
    }
    counts
}

/// 300 runs of the binary (about 7 s on 2 cores): measured 75 exits 0, 225 exits 2, none 3.
#[test]
fn the_binary_on_mutated_scenes_and_flags_exits_0_2_or_3() {
    let c = fuzz_binary(300, 2026);
    assert!(c[0] > 0 && c[2] > 0, "exits per code 0/1/2/3: {c:?}");
}

/// The loader's cell-count check uses the cell edge the search builds its grid with, rcut's
/// skin included (it left the skin out, and refused a 6 m free tank at cell factor 0.5 whose
/// grid is 546³ cells, below the 2·10⁸ limit): accepted with the default skin, refused
/// without one (600³ cells).
#[test]
fn the_cell_count_check_uses_the_search_cell_edge() {
    let scene = |skin: &str| {
        let sets = vec![
            "tank.max=[6.0, 6.0, 6.0]".to_string(),
            "neighbors.cell_factor=0.5".to_string(),
            format!("neighbors.skin={skin}"),
        ];
        scenario::load::from_str(sphlab::bench::validate::FREE_BLOB, "blob.toml", &sets)
    };
    let kept = scene("0.1").expect("546³ cells with the skin: accepted");
    let edge = kept.neighbor_settings().cell_edge(kept.particle_volume());
    assert!(
        (edge / (0.55 * kept.resolved_rcut()) - 1.0).abs() < 1e-5,
        "{edge}"
    );
    let e = scene("0").expect_err("600³ cells without a skin: refused");
    assert!(e.to_string().contains("neighbors.cell_factor"), "{e}");
}
