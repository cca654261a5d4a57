//! The recorder: writes samples, events, the profile and analysis reports to an MCAP file.

use super::schema::{self, AnalysisOut, Columns, ProfileBody, SampleBlockOut};
use super::{Event, RecordError, TimedEvent};
use crate::model::Profile;
use crate::sim::{Calibration, N_CHANNELS, Sample};
use mcap::records::MessageHeader;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// How `/samples` messages hold samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SampleEncoding {
    /// One ROS 2 CDR message a sample ([`schema::SAMPLE_CDR_SCHEMA`]), log time the sample's
    /// time: Foxglove and PlotJuggler plot every sample. About 10 bytes a sample after zstd.
    #[default]
    Cdr,
    /// JSON blocks of `samples_per_message` samples, columns per channel
    /// ([`schema::SAMPLE_BLOCK_SCHEMA`]; the format of earlier builds).
    JsonBlocks,
}

/// Recorder settings beyond the file, the profile and the source.
#[derive(Debug, Clone)]
pub struct RecordOptions {
    /// Close the open chunk once it spans this much sample time (or wall-clock time), s.
    pub chunk_period_s: f64,
    /// zstd level (1 fast .. 19 small; 0 is zstd's default, 3). Default 9: measured on 60 s
    /// of 1 kHz samples, 3 gives 56.7 bytes a sample at 340k samples/s, 9 gives 50.8 at
    /// 120k samples/s, 19 gives 42.2 at 6k samples/s (`cargo bench --bench record`).
    pub zstd_level: u32,
    /// Calibration stored in `/profile` (default: the profile's, [`Calibration::from_profile`]).
    pub calibration: Option<Calibration>,
    /// The profile's TOML text as loaded (with its comments); default: the profile serialised.
    pub profile_toml: Option<String>,
    /// Leave out a block's `values` when they are all exactly `calibration.values(counts)`
    /// (the reader recomputes them bit-exact from the calibration in `/profile`); blocks with
    /// a value that differs still carry them. About 45% smaller files, but tools that read
    /// the JSON directly (Foxglove) then see counts only. Off by default.
    pub omit_derived_values: bool,
    /// Samples per `/samples` message (a block; default 50, 50 ms at 1 kHz). A block is also
    /// cut short by an event or analysis report (so messages stay in time order), when a
    /// chunk closes and on [`Recorder::flush`]. 1 gives one message a sample (about 75% larger
    /// files).
    pub samples_per_message: usize,
    /// How samples are encoded (default one CDR message a sample).
    pub sample_encoding: SampleEncoding,
    /// Fixed wall-clock time of sample time zero, ns since the Unix epoch (default: taken from
    /// the clock when the first message is written). For reproducible files.
    pub time_zero_unix_ns: Option<u64>,
}

impl Default for RecordOptions {
    fn default() -> Self {
        RecordOptions {
            chunk_period_s: 1.0,
            zstd_level: 9,
            calibration: None,
            profile_toml: None,
            omit_derived_values: false,
            samples_per_message: 50,
            sample_encoding: SampleEncoding::Cdr,
            time_zero_unix_ns: None,
        }
    }
}

/// A `Write` with the stream position `mcap` asks for (it never seeks with
/// `disable_seeking`), counting the bytes that reached the inner writer.
struct Sink<W: Write> {
    inner: W,
    written: Arc<AtomicU64>,
}

impl<W: Write> Write for Sink<W> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.written.fetch_add(n as u64, Ordering::Relaxed);
        Ok(n)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}

impl<W: Write> Seek for Sink<W> {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        match pos {
            SeekFrom::Current(0) => Ok(self.written.load(Ordering::Relaxed)),
            _ => Err(io::Error::new(
                io::ErrorKind::Unsupported,
                "the recorder writes sequentially and cannot seek",
            )),
        }
    }
}

