//! Where a recording goes: a spawned viewer, a running viewer, a file, or several at once.

use rerun::sink::{FileSink, GrpcSink};
use rerun::{RecordingStream, RecordingStreamBuilder};
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// The viewer version whose install command is printed when no `rerun` binary is found.
pub const VIEWER_INSTALL: &str = "pip install rerun-sdk==0.36.3";

/// Where the recording stream sends its data (the `--spawn`, `--connect`, `--save` and
/// `--headless` flags).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SinkOptions {
    /// Start a viewer (or reuse the one on the default port) and stream to it.
    pub spawn: bool,
    /// Stream to a running viewer: `None` = no, `Some("")` = the default URL
    /// (`rerun+http://127.0.0.1:9876/proxy`), else that URL.
    pub connect: Option<String>,
    /// Also write the recording to this `.rrd` file.
    pub save: Option<PathBuf>,
    /// Folder of the automatic recording when no other sink is chosen.
    pub recording_dir: PathBuf,
    /// No stream at all.
    pub headless: bool,
    /// The recording id (default: a new one); a resumed run keeps its recording's.
    pub recording_id: Option<String>,
}

impl Default for SinkOptions {
    fn default() -> Self {
        SinkOptions {
            spawn: false,
            connect: None,
            save: None,
            recording_dir: PathBuf::from("recordings"),
            headless: false,
            recording_id: None,
        }
    }
}

/// Check, before a run starts, that a recording can be written at `path`: the name ends in
/// `.rrd`, the path is not a folder, its folder exists and is writable, and an existing file
/// is not read-only.
pub fn check_save_path(path: &Path) -> Result<(), String> {
    let shown = path.display();
    if path.extension().and_then(|e| e.to_str()) != Some("rrd") {
        return Err(format!(
            "--save {shown}: a recording file name must end in .rrd, e.g. --save runs/dam.rrd"
        ));
    }
    if path.is_dir() {
        return Err(format!(
            "--save {shown}: this is a folder; give a file name ending in .rrd"
        ));
    }
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !parent.is_dir() {
        return Err(format!(
            "--save {shown}: the folder {} does not exist; create it first (mkdir -p {})",
            parent.display(),
            parent.display()
        ));
    }
    if let Ok(meta) = std::fs::metadata(path)
        && meta.permissions().readonly()
    {
        return Err(format!("--save {shown}: the file exists and is read-only"));
    }
    // Writability of the folder: create and remove a probe file.
    let probe = parent.join(format!(".sphlab-write-test-{}", std::process::id()));
    match std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
    {
        Ok(f) => {
            drop(f);
            std::fs::remove_file(&probe).ok();
            Ok(())
        }
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
            std::fs::remove_file(&probe).ok();
            Ok(())
        }
        Err(e) => Err(format!(
            "--save {shown}: cannot write in the folder {} ({e})",
            parent.display()
        )),
    }
}

/// UTC calendar date and time `(year, month, day, hour, minute, second)` of `t`.
pub fn utc_datetime(t: SystemTime) -> (i64, u32, u32, u32, u32, u32) {
    let secs = match t.duration_since(UNIX_EPOCH) {
        Ok(d) => d.as_secs() as i64,
        Err(e) => -(e.duration().as_secs() as i64),
    };
    let days = secs.div_euclid(86_400);
    let sod = secs.rem_euclid(86_400);
    let (y, m, d) = civil_from_days(days);
    (
        y,
        m,
        d,
        (sod / 3600) as u32,
        (sod % 3600 / 60) as u32,
        (sod % 60) as u32,
    )
}

/// Days since 1970-01-01 to the proleptic Gregorian date (H. Hinnant's `civil_from_days`).
pub fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097); // [0, 146096]
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365; // [0, 399]
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100); // [0, 365]
    let mp = (5 * doy + 2) / 153; // [0, 11]
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32; // [1, 31]
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32; // [1, 12]
    (if m <= 2 { y + 1 } else { y }, m, d)
}

