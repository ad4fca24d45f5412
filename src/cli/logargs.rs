//! The logging flags shared by `run` and `compare`, and turning them into a logger.

use crate::logging::{self, LogOptions, SinkOptions};
use clap::Args;
use std::path::PathBuf;

/// Where and how a run is logged.
#[derive(Args, Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct LogArgs {
    /// Start a Rerun viewer (or reuse a running one) and stream to it.
    #[arg(long)]
    pub spawn: bool,
    /// Stream to a running viewer (default URL rerun+http://127.0.0.1:9876/proxy).
    #[arg(long, value_name = "URL", num_args = 0..=1, default_missing_value = "")]
    pub connect: Option<String>,
    /// Write the recording to this .rrd file (checked before the run starts).
    #[arg(long, value_name = "FILE.rrd")]
    pub save: Option<PathBuf>,
    /// No logging at all (benchmarks, servers).
    #[arg(long, conflicts_with_all = ["spawn", "connect", "save"])]
    pub headless: bool,
    /// Log a frame every K steps (default: by --log-fps).
    #[arg(long, value_name = "K")]
    pub log_every: Option<u64>,
    /// Frames per simulated second (default 60: a real-time replay at 60 fps).
    #[arg(long, value_name = "F")]
    pub log_fps: Option<f64>,
    /// Density colour range in kg/m³ (default 995,1005 as in the paper).
    #[arg(long, value_name = "MIN,MAX")]
    pub density_range: Option<String>,
}

impl LogArgs {
    /// The sink options.
    pub fn sinks(&self) -> SinkOptions {
        SinkOptions {
            spawn: self.spawn,
            connect: self.connect.clone(),
            save: self.save.clone(),
            headless: self.headless,
            ..SinkOptions::default()
        }
    }

    /// Check the flags before any work: the save path, the range, the cadence.
    pub fn check(&self) -> Result<LogOptions, String> {
        if let Some(p) = &self.save {
            logging::check_save_path(p)?;
        }
        let mut o = LogOptions::default();
        if let Some(k) = self.log_every {
            if k == 0 {
                return Err("--log-every must be at least 1".into());
            }
            o.every = k;
        }
        if let Some(f) = self.log_fps {
            if !(f.is_finite() && f > 0.0) {
                return Err(format!("--log-fps must be a number > 0 (got {f})"));
            }
            o.fps = f;
        }
        if let Some(r) = &self.density_range {
            let parts: Vec<&str> = r.split(',').collect();
            let parsed: Option<Vec<f32>> = (parts.len() == 2)
                .then(|| parts.iter().map(|p| p.trim().parse::<f32>().ok()).collect())
                .flatten();
            match parsed.as_deref() {
                Some(&[lo, hi]) if lo.is_finite() && hi.is_finite() && hi > lo => {
                    o.density_range = (lo, hi)
                }
                _ => {
                    return Err(format!(
                        "--density-range `{r}`: expected MIN,MAX in kg/m³ with MIN < MAX, e.g. 995,1005"
                    ));
                }
            }
        }
        Ok(o)
    }

    /// Open the recording stream (None when headless). Prints where a file goes and how
    /// to open it.
    pub fn open(&self, default_name: &str) -> Result<Option<rerun::RecordingStream>, String> {
        Ok(self.open_file(default_name, None)?.map(|(rec, _)| rec))
    }

    /// As [`LogArgs::open`], with the file being written, and under a given recording id
    /// (a resumed run continues its recording).
    pub fn open_file(
        &self,
        default_name: &str,
        recording_id: Option<String>,
    ) -> Result<Option<(rerun::RecordingStream, Option<PathBuf>)>, String> {
        if self.headless {
            return Ok(None);
        }
        let mut sinks = self.sinks();
        sinks.recording_id = recording_id;
        let (rec, file) = logging::open_stream("sphlab", &sinks, default_name)?;
        if let Some(f) = &file {
            eprintln!(
                "recording to {}  (open it with: rerun {})",
                f.display(),
                f.display()
            );
        }
        Ok(Some((rec, file)))
    }
}
