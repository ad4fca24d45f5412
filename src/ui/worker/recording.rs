//! The worker's recording: the live stream and the record toggle's file, one recording
//! per session, the loggers attached to it.

use super::*;
use crate::driver::{Observer, Outcome, Stepper};
use crate::logging::{self, LogOptions, RerunLogger};
use rerun::log::LogMsg;
use rerun::sink::{FileSink, LogSink, SinkFlushError};
use rerun::{RecordingStream, RecordingStreamBuilder};
use std::path::PathBuf;
use std::time::{Duration, SystemTime};

/// A log sink feeding the live viewer and, optionally, a file.
pub(super) struct PanelSink {
    pub(super) live: Option<LiveSink>,
    pub(super) file: Option<FileSink>,
}

impl LogSink for PanelSink {
    fn send(&self, msg: LogMsg) {
        if let Some(live) = &self.live {
            live(std::slice::from_ref(&msg));
        }
        if let Some(f) = &self.file {
            f.send(msg);
        }
    }

    fn send_all(&self, messages: Vec<LogMsg>) {
        if let Some(live) = &self.live {
            live(&messages);
        }
        if let Some(f) = &self.file {
            f.send_all(messages);
        }
    }

    fn flush_blocking(&self, timeout: Duration) -> Result<(), SinkFlushError> {
        match &self.file {
            Some(f) => LogSink::flush_blocking(f, timeout),
            None => Ok(()),
        }
    }
}

impl Thread {
    /// The next file of the record toggle: `--save` first, then numbered siblings of it,
    /// or `recording_dir/<scenario>-panel-<time>.rrd`.
    pub(super) fn next_file(&mut self) -> Result<PathBuf, String> {
        self.files_written += 1;
        let k = self.files_written;
        let p = match &self.opts.save {
            Some(p) if k == 1 => p.clone(),
            Some(p) => {
                let stem = p.file_stem().and_then(|s| s.to_str()).unwrap_or("panel");
                p.with_file_name(format!("{stem}-{k}.rrd"))
            }
            None => {
                std::fs::create_dir_all(&self.opts.recording_dir).map_err(|e| {
                    format!("cannot create {}: {e}", self.opts.recording_dir.display())
                })?;
                logging::sinks::default_recording_path(
                    &self.opts.recording_dir,
                    &format!("{}-panel", self.base.name),
                    SystemTime::now(),
                )
            }
        };
        logging::check_save_path(&p)?;
        Ok(p)
    }

    /// Open the streams for the current recording id (`fresh`: a new recording, with its
    /// properties) and the current record setting: the file's (every frame) and the live
    /// viewer's (the frames it is ready for), each if there is one.
    pub(super) fn open_streams(
        &mut self,
        fresh: bool,
    ) -> (Option<RecordingStream>, Option<RecordingStream>) {
        self.recording = None;
        let file = if self.record {
            match self.next_file() {
                Ok(p) => match FileSink::new(&p) {
                    Ok(f) => {
                        self.recording = Some(p);
                        Some(f)
                    }
                    Err(e) => {
                        self.message = Some(format!("cannot record to {}: {e}", p.display()));
                        None
                    }
                },
                Err(e) => {
                    self.message = Some(e);
                    None
                }
            }
        } else {
            None
        };
        if file.is_none() {
            self.record = false;
        }
        let to_file = file.map(|f| PanelSink {
            live: None,
            file: Some(f),
        });
        let to_live = self.opts.live.clone().map(|l| PanelSink {
            live: Some(l),
            file: None,
        });
        (self.stream(fresh, to_file), self.stream(fresh, to_live))
    }

    /// A stream of the current recording into `sink`.
    fn stream(&mut self, fresh: bool, sink: Option<PanelSink>) -> Option<RecordingStream> {
        let sink = sink?;
        let name = format!("{} (panel, session {})", self.base.name, self.session);
        let rec = RecordingStreamBuilder::new("sphlab")
            .recording_id(self.recording_id.clone())
            .recording_name(name)
            .send_properties(fresh)
            .buffered();
        match rec {
            Ok(r) => {
                r.set_sink(Box::new(sink));
                Some(r)
            }
            Err(e) => {
                self.message = Some(format!("cannot open the recording stream: {e}"));
                None
            }
        }
    }

    pub(super) fn blueprint(&self) -> rerun::blueprint::Blueprint {
        if self.lanes.len() == 2 {
            logging::blueprint_compare(LANE_NAMES[0], LANE_NAMES[1])
        } else {
            logging::blueprint_single(LANE_NAMES[0])
        }
    }

    /// Give every lane a logger on a (new) stream and log the statics and a first frame.
    pub(super) fn attach_loggers(&mut self, fresh: bool) {
        // Drop the old loggers first: their stream's last handle finalises its file.
        for l in &mut self.lanes {
            l.logger = None;
            l.live = None;
        }
        let (file, live) = self.open_streams(fresh);
        for r in file.iter().chain(live.iter()) {
            if let Err(e) = logging::send_blueprint(r, &self.blueprint()) {
                self.message = Some(e);
            }
        }
        let opts = LogOptions {
            every: u64::MAX, // frames are logged by the worker, not by step count
            ..self.opts.log
        };
        for (k, l) in self.lanes.iter_mut().enumerate() {
            l.logger = file
                .clone()
                .map(|r| RerunLogger::new(r, LANE_NAMES[k], opts));
            l.live = live
                .clone()
                .map(|r| RerunLogger::new(r, LANE_NAMES[k], opts));
            for lg in l.logger.iter_mut().chain(l.live.iter_mut()) {
                lg.started(&mut l.solver);
            }
        }
    }

    pub(super) fn new_session(&mut self) {
        self.session += 1;
        // The panel runs until told otherwise and keeps no series.
        self.stepper = Stepper::new(&self.driver_lanes(), None, 0.0);
        let nanos = SystemTime::now()
            .duration_since(SystemTime::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        self.recording_id = format!(
            "sphlab-panel-{}-{nanos}-{}",
            std::process::id(),
            self.session
        );
        self.attach_loggers(true);
        for l in &mut self.lanes {
            l.frame_noise_if_unlogged();
        }
    }

    pub(super) fn finish_loggers(&mut self) {
        let outcome = Outcome {
            completed: true,
            ..Outcome::default()
        };
        for l in &mut self.lanes {
            for lg in l.logger.iter_mut().chain(l.live.iter_mut()) {
                lg.finished(&mut l.solver, &outcome);
            }
            l.logger = None;
            l.live = None;
        }
    }
}
