//! Checkpoints and restart: a run stopped at a checkpoint and resumed from the file ends
//! bitwise where the uninterrupted run ends (one thread), for each method and each option
//! that keeps state between steps; damaged files are refused; `sphlab run --resume`
//! continues the summary and the recording.

use sphlab::driver::checkpoint::{self, Checkpoint, CheckpointError, Checkpoints, Invalid};
use sphlab::driver::{Control, End, Observer, Series};
use sphlab::scenario;
use sphlab::solver::Solver;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Sets the stop flag after a given step, as Ctrl-C would.
struct StopAt(u64, Arc<AtomicBool>);

impl Observer for StopAt {
    fn stepped(&mut self, s: &mut Solver, _sampled: bool) {
        if s.step >= self.0 {
            self.1.store(true, Ordering::Relaxed);
        }
    }
}

fn solver(file: &str, sets: &[&str]) -> Solver {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let s = scenario::load(Path::new(file), &sets).expect("scenario loads");
    Solver::new(s.setup())
}

fn one_thread<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool")
        .install(f)
}

fn control(end: End, stop: Arc<AtomicBool>) -> Control {
    Control {
        end,
        sample_interval: 2e-3,
        stop,
    }
}

/// The uninterrupted run, and the run stopped after `cut` steps, written to a checkpoint,
/// read back and resumed to the same end.
fn straight_and_resumed(file: &str, sets: &[&str], cut: u64, total: u64) -> [(Solver, Series); 2] {
    one_thread(|| {
        let mut a = solver(file, sets);
        let mut sa = Series::for_solver(&a);
        let ctl = control(End::Steps(total), Arc::new(AtomicBool::new(false)));
        let o = sphlab::driver::run(&mut a, &ctl, &mut sa, &mut []);
        assert!(o.completed, "{file} {sets:?}: {o:?}");

        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("run.ckpt");
        let mut b = solver(file, sets);
        let mut sb = Series::for_solver(&b);
        let stop = Arc::new(AtomicBool::new(false));
        let ctl = control(End::Steps(total), stop.clone());
        let mut ck = Checkpoints::new(path.clone(), 1e9, b"front".to_vec());
        let mut at = StopAt(cut, stop);
        let o = checkpoint::run(&mut b, &ctl, &mut sb, &mut [&mut at], Some(&mut ck), None);
        assert!(o.interrupted && ck.written == 1, "{o:?} {ck:?}");
        drop(b);

        let c = Checkpoint::read(&path).expect("checkpoint reads");
        assert_eq!(c.front, b"front");
        assert_eq!(c.solver.step, cut);
        let resume = c.resume();
        let (mut b, mut sb) = (c.solver, c.series);
        let ctl = control(End::Steps(total), Arc::new(AtomicBool::new(false)));
        let mut ck = Checkpoints::new(path.clone(), 1e9, Vec::new());
        let o = checkpoint::run(&mut b, &ctl, &mut sb, &mut [], Some(&mut ck), Some(resume));
        assert!(o.completed, "{o:?}");
        [(a, sa), (b, sb)]
    })
}

fn bits(v: &[glam::Vec3A]) -> Vec<[u32; 3]> {
    v.iter()
        .map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()])
        .collect()
}

fn assert_bitwise(file: &str, sets: &[&str], cut: u64, total: u64) {
    let [(a, sa), (b, sb)] = straight_and_resumed(file, sets, cut, total);
    let what = format!("{file} {sets:?}");
    assert_eq!(a.step, b.step, "{what}");
    assert_eq!(a.time.to_bits(), b.time.to_bits(), "{what}: time");
    assert_eq!(a.dt.to_bits(), b.dt.to_bits(), "{what}: dt");
    let (pa, pb) = (&a.particles, &b.particles);
    assert_eq!(pa.n_active, pb.n_active, "{what}");
    assert_eq!(pa.id, pb.id, "{what}: order");
    assert!(bits(&pa.pos) == bits(&pb.pos), "{what}: positions differ");
    assert!(bits(&pa.vel) == bits(&pb.vel), "{what}: velocities differ");
    let rho = |r: &[f32]| r.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert!(rho(&pa.rho) == rho(&pb.rho), "{what}: densities differ");
    assert!(
        rho(&pa.cutoff) == rho(&pb.cutoff),
        "{what}: cut-offs differ"
    );
    assert_eq!(a.retired, b.retired, "{what}");
    eprintln!(
        "{what}: {} steps, t = {:.4} s, {} retired",
        a.step, a.time, a.retired
    );
    assert_eq!(sa.time.len(), sb.time.len(), "{what}: samples");
    let col = |s: &Series| {
        s.columns
            .iter()
            .flatten()
            .map(|x| x.to_bits())
            .collect::<Vec<_>>()
    };
    assert!(col(&sa) == col(&sb), "{what}: sampled series differ");
}

