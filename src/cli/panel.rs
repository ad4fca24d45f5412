//! `sphlab panel [SCENARIO]` (and `sphlab` with no arguments): the interactive simulator,
//! one window with the embedded Rerun viewer and the control panel (see [`crate::ui`]).
//! Without a display, or in a build without the `viewer` feature, it says so in one line and
//! records the run to `recordings/` instead, as `sphlab run` does.

use super::{LogArgs, RunArgs};
use crate::exit::{Outcome, bad_input};
use crate::scenario;
use clap::{Args, Parser};
use std::path::PathBuf;

/// The scenario opened by a bare `sphlab`.
pub const DEFAULT_SCENARIO: &str = "scenarios/dam_break.toml";

/// The viewer's default memory limit: a quarter of the RAM leaves the rest to the solver and
/// the machine (Rerun's own default, 75%, lets a long session push a 2-core desktop into swap).
pub const DEFAULT_MEMORY_LIMIT: &str = "25%";

/// How much memory the embedded viewer may use before it drops its oldest frames.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MemoryLimit {
    /// At most this many bytes.
    Bytes(u64),
    /// At most this share (0–1) of the machine's RAM.
    Fraction(f64),
    /// Keep everything.
    Unlimited,
}

impl MemoryLimit {
    /// Rerun's syntax: `16GB`, `500MB`, `2000kB`, `123B` (decimal units), `50%`, `unlimited`.
    pub fn parse(s: &str) -> Result<MemoryLimit, String> {
        let t = s.trim();
        if matches!(t, "unlimited" | "none") {
            return Ok(MemoryLimit::Unlimited);
        }
        if let Some(pc) = t.strip_suffix('%') {
            return match pc.trim().parse::<f64>() {
                Ok(x) if (0.0..=100.0).contains(&x) && x > 0.0 => {
                    Ok(MemoryLimit::Fraction(x / 100.0))
                }
                _ => Err(format!(
                    "expected a percentage of the RAM in (0, 100], e.g. `25%`, got `{s}`"
                )),
            };
        }
        match rerun::external::re_format::parse_bytes(t) {
            Some(b) if b > 0 => Ok(MemoryLimit::Bytes(b as u64)),
            _ => Err(format!(
                "expected a size such as `2GB` or `500MB` (decimal units, case as written), a share of the RAM such as `25%`, or `unlimited`; got `{s}`"
            )),
        }
    }

    /// The limit in bytes, `None` when unlimited (or when the RAM cannot be read for a share).
    pub fn bytes(self) -> Option<u64> {
        match self {
            MemoryLimit::Bytes(b) => Some(b),
            MemoryLimit::Fraction(f) => total_ram().map(|t| (f * t as f64) as u64),
            MemoryLimit::Unlimited => None,
        }
    }
}

/// The machine's RAM (bytes).
fn total_ram() -> Option<u64> {
    super::setup::meminfo_bytes("MemTotal:")
}

