//! Reading recordings ([`Recording`]) and repairing cut ones ([`recover`]).

use super::schema::{self, ProfileBody, SampleBlockIn, SampleIn};
use super::{Event, RecordError, TimedEvent};
use crate::model::Profile;
use crate::sim::{Calibration, Channel, N_CHANNELS, Sample};
use mcap::records::{Record, op};
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
use std::collections::{BTreeMap, HashMap};
use std::fmt;
use std::io::{BufWriter, Write};
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The `/profile` message: profile name, source, TOML and JSON form, calibration, time zero.
pub type ProfileRecord = ProfileBody;

/// Where and why a file stops early.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Truncation {
    /// Offset of the first byte that is not part of a whole record.
    pub at_byte: u64,
    /// Size of the file.
    pub file_bytes: u64,
    /// Index of the record (top level, from 0 after the magic) that is cut or missing.
    pub record: u64,
    /// What is missing.
    pub reason: String,
}

impl fmt::Display for Truncation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} at byte {} of {} (record #{})",
            self.reason, self.at_byte, self.file_bytes, self.record
        )
    }
}

/// An operator's marker.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Marker {
    pub t_s: f64,
    pub note: String,
}

/// An `/analysis` message.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AnalysisRecord {
    pub t_s: f64,
    pub report: serde_json::Value,
}

/// A measurement channel as recorded.
pub use crate::sim::channels::ChannelInfo;

/// A topic and its message count.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TopicInfo {
    pub topic: String,
    pub schema: String,
    pub messages: u64,
}

/// What `flutterlab info` shows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordingInfo {
    pub path: String,
    pub file_bytes: u64,
    /// `true` when the file has its summary and footer (finished normally).
    pub complete: bool,
    pub truncation: Option<Truncation>,
    pub profile_name: Option<String>,
    pub source: Option<String>,
    pub time_zero_unix_ns: Option<u64>,
    pub channels: Vec<ChannelInfo>,
    pub topics: Vec<TopicInfo>,
    pub messages: u64,
    pub chunks: u64,
    pub samples: u64,
    pub first_t_s: Option<f64>,
    pub last_t_s: Option<f64>,
    /// Sample time from the first to the last sample, s.
    pub duration_s: f64,
    /// Measured: (samples - 1) / duration, Hz.
    pub sample_rate_hz: Option<f64>,
    /// The profile's sample rate, Hz.
    pub nominal_sample_rate_hz: Option<f64>,
    pub events: u64,
    pub markers: Vec<Marker>,
}

/// A top-level record of the data section.
#[derive(Debug, Clone)]
struct Raw {
    offset: usize,
    index: u64,
    op: u8,
    body: Range<usize>,
}

struct Scan {
    records: Vec<Raw>,
    truncation: Option<Truncation>,
    /// The data end record was reached (only the summary may be missing).
    data_whole: bool,
}

fn bad(path: &Path, place: impl Into<String>, message: impl Into<String>) -> RecordError {
    RecordError::BadData {
        path: path.to_path_buf(),
        place: place.into(),
        message: message.into(),
    }
}

fn op_name(op: u8) -> &'static str {
    match op {
        op::HEADER => "header",
        op::FOOTER => "footer",
        op::SCHEMA => "schema",
        op::CHANNEL => "channel",
        op::MESSAGE => "message",
        op::CHUNK => "chunk",
        op::MESSAGE_INDEX => "message index",
        op::CHUNK_INDEX => "chunk index",
        op::ATTACHMENT => "attachment",
        op::METADATA => "metadata",
        op::DATA_END => "data end",
        _ => "record",
    }
}

