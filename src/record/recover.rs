//! Repairing cut recordings ([`recover`]).

use super::output::OutputFile;
use super::samples::{SampleFormat, sample_times};
use super::scan::{ChunkRecords, Resync, Skipped, op_name, read_file, scan, summary_records};
use super::schema;
use super::{RecordError, Truncation};
use mcap::records::Record;
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
use std::collections::{BTreeMap, HashMap};
use std::io::{BufWriter, Write};
use std::path::Path;
use std::sync::Arc;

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
    /// What was skipped, in file order: damaged stretches (the scan went on at the next
    /// plausible record) and dropped chunks, each with its byte range and why.
    pub skipped: Vec<Skipped>,
    pub input_bytes: u64,
    /// Bytes of the input's data section that could not be recovered (the cut record, bad
    /// chunks, damaged stretches, anything after the last whole record).
    pub bytes_dropped: u64,
    pub output_bytes: u64,
}

/// Rebuilds a whole recording from one that was cut short (writer killed mid-chunk, disk
/// full: no summary or footer) or damaged: copies every whole, readable chunk and message to
/// `output` and writes a proper summary. Damage does not end the copy: the scan goes on at the
/// next plausible record, and [`RecoverReport::skipped`] says what was left out. `output`
/// must differ from `input` and must not exist ([`recover_to`] can replace it).
pub fn recover(input: &Path, output: &Path) -> Result<RecoverReport, RecordError> {
    recover_to(input, output, false)
}

/// [`recover`]; with `replace` an existing `output` is replaced, through a temporary file
/// beside it renamed over it only once the recovered file is complete. Recovering nothing
/// (no message could be read) is an error and writes no file.
pub fn recover_to(
    input: &Path,
    output: &Path,
    replace: bool,
) -> Result<RecoverReport, RecordError> {
    if let (Ok(a), Ok(b)) = (input.canonicalize(), output.canonicalize())
        && a == b
    {
        return Err(RecordError::Invalid {
            path: output.to_path_buf(),
            what: "the recovered file over its input (choose another output)".into(),
        });
    }
    let data = read_file(input)?;
    let scan = scan(input, &data, Resync::Skip)?;
    let mut target = OutputFile::plan(output, replace)?;
    let out_err = |source| RecordError::Write {
        path: output.to_path_buf(),
        source,
    };
    let file = target.create()?;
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
        input_was_complete: scan.truncation.is_none() && scan.skipped.is_empty(),
        truncation: scan.truncation.clone(),
        messages_recovered: 0,
        messages_per_topic: BTreeMap::new(),
        samples_recovered: 0,
        last_sample_t_s: None,
        chunks_recovered: 0,
        chunks_dropped: 0,
        skipped: Vec::new(),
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
            .map_or(mcap::MAGIC.len(), |r| r.body.end)
            .max(scan.skipped.last().map_or(0, |s| s.to_byte as usize));
        report.bytes_dropped += (data.len() - kept_to.min(data.len())) as u64;
    }
    report.bytes_dropped += scan
        .skipped
        .iter()
        .map(|s| s.to_byte - s.from_byte)
        .sum::<u64>();
    // Damaged stretches and dropped chunks, merged in file order below.
    let mut skipped: Vec<Skipped> = scan.skipped.clone();

    let mut acc = Accumulator::default();
    // The summary repeats every schema and channel: messages whose definitions were in a
    // damaged chunk can still be placed.
    for raw in summary_records(&data) {
        if let Ok(r @ (Record::Schema { .. } | Record::Channel(_))) =
            mcap::parse_record(raw.op, &data[raw.body.clone()])
        {
            acc.learn(r);
        }
    }
    let mut last_sample: Option<f64> = None;
    for raw in &scan.records {
        let body = &data[raw.body.clone()];
        let drop = |report: &mut RecoverReport, skipped: &mut Vec<Skipped>, reason: String| {
            report.bytes_dropped += (raw.body.end - raw.offset) as u64;
            skipped.push(Skipped {
                from_byte: raw.offset as u64,
                to_byte: raw.body.end as u64,
                reason,
            });
        };
        let record = match mcap::parse_record(raw.op, body) {
            Ok(r) => r,
            Err(e) => {
                drop(
                    &mut report,
                    &mut skipped,
                    format!("bad {} record: {e}", op_name(raw.op)),
                );
                continue;
            }
        };
        match record {
            Record::Chunk { .. } => {
                // Read the chunk whole first: a chunk with a bad CRC is dropped whole.
                let records: Result<Vec<Record<'static>>, String> = ChunkRecords::new(&data, raw)
                    .and_then(|r| r.collect::<Result<_, _>>().map_err(|e| e.to_string()));
                let records = match records {
                    Ok(r) => r,
                    Err(e) => {
                        report.chunks_dropped += 1;
                        drop(&mut report, &mut skipped, format!("unreadable chunk: {e}"));
                        continue;
                    }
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
    skipped.sort_by_key(|s| s.from_byte);
    report.skipped = skipped;
    if report.messages_recovered == 0 {
        drop(out);
        target.discard();
        let reason = match (report.skipped.first(), &report.truncation) {
            (Some(s), _) => format!("damaged at byte {}: {}", s.from_byte, s.reason),
            (None, Some(t)) => t.to_string(),
            (None, None) => "the recording holds no messages".into(),
        };
        return Err(RecordError::NothingRecovered {
            path: input.to_path_buf(),
            reason,
        });
    }
    out.finish().map_err(out_err)?;
    let mut sink = out.into_inner();
    sink.inner.flush().map_err(|source| RecordError::Io {
        path: output.to_path_buf(),
        what: "cannot write the recovered file",
        source,
    })?;
    drop(sink);
    target.commit()?;
    report.output_bytes = std::fs::metadata(output).map_or(0, |m| m.len());
    report.last_sample_t_s = last_sample;
    Ok(report)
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
    /// Learns a schema or channel (nothing is written until a message uses it).
    fn learn(&mut self, record: Record<'_>) {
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
            _ => {}
        }
    }

    fn copy<W: Write + std::io::Seek>(
        &mut self,
        record: Record<'_>,
        out: &mut mcap::Writer<W>,
        report: &mut RecoverReport,
        last_sample: &mut Option<f64>,
    ) -> Result<(), mcap::McapError> {
        match record {
            r @ (Record::Schema { .. } | Record::Channel(_)) => self.learn(r),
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
