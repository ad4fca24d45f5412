//! The interactive simulator without a display: the panel's widgets produce the right
//! commands (egui_kittest), the solver thread applies them at the next step, and a switch
//! made mid-run is in the recording.

use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;

use crate::common::chunks;
use rerun::log::LogMsg;
use sphlab::neighbors::{Method, radius_for_count};
use sphlab::params;
use sphlab::scenario::{self, Scenario};
use sphlab::ui::{PanelState, Request, Status, Worker, WorkerOptions, panel_ui};
use std::path::{Path, PathBuf};
use std::time::Duration;

const WAIT: Duration = Duration::from_secs(50);

/// The dam break at a/8 (1024 fluid particles): a few ms per step.
fn coarse_dam() -> (Scenario, PathBuf) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/dam_break.toml");
    let s = scenario::load(&path, &["spacing=0.0071438".to_string()]).expect("scenario");
    (s, path)
}

fn options(path: &Path) -> WorkerOptions {
    let mut o = WorkerOptions::new(path);
    o.max_frame_rate = 0.0; // as fast as possible
    o.steps_per_frame = 2;
    o.recording_dir = std::env::temp_dir();
    o
}

#[test]
fn clicks_send_commands_and_the_next_step_uses_them() {
    let (s, path) = coarse_dam();
    let mut worker = Worker::spawn(s.clone(), options(&path));
    let first = worker
        .wait_for(WAIT, |st| st.lanes[0].step >= 4)
        .expect("the solver runs");
    assert_eq!(first.lanes[0].settings.method, Method::Rcut);
    assert!(!first.paused);

    let mut state = PanelState::new(&s, &path);
    state.update(first);
    let mut h = Harness::new_ui_state(|ui, st: &mut PanelState| panel_ui(ui, st), state);
    h.run();
    h.get_by_label("constant number of neighbours").click();
    h.run();
    h.get_by_label("1.26").click();
    h.run();
    h.get_by_label("Pause").click();
    h.run();
    h.get_by_label("Step").click();
    h.run();
    let cmds = h.state_mut().take_commands();
    assert_eq!(
        cmds,
        vec![
            Request::set(Some(0), &params::METHOD, "knn"),
            Request::set(Some(0), &params::CELL_FACTOR, 1.26f32),
            Request::Pause,
            Request::Step,
        ]
    );
    // The panel now offers to resume.
    let _ = h.get_by_label("Resume");

    let applied = worker.latest().expect("status").applied;
    for c in cmds {
        worker.send(c);
    }
    let done = |st: &Status| {
        st.applied >= applied + 4
            && st.paused
            && st.lanes[0]
                .stepped_with
                .is_some_and(|w| w.method == Method::Knn)
    };
    let st = worker.wait_for(WAIT, done).expect("commands applied");
    let l = &st.lanes[0];
    // The solver's settings and the step it took.
    assert_eq!(l.settings.method, Method::Knn);
    assert_eq!(l.settings.cell_factor, 1.26);
    let used = l.stepped_with.expect("a step was taken");
    assert_eq!(used.method, Method::Knn);
    assert_eq!(used.cell_factor, 1.26);
    let dx = s.spacing;
    let r_n = radius_for_count(s.neighbors.count, dx * dx * dx);
    assert!(
        (l.cell_edge - 1.26 * r_n).abs() < 1e-6,
        "cell edge {} = 1.26 rN = {}",
        l.cell_edge,
        1.26 * r_n
    );
    // knn: each particle has its own cut-off radius; exactly N neighbours where there are
    // enough candidates.
    assert!(l.cutoff_max > l.cutoff_min);
    assert!(l.neighbors_mean <= s.neighbors.count as f64 + 1e-9);
    assert!(l.neighbors_mean > 0.9 * s.neighbors.count as f64);

    // Paused: no more steps; a single step is exactly one.
    let k = l.step;
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(worker.latest().unwrap().lanes[0].step, k, "paused");
    worker.send(Request::Step);
    let st = worker
        .wait_for(WAIT, |st| st.lanes[0].step > k)
        .expect("one step");
    assert_eq!(st.lanes[0].step, k + 1);
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!(worker.latest().unwrap().lanes[0].step, k + 1);

    // Feed the worker's status back: the panel shows knn and 1.26 as chosen.
    h.state_mut().update(st);
    h.run();
    assert_eq!(h.state().lanes[0].method, Method::Knn);
    assert_eq!(h.state().lanes[0].cell_factor, 1.26);
    worker.shutdown();
}

