//! The raw scanner: walks a file's top-level MCAP records by their length fields, without
//! trusting any of them beyond the bytes that are there, and says where a file stops early.

use super::RecordError;
use mcap::records::op;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::ops::Range;
use std::path::Path;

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

/// A top-level record of the data section.
#[derive(Debug, Clone)]
pub(super) struct Raw {
    pub(super) offset: usize,
    pub(super) index: u64,
    pub(super) op: u8,
    pub(super) body: Range<usize>,
}

pub(super) struct Scan {
    pub(super) records: Vec<Raw>,
    pub(super) truncation: Option<Truncation>,
    /// The data end record was reached (only the summary may be missing).
    pub(super) data_whole: bool,
    /// Damaged stretches skipped to the next plausible record (only when resynchronising).
    pub(super) skipped: Vec<Skipped>,
}

/// A damaged stretch of a file that [`scan`] skipped (see [`Resync`]).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Skipped {
    /// First byte skipped.
    pub from_byte: u64,
    /// First byte after the stretch: the next plausible record, or the end of the file.
    pub to_byte: u64,
    /// What was wrong at `from_byte`.
    pub reason: String,
}

/// What [`scan`] does at damage (a record that cannot be one, a length past the data end of
/// a finished file).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Resync {
    /// Stop with [`RecordError::Damaged`] (readers: the file is refused, naming the offset).
    Refuse,
    /// Skip to the next plausible record and go on (`recover`).
    Skip,
}

/// The largest chunk, uncompressed, and so the largest record inside one, a reader accepts:
/// twice the writer's chunk size bound (64 MiB). Every length read from a file is checked
/// against this or against the bytes that are there before anything is allocated for it.
pub const MAX_CHUNK_BYTES: u64 = 128 << 20;

pub(super) fn bad(
    path: &Path,
    place: impl Into<String>,
    message: impl Into<String>,
) -> RecordError {
    RecordError::BadData {
        path: path.to_path_buf(),
        place: place.into(),
        message: message.into(),
    }
}

pub(super) fn op_name(op: u8) -> &'static str {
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

/// Whether `op` may stand at the top level of a data section (after the header).
fn data_op(op: u8) -> bool {
    matches!(
        op,
        op::SCHEMA
            | op::CHANNEL
            | op::MESSAGE
            | op::CHUNK
            | op::MESSAGE_INDEX
            | op::ATTACHMENT
            | op::METADATA
            | op::DATA_END
    ) || op >= 0x80
}

fn le_u64(b: &[u8]) -> u64 {
    u64::from_le_bytes(b[..8].try_into().expect("8 bytes"))
}

fn le_u32(b: &[u8]) -> u32 {
    u32::from_le_bytes(b[..4].try_into().expect("4 bytes"))
}

/// Whether a chunk record's body is laid out as the writer lays it out: a known compression,
/// a compressed size that fills the record exactly, an uncompressed size within
/// [`MAX_CHUNK_BYTES`], start time before end time.
fn plausible_chunk(body: &[u8]) -> Result<(), String> {
    if body.len() < 40 {
        return Err(format!(
            "a chunk record of {} bytes cannot hold a chunk header",
            body.len()
        ));
    }
    let clen = le_u32(&body[28..]) as usize;
    if clen > 16 || 40 + clen > body.len() {
        return Err(format!("the chunk's compression name claims {clen} bytes"));
    }
    let compression = &body[32..32 + clen];
    if !matches!(compression, b"" | b"zstd" | b"lz4") {
        return Err(format!(
            "the chunk's compression `{}` is not one MCAP knows",
            String::from_utf8_lossy(compression)
        ));
    }
    let compressed = le_u64(&body[32 + clen..]);
    let room = (body.len() - 40 - clen) as u64;
    if compressed != room {
        return Err(format!(
            "the chunk claims {compressed} compressed bytes where its record holds {room}"
        ));
    }
    let uncompressed = le_u64(&body[16..]);
    if uncompressed > MAX_CHUNK_BYTES {
        return Err(format!(
            "the chunk claims {uncompressed} bytes uncompressed, more than the \
             {MAX_CHUNK_BYTES} a chunk may hold"
        ));
    }
    if le_u64(body) > le_u64(&body[8..]) {
        return Err("the chunk's first message time is after its last".into());
    }
    Ok(())
}