/// Walks the top-level records up to the data end record, stopping at the first cut one.
fn scan(path: &Path, buf: &[u8]) -> Result<Scan, RecordError> {
    let len = buf.len();
    if len < mcap::MAGIC.len() || &buf[..mcap::MAGIC.len()] != mcap::MAGIC {
        return Err(bad(
            path,
            "byte 0",
            "not an MCAP file (the MCAP magic bytes are missing)",
        ));
    }
    let mut pos = mcap::MAGIC.len();
    let mut index = 0u64;
    let mut records = Vec::new();
    let cut = |pos: usize, index: u64, reason: String| Truncation {
        at_byte: pos as u64,
        file_bytes: len as u64,
        record: index,
        reason,
    };
    loop {
        if pos == len {
            let t = cut(
                pos,
                index,
                "the file ends before its data end record".into(),
            );
            return Ok(Scan {
                records,
                truncation: Some(t),
                data_whole: false,
            });
        }
        if len - pos < 9 {
            let t = cut(pos, index, "a record header is cut short".into());
            return Ok(Scan {
                records,
                truncation: Some(t),
                data_whole: false,
            });
        }
        let op = buf[pos];
        let rlen = u64::from_le_bytes(buf[pos + 1..pos + 9].try_into().expect("8 bytes"));
        let avail = (len - pos - 9) as u64;
        if rlen > avail {
            let t = cut(
                pos,
                index,
                format!(
                    "the {} record is cut short ({} of its {} bytes are there)",
                    op_name(op),
                    avail,
                    rlen
                ),
            );
            return Ok(Scan {
                records,
                truncation: Some(t),
                data_whole: false,
            });
        }
        let body = pos + 9..pos + 9 + rlen as usize;
        if index == 0 && op != op::HEADER {
            return Err(bad(
                path,
                format!("byte {pos}, record #0"),
                format!(
                    "the first record must be the header, found opcode {op:#04x} ({})",
                    op_name(op)
                ),
            ));
        }
        let next = body.end;
        if op == op::DATA_END {
            // The summary and the footer follow; a file that ends with the magic is whole.
            let whole = len >= next + mcap::MAGIC.len()
                && &buf[len - mcap::MAGIC.len()..] == mcap::MAGIC
                && mcap::read::footer(buf).is_ok();
            let truncation = (!whole).then(|| {
                cut(
                    next,
                    index + 1,
                    "the summary or footer after the data is missing or cut".into(),
                )
            });
            return Ok(Scan {
                records,
                truncation,
                data_whole: true,
            });
        }
        records.push(Raw {
            offset: pos,
            index,
            op,
            body,
        });
        pos = next;
        index += 1;
    }
}

#[derive(Debug, Clone)]
struct ChannelDef {
    topic: String,
}

fn read_file(path: &Path) -> Result<Vec<u8>, RecordError> {
    std::fs::read(path).map_err(|source| RecordError::Io {
        path: path.to_path_buf(),
        what: "cannot read the recording",
        source,
    })
}

/// A recording opened for reading: samples (iterated lazily, in order), events, markers,
/// analysis reports, the profile, and a summary ([`Recording::info`]).
pub struct Recording {
    path: PathBuf,
    data: Vec<u8>,
    records: Vec<Raw>,
    truncation: Option<Truncation>,
    schemas: HashMap<u16, String>,
    channels: HashMap<u16, ChannelDef>,
    /// The `/samples` channels and how their messages hold samples.
    sample_channels: HashMap<u16, SampleFormat>,
    topic_counts: BTreeMap<String, (String, u64)>,
    messages: u64,
    chunks: u64,
    samples: u64,
    first_sample: Option<Sample>,
    last_sample: Option<Sample>,
    events: Vec<TimedEvent>,
    analysis: Vec<AnalysisRecord>,
    profile: Option<ProfileRecord>,
}

/// The last `/samples` message seen while opening (decoded once at the end).
#[derive(Default)]
struct LastSamples {
    format: Option<SampleFormat>,
    data: Vec<u8>,
    place: String,
}

/// How a `/samples` channel's messages hold samples (from its schema name).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum SampleFormat {
    /// [`schema::SAMPLE_BLOCK_SCHEMA`]: columns of consecutive samples.
    Block,
    /// [`schema::SAMPLE_SCHEMA`]: one sample a message (earlier builds).
    Single,
}

impl SampleFormat {
    fn from_schema(name: &str) -> Option<SampleFormat> {
        match name {
            schema::SAMPLE_BLOCK_SCHEMA => Some(SampleFormat::Block),
            schema::SAMPLE_SCHEMA => Some(SampleFormat::Single),
            _ => None,
        }
    }
}

/// Where a message is, for error messages.
fn message_place(raw: &Raw, chunk: bool, message: u64, topic: Option<&str>) -> String {
    let what = if chunk { "chunk" } else { "record" };
    match topic {
        Some(t) => format!(
            "{what} at byte {} (record #{}), message #{message} on {t}",
            raw.offset, raw.index
        ),
        None => format!(
            "{what} at byte {} (record #{}), message #{message}",
            raw.offset, raw.index
        ),
    }
}

