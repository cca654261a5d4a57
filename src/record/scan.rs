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
}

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

/// Walks the top-level records up to the data end record, stopping at the first cut one.
pub(super) fn scan(path: &Path, buf: &[u8]) -> Result<Scan, RecordError> {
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

pub(super) fn read_file(path: &Path) -> Result<Vec<u8>, RecordError> {
    std::fs::read(path).map_err(|source| RecordError::Io {
        path: path.to_path_buf(),
        what: "cannot read the recording",
        source,
    })
}