#[derive(Clone)]
struct Ids {
    samples: u16,
    events: u16,
    profile: u16,
    analysis: u16,
    /// With CDR samples: the JSON block channel on `/samples` for the samples CDR cannot hold
    /// exactly, opened on first use.
    samples_json: Option<u16>,
    /// Schema of the procedures' topics, and the topics opened so far.
    procedure_schema: u16,
    procedures: BTreeMap<String, u16>,
}

/// Samples waiting to be written as one `/samples` message, by column.
struct Block {
    t: Vec<f64>,
    counts: [Vec<i32>; N_CHANNELS],
    values: [Vec<f64>; N_CHANNELS],
    /// Every value is the calibration's value of its count.
    all_derived: bool,
}

impl Block {
    fn with_capacity(n: usize) -> Block {
        Block {
            t: Vec::with_capacity(n),
            counts: std::array::from_fn(|_| Vec::with_capacity(n)),
            values: std::array::from_fn(|_| Vec::with_capacity(n)),
            all_derived: true,
        }
    }

    fn clear(&mut self) {
        self.t.clear();
        self.counts.iter_mut().for_each(Vec::clear);
        self.values.iter_mut().for_each(Vec::clear);
        self.all_derived = true;
    }
}

/// Writes one recording. Create it, write samples/events/analysis in sample-time order, then
/// [`finish`](Recorder::finish) it. Any write error (disk full...) is returned and stops the
/// recording: later writes return [`RecordError::Stopped`], and the file stays readable up to
/// its last closed chunk. Dropping a recorder without `finish` still writes the samples it
/// holds and closes the file properly (errors ignored).
pub struct Recorder<W: Write = BufWriter<File>> {
    calibration: Calibration,
    /// Decimal places of each channel's derived values ([`schema::value_decimals`]).
    decimals: [Option<i32>; N_CHANNELS],
    /// `None` only once `finish_into` has taken it.
    mcap: Option<mcap::Writer<Sink<W>>>,
    path: PathBuf,
    written: Arc<AtomicU64>,
    ids: Ids,
    sequence: u32,
    buf: Vec<u8>,
    block: Block,
    block_buf: Vec<u8>,
    options: RecordOptions,
    /// The `/profile` message body, written just before the first other message.
    pending_profile: Option<ProfileBody>,
    /// The `/profile` message as written, copied into a metadata record on `finish`.
    profile_json: Option<String>,
    time_zero_ns: Option<i128>,
    chunk_first_t: Option<f64>,
    chunk_opened: Instant,
    samples: u64,
    first_t: Option<f64>,
    last_t: f64,
    failed: bool,
}

impl Recorder<BufWriter<File>> {
    /// Creates the file (and its parent directory) and starts a recording of `profile`;
    /// `source` says where the samples come from (e.g. `sim`, `rig /dev/ttyUSB0`).
    pub fn create(path: &Path, profile: &Profile, source: &str) -> Result<Recorder, RecordError> {
        Self::create_with(path, profile, source, RecordOptions::default())
    }

    /// [`create`](Recorder::create) with options.
    pub fn create_with(
        path: &Path,
        profile: &Profile,
        source: &str,
        options: RecordOptions,
    ) -> Result<Recorder, RecordError> {
        let io_err = |what, source| RecordError::Io {
            path: path.to_path_buf(),
            what,
            source,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| io_err("cannot create the directory", e))?;
        }
        let file = File::create(path).map_err(|e| io_err("cannot create the recording", e))?;
        Recorder::new(
            BufWriter::with_capacity(256 * 1024, file),
            path,
            profile,
            source,
            options,
        )
    }
}

