//! Checkpoints: the whole state of a run in one file, written atomically, so that a run cut
//! by `kill -9`, the OOM killer or a reboot continues from its last checkpoint and ends
//! bitwise where the uninterrupted run ends (at one thread; at any thread count the step is
//! deterministic too).
//!
//! The file holds the solver as it is between steps — particles, time, step, constants,
//! the kept neighbour lists and every cache the next step reads — with the sampled series,
//! the step loop's sampling clock, each observer's own state and the front end's data (the
//! scenario and flags it needs to rebuild the run), as DualSPHysics and GADGET restart files
//! do. It is written to a temporary file beside the target, synced and renamed over it: a
//! kill while writing leaves the previous checkpoint whole.
//!
//! Layout: `SPHLABCK`, the format version (u32, little endian), the body (bincode), then
//! the body's length and its FNV-1a hash (u64 each), which catch a file cut short or
//! damaged. A checkpoint is read back by the build that wrote it: the format version
//! changes with the solver's layout.

use super::{Series, Stepper};
use crate::solver::Solver;
use bincode::Options;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// Why a checkpoint could not be written or read.
#[derive(Clone, Debug)]
pub enum CheckpointError {
    /// The file (or its temporary twin, or its folder) could not be written.
    Write {
        /// The checkpoint's path.
        path: PathBuf,
        /// What the system said (shared, so that the error can be kept and cloned).
        source: Arc<std::io::Error>,
    },
    /// The state could not be encoded.
    Encode(String),
    /// The file could not be read.
    Read {
        /// The checkpoint's path.
        path: PathBuf,
        /// What the system said.
        source: Arc<std::io::Error>,
    },
    /// The bytes are not a checkpoint this build reads (`path`: the file, when known).
    Invalid {
        /// The file the bytes came from.
        path: Option<PathBuf>,
        /// What is wrong with them.
        why: Invalid,
    },
}

/// What is wrong with the bytes of a would-be checkpoint.
#[derive(Clone, Debug, PartialEq)]
pub enum Invalid {
    /// No `SPHLABCK` header.
    NoHeader,
    /// Another format version than this build's.
    Format(u32),
    /// The length or the checksum does not match: cut short or damaged.
    Damaged,
    /// The body does not decode (another build's layout).
    Decode(String),
}

impl std::fmt::Display for Invalid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Invalid::NoHeader => write!(f, "is not a sphlab checkpoint (no SPHLABCK header)"),
            Invalid::Format(found) => write!(
                f,
                "is a checkpoint of format {found}; this build reads format {FORMAT}: resume it with the sphlab that wrote it"
            ),
            Invalid::Damaged => write!(
                f,
                "is damaged or cut short (its length or checksum does not match)"
            ),
            Invalid::Decode(e) => {
                write!(
                    f,
                    "cannot be decoded ({e}); it was written by another build"
                )
            }
        }
    }
}

impl std::fmt::Display for CheckpointError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CheckpointError::Write { path, source } => write!(
                f,
                "cannot write the checkpoint `{}`: {source}",
                path.display()
            ),
            CheckpointError::Encode(e) => write!(f, "cannot encode the checkpoint: {e}"),
            CheckpointError::Read { path, source } => {
                write!(
                    f,
                    "cannot read the checkpoint `{}`: {source}",
                    path.display()
                )
            }
            CheckpointError::Invalid { path: Some(p), why } => write!(f, "`{}` {why}", p.display()),
            CheckpointError::Invalid { path: None, why } => write!(f, "{why}"),
        }
    }
}

impl std::error::Error for CheckpointError {}

const MAGIC: &[u8; 8] = b"SPHLABCK";
/// Bumped whenever a saved type changes shape or meaning (format 4: rcut's pair cache may be
/// empty while marked valid, which a build of format 3 would read; format 5: the solver keeps
/// its leaks).
const FORMAT: u32 = 5;

/// Everything a run needs to continue.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Checkpoint {
    /// The solver between two steps.
    pub solver: Solver,
    /// The series sampled so far.
    pub series: Series,
    /// The simulated time of the next sample (s).
    pub next_sample: f64,
    /// Seconds spent in the observers so far.
    pub observer_time: f64,
    /// Wall-clock seconds the run has taken so far, over all its parts.
    pub wall: f64,
    /// Each observer's own state ([`super::Observer::save`]), in the order given.
    pub observers: Vec<Vec<u8>>,
    /// The front end's data, stored as given (what it needs to rebuild the run).
    pub front: Vec<u8>,
}

