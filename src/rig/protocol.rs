//! The flutterlab rig protocol, version 1 (docs/PROTOCOL.md is the specification).
//!
//! On the wire every frame is `COBS(raw) 0x00`, where
//! `raw = version:u8 type:u8 seq:u32le payload crc32:u32le` and the CRC-32/ISO-HDLC covers
//! everything before it. All multi-byte fields are little-endian. The device numbers its frames
//! with one counter per frame type, starting at 0 after power-up; the console numbers its
//! commands with its own counter and the device echoes that number in the acknowledgement.

use super::cobs;
use super::crc::crc32;
pub use crate::model::Axis;
use serde::{Deserialize, Serialize};

/// Protocol version carried in byte 0 of every frame.
pub const PROTOCOL_VERSION: u8 = 1;
/// Most channels a device may declare or a sample frame may carry.
pub const MAX_CHANNELS: usize = 16;
/// Longest channel name, bytes of UTF-8.
pub const MAX_NAME_LEN: usize = 32;
/// Longest unit string, bytes of UTF-8.
pub const MAX_UNIT_LEN: usize = 16;
/// Header bytes before the payload: version, type, sequence number.
pub const HEADER_LEN: usize = 6;
/// CRC bytes after the payload.
pub const CRC_LEN: usize = 4;
/// Largest payload of any frame type (a device-info frame with the most and longest channels).
pub const MAX_PAYLOAD_LEN: usize =
    INFO_FIXED_LEN + MAX_CHANNELS * (1 + MAX_NAME_LEN + 1 + MAX_UNIT_LEN + 16);
/// Largest raw (decoded) frame.
pub const MAX_RAW_FRAME: usize = HEADER_LEN + MAX_PAYLOAD_LEN + CRC_LEN;
/// Largest encoded frame between two delimiters; anything longer is rejected unread.
pub const MAX_ENCODED_FRAME: usize = cobs::max_encoded_len(MAX_RAW_FRAME);
/// Highest sample rate a device may be asked for, Hz.
pub const MAX_SAMPLE_RATE_HZ: f64 = 2000.0;

const INFO_FIXED_LEN: usize = 3 + 4 + 1;

/// Frame type codes (byte 1 of a raw frame).
pub mod kind {
    pub const INFO: u8 = 0x01;
    pub const SAMPLE: u8 = 0x02;
    pub const STATUS: u8 = 0x03;
    pub const ACK: u8 = 0x04;
    pub const START: u8 = 0x10;
    pub const STOP: u8 = 0x11;
    pub const SET_RATE: u8 = 0x12;
    pub const TARE: u8 = 0x13;
    pub const ZERO_ENCODERS: u8 = 0x14;
    pub const REQUEST_INFO: u8 = 0x15;
    pub const PPDS_GUST: u8 = 0x16;
    pub const PPDS_FREQUENCY: u8 = 0x17;
    pub const PPDS_AMPLITUDE: u8 = 0x18;
    pub const TUNNEL_SPEED: u8 = 0x19;
    pub const KICK: u8 = 0x1a;
    pub const FLAP: u8 = 0x1b;
}

/// Highest PPDS gust frequency a device may be asked for, millihertz (the vane's pitch servo
/// goes to 10 Hz).
pub const MAX_PPDS_FREQUENCY_MHZ: u32 = 10_000;
/// Largest PPDS gust amplitude a device may be asked for, millidegrees of gust angle (20 deg).
pub const MAX_PPDS_AMPLITUDE_MDEG: u32 = 20_000;

/// Highest tunnel speed set point a device may be asked for, mm/s (60 m/s).
pub const MAX_TUNNEL_SPEED_MM_S: u32 = 60_000;

/// Largest flap command the protocol carries, microradians (30 deg either way; the device
/// clamps to its own deflection limit).
pub const MAX_FLAP_URAD: i32 = 523_599;

/// The device watchdog: a non-zero flap command not renewed for this long returns the flap
/// to centre at the servo's rate limit (docs/PROTOCOL.md, `flap`).
pub const FLAP_WATCHDOG_MS: u64 = 50;

/// Status flag bits (byte 0 of the status payload).
pub mod status_bit {
    pub const PLUNGE_LOCKED: u8 = 1 << 0;
    pub const PITCH_LOCKED: u8 = 1 << 1;
    pub const STREAMING: u8 = 1 << 2;
    /// The device takes `tunnel-speed` (it passes it to the tunnel's fan controller).
    pub const TAKES_TUNNEL_SPEED: u8 = 1 << 3;
    /// The device takes `kick` (a kicker is fitted).
    pub const TAKES_KICK: u8 = 1 << 4;
    /// The device has a flap and takes `flap` commands (its servo and encoder are fitted).
    pub const HAS_FLAP: u8 = 1 << 5;
    /// The flap watchdog fired (no `flap` command for [`super::FLAP_WATCHDOG_MS`] while a
    /// non-zero command was held: the flap was sent to centre); cleared by the next `flap`
    /// command.
    pub const WATCHDOG: u8 = 1 << 6;
}

/// One channel as the device describes it.
pub use crate::sim::channels::ChannelInfo;

/// The device-info frame: what the device is and what it measures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DeviceInfo {
    /// Firmware version, major.minor.patch.
    pub firmware: [u8; 3],
    /// Current sample rate, millihertz.
    pub sample_rate_mhz: u32,
    pub channels: Vec<ChannelInfo>,
}

