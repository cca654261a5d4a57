//! Streaming frame decoder and sequence tracking.
//!
//! [`Decoder::feed`] takes byte chunks of any size, split anywhere, and hands each complete
//! frame or counted error to a callback. Memory is bounded: the decoder owns one buffer of
//! [`MAX_ENCODED_FRAME`] bytes (allocated once) and a stack scratch buffer; a run of bytes
//! without a delimiter longer than that is dropped and counted as one oversize error. A frame is
//! passed on only if COBS decoding, the CRC, the version and its type's layout all check out.

use super::cobs::{self, CobsError};
use super::crc::crc32;
use super::protocol::{
    CRC_LEN, Frame, HEADER_LEN, MAX_ENCODED_FRAME, MAX_RAW_FRAME, PayloadError, kind, parse_checked,
};
use serde::{Deserialize, Serialize};

/// Why bytes between two delimiters were rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DecodeError {
    /// Invalid COBS stuffing (a code byte pointing past the end of the frame).
    Cobs,
    /// CRC mismatch.
    Crc { expected: u32, got: u32 },
    /// More than [`MAX_ENCODED_FRAME`] bytes without a delimiter.
    Oversize,
    /// Shorter than a header and CRC, or cut off by a link loss.
    Truncated,
    /// A valid frame of another protocol version.
    BadVersion(u8),
    /// A valid frame of a type this decoder does not know.
    UnknownKind(u8),
    /// A valid frame whose payload does not match its type.
    Malformed { kind: u8, reason: &'static str },
}

impl std::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DecodeError::Cobs => write!(f, "invalid COBS stuffing"),
            DecodeError::Crc { expected, got } => {
                write!(
                    f,
                    "CRC mismatch: frame says 0x{got:08x}, bytes give 0x{expected:08x}"
                )
            }
            DecodeError::Oversize => {
                write!(f, "more than {MAX_ENCODED_FRAME} bytes without a delimiter")
            }
            DecodeError::Truncated => write!(f, "truncated frame"),
            DecodeError::BadVersion(v) => write!(f, "{}", PayloadError::BadVersion(*v)),
            DecodeError::UnknownKind(k) => write!(f, "{}", PayloadError::UnknownKind(*k)),
            DecodeError::Malformed { kind, reason } => write!(
                f,
                "{}",
                PayloadError::Malformed {
                    kind: *kind,
                    reason
                }
            ),
        }
    }
}

/// Counters kept by a [`Decoder`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DecoderStats {
    pub bytes: u64,
    pub frames_good: u64,
    pub cobs_errors: u64,
    pub crc_errors: u64,
    pub oversize: u64,
    pub truncated: u64,
    pub bad_version: u64,
    pub unknown_kind: u64,
    pub malformed: u64,
}

impl DecoderStats {
    /// Every rejected run of bytes, whatever the reason.
    pub fn frames_bad(&self) -> u64 {
        self.cobs_errors
            + self.crc_errors
            + self.oversize
            + self.truncated
            + self.bad_version
            + self.unknown_kind
            + self.malformed
    }
}

/// The streaming decoder.
pub struct Decoder {
    buf: Vec<u8>,
    /// Bytes are being dropped until the next delimiter (the frame grew past the bound).
    discarding: bool,
    stats: DecoderStats,
}

impl Default for Decoder {
    fn default() -> Self {
        Self::new()
    }
}

impl Decoder {
    pub fn new() -> Decoder {
        Decoder {
            buf: Vec::with_capacity(MAX_ENCODED_FRAME),
            discarding: false,
            stats: DecoderStats::default(),
        }
    }

    /// An empty decoder that owns no buffer (to move a real one out and back cheaply).
    pub(crate) fn placeholder() -> Decoder {
        Decoder {
            buf: Vec::new(),
            discarding: false,
            stats: DecoderStats::default(),
        }
    }

    pub fn stats(&self) -> &DecoderStats {
        &self.stats
    }

    /// Bytes held waiting for a delimiter (never more than [`MAX_ENCODED_FRAME`]).
    pub fn buffered(&self) -> usize {
        self.buf.len()
    }