/// Arguments of `sphlab panel`.
#[derive(Args, Debug, Clone)]
pub struct PanelArgs {
    /// Scenario file (default: scenarios/dam_break.toml).
    pub scenario: Option<PathBuf>,
    /// Override any scenario key, e.g. --set spacing=0.0071438 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Also record the run to this .rrd file from the start (the panel's record toggle).
    #[arg(long, value_name = "FILE.rrd")]
    pub save: Option<PathBuf>,
    /// Steps between displayed frames at the start (the panel's speed slider).
    #[arg(long, value_name = "K", default_value_t = 10)]
    pub steps_per_frame: u32,
    /// Open paused.
    #[arg(long)]
    pub paused: bool,
    /// Solver threads (default: all cores).
    #[arg(long, value_name = "T", value_parser = clap::value_parser!(u16).range(1..))]
    pub threads: Option<u16>,
    /// Density colour range in kg/m³ (default 995,1005).
    #[arg(long, value_name = "MIN,MAX")]
    pub density_range: Option<String>,
    /// Memory the embedded viewer may hold, in Rerun's syntax (`2GB`, `500MB`, `25%` of the
    /// RAM, `unlimited`); beyond it the viewer drops the oldest frames (the recording file
    /// keeps every frame). The solver's own memory counts too.
    #[arg(long, value_name = "LIMIT", default_value = DEFAULT_MEMORY_LIMIT, value_parser = MemoryLimit::parse)]
    pub memory_limit: MemoryLimit,
    /// The window's size in points, WIDTHxHEIGHT (default 1600x1000).
    #[arg(long, value_name = "WxH", value_parser = parse_window_size)]
    pub window_size: Option<[u32; 2]>,
    /// Write a screenshot of the whole window to FILE.png and close (after --screenshot-steps).
    #[arg(long, value_name = "FILE.png", hide = true)]
    pub screenshot: Option<PathBuf>,
    /// Steps the solver takes before the screenshot.
    #[arg(long, value_name = "K", default_value_t = 300, hide = true)]
    pub screenshot_steps: u64,
    /// Before the screenshot, switch to the other method at this step.
    #[arg(long, value_name = "K", hide = true)]
    pub screenshot_switch_at: Option<u64>,
}

#[derive(Parser)]
struct Bare {
    #[command(flatten)]
    args: PanelArgs,
}

impl Default for PanelArgs {
    fn default() -> Self {
        Bare::parse_from(["sphlab"]).args
    }
}

fn log_args(args: &PanelArgs) -> LogArgs {
    LogArgs {
        save: args.save.clone(),
        density_range: args.density_range.clone(),
        ..LogArgs::default()
    }
}

/// `sphlab panel`.
pub fn panel(args: PanelArgs) -> Outcome {
    let path = args
        .scenario
        .clone()
        .unwrap_or_else(|| PathBuf::from(DEFAULT_SCENARIO));
    super::setup::refuse_gas(&path)?;
    let scenario = scenario::load(&path, &args.set).map_err(bad_input)?;
    if let Err(e) = super::setup::check_memory(&scenario) {
        return Err(bad_input(format!("{}: {e}", path.display())));
    }
    let log = log_args(&args).check().map_err(bad_input)?;
    if args.steps_per_frame == 0 {
        return Err(bad_input("--steps-per-frame must be at least 1"));
    }
    #[cfg(feature = "viewer")]
    {
        use crate::ui;
        if ui::display_available() {
            if let Some(t) = args.threads {
                // The GUI must stay on the main thread: size the global pool instead.
                let _ = rayon::ThreadPoolBuilder::new()
                    .num_threads(t as usize)
                    .build_global();
            }
            if let (Some(limit), Some(solver)) = (
                args.memory_limit.bytes(),
                Some(scenario::build::estimate_bytes(&scenario)),
            ) && (limit as f64) < solver * 1.5
            {
                eprintln!(
                    "sphlab panel: warning: --memory-limit {} is below 1.5 × the solver's own estimated {:.0} MB; the viewer will keep only the newest frames",
                    limit,
                    solver / 1e6
                );
            }
            let mut w = ui::WorkerOptions::new(path.clone());
            w.save = args.save.clone();
            w.log = log;
            w.steps_per_frame = args.steps_per_frame;
            w.start_paused = args.paused;
            let app = ui::AppOptions {
                memory_limit: args.memory_limit.bytes(),
                screenshot: args.screenshot.clone(),
                screenshot_after_steps: args.screenshot_steps,
                screenshot_switch_at: args.screenshot_switch_at,
                window_size: args.window_size.map(|[w, h]| [w as f32, h as f32]),
            };
            match ui::run_app(scenario, w, app) {
                Ok(saved) => {
                    let what = saved_message(&saved);
                    return match crate::signals::received() {
                        Some((name, code)) => {
                            eprintln!("sphlab panel: stopped by {name}; {what}");
                            Err(crate::exit::Error::Interrupted(code))
                        }
                        None => {
                            eprintln!("sphlab panel: {what}");
                            Ok(())
                        }
                    };
                }
                Err(e) => {
                    eprintln!("sphlab panel: {e}; recording the run instead, as `sphlab run` does")
                }
            }
        } else {
            eprintln!(
                "sphlab panel: no display (DISPLAY and WAYLAND_DISPLAY are unset); recording the run instead, as `sphlab run` does"
            );
        }
    }
    #[cfg(not(feature = "viewer"))]
    {
        let _ = (&scenario, log);
        eprintln!(
            "sphlab panel: built without the viewer (cargo feature `viewer`); recording the run instead, as `sphlab run` does"
        );
    }
    record(args, path)
}