#[test]
fn a_resumed_run_is_bitwise_the_uninterrupted_run() {
    let dam = "scenarios/dam_break.toml";
    // Default physics (rcut, kept lists, split density update, Fourtakas diffusion).
    assert_bitwise(dam, &["spacing=0.01"], 377, 900);
    // knn with kept lists: the re-selection reads the lists and distances of the last build.
    assert_bitwise(dam, &["spacing=0.01", "neighbors.method=\"knn\""], 411, 900);
    // The Riemann scheme with shifting, the Wendland kernel and the plain update.
    assert_bitwise(
        dam,
        &[
            "spacing=0.01",
            "sph.scheme=\"zhang2017\"",
            "sph.shifting=\"lind2012\"",
            "sph.kernel=\"wendland\"",
            "time.density_update=\"end\"",
        ],
        233,
        600,
    );
    // An opening: particles retire, the counters and the reordered state carry over.
    assert_bitwise("scenarios/side_gap.toml", &["spacing=0.01"], 1201, 2600);
}

/// What is wrong with the bytes, when the error is about them.
fn invalid(e: &CheckpointError) -> Option<&Invalid> {
    match e {
        CheckpointError::Invalid { why, .. } => Some(why),
        _ => None,
    }
}

#[test]
fn a_damaged_or_foreign_checkpoint_is_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("run.ckpt");
    let s = solver("scenarios/hydrostatic.toml", &["spacing=0.02"]);
    let c = Checkpoint {
        series: Series::for_solver(&s),
        solver: s,
        next_sample: 0.0,
        observer_time: 0.0,
        wall: 0.0,
        observers: Vec::new(),
        front: Vec::new(),
    };
    let n = c.write(&path).expect("writes");
    assert_eq!(n, std::fs::metadata(&path).expect("exists").len());
    if let Err(e) = Checkpoint::read(&path) {
        panic!("{e}");
    }
    let bytes = std::fs::read(&path).expect("reads");
    // Cut short, as a copy interrupted half-way leaves it.
    let e = Checkpoint::decode(&bytes[..bytes.len() / 2]).expect_err("cut short");
    assert_eq!(invalid(&e), Some(&Invalid::Damaged), "{e}");
    assert!(e.to_string().contains("damaged or cut short"), "{e}");
    // One flipped bit in the body.
    let mut flipped = bytes.clone();
    flipped[100] ^= 4;
    let e = Checkpoint::decode(&flipped).expect_err("damaged");
    assert_eq!(invalid(&e), Some(&Invalid::Damaged), "{e}");
    // Not a checkpoint at all.
    let e = Checkpoint::decode(b"[scenario]\nname = \"x\"\n").expect_err("foreign");
    assert_eq!(invalid(&e), Some(&Invalid::NoHeader), "{e}");
    assert!(e.to_string().contains("not a sphlab checkpoint"), "{e}");
    // Read from a file, the error names it.
    let foreign = dir.path().join("foreign.ckpt");
    std::fs::write(&foreign, b"[scenario]\n").expect("writes");
    let e = Checkpoint::read(&foreign).expect_err("foreign file");
    assert!(
        e.to_string()
            .starts_with(&format!("`{}` is not", foreign.display())),
        "{e}"
    );
    std::fs::remove_file(&foreign).expect("removes");
    // No temporary file is left beside it.
    let left: Vec<_> = std::fs::read_dir(dir.path()).expect("dir").collect();
    assert_eq!(left.len(), 1);
}

