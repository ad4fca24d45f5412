//! The control panel: [`PanelState`] holds what the panel shows and edits, [`panel_ui`]
//! draws it into any `egui::Ui` and pushes a [`Request`] into [`PanelState::outbox`] for
//! every change. Nothing here touches the solver, so the panel is testable without a
//! display or a solver thread (`egui_kittest`), and the app forwards the outbox to the
//! [`super::worker::Worker`].

use super::worker::{Request, Status};
use crate::neighbors::{Method, NeighborSettings, count_for_radius, radius_for_count};
use crate::params::{self, Live, Param, Range, Value};
use crate::scenario::Scenario;
use crate::scenario::calibration::Calibration;
use crate::scenario::matrix::{self as vmatrix, Matrix};
use crate::solver::PhaseTimes;
use egui::{Color32, DragValue, Response, RichText, Sense, Ui, vec2};
use std::path::{Path, PathBuf};

/// The validation matrix's results as committed (`sphlab bench validate` writes them).
pub const MATRIX_JSON: &str = include_str!("../../benches/results/validate/matrix.json");

/// The committed matrix, parsed once (`None` if it does not parse).
pub fn matrix() -> Option<&'static Matrix> {
    static M: std::sync::OnceLock<Option<Matrix>> = std::sync::OnceLock::new();
    M.get_or_init(|| Matrix::parse(MATRIX_JSON).ok()).as_ref()
}

/// The paper's cell-size factors: method B (1.0) and method C (1.26).
pub const CELL_FACTOR_PRESETS: [f32; 2] = [1.0, 1.26];

/// How N and rcut are matched to each other.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MatchBy {
    /// Eq. (2): 4/3·π·rcut³ = N·dx³.
    Theory,
    /// The measured N(rcut) of `sphlab calibrate` (eq. 3), when the scenario has one.
    Empirical,
}

/// What the panel edits for one run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LaneEdit {
    /// Neighbour method.
    pub method: Method,
    /// N (knn).
    pub count: usize,
    /// rcut (m).
    pub rcut: f32,
    /// Cell-size factor.
    pub cell_factor: f32,
    /// The custom factor field is open.
    pub custom: bool,
    /// knn exact lists.
    pub exact: bool,
    /// knn: the cut-off field smoothed over the N nearest.
    pub smooth_cutoff: bool,
    /// knn: walls count towards N.
    pub walls_count: bool,
    /// Skin of the kept lists (share of rcut or rN).
    pub skin: f32,
}

impl LaneEdit {
    /// From solver settings.
    pub fn from_settings(s: &NeighborSettings) -> LaneEdit {
        LaneEdit {
            method: s.method,
            count: s.neighbors,
            rcut: s.rcut,
            cell_factor: s.cell_factor,
            custom: !CELL_FACTOR_PRESETS.contains(&s.cell_factor),
            exact: s.exact,
            smooth_cutoff: s.smooth_cutoff,
            walls_count: s.walls_count,
            skin: s.skin,
        }
    }

    /// As solver settings.
    pub fn settings(&self) -> NeighborSettings {
        NeighborSettings {
            method: self.method,
            neighbors: self.count,
            rcut: self.rcut,
            cell_factor: self.cell_factor,
            exact: self.exact,
            smooth_cutoff: self.smooth_cutoff,
            walls_count: self.walls_count,
            skin: self.skin,
        }
    }
}