impl DeviceInfo {
    pub fn sample_rate_hz(&self) -> f64 {
        self.sample_rate_mhz as f64 / 1000.0
    }
    pub fn firmware_string(&self) -> String {
        format!(
            "{}.{}.{}",
            self.firmware[0], self.firmware[1], self.firmware[2]
        )
    }
}

/// A sample frame: the device's time stamp and the raw counts of its channels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RawSample {
    /// Device time since power-up, microseconds.
    pub timestamp_us: u64,
    /// Number of channels carried (1..=MAX_CHANNELS).
    pub n_channels: u8,
    /// Counts; entries past `n_channels` are zero.
    pub counts: [i32; MAX_CHANNELS],
}

impl RawSample {
    pub fn new(timestamp_us: u64, counts: &[i32]) -> RawSample {
        assert!(
            !counts.is_empty() && counts.len() <= MAX_CHANNELS,
            "a sample carries 1 to {MAX_CHANNELS} channels, got {}",
            counts.len()
        );
        let mut c = [0; MAX_CHANNELS];
        c[..counts.len()].copy_from_slice(counts);
        RawSample {
            timestamp_us,
            n_channels: counts.len() as u8,
            counts: c,
        }
    }
    pub fn counts(&self) -> &[i32] {
        &self.counts[..self.n_channels as usize]
    }
}

/// The status frame: locks, what the device takes, and sensor faults.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RigStatus {
    pub plunge_locked: bool,
    pub pitch_locked: bool,
    /// The device is streaming sample frames.
    pub streaming: bool,
    /// The device takes `tunnel-speed` (flags bit 3): it sets the tunnel's fan.
    #[serde(default)]
    pub takes_tunnel_speed: bool,
    /// The device takes `kick` (flags bit 4): a kicker is fitted.
    #[serde(default)]
    pub takes_kick: bool,
    /// The device has a flap and takes `flap` commands (flags bit 5).
    #[serde(default)]
    pub has_flap: bool,
    /// The device's flap watchdog fired and has not been cleared by a new `flap` command
    /// (flags bit 6).
    #[serde(default)]
    pub watchdog: bool,
    /// Bit `i` set: channel `i` has a sensor fault (open circuit, out of range, ...).
    pub sensor_faults: u16,
}

impl RigStatus {
    pub fn fault(&self, channel: usize) -> bool {
        channel < 16 && self.sensor_faults & (1 << channel) != 0
    }
}

/// A command from the console to the device.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Command {
    /// Start streaming sample frames.
    Start,
    /// Stop streaming.
    Stop,
    /// Set the sample rate, millihertz (1 Hz to 2 kHz).
    SetRate { millihertz: u32 },
    /// Tare the balance: the current balance readings become zero.
    Tare,
    /// Zero the encoders: the current plunge and pitch become zero.
    ZeroEncoders,
    /// Ask for a device-info frame.
    RequestInfo,
    /// The upstream pitching vane (PPDS, the gust generator) on or off: a harmonic gust of the
    /// set frequency and amplitude.
    PpdsGust { on: bool },
    /// The PPDS gust frequency, millihertz (1 mHz to 10 Hz).
    PpdsFrequency { millihertz: u32 },
    /// The PPDS gust amplitude: the gust angle at the section (what the sniffer reads),
    /// millidegrees (0 to 20 deg); the PPDS controller sets its vane's pitch for it.
    PpdsAmplitude { millidegrees: u32 },
    /// The tunnel speed set point, mm/s (0 to 60000); the device passes it to the fan
    /// controller.
    TunnelSpeed { mm_per_s: u32 },
    /// Displace an axis and release it at rest: plunge in micrometres (down positive), pitch
    /// in microradians (nose up positive); 0 brings the axis to rest at zero.
    Kick { axis: Axis, size: i32 },
    /// The trailing-edge flap's command, microradians (trailing edge down positive), held
    /// by the device until the next one; a device without a flap refuses it.
    Flap { microradians: i32 },
}

impl Command {
    /// `SetRate` for a rate in Hz; `None` outside 1 Hz..=2 kHz or not finite.
    pub fn set_rate_hz(hz: f64) -> Option<Command> {
        if hz.is_finite() && (1.0..=MAX_SAMPLE_RATE_HZ).contains(&hz) {
            Some(Command::SetRate {
                millihertz: (hz * 1000.0).round() as u32,
            })
        } else {
            None
        }
    }
    /// `PpdsFrequency` for a frequency in Hz; `None` outside (0, 10 Hz] or not finite.
    pub fn ppds_frequency_hz(hz: f64) -> Option<Command> {
        let mhz = (hz * 1000.0).round();
        (hz.is_finite() && (1.0..=MAX_PPDS_FREQUENCY_MHZ as f64).contains(&mhz)).then_some(
            Command::PpdsFrequency {
                millihertz: mhz as u32,
            },
        )
    }

    /// `PpdsAmplitude` for an amplitude in degrees; `None` outside [0, 20 deg] or not finite.
    pub fn ppds_amplitude_deg(deg: f64) -> Option<Command> {
        let mdeg = (deg * 1000.0).round();
        (deg.is_finite() && (0.0..=MAX_PPDS_AMPLITUDE_MDEG as f64).contains(&mdeg)).then_some(
            Command::PpdsAmplitude {
                millidegrees: mdeg as u32,
            },
        )
    }