/// Every logged row of the particles' positions, by step (bits), over the whole recording.
fn positions_by_step(path: &Path) -> Vec<(i64, Vec<[u32; 3]>)> {
    let reader = std::io::BufReader::new(std::fs::File::open(path).expect("recording exists"));
    let msgs = rerun::external::re_log_encoding::DecoderApp::decode_eager(reader)
        .expect("a recording")
        .collect::<Result<Vec<_>, _>>()
        .expect("every message decodes");
    let chunks = crate::common::chunks(msgs);
    let step = "step".into();
    let mut out = Vec::new();
    for c in chunks.get("rcut/particles").expect("particles logged") {
        let times: Vec<i64> = c.iter_indices(&step).map(|(t, _)| t.as_i64()).collect();
        for (t, pts) in times
            .into_iter()
            .zip(c.iter_slices::<[f32; 3]>("Points3D:positions".into()))
        {
            let b = pts
                .iter()
                .map(|p| [p[0].to_bits(), p[1].to_bits(), p[2].to_bits()])
                .collect();
            out.push((t, b));
        }
    }
    out.sort_by_key(|r| r.0);
    out
}

fn sphlab(dir: &Path) -> std::process::Command {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_sphlab"));
    c.current_dir(dir);
    c
}

#[test]
fn run_resume_after_kill_9_continues_the_summary_and_the_recording_bitwise() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/dam_break.toml");
    let common = |c: &mut std::process::Command| {
        c.arg("run")
            .arg(&scene)
            .args(["--set", "spacing=0.008", "--end", "0.25", "--threads", "1"])
            .args(["--quiet", "--log-fps", "200"]);
    };
    // The uninterrupted run.
    let mut a = sphlab(dir.path());
    common(&mut a);
    let out = a
        .args(["--save", "a.rrd", "--summary", "a.json"])
        .output()
        .expect("runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    // The same run, killed with SIGKILL soon after its first checkpoint.
    let ckpt = dir.path().join("b.ckpt");
    let mut b = sphlab(dir.path());
    common(&mut b);
    let mut child = b
        .args(["--save", "b.rrd", "--summary", "b.json"])
        .args(["--checkpoint-every", "0.3", "--checkpoint", "b.ckpt"])
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("starts");
    let t = std::time::Instant::now();
    while !ckpt.exists() && t.elapsed().as_secs() < 120 {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    std::thread::sleep(std::time::Duration::from_millis(150));
    child.kill().expect("SIGKILL");
    let status = child.wait().expect("waits");
    let cut = Checkpoint::read(&ckpt).expect("the checkpoint survives the kill");
    assert!(
        status.code().is_none() && !dir.path().join("b.json").exists(),
        "the run ended before the kill ({status:?}): the scene is too small to test a cut"
    );
    assert!(cut.solver.step > 0);

    let out = sphlab(dir.path())
        .args(["run", "--resume", "b.ckpt", "--threads", "1", "--quiet"])
        .output()
        .expect("resumes");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("resuming at step"), "{stderr}");
    assert!(
        !dir.path().join("b.rrd.part").exists(),
        "the moved part is left"
    );

    // The summaries agree in everything but the timings.
    let read = |f: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(dir.path().join(f)).expect("summary"))
            .expect("json")
    };
    let (sa, sb) = (read("a.json"), read("b.json"));
    for key in [
        "steps",
        "sim_time",
        "series",
        "particles",
        "outcome",
        "config",
    ] {
        assert_eq!(sa[key], sb[key], "summary key `{key}` differs");
    }
    assert!(sb["resumed_at_step"].as_u64().is_some_and(|k| k > 0));
    // The recording holds every frame once, bitwise those of the uninterrupted run.
    let (ra, rb) = (
        positions_by_step(&dir.path().join("a.rrd")),
        positions_by_step(&dir.path().join("b.rrd")),
    );
    assert!(ra.len() > 20, "{} frames", ra.len());
    assert_eq!(
        ra.iter().map(|r| r.0).collect::<Vec<_>>(),
        rb.iter().map(|r| r.0).collect::<Vec<_>>(),
        "frame steps"
    );
    assert!(ra == rb, "the frames' positions differ");
    if let Ok(v) = std::process::Command::new("rerun")
        .args(["rrd", "verify"])
        .arg(dir.path().join("b.rrd"))
        .output()
    {
        assert!(v.status.success(), "{}", String::from_utf8_lossy(&v.stderr));
    }
}

#[test]
fn resume_refuses_what_it_cannot_continue() {
    let dir = tempfile::tempdir().expect("tempdir");
    let fake = dir.path().join("x.ckpt");
    std::fs::write(&fake, b"not a checkpoint").expect("writes");
    let out = sphlab(dir.path())
        .args(["run", "--resume", "x.ckpt"])
        .output()
        .expect("runs");
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{e}");
    assert!(
        e.contains("x.ckpt") && e.contains("not a sphlab checkpoint"),
        "{e}"
    );
    // A scenario with --resume: the checkpoint holds the set-up.
    let out = sphlab(dir.path())
        .args(["run", "scenarios/dam_break.toml", "--resume", "x.ckpt"])
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(2));
    // A bad interval.
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/hydrostatic.toml");
    let out = sphlab(dir.path())
        .arg("run")
        .arg(&scene)
        .args(["--checkpoint-every", "0", "--headless"])
        .output()
        .expect("runs");
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{e}");
    assert!(e.contains("--checkpoint-every"), "{e}");
}