impl Recording {
    /// Opens a finished recording (or a recovered one). A file cut short gives
    /// [`RecordError::Incomplete`]: use [`Recording::open_partial`] or [`recover`].
    pub fn open(path: &Path) -> Result<Recording, RecordError> {
        let rec = Self::open_partial(path)?;
        match &rec.truncation {
            Some(t) => Err(RecordError::Incomplete {
                path: path.to_path_buf(),
                truncation: t.clone(),
            }),
            None => Ok(rec),
        }
    }

    /// Opens a recording, reading a file that was cut short (writer killed, disk full) up to
    /// its last whole record; [`Recording::truncation`] tells where it stops.
    pub fn open_partial(path: &Path) -> Result<Recording, RecordError> {
        let data = read_file(path)?;
        Self::from_bytes(path, data)
    }

    /// Reads a recording held in memory; `path` names it in errors.
    pub fn from_bytes(path: &Path, data: Vec<u8>) -> Result<Recording, RecordError> {
        let scan = scan(path, &data)?;
        let mut rec = Recording {
            path: path.to_path_buf(),
            data: Vec::new(),
            records: Vec::new(),
            truncation: scan.truncation,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            sample_channels: HashMap::new(),
            topic_counts: BTreeMap::new(),
            messages: 0,
            chunks: 0,
            samples: 0,
            first_sample: None,
            last_sample: None,
            events: Vec::new(),
            analysis: Vec::new(),
            profile: None,
        };
        let mut last = LastSamples::default();
        for raw in &scan.records {
            let body = &data[raw.body.clone()];
            let record = mcap::parse_record(raw.op, body).map_err(|e| {
                bad(
                    path,
                    format!("byte {} (record #{})", raw.offset, raw.index),
                    format!("bad {} record: {e}", op_name(raw.op)),
                )
            })?;
            match record {
                Record::Chunk {
                    header,
                    data: cdata,
                } => {
                    rec.chunks += 1;
                    let reader = mcap::read::ChunkReader::new(header, &cdata).map_err(|e| {
                        bad(
                            path,
                            format!("chunk at byte {} (record #{})", raw.offset, raw.index),
                            e.to_string(),
                        )
                    })?;
                    for inner in reader {
                        let inner = inner.map_err(|e| {
                            bad(
                                path,
                                message_place(raw, true, rec.messages, None),
                                format!("cannot read the chunk: {e}"),
                            )
                        })?;
                        rec.take(raw, true, inner, &mut last)?;
                    }
                }
                other => rec.take(raw, false, other, &mut last)?,
            }
        }
        if let Some(format) = last.format {
            let mut samples = Vec::new();
            let cal = rec.calibration();
            decode_samples(
                path,
                &last.place,
                &last.data,
                format,
                cal.as_ref(),
                &mut samples,
            )?;
            rec.last_sample = samples.last().copied();
        }
        rec.records = scan.records;
        rec.data = data;
        Ok(rec)
    }