    /// Capacity of the internal buffer (allocated once, never grows).
    pub fn buffer_capacity(&self) -> usize {
        self.buf.capacity()
    }

    /// Drops a partial frame (e.g. after the link was lost); counts it as truncated if any
    /// bytes were held.
    pub fn reset(&mut self) {
        // A run being discarded was counted as oversize when it grew past the bound.
        if !self.buf.is_empty() && !self.discarding {
            self.stats.truncated += 1;
        }
        self.buf.clear();
        self.discarding = false;
    }

    /// Feeds bytes; calls `out` once per frame or error, in stream order.
    pub fn feed(&mut self, mut data: &[u8], mut out: impl FnMut(Result<Frame, DecodeError>)) {
        self.stats.bytes += data.len() as u64;
        while !data.is_empty() {
            match data.iter().position(|&b| b == 0) {
                None => {
                    // A run past the bound counts as oversize as soon as it is one, not at a
                    // delimiter that may never come (a line of noise without a 0x00).
                    let was_discarding = self.discarding;
                    self.accumulate(data);
                    if self.discarding && !was_discarding {
                        self.stats.oversize += 1;
                        out(Err(DecodeError::Oversize));
                    }
                    return;
                }
                Some(z) => {
                    let seg = &data[..z];
                    data = &data[z + 1..];
                    if self.discarding {
                        // The end of a run counted when it grew past the bound.
                        self.discarding = false;
                        self.buf.clear();
                    } else if self.buf.is_empty() {
                        if seg.len() > MAX_ENCODED_FRAME {
                            self.stats.oversize += 1;
                            out(Err(DecodeError::Oversize));
                        } else if !seg.is_empty() {
                            let r = self.decode_one(seg);
                            out(r);
                        }
                    } else {
                        if self.buf.len() + seg.len() > MAX_ENCODED_FRAME {
                            self.buf.clear();
                            self.stats.oversize += 1;
                            out(Err(DecodeError::Oversize));
                            continue;
                        }
                        let mut buf = std::mem::take(&mut self.buf);
                        buf.extend_from_slice(seg);
                        let r = self.decode_one(&buf);
                        buf.clear();
                        self.buf = buf;
                        out(r);
                    }
                }
            }
        }
    }

    /// Feeds bytes and collects the results.
    pub fn feed_collect(&mut self, data: &[u8]) -> Vec<Result<Frame, DecodeError>> {
        let mut v = Vec::new();
        self.feed(data, |r| v.push(r));
        v
    }

    fn accumulate(&mut self, data: &[u8]) {
        if self.discarding {
            return;
        }
        if self.buf.len() + data.len() > MAX_ENCODED_FRAME {
            self.buf.clear();
            self.discarding = true;
        } else {
            self.buf.extend_from_slice(data);
        }
    }

    fn decode_one(&mut self, enc: &[u8]) -> Result<Frame, DecodeError> {
        let r = decode_frame(enc);
        let s = &mut self.stats;
        match &r {
            Ok(_) => s.frames_good += 1,
            Err(DecodeError::Cobs) => s.cobs_errors += 1,
            Err(DecodeError::Crc { .. }) => s.crc_errors += 1,
            Err(DecodeError::Oversize) => s.oversize += 1,
            Err(DecodeError::Truncated) => s.truncated += 1,
            Err(DecodeError::BadVersion(_)) => s.bad_version += 1,
            Err(DecodeError::UnknownKind(_)) => s.unknown_kind += 1,
            Err(DecodeError::Malformed { .. }) => s.malformed += 1,
        }
        r
    }
}