/// Whether a plausible data-section record starts at `pos` (and ends by `end`): used to find
/// where the records go on after damage.
fn plausible_at(buf: &[u8], pos: usize, end: usize) -> bool {
    if pos + 9 > end {
        return false;
    }
    let op = buf[pos];
    if !data_op(op) || op >= 0x80 {
        return false;
    }
    let rlen = le_u64(&buf[pos + 1..]);
    if rlen > (end - pos - 9) as u64 {
        return false;
    }
    let body = &buf[pos + 9..pos + 9 + rlen as usize];
    match op {
        op::CHUNK => plausible_chunk(body).is_ok(),
        op::MESSAGE_INDEX => {
            body.len() >= 6 && {
                let n = le_u32(&body[2..]) as usize;
                n.is_multiple_of(16) && 6 + n == body.len()
            }
        }
        op::DATA_END => body.len() == 4,
        _ => mcap::parse_record(op, body).is_ok(),
    }
}

/// The first offset from `from` on where a plausible record starts, or `end`.
fn next_plausible(buf: &[u8], from: usize, end: usize) -> usize {
    (from..end)
        .find(|&p| plausible_at(buf, p, end))
        .unwrap_or(end)
}

/// What a file's footer says about where its data section ends.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Footer {
    /// No footer and end magic: the file was cut.
    Missing,
    /// A footer that agrees with the file: the data section ends at this offset (the
    /// summary's start, or the footer's when there is no summary).
    DataEnd(usize),
    /// A footer and end magic that do not agree with the bytes before them (a damaged
    /// summary offset, a file with another appended): neither it nor the summary is trusted.
    Bad(String),
}

const FOOTER_RECORD: usize = 1 + 8 + 8 + 8 + 4;
/// A data end record: opcode, length 4, a CRC.
const DATA_END_RECORD: usize = 1 + 8 + 4;

/// Whether `op` may stand in a summary section.
fn summary_op(op: u8) -> bool {
    matches!(
        op,
        op::SCHEMA
            | op::CHANNEL
            | op::CHUNK_INDEX
            | op::ATTACHMENT_INDEX
            | op::STATISTICS
            | op::METADATA_INDEX
            | op::SUMMARY_OFFSET
    )
}

/// Reads and checks the footer: its summary offset must follow a data end record, and the
/// summary section it starts must be summary records filling it exactly up to the footer.
fn footer(buf: &[u8]) -> Footer {
    let magic = mcap::MAGIC.len();
    let len = buf.len();
    if len < 2 * magic + FOOTER_RECORD || buf.get(len - magic..) != Some(mcap::MAGIC) {
        return Footer::Missing;
    }
    let footer_at = len - magic - FOOTER_RECORD;
    let Ok(f) = mcap::read::footer(buf) else {
        return Footer::Bad(format!(
            "the file ends with the MCAP magic but no footer record at byte {footer_at}"
        ));
    };
    let summary_at = match f.summary_start {
        0 => footer_at,
        s => match usize::try_from(s) {
            Ok(s) if s >= magic + DATA_END_RECORD && s <= footer_at => s,
            _ => {
                return Footer::Bad(format!(
                    "the footer's summary offset {s} lies outside the file's {footer_at} bytes \
                     before the footer"
                ));
            }
        },
    };
    let data_end_ok = summary_at >= magic + DATA_END_RECORD
        && buf.get(summary_at - DATA_END_RECORD) == Some(&op::DATA_END)
        && buf
            .get(summary_at - DATA_END_RECORD + 1..summary_at - 4)
            .is_some_and(|l| le_u64(l) == 4);
    if !data_end_ok {
        return Footer::Bad(format!(
            "the footer's summary offset {} does not follow a data end record",
            f.summary_start
        ));
    }
    let mut pos = summary_at;
    while pos < footer_at {
        let Some(head) = buf.get(pos..pos + 9).filter(|_| pos + 9 <= footer_at) else {
            return Footer::Bad(format!(
                "the summary section ends in {} stray bytes at byte {pos}",
                footer_at - pos
            ));
        };
        let (rop, rlen) = (head[0], le_u64(&head[1..]));
        if !summary_op(rop) {
            return Footer::Bad(format!(
                "the summary section holds opcode {rop:#04x} ({}) at byte {pos}, which cannot \
                 stand there (a file with another appended?)",
                op_name(rop)
            ));
        }
        if rlen > (footer_at - pos - 9) as u64 {
            return Footer::Bad(format!(
                "the {} record at byte {pos} of the summary claims {rlen} bytes, past the \
                 footer at byte {footer_at}",
                op_name(rop)
            ));
        }
        pos += 9 + rlen as usize;
    }
    let offsets = f.summary_offset_start;
    if offsets != 0 && (offsets < summary_at as u64 || offsets >= footer_at as u64) {
        return Footer::Bad(format!(
            "the footer's summary offset section start {offsets} lies outside the summary \
             (bytes {summary_at} to {footer_at})"
        ));
    }
    Footer::DataEnd(summary_at)
}