/// `YYYYmmdd-HHMMSS` (UTC) of `t`.
pub fn timestamp(t: SystemTime) -> String {
    let (y, mo, d, h, mi, s) = utc_datetime(t);
    format!("{y:04}{mo:02}{d:02}-{h:02}{mi:02}{s:02}")
}

/// `dir/<name>-<YYYYmmdd-HHMMSS>.rrd` (UTC time `t`).
pub fn default_recording_path(dir: &Path, name: &str, t: SystemTime) -> PathBuf {
    dir.join(format!("{name}-{}.rrd", timestamp(t)))
}

fn file_sink(path: &Path) -> Result<FileSink, String> {
    FileSink::new(path).map_err(|e| format!("cannot write the recording {}: {e}", path.display()))
}

fn grpc_sink(url: &str) -> Result<GrpcSink, String> {
    let url = if url.is_empty() {
        rerun::DEFAULT_CONNECT_URL
    } else {
        url
    };
    let uri: rerun::external::re_uri::ProxyUri = url.parse().map_err(|e| {
        format!("--connect {url}: not a viewer URL ({e}); expected e.g. rerun+http://127.0.0.1:9876/proxy")
    })?;
    Ok(GrpcSink::new(uri))
}

/// Open the recording stream that the flags ask for. `default_name` (e.g.
/// `dam_break-knn`) names the recording and, when no sink is chosen, the automatic file
/// `recording_dir/<default_name>-<YYYYmmdd-HHMMSS>.rrd` (UTC; the folder is created).
///
/// Returns the stream and the path of the file being written, if any, so that the caller
/// can print it with the command to open it (`rerun <path>`).
///
/// * `headless`: a disabled stream (logging calls are no-ops) and no file.
/// * `spawn`: starts a viewer or reuses the one on the default port; without a `rerun`
///   executable one line with [`VIEWER_INSTALL`] is printed on stderr and the run is
///   recorded to a file instead (the `save` path, or the automatic one).
/// * `connect`: streams over gRPC to a running viewer (the connection is made in the
///   background; data is buffered until the viewer answers).
/// * `save` with `spawn` or `connect`: both at once.
///
/// The `.rrd` footer is written when the last handle of the stream is dropped: drop the
/// stream (and every logger holding a clone) before the process exits.
pub fn open_stream(
    app_id: &str,
    opts: &SinkOptions,
    default_name: &str,
) -> Result<(RecordingStream, Option<PathBuf>), String> {
    let app = rerun::ApplicationId::try_new(app_id.to_string())
        .map_err(|e| format!("invalid application id {app_id:?}: {e}"))?;
    let builder = || {
        let b = RecordingStreamBuilder::new(app.clone()).recording_name(default_name.to_string());
        match &opts.recording_id {
            Some(id) => b.recording_id(id.clone()),
            None => b,
        }
    };
    if opts.headless {
        let rec = builder()
            .enabled(false)
            .buffered()
            .map_err(|e| e.to_string())?;
        return Ok((rec, None));
    }
    if opts.spawn && opts.connect.is_some() {
        return Err("--spawn and --connect exclude each other: --spawn starts (or reuses) a local viewer, --connect streams to a running one".into());
    }
    if let Some(p) = &opts.save {
        check_save_path(p)?;
    }
    let auto_file = || -> Result<PathBuf, String> {
        std::fs::create_dir_all(&opts.recording_dir).map_err(|e| {
            format!(
                "cannot create the recordings folder {} ({e}); use --save FILE.rrd or --headless",
                opts.recording_dir.display()
            )
        })?;
        let p = default_recording_path(&opts.recording_dir, default_name, SystemTime::now());
        check_save_path(&p)?;
        Ok(p)
    };

    let mut live: Option<GrpcSink> = None;
    if opts.spawn {
        let spawn_opts = rerun::SpawnOptions::default();
        match rerun::spawn(&spawn_opts) {
            Ok(info) => {
                live = Some(grpc_sink(&format!(
                    "rerun+http://127.0.0.1:{}/proxy",
                    info.port
                ))?);
            }
            Err(
                rerun::SpawnError::ExecutableNotFoundInPath { .. }
                | rerun::SpawnError::ExecutableNotFound { .. },
            ) => {
                eprintln!(
                    "sphlab: no Rerun viewer (`rerun`) found on PATH; install it with `{VIEWER_INSTALL}`. Recording to a file instead."
                );
            }
            Err(e) => {
                let first = e.to_string();
                let first = first.lines().next().unwrap_or("").to_string();
                eprintln!(
                    "sphlab: could not start the Rerun viewer ({first}); recording to a file instead."
                );
            }
        }
    } else if let Some(url) = &opts.connect {
        live = Some(grpc_sink(url)?);
    }

    let file = match (&opts.save, &live) {
        (Some(p), _) => Some(p.clone()),
        (None, None) => Some(auto_file()?),
        (None, Some(_)) => None,
    };
    let rec = match (live, &file) {
        (Some(g), Some(p)) => builder()
            .set_sinks((g, file_sink(p)?))
            .map_err(|e| e.to_string())?,
        (Some(g), None) => builder().set_sinks((g,)).map_err(|e| e.to_string())?,
        (None, Some(p)) => builder()
            .save(p.clone())
            .map_err(|e| format!("cannot write the recording {}: {e}", p.display()))?,
        (None, None) => unreachable!("a file is chosen when there is no live sink"),
    };
    Ok((rec, file))
}