    /// `TunnelSpeed` for a speed in m/s; `None` outside 0..=60 m/s or not finite.
    pub fn tunnel_speed_m_s(u: f64) -> Option<Command> {
        let mm = (u * 1000.0).round();
        (u.is_finite() && (0.0..=MAX_TUNNEL_SPEED_MM_S as f64).contains(&mm)).then_some(
            Command::TunnelSpeed {
                mm_per_s: mm as u32,
            },
        )
    }

    /// `Kick` for a displacement in m (plunge) or rad (pitch), in micrometres or microradians;
    /// `None` when not finite or beyond what an i32 holds.
    pub fn kick_si(axis: Axis, size: f64) -> Option<Command> {
        let micro = (size * 1e6).round();
        (size.is_finite() && micro.abs() <= i32::MAX as f64).then_some(Command::Kick {
            axis,
            size: micro as i32,
        })
    }

    /// `Flap` for a command in rad; `None` when not finite or beyond +-[`MAX_FLAP_URAD`].
    pub fn flap_rad(rad: f64) -> Option<Command> {
        let micro = (rad * 1e6).round();
        (rad.is_finite() && micro.abs() <= MAX_FLAP_URAD as f64).then_some(Command::Flap {
            microradians: micro as i32,
        })
    }

    pub fn kind(&self) -> u8 {
        match self {
            Command::Start => kind::START,
            Command::Stop => kind::STOP,
            Command::SetRate { .. } => kind::SET_RATE,
            Command::Tare => kind::TARE,
            Command::ZeroEncoders => kind::ZERO_ENCODERS,
            Command::RequestInfo => kind::REQUEST_INFO,
            Command::PpdsGust { .. } => kind::PPDS_GUST,
            Command::PpdsFrequency { .. } => kind::PPDS_FREQUENCY,
            Command::PpdsAmplitude { .. } => kind::PPDS_AMPLITUDE,
            Command::TunnelSpeed { .. } => kind::TUNNEL_SPEED,
            Command::Kick { .. } => kind::KICK,
            Command::Flap { .. } => kind::FLAP,
        }
    }
    pub fn name(&self) -> &'static str {
        kind_name(self.kind())
    }
}

/// Outcome the device reports for a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum AckResult {
    Ok,
    /// An argument was out of range (e.g. a sample rate above 2 kHz).
    BadArgument,
    /// The command cannot be carried out now (e.g. a tare while the wind is on).
    Refused,
    /// The device does not know this command type.
    Unknown,
}

impl AckResult {
    pub fn code(self) -> u8 {
        match self {
            AckResult::Ok => 0,
            AckResult::BadArgument => 1,
            AckResult::Refused => 2,
            AckResult::Unknown => 3,
        }
    }
    pub fn from_code(c: u8) -> Option<AckResult> {
        Some(match c {
            0 => AckResult::Ok,
            1 => AckResult::BadArgument,
            2 => AckResult::Refused,
            3 => AckResult::Unknown,
            _ => return None,
        })
    }
}

/// Acknowledgement of a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Ack {
    /// Sequence number of the command frame acknowledged.
    pub command_seq: u32,
    /// Type code of the command acknowledged.
    pub command_kind: u8,
    pub result: AckResult,
}

/// The body of a frame.
#[derive(Debug, Clone, PartialEq)]
pub enum Body {
    Info(DeviceInfo),
    Sample(RawSample),
    Status(RigStatus),
    Ack(Ack),
    Command(Command),
}

impl Body {
    pub fn kind(&self) -> u8 {
        match self {
            Body::Info(_) => kind::INFO,
            Body::Sample(_) => kind::SAMPLE,
            Body::Status(_) => kind::STATUS,
            Body::Ack(_) => kind::ACK,
            Body::Command(c) => c.kind(),
        }
    }
}

/// A decoded frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub seq: u32,
    pub body: Body,
}

/// Name of a frame type code.
pub fn kind_name(k: u8) -> &'static str {
    match k {
        kind::INFO => "info",
        kind::SAMPLE => "sample",
        kind::STATUS => "status",
        kind::ACK => "ack",
        kind::START => "start",
        kind::STOP => "stop",
        kind::SET_RATE => "set-rate",
        kind::TARE => "tare",
        kind::ZERO_ENCODERS => "zero-encoders",
        kind::REQUEST_INFO => "request-info",
        kind::PPDS_GUST => "ppds-gust",
        kind::PPDS_FREQUENCY => "ppds-frequency",
        kind::PPDS_AMPLITUDE => "ppds-amplitude",
        kind::TUNNEL_SPEED => "tunnel-speed",
        kind::KICK => "kick",
        kind::FLAP => "flap",
        _ => "unknown",
    }
}

/// Why a frame's contents are invalid (after COBS and CRC passed).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PayloadError {
    /// Shorter than the header and CRC.
    Truncated,
    BadVersion(u8),
    UnknownKind(u8),
    /// The payload does not match its type's layout.
    Malformed {
        kind: u8,
        reason: &'static str,
    },
}

impl std::fmt::Display for PayloadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PayloadError::Truncated => write!(f, "frame shorter than header and CRC"),
            PayloadError::BadVersion(v) => {
                write!(f, "protocol version {v}, expected {PROTOCOL_VERSION}")
            }
            PayloadError::UnknownKind(k) => write!(f, "unknown frame type 0x{k:02x}"),
            PayloadError::Malformed { kind, reason } => {
                write!(f, "malformed {} frame: {reason}", kind_name(*kind))
            }
        }
    }
}

