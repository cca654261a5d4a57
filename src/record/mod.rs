//! Recording: MCAP files of everything the console sees, the reader used by `info`, replay and
//! tests, and the recovery of recordings whose writer was killed.
//!
//! # File layout
//!
//! One MCAP file per recording (`logs/flutterlab-YYYYmmdd-HHMMSS.mcap`, see
//! [`default_log_path`]). Every message is JSON (message encoding `json`) and every topic has
//! a JSON Schema (schema encoding `jsonschema`, draft-07), so Foxglove and the standard MCAP
//! tools read the files as they are:
//!
//! | topic | one message per | body |
//! | --- | --- | --- |
//! | `/samples` | block of up to 50 consecutive samples | columns: `{"t_s": [...], "counts": {"plunge": [...], ...}, "values": {"plunge": [...], ...}}`, one column per channel ([`Channel::ALL`]) |
//! | `/events` | console event | `{"t_s", "kind", ...}`: an [`Event`] |
//! | `/profile` | recording (once, first) | name, source, the profile's TOML text and JSON form, calibration, time zero |
//! | `/analysis` | analysis report (about once a second) | `{"t_s", "report": {...}}` |
//! | `/control` | arm, disarm (cause, reason), block of flap commands | `{"t_s", "kind", ...}`: a [`control::ControlRecord`] |
//!
//! Sample `k` of a `/samples` block is `t_s[k]`, `counts.<channel>[k]`, `values.<channel>[k]`;
//! the message's `log_time` is that of the block's first sample. Blocks are cut short before
//! an event or report (messages stay in time order) and when a chunk closes. Counts and times
//! are exact; values (`offset + scale * counts`, calibration in `/profile`) are written to the
//! first decimal place finer than a hundredth of a count, without float noise such as
//! `0.006730000000000001`, and the reader turns them back into the exact calibrated value, so
//! samples read back bit-exact. Columns and short decimals make an hour at 1 kHz about 130 MB
//! (one message a sample with full-precision values: about 210 MB). Recordings of earlier
//! builds (schema `flutterlab.Sample`, one sample a message) are still read.
//!
//! # Time base
//!
//! Each message's `log_time` and `publish_time` are nanoseconds since the Unix epoch:
//! `time_zero_unix_ns + round(t_s * 1e9)`, where `t_s` is the sample time (seconds since the
//! start of acquisition, [`Sample::t_s`]) and `time_zero_unix_ns` is the wall-clock time of
//! sample time zero: the wall clock when the first message is written, minus that message's
//! sample time. `time_zero_unix_ns` is stored in the `/profile` message, and every message
//! also carries its exact sample time in its `t_s` field. Readers use `t_s`.
//!
//! # Durability
//!
//! Chunks are zstd-compressed and closed whenever the open chunk spans one second of sample
//! time (or one second of wall-clock time has passed since it opened), and on
//! [`Recorder::finish`]. Each chunk reaches the operating system whole when it closes, so a
//! killed process loses at most the last second; [`recover`] rebuilds a whole file from what
//! is left, and [`Recording::open_partial`] reads it as it is.
//!
//! [`Channel::ALL`]: crate::sim::Channel::ALL
//! [`Sample::t_s`]: crate::sim::Sample::t_s

pub mod control;
mod output;
mod reader;
mod recover;
mod samples;
mod scan;
mod schema;
mod writer;

pub use output::OutputFile;
pub use reader::{
    AnalysisRecord, ChannelInfo, Marker, ProfileRecord, Recording, RecordingInfo, Samples,
    TopicInfo,
};
pub use recover::{RecoverReport, recover, recover_to};
pub use scan::Truncation;
pub use schema::{
    ANALYSIS_TOPIC, EVENTS_TOPIC, GUST_SWEEP_TOPIC, IDENTIFY_TOPIC, PROFILE_TOPIC, SAMPLES_TOPIC,
    SWEEP_TOPIC,
};
pub use writer::{RecordOptions, Recorder, SampleEncoding};

use crate::model::ModelConfig;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Why an output file is not written.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Refusal {
    /// It exists, and replacing it was not asked for.
    #[error("the file exists (it is replaced only when asked to)")]
    Exists,
    /// Its directory does not exist (it is not created).
    #[error("the directory {} does not exist (create it first)", .0.display())]
    NoDirectory(PathBuf),
    /// The path is a directory.
    #[error("is a directory")]
    IsDirectory,
}

