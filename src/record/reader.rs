//! Reading recordings ([`Recording`]): open, summary, events, and samples iterated lazily.

use super::samples::{SampleFormat, decode, decode_samples, sample_times};
use super::scan::{ChunkRecords, Raw, Resync, Truncation, bad, op_name, read_file, scan};
use super::schema::{self, ProfileBody};
use super::{Event, Mark, RecordError, TimedEvent};
use crate::model::Profile;
use crate::sim::channels::{
    FLAP_ENCODER_DEFAULT_RAD_PER_COUNT, N_CHANNELS_BEFORE_FLAP, pad_channels,
};
use crate::sim::{Calibration, Sample};
use mcap::records::{Record, op};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// The `/profile` message: profile name, source, TOML and JSON form, calibration, time zero.
pub type ProfileRecord = ProfileBody;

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

/// The note of a recording made before the flap channel ([`Recording::notes`]).
pub const NOTE_BEFORE_FLAP: &str = "recorded with 8 channels, before the flap encoder channel: \
     the flap channel (flap, rad) reads 0 throughout";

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
    /// The operator's controls with their times: kicks, speed set points, locks, the hand's
    /// holds and releases, gusts ([`Mark`]s whose kind [`is_control`]).
    ///
    /// [`is_control`]: super::MarkKind::is_control
    #[serde(default)]
    pub controls: Vec<Mark>,
    /// What the reader had to assume ([`Recording::notes`]); none for a recording of this
    /// build.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
}

#[derive(Debug, Clone)]
struct ChannelDef {
    topic: String,
    /// A procedure's topic (schema [`schema::PROCEDURE_SCHEMA`]).
    procedure: bool,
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
    /// The calibration on the `/samples` channel's metadata (for a file without `/profile`).
    channel_calibration: Option<Calibration>,
    /// Messages of the procedures' topics (`/identify`, ...), by topic, in order.
    procedures: BTreeMap<String, Vec<serde_json::Value>>,
    /// The copy of the `/profile` message in the file's metadata (used when the message is
    /// missing).
    metadata_profile: Option<ProfileRecord>,
    /// Recorded before the flap channel (8 channels): the flap reads 0 ([`Recording::notes`]).
    before_flap: bool,
}

/// The last `/samples` message seen while opening (decoded once at the end).
#[derive(Default)]
struct LastSamples {
    format: Option<SampleFormat>,
    data: Vec<u8>,
    place: String,
}

