//! The window: the Rerun viewer embedded in an eframe app, with the control panel on the
//! right (after the rerun repository's `examples/rust/extend_viewer_ui`). The solver thread
//! logs into a recording stream whose sink feeds the viewer in-process through a log
//! channel; the GUI thread only forwards the panel's commands and reads statuses.

use super::panel::{PanelState, panel_ui};
use super::worker::{LiveSink, Notify, Request, Status, Worker, WorkerOptions};
use crate::params;
use crate::scenario::Scenario;
use rerun::external::re_log_channel::{self, LogSource};
use rerun::external::{re_memory, re_viewer, tokio};
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, Sender};
use std::sync::{Arc, OnceLock};
use std::time::Duration;

/// How the window opens.
#[derive(Clone, Debug, Default)]
pub struct AppOptions {
    /// Bytes the embedded viewer may hold before it drops its oldest frames (`None`: no
    /// limit).
    pub memory_limit: Option<u64>,
    /// Write a screenshot of the whole window to this PNG, then close.
    pub screenshot: Option<PathBuf>,
    /// Before a screenshot, let the solver take this many steps.
    pub screenshot_after_steps: u64,
    /// Before a screenshot, switch run A to the other method at this step (shows a switch).
    pub screenshot_switch_at: Option<u64>,
    /// The window's inner size in points (`None`: 1600 × 1000).
    pub window_size: Option<[f32; 2]>,
}

/// Why the window could not be shown.
#[derive(Debug)]
pub enum AppError {
    /// No display server to talk to.
    NoDisplay,
    /// eframe / wgpu failed to start.
    Start(String),
}

impl std::fmt::Display for AppError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AppError::NoDisplay => {
                write!(f, "no display (neither DISPLAY nor WAYLAND_DISPLAY is set)")
            }
            AppError::Start(e) => write!(f, "the window could not be opened ({e})"),
        }
    }
}

/// Is there a display server to open a window on?
pub fn display_available() -> bool {
    ["DISPLAY", "WAYLAND_DISPLAY"]
        .iter()
        .any(|v| std::env::var_os(v).is_some_and(|s| !s.is_empty()))
}

struct PanelApp {
    viewer: re_viewer::App,
    panel: PanelState,
    tx: Sender<Request>,
    rx: Receiver<Status>,
    /// The screenshot that closes the window once written.
    screenshot: Option<PathBuf>,
    frames: u32,
    /// Frames drawn since the last memory log line.
    drawn: u64,
    requested: bool,
    closing: bool,
    /// Set by SIGINT, SIGTERM or SIGHUP.
    stop: Arc<std::sync::atomic::AtomicBool>,
    /// Every .rrd file the session wrote (the record toggle may start several), for the
    /// message at the end.
    saved: Arc<std::sync::Mutex<Vec<PathBuf>>>,
    /// With `SPHLAB_MEMORY_LOG` set, when memory use was last printed (for soak runs).
    memory_log: Option<std::time::Instant>,
}

/// Frames drawn before the screenshot is taken (the viewer ingests and lays out meanwhile).
const SCREENSHOT_AFTER_FRAMES: u32 = 100;

/// Write an egui screenshot as a PNG (through plotters' bitmap encoder).
fn save_png(path: &std::path::Path, image: &egui::ColorImage) -> Result<(), String> {
    use plotters::prelude::{BitMapBackend, DrawingBackend};
    let [w, h] = image.size;
    let rgb: Vec<u8> = image
        .pixels
        .iter()
        .flat_map(|c| [c.r(), c.g(), c.b()])
        .collect();
    let mut b = BitMapBackend::new(path, (w as u32, h as u32));
    b.blit_bitmap((0, 0), (w as u32, h as u32), &rgb)
        .map_err(|e| e.to_string())?;
    b.present().map_err(|e| e.to_string())
}