fn options() -> impl Options {
    bincode::DefaultOptions::new()
        .with_fixint_encoding()
        .reject_trailing_bytes()
}

/// 64-bit FNV-1a.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

/// A checkpoint by reference, for writing without a copy of the state: bincode encodes a
/// struct field by field, so this encodes exactly as [`Checkpoint`] does.
#[derive(Serialize)]
struct CheckpointRef<'a> {
    solver: &'a Solver,
    series: &'a Series,
    next_sample: f64,
    observer_time: f64,
    wall: f64,
    observers: &'a [Vec<u8>],
    front: &'a [u8],
}

/// Write `body` atomically to `path`: a temporary file beside it, synced, renamed over it.
fn write_atomically(path: &Path, body: &[u8]) -> Result<u64, CheckpointError> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let write = || -> std::io::Result<()> {
        let mut f = std::io::BufWriter::new(std::fs::File::create(&tmp)?);
        f.write_all(MAGIC)?;
        f.write_all(&FORMAT.to_le_bytes())?;
        f.write_all(body)?;
        f.write_all(&(body.len() as u64).to_le_bytes())?;
        f.write_all(&fnv1a(body).to_le_bytes())?;
        let f = f.into_inner().map_err(|e| e.into_error())?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)?;
        // The rename itself is durable once the folder is synced.
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::File::open(dir)?.sync_all()?;
        }
        Ok(())
    };
    write().map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        CheckpointError::Write {
            path: path.to_path_buf(),
            source: Arc::new(e),
        }
    })?;
    Ok((MAGIC.len() + 4 + body.len() + 16) as u64)
}

impl Checkpoint {
    /// Write atomically to `path` (a temporary file beside it, synced, renamed over it).
    /// Returns the bytes written.
    pub fn write(&self, path: &Path) -> Result<u64, CheckpointError> {
        let r = CheckpointRef {
            solver: &self.solver,
            series: &self.series,
            next_sample: self.next_sample,
            observer_time: self.observer_time,
            wall: self.wall,
            observers: &self.observers,
            front: &self.front,
        };
        let body = options()
            .serialize(&r)
            .map_err(|e| CheckpointError::Encode(e.to_string()))?;
        write_atomically(path, &body)
    }

    /// Read a checkpoint written by [`Checkpoint::write`].
    pub fn read(path: &Path) -> Result<Checkpoint, CheckpointError> {
        let bytes = std::fs::read(path).map_err(|e| CheckpointError::Read {
            path: path.to_path_buf(),
            source: Arc::new(e),
        })?;
        Self::decode(&bytes).map_err(|e| match e {
            CheckpointError::Invalid { path: None, why } => CheckpointError::Invalid {
                path: Some(path.to_path_buf()),
                why,
            },
            other => other,
        })
    }

    /// Decode the bytes of a checkpoint file.
    pub fn decode(bytes: &[u8]) -> Result<Checkpoint, CheckpointError> {
        let invalid = |why| CheckpointError::Invalid { path: None, why };
        let head = MAGIC.len() + 4;
        if bytes.len() < head + 16 || &bytes[..MAGIC.len()] != MAGIC {
            return Err(invalid(Invalid::NoHeader));
        }
        let format = u32::from_le_bytes(bytes[MAGIC.len()..head].try_into().expect("4 bytes"));
        if format != FORMAT {
            return Err(invalid(Invalid::Format(format)));
        }
        let tail = bytes.len() - 16;
        let len = u64::from_le_bytes(bytes[tail..tail + 8].try_into().expect("8 bytes"));
        let hash = u64::from_le_bytes(bytes[tail + 8..].try_into().expect("8 bytes"));
        let body = &bytes[head..tail];
        if len != body.len() as u64 || hash != fnv1a(body) {
            return Err(invalid(Invalid::Damaged));
        }
        options()
            .deserialize(body)
            .map_err(|e| invalid(Invalid::Decode(e.to_string())))
    }
}

/// Where and how often a run writes checkpoints.
#[derive(Clone, Debug)]
pub struct Checkpoints {
    /// The checkpoint file (rewritten each time).
    pub path: PathBuf,
    /// Wall-clock seconds between checkpoints.
    pub every: f64,
    /// Also write one when the run ends (complete or stopped), not only on the interval.
    pub at_end: bool,
    /// The front end's data, stored in every checkpoint.
    pub front: Vec<u8>,
    /// Checkpoints written so far.
    pub written: u64,
    /// The first write that failed (the run goes on; the caller reports it).
    pub error: Option<CheckpointError>,
    /// Wall seconds of the run's earlier parts (a resumed run's checkpoint's `wall`).
    pub wall_before: f64,
    last: Instant,
    started: Instant,
}