impl<W: Write> Recorder<W> {
    /// Starts a recording on any writer; `path` only names it in errors and reports.
    pub fn new(
        out: W,
        path: &Path,
        profile: &Profile,
        source: &str,
        options: RecordOptions,
    ) -> Result<Recorder<W>, RecordError> {
        if !(options.chunk_period_s > 0.0 && options.chunk_period_s.is_finite()) {
            return Err(RecordError::Invalid {
                path: path.to_path_buf(),
                what: format!(
                    "with a chunk period of {} s (must be positive)",
                    options.chunk_period_s
                ),
            });
        }
        if !(1..=100_000).contains(&options.samples_per_message) {
            return Err(RecordError::Invalid {
                path: path.to_path_buf(),
                what: format!(
                    "with {} samples a message (must be 1 to 100000)",
                    options.samples_per_message
                ),
            });
        }
        let written = Arc::new(AtomicU64::new(0));
        let sink = Sink {
            inner: out,
            written: written.clone(),
        };
        let wr = |source| RecordError::Write {
            path: path.to_path_buf(),
            source,
        };
        let mut mcap = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(options.zstd_level)
            .compression_threads(0)
            // Chunks are built in memory and written whole when they close: a killed writer
            // leaves whole chunks and at most one cut one at the end.
            .disable_seeking(true)
            // Closed by time (`chunk_period_s`); the size limit only guards memory.
            .chunk_size(Some(64 * 1024 * 1024))
            // Per-message indexes would cost 16 uncompressed bytes a sample (58 MB an hour at
            // 1 kHz); readers find messages through the chunk indexes.
            .emit_message_indexes(false)
            .library(format!("flutterlab {}", env!("CARGO_PKG_VERSION")))
            .create(sink)
            .map_err(wr)?;
        let cdr = options.sample_encoding == SampleEncoding::Cdr;
        let s_cdr = if cdr {
            Some(
                mcap.add_schema(
                    schema::SAMPLE_CDR_SCHEMA,
                    "ros2msg",
                    schema::sample_cdr_msgdef().as_bytes(),
                )
                .map_err(wr)?,
            )
        } else {
            None
        };
        let mut schema_id = |name: &str, doc: serde_json::Value| {
            let data = serde_json::to_vec_pretty(&doc).expect("schema serialises");
            mcap.add_schema(name, "jsonschema", &data)
        };
        let s_samples = match s_cdr {
            Some(id) => id,
            None => schema_id(schema::SAMPLE_BLOCK_SCHEMA, schema::sample_schema()).map_err(wr)?,
        };
        let s_events = schema_id(schema::EVENT_SCHEMA, schema::event_schema()).map_err(wr)?;
        let s_profile = schema_id(schema::PROFILE_SCHEMA, schema::profile_schema()).map_err(wr)?;
        let s_analysis =
            schema_id(schema::ANALYSIS_SCHEMA, schema::analysis_schema()).map_err(wr)?;
        let s_procedure =
            schema_id(schema::PROCEDURE_SCHEMA, schema::procedure_schema()).map_err(wr)?;
        let no_meta = BTreeMap::new();
        let mut sample_meta = BTreeMap::new();
        for (i, ch) in crate::sim::Channel::ALL.iter().enumerate() {
            sample_meta.insert(
                format!("channel.{i}"),
                format!("{} [{}]", ch.name(), ch.unit()),
            );
        }
        let calibration = options
            .calibration
            .unwrap_or_else(|| Calibration::from_profile(profile));
        // The calibration on the channel too: channel records are repeated in the summary, so
        // a file whose first chunk (with /profile) is lost still has it for its counts.
        sample_meta.insert(
            schema::CALIBRATION_SCALE_KEY.to_string(),
            serde_json::to_string(&calibration.scale).expect("numbers serialise"),
        );
        sample_meta.insert(
            schema::CALIBRATION_OFFSET_KEY.to_string(),
            serde_json::to_string(&calibration.offset).expect("numbers serialise"),
        );
        let ids = Ids {
            profile: mcap
                .add_channel(s_profile, schema::PROFILE_TOPIC, "json", &no_meta)
                .map_err(wr)?,
            samples: mcap
                .add_channel(
                    s_samples,
                    schema::SAMPLES_TOPIC,
                    if cdr { "cdr" } else { "json" },
                    &sample_meta,
                )
                .map_err(wr)?,
            events: mcap
                .add_channel(s_events, schema::EVENTS_TOPIC, "json", &no_meta)
                .map_err(wr)?,
            analysis: mcap
                .add_channel(s_analysis, schema::ANALYSIS_TOPIC, "json", &no_meta)
                .map_err(wr)?,
            samples_json: None,
            procedure_schema: s_procedure,
            procedures: BTreeMap::new(),
        };
        let pending_profile = Some(ProfileBody {
            t_s: 0.0,
            name: profile.name.clone(),
            source: source.to_string(),
            flutterlab_version: env!("CARGO_PKG_VERSION").to_string(),
            time_zero_unix_ns: 0,
            sample_rate_hz: profile.rig.sample_rate_hz,
            channels: schema::channel_names(),
            calibration,
            toml: options
                .profile_toml
                .clone()
                .unwrap_or_else(|| profile.to_toml_string()),
            profile: serde_json::to_value(profile).expect("profile serialises"),
        });
        Ok(Recorder {
            calibration,
            decimals: calibration.scale.map(schema::value_decimals),
            mcap: Some(mcap),
            path: path.to_path_buf(),
            written,
            ids,
            sequence: 0,
            buf: Vec::with_capacity(512),
            block: Block::with_capacity(options.samples_per_message),
            block_buf: Vec::with_capacity(options.samples_per_message * 200 + 256),
            time_zero_ns: options.time_zero_unix_ns.map(i128::from),
            options,
            pending_profile,
            profile_json: None,
            chunk_first_t: None,
            chunk_opened: Instant::now(),
            samples: 0,
            first_t: None,
            last_t: 0.0,
            failed: false,
        })
    }