    /// Takes one record of the data section (top level or from a chunk) during `open`.
    fn take(
        &mut self,
        raw: &Raw,
        in_chunk: bool,
        record: Record<'_>,
        last: &mut LastSamples,
    ) -> Result<(), RecordError> {
        match record {
            Record::Schema { header, .. } => {
                self.schemas.insert(header.id, header.name);
            }
            Record::Channel(c) => {
                let schema = self.schemas.get(&c.schema_id).cloned().unwrap_or_default();
                if c.topic == schema::SAMPLES_TOPIC {
                    let Some(format) = SampleFormat::from_schema(&schema) else {
                        return Err(bad(
                            &self.path,
                            format!("byte {} (record #{})", raw.offset, raw.index),
                            format!(
                                "the {} channel has schema `{schema}`; flutterlab reads {} \
                                 (and {} from earlier builds)",
                                schema::SAMPLES_TOPIC,
                                schema::SAMPLE_BLOCK_SCHEMA,
                                schema::SAMPLE_SCHEMA
                            ),
                        ));
                    };
                    self.sample_channels.insert(c.id, format);
                }
                self.topic_counts
                    .entry(c.topic.clone())
                    .or_insert_with(|| (schema, 0));
                self.channels.insert(c.id, ChannelDef { topic: c.topic });
            }
            Record::Message { header, data } => {
                let index = self.messages;
                self.messages += 1;
                let Some(ch) = self.channels.get(&header.channel_id) else {
                    return Err(bad(
                        &self.path,
                        message_place(raw, in_chunk, index, None),
                        format!(
                            "the message is on channel {}, which was never defined",
                            header.channel_id
                        ),
                    ));
                };
                let place = message_place(raw, in_chunk, index, Some(&ch.topic));
                let topic = ch.topic.clone();
                if let Some(c) = self.topic_counts.get_mut(&topic) {
                    c.1 += 1;
                }
                match topic.as_str() {
                    schema::SAMPLES_TOPIC => {
                        // Opening reads every message's times only (to count the samples);
                        // the first and the last message are decoded whole, the others as
                        // they are iterated, so a bad one is reported where it is.
                        let format = self.sample_channels[&header.channel_id];
                        let cal = self.calibration();
                        let whole = |out: &mut Vec<Sample>| {
                            decode_samples(&self.path, &place, &data, format, cal.as_ref(), out)
                        };
                        let mut decoded = Vec::new();
                        let n = if self.first_sample.is_none() {
                            whole(&mut decoded)?;
                            self.first_sample = decoded.first().copied();
                            self.last_sample = decoded.last().copied();
                            last.format = None;
                            decoded.len() as u64
                        } else {
                            let n = match sample_times(format, &data) {
                                Some((n, _)) => n,
                                // Not even the times read: the whole decode says why.
                                None => {
                                    whole(&mut decoded)?;
                                    decoded.len() as u64
                                }
                            };
                            last.format = Some(format);
                            last.data.clear();
                            last.data.extend_from_slice(&data);
                            last.place = place;
                            n
                        };
                        self.samples += n;
                    }
                    schema::EVENTS_TOPIC => {
                        let e: TimedEvent = decode(&self.path, &place, &data, "event")?;
                        self.events.push(e);
                    }
                    schema::ANALYSIS_TOPIC => {
                        let a: AnalysisRecord =
                            decode(&self.path, &place, &data, "analysis report")?;
                        self.analysis.push(a);
                    }
                    schema::PROFILE_TOPIC => {
                        let p: ProfileBody = decode(&self.path, &place, &data, "profile")?;
                        if self.profile.is_none() {
                            self.profile = Some(p);
                        }
                    }
                    _ => {}
                }
            }
            Record::Header(_) | Record::MessageIndex(_) | Record::Metadata(_) => {}
            Record::Attachment { .. } | Record::Unknown { .. } => {}
            other => {
                return Err(bad(
                    &self.path,
                    format!("byte {} (record #{})", raw.offset, raw.index),
                    format!(
                        "unexpected {} record in the data section",
                        op_name(other.opcode())
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Where the file stops early, if it does (`None` for a finished file).
    pub fn truncation(&self) -> Option<&Truncation> {
        self.truncation.as_ref()
    }

    /// Every sample, in order. Each item is a sample or an error naming the file, the chunk
    /// and the message index.
    pub fn samples(&self) -> Samples<'_> {
        Samples {
            rec: self,
            pending: Vec::new(),
            next_record: 0,
            chunk: None,
            message: 0,
            done: false,
        }
    }

    /// Every sample, in order, or the first error.
    pub fn read_samples(&self) -> Result<Vec<Sample>, RecordError> {
        let mut v = Vec::with_capacity(self.samples as usize);
        for s in self.samples() {
            v.push(s?);
        }
        Ok(v)
    }

    /// Number of samples.
    pub fn sample_count(&self) -> u64 {
        self.samples
    }

    /// Every event, in order.
    pub fn events(&self) -> &[TimedEvent] {
        &self.events
    }

    /// The operator's markers with their notes.
    pub fn markers(&self) -> Vec<Marker> {
        self.events
            .iter()
            .filter_map(|e| match &e.event {
                Event::Marker { note } => Some(Marker {
                    t_s: e.t_s,
                    note: note.clone(),
                }),
                _ => None,
            })
            .collect()
    }

    /// Every analysis report, in order.
    pub fn analysis(&self) -> &[AnalysisRecord] {
        &self.analysis
    }

    /// The `/profile` message, if the file has one.
    pub fn profile_record(&self) -> Option<&ProfileRecord> {
        self.profile.as_ref()
    }

    /// The profile in use when the recording started (parsed from its TOML).
    pub fn profile(&self) -> Result<Profile, RecordError> {
        let p = self.profile.as_ref().ok_or_else(|| {
            bad(
                &self.path,
                schema::PROFILE_TOPIC,
                "the recording has no profile message",
            )
        })?;
        Profile::from_toml_str(&p.toml, &format!("{} (/profile)", self.path.display()))
            .map_err(|e| bad(&self.path, schema::PROFILE_TOPIC, e.to_string()))
    }

    /// The calibration the recording was made with.
    pub fn calibration(&self) -> Option<Calibration> {
        self.profile.as_ref().map(|p| p.calibration)
    }

    /// Channel names, in [`crate::sim::Channel::ALL`] order.
    pub fn channel_names(&self) -> Vec<String> {
        match &self.profile {
            Some(p) => p.channels.iter().map(|c| c.name.clone()).collect(),
            None => crate::sim::Channel::ALL
                .iter()
                .map(|c| c.name().to_string())
                .collect(),
        }
    }

    /// Messages per topic.
    pub fn topic_counts(&self) -> BTreeMap<String, u64> {
        self.topic_counts
            .iter()
            .map(|(t, (_, n))| (t.clone(), *n))
            .collect()
    }

    /// Sample time from the first to the last sample, s.
    pub fn duration_s(&self) -> f64 {
        match (self.first_sample, self.last_sample) {
            (Some(a), Some(b)) => b.t_s - a.t_s,
            _ => 0.0,
        }
    }

    /// A summary of the recording (what `flutterlab info` prints).
    pub fn info(&self) -> RecordingInfo {
        let duration = self.duration_s();
        let channels = match &self.profile {
            Some(p) => p
                .channels
                .iter()
                .enumerate()
                .map(|(i, c)| ChannelInfo {
                    name: c.name.clone(),
                    unit: c.unit.clone(),
                    scale: p.calibration.scale.get(i).copied().unwrap_or(f64::NAN),
                    offset: p.calibration.offset.get(i).copied().unwrap_or(f64::NAN),
                })
                .collect(),
            None => Vec::new(),
        };
        RecordingInfo {
            path: self.path.display().to_string(),
            file_bytes: self.data.len() as u64,
            complete: self.truncation.is_none(),
            truncation: self.truncation.clone(),
            profile_name: self.profile.as_ref().map(|p| p.name.clone()),
            source: self.profile.as_ref().map(|p| p.source.clone()),
            time_zero_unix_ns: self.profile.as_ref().map(|p| p.time_zero_unix_ns),
            channels,
            topics: self
                .topic_counts
                .iter()
                .map(|(t, (s, n))| TopicInfo {
                    topic: t.clone(),
                    schema: s.clone(),
                    messages: *n,
                })
                .collect(),
            messages: self.messages,
            chunks: self.chunks,
            samples: self.samples,
            first_t_s: self.first_sample.map(|s| s.t_s),
            last_t_s: self.last_sample.map(|s| s.t_s),
            duration_s: duration,
            sample_rate_hz: (self.samples > 1 && duration > 0.0)
                .then(|| (self.samples - 1) as f64 / duration),
            nominal_sample_rate_hz: self.profile.as_ref().map(|p| p.sample_rate_hz),
            events: self.events.len() as u64,
            markers: self.markers(),
        }
    }
}

fn decode<'de, T: Deserialize<'de>>(
    path: &Path,
    place: &str,
    data: &'de [u8],
    what: &str,
) -> Result<T, RecordError> {
    serde_json::from_slice(data).map_err(|e| bad(path, place, format!("bad {what} JSON: {e}")))
}

fn decode_sample(
    path: &Path,
    place: &str,
    data: &[u8],
    cal: Option<&Calibration>,
) -> Result<Sample, RecordError> {
    let s: SampleIn = decode(path, place, data, "sample")?;
    let values = match (s.values, cal) {
        (Some(v), _) => v,
        (None, Some(c)) => c.values(&s.counts),
        (None, None) => {
            return Err(bad(
                path,
                place,
                "the sample has no values and the recording no calibration (/profile) to compute them",
            ));
        }
    };
    Ok(Sample {
        t_s: s.t_s,
        counts: s.counts,
        values,
    })
}

/// Decodes the samples of one `/samples` message onto `out`.
fn decode_samples(
    path: &Path,
    place: &str,
    data: &[u8],
    format: SampleFormat,
    cal: Option<&Calibration>,
    out: &mut Vec<Sample>,
) -> Result<(), RecordError> {
    if format == SampleFormat::Single {
        out.push(decode_sample(path, place, data, cal)?);
        return Ok(());
    }
    let b: SampleBlockIn = decode(path, place, data, "sample block")?;
    let n = b.t_s.len();
    if n == 0 {
        return Err(bad(path, place, "the sample block holds no samples"));
    }
    let counts = b.counts.into_array();
    let values = b.values.map(|v| v.into_array());
    let check = |what: &str, lens: [usize; N_CHANNELS]| match lens.iter().position(|&l| l != n) {
        Some(i) => Err(bad(
            path,
            place,
            format!(
                "the sample block has {n} times but {} {} {what}",
                lens[i],
                Channel::ALL[i].name()
            ),
        )),
        None => Ok(()),
    };
    check("counts", counts.each_ref().map(Vec::len))?;
    if let Some(v) = &values {
        check("values", v.each_ref().map(Vec::len))?;
    }
    let decimals = cal.map(|c| c.scale.map(schema::value_decimals));
    out.reserve(n);
    for k in 0..n {
        let c: [i32; N_CHANNELS] = std::array::from_fn(|i| counts[i][k]);
        let v: [f64; N_CHANNELS] = match (&values, cal, &decimals) {
            // A value that is its count's, rounded as the writer rounds, reads back exact.
            (Some(v), Some(cal), Some(d)) => std::array::from_fn(|i| {
                let derived = cal.value(i, c[i]);
                if schema::is_rounded_value(v[i][k], derived, d[i]) {
                    derived
                } else {
                    v[i][k]
                }
            }),
            (Some(v), _, _) => std::array::from_fn(|i| v[i][k]),
            (None, Some(cal), _) => cal.values(&c),
            (None, None, _) => {
                return Err(bad(
                    path,
                    place,
                    "the sample block has no values and the recording no calibration \
                     (/profile) to compute them",
                ));
            }
        };
        out.push(Sample {
            t_s: b.t_s[k],
            counts: c,
            values: v,
        });
    }
    Ok(())
}

/// Iterator over a recording's samples (see [`Recording::samples`]).
pub struct Samples<'a> {
    rec: &'a Recording,
    /// Samples of the current block not handed out yet (reversed: the next is last).
    pending: Vec<Sample>,
    next_record: usize,
    chunk: Option<(mcap::read::ChunkReader<'a>, &'a Raw)>,
    message: u64,
    done: bool,
}

impl Samples<'_> {
    fn message(
        &mut self,
        raw: &Raw,
        in_chunk: bool,
        channel: u16,
        data: &[u8],
    ) -> Option<Result<Sample, RecordError>> {
        let index = self.message;
        self.message += 1;
        let &format = self.rec.sample_channels.get(&channel)?;
        let place = message_place(raw, in_chunk, index, Some(schema::SAMPLES_TOPIC));
        let cal = self.rec.profile.as_ref().map(|p| &p.calibration);
        self.pending.clear();
        match decode_samples(&self.rec.path, &place, data, format, cal, &mut self.pending) {
            Ok(()) => {
                self.pending.reverse();
                self.pending.pop().map(Ok)
            }
            Err(e) => {
                self.done = true;
                Some(Err(e))
            }
        }
    }
}

impl Iterator for Samples<'_> {
    type Item = Result<Sample, RecordError>;

    fn next(&mut self) -> Option<Self::Item> {
        if let Some(s) = self.pending.pop() {
            return Some(Ok(s));
        }
        while !self.done {
            if let Some((reader, raw)) = &mut self.chunk {
                let raw: &Raw = raw;
                match reader.next() {
                    Some(Ok(Record::Message { header, data })) => {
                        if let Some(r) = self.message(raw, true, header.channel_id, &data) {
                            return Some(r);
                        }
                    }
                    Some(Ok(_)) => {}
                    Some(Err(e)) => {
                        self.done = true;
                        return Some(Err(bad(
                            &self.rec.path,
                            message_place(raw, true, self.message, None),
                            format!("cannot read the chunk: {e}"),
                        )));
                    }
                    None => self.chunk = None,
                }
                continue;
            }
            let rec = self.rec;
            let Some(raw) = rec.records.get(self.next_record) else {
                self.done = true;
                return None;
            };
            self.next_record += 1;
            if raw.op != op::CHUNK && raw.op != op::MESSAGE {
                continue;
            }
            // `open` parsed every record already, so these cannot fail.
            match mcap::parse_record(raw.op, &rec.data[raw.body.clone()]) {
                Ok(Record::Chunk { header, data }) => {
                    let Cow::Borrowed(data) = data else {
                        unreachable!("parse_record borrows")
                    };
                    match mcap::read::ChunkReader::new(header, data) {
                        Ok(r) => self.chunk = Some((r, raw)),
                        Err(e) => {
                            self.done = true;
                            return Some(Err(bad(
                                &rec.path,
                                format!("chunk at byte {}", raw.offset),
                                e.to_string(),
                            )));
                        }
                    }
                }
                Ok(Record::Message { header, data }) => {
                    if let Some(r) = self.message(raw, false, header.channel_id, &data) {
                        return Some(r);
                    }
                }
                Ok(_) => {}
                Err(e) => {
                    self.done = true;
                    return Some(Err(bad(
                        &rec.path,
                        format!("byte {}", raw.offset),
                        e.to_string(),
                    )));
                }
            }
        }
        None
    }
}

/// What [`recover`] did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecoverReport {
    pub input: String,
    pub output: String,
    /// The input was already whole (summary and footer present).
    pub input_was_complete: bool,
    pub truncation: Option<Truncation>,
    pub messages_recovered: u64,
    pub messages_per_topic: BTreeMap<String, u64>,
    pub samples_recovered: u64,
    /// Sample time of the last recovered sample, s.
    pub last_sample_t_s: Option<f64>,
    pub chunks_recovered: u64,
    /// Chunks that were whole but could not be read (bad CRC, bad compression).
    pub chunks_dropped: u64,
    pub input_bytes: u64,
    /// Bytes of the input's data section that could not be recovered (the cut record, bad
    /// chunks, anything after the last whole record).
    pub bytes_dropped: u64,
    pub output_bytes: u64,
}

/// Rebuilds a whole recording from one that was cut short (writer killed mid-chunk, disk
/// full: no summary or footer): copies every whole, readable chunk and message to `output`
/// and writes a proper summary. `output` must differ from `input`.
pub fn recover(input: &Path, output: &Path) -> Result<RecoverReport, RecordError> {
    let data = read_file(input)?;
    if let (Ok(a), Ok(b)) = (input.canonicalize(), output.canonicalize())
        && a == b
    {
        return Err(RecordError::Invalid {
            path: output.to_path_buf(),
            what: "the recovered file over its input (choose another output)".into(),
        });
    }
    let scan = scan(input, &data)?;
    let out_err = |source| RecordError::Write {
        path: output.to_path_buf(),
        source,
    };
    let file = std::fs::File::create(output).map_err(|source| RecordError::Io {
        path: output.to_path_buf(),
        what: "cannot create the recovered file",
        source,
    })?;
    let mut out = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_threads(0)
        .disable_seeking(true)
        .chunk_size(Some(64 * 1024 * 1024))
        .emit_message_indexes(false)
        .library(format!(
            "flutterlab {} (recovered)",
            env!("CARGO_PKG_VERSION")
        ))
        .create(SeekCounter {
            inner: BufWriter::new(file),
            pos: 0,
        })
        .map_err(out_err)?;

    let mut report = RecoverReport {
        input: input.display().to_string(),
        output: output.display().to_string(),
        input_was_complete: scan.truncation.is_none(),
        truncation: scan.truncation.clone(),
        messages_recovered: 0,
        messages_per_topic: BTreeMap::new(),
        samples_recovered: 0,
        last_sample_t_s: None,
        chunks_recovered: 0,
        chunks_dropped: 0,
        input_bytes: data.len() as u64,
        bytes_dropped: 0,
        output_bytes: 0,
    };
    // A cut data section loses everything after its last whole record (a file whose summary
    // alone is missing loses nothing).
    if scan.truncation.is_some() && !scan.data_whole {
        let kept_to = scan
            .records
            .last()
            .map_or(mcap::MAGIC.len(), |r| r.body.end);
        report.bytes_dropped += (data.len() - kept_to.min(data.len())) as u64;
    }

    let mut acc = Accumulator::default();
    let mut last_sample: Option<f64> = None;
    for raw in &scan.records {
        let body = &data[raw.body.clone()];
        let Ok(record) = mcap::parse_record(raw.op, body) else {
            report.bytes_dropped += (raw.body.end - raw.offset) as u64;
            continue;
        };
        match record {
            Record::Chunk {
                header,
                data: cdata,
            } => {
                // Read the chunk whole first: a chunk with a bad CRC is dropped whole.
                let records: Result<Vec<Record<'static>>, _> =
                    match mcap::read::ChunkReader::new(header, &cdata) {
                        Ok(r) => r.map(|r| r.map(|r| r.into_owned())).collect(),
                        Err(e) => Err(e),
                    };
                let Ok(records) = records else {
                    report.chunks_dropped += 1;
                    report.bytes_dropped += (raw.body.end - raw.offset) as u64;
                    continue;
                };
                report.chunks_recovered += 1;
                for r in records {
                    acc.copy(r, &mut out, &mut report, &mut last_sample)
                        .map_err(out_err)?;
                }
                // Keep the input's chunk boundaries (each at most a second long).
                out.flush().map_err(out_err)?;
            }
            Record::Metadata(m) => out.write_metadata(&m).map_err(out_err)?,
            other => acc
                .copy(other, &mut out, &mut report, &mut last_sample)
                .map_err(out_err)?,
        }
    }
    out.finish().map_err(out_err)?;
    let mut sink = out.into_inner();
    sink.inner.flush().map_err(|source| RecordError::Io {
        path: output.to_path_buf(),
        what: "cannot write the recovered file",
        source,
    })?;
    report.output_bytes = sink.pos;
    report.last_sample_t_s = last_sample;
    Ok(report)
}

/// The number of samples in a `/samples` message and the time of its last, if it reads.
fn sample_times(format: SampleFormat, data: &[u8]) -> Option<(u64, f64)> {
    #[derive(Deserialize)]
    struct One {
        t_s: f64,
    }
    #[derive(Deserialize)]
    struct Block {
        t_s: Vec<f64>,
    }
    match format {
        SampleFormat::Single => serde_json::from_slice::<One>(data).ok().map(|s| (1, s.t_s)),
        SampleFormat::Block => serde_json::from_slice::<Block>(data)
            .ok()
            .and_then(|b| Some((b.t_s.len() as u64, *b.t_s.last()?))),
    }
}

struct SeekCounter<W: Write> {
    inner: W,
    pos: u64,
}

impl<W: Write> Write for SeekCounter<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.pos += n as u64;
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

impl<W: Write> std::io::Seek for SeekCounter<W> {
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        match pos {
            std::io::SeekFrom::Current(0) => Ok(self.pos),
            _ => Err(std::io::Error::new(
                std::io::ErrorKind::Unsupported,
                "sequential output",
            )),
        }
    }
}

