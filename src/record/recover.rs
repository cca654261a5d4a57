//! Repairing cut recordings ([`recover`]).

use super::samples::{SampleFormat, sample_times};
use super::scan::{read_file, scan};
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