    /// Records one sample (all channels, counts and values). Samples are held in a block of
    /// [`RecordOptions::samples_per_message`] and written when it fills (or earlier, see
    /// there).
    pub fn write_sample(&mut self, s: &Sample) -> Result<(), RecordError> {
        self.check_time(s.t_s, "a sample")?;
        if let Some(i) = s.values.iter().position(|v| !v.is_finite()) {
            return Err(self.invalid(format!(
                "the sample at t = {} s: {} value {} is not finite",
                s.t_s,
                crate::sim::Channel::ALL[i].name(),
                s.values[i]
            )));
        }
        self.before(s.t_s)?;
        // A sample whose values are not its counts' (never from the simulator or the rig
        // link) goes in a JSON block, on a second /samples channel, so nothing is lost.
        if self.options.sample_encoding == SampleEncoding::Cdr
            && schema::cdr_exact(&s.values, &s.counts, &self.calibration)
        {
            self.write_block()?;
            self.samples += 1;
            self.first_t.get_or_insert(s.t_s);
            self.last_t = s.t_s;
            let mut data = std::mem::take(&mut self.block_buf);
            schema::encode_sample_cdr(s.t_s, &s.values, &mut data);
            let r = self.put_data(self.ids.samples, s.t_s, &data);
            self.block_buf = data;
            return r;
        }
        for i in 0..N_CHANNELS {
            let v = s.values[i];
            let derived = self.calibration.value(i, s.counts[i]).to_bits() == v.to_bits();
            self.block.all_derived &= derived;
            let written = match self.decimals[i] {
                Some(d) if derived => schema::round_value(v, d),
                _ => v,
            };
            self.block.values[i].push(written);
            self.block.counts[i].push(s.counts[i]);
        }
        self.block.t.push(s.t_s);
        self.samples += 1;
        self.first_t.get_or_insert(s.t_s);
        self.last_t = s.t_s;
        if self.block.t.len() >= self.options.samples_per_message {
            self.write_block()?;
        }
        Ok(())
    }