/// An error while recording, reading or recovering; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file could not be created, opened, read or written (e.g. the disk is full).
    #[error("{path}: {what}: {source}")]
    Io {
        path: PathBuf,
        what: &'static str,
        source: std::io::Error,
    },
    /// The MCAP writer failed (usually an I/O error underneath).
    #[error("{path}: writing the recording failed: {}", mcap_message(source))]
    Write {
        path: PathBuf,
        source: mcap::McapError,
    },
    /// A write after an earlier write error: the recording has stopped.
    #[error(
        "{path}: the recording stopped after an earlier write error; what was written up to \
         the last closed chunk stays readable (`flutterlab recover`)"
    )]
    Stopped { path: PathBuf },
    /// Something the caller asked to record cannot be recorded (e.g. a non-finite value).
    #[error("{path}: cannot record {what}")]
    Invalid { path: PathBuf, what: String },
    /// The file is not a readable flutterlab recording at the given place.
    #[error("{path}: {place}: {message}")]
    BadData {
        path: PathBuf,
        place: String,
        message: String,
    },
    /// An output file that is not written: it exists (and replacing it was not asked for),
    /// or its directory does not.
    #[error("{path}: {reason}")]
    Refused { path: PathBuf, reason: Refusal },
    /// The file is damaged at `at_byte` (a bad chunk CRC, an impossible length, bytes that
    /// are not a record); what is intact may still be recovered.
    #[error(
        "{path}: damaged at byte {at_byte} ({place}): {message}; `flutterlab recover {path}` \
         copies what is intact into a new file"
    )]
    Damaged {
        path: PathBuf,
        at_byte: u64,
        place: String,
        message: String,
    },
    /// `recover` found nothing to recover.
    #[error("{path}: nothing could be recovered ({reason}); no output was written")]
    NothingRecovered { path: PathBuf, reason: String },
    /// The file ends early: no summary and footer, perhaps cut in the middle of a chunk.
    #[error(
        "{path}: the recording is incomplete ({truncation}); `flutterlab recover {path}` \
         makes it whole (`info`, replay and the `--from` readers show it up to where it stops)"
    )]
    Incomplete {
        path: PathBuf,
        truncation: Truncation,
    },
}

/// An mcap error with the I/O error underneath it (e.g. "No space left on device").
fn mcap_message(e: &mcap::McapError) -> String {
    match e {
        mcap::McapError::Io(io) => io.to_string(),
        other => other.to_string(),
    }
}

impl RecordError {
    /// The file the error is about.
    pub fn path(&self) -> &Path {
        match self {
            RecordError::Io { path, .. }
            | RecordError::Write { path, .. }
            | RecordError::Stopped { path }
            | RecordError::Invalid { path, .. }
            | RecordError::BadData { path, .. }
            | RecordError::Refused { path, .. }
            | RecordError::Damaged { path, .. }
            | RecordError::NothingRecovered { path, .. }
            | RecordError::Incomplete { path, .. } => path,
        }
    }
}

pub use crate::model::Axis;

/// A console event, recorded on `/events` with its sample time.
///
/// JSON form: `{"t_s": 12.5, "kind": "marker", "note": "LCO onset"}` (the `kind` is the
/// variant's name in snake case; the fields follow).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Event {
    /// Tunnel speed set point changed, m/s.
    SpeedSet { u_m_s: f64 },
    /// The wing was displaced and released: `size` in m (plunge) or rad (pitch).
    Kick { axis: Axis, size: f64 },
    /// An axis lock engaged or released.
    Lock { axis: Axis, locked: bool },
    /// The operator's hand took an axis to `target` (m or rad) to hold it there.
    Hold { axis: Axis, target: f64 },
    /// The operator's hand let go of the wing.
    Release,
    /// An operator's marker with its note.
    Marker { note: String },
    /// An alarm raised by the console (limits, link, recorder).
    Alarm { message: String },
    /// The simulated model changed.
    ModelChanged { model: ModelConfig },
    /// Samples were lost (rig link gap, overrun).
    Gap { lost_samples: u64, reason: String },
    /// A free-text note about the recording.
    Note { text: String },
    /// The rig link was lost.
    LinkLost { reason: String },
    /// The rig link came back.
    Reconnected,
    /// Gust vane angle set, rad.
    Gust { gust_rad: f64 },
    /// Any other operator command, as the console shows it.
    Command { text: String },
}

/// An [`Event`] with its sample time, as stored on `/events`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TimedEvent {
    /// Sample time of the event, s.
    pub t_s: f64,
    #[serde(flatten)]
    pub event: Event,
}

/// What a mark on the time axis stands for: the events the console draws on the traces and
/// jumps between on a replay, and `flutterlab info` lists.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MarkKind {
    Kick,
    /// A tunnel speed set point.
    Speed,
    Lock,
    Hold,
    Release,
    Gust,
    Alarm,
    Marker,
}