/// Everything the panel shows and edits, and the commands it produced.
pub struct PanelState {
    /// Commands produced since the last [`PanelState::take_commands`].
    pub outbox: Vec<Request>,
    /// The newest status of the solver thread.
    pub status: Option<Status>,
    /// Scenario file.
    pub scenario_path: PathBuf,
    /// Particle spacing (m), for eq. (2).
    pub spacing: f32,
    /// Runs A and B.
    pub lanes: [LaneEdit; 2],
    /// Two runs in lockstep.
    pub side_by_side: bool,
    /// The live parameters shared by both runs, with their values (from the registry).
    pub params: Vec<(&'static Param, Value)>,
    /// How N and rcut are matched.
    pub matching: MatchBy,
    /// The scenario's calibration, if it has one.
    pub calibration: Option<Calibration>,
    /// Why there is no calibration (shown).
    pub calibration_note: String,
    /// Paused.
    pub paused: bool,
    /// Steps per displayed frame.
    pub steps_per_frame: u32,
    /// Record to an .rrd file.
    pub record: bool,
    /// The scenario files offered by "load".
    pub scenarios: Vec<PathBuf>,
    /// The one chosen in the list.
    pub chosen: usize,
    session_seen: u64,
}

impl PanelState {
    /// The panel for a scenario (as loaded from `path`), before any status arrives.
    pub fn new(s: &Scenario, path: &Path) -> PanelState {
        let settings = s.neighbor_settings();
        let a = LaneEdit::from_settings(&settings);
        let b = LaneEdit {
            method: a.method.other(),
            ..a
        };
        let dir = path
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let scenarios = super::worker::list_scenarios(dir);
        let chosen = scenarios
            .iter()
            .position(|p| same_file(p, path))
            .unwrap_or(0);
        let mut st = PanelState {
            outbox: Vec::new(),
            status: None,
            scenario_path: path.to_path_buf(),
            spacing: s.spacing,
            lanes: [a, b],
            side_by_side: false,
            params: crate::scenario::keys::values(s)
                .into_iter()
                .filter(|(p, _)| p.live == Live::Shared)
                .collect(),
            matching: MatchBy::Theory,
            calibration: None,
            calibration_note: String::new(),
            paused: false,
            steps_per_frame: 10,
            record: false,
            scenarios,
            chosen,
            session_seen: 0,
        };
        st.load_calibration();
        st
    }

    fn load_calibration(&mut self) {
        let p = Calibration::path_for(&self.scenario_path);
        match Calibration::load(&p) {
            Ok(c) => {
                self.calibration = Some(c);
                self.calibration_note = format!("calibration: {}", p.display());
            }
            Err(_) => {
                self.calibration = None;
                if self.matching == MatchBy::Empirical {
                    self.matching = MatchBy::Theory;
                }
                self.calibration_note = format!(
                    "no calibration ({} is absent; make it with `sphlab calibrate`): matched by eq. (2)",
                    p.display()
                );
            }
        }
    }

    /// The commands produced so far (emptying the outbox).
    pub fn take_commands(&mut self) -> Vec<Request> {
        std::mem::take(&mut self.outbox)
    }

    /// Take in a status. On a new session (start, reset, load, side by side) the editable
    /// fields are set from the solver's actual settings.
    pub fn update(&mut self, s: Status) {
        self.paused = s.paused;
        self.steps_per_frame = s.steps_per_frame;
        self.record = s.recording.is_some();
        if s.session != self.session_seen {
            self.session_seen = s.session;
            let new_file = s.scenario_path != self.scenario_path;
            self.scenario_path = s.scenario_path.clone();
            self.spacing = s.spacing;
            for (k, l) in s.lanes.iter().enumerate().take(2) {
                self.lanes[k] = LaneEdit::from_settings(&l.settings);
            }
            if new_file && s.lanes.len() == 1 {
                self.lanes[1] = LaneEdit {
                    method: self.lanes[0].method.other(),
                    ..self.lanes[0]
                };
            }
            self.side_by_side = s.lanes.len() == 2;
            self.params = s.params.clone();
            if new_file {
                self.load_calibration();
            }
        }
        self.status = Some(s);
    }

    /// rcut matched to N (by the current matching).
    pub fn rcut_for(&self, n: usize) -> f32 {
        match (&self.calibration, self.matching) {
            (Some(c), MatchBy::Empirical) => c.rcut_for(n as f64, self.spacing as f64) as f32,
            _ => radius_for_count(n, self.volume()),
        }
    }

    /// N matched to rcut (by the current matching), rounded.
    pub fn n_for(&self, rcut: f32) -> usize {
        let n = match (&self.calibration, self.matching) {
            (Some(c), MatchBy::Empirical) => c.n_for(rcut as f64, self.spacing as f64),
            _ => count_for_radius(rcut, self.volume()) as f64,
        };
        n.round().max(2.0) as usize
    }