impl PanelApp {
    /// Our own whole-window screenshot (the viewer's startup option resizes the window,
    /// which misbehaves under Xvfb): request it after some frames, save it, close.
    fn screenshot(&mut self, ctx: &egui::Context) {
        let Some(path) = self.screenshot.clone() else {
            return;
        };
        self.frames += 1;
        ctx.request_repaint();
        if !self.requested && self.frames >= SCREENSHOT_AFTER_FRAMES {
            self.requested = true;
            ctx.send_viewport_cmd(egui::ViewportCommand::Screenshot(egui::UserData::default()));
        }
        let shot = ctx.input(|i| {
            i.raw.events.iter().find_map(|e| match e {
                egui::Event::Screenshot { image, .. } => Some(image.clone()),
                _ => None,
            })
        });
        if let Some(image) = shot {
            match save_png(&path, &image) {
                Ok(()) => eprintln!("screenshot written to {}", path.display()),
                Err(e) => eprintln!("error: cannot write the screenshot {}: {e}", path.display()),
            }
            self.closing = true;
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
        }
    }
}

impl PanelApp {
    fn exchange(&mut self) {
        while let Ok(s) = self.rx.try_recv() {
            if let Some(p) = &s.recording {
                let mut saved = self.saved.lock().unwrap_or_else(|e| e.into_inner());
                if !saved.contains(p) {
                    saved.push(p.clone());
                }
            }
            self.panel.update(s);
        }
        for c in self.panel.take_commands() {
            let _ = self.tx.send(c);
        }
    }
}

impl eframe::App for PanelApp {
    /// No zoom or window state carried over from an earlier session (a screenshot changes
    /// the zoom temporarily).
    fn persist_egui_memory(&self) -> bool {
        false
    }

    fn clear_color(&self, visuals: &egui::Visuals) -> [f32; 4] {
        self.viewer.clear_color(visuals)
    }

    fn logic(&mut self, ctx: &egui::Context, frame: &mut eframe::Frame) {
        if !self.closing {
            self.screenshot(ctx);
        }
        // SIGINT, SIGTERM or SIGHUP: close as the window's button does, so the worker
        // finalises the recording; polled also while paused.
        if !self.closing && self.stop.load(std::sync::atomic::Ordering::Relaxed) {
            self.closing = true;
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
        }
        ctx.request_repaint_after(Duration::from_millis(250));
        if self.closing {
            return;
        }
        self.exchange();
        self.viewer.logic(ctx, frame);
        if let Some(t) = self.memory_log
            && t.elapsed() >= Duration::from_secs(10)
        {
            // The bytes the viewer's limit compares (Rust allocations) beside the process's
            // resident set, which also holds what C libraries (the software renderer) allocate.
            let m = re_memory::MemoryUse::capture();
            let mb = |b: Option<u64>| b.map_or(-1.0, |b| b as f64 / 1e6);
            eprintln!(
                "memory: counted {:.0} MB, resident {:.0} MB, limit {}, {:.1} frames/s drawn",
                mb(m.counted),
                mb(m.resident),
                self.viewer.app_options().memory_limit,
                self.drawn as f64 / t.elapsed().as_secs_f64()
            );
            self.memory_log = Some(std::time::Instant::now());
            self.drawn = 0;
        }
    }

    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        if self.closing {
            return;
        }
        self.drawn += 1;
        egui::Panel::right("sphlab_panel")
            .default_size(340.0)
            .resizable(true)
            .show(ui, |ui| {
                egui::ScrollArea::vertical()
                    .auto_shrink([false, false])
                    .show(ui, |ui| panel_ui(ui, &mut self.panel));
            });
        self.viewer.ui(ui, frame);
        self.exchange();
    }
}