/// Why a frame could not be encoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum EncodeError {
    #[error("device info declares {0} channels; at most {MAX_CHANNELS} are allowed")]
    TooManyChannels(usize),
    #[error("device info declares no channel")]
    NoChannels,
    #[error("channel {index}: {what} is {len} bytes; at most {max} are allowed")]
    StringTooLong {
        index: usize,
        what: &'static str,
        len: usize,
        max: usize,
    },
    #[error("channel {0}: empty name")]
    EmptyName(usize),
    #[error("sample carries {0} channels; 1 to {MAX_CHANNELS} are allowed")]
    BadSampleChannels(u8),
}

/// Raw frame bytes on the stack: `[u8; MAX_RAW_FRAME]` plus a length.
struct RawBuf {
    buf: [u8; MAX_RAW_FRAME],
    len: usize,
}

impl RawBuf {
    fn put(&mut self, b: &[u8]) {
        self.buf[self.len..self.len + b.len()].copy_from_slice(b);
        self.len += b.len();
    }
}

fn write_payload(body: &Body, w: &mut RawBuf) -> Result<(), EncodeError> {
    match body {
        Body::Info(info) => {
            let n = info.channels.len();
            if n == 0 {
                return Err(EncodeError::NoChannels);
            }
            if n > MAX_CHANNELS {
                return Err(EncodeError::TooManyChannels(n));
            }
            w.put(&info.firmware);
            w.put(&info.sample_rate_mhz.to_le_bytes());
            w.put(&[n as u8]);
            for (i, c) in info.channels.iter().enumerate() {
                if c.name.is_empty() {
                    return Err(EncodeError::EmptyName(i));
                }
                for (what, s, max) in [
                    ("name", &c.name, MAX_NAME_LEN),
                    ("unit", &c.unit, MAX_UNIT_LEN),
                ] {
                    if s.len() > max {
                        return Err(EncodeError::StringTooLong {
                            index: i,
                            what,
                            len: s.len(),
                            max,
                        });
                    }
                    w.put(&[s.len() as u8]);
                    w.put(s.as_bytes());
                }
                w.put(&c.scale.to_le_bytes());
                w.put(&c.offset.to_le_bytes());
            }
        }
        Body::Sample(s) => {
            let n = s.n_channels as usize;
            if n == 0 || n > MAX_CHANNELS {
                return Err(EncodeError::BadSampleChannels(s.n_channels));
            }
            w.put(&s.timestamp_us.to_le_bytes());
            w.put(&[s.n_channels]);
            for c in &s.counts[..n] {
                w.put(&c.to_le_bytes());
            }
        }
        Body::Status(st) => {
            use status_bit as b;
            let bit = |on: bool, b: u8| if on { b } else { 0 };
            let flags = bit(st.plunge_locked, b::PLUNGE_LOCKED)
                | bit(st.pitch_locked, b::PITCH_LOCKED)
                | bit(st.streaming, b::STREAMING)
                | bit(st.takes_tunnel_speed, b::TAKES_TUNNEL_SPEED)
                | bit(st.takes_kick, b::TAKES_KICK)
                | bit(st.has_flap, b::HAS_FLAP)
                | bit(st.watchdog, b::WATCHDOG);
            w.put(&[flags]);
            w.put(&st.sensor_faults.to_le_bytes());
        }
        Body::Ack(a) => {
            w.put(&a.command_seq.to_le_bytes());
            w.put(&[a.command_kind, a.result.code()]);
        }
        Body::Command(Command::SetRate { millihertz }) => w.put(&millihertz.to_le_bytes()),
        Body::Command(Command::PpdsGust { on }) => w.put(&[u8::from(*on)]),
        Body::Command(Command::PpdsFrequency { millihertz }) => w.put(&millihertz.to_le_bytes()),
        Body::Command(Command::PpdsAmplitude { millidegrees }) => {
            w.put(&millidegrees.to_le_bytes())
        }
        Body::Command(Command::TunnelSpeed { mm_per_s }) => w.put(&mm_per_s.to_le_bytes()),
        Body::Command(Command::Kick { axis, size }) => {
            w.put(&[match axis {
                Axis::Plunge => 0,
                Axis::Pitch => 1,
            }]);
            w.put(&size.to_le_bytes());
        }
        Body::Command(Command::Flap { microradians }) => w.put(&microradians.to_le_bytes()),
        Body::Command(_) => {}
    }
    Ok(())
}

fn build_raw(frame: &Frame) -> Result<RawBuf, EncodeError> {
    let mut w = RawBuf {
        buf: [0; MAX_RAW_FRAME],
        len: 0,
    };
    w.put(&[PROTOCOL_VERSION, frame.body.kind()]);
    w.put(&frame.seq.to_le_bytes());
    write_payload(&frame.body, &mut w)?;
    let crc = crc32(&w.buf[..w.len]);
    w.put(&crc.to_le_bytes());
    Ok(w)
}

/// The raw (un-stuffed) bytes of a frame: header, payload, CRC.
pub fn raw_frame(frame: &Frame) -> Result<Vec<u8>, EncodeError> {
    let w = build_raw(frame)?;
    Ok(w.buf[..w.len].to_vec())
}