    /// Run `k`'s values of the validation matrix's keys: its neighbour settings and the
    /// shared physics choices.
    pub fn matrix_settings(&self, k: usize) -> Vec<(&'static Param, Value)> {
        let l = &self.lanes[k];
        let lane: [(&'static Param, Value); 5] = [
            (&params::METHOD, l.method.name().into()),
            (&params::CELL_FACTOR, l.cell_factor.into()),
            (&params::EXACT, l.exact.into()),
            (&params::SMOOTH_CUTOFF, l.smooth_cutoff.into()),
            (&params::WALLS_COUNT, l.walls_count.into()),
        ];
        vmatrix::KEYS
            .iter()
            .filter_map(|p| {
                lane.iter()
                    .chain(self.params.iter())
                    .find(|(q, _)| q.key == p.key)
                    .map(|(_, v)| (*p, v.clone()))
            })
            .collect()
    }

    /// The validation matrix's word on run `k`'s combination: "validated at <commit>",
    /// "fails: <case> (<figure> vs <tolerance>)", or "not in the matrix".
    pub fn validation(&self, k: usize) -> String {
        match matrix() {
            Some(m) => m.verdict(&self.matrix_settings(k)),
            None => "the validation matrix does not parse".into(),
        }
    }

    fn volume(&self) -> f32 {
        self.spacing * self.spacing * self.spacing
    }

    fn push(&mut self, c: Request) {
        self.outbox.push(c);
    }
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => a == b,
    }
}

/// A drag value's edit is complete: typed and committed, or a drag that ended.
fn committed(r: &Response) -> bool {
    (r.changed() && !r.dragged()) || r.drag_stopped()
}

/// Draw the whole panel; every change goes into `state.outbox` as a [`Request`].
pub fn panel_ui(ui: &mut Ui, state: &mut PanelState) {
    ui.heading("sphlab");
    match &state.status {
        Some(s) => ui.label(format!(
            "{} — dx = {:.5} m, session {}",
            s.scenario, s.spacing, s.session
        )),
        None => ui.label(format!("{} (starting…)", state.scenario_path.display())),
    };
    ui.separator();
    run_control_ui(ui, state);
    ui.separator();
    let lanes = if state.side_by_side { 2 } else { 1 };
    for k in 0..lanes {
        ui.push_id(("lane", k), |ui| lane_ui(ui, state, k));
        ui.separator();
    }
    params_ui(ui, state);
    ui.separator();
    readouts_ui(ui, state);
}

fn run_control_ui(ui: &mut Ui, state: &mut PanelState) {
    ui.horizontal(|ui| {
        if state.paused {
            if ui.button("Resume").clicked() {
                state.paused = false;
                state.push(Request::Resume);
            }
        } else if ui.button("Pause").clicked() {
            state.paused = true;
            state.push(Request::Pause);
        }
        if ui.button("Step").clicked() {
            state.paused = true;
            state.push(Request::Step);
        }
        if ui.button("Reset").clicked() {
            state.push(Request::Reset);
        }
    });
    let r = ui.add(
        egui::Slider::new(&mut state.steps_per_frame, 1..=200)
            .logarithmic(true)
            .text("steps / frame"),
    );
    if committed(&r) {
        state.push(Request::StepsPerFrame(state.steps_per_frame));
    }
    ui.horizontal(|ui| {
        let names: Vec<String> = state
            .scenarios
            .iter()
            .map(|p| {
                p.file_name()
                    .map(|f| f.to_string_lossy().into_owned())
                    .unwrap_or_default()
            })
            .collect();
        let shown = names.get(state.chosen).cloned().unwrap_or_default();
        egui::ComboBox::from_id_salt("scenario")
            .selected_text(shown)
            .show_ui(ui, |ui| {
                for (k, n) in names.iter().enumerate() {
                    ui.selectable_value(&mut state.chosen, k, n);
                }
            });
        let can = state.chosen < state.scenarios.len();
        if ui.add_enabled(can, egui::Button::new("Load")).clicked() {
            let p = state.scenarios[state.chosen].clone();
            state.push(Request::Load(p));
        }
    });
    ui.horizontal(|ui| {
        let mut rec = state.record;
        if ui.checkbox(&mut rec, "Record .rrd").changed() {
            state.record = rec;
            state.push(Request::Record(rec));
        }
        let mut sbs = state.side_by_side;
        if ui.checkbox(&mut sbs, "Side by side").changed() {
            state.side_by_side = sbs;
            let b = sbs.then(|| state.lanes[1].settings());
            state.push(Request::SideBySide(b));
        }
    });
    if let Some(p) = state.status.as_ref().and_then(|s| s.recording.as_ref()) {
        ui.small(format!("recording to {}", p.display()));
    }
    if let Some(m) = state.status.as_ref().and_then(|s| s.message.as_ref()) {
        ui.small(RichText::new(m).italics());
    }
}

fn lane_ui(ui: &mut Ui, state: &mut PanelState, k: usize) {
    let title = if state.side_by_side {
        format!("Run {}", if k == 0 { "A" } else { "B" })
    } else {
        "Neighbour search".to_string()
    };
    ui.strong(title);
    let mut lane = state.lanes[k];
    let before = lane;
    ui.radio_value(&mut lane.method, Method::Rcut, "constant cut-off radius");
    ui.radio_value(
        &mut lane.method,
        Method::Knn,
        "constant number of neighbours",
    );
    ui.radio_value(
        &mut lane.method,
        Method::KnnSmooth,
        "constant N, smooth (h–ρ iteration, grad-h)",
    );
    if lane.method != before.method {
        state.push(Request::set(Some(k), &params::METHOD, lane.method.name()));
    }
    ui.horizontal(|ui| {
        ui.label("cell factor");
        for f in CELL_FACTOR_PRESETS {
            let on = !lane.custom && lane.cell_factor == f;
            if ui.selectable_label(on, format!("{f:?}")).clicked() && !on {
                lane.custom = false;
                lane.cell_factor = f;
                state.push(Request::set(Some(k), &params::CELL_FACTOR, f));
            }
        }
        if ui.selectable_label(lane.custom, "custom").clicked() {
            lane.custom = true;
        }
        if lane.custom {
            let (lo, hi) = params::CELL_FACTOR.bounds(state.spacing as f64);
            let r = ui.add(
                DragValue::new(&mut lane.cell_factor)
                    .range(lo..=hi)
                    .speed(0.01)
                    .max_decimals(3),
            );
            if committed(&r) {
                state.push(Request::set(
                    Some(k),
                    &params::CELL_FACTOR,
                    lane.cell_factor,
                ));
            }
        }
    });
    // N and rcut, each matched to the other.
    let mut n = lane.count;
    let mut rc = lane.rcut;
    let mut edited = false;
    ui.horizontal(|ui| {
        let (lo, hi) = params::COUNT.bounds(state.spacing as f64);
        let r = ui.add(
            DragValue::new(&mut n)
                .range(lo.max(2.0) as usize..=hi as usize)
                .prefix("N = "),
        );
        if committed(&r) {
            rc = state.rcut_for(n);
            edited = true;
        }
        let (lo, hi) = params::RCUT.bounds(state.spacing as f64);
        let r = ui.add(
            DragValue::new(&mut rc)
                .range(lo as f32..=hi as f32)
                .speed(0.00002)
                .max_decimals(6)
                .prefix("rcut = ")
                .suffix(" m"),
        );
        if committed(&r) {
            n = state.n_for(rc);
            edited = true;
        }
    });
    if edited && (n != lane.count || rc != lane.rcut) {
        lane.count = n;
        lane.rcut = rc;
        state.push(Request::Set {
            lane: Some(k),
            changes: vec![(&params::COUNT, n.into()), (&params::RCUT, rc.into())],
        });
    }
    let shown = match lane.method {
        Method::Rcut => format!(
            "uses rcut = {:.5} m ({:.2} dx); matched N = {}",
            lane.rcut,
            lane.rcut / state.spacing,
            state.n_for(lane.rcut)
        ),
        Method::Knn | Method::KnnSmooth => format!(
            "uses N = {}; matched rcut = {:.5} m ({:.2} dx)",
            lane.count,
            state.rcut_for(lane.count),
            state.rcut_for(lane.count) / state.spacing
        ),
    };
    ui.small(shown);
    let mut sk = lane.skin;
    let (lo, hi) = params::SKIN.bounds(state.spacing as f64);
    let r = ui
        .add(
            DragValue::new(&mut sk)
                .range(lo as f32..=hi as f32)
                .speed(0.01)
                .max_decimals(2)
                .prefix("kept lists, skin = "),
        )
        .on_hover_text(params::SKIN.description);
    if committed(&r) && sk != lane.skin {
        lane.skin = sk;
        state.push(Request::set(Some(k), &params::SKIN, sk));
    }
    if lane.method == Method::Knn {
        let mut ex = lane.exact;
        if ui.checkbox(&mut ex, "exact N nearest").changed() {
            lane.exact = ex;
            state.push(Request::set(Some(k), &params::EXACT, ex));
        }
        let mut sm = lane.smooth_cutoff;
        if ui
            .checkbox(&mut sm, params::SMOOTH_CUTOFF.label)
            .on_hover_text(params::SMOOTH_CUTOFF.description)
            .changed()
        {
            lane.smooth_cutoff = sm;
            state.push(Request::set(Some(k), &params::SMOOTH_CUTOFF, sm));
        }
        let mut wc = lane.walls_count;
        if ui
            .checkbox(&mut wc, params::WALLS_COUNT.label)
            .on_hover_text(params::WALLS_COUNT.description)
            .changed()
        {
            lane.walls_count = wc;
            state.push(Request::set(Some(k), &params::WALLS_COUNT, wc));
        }
    }
    state.lanes[k] = lane;
    let verdict = state.validation(k);
    let colour = if verdict.starts_with("validated") {
        Color32::from_rgb(106, 190, 110)
    } else if verdict.starts_with("fails") {
        Color32::LIGHT_RED
    } else {
        ui.visuals().weak_text_color()
    };
    ui.label(RichText::new(verdict).small().color(colour))
        .on_hover_text("the validation matrix (`sphlab bench validate`, benches/results/validate.md) for this combination");
    if k == 0 {
        ui.horizontal(|ui| {
            ui.label("match N ↔ rcut by");
            ui.radio_value(&mut state.matching, MatchBy::Theory, "eq. (2)");
            ui.add_enabled_ui(state.calibration.is_some(), |ui| {
                ui.radio_value(&mut state.matching, MatchBy::Empirical, "calibration");
            });
        });
        if state.calibration.is_none() {
            ui.small(state.calibration_note.as_str());
        }
    }
}

/// The shared live parameters, one widget each, as the registry declares them.
fn params_ui(ui: &mut Ui, state: &mut PanelState) {
    ui.strong("Physics");
    let dx = state.spacing as f64;
    let mut changed = Vec::new();
    // knn_smooth's h–ρ iteration sums the densities whatever the density row says.
    let lanes = if state.side_by_side { 2 } else { 1 };
    let smooth = state.lanes[..lanes]
        .iter()
        .any(|l| l.method == Method::KnnSmooth);
    egui::Grid::new("params").num_columns(2).show(ui, |ui| {
        for (p, v) in state.params.iter_mut() {
            ui.label(p.label).on_hover_text(p.description);
            if let Some(new) = param_widget(ui, p, v, dx) {
                *v = new.clone();
                changed.push((*p, new));
            }
            ui.end_row();
            if smooth && p.key == params::DENSITY.key {
                ui.label("");
                ui.small("knn_smooth sums its densities (h–ρ iteration) whatever this says");
                ui.end_row();
            }
        }
    });
    for (p, v) in changed {
        state.push(Request::set(None, p, v));
    }
}

/// One parameter's widget; returns the new value when an edit is complete.
fn param_widget(ui: &mut Ui, p: &Param, v: &Value, dx: f64) -> Option<Value> {
    let unit = if p.unit.is_empty() {
        String::new()
    } else {
        format!(" {}", p.unit)
    };
    match (p.range, v) {
        (Range::Choice(cs), Value::Choice(cur)) => {
            let mut pick = cur.clone();
            ui.horizontal(|ui| {
                for c in cs {
                    ui.radio_value(&mut pick, c.name.to_string(), c.label);
                }
            });
            (pick != *cur).then_some(Value::Choice(pick))
        }
        (Range::Flag, Value::Flag(b)) => {
            let mut on = *b;
            ui.checkbox(&mut on, "")
                .changed()
                .then_some(Value::Flag(on))
        }
        (Range::Integer { .. }, Value::Integer(n)) => {
            let (lo, hi) = p.bounds(dx);
            let mut x = *n;
            let r = ui.add(DragValue::new(&mut x).range(lo as i64..=hi as i64));
            (committed(&r) && x != *n).then_some(Value::Integer(x))
        }
        (Range::Real { .. }, Value::Real(cur)) => {
            let (lo, hi) = p.bounds(dx);
            let mut x = *cur;
            // A drag moves the value by about 1% of its size (ν is 1e-6, c is 15).
            let speed = (x.abs() * 0.01).max(hi * 1e-7);
            let r = ui.add(
                DragValue::new(&mut x)
                    .range(lo..=hi)
                    .speed(speed)
                    .max_decimals(8)
                    .suffix(unit),
            );
            (committed(&r) && x != *cur).then_some(Value::Real(x))
        }
        (_, v) => {
            ui.label(v.to_string());
            None
        }
    }
}

/// Colours of the five phases in the bar plot.
const PHASE_COLOURS: [Color32; 5] = [
    Color32::from_rgb(86, 156, 214),
    Color32::from_rgb(106, 190, 110),
    Color32::from_rgb(230, 150, 60),
    Color32::from_rgb(214, 90, 90),
    Color32::from_rgb(170, 130, 210),
];

fn readouts_ui(ui: &mut Ui, state: &PanelState) {
    ui.strong("Live");
    let Some(s) = &state.status else {
        ui.label("waiting for the solver…");
        return;
    };
    ui.label(format!(
        "{:.1} steps/s{}",
        s.steps_per_second,
        if s.paused { " (paused)" } else { "" }
    ));
    for l in &s.lanes {
        ui.push_id(("readout", &l.name), |ui| {
            if s.lanes.len() > 1 {
                ui.strong(format!("run {}: {}", l.name, l.settings.method.name()));
            }
            egui::Grid::new("readout").num_columns(2).show(ui, |ui| {
                let row = |ui: &mut Ui, k: &str, v: String| {
                    ui.label(k);
                    ui.monospace(v);
                    ui.end_row();
                };
                row(ui, "step", format!("{} (t = {:.4} s)", l.step, l.time));
                row(ui, "active particles", format!("{}", l.active));
                row(ui, "mean neighbours", format!("{:.2}", l.neighbors_mean));
                row(ui, "mean cut-off", format!("{:.5} m", l.cutoff_mean));
                row(ui, "kinetic energy", format!("{:.4e} J", l.kinetic_energy));
                row(ui, "pressure noise", format!("{:.4}", l.pressure_noise));
                row(
                    ui,
                    "knn < N / beyond cell",
                    format!("{} / {}", l.knn_fewer_than_n, l.knn_beyond_cell),
                );
            });
            phase_bars(ui, &l.phases_ms);
            if let Some(b) = &l.blew_up {
                ui.colored_label(Color32::LIGHT_RED, b);
            }
        });
    }
}

/// The five phase times of the current step as horizontal bars (ms).
fn phase_bars(ui: &mut Ui, ms: &PhaseTimes) {
    let total = ms.total();
    let max = ms.max().max(1e-9);
    ui.label(format!("phase times of this step: {total:.3} ms"));
    let w = ui.available_width().clamp(120.0, 400.0);
    for (ph, t) in ms.iter() {
        ui.horizontal(|ui| {
            ui.add_sized(
                [90.0, 14.0],
                egui::Label::new(RichText::new(ph.name()).small()),
            );
            let bar_w = (w - 170.0).max(40.0);
            let (rect, _) = ui.allocate_exact_size(vec2(bar_w, 10.0), Sense::hover());
            let frac = (t / max).clamp(0.0, 1.0) as f32;
            let mut bar = rect;
            bar.set_width((rect.width() * frac).max(1.0));
            ui.painter()
                .rect_filled(rect, 0.0, ui.visuals().extreme_bg_color);
            ui.painter()
                .rect_filled(bar, 0.0, PHASE_COLOURS[ph as usize]);
            ui.small(format!("{t:.3}"));
        });
    }
}