/// What a panel session leaves on disk, for the message at its end.
#[cfg_attr(not(feature = "viewer"), allow(dead_code))]
pub(crate) fn saved_message(saved: &[PathBuf]) -> String {
    match saved {
        [] => "nothing was recorded (the record toggle was off)".to_string(),
        [p] => format!("the recording {} is complete", p.display()),
        many => format!(
            "the recordings {} are complete",
            many.iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// `--window-size 1280x800`: each side 200 to 10,000 points.
fn parse_window_size(s: &str) -> Result<[u32; 2], String> {
    let bad = || {
        format!("`{s}`: give the size as WIDTHxHEIGHT in points, each 200 to 10000, e.g. 1280x800")
    };
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let side = |v: &str| {
        v.trim()
            .parse::<u32>()
            .ok()
            .filter(|v| (200..=10_000).contains(v))
    };
    Ok([side(w).ok_or_else(bad)?, side(h).ok_or_else(bad)?])
}

/// The fallback: `sphlab run SCENARIO` with the default recording (or `--save`).
fn record(args: PanelArgs, path: PathBuf) -> Outcome {
    let log = log_args(&args);
    let mut run = RunArgs::file(path, args.set);
    run.control.threads = args.threads;
    run.log = log;
    super::run::run(run)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_sizes_parse_and_absurd_ones_are_refused() {
        assert_eq!(parse_window_size("1280x800"), Ok([1280, 800]));
        assert_eq!(parse_window_size("640X480"), Ok([640, 480]));
        for bad in ["1280", "0x800", "1280x", "axb", "100000x800"] {
            assert!(parse_window_size(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn memory_limits_parse_as_rerun_writes_them() {
        assert_eq!(
            MemoryLimit::parse("2GB"),
            Ok(MemoryLimit::Bytes(2_000_000_000))
        );
        assert_eq!(
            MemoryLimit::parse("500MB"),
            Ok(MemoryLimit::Bytes(500_000_000))
        );
        assert_eq!(MemoryLimit::parse("25%"), Ok(MemoryLimit::Fraction(0.25)));
        assert_eq!(MemoryLimit::parse("unlimited"), Ok(MemoryLimit::Unlimited));
        for bad in ["", "2gb", "0%", "150%", "-1GB", "lots", "0"] {
            assert!(MemoryLimit::parse(bad).is_err(), "`{bad}` accepted");
        }
        assert!(MemoryLimit::parse(DEFAULT_MEMORY_LIMIT).is_ok());
        // A share of the RAM is a share of what /proc/meminfo reports.
        if let (Some(total), Some(q)) = (total_ram(), MemoryLimit::Fraction(0.25).bytes()) {
            assert!((q as f64 / total as f64 - 0.25).abs() < 1e-9);
        }
    }

    #[test]
    fn the_stop_message_names_what_was_saved() {
        assert!(saved_message(&[]).contains("nothing was recorded"));
        let one = saved_message(&[PathBuf::from("recordings/a.rrd")]);
        assert_eq!(one, "the recording recordings/a.rrd is complete");
        let two = saved_message(&[PathBuf::from("a.rrd"), PathBuf::from("b.rrd")]);
        assert_eq!(two, "the recordings a.rrd, b.rrd are complete");
    }
}