/// Decodes one encoded frame (the bytes between two delimiters, no zero among them).
pub fn decode_frame(enc: &[u8]) -> Result<Frame, DecodeError> {
    let mut raw = [0u8; MAX_RAW_FRAME];
    let n = match cobs::decode(enc, &mut raw) {
        Ok(n) => n,
        Err(CobsError::TooLong) => return Err(DecodeError::Oversize),
        Err(_) => return Err(DecodeError::Cobs),
    };
    let raw = &raw[..n];
    if n < HEADER_LEN + CRC_LEN {
        return Err(DecodeError::Truncated);
    }
    let body = &raw[..n - CRC_LEN];
    let got = u32::from_le_bytes(raw[n - CRC_LEN..].try_into().expect("4 bytes"));
    let expected = crc32(body);
    if got != expected {
        return Err(DecodeError::Crc { expected, got });
    }
    parse_checked(raw).map_err(|e| match e {
        PayloadError::Truncated => DecodeError::Truncated,
        PayloadError::BadVersion(v) => DecodeError::BadVersion(v),
        PayloadError::UnknownKind(k) => DecodeError::UnknownKind(k),
        PayloadError::Malformed { kind, reason } => DecodeError::Malformed { kind, reason },
    })
}

/// What a sequence number says about the stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SeqVerdict {
    /// First frame seen of this type.
    First,
    /// The expected next number.
    InOrder,
    /// `n` frames of this type are missing before this one.
    Gap(u32),
    /// Already seen (or older): a repeat, to be dropped.
    Repeat,
    /// The device restarted its counter (number 0 out of turn, or a jump backwards beyond the
    /// repeat window): accepted, no loss counted.
    Restart,
}

/// Repeats are recognised this far behind the expected number; further back is a restart.
pub const REPEAT_WINDOW: u32 = 1 << 16;
/// Largest forward jump counted as a gap; beyond it the jump is a restart.
pub const MAX_GAP: u32 = 1 << 28;

/// Tracks one frame type's sequence numbers.
#[derive(Debug, Clone, Copy, Default)]
pub struct SeqTracker {
    expected: Option<u32>,
}

impl SeqTracker {
    pub fn new() -> SeqTracker {
        SeqTracker { expected: None }
    }

    /// Forgets the history (the next number is taken as `First`).
    pub fn reset(&mut self) {
        self.expected = None;
    }

    /// The next number expected, if any frame was seen.
    pub fn expected(&self) -> Option<u32> {
        self.expected
    }

    pub fn observe(&mut self, seq: u32) -> SeqVerdict {
        let Some(exp) = self.expected else {
            self.expected = Some(seq.wrapping_add(1));
            return SeqVerdict::First;
        };
        let fwd = seq.wrapping_sub(exp);
        let verdict = if fwd == 0 {
            SeqVerdict::InOrder
        } else if seq == 0 {
            SeqVerdict::Restart
        } else if fwd <= MAX_GAP {
            SeqVerdict::Gap(fwd)
        } else if exp.wrapping_sub(seq) <= REPEAT_WINDOW {
            return SeqVerdict::Repeat;
        } else {
            SeqVerdict::Restart
        };
        self.expected = Some(seq.wrapping_add(1));
        verdict
    }
}

/// Index of a device frame type's tracker in a `[SeqTracker; 4]`.
pub fn tracker_index(k: u8) -> Option<usize> {
    match k {
        kind::INFO => Some(0),
        kind::SAMPLE => Some(1),
        kind::STATUS => Some(2),
        kind::ACK => Some(3),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sequence_verdicts() {
        let mut t = SeqTracker::new();
        assert_eq!(t.observe(5), SeqVerdict::First);
        assert_eq!(t.observe(6), SeqVerdict::InOrder);
        assert_eq!(t.observe(9), SeqVerdict::Gap(2));
        assert_eq!(t.observe(9), SeqVerdict::Repeat);
        assert_eq!(t.observe(7), SeqVerdict::Repeat);
        assert_eq!(t.observe(10), SeqVerdict::InOrder);
        assert_eq!(t.observe(0), SeqVerdict::Restart);
        assert_eq!(t.observe(1), SeqVerdict::InOrder);
        let mut w = SeqTracker::new();
        w.observe(u32::MAX);
        assert_eq!(w.observe(0), SeqVerdict::InOrder);
        assert_eq!(w.observe(3), SeqVerdict::Gap(2));
        let mut r = SeqTracker::new();
        r.observe(1_000_000);
        assert_eq!(r.observe(17), SeqVerdict::Restart);
    }
}