    /// Records a console event at sample time `t_s`.
    pub fn write_event(&mut self, t_s: f64, e: &Event) -> Result<(), RecordError> {
        self.check_time(t_s, "an event")?;
        self.buf.clear();
        serde_json::to_writer(
            &mut self.buf,
            &TimedEvent {
                t_s,
                event: e.clone(),
            },
        )
        .map_err(|err| self.invalid(format!("the event {e:?}: {err}")))?;
        self.before(t_s)?;
        self.write_block()?;
        self.put(self.ids.events, t_s)
    }

    /// Records a procedure's message (a JSON object with `kind`) on `topic` (e.g.
    /// [`schema::IDENTIFY_TOPIC`]) at sample time `t_s`; the topic is opened on first use.
    pub fn write_procedure(
        &mut self,
        topic: &str,
        t_s: f64,
        message: &serde_json::Value,
    ) -> Result<(), RecordError> {
        self.check_time(t_s, "a procedure message")?;
        let id = match self.ids.procedures.get(topic) {
            Some(&id) => id,
            None => {
                let schema = self.ids.procedure_schema;
                let id = match self
                    .writer()
                    .add_channel(schema, topic, "json", &BTreeMap::new())
                {
                    Ok(id) => id,
                    Err(e) => return Err(self.fail(e)),
                };
                self.ids.procedures.insert(topic.to_string(), id);
                id
            }
        };
        self.buf.clear();
        let mut body = serde_json::Map::new();
        body.insert("t_s".into(), serde_json::json!(t_s));
        if let serde_json::Value::Object(m) = message {
            for (k, v) in m {
                body.insert(k.clone(), v.clone());
            }
        }
        serde_json::to_writer(&mut self.buf, &serde_json::Value::Object(body))
            .map_err(|err| self.invalid(format!("the {topic} message at t = {t_s} s: {err}")))?;
        self.before(t_s)?;
        self.write_block()?;
        self.put(id, t_s)
    }