/// Schemas and channels seen so far while recovering.
#[derive(Default)]
struct Accumulator {
    schemas: HashMap<u16, Arc<mcap::Schema<'static>>>,
    channels: HashMap<u16, Arc<mcap::Channel<'static>>>,
}

impl Accumulator {
    fn copy<W: Write + std::io::Seek>(
        &mut self,
        record: Record<'_>,
        out: &mut mcap::Writer<W>,
        report: &mut RecoverReport,
        last_sample: &mut Option<f64>,
    ) -> Result<(), mcap::McapError> {
        match record {
            Record::Schema { header, data } => {
                self.schemas.insert(
                    header.id,
                    Arc::new(mcap::Schema {
                        id: header.id,
                        name: header.name,
                        encoding: header.encoding,
                        data: Cow::Owned(data.into_owned()),
                    }),
                );
            }
            Record::Channel(c) => {
                let schema = self.schemas.get(&c.schema_id).cloned();
                self.channels.insert(
                    c.id,
                    Arc::new(mcap::Channel {
                        id: c.id,
                        topic: c.topic,
                        schema,
                        message_encoding: c.message_encoding,
                        metadata: c.metadata,
                    }),
                );
            }
            Record::Message { header, data } => {
                // A message on a channel that was never defined cannot be placed: skip it.
                let Some(channel) = self.channels.get(&header.channel_id).cloned() else {
                    return Ok(());
                };
                if channel.topic == schema::SAMPLES_TOPIC {
                    // Counted as far as the times can be read (the message is copied anyway).
                    let format = channel
                        .schema
                        .as_ref()
                        .and_then(|s| SampleFormat::from_schema(&s.name));
                    if let Some((n, last)) = format.and_then(|f| sample_times(f, &data)) {
                        report.samples_recovered += n;
                        *last_sample = Some(last);
                    }
                }
                *report
                    .messages_per_topic
                    .entry(channel.topic.clone())
                    .or_insert(0) += 1;
                report.messages_recovered += 1;
                out.write(&mcap::Message {
                    channel,
                    sequence: header.sequence,
                    log_time: header.log_time,
                    publish_time: header.publish_time,
                    data: Cow::Borrowed(&data),
                })?;
            }
            _ => {}
        }
        Ok(())
    }
}