/// Open the window on `scenario` and run until it is closed. The solver thread is stopped
/// and the recording finalised before this returns.
pub fn run_app(
    scenario: Scenario,
    mut wopts: WorkerOptions,
    app: AppOptions,
) -> Result<Vec<PathBuf>, AppError> {
    if !display_available() {
        return Err(AppError::NoDisplay);
    }
    let main_thread_token = re_viewer::MainThreadToken::i_promise_i_am_on_the_main_thread();
    let runtime = tokio::runtime::Runtime::new().map_err(|e| AppError::Start(e.to_string()))?;

    // The in-process channel into the embedded viewer.
    let (log_tx, log_rx) = re_log_channel::log_channel(LogSource::Sdk);
    let backlog = log_tx.clone();
    wopts.live_ready = Some(Arc::new(move || backlog.is_empty()));
    let live: LiveSink = Arc::new(move |msgs| {
        for m in msgs {
            let _ = log_tx.send(m.clone().into());
        }
    });
    let ctx_cell: Arc<OnceLock<egui::Context>> = Arc::new(OnceLock::new());
    let cell = ctx_cell.clone();
    let notify: Notify = Arc::new(move || {
        if let Some(c) = cell.get() {
            c.request_repaint();
        }
    });
    wopts.live = Some(live);
    wopts.notify = Some(notify);
    let path = wopts.scenario_path.clone();
    let title = format!("sphlab — {}", scenario.name);
    let mut panel = PanelState::new(&scenario, &path);
    let mut worker = Worker::spawn(scenario, wopts);
    if let (Some(_), Some(at)) = (&app.screenshot, app.screenshot_switch_at) {
        let st = worker.wait_for(Duration::from_secs(600), |s| {
            s.lanes
                .first()
                .is_some_and(|l| l.step >= at || l.blew_up.is_some())
        });
        if let Some(st) = st {
            let m = st.lanes[0].settings.method.other();
            panel.lanes[0].method = m;
            worker.send(Request::set(Some(0), &params::METHOD, m.name()));
        }
    }
    if app.screenshot.is_some() && app.screenshot_after_steps > 0 {
        let k = app.screenshot_after_steps;
        worker.wait_for(Duration::from_secs(600), |s| {
            s.lanes
                .first()
                .is_some_and(|l| l.step >= k || l.blew_up.is_some())
        });
    }
    if let Some(s) = worker.latest().cloned() {
        panel.update(s);
    }
    let (tx, rx) = worker.take_channels();

    let mut native_options = re_viewer::native::eframe_options(None);
    native_options.viewport = native_options
        .viewport
        .with_app_id("sphlab_panel")
        .with_title(title.clone())
        .with_inner_size(app.window_size.unwrap_or([1600.0, 1000.0]));
    native_options.persist_window = false;
    if let Some(p) = &app.screenshot {
        let _ = std::fs::remove_file(p);
    }
    let mut startup = re_viewer::StartupOptions {
        persist_state: false,
        hide_welcome_screen: true,
        expect_data_soon: Some(true),
        ..Default::default()
    };
    // Room for the views beside our panel: the viewer's own side panels start collapsed.
    {
        use rerun::external::re_sdk_types::blueprint::components::PanelState as Ps;
        let o = &mut startup.panel_state_overrides;
        o.blueprint = Some(Ps::Collapsed);
        o.selection = Some(Ps::Collapsed);
    }
    let screenshot = app.screenshot.clone();
    let stop = crate::signals::stop_flag();
    let memory_limit = app.memory_limit;
    let saved: Arc<std::sync::Mutex<Vec<PathBuf>>> = Arc::default();
    if let Some(p) = worker.latest().and_then(|s| s.recording.clone()) {
        saved.lock().unwrap_or_else(|e| e.into_inner()).push(p);
    }
    let kept = saved.clone();
    let handle = runtime.handle().clone();
    let result = eframe::run_native(
        &title,
        native_options,
        Box::new(move |cc| {
            re_viewer::customize_eframe_and_setup_renderer(cc)?;
            let _ = ctx_cell.set(cc.egui_ctx.clone());
            let mut viewer = re_viewer::App::new(
                main_thread_token,
                re_viewer::build_info(),
                re_viewer::AppEnvironment::Custom("sphlab panel".to_owned()),
                startup,
                cc,
                None,
                re_viewer::AsyncRuntimeHandle::new_native(handle),
            );
            viewer.app_options_mut().memory_limit = match memory_limit {
                Some(b) => re_memory::MemoryLimit::from_bytes(b),
                None => re_memory::MemoryLimit::UNLIMITED,
            };
            viewer.add_log_receiver(log_rx);
            Ok(Box::new(PanelApp {
                viewer,
                panel,
                tx,
                rx,
                screenshot,
                frames: 0,
                drawn: 0,
                requested: false,
                closing: false,
                stop,
                saved: kept,
                memory_log: std::env::var_os("SPHLAB_MEMORY_LOG")
                    .map(|_| std::time::Instant::now()),
            }))
        }),
    );
    // Closing the window ends here: stop the solver, finalise the recording.
    worker.shutdown();
    drop(runtime);
    result.map_err(|e| AppError::Start(e.to_string()))?;
    let saved = saved.lock().unwrap_or_else(|e| e.into_inner()).clone();
    Ok(saved)
}