impl MarkKind {
    /// The operator's controls (what `info` lists beside the markers).
    pub fn is_control(self) -> bool {
        !matches!(self, MarkKind::Alarm | MarkKind::Marker)
    }
}

/// An event as a mark on the time axis: its sample time, kind and a short text.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Mark {
    /// Sample time, s.
    pub t_s: f64,
    pub kind: MarkKind,
    /// E.g. `plunge kick 5.0 mm`, `speed 13.0 m/s`, `marker: LCO onset`.
    pub label: String,
}

impl Event {
    /// The event as a mark on the time axis at `t_s` (None for model changes, gaps, notes,
    /// link changes and other commands).
    pub fn mark(&self, t_s: f64) -> Option<Mark> {
        let (kind, label) = match self {
            Event::SpeedSet { u_m_s } => (MarkKind::Speed, format!("speed {u_m_s:.1} m/s")),
            Event::Kick { axis, size } => (MarkKind::Kick, kick_label(*axis, *size)),
            Event::Lock { axis, locked } => (
                MarkKind::Lock,
                format!(
                    "{} {}",
                    axis.name(),
                    if *locked { "locked" } else { "released" }
                ),
            ),
            Event::Hold { axis, target } => (
                MarkKind::Hold,
                format!(
                    "hand holds {} at {}",
                    axis.name(),
                    size_text(*axis, *target)
                ),
            ),
            Event::Release => (MarkKind::Release, "hand lets go".to_string()),
            Event::Gust { gust_rad } => (
                MarkKind::Gust,
                format!("gust vane {:.2} deg", gust_rad.to_degrees()),
            ),
            Event::Alarm { message } => (MarkKind::Alarm, format!("alarm: {message}")),
            Event::Marker { note } => (MarkKind::Marker, format!("marker: {note}")),
            _ => return None,
        };
        Some(Mark { t_s, kind, label })
    }
}

/// A plunge size in mm, a pitch size in degrees.
fn size_text(axis: Axis, size: f64) -> String {
    match axis {
        Axis::Plunge => format!("{:.1} mm", size * 1e3),
        Axis::Pitch => format!("{:.2} deg", size.to_degrees()),
    }
}

fn kick_label(axis: Axis, size: f64) -> String {
    if size == 0.0 {
        // A kick of 0 brings the axis to rest at zero (a sweep's bring-to-rest).
        return format!("{} brought to rest at zero", axis.name());
    }
    format!("{} kick {}", axis.name(), size_text(axis, size))
}

impl TimedEvent {
    /// The event as a mark on the time axis ([`Event::mark`]).
    pub fn mark(&self) -> Option<Mark> {
        self.event.mark(self.t_s)
    }
}

/// `dir/flutterlab-YYYYmmdd-HHMMSS.mcap` for the current UTC time (the caller passes e.g.
/// `logs`; the directory is not created here).
pub fn default_log_path(dir: &Path) -> PathBuf {
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    dir.join(log_file_name(now))
}

/// `flutterlab-YYYYmmdd-HHMMSS.mcap` for a time in seconds since the Unix epoch (UTC).
pub fn log_file_name(unix_s: u64) -> String {
    let days = (unix_s / 86_400) as i64;
    let secs = unix_s % 86_400;
    let (y, m, d) = civil_from_days(days);
    format!(
        "flutterlab-{y:04}{m:02}{d:02}-{:02}{:02}{:02}.mcap",
        secs / 3600,
        (secs / 60) % 60,
        secs % 60
    )
}

/// Gregorian date of a day count since 1970-01-01 (H. Hinnant's algorithm).
pub fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (if m <= 2 { y + 1 } else { y }, m, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_file_names_follow_the_utc_calendar() {
        assert_eq!(log_file_name(0), "flutterlab-19700101-000000.mcap");
        // 2026-12-13 01:30:00 UTC
        assert_eq!(
            log_file_name(1_797_125_400),
            "flutterlab-20261213-013000.mcap"
        );
        // 2024-02-29 23:59:59 UTC (leap day)
        assert_eq!(
            log_file_name(1_709_251_199),
            "flutterlab-20240229-235959.mcap"
        );
        let p = default_log_path(Path::new("logs"));
        assert!(p.starts_with("logs"));
        let name = p.file_name().unwrap().to_str().unwrap();
        assert!(name.starts_with("flutterlab-20") && name.ends_with(".mcap"));
        assert_eq!(name.len(), "flutterlab-20261213-013000.mcap".len());
    }
}