#[test]
fn side_by_side_runs_two_solvers_in_lockstep() {
    let (s, path) = coarse_dam();
    let mut worker = Worker::spawn(s.clone(), options(&path));
    worker
        .wait_for(WAIT, |st| st.lanes[0].step >= 4)
        .expect("running");
    let mut state = PanelState::new(&s, &path);
    state.update(worker.latest().unwrap().clone());
    let mut h = Harness::new_ui_state(|ui, st: &mut PanelState| panel_ui(ui, st), state);
    h.run();
    h.get_by_label("Side by side").click();
    h.run();
    let cmds = h.state_mut().take_commands();
    assert_eq!(cmds.len(), 1);
    let Request::SideBySide(Some(b)) = cmds[0] else {
        panic!("expected side by side on, got {cmds:?}");
    };
    assert_eq!(b.method, Method::Knn, "run B defaults to the other method");
    let session = worker.latest().unwrap().session;
    worker.send(cmds[0].clone());
    let st = worker
        .wait_for(WAIT, |st| {
            st.session > session && st.lanes.len() == 2 && st.lanes[1].step >= 10
        })
        .expect("two lanes");
    let (a, b) = (&st.lanes[0], &st.lanes[1]);
    assert_eq!(a.settings.method, Method::Rcut);
    assert_eq!(b.settings.method, Method::Knn);
    // Lockstep by simulated time: the two runs are less than a time step apart.
    let gap = (a.time - b.time).abs();
    assert!(
        gap <= a.dt.max(b.dt) as f64 + 1e-12,
        "a at {} s, b at {} s",
        a.time,
        b.time
    );
    // Each lane has its own cell factor.
    worker.send(Request::set(Some(1), &params::CELL_FACTOR, 1.26f32));
    let st = worker
        .wait_for(WAIT, |st| {
            st.lanes.len() == 2
                && st.lanes[1]
                    .stepped_with
                    .is_some_and(|w| w.cell_factor == 1.26)
        })
        .expect("B's cell factor");
    assert_eq!(st.lanes[0].settings.cell_factor, 1.0);
    // The panel follows the new session: two runs shown.
    h.state_mut().update(st);
    h.run();
    let _ = h.get_by_label("Run B");
    worker.shutdown();
}

