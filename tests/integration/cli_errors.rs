//! Bad input never panics: every class of bad scenario file and bad flag gets one clear
//! message naming the file and key, and exit code 2.

use std::path::{Path, PathBuf};
use std::process::Command;

const GOOD: &str = r#"
name = "tiny"
spacing = 0.02
[tank]
min = [0.0, 0.0, 0.0]
max = [0.2, 0.2, 0.2]
[[blocks]]
min = [0.0, 0.0, 0.0]
max = [0.1, 0.1, 0.1]
[time]
end = 0.01
"#;

fn sphlab(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_sphlab"))
        .args(args)
        .output()
        .expect("binary runs");
    let text =
        String::from_utf8_lossy(&out.stderr).to_string() + &String::from_utf8_lossy(&out.stdout);
    (out.status.code().unwrap_or(-1), text)
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Run `sphlab run FILE` on a file made from GOOD with `edit` applied; expect exit 2 and
/// every `needle` in the message.
fn bad_file(name: &str, edit: impl Fn(&str) -> String, needles: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let f = write(dir.path(), name, &edit(GOOD));
    let (code, msg) = sphlab(&["run", f.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 2, "{name}: exit code {code}, output:\n{msg}");
    assert!(
        msg.contains(name),
        "{name}: message does not name the file:\n{msg}"
    );
    for n in needles {
        assert!(msg.contains(n), "{name}: message lacks `{n}`:\n{msg}");
    }
    assert!(!msg.contains("panicked"), "{name}: panicked:\n{msg}");
}

#[test]
fn the_good_file_runs() {
    let dir = tempfile::tempdir().unwrap();
    let f = write(dir.path(), "good.toml", GOOD);
    let (code, msg) = sphlab(&["run", f.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 0, "{msg}");
    assert!(msg.contains("force-density"));
}

#[test]
fn syntax_error_names_the_line() {
    bad_file(
        "syntax.toml",
        |g| g.replace("spacing = 0.02", "spacing = = 0.02"),
        &["line 3"],
    );
}

#[test]
fn unknown_key() {
    bad_file(
        "unknown.toml",
        |g| g.replace("[time]", "[time]\nstop = 3"),
        &["unknown field `stop`"],
    );
}

#[test]
fn wrong_type() {
    bad_file(
        "type.toml",
        |g| g.replace("spacing = 0.02", "spacing = \"fine\""),
        &["spacing", "line 3"],
    );
}

#[test]
fn negative_spacing() {
    bad_file(
        "negative.toml",
        |g| g.replace("spacing = 0.02", "spacing = -0.02"),
        &["`spacing`", "> 0"],
    );
}

#[test]
fn empty_fluid() {
    bad_file(
        "empty.toml",
        |g| {
            g.replace(
                "[[blocks]]\nmin = [0.0, 0.0, 0.0]\nmax = [0.1, 0.1, 0.1]\n",
                "",
            )
        },
        &["`blocks`", "no fluid"],
    );
}

#[test]
fn fluid_outside_the_box() {
    bad_file(
        "outside.toml",
        |g| g.replace("max = [0.1, 0.1, 0.1]", "max = [0.1, 0.1, 0.5]"),
        &["`blocks.0`", "outside the tank"],
    );
}

#[test]
fn n_below_one() {
    bad_file(
        "n0.toml",
        |g| g.to_owned() + "[neighbors]\ncount = 0\n",
        &["`neighbors.count`", "at least 1"],
    );
}

#[test]
fn nan_value() {
    bad_file(
        "nan.toml",
        |g| g.replace("end = 0.01", "end = nan"),
        &["`time.end`"],
    );
}

#[test]
fn unknown_method_in_file() {
    bad_file(
        "method.toml",
        |g| g.to_owned() + "[neighbors]\nmethod = \"octree\"\n",
        &["octree", "rcut", "knn"],
    );
}

fn good_path(dir: &Path) -> String {
    write(dir, "good.toml", GOOD).to_str().unwrap().to_string()
}

fn bad_flags(extra: &[&str], needles: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let f = good_path(dir.path());
    let mut args = vec!["run", f.as_str(), "--quiet"];
    args.extend_from_slice(extra);
    let (code, msg) = sphlab(&args);
    assert_eq!(code, 2, "{extra:?}: exit {code}:\n{msg}");
    for n in needles {
        assert!(msg.contains(n), "{extra:?}: message lacks `{n}`:\n{msg}");
    }
    assert!(!msg.contains("panicked"), "{msg}");
}

#[test]
fn bad_flags_exit_2_with_a_message() {
    bad_flags(&["--neighbors", "0"], &["neighbors.count", "at least 1"]);
    bad_flags(
        &[
            "--method",
            "knn",
            "--neighbors",
            "500",
            "--set",
            "tank.walls=false",
        ],
        &["larger than the 125 particles"],
    );
    bad_flags(&["--cell-factor", "0"], &["neighbors.cell_factor", "≥ 0.5"]);
    bad_flags(&["--cell-factor", "-1"], &["neighbors.cell_factor"]);
    bad_flags(&["--rcut", "0"], &["neighbors.rcut"]);
    bad_flags(&["--rcut", "-0.1"], &["neighbors.rcut"]);
    bad_flags(&["--rcut", "5"], &["neighbors.rcut", "16 spacings"]);
    bad_flags(
        &["--rcut", "0.3", "--set", "tank.max=[0.2,0.2,0.25]"],
        &["neighbors.rcut", "larger than the tank"],
    );
    bad_flags(&["--method", "octree"], &["octree", "rcut, knn"]);
    bad_flags(&["--kernel", "gauss"], &["gauss", "cubic, wendland"]);
    bad_flags(&["--threads", "0"], &["--threads"]);
    bad_flags(&["--steps", "0"], &["--steps"]);
    bad_flags(&["--end", "-1"], &["--end"]);
    bad_flags(
        &["--summary", "/nonexistent-dir/s.json"],
        &["--summary", "does not exist"],
    );
    bad_flags(&["--set", "nokey"], &["KEY=VALUE"]);
    bad_flags(&["--set", "fluid.colour=3"], &["unknown field `colour`"]);
    bad_flags(&["--set", "spacing=0.00001"], &["spacing", "particles"]);
    // A million particles: 0.6 GB at 600 B each, but N = 10,000 neighbours each need
    // about 0.4 TB of lists; refused up front instead of ending in an out-of-memory abort.
    bad_flags(
        &[
            "--method",
            "knn",
            "--neighbors",
            "10000",
            "--set",
            "spacing=0.001",
        ],
        &["GiB", "fewer neighbours"],
    );
    // Contradicting settings.
    bad_flags(
        &[
            "--method",
            "knn",
            "--set",
            "sph.grad_h=true",
            "--set",
            "neighbors.smooth_cutoff=true",
        ],
        &["sph.grad_h", "neighbors.smooth_cutoff = false"],
    );
}

#[test]
fn missing_scenario_file() {
    let (code, msg) = sphlab(&["run", "/no/such/scene.toml"]);
    assert_eq!(code, 2);
    assert!(
        msg.contains("/no/such/scene.toml") && msg.contains("cannot read"),
        "{msg}"
    );
}

#[test]
fn summary_has_the_documented_fields() {
    let dir = tempfile::tempdir().unwrap();
    let f = good_path(dir.path());
    let s = dir.path().join("s.json");
    let (code, msg) = sphlab(&[
        "run",
        &f,
        "--quiet",
        "--steps",
        "20",
        "--summary",
        s.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{msg}");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&s).unwrap()).unwrap();
    for k in [
        "scenario",
        "config",
        "method",
        "neighbors",
        "rcut",
        "cell_factor",
        "kernel",
        "steps",
        "sim_time",
        "wall_time",
        "threads",
    ] {
        assert!(v.get(k).is_some(), "summary lacks {k}");
    }
    for k in ["fluid", "boundary", "active", "retired", "escaped"] {
        assert!(
            v["particles"].get(k).is_some(),
            "summary lacks particles.{k}"
        );
    }
    for k in [
        "moving",
        "collecting",
        "neighbors",
        "force-density",
        "stats",
    ] {
        assert!(
            v["phases"][k].as_f64().unwrap() >= 0.0,
            "summary lacks phases.{k}"
        );
    }
    assert_eq!(v["outcome"]["completed"], true);
    assert!(v["outcome"]["blew_up"].is_null());
    assert_eq!(v["steps"], 20);
    let n = v["series"]["time"].as_array().unwrap().len();
    for k in ["kinetic_energy", "mean_neighbors", "mean_cutoff"] {
        assert_eq!(v["series"][k].as_array().unwrap().len(), n, "series.{k}");
    }
}

#[test]
fn opening_outside_its_wall() {
    bad_file(
        "opening.toml",
        |g| {
            g.replace(
                "[[blocks]]",
                "[[tank.openings]]\nwall = \"x+\"\nmin = [0.05, 0.05]\nmax = [0.5, 0.1]\n\n[[blocks]]",
            )
        },
        &["`tank.openings.0`", "within its wall"],
    );
}

#[test]
fn out_of_range_parameters_name_their_range() {
    // The registry's bounds, as validation applies them.
    bad_file(
        "cfl.toml",
        |g| g.replace("end = 0.01", "end = 0.01\ncfl = 2.5"),
        &["`time.cfl`", "at most 2"],
    );
    bad_file(
        "cell.toml",
        |g| g.to_owned() + "[neighbors]\ncell_factor = 0.3\n",
        &["`neighbors.cell_factor`", "≥ 0.5"],
    );
    bad_file(
        "sound.toml",
        |g| g.to_owned() + "[fluid]\nspeed_of_sound = 0.0\n",
        &["`fluid.speed_of_sound`", "> 0"],
    );
}

#[test]
fn bad_obstacles_name_the_key_and_the_fix() {
    bad_file(
        "missing_mesh.toml",
        |g| format!("{g}[[obstacles]]\nkind = \"mesh\"\nfile = \"nowhere.stl\"\n"),
        &[
            "obstacles.0.file",
            "nowhere.stl",
            "relative to the scenario file",
        ],
    );
    bad_file(
        "not_stl.toml",
        |g| format!("{g}[[obstacles]]\nkind = \"mesh\"\nfile = \"not_stl.toml\"\n"),
        &["obstacles.0.file", "not a readable STL"],
    );
    bad_file(
        "box_outside.toml",
        |g| {
            format!(
                "{g}[[obstacles]]\nkind = \"box\"\nmin = [1.0, 1.0, 0.0]\nmax = [1.2, 1.2, 0.1]\n"
            )
        },
        &["obstacles.0", "outside the tank"],
    );
    bad_file(
        "thin_box.toml",
        |g| {
            format!(
                "{g}[[obstacles]]\nkind = \"box\"\nmin = [0.1, 0.0, 0.0]\nmax = [0.105, 0.2, 0.1]\n"
            )
        },
        &["obstacles.0", "thinner than the lattice"],
    );
    bad_file(
        "flat_sensor.toml",
        |g| {
            format!(
                "{g}[[probes]]\nkind = \"pressure\"\nname = \"p\"\nat = [0.1, 0.1, 0.0]\nnormal = [0.0, 0.0, 0.0]\n"
            )
        },
        &["probes.0.normal", "non-zero"],
    );
}

/// `sphlab panel --help` describes `--window-size` with its own sentence, and none of the
/// hidden screenshot flags (the doc comment of `--screenshot` once sat above `--window-size`).
#[test]
fn panel_help_describes_the_window_size_alone() {
    let (code, text) = sphlab(&["panel", "--help"]);
    assert_eq!(code, 0, "{text}");
    let at = text.find("--window-size").expect("--window-size is listed");
    // The flag's line and its continuation lines, up to the next flag.
    let mut lines = text[at..].lines();
    let first = lines.next().unwrap_or_default().to_string();
    let entry: String = std::iter::once(first)
        .chain(
            lines
                .take_while(|l| !l.trim_start().starts_with('-'))
                .map(str::to_string),
        )
        .collect::<Vec<_>>()
        .join("\n");
    assert!(entry.contains("The window's size in points"), "{entry}");
    assert!(!text.to_lowercase().contains("screenshot"), "{text}");
}