/// The recording id of a stream (what a checkpoint keeps so that a resumed run continues
/// the same recording).
pub fn recording_id(rec: &RecordingStream) -> Option<String> {
    rec.store_info().map(|i| i.recording_id().to_string())
}

/// Continue a recording from the first `bytes` of the file `from` (a recording cut at a
/// checkpoint): every message of that part goes into `rec` again, under `rec`'s recording,
/// and the frames written after the checkpoint are left out (the resumed run logs them
/// anew). Returns the messages replayed.
pub fn replay_prefix(from: &Path, bytes: u64, rec: &RecordingStream) -> Result<usize, String> {
    use rerun::external::re_log_encoding::DecoderApp;
    use rerun::log::LogMsg;
    use std::io::Read;
    let shown = from.display();
    let file = std::fs::File::open(from)
        .map_err(|e| format!("cannot read the recording `{shown}` to continue it: {e}"))?;
    let len = file.metadata().map(|m| m.len()).unwrap_or(0);
    if len < bytes {
        return Err(format!(
            "the recording `{shown}` holds {len} bytes, fewer than the {bytes} written at the checkpoint: it was changed since"
        ));
    }
    let reader = std::io::BufReader::new(file.take(bytes));
    let own = rec
        .store_info()
        .map(|i| i.store_id)
        .ok_or("the recording stream is disabled")?;
    let decoder = DecoderApp::decode_eager(reader)
        .map_err(|e| format!("the recording `{shown}` cannot be read: {e}"))?;
    let mut n = 0;
    for msg in decoder {
        let mut msg = msg.map_err(|e| {
            format!("the recording `{shown}` cannot be read after {n} messages: {e}")
        })?;
        if msg.store_id().is_recording() {
            // The stream announced its own recording already.
            if matches!(msg, LogMsg::SetStoreInfo(_)) {
                continue;
            }
            msg.set_store_id(own.clone());
        }
        rec.record_msg(msg);
        n += 1;
    }
    rec.flush_with_timeout(super::FLUSH_TIMEOUT)
        .map_err(|e| format!("cannot write the continued recording: {e}"))?;
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn civil_dates() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(-1), (1969, 12, 31));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
        assert_eq!(civil_from_days(19_782), (2024, 2, 29));
    }
}