/// Appends the wire form of a frame, `COBS(raw) 0x00`, to `out`.
pub fn encode_frame(frame: &Frame, out: &mut Vec<u8>) -> Result<(), EncodeError> {
    let w = build_raw(frame)?;
    cobs::encode(&w.buf[..w.len], out);
    out.push(0);
    Ok(())
}

/// Wire form of a frame as a new vector.
pub fn encode_to_vec(frame: &Frame) -> Result<Vec<u8>, EncodeError> {
    let mut v = Vec::with_capacity(64);
    encode_frame(frame, &mut v)?;
    Ok(v)
}

struct Reader<'a> {
    b: &'a [u8],
    kind: u8,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize, reason: &'static str) -> Result<&'a [u8], PayloadError> {
        if self.b.len() < n {
            return Err(PayloadError::Malformed {
                kind: self.kind,
                reason,
            });
        }
        let (h, t) = self.b.split_at(n);
        self.b = t;
        Ok(h)
    }
    fn u8(&mut self, reason: &'static str) -> Result<u8, PayloadError> {
        Ok(self.take(1, reason)?[0])
    }
    fn u16(&mut self, reason: &'static str) -> Result<u16, PayloadError> {
        let b = self.take(2, reason)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }
    fn u32(&mut self, reason: &'static str) -> Result<u32, PayloadError> {
        let b = self.take(4, reason)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn u64(&mut self, reason: &'static str) -> Result<u64, PayloadError> {
        let b = self.take(8, reason)?;
        Ok(u64::from_le_bytes(b.try_into().expect("8 bytes")))
    }
    fn f64(&mut self, reason: &'static str) -> Result<f64, PayloadError> {
        Ok(f64::from_bits(self.u64(reason)?))
    }
    fn string(&mut self, max: usize, reason: &'static str) -> Result<String, PayloadError> {
        let n = self.u8(reason)? as usize;
        if n > max {
            return Err(PayloadError::Malformed {
                kind: self.kind,
                reason: "string longer than allowed",
            });
        }
        let b = self.take(n, reason)?;
        String::from_utf8(b.to_vec()).map_err(|_| PayloadError::Malformed {
            kind: self.kind,
            reason: "string is not UTF-8",
        })
    }
    fn end(&self) -> Result<(), PayloadError> {
        if self.b.is_empty() {
            Ok(())
        } else {
            Err(PayloadError::Malformed {
                kind: self.kind,
                reason: "bytes after the end of the payload",
            })
        }
    }
}