/// Where the data section of a finished file ends (the summary's start, or the footer's), if
/// the file ends with a footer that agrees with it.
fn data_section_end(buf: &[u8]) -> Option<usize> {
    match footer(buf) {
        Footer::DataEnd(end) => Some(end),
        Footer::Missing | Footer::Bad(_) => None,
    }
}

/// The top-level records of a finished file's summary section (schemas, channels, indexes,
/// statistics), each within the section; empty for a file without a summary.
pub(super) fn summary_records(buf: &[u8]) -> Vec<Raw> {
    let Some(start) = data_section_end(buf) else {
        return Vec::new();
    };
    let end = buf.len() - mcap::MAGIC.len() - FOOTER_RECORD;
    let mut pos = start;
    let mut out = Vec::new();
    while pos + 9 <= end {
        let rlen = le_u64(&buf[pos + 1..]);
        if rlen > (end - pos - 9) as u64 {
            break;
        }
        let body = pos + 9..pos + 9 + rlen as usize;
        out.push(Raw {
            offset: pos,
            index: out.len() as u64,
            op: buf[pos],
            body: body.clone(),
        });
        pos = body.end;
    }
    out
}

/// Walks the top-level records up to the data end record. A record cut short by the end of
/// the file ends the walk (a truncation); damage (an opcode that is no data record, a length
/// past the data section of a finished file, a chunk header that does not add up) is refused
/// or skipped to the next plausible record, as `resync` says.
pub(super) fn scan(path: &Path, buf: &[u8], resync: Resync) -> Result<Scan, RecordError> {
    let len = buf.len();
    if len < mcap::MAGIC.len() || &buf[..mcap::MAGIC.len()] != mcap::MAGIC {
        return Err(bad(
            path,
            "byte 0",
            "not an MCAP file (the MCAP magic bytes are missing)",
        ));
    }
    let footer = footer(buf);
    let data_end = match &footer {
        Footer::DataEnd(end) => Some(*end),
        Footer::Missing | Footer::Bad(_) => None,
    };
    let end = data_end.unwrap_or(len);
    let mut pos = mcap::MAGIC.len();
    let mut index = 0u64;
    let mut records = Vec::new();
    let mut skipped = Vec::new();
    let cut = |pos: usize, index: u64, reason: String| Truncation {
        at_byte: pos as u64,
        file_bytes: len as u64,
        record: index,
        reason,
    };
    loop {
        if pos >= end {
            let reason = if data_end.is_some() {
                "the data section ends before its data end record"
            } else {
                "the file ends before its data end record"
            };
            let t = cut(pos, index, reason.into());
            return Ok(Scan {
                records,
                truncation: Some(t),
                data_whole: false,
                skipped,
            });
        }
        if end - pos < 9 && data_end.is_none() {
            let t = cut(pos, index, "a record header is cut short".into());
            return Ok(Scan {
                records,
                truncation: Some(t),
                data_whole: false,
                skipped,
            });
        }
        let (op, rlen) = if end - pos >= 9 {
            (buf[pos], le_u64(&buf[pos + 1..]))
        } else {
            (0, 0)
        };
        let avail = (end - pos).saturating_sub(9) as u64;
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
        let damage = if end - pos < 9 {
            Some(format!(
                "{} bytes before the summary are no record",
                end - pos
            ))
        } else if index > 0 && !data_op(op) {
            Some(format!(
                "opcode {op:#04x} ({}) cannot stand in the data section",
                op_name(op)
            ))
        } else if rlen > avail && data_end.is_some() {
            Some(format!(
                "the {} record claims {rlen} bytes, past the end of the data section at \
                 byte {end}",
                op_name(op)
            ))
        } else if rlen > avail {
            // No footer: the file was cut here, unless records go on further (damage).
            match resync {
                Resync::Skip if next_plausible(buf, pos + 1, end) < end => Some(format!(
                    "the {} record claims {rlen} bytes, more than the {avail} left in the file",
                    op_name(op)
                )),
                _ => {
                    let t = cut(
                        pos,
                        index,
                        format!(
                            "the {} record is cut short ({avail} of its {rlen} bytes are there)",
                            op_name(op)
                        ),
                    );
                    return Ok(Scan {
                        records,
                        truncation: Some(t),
                        data_whole: false,
                        skipped,
                    });
                }
            }
        } else if op == op::CHUNK {
            plausible_chunk(&buf[pos + 9..pos + 9 + rlen as usize]).err()
        } else {
            None
        };
        if let Some(reason) = damage {
            match resync {
                Resync::Refuse => {
                    return Err(RecordError::Damaged {
                        path: path.to_path_buf(),
                        at_byte: pos as u64,
                        place: format!("record #{index}"),
                        message: reason,
                    });
                }
                Resync::Skip => {
                    let to = next_plausible(buf, pos + 1, end);
                    skipped.push(Skipped {
                        from_byte: pos as u64,
                        to_byte: to as u64,
                        reason,
                    });
                    pos = to;
                    index += 1;
                    continue;
                }
            }
        }
        let body = pos + 9..pos + 9 + rlen as usize;
        let next = body.end;
        if op == op::DATA_END {
            // The summary and the footer follow; a file that ends with the magic is whole.
            let truncation = match (&footer, data_end) {
                // The footer says where the data ends: it must end here.
                (_, Some(e)) if e != next => Some(cut(
                    next,
                    index + 1,
                    format!(
                        "the data end record ends at byte {next} but the footer puts the \
                         summary at byte {e}"
                    ),
                )),
                (_, Some(_)) => None,
                (Footer::Bad(why), None) => Some(cut(
                    next,
                    index + 1,
                    format!("{why}; the footer and summary are not trusted"),
                )),
                _ => Some(cut(
                    next,
                    index + 1,
                    "the summary or footer after the data is missing or cut".into(),
                )),
            };
            return Ok(Scan {
                records,
                truncation,
                data_whole: true,
                skipped,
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

/// The records inside a chunk, read with every length bounded: the chunk's uncompressed size
/// is checked against [`MAX_CHUNK_BYTES`] and no record inside may claim more than that size,
/// so a damaged length fails with an error instead of an allocation of whatever it says. The
/// chunk is decompressed and its CRC checked before the first record comes out.
pub(super) struct ChunkRecords<'a> {
    reader: mcap::sans_io::LinearReader,
    /// The chunk record's bytes not yet handed to the reader.
    rest: &'a [u8],
    done: bool,
}

impl<'a> ChunkRecords<'a> {
    /// `buf` is the file, `raw` a chunk record in it.
    pub(super) fn new(buf: &'a [u8], raw: &Raw) -> Result<ChunkRecords<'a>, String> {
        let body = &buf[raw.body.clone()];
        plausible_chunk(body)?;
        let uncompressed = le_u64(&body[16..]);
        // Room for the compressed input a decoder buffers too (it may exceed the output).
        let limit = (uncompressed + (1 << 20)).min(MAX_CHUNK_BYTES) as usize;
        let options = mcap::sans_io::LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_skip_end_magic(true)
            // The whole chunk is checked against its CRC before any record of it is handed
            // out: damage is reported as damage, not as a bad message inside.
            .with_prevalidate_chunk_crcs(true)
            .with_record_length_limit(limit);
        Ok(ChunkRecords {
            reader: mcap::sans_io::LinearReader::new_with_options(options),
            rest: &buf[raw.offset..raw.body.end],
            done: false,
        })
    }
}

impl Iterator for ChunkRecords<'_> {
    type Item = Result<mcap::records::Record<'static>, mcap::McapError>;

    fn next(&mut self) -> Option<Self::Item> {
        use mcap::sans_io::LinearReadEvent;
        if self.done {
            return None;
        }
        loop {
            match self.reader.next_event()? {
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let n = need.min(self.rest.len());
                    self.reader.insert(n).copy_from_slice(&self.rest[..n]);
                    self.reader.notify_read(n);
                    self.rest = &self.rest[n..];
                }
                Ok(LinearReadEvent::Record { data, opcode }) => {
                    let r = mcap::parse_record(opcode, data).map(|r| r.into_owned());
                    if r.is_err() {
                        self.done = true;
                    }
                    return Some(r);
                }
                Err(e) => {
                    self.done = true;
                    return Some(Err(e));
                }
            }
        }
    }
}

pub(super) fn read_file(path: &Path) -> Result<Vec<u8>, RecordError> {
    std::fs::read(path).map_err(|source| RecordError::Io {
        path: path.to_path_buf(),
        what: "cannot read the recording",
        source,
    })
}
