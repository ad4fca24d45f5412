//! Viewer layouts for one run or two runs side by side.
//!
//! Entity layout of a run `<run>` (see [`super::RerunLogger`]): `<run>/particles`,
//! `<run>/walls`, `<run>/obstacles/<k>` (meshes), `<run>/cutoff` (points coloured by cut-off radius, with the scalar children
//! `<run>/cutoff/{mean,min,max}`), `<run>/pressure_oscillation`, `<run>/energy/*`,
//! `<run>/timing/*`, `<run>/neighbors/*`, `<run>/density/*`, `<run>/dt`, `<run>/knn/*`,
//! `<run>/probes/*`, `<run>/pressure_noise`, `<run>/events`.

use rerun::RecordingStream;
use rerun::blueprint::{
    BarChartView, Blueprint, BlueprintActivation, ContainerLike, Horizontal, Spatial3DView, Tabs,
    TextLogView, TimePanel, TimeSeriesView, Vertical,
};

fn fluid_view(run: &str) -> Spatial3DView {
    Spatial3DView::new(format!("{run}: density"))
        .with_origin(format!("/{run}"))
        .with_contents([
            "+ $origin/particles".to_string(),
            "+ $origin/walls".to_string(),
            "+ $origin/obstacles/**".to_string(),
        ])
}

fn cutoff_view(run: &str) -> Spatial3DView {
    Spatial3DView::new(format!("{run}: cut-off radius"))
        .with_origin(format!("/{run}"))
        .with_contents([
            "+ $origin/cutoff".to_string(),
            "+ $origin/walls".to_string(),
            "+ $origin/obstacles/**".to_string(),
        ])
}

fn noise_view(run: &str) -> Spatial3DView {
    Spatial3DView::new(format!("{run}: pressure oscillation"))
        .with_origin(format!("/{run}"))
        .with_contents([
            "+ $origin/pressure_oscillation".to_string(),
            "+ $origin/walls".to_string(),
            "+ $origin/obstacles/**".to_string(),
        ])
}

/// A time-series view of the given subtrees of each run (e.g. `timing` → `/a/timing/**`).
fn series(name: &str, runs: &[&str], subtrees: &[&str]) -> TimeSeriesView {
    let contents: Vec<String> = runs
        .iter()
        .flat_map(|r| subtrees.iter().map(move |s| format!("+ /{r}/{s}/**")))
        .collect();
    TimeSeriesView::new(name)
        .with_origin("/")
        .with_contents(contents)
}

fn stats_tabs(runs: &[&str]) -> ContainerLike {
    Tabs::new([
        series("energy", runs, &["energy"]).into(),
        series("neighbours", runs, &["neighbors"]).into(),
        series("cut-off radius", runs, &["cutoff"]).into(),
        series("density", runs, &["density"]).into(),
        series("pressure noise", runs, &["pressure_noise"]).into(),
        series("probes", runs, &["probes"]).into(),
        series("dt", runs, &["dt"]).into(),
        series("knn counts", runs, &["knn"]).into(),
    ])
    .into()
}

/// The layout of one run: the fluid coloured by density with the walls, the cut-off
/// colouring (and the pressure-oscillation colouring, in a tab), then the phase timings
/// and the kinetic energy (more statistics in tabs), then the event log.
pub fn blueprint_single(run: &str) -> Blueprint {
    let top = Horizontal::new([
        fluid_view(run).into(),
        Tabs::new([cutoff_view(run).into(), noise_view(run).into()]).into(),
    ]);
    let plots = Horizontal::new([
        series("timing (ms/step)", &[run], &["timing"]).into(),
        stats_tabs(&[run]),
    ]);
    let events = TextLogView::new("events").with_origin(format!("/{run}/events"));
    // Live, the view follows the newest frame; a finished recording opens at its end.
    Blueprint::new(
        Vertical::new([top.into(), plots.into(), events.into()]).with_row_shares([3.0, 2.0, 0.7]),
    )
    .with_time_panel(
        TimePanel::new().with_play_state(rerun::blueprint::components::PlayState::Following),
    )
}

/// The zero-energy-mode study's layout of one run: the per-particle indicator `z_i` beside
/// the density and the cut-off colourings, then the pressure noise over time, the spectrum
/// of the pressure residual `p_i − p̃_i` of tracked particles at the end (`<run>/spectrum/residual`, a bar chart over frequency) and the probes.
pub fn blueprint_zero_energy(run: &str) -> Blueprint {
    let top = Horizontal::new([
        fluid_view(run).into(),
        cutoff_view(run).into(),
        noise_view(run).into(),
    ]);
    let plots = Horizontal::new([
        series("pressure noise", &[run], &["pressure_noise"]).into(),
        BarChartView::new("spectrum of the pressure residual (Hz)")
            .with_origin(format!("/{run}/spectrum"))
            .into(),
        Tabs::new([
            series("probes", &[run], &["probes"]).into(),
            series("cut-off radius", &[run], &["cutoff"]).into(),
            series("neighbours", &[run], &["neighbors"]).into(),
            series("energy", &[run], &["energy"]).into(),
        ])
        .into(),
    ]);
    let events = TextLogView::new("events").with_origin(format!("/{run}/events"));
    // A study recording is looked at as a whole: open it at its last frame.
    Blueprint::new(
        Vertical::new([top.into(), plots.into(), events.into()]).with_row_shares([3.0, 2.0, 0.6]),
    )
    .with_time_panel(
        TimePanel::new().with_play_state(rerun::blueprint::components::PlayState::Following),
    )
}

/// Two runs side by side: the 3-D views of `a` and `b` (same settings, each with its own
/// origin so both use the same scene coordinates), their cut-off colourings, then plots on
/// which both runs overlay: timings, kinetic energy (and other statistics in tabs).
pub fn blueprint_compare(a: &str, b: &str) -> Blueprint {
    let fluid = Horizontal::new([fluid_view(a).into(), fluid_view(b).into()]);
    let cut = Horizontal::new([cutoff_view(a).into(), cutoff_view(b).into()]);
    let plots = Horizontal::new([
        series("timing (ms/step)", &[a, b], &["timing"]).into(),
        stats_tabs(&[a, b]),
    ]);
    let events = Horizontal::new([
        TextLogView::new(format!("{a} events"))
            .with_origin(format!("/{a}/events"))
            .into(),
        TextLogView::new(format!("{b} events"))
            .with_origin(format!("/{b}/events"))
            .into(),
    ]);
    // The two runs take different time steps: line them up on simulated time.
    Blueprint::new(
        Vertical::new([fluid.into(), cut.into(), plots.into(), events.into()])
            .with_row_shares([3.0, 2.0, 2.0, 0.7]),
    )
    .with_time_panel(TimePanel::new().with_timeline("sim_time"))
}

/// Send a layout to the viewer (and into the file) and make it the active and default one.
pub fn send_blueprint(rec: &RecordingStream, blueprint: &Blueprint) -> Result<(), String> {
    blueprint
        .send(rec, BlueprintActivation::default())
        .map_err(|e| e.to_string())
}