#[test]
fn a_benchmark_run_resumes_when_cut_and_is_read_back_when_finished() {
    use sphlab::bench::store::{Origin, RunStore};
    let dir = tempfile::tempdir().expect("tempdir");
    let file = "scenarios/dam_break.toml";
    let sets = ["spacing=0.01", "neighbors.method=\"knn\""];
    let s = scenario::load(
        Path::new(file),
        &sets.iter().map(|x| x.to_string()).collect::<Vec<_>>(),
    )
    .expect("loads");
    let total = End::Steps(700);
    one_thread(|| {
        let store = RunStore::new(dir.path(), false).every(0.0);
        let key = store.key("knn", &s, &control(total, Arc::new(AtomicBool::new(false))));
        // Cut at step 300 (Ctrl-C).
        let stop = Arc::new(AtomicBool::new(false));
        let ctl = control(total, stop.clone());
        let mut at = StopAt(300, stop);
        let f = store
            .run(&key, || solver(file, &sets), &ctl, &mut [&mut at])
            .expect("runs");
        assert!(f.outcome.interrupted && f.origin == Origin::Fresh);
        assert!(dir.path().join(format!(".runs/{key}.ckpt")).exists());
        // Started again: resumed, to the end.
        let ctl = control(total, Arc::new(AtomicBool::new(false)));
        let never = || -> Solver { panic!("a cut run resumes, it is not built again") };
        let b = store.run(&key, never, &ctl, &mut []).expect("resumes");
        assert!(b.outcome.completed && b.origin == Origin::Resumed);
        assert!(!dir.path().join(format!(".runs/{key}.ckpt")).exists());
        // Again: read back, not run.
        let c = store.run(&key, never, &ctl, &mut []).expect("reads back");
        assert_eq!(c.origin, Origin::Stored);
        assert!(bits(&c.solver.particles.pos) == bits(&b.solver.particles.pos));
        // Bitwise the uninterrupted run.
        let mut a = solver(file, &sets);
        let mut sa = Series::for_solver(&a);
        sphlab::driver::run(&mut a, &ctl, &mut sa, &mut []);
        assert!(bits(&a.particles.pos) == bits(&b.solver.particles.pos));
        assert_eq!(sa.time, b.series.time);
        // Another set-up, another key; --fresh runs it again.
        let mut s2 = s.clone();
        s2.fluid.speed_of_sound *= 1.1;
        assert_ne!(store.key("knn", &s2, &ctl), key);
        let fresh = RunStore::new(dir.path(), true);
        let d = fresh
            .run(&key, || solver(file, &sets), &ctl, &mut [])
            .expect("runs");
        assert_eq!(d.origin, Origin::Fresh);
    });
}

#[test]
fn bench_still_run_again_reads_its_finished_runs_back() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/hydrostatic.toml");
    let run = |extra: &[&str]| {
        let out = sphlab(dir.path())
            .args(["bench", "still"])
            .arg(&scene)
            .args([
                "--spacings",
                "0.02",
                "--methods",
                "rcut,knn",
                "--forms",
                "fourtakas",
            ])
            .args([
                "--duration",
                "0.3",
                "--settle",
                "0.1",
                "--out",
                "o",
                "--threads",
                "1",
            ])
            .args(extra)
            .output()
            .expect("runs");
        let e = String::from_utf8_lossy(&out.stderr).to_string();
        assert!(out.status.success(), "{e}");
        let csv = std::fs::read_to_string(dir.path().join("o/still.csv")).expect("csv");
        (e, csv)
    };
    let (e1, csv1) = run(&[]);
    assert!(!e1.contains("read back"), "{e1}");
    let (e2, csv2) = run(&[]);
    assert_eq!(e2.matches("finished before, read back").count(), 2, "{e2}");
    assert_eq!(csv1, csv2, "the stored runs give the same table");
    let (e3, _) = run(&["--fresh"]);
    assert!(!e3.contains("read back"), "{e3}");
}