impl Checkpoints {
    /// A checkpoint to `path` every `every` wall seconds, with the front end's `front` data.
    pub fn new(path: PathBuf, every: f64, front: Vec<u8>) -> Checkpoints {
        Checkpoints {
            path,
            every,
            at_end: true,
            front,
            written: 0,
            error: None,
            wall_before: 0.0,
            last: Instant::now(),
            started: Instant::now(),
        }
    }

    fn due(&self) -> bool {
        self.last.elapsed().as_secs_f64() >= self.every
    }

    /// Write one now from a lane's state.
    pub(super) fn write(&mut self, lane: &mut super::Lane<'_>, stepper: &Stepper, k: usize) {
        let at = Resume {
            next_sample: stepper.next_sample[k],
            observer_time: stepper.outcomes[k].observer_time,
            wall: 0.0,
        };
        let empty = Series::default();
        let series = lane.series.as_deref().unwrap_or(&empty);
        self.write_now(lane.solver, series, at, &mut lane.observers);
    }

    /// Write one now, of a run between two steps whose loop stands at `at`.
    pub fn write_now(
        &mut self,
        solver: &Solver,
        series: &Series,
        at: Resume,
        observers: &mut [&mut dyn super::Observer],
    ) {
        let observers: Vec<Vec<u8>> = observers.iter_mut().map(|o| o.save()).collect();
        let r = CheckpointRef {
            solver,
            series,
            next_sample: at.next_sample,
            observer_time: at.observer_time,
            wall: self.wall_before + self.started.elapsed().as_secs_f64(),
            observers: &observers,
            front: &self.front,
        };
        let written = options()
            .serialize(&r)
            .map_err(|e| CheckpointError::Encode(e.to_string()))
            .and_then(|body| write_atomically(&self.path, &body));
        match written {
            Ok(_) => self.written += 1,
            Err(e) => {
                if self.error.is_none() {
                    self.error = Some(e);
                }
            }
        }
        self.last = Instant::now();
    }
}

/// Where a resumed run takes up its step loop.
#[derive(Clone, Copy, Debug)]
pub struct Resume {
    /// The simulated time of the next sample (s).
    pub next_sample: f64,
    /// Seconds spent in the observers before the checkpoint.
    pub observer_time: f64,
    /// Wall seconds of the run before the checkpoint.
    pub wall: f64,
}

impl Checkpoint {
    /// Where the step loop takes up.
    pub fn resume(&self) -> Resume {
        Resume {
            next_sample: self.next_sample,
            observer_time: self.observer_time,
            wall: self.wall,
        }
    }
}

/// Run one solver to the end like [`super::run`], writing checkpoints; from a checkpoint
/// when `resume` is given (the solver, series and observers then hold its state: the
/// observers' `restore` has been called instead of `started`).
pub fn run(
    solver: &mut Solver,
    ctl: &super::Control,
    series: &mut Series,
    observers: &mut [&mut dyn super::Observer],
    checkpoints: Option<&mut Checkpoints>,
    resume: Option<Resume>,
) -> super::Outcome {
    let mut lanes = [super::Lane {
        solver,
        series: Some(series),
        observers: observers
            .iter_mut()
            .map(|o| &mut **o as &mut dyn super::Observer)
            .collect(),
    }];
    let mut st = match resume {
        Some(r) => {
            let mut st = Stepper::new(&lanes, Some(ctl.end), ctl.sample_interval);
            st.next_sample[0] = r.next_sample;
            st.outcomes[0].observer_time = r.observer_time;
            st
        }
        None => Stepper::start(&mut lanes, Some(ctl.end), ctl.sample_interval),
    };
    let mut checkpoints = checkpoints;
    let mut interrupted = false;
    loop {
        if ctl.stop.load(std::sync::atomic::Ordering::Relaxed) {
            interrupted = true;
            break;
        }
        match st.step(&mut lanes) {
            None => break,
            Some(s) if s.blew_up => break,
            Some(_) => {}
        }
        if let Some(c) = checkpoints.as_deref_mut()
            && c.due()
        {
            c.write(&mut lanes[0], &st, 0);
        }
    }
    // A blown-up state is not worth continuing from: the last good checkpoint stays.
    if let Some(c) = checkpoints
        && c.at_end
        && st.outcomes[0].blew_up.is_none()
    {
        c.write(&mut lanes[0], &st, 0);
    }
    st.finish(&mut lanes, interrupted).remove(0)
}