/// Damage in the record `raw` (a chunk that does not read, a record that does not parse).
fn damaged(path: &Path, raw: &Raw, place: String, message: impl Into<String>) -> RecordError {
    RecordError::Damaged {
        path: path.to_path_buf(),
        at_byte: raw.offset as u64,
        place,
        message: message.into(),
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
        let scan = scan(path, &data, Resync::Refuse)?;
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
            procedures: BTreeMap::new(),
            channel_calibration: None,
            profile: None,
            metadata_profile: None,
            before_flap: false,
        };
        let mut last = LastSamples::default();
        for raw in &scan.records {
            let body = &data[raw.body.clone()];
            let record = mcap::parse_record(raw.op, body).map_err(|e| {
                damaged(
                    path,
                    raw,
                    format!("record #{}", raw.index),
                    format!("bad {} record: {e}", op_name(raw.op)),
                )
            })?;
            match record {
                Record::Chunk { .. } => {
                    rec.chunks += 1;
                    let reader = ChunkRecords::new(&data, raw).map_err(|e| {
                        damaged(path, raw, format!("chunk, record #{}", raw.index), e)
                    })?;
                    for inner in reader {
                        let inner = inner.map_err(|e| {
                            damaged(
                                path,
                                raw,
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
        if rec.profile.is_none() {
            rec.profile = rec.metadata_profile.take();
        }
        if let Some(p) = &mut rec.profile
            && p.channels.len() == N_CHANNELS_BEFORE_FLAP
        {
            // Recorded before the flap channel: its samples read with the flap 0.
            p.channels.extend(
                schema::channel_names()
                    .into_iter()
                    .skip(N_CHANNELS_BEFORE_FLAP),
            );
            rec.before_flap = true;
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
                    let arr = |k: &str| {
                        c.metadata
                            .get(k)
                            .and_then(|v| serde_json::from_str::<Vec<f64>>(v).ok())
                    };
                    if let (Some(scale), Some(offset)) = (
                        arr(schema::CALIBRATION_SCALE_KEY),
                        arr(schema::CALIBRATION_OFFSET_KEY),
                    ) && let (Ok(s), Ok(o)) = (
                        pad_channels("scale", &scale, FLAP_ENCODER_DEFAULT_RAD_PER_COUNT),
                        pad_channels("offset", &offset, 0.0),
                    ) {
                        self.channel_calibration = Some(Calibration {
                            scale: s,
                            offset: o,
                        });
                        self.before_flap |= scale.len() == N_CHANNELS_BEFORE_FLAP;
                    }
                }
                let procedure = schema == schema::PROCEDURE_SCHEMA;
                self.topic_counts
                    .entry(c.topic.clone())
                    .or_insert_with(|| (schema, 0));
                self.channels.insert(
                    c.id,
                    ChannelDef {
                        topic: c.topic,
                        procedure,
                    },
                );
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
                let procedure = ch.procedure;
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
                    t if procedure => {
                        let m: serde_json::Value =
                            decode(&self.path, &place, &data, "procedure message")?;
                        self.procedures.entry(t.to_string()).or_default().push(m);
                    }
                    _ => {}
                }
            }
            Record::Metadata(m) => {
                if m.name == schema::PROFILE_METADATA
                    && let Some(json) = m.metadata.get(schema::PROFILE_METADATA_KEY)
                {
                    let place = format!("metadata at byte {} (record #{})", raw.offset, raw.index);
                    self.metadata_profile = Some(decode(
                        &self.path,
                        &place,
                        json.as_bytes(),
                        "profile metadata",
                    )?);
                }
            }
            Record::Header(_) | Record::MessageIndex(_) => {}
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

    /// The events that are marks on the time axis (controls, alarms, markers), in order.
    pub fn marks(&self) -> Vec<Mark> {
        self.events.iter().filter_map(TimedEvent::mark).collect()
    }

    /// The messages of a procedure's topic (e.g. `/identify`), in order.
    pub fn procedure(&self, topic: &str) -> &[serde_json::Value] {
        self.procedures.get(topic).map_or(&[], Vec::as_slice)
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

    /// What the reader had to assume to read the recording, for the reader's user: a
    /// recording made before the flap channel (8 channels) reads with the flap channel 0.
    pub fn notes(&self) -> Vec<String> {
        let mut notes = Vec::new();
        if self.before_flap {
            notes.push(NOTE_BEFORE_FLAP.to_string());
        }
        notes
    }

    /// Whether the recording was made before the flap channel (its flap channel reads 0).
    pub fn before_flap(&self) -> bool {
        self.before_flap
    }

    /// The calibration the recording was made with.
    pub fn calibration(&self) -> Option<Calibration> {
        self.profile
            .as_ref()
            .map(|p| p.calibration)
            .or(self.channel_calibration)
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
            controls: self
                .marks()
                .into_iter()
                .filter(|m| m.kind.is_control())
                .collect(),
            notes: self.notes(),
        }
    }
}

/// Iterator over a recording's samples (see [`Recording::samples`]).
pub struct Samples<'a> {
    rec: &'a Recording,
    /// Samples of the current block not handed out yet (reversed: the next is last).
    pending: Vec<Sample>,
    next_record: usize,
    chunk: Option<(ChunkRecords<'a>, &'a Raw)>,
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
        let cal = self.rec.calibration();
        self.pending.clear();
        match decode_samples(
            &self.rec.path,
            &place,
            data,
            format,
            cal.as_ref(),
            &mut self.pending,
        ) {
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
                        return Some(Err(damaged(
                            &self.rec.path,
                            raw,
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
                Ok(Record::Chunk { .. }) => match ChunkRecords::new(&rec.data, raw) {
                    Ok(r) => self.chunk = Some((r, raw)),
                    Err(e) => {
                        self.done = true;
                        return Some(Err(damaged(
                            &rec.path,
                            raw,
                            format!("chunk, record #{}", raw.index),
                            e,
                        )));
                    }
                },
                Ok(Record::Message { header, data }) => {
                    if let Some(r) = self.message(raw, false, header.channel_id, &data) {
                        return Some(r);
                    }
                }
                Ok(_) => {}
                Err(e) => {
                    self.done = true;
                    return Some(Err(damaged(
                        &rec.path,
                        raw,
                        format!("record #{}", raw.index),
                        e.to_string(),
                    )));
                }
            }
        }
        None
    }
}