#[test]
fn a_switch_mid_run_is_in_the_recording() {
    let (s, path) = coarse_dam();
    let dir = tempfile::tempdir().expect("tempdir");
    let file = dir.path().join("panel.rrd");
    let mut o = options(&path);
    o.save = Some(file.clone());
    o.steps_per_frame = 5;
    o.recording_dir = dir.path().to_path_buf();
    let mut worker = Worker::spawn(s, o);
    let st = worker
        .wait_for(WAIT, |st| st.lanes[0].step >= 20)
        .expect("running");
    assert_eq!(st.recording.as_deref(), Some(file.as_path()));
    worker.send(Request::set(Some(0), &params::METHOD, "knn"));
    let st = worker
        .wait_for(WAIT, |st| {
            st.applied >= 1
                && st.lanes[0]
                    .stepped_with
                    .is_some_and(|w| w.method == Method::Knn)
        })
        .expect("switched");
    let switched_by = st.lanes[0].step;
    worker
        .wait_for(WAIT, |st| st.lanes[0].step >= switched_by + 20)
        .expect("running on");
    worker.shutdown(); // drops the stream: the footer is written

    let reader = std::io::BufReader::new(std::fs::File::open(&file).expect("file"));
    let msgs: Vec<LogMsg> = rerun::external::re_log_encoding::DecoderApp::decode_eager(reader)
        .expect("decoder")
        .map(|m| m.expect("message"))
        .collect();
    assert!(
        msgs.iter().any(|m| !m.store_id().is_recording()),
        "the blueprint is in the file"
    );
    let ch = chunks(msgs);

    // The switch event, at its step.
    let step = "step".into();
    let mut events: Vec<(i64, String)> = Vec::new();
    for c in ch.get("a/events").expect("events") {
        let times: Vec<i64> = c.iter_indices(&step).map(|(t, _)| t.as_i64()).collect();
        for (t, texts) in times
            .into_iter()
            .zip(c.iter_slices::<String>("TextLog:text".into()))
        {
            for x in texts {
                events.push((t, x.to_string()));
            }
        }
    }
    let switch: Vec<&(i64, String)> = events
        .iter()
        .filter(|(_, e)| e.contains("switched neighbour search") && e.contains("→ knn"))
        .collect();
    assert_eq!(switch.len(), 1, "one switch event in {events:?}");
    let at = switch[0].0;
    assert!(at >= 20 && at as u64 <= switched_by, "switch at step {at}");

    // rcut frames before the switch (one constant cut-off colour), knn frames after (a colour
    // per particle, every frame).
    let mut colours: Vec<(i64, usize)> = Vec::new();
    let mut frames: Vec<i64> = Vec::new();
    for c in &ch["a/cutoff"] {
        let times: Vec<i64> = c.iter_indices(&step).map(|(t, _)| t.as_i64()).collect();
        for (t, cols) in times
            .iter()
            .zip(c.iter_slices::<u32>("Points3D:colors".into()))
        {
            if !cols.is_empty() {
                colours.push((*t, cols.len()));
            }
        }
        frames.extend(times);
    }
    colours.sort();
    frames.sort();
    let before: Vec<_> = colours.iter().filter(|c| c.0 < at).collect();
    let after: Vec<_> = colours.iter().filter(|c| c.0 > at).collect();
    assert_eq!(before.len(), 1, "rcut: one colour logged once: {before:?}");
    assert_eq!(before[0].1, 1);
    assert!(
        frames.iter().filter(|&&t| t < at).count() >= 4,
        "rcut frames"
    );
    assert!(after.len() >= 3, "knn: colours every frame: {after:?}");
    assert!(after.iter().all(|c| c.1 > 1), "knn: a colour per particle");

    // The timing plot covers both methods.
    let timing = &ch["a/timing/neighbors"];
    let t: Vec<i64> = timing
        .iter()
        .flat_map(|c| {
            c.iter_indices(&step)
                .map(|(t, _)| t.as_i64())
                .collect::<Vec<_>>()
        })
        .collect();
    assert!(t.iter().any(|&x| x < at) && t.iter().any(|&x| x > at));

    // The viewer's own check, when it is installed.
    if let Ok(out) = std::process::Command::new("rerun")
        .args(["rrd", "verify"])
        .arg(&file)
        .output()
    {
        assert!(
            out.status.success(),
            "rerun rrd verify: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

/// The panel marks each run's combination with the committed validation matrix
/// (benches/results/validate/matrix.json): the row of the lane's settings and its verdict,
/// the first failing case named; "not in the matrix" when two options are off the default
/// outside the method × scheme × walls product. No solver, no window.
#[test]
fn the_panel_marks_a_combination_by_the_validation_matrix() {
    use sphlab::params::Value;
    use sphlab::scenario::matrix;
    use sphlab::ui::panel::matrix as committed;
    let (s, path) = coarse_dam();
    let m = committed().expect("the committed matrix parses");
    let state = PanelState::new(&s, &path);
    let set = |st: &mut PanelState, key: &str, v: &str| {
        let e = st
            .params
            .iter_mut()
            .find(|(p, _)| p.key == key)
            .unwrap_or_else(|| panic!("the panel offers {key}"));
        e.1 = Value::Choice(v.into());
    };
    let mut h = Harness::new_ui_state(|ui, st: &mut PanelState| panel_ui(ui, st), state);
    h.run();
    // The scene's defaults are the default row; its verdict is the matrix's.
    let default = matrix::row_for(&h.state().matrix_settings(0)).expect("a row");
    assert_eq!(default.overrides.len(), 3, "{}", default.name);
    let line = h.state().validation(0);
    let want = match m.row(default.name) {
        Some(r) => match r.first_failure() {
            None => format!("validated at {}", m.commit),
            Some(f) => format!("fails: {f}"),
        },
        None => format!("{}: not run in the matrix at {}", default.name, m.commit),
    };
    assert_eq!(line, want);
    let _ = h.get_by_label(&line);
    // The Riemann scheme with no-slip walls: its own row.
    set(h.state_mut(), params::SCHEME.key, "zhang2017");
    set(h.state_mut(), params::SLIP.key, "no_slip");
    h.run();
    assert_eq!(
        matrix::row_for(&h.state().matrix_settings(0)).map(|r| r.name),
        Some("rcut-zhang2017-no_slip")
    );
    let line = h.state().validation(0);
    if let Some(r) = m.row("rcut-zhang2017-no_slip") {
        assert_eq!(r.pass, line.starts_with("validated at"), "{line}");
        if !r.pass {
            assert!(line.starts_with("fails: "), "{line}");
        }
    }
    let _ = h.get_by_label(&line);
    // Two options off the default outside the product: not in the matrix.
    set(h.state_mut(), params::SCHEME.key, "delta_sph");
    set(h.state_mut(), params::KERNEL.key, "wendland");
    set(h.state_mut(), params::SHIFTING.key, "lind2012");
    h.run();
    let _ = h.get_by_label("not in the matrix");
    // The knn switches are part of the lane's combination.
    set(h.state_mut(), params::KERNEL.key, "cubic");
    set(h.state_mut(), params::SHIFTING.key, "none");
    h.state_mut().lanes[0].method = Method::Knn;
    h.state_mut().lanes[0].exact = true;
    h.run();
    assert_eq!(
        matrix::row_for(&h.state().matrix_settings(0)).map(|r| r.name),
        Some("knn-exact")
    );
}

/// Side by side, run B's scenario is run A's with B's neighbour settings
/// (`Scenario::with_neighbor_settings`): every setting survives the round trip, the smoothed
/// cut-off and the walls' count towards N among them (both were dropped, so B's reset and its
/// recorded configuration lost them).
#[test]
fn run_b_keeps_every_neighbour_setting() {
    let (s, _) = coarse_dam();
    let mut st = s.neighbor_settings();
    st.method = Method::Knn;
    st.neighbors = 40;
    st.cell_factor = 1.26;
    st.exact = true;
    st.smooth_cutoff = true;
    st.walls_count = false;
    st.skin = 0.2;
    assert_ne!(
        s.neighbor_settings(),
        st,
        "every setting differs from the scene's"
    );
    assert_eq!(s.with_neighbor_settings(st).neighbor_settings(), st);
}