/// Parses a raw frame whose CRC has been checked (header, payload, CRC).
pub fn parse_checked(raw: &[u8]) -> Result<Frame, PayloadError> {
    if raw.len() < HEADER_LEN + CRC_LEN {
        return Err(PayloadError::Truncated);
    }
    if raw[0] != PROTOCOL_VERSION {
        return Err(PayloadError::BadVersion(raw[0]));
    }
    let k = raw[1];
    let seq = u32::from_le_bytes([raw[2], raw[3], raw[4], raw[5]]);
    let mut r = Reader {
        b: &raw[HEADER_LEN..raw.len() - CRC_LEN],
        kind: k,
    };
    let body = match k {
        kind::INFO => {
            let mut firmware = [0u8; 3];
            firmware.copy_from_slice(r.take(3, "missing firmware version")?);
            let sample_rate_mhz = r.u32("missing sample rate")?;
            let n = r.u8("missing channel count")? as usize;
            if n == 0 || n > MAX_CHANNELS {
                return Err(PayloadError::Malformed {
                    kind: k,
                    reason: "channel count outside 1..=16",
                });
            }
            let mut channels = Vec::with_capacity(n);
            for _ in 0..n {
                let name = r.string(MAX_NAME_LEN, "channel name cut short")?;
                if name.is_empty() {
                    return Err(PayloadError::Malformed {
                        kind: k,
                        reason: "empty channel name",
                    });
                }
                let unit = r.string(MAX_UNIT_LEN, "channel unit cut short")?;
                let scale = r.f64("channel scale cut short")?;
                let offset = r.f64("channel offset cut short")?;
                channels.push(ChannelInfo {
                    name,
                    unit,
                    scale,
                    offset,
                });
            }
            Body::Info(DeviceInfo {
                firmware,
                sample_rate_mhz,
                channels,
            })
        }
        kind::SAMPLE => {
            let timestamp_us = r.u64("missing time stamp")?;
            let n = r.u8("missing channel count")?;
            if n == 0 || n as usize > MAX_CHANNELS {
                return Err(PayloadError::Malformed {
                    kind: k,
                    reason: "channel count outside 1..=16",
                });
            }
            let mut counts = [0i32; MAX_CHANNELS];
            for c in counts.iter_mut().take(n as usize) {
                *c = r.u32("counts cut short")? as i32;
            }
            Body::Sample(RawSample {
                timestamp_us,
                n_channels: n,
                counts,
            })
        }
        kind::STATUS => {
            let flags = r.u8("missing flags")?;
            let sensor_faults = r.u16("missing sensor faults")?;
            // Bit 7 is reserved: ignored (a newer device may use it).
            use status_bit as b;
            Body::Status(RigStatus {
                plunge_locked: flags & b::PLUNGE_LOCKED != 0,
                pitch_locked: flags & b::PITCH_LOCKED != 0,
                streaming: flags & b::STREAMING != 0,
                takes_tunnel_speed: flags & b::TAKES_TUNNEL_SPEED != 0,
                takes_kick: flags & b::TAKES_KICK != 0,
                has_flap: flags & b::HAS_FLAP != 0,
                watchdog: flags & b::WATCHDOG != 0,
                sensor_faults,
            })
        }
        kind::ACK => {
            let command_seq = r.u32("missing command sequence number")?;
            let command_kind = r.u8("missing command type")?;
            let result =
                AckResult::from_code(r.u8("missing result")?).ok_or(PayloadError::Malformed {
                    kind: k,
                    reason: "unknown result code",
                })?;
            Body::Ack(Ack {
                command_seq,
                command_kind,
                result,
            })
        }
        kind::START => Body::Command(Command::Start),
        kind::STOP => Body::Command(Command::Stop),
        kind::SET_RATE => Body::Command(Command::SetRate {
            millihertz: r.u32("missing rate")?,
        }),
        kind::TARE => Body::Command(Command::Tare),
        kind::ZERO_ENCODERS => Body::Command(Command::ZeroEncoders),
        kind::REQUEST_INFO => Body::Command(Command::RequestInfo),
        kind::PPDS_GUST => Body::Command(Command::PpdsGust {
            on: match r.u8("missing on/off")? {
                0 => false,
                1 => true,
                _ => {
                    return Err(PayloadError::Malformed {
                        kind: k,
                        reason: "on/off byte other than 0 or 1",
                    });
                }
            },
        }),
        kind::PPDS_FREQUENCY => Body::Command(Command::PpdsFrequency {
            millihertz: r.u32("missing frequency")?,
        }),
        kind::PPDS_AMPLITUDE => Body::Command(Command::PpdsAmplitude {
            millidegrees: r.u32("missing amplitude")?,
        }),
        kind::TUNNEL_SPEED => Body::Command(Command::TunnelSpeed {
            mm_per_s: r.u32("missing speed")?,
        }),
        kind::KICK => {
            let axis = match r.u8("missing axis")? {
                0 => Axis::Plunge,
                1 => Axis::Pitch,
                _ => {
                    return Err(PayloadError::Malformed {
                        kind: k,
                        reason: "axis other than 0 (plunge) or 1 (pitch)",
                    });
                }
            };
            Body::Command(Command::Kick {
                axis,
                size: r.u32("missing kick size")? as i32,
            })
        }
        kind::FLAP => {
            let microradians = r.u32("missing flap command")? as i32;
            if microradians.unsigned_abs() > MAX_FLAP_URAD as u32 {
                return Err(PayloadError::Malformed {
                    kind: k,
                    reason: "flap command beyond +-523599 urad (30 deg)",
                });
            }
            Body::Command(Command::Flap { microradians })
        }
        other => return Err(PayloadError::UnknownKind(other)),
    };
    r.end()?;
    Ok(Frame { seq, body })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hex(s: &str) -> Vec<u8> {
        s.split_whitespace()
            .map(|b| u8::from_str_radix(b, 16).unwrap())
            .collect()
    }

    #[test]
    fn ppds_commands_check_their_payloads() {
        // An on/off byte other than 0 or 1 is malformed (the CRC is not checked here).
        let raw = hex("01 16 00 00 00 00 02 00 00 00 00");
        assert!(matches!(
            parse_checked(&raw),
            Err(PayloadError::Malformed {
                kind: kind::PPDS_GUST,
                ..
            })
        ));
        let raw = hex("01 17 00 00 00 00 58 0c 00 00 00");
        assert!(matches!(
            parse_checked(&raw),
            Err(PayloadError::Malformed { .. })
        ));
        assert_eq!(Command::ppds_frequency_hz(0.0), None);
        assert_eq!(Command::ppds_frequency_hz(10.5), None);
        assert_eq!(
            Command::ppds_frequency_hz(10.0),
            Some(Command::PpdsFrequency { millihertz: 10_000 })
        );
        assert_eq!(Command::ppds_amplitude_deg(-1.0), None);
        assert_eq!(Command::ppds_amplitude_deg(f64::NAN), None);
        assert_eq!(kind_name(kind::PPDS_AMPLITUDE), "ppds-amplitude");
    }

    #[test]
    fn remote_commands_check_their_payloads_and_ranges() {
        // Axis byte 2: malformed (the CRC is not checked here).
        let raw = hex("01 1a 00 00 00 00 02 70 17 00 00 00 00 00 00");
        assert_eq!(
            parse_checked(&raw),
            Err(PayloadError::Malformed {
                kind: kind::KICK,
                reason: "axis other than 0 (plunge) or 1 (pitch)",
            })
        );
        // A kick without its size, a speed one byte short, a speed one byte long.
        for raw in [
            "01 1a 00 00 00 00 00 70 17 00 00 00 00 00",
            "01 19 00 00 00 00 c8 32 00 00 00 00 00",
            "01 19 00 00 00 00 c8 32 00 00 00 00 00 00 00",
        ] {
            assert!(
                matches!(
                    parse_checked(&hex(raw)),
                    Err(PayloadError::Malformed { .. })
                ),
                "{raw}"
            );
        }
        assert_eq!(
            Command::tunnel_speed_m_s(13.0),
            Some(Command::TunnelSpeed { mm_per_s: 13_000 })
        );
        assert_eq!(
            Command::tunnel_speed_m_s(60.0),
            Some(Command::TunnelSpeed { mm_per_s: 60_000 })
        );
        assert_eq!(Command::tunnel_speed_m_s(60.001), None);
        assert_eq!(Command::tunnel_speed_m_s(-0.01), None);
        assert_eq!(Command::tunnel_speed_m_s(f64::NAN), None);
        assert_eq!(
            Command::kick_si(Axis::Pitch, -2f64.to_radians()),
            Some(Command::Kick {
                axis: Axis::Pitch,
                size: -34_907
            })
        );
        assert_eq!(Command::kick_si(Axis::Plunge, f64::INFINITY), None);
        assert_eq!(Command::kick_si(Axis::Plunge, 3000.0), None);
        assert_eq!(kind_name(kind::TUNNEL_SPEED), "tunnel-speed");
        assert_eq!(kind_name(kind::KICK), "kick");
    }

    #[test]
    fn status_capability_bits() {
        // Bits 3 and 4: the device takes tunnel-speed and kick; bits 5 and 6 the flap and its
        // watchdog; reserved bit 7 ignored.
        let f = parse_checked(&hex("01 03 00 00 00 00 fc 00 00 00 00 00 00")).unwrap();
        let Body::Status(st) = f.body else {
            panic!("{f:?}")
        };
        assert!(st.takes_tunnel_speed && st.takes_kick && st.streaming);
        assert!(st.has_flap && st.watchdog);
        assert!(!st.plunge_locked && !st.pitch_locked);
        let f = parse_checked(&hex("01 03 00 00 00 00 08 00 00 00 00 00 00")).unwrap();
        assert!(matches!(
            f.body,
            Body::Status(RigStatus {
                takes_tunnel_speed: true,
                takes_kick: false,
                ..
            })
        ));
    }

    #[test]
    fn flap_command_status_bits_and_document_examples() {
        // Examples of docs/PROTOCOL.md, computed with Python's zlib.crc32 and its own COBS.
        for (seq, cmd, raw, wire) in [
            (
                10,
                Command::flap_rad(0.1).unwrap(),
                "01 1b 0a 00 00 00 a0 86 01 00 5a 8c d5 02",
                "04 01 1b 0a 01 01 04 a0 86 01 05 5a 8c d5 02 00",
            ),
            (
                11,
                Command::flap_rad(-2f64.to_radians()).unwrap(),
                "01 1b 0b 00 00 00 a5 77 ff ff af 46 9a ea",
                "04 01 1b 0b 01 01 09 a5 77 ff ff af 46 9a ea 00",
            ),
        ] {
            let f = Frame {
                seq,
                body: Body::Command(cmd),
            };
            assert_eq!(raw_frame(&f).unwrap(), hex(raw), "{cmd:?}");
            assert_eq!(encode_to_vec(&f).unwrap(), hex(wire), "{cmd:?}");
            assert_eq!(parse_checked(&hex(raw)).unwrap(), f);
        }
        assert_eq!(
            Command::flap_rad(-2f64.to_radians()),
            Some(Command::Flap {
                microradians: -34_907
            })
        );
        assert_eq!(Command::flap_rad(f64::NAN), None);
        assert_eq!(Command::flap_rad(0.6), None, "beyond 30 deg");
        assert_eq!(kind_name(kind::FLAP), "flap");
        // A payload beyond 30 deg, or cut short, is malformed (the CRC is not checked here).
        for raw in [
            "01 1b 00 00 00 00 50 fd 07 00 00 00 00 00",
            "01 1b 00 00 00 00 a0 86 01 00 00 00",
        ] {
            assert!(
                matches!(
                    parse_checked(&hex(raw)),
                    Err(PayloadError::Malformed {
                        kind: kind::FLAP,
                        ..
                    })
                ),
                "{raw}"
            );
        }
        // Status: streaming and a flap (0x24); the watchdog fired too (0x64).
        for (seq, watchdog, wire) in [
            (7, false, "04 01 03 07 01 01 02 24 01 05 bc d7 1e 85 00"),
            (8, true, "04 01 03 08 01 01 02 64 01 05 95 2a cc 03 00"),
        ] {
            let f = Frame {
                seq,
                body: Body::Status(RigStatus {
                    streaming: true,
                    has_flap: true,
                    watchdog,
                    ..RigStatus::default()
                }),
            };
            assert_eq!(encode_to_vec(&f).unwrap(), hex(wire));
        }
        let refused = Frame {
            seq: 4,
            body: Body::Ack(Ack {
                command_seq: 11,
                command_kind: kind::FLAP,
                result: AckResult::Refused,
            }),
        };
        assert_eq!(
            encode_to_vec(&refused).unwrap(),
            hex("04 01 04 04 01 01 02 0b 01 01 07 1b 02 8d 03 bd 74 00")
        );
        // An old device leaves bits 5 and 6 clear: no flap.
        let f = parse_checked(&hex("01 03 00 00 00 00 1c 00 00 00 00 00 00")).unwrap();
        assert!(matches!(
            f.body,
            Body::Status(RigStatus {
                has_flap: false,
                watchdog: false,
                takes_kick: true,
                ..
            })
        ));
    }

    /// The examples of docs/PROTOCOL.md (computed there with an independent implementation).
    #[test]
    fn document_examples() {
        let start = Frame {
            seq: 0,
            body: Body::Command(Command::Start),
        };
        assert_eq!(
            encode_to_vec(&start).unwrap(),
            hex("03 01 10 01 01 01 05 84 e5 7e 1a 00")
        );
        let sample = Frame {
            seq: 1000,
            body: Body::Sample(RawSample::new(
                500_000,
                &[800, -52, 1234, -3, 0, 17, 720, 23500],
            )),
        };
        assert_eq!(
            encode_to_vec(&sample).unwrap(),
            hex(
                "05 01 02 e8 03 01 04 20 a1 07 01 01 01 01 04 08 20 03 01 07 cc ff ff ff d2 04 \
                 01 05 fd ff ff ff 01 01 01 02 11 01 01 03 d0 02 01 03 cc 5b 01 05 72 49 37 f8 00"
            )
        );
        let ack = Frame {
            seq: 0,
            body: Body::Ack(Ack {
                command_seq: 1,
                command_kind: kind::SET_RATE,
                result: AckResult::Ok,
            }),
        };
        assert_eq!(
            raw_frame(&ack).unwrap(),
            hex("01 04 00 00 00 00 01 00 00 00 12 00 f4 5a 01 e3")
        );
        // The PPDS commands: gust on (command 2), 3.16 Hz (3), 1.5 deg (4), gust off (5).
        for (seq, cmd, wire) in [
            (
                2,
                Command::PpdsGust { on: true },
                "04 01 16 02 01 01 06 01 ba 56 53 e3 00",
            ),
            (
                3,
                Command::ppds_frequency_hz(3.16).unwrap(),
                "04 01 17 03 01 01 03 58 0c 01 05 3a f5 c5 4d 00",
            ),
            (
                4,
                Command::ppds_amplitude_deg(1.5).unwrap(),
                "04 01 18 04 01 01 03 dc 05 01 05 11 29 53 f5 00",
            ),
            (
                5,
                Command::PpdsGust { on: false },
                "04 01 16 05 01 01 01 05 3c ba 74 26 00",
            ),
        ] {
            let f = Frame {
                seq,
                body: Body::Command(cmd),
            };
            assert_eq!(encode_to_vec(&f).unwrap(), hex(wire), "{cmd:?}");
        }
        assert_eq!(
            raw_frame(&Frame {
                seq: 3,
                body: Body::Command(Command::PpdsFrequency { millihertz: 3160 }),
            })
            .unwrap(),
            hex("01 17 03 00 00 00 58 0c 00 00 3a f5 c5 4d")
        );
        // The remote commands: 13 m/s (command 6), kicks of 6 mm (7), -2 deg (8), 0 (9).
        for (seq, cmd, raw, wire) in [
            (
                6,
                Command::tunnel_speed_m_s(13.0).unwrap(),
                "01 19 06 00 00 00 c8 32 00 00 f2 09 52 5e",
                "04 01 19 06 01 01 03 c8 32 01 05 f2 09 52 5e 00",
            ),
            (
                7,
                Command::kick_si(Axis::Plunge, 0.006).unwrap(),
                "01 1a 07 00 00 00 00 70 17 00 00 ad 07 b2 8c",
                "04 01 1a 07 01 01 01 03 70 17 01 05 ad 07 b2 8c 00",
            ),
            (
                8,
                Command::kick_si(Axis::Pitch, -2f64.to_radians()).unwrap(),
                "01 1a 08 00 00 00 01 a5 77 ff ff b8 71 10 89",
                "04 01 1a 08 01 01 0a 01 a5 77 ff ff b8 71 10 89 00",
            ),
            (
                9,
                Command::Kick {
                    axis: Axis::Plunge,
                    size: 0,
                },
                "01 1a 09 00 00 00 00 00 00 00 00 56 c9 26 36",
                "04 01 1a 09 01 01 01 01 01 01 01 05 56 c9 26 36 00",
            ),
        ] {
            let f = Frame {
                seq,
                body: Body::Command(cmd),
            };
            assert_eq!(raw_frame(&f).unwrap(), hex(raw), "{cmd:?}");
            assert_eq!(encode_to_vec(&f).unwrap(), hex(wire), "{cmd:?}");
        }
        let status = Frame {
            seq: 6,
            body: Body::Status(RigStatus {
                streaming: true,
                takes_tunnel_speed: true,
                takes_kick: true,
                ..RigStatus::default()
            }),
        };
        assert_eq!(
            encode_to_vec(&status).unwrap(),
            hex("04 01 03 06 01 01 02 1c 01 05 20 68 11 09 00")
        );
        let refused = Frame {
            seq: 3,
            body: Body::Ack(Ack {
                command_seq: 7,
                command_kind: kind::KICK,
                result: AckResult::Refused,
            }),
        };
        assert_eq!(
            encode_to_vec(&refused).unwrap(),
            hex("04 01 04 03 01 01 02 07 01 01 07 1a 02 ce e9 b8 f8 00")
        );
        let info = Frame {
            seq: 0,
            body: Body::Info(DeviceInfo {
                firmware: [1, 0, 0],
                sample_rate_mhz: 1_000_000,
                channels: vec![ChannelInfo {
                    name: "plunge".into(),
                    unit: "m".into(),
                    scale: 5e-6,
                    offset: 0.0,
                }],
            }),
        };
        assert_eq!(
            encode_to_vec(&info).unwrap(),
            hex(
                "03 01 01 01 01 01 02 01 01 04 40 42 0f 13 01 06 70 6c 75 6e 67 65 01 6d f1 68 \
                 e3 88 b5 f8 d4 3e 01 01 01 01 01 01 01 05 1e b7 15 bb 00"
            )
        );
    }
}