    /// Records an analysis report at sample time `t_s` (any serialisable report).
    pub fn write_analysis<T: Serialize>(
        &mut self,
        t_s: f64,
        report: &T,
    ) -> Result<(), RecordError> {
        self.check_time(t_s, "an analysis report")?;
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, &AnalysisOut { t_s, report })
            .map_err(|err| self.invalid(format!("the analysis report at t = {t_s} s: {err}")))?;
        self.before(t_s)?;
        self.write_block()?;
        self.put(self.ids.analysis, t_s)
    }

    /// Writes the samples held, closes the open chunk and hands it to the operating system.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.live()?;
        self.write_block()?;
        let r = self.writer().flush();
        self.chunk_first_t = None;
        self.chunk_opened = Instant::now();
        r.map_err(|e| self.fail(e))
    }

    /// Closes the open chunk if it has been open a chunk period of wall-clock time (call it
    /// from a timer): a source that goes quiet (a silent rig link) still gets what it sent, and
    /// the events typed meanwhile, to disk within a period. Returns whether it closed one.
    pub fn flush_if_due(&mut self) -> Result<bool, RecordError> {
        self.flush_if_due_at(Instant::now())
    }

    /// [`Recorder::flush_if_due`] with the timer's clock reading given: closes the open chunk
    /// if at `now` it has been open a chunk period. Lets a test decide the time instead of
    /// sleeping through it.
    pub fn flush_if_due_at(&mut self, now: Instant) -> Result<bool, RecordError> {
        self.live()?;
        if self.chunk_first_t.is_some()
            && now
                .saturating_duration_since(self.chunk_opened)
                .as_secs_f64()
                >= self.options.chunk_period_s
        {
            self.flush()?;
            return Ok(true);
        }
        Ok(false)
    }

    /// Bytes handed to the output so far (whole chunks; the open chunk and the samples not
    /// yet written as a block are in memory).
    pub fn bytes_written(&self) -> u64 {
        self.written.load(Ordering::Relaxed)
    }

    /// Sample time spanned by the samples written so far, s.
    pub fn duration_s(&self) -> f64 {
        self.first_t.map_or(0.0, |f| self.last_t - f)
    }

    /// Samples written so far.
    pub fn samples_written(&self) -> u64 {
        self.samples
    }

    /// Messages written so far, all topics.
    pub fn messages_written(&self) -> u64 {
        u64::from(self.sequence)
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Whether an earlier write failed (the recording has stopped).
    pub fn has_failed(&self) -> bool {
        self.failed
    }

    /// Closes the last chunk and writes the summary and footer.
    pub fn finish(self) -> Result<(), RecordError> {
        self.finish_into().map(|_| ())
    }

    /// [`finish`](Recorder::finish), handing back the output writer.
    pub fn finish_into(mut self) -> Result<W, RecordError> {
        self.live()?;
        self.write_block()?;
        if self.pending_profile.is_some() {
            let t = self.first_t.unwrap_or(0.0);
            self.write_profile(t)?;
        }
        if let Some(json) = self.profile_json.take() {
            // A second copy of the profile outside the first chunk (`recover` uses it when
            // the first chunk is lost).
            let m = mcap::records::Metadata {
                name: schema::PROFILE_METADATA.to_string(),
                metadata: BTreeMap::from([(schema::PROFILE_METADATA_KEY.to_string(), json)]),
            };
            if let Err(e) = self.writer().write_metadata(&m) {
                return Err(self.fail(e));
            }
        }
        if let Err(e) = self.writer().finish() {
            return Err(self.fail(e));
        }
        let path = self.path.clone();
        let mcap = self.mcap.take().expect("the writer is there until finish");
        let mut inner = mcap.into_inner().inner;
        inner.flush().map_err(|source| RecordError::Io {
            path,
            what: "cannot flush the recording",
            source,
        })?;
        Ok(inner)
    }

    fn writer(&mut self) -> &mut mcap::Writer<Sink<W>> {
        self.mcap
            .as_mut()
            .expect("the writer is there until finish")
    }

    /// Before anything at sample time `t_s` joins the open chunk: closes the chunk (with the
    /// samples held) once it spans a chunk period of sample or wall-clock time.
    fn before(&mut self, t_s: f64) -> Result<(), RecordError> {
        match self.chunk_first_t {
            Some(t0)
                if t_s - t0 >= self.options.chunk_period_s
                    || self.chunk_opened.elapsed().as_secs_f64() >= self.options.chunk_period_s =>
            {
                self.flush()?;
                self.chunk_first_t = Some(t_s);
            }
            Some(_) => {}
            None => {
                self.chunk_first_t = Some(t_s);
                self.chunk_opened = Instant::now();
            }
        }
        Ok(())
    }

    /// Writes the samples held as one `/samples` message (nothing if there are none).
    fn write_block(&mut self) -> Result<(), RecordError> {
        let Some(&t0) = self.block.t.first() else {
            return Ok(());
        };
        let mut data = std::mem::take(&mut self.block_buf);
        data.clear();
        let omit = self.options.omit_derived_values && self.block.all_derived;
        serde_json::to_writer(
            &mut data,
            &SampleBlockOut {
                t_s: &self.block.t,
                counts: Columns(&self.block.counts),
                values: (!omit).then_some(Columns(&self.block.values)),
            },
        )
        .expect("a sample block serialises");
        let channel = match self.block_channel() {
            Ok(c) => c,
            Err(e) => {
                self.block_buf = data;
                return Err(e);
            }
        };
        let r = self.put_data(channel, t0, &data);
        self.block_buf = data;
        self.block.clear();
        r
    }

    /// The channel of JSON sample blocks: `/samples` itself, or with CDR samples the second
    /// `/samples` channel (opened now if needed).
    fn block_channel(&mut self) -> Result<u16, RecordError> {
        if self.options.sample_encoding != SampleEncoding::Cdr {
            return Ok(self.ids.samples);
        }
        if let Some(id) = self.ids.samples_json {
            return Ok(id);
        }
        let doc = serde_json::to_vec_pretty(&schema::sample_schema()).expect("schema serialises");
        let mut meta = BTreeMap::new();
        for (i, ch) in crate::sim::Channel::ALL.iter().enumerate() {
            meta.insert(
                format!("channel.{i}"),
                format!("{} [{}]", ch.name(), ch.unit()),
            );
        }
        let r = self
            .writer()
            .add_schema(schema::SAMPLE_BLOCK_SCHEMA, "jsonschema", &doc)
            .and_then(|s| {
                self.writer()
                    .add_channel(s, schema::SAMPLES_TOPIC, "json", &meta)
            });
        match r {
            Ok(id) => {
                self.ids.samples_json = Some(id);
                Ok(id)
            }
            Err(e) => Err(self.fail(e)),
        }
    }

    fn live(&self) -> Result<(), RecordError> {
        if self.failed {
            Err(RecordError::Stopped {
                path: self.path.clone(),
            })
        } else {
            Ok(())
        }
    }

    fn invalid(&self, what: String) -> RecordError {
        RecordError::Invalid {
            path: self.path.clone(),
            what,
        }
    }

    fn fail(&mut self, e: mcap::McapError) -> RecordError {
        self.failed = true;
        RecordError::Write {
            path: self.path.clone(),
            source: e,
        }
    }

    fn check_time(&self, t_s: f64, what: &str) -> Result<(), RecordError> {
        self.live()?;
        if !t_s.is_finite() {
            return Err(self.invalid(format!("{what} at a non-finite time ({t_s} s)")));
        }
        Ok(())
    }

    fn log_time(&mut self, t_s: f64) -> u64 {
        let zero = *self.time_zero_ns.get_or_insert_with(|| {
            let now = SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .unwrap_or(Duration::ZERO)
                .as_nanos() as i128;
            now - (t_s * 1e9).round() as i128
        });
        (zero + (t_s * 1e9).round() as i128).clamp(0, u64::MAX as i128) as u64
    }

    fn write_profile(&mut self, t_s: f64) -> Result<(), RecordError> {
        let mut body = self.pending_profile.take().expect("profile pending");
        body.t_s = t_s;
        self.log_time(t_s);
        body.time_zero_unix_ns = self.time_zero_ns.unwrap_or(0).clamp(0, u64::MAX as i128) as u64;
        let data = serde_json::to_vec(&body).expect("profile body serialises");
        self.profile_json = String::from_utf8(data.clone()).ok();
        let id = self.ids.profile;
        self.put_raw(id, t_s, &data)
    }

    /// Writes the message in `self.buf`.
    fn put(&mut self, channel: u16, t_s: f64) -> Result<(), RecordError> {
        let data = std::mem::take(&mut self.buf);
        let r = self.put_data(channel, t_s, &data);
        self.buf = data;
        r
    }

    /// Writes a message, the `/profile` message first if it is still pending.
    fn put_data(&mut self, channel: u16, t_s: f64, data: &[u8]) -> Result<(), RecordError> {
        if self.pending_profile.is_some() {
            self.write_profile(t_s)?;
        }
        self.put_raw(channel, t_s, data)
    }

    fn put_raw(&mut self, channel: u16, t_s: f64, data: &[u8]) -> Result<(), RecordError> {
        let log_time = self.log_time(t_s);
        let header = MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time,
            publish_time: log_time,
        };
        if let Err(e) = self.writer().write_to_known_channel(&header, data) {
            return Err(self.fail(e));
        }
        self.sequence = self.sequence.wrapping_add(1);
        Ok(())
    }
}

impl<W: Write> Drop for Recorder<W> {
    /// A recorder dropped without [`Recorder::finish`] still writes the samples it holds;
    /// the mcap writer then closes the file when it drops.
    fn drop(&mut self) {
        if self.mcap.is_some() && !self.failed {
            let _ = self.write_block();
        }
    }
}
