//! The rig emulator: a [`RigSource`] (the simulator and sensor model, or a synthetic
//! generator) behind the protocol, paced in real time at the sample rate, on a pseudo-terminal
//! or a real serial port, with fault injection.
//!
//! Behaviour, as a device:
//! - after start it sends a device-info frame and a status frame, then waits for `Start`
//!   (unless [`EmulatorConfig::stream_at_start`]); the rig's mechanics run in real time
//!   whether it streams or not;
//! - a status frame every [`EmulatorConfig::status_interval`] and after every change;
//! - every command is acknowledged; `SetRate` and `RequestInfo` are followed by an info frame;
//! - `Tare` makes the current balance readings zero, `ZeroEncoders` the current plunge and
//!   pitch (offsets subtracted from the counts sent).
//!
//! Pseudo-terminal endpoint: the emulator holds the pty master and keeps a symlink (by
//! default `/tmp/flutterlab-emu-<pid>`) pointing at the slave (`/dev/pts/N`); that symlink is
//! the path to give the reader. A disconnect closes the master (the reader sees a hang-up),
//! removes the symlink for [`EmulatorConfig::disconnect_for`], then opens a new pty and points
//! the symlink at its slave. The device keeps running meanwhile, so the samples of the
//! disconnection are missing from the sequence numbers. The master is non-blocking and the
//! transmit queue bounded ([`TX_QUEUE_BYTES`]): frames that do not fit are dropped and counted
//! as overruns, like a UART FIFO overflowing, so a stalled reader never stalls the rig.
//!
//! Faults (per frame, any type, from a seeded generator): `corrupt_rate` flips bits of one
//! byte (never into a zero, so exactly one frame is spoiled), `drop_rate` drops the frame,
//! `garbage_rate` puts a burst of 1 to 32 random bytes and a delimiter before the frame. With
//! [`EmulatorConfig::max_samples`] the last sample is never faulted, so a reader can account
//! for every sample.

use super::decoder::Decoder;
use super::protocol::{
    Ack, AckResult, Body, ChannelInfo, Command, DeviceInfo, Frame, MAX_SAMPLE_RATE_HZ, RawSample,
    RigStatus, encode_frame,
};
use crate::sim::channels::{Calibration, Channel, N_CHANNELS};
use serde::Serialize;
use std::io::{Read, Write};
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Bound of the transmit queue, bytes.
pub const TX_QUEUE_BYTES: usize = 1 << 18;

/// An action of a schedule (or of the operator).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Action {
    /// Tunnel speed, m/s.
    Speed(f64),
    /// Displace the plunge by this much (m) and release.
    KickPlunge(f64),
    /// Displace the pitch by this much (rad) and release.
    KickPitch(f64),
    LockPlunge(bool),
    LockPitch(bool),
    /// Gust angle, rad.
    Gust(f64),
}

/// Timed actions, sorted by time.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Schedule {
    pub items: Vec<(f64, Action)>,
}

impl Schedule {
    /// Parses `T:key=value;T:key=value;...` (T in seconds from the emulator's start).
    /// Keys: `speed` (m/s), `kick` (plunge, m), `kick-pitch` (rad), `lock-plunge` and
    /// `lock-pitch` (`on`/`off`), `gust` (rad). Example: `0:speed=11;5:kick=0.005;20:speed=13`.
    pub fn parse(text: &str) -> Result<Schedule, String> {
        let mut items = Vec::new();
        for (i, item) in text.split(';').enumerate() {
            let item = item.trim();
            if item.is_empty() {
                continue;
            }
            let at = |msg: String| format!("schedule item {} `{item}`: {msg}", i + 1);
            let (t, rest) = item
                .split_once(':')
                .ok_or_else(|| at("expected `TIME:key=value`".into()))?;
            let t: f64 = t
                .trim()
                .parse()
                .map_err(|_| at(format!("time `{}` is not a number of seconds", t.trim())))?;
            if !t.is_finite() || t < 0.0 {
                return Err(at(format!(
                    "time {t} must be a non-negative number of seconds"
                )));
            }
            let (key, value) = rest
                .split_once('=')
                .ok_or_else(|| at("expected `key=value` after the time".into()))?;
            let (key, value) = (key.trim(), value.trim());
            let num = || -> Result<f64, String> {
                let v: f64 = value
                    .parse()
                    .map_err(|_| at(format!("value `{value}` of `{key}` is not a number")))?;
                if v.is_finite() {
                    Ok(v)
                } else {
                    Err(at(format!("value of `{key}` must be finite")))
                }
            };
            let flag = || -> Result<bool, String> {
                match value {
                    "on" | "1" | "true" => Ok(true),
                    "off" | "0" | "false" => Ok(false),
                    _ => Err(at(format!("value `{value}` of `{key}` must be on or off"))),
                }
            };
            let action = match key {
                "speed" => {
                    let v = num()?;
                    if v < 0.0 {
                        return Err(at(format!("speed {v} m/s must not be negative")));
                    }
                    Action::Speed(v)
                }
                "kick" => Action::KickPlunge(num()?),
                "kick-pitch" => Action::KickPitch(num()?),
                "lock-plunge" => Action::LockPlunge(flag()?),
                "lock-pitch" => Action::LockPitch(flag()?),
                "gust" => Action::Gust(num()?),
                other => {
                    return Err(at(format!(
                        "unknown key `{other}`; expected speed, kick, kick-pitch, lock-plunge, lock-pitch or gust"
                    )));
                }
            };
            items.push((t, action));
        }
        items.sort_by(|a, b| a.0.total_cmp(&b.0));
        Ok(Schedule { items })
    }
}

/// What the emulator serves: the rig's measurements, one sample period at a time.
pub trait RigSource: Send {
    fn sample_rate_hz(&self) -> f64;
    /// Changes the sample rate (already checked to be within 1 Hz..=2 kHz).
    fn set_sample_rate(&mut self, hz: f64) -> Result<(), String>;
    /// The calibration the device reports in its info frame.
    fn calibration(&self) -> Calibration;
    /// Advances one sample period and returns the raw counts of every channel.
    fn next_counts(&mut self) -> [i32; N_CHANNELS];
    fn apply(&mut self, action: Action);
    /// Locks engaged (the emulator fills in streaming) and sensor faults.
    fn status(&self) -> RigStatus;
}

/// A deterministic stand-in for the rig: damped oscillations after kicks, the pitot's dynamic
/// pressure for the set speed, and a small pseudo-random noise.
pub struct SyntheticSource {
    cal: Calibration,
    rate_hz: f64,
    rho: f64,
    t: f64,
    speed: f64,
    gust: f64,
    h_amp: f64,
    a_amp: f64,
    kick_t: f64,
    locks: (bool, bool),
    rng: Rng,
}

impl SyntheticSource {
    pub fn new(cal: Calibration, rate_hz: f64, rho_kg_m3: f64, seed: u64) -> SyntheticSource {
        SyntheticSource {
            cal,
            rate_hz,
            rho: rho_kg_m3,
            t: 0.0,
            speed: 0.0,
            gust: 0.0,
            h_amp: 0.0,
            a_amp: 0.0,
            kick_t: 0.0,
            locks: (false, false),
            rng: Rng::new(seed),
        }
    }
}

impl RigSource for SyntheticSource {
    fn sample_rate_hz(&self) -> f64 {
        self.rate_hz
    }
    fn set_sample_rate(&mut self, hz: f64) -> Result<(), String> {
        self.rate_hz = hz;
        Ok(())
    }
    fn calibration(&self) -> Calibration {
        self.cal
    }
    fn next_counts(&mut self) -> [i32; N_CHANNELS] {
        self.t += 1.0 / self.rate_hz;
        let tau = self.t - self.kick_t;
        let w_h = 2.0 * std::f64::consts::PI * 2.56;
        let w_a = 2.0 * std::f64::consts::PI * 4.4;
        let env = (-0.25 * tau).exp();
        let h = if self.locks.0 {
            0.0
        } else {
            self.h_amp * env * (w_h * tau).cos()
        };
        let a = if self.locks.1 {
            0.0
        } else {
            self.a_amp * env * (w_a * tau).cos()
        };
        let q = 0.5 * self.rho * self.speed * self.speed;
        let v = [
            h,
            a,
            2641.8 * h,
            23.2 * a,
            -w_h * w_h * h,
            -w_a * w_a * a,
            q,
            23.5 + 11.459 * self.gust,
        ];
        let mut c = [0i32; N_CHANNELS];
        for (i, c) in c.iter_mut().enumerate() {
            let noise = (self.rng.next_f64() - 0.5) * 2.0 * self.cal.scale[i];
            *c = self.cal.counts(i, v[i] + noise);
        }
        c
    }
    fn apply(&mut self, action: Action) {
        match action {
            Action::Speed(u) => self.speed = u,
            Action::KickPlunge(h) => {
                self.h_amp = h;
                self.kick_t = self.t;
            }
            Action::KickPitch(a) => {
                self.a_amp = a;
                self.kick_t = self.t;
            }
            Action::LockPlunge(l) => self.locks.0 = l,
            Action::LockPitch(l) => self.locks.1 = l,
            Action::Gust(g) => self.gust = g,
        }
    }
    fn status(&self) -> RigStatus {
        RigStatus {
            plunge_locked: self.locks.0,
            pitch_locked: self.locks.1,
            streaming: false,
            sensor_faults: 0,
        }
    }
}

/// A small seeded generator (SplitMix64) for fault injection and synthetic noise.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

/// Fault injection rates, each a probability per frame in [0, 1].
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Faults {
    pub corrupt_rate: f64,
    pub drop_rate: f64,
    pub garbage_rate: f64,
    pub seed: u64,
}

impl Faults {
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [
            ("corrupt-rate", self.corrupt_rate),
            ("drop-rate", self.drop_rate),
            ("garbage-rate", self.garbage_rate),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(format!(
                    "{name} must be a probability between 0 and 1, got {v}"
                ));
            }
        }
        Ok(())
    }
}

/// How the emulator behaves.
#[derive(Debug, Clone)]
pub struct EmulatorConfig {
    pub faults: Faults,
    pub schedule: Schedule,
    pub stream_at_start: bool,
    /// Disconnect once, this long after the start.
    pub disconnect_after: Option<Duration>,
    /// How long the disconnection lasts.
    pub disconnect_for: Duration,
    /// Stop streaming after this many samples (the emulator keeps answering commands).
    pub max_samples: Option<u64>,
    /// Stop the emulator after this long.
    pub duration: Option<Duration>,
    pub status_interval: Duration,
    pub firmware: [u8; 3],
}

impl Default for EmulatorConfig {
    fn default() -> Self {
        EmulatorConfig {
            faults: Faults::default(),
            schedule: Schedule::default(),
            stream_at_start: false,
            disconnect_after: None,
            disconnect_for: Duration::from_secs(1),
            max_samples: None,
            duration: None,
            status_interval: Duration::from_millis(500),
            firmware: [1, 0, 0],
        }
    }
}

/// What the emulator did.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct EmulatorReport {
    /// Samples the rig produced while streaming (sequence numbers used).
    pub samples_generated: u64,
    /// Sample frames put on the wire unharmed.
    pub samples_sent: u64,
    pub frames_sent: u64,
    pub frames_corrupted: u64,
    pub sample_frames_corrupted: u64,
    pub frames_dropped: u64,
    pub sample_frames_dropped: u64,
    pub garbage_bursts: u64,
    pub disconnects: u64,
    /// Samples produced while disconnected (never sent).
    pub samples_while_disconnected: u64,
    /// Frames dropped because the transmit queue was full.
    pub overruns: u64,
    pub sample_overruns: u64,
    pub commands: u64,
    pub bytes_written: u64,
}

/// Where the emulator serves.
enum Endpoint {
    Pty { link: PathBuf },
    Port { path: String, baud: u32 },
}

struct Conn {
    port: Box<dyn serialport::SerialPort>,
    /// For a pty: the emulator's own handle on the slave, so the master never sees a hang-up
    /// between readers.
    _slave: Option<serialport::TTYPort>,
}

/// Errors of the emulator.
#[derive(Debug, thiserror::Error)]
pub enum EmulatorError {
    #[error("cannot open a pseudo-terminal: {0}")]
    Pty(String),
    #[error("{path}: cannot {what}: {message}")]
    Io {
        path: String,
        what: &'static str,
        message: String,
    },
    #[error("{0}")]
    Config(String),
}

/// The emulator.
pub struct Emulator {
    source: Box<dyn RigSource>,
    cfg: EmulatorConfig,
    endpoint: Endpoint,
    conn: Option<Conn>,
    /// Counts subtracted by tare and zero.
    zero: [i32; N_CHANNELS],
    last_counts: [i32; N_CHANNELS],
    seq: [u32; 4],
    streaming: bool,
    report: EmulatorReport,
    rng: Rng,
    tx: Vec<u8>,
    tx_pos: usize,
    scratch: Vec<u8>,
    decoder: Decoder,
    device_time_s: f64,
}

fn set_nonblocking(fd: i32) -> std::io::Result<()> {
    // SAFETY: fcntl on a descriptor this process owns, with valid flag arguments.
    unsafe {
        let flags = libc::fcntl(fd, libc::F_GETFL);
        if flags < 0 || libc::fcntl(fd, libc::F_SETFL, flags | libc::O_NONBLOCK) < 0 {
            return Err(std::io::Error::last_os_error());
        }
    }
    Ok(())
}

fn open_pty(link: &Path) -> Result<Conn, EmulatorError> {
    let (master, slave) =
        serialport::TTYPort::pair().map_err(|e| EmulatorError::Pty(e.to_string()))?;
    let slave_name = serialport::SerialPort::name(&slave)
        .ok_or_else(|| EmulatorError::Pty("the pseudo-terminal has no slave name".into()))?;
    set_nonblocking(master.as_raw_fd()).map_err(|e| EmulatorError::Pty(e.to_string()))?;
    let mut master = master;
    serialport::SerialPort::set_timeout(&mut master, Duration::ZERO)
        .map_err(|e| EmulatorError::Pty(e.to_string()))?;
    // Point the symlink at the new slave atomically (create beside it, rename over it).
    let tmp = link.with_extension("new");
    let _ = std::fs::remove_file(&tmp);
    std::os::unix::fs::symlink(&slave_name, &tmp).map_err(|e| EmulatorError::Io {
        path: tmp.display().to_string(),
        what: "create a symlink",
        message: e.to_string(),
    })?;
    std::fs::rename(&tmp, link).map_err(|e| EmulatorError::Io {
        path: link.display().to_string(),
        what: "rename the symlink into place",
        message: e.to_string(),
    })?;
    Ok(Conn {
        port: Box::new(master),
        _slave: Some(slave),
    })
}

fn open_serial(path: &str, baud: u32) -> Result<Conn, EmulatorError> {
    let port = serialport::new(path, baud)
        .timeout(Duration::ZERO)
        .open()
        .map_err(|e| EmulatorError::Io {
            path: path.to_string(),
            what: "open the serial port",
            message: e.to_string(),
        })?;
    Ok(Conn { port, _slave: None })
}

/// The default symlink of a pty emulator: `/tmp/flutterlab-emu-<pid>`.
pub fn default_link_path() -> PathBuf {
    std::env::temp_dir().join(format!("flutterlab-emu-{}", std::process::id()))
}

impl Emulator {
    fn build(
        source: Box<dyn RigSource>,
        cfg: EmulatorConfig,
        endpoint: Endpoint,
        conn: Conn,
    ) -> Emulator {
        let rng = Rng::new(cfg.faults.seed ^ 0x5EED_F00D);
        Emulator {
            source,
            streaming: cfg.stream_at_start,
            cfg,
            endpoint,
            conn: Some(conn),
            zero: [0; N_CHANNELS],
            last_counts: [0; N_CHANNELS],
            seq: [0; 4],
            report: EmulatorReport::default(),
            rng,
            tx: Vec::with_capacity(TX_QUEUE_BYTES),
            tx_pos: 0,
            scratch: Vec::with_capacity(2048),
            decoder: Decoder::new(),
            device_time_s: 0.0,
        }
    }

    fn check(cfg: &EmulatorConfig, source: &dyn RigSource) -> Result<(), EmulatorError> {
        cfg.faults.validate().map_err(EmulatorError::Config)?;
        let r = source.sample_rate_hz();
        if !(r.is_finite() && (1.0..=MAX_SAMPLE_RATE_HZ).contains(&r)) {
            return Err(EmulatorError::Config(format!(
                "sample rate {r} Hz is outside 1 Hz..=2 kHz"
            )));
        }
        Ok(())
    }

    /// An emulator on a new pseudo-terminal whose slave `link` (a symlink the emulator owns,
    /// replaced if present) points at.
    pub fn on_pty(
        source: Box<dyn RigSource>,
        cfg: EmulatorConfig,
        link: Option<PathBuf>,
    ) -> Result<Emulator, EmulatorError> {
        Self::check(&cfg, source.as_ref())?;
        let link = link.unwrap_or_else(default_link_path);
        let conn = open_pty(&link)?;
        Ok(Self::build(source, cfg, Endpoint::Pty { link }, conn))
    }

    /// An emulator serving a real serial port.
    pub fn on_port(
        source: Box<dyn RigSource>,
        cfg: EmulatorConfig,
        path: &str,
        baud: u32,
    ) -> Result<Emulator, EmulatorError> {
        Self::check(&cfg, source.as_ref())?;
        let conn = open_serial(path, baud)?;
        Ok(Self::build(
            source,
            cfg,
            Endpoint::Port {
                path: path.to_string(),
                baud,
            },
            conn,
        ))
    }

    /// The path a reader opens: the pty symlink, or the serial port.
    pub fn path(&self) -> PathBuf {
        match &self.endpoint {
            Endpoint::Pty { link } => link.clone(),
            Endpoint::Port { path, .. } => PathBuf::from(path),
        }
    }

    pub fn report(&self) -> &EmulatorReport {
        &self.report
    }

    fn info(&self) -> DeviceInfo {
        let cal = self.source.calibration();
        DeviceInfo {
            firmware: self.cfg.firmware,
            sample_rate_mhz: (self.source.sample_rate_hz() * 1000.0).round() as u32,
            channels: Channel::ALL
                .iter()
                .map(|c| ChannelInfo {
                    name: c.name().to_string(),
                    unit: c.unit().to_string(),
                    scale: cal.scale[*c as usize],
                    offset: cal.offset[*c as usize],
                })
                .collect(),
        }
    }

    fn status(&self) -> RigStatus {
        RigStatus {
            streaming: self.streaming,
            ..self.source.status()
        }
    }

    /// Encodes a frame with the next sequence number of its type and queues it, applying the
    /// faults. `protect` exempts it from faults.
    fn queue(&mut self, body: Body, protect: bool) {
        let (ti, is_sample) = match body {
            Body::Info(_) => (0, false),
            Body::Sample(_) => (1, true),
            Body::Status(_) => (2, false),
            _ => (3, false),
        };
        let seq = self.seq[ti];
        self.seq[ti] = seq.wrapping_add(1);
        if self.conn.is_none() {
            if is_sample {
                self.report.samples_while_disconnected += 1;
            }
            return;
        }
        let f = self.cfg.faults;
        if !protect && f.drop_rate > 0.0 && self.rng.next_f64() < f.drop_rate {
            self.report.frames_dropped += 1;
            self.report.sample_frames_dropped += is_sample as u64;
            return;
        }
        self.scratch.clear();
        if !protect && f.garbage_rate > 0.0 && self.rng.next_f64() < f.garbage_rate {
            let n = 1 + self.rng.below(32);
            for _ in 0..n {
                self.scratch.push(self.rng.next_u64() as u8);
            }
            self.scratch.push(0);
            self.report.garbage_bursts += 1;
        }
        let start = self.scratch.len();
        encode_frame(&Frame { seq, body }, &mut self.scratch).expect("device frames encode");
        let mut corrupted = false;
        if !protect && f.corrupt_rate > 0.0 && self.rng.next_f64() < f.corrupt_rate {
            // One byte of the frame (not its delimiter), never turned into a zero.
            let len = self.scratch.len() - start - 1;
            let i = start + self.rng.below(len);
            let b = self.scratch[i];
            let mut mask = 1u8 << self.rng.below(8);
            if b ^ mask == 0 {
                mask = mask.rotate_left(1);
            }
            self.scratch[i] = b ^ mask;
            corrupted = true;
        }
        let pending = self.tx.len() - self.tx_pos;
        if pending + self.scratch.len() > TX_QUEUE_BYTES {
            self.report.overruns += 1;
            self.report.sample_overruns += is_sample as u64;
            return;
        }
        self.tx.extend_from_slice(&self.scratch);
        self.report.frames_sent += 1;
        if corrupted {
            self.report.frames_corrupted += 1;
            self.report.sample_frames_corrupted += is_sample as u64;
        } else if is_sample {
            self.report.samples_sent += 1;
        }
    }

    fn ack(&mut self, seq: u32, cmd_kind: u8, result: AckResult) {
        self.queue(
            Body::Ack(Ack {
                command_seq: seq,
                command_kind: cmd_kind,
                result,
            }),
            false,
        );
    }

    fn on_command(&mut self, seq: u32, cmd: Command) -> bool {
        self.report.commands += 1;
        let mut rate_changed = false;
        let result = match cmd {
            Command::Start => {
                self.streaming = true;
                AckResult::Ok
            }
            Command::Stop => {
                self.streaming = false;
                AckResult::Ok
            }
            Command::SetRate { millihertz } => {
                let hz = millihertz as f64 / 1000.0;
                if !(1.0..=MAX_SAMPLE_RATE_HZ).contains(&hz) {
                    AckResult::BadArgument
                } else if self.source.set_sample_rate(hz).is_ok() {
                    rate_changed = true;
                    AckResult::Ok
                } else {
                    AckResult::Refused
                }
            }
            Command::Tare => {
                for ch in [Channel::BalanceFy, Channel::BalanceTz] {
                    self.zero[ch as usize] = self.last_counts[ch as usize];
                }
                AckResult::Ok
            }
            Command::ZeroEncoders => {
                for ch in [Channel::Plunge, Channel::Pitch] {
                    self.zero[ch as usize] = self.last_counts[ch as usize];
                }
                AckResult::Ok
            }
            Command::RequestInfo => AckResult::Ok,
        };
        self.ack(seq, cmd.kind(), result);
        if rate_changed || cmd == Command::RequestInfo {
            let info = self.info();
            self.queue(Body::Info(info), false);
        }
        if matches!(cmd, Command::Start | Command::Stop) {
            let st = self.status();
            self.queue(Body::Status(st), false);
        }
        rate_changed
    }

    /// Reads and handles commands; false if the connection failed.
    fn poll_commands(&mut self) -> Result<bool, String> {
        let mut buf = [0u8; 512];
        let mut rate_changed = false;
        loop {
            let Some(conn) = self.conn.as_mut() else {
                return Ok(false);
            };
            let n = match conn.port.read(&mut buf) {
                Ok(0) => return Ok(rate_changed),
                Ok(n) => n,
                Err(e) if retry_later(&e) => {
                    return Ok(rate_changed);
                }
                Err(e) => return Err(e.to_string()),
            };
            let mut cmds = Vec::new();
            self.decoder.feed(&buf[..n], |r| {
                if let Ok(Frame {
                    seq,
                    body: Body::Command(c),
                }) = r
                {
                    cmds.push((seq, c));
                }
            });
            for (seq, c) in cmds {
                rate_changed |= self.on_command(seq, c);
            }
        }
    }

    /// Writes as much of the transmit queue as the port takes now.
    fn write_pending(&mut self) -> Result<(), String> {
        let Some(conn) = self.conn.as_mut() else {
            self.tx.clear();
            self.tx_pos = 0;
            return Ok(());
        };
        while self.tx_pos < self.tx.len() {
            match conn.port.write(&self.tx[self.tx_pos..]) {
                Ok(0) => break,
                Ok(n) => {
                    self.tx_pos += n;
                    self.report.bytes_written += n as u64;
                }
                Err(e) if retry_later(&e) => {
                    break;
                }
                Err(e) => return Err(e.to_string()),
            }
        }
        if self.tx_pos == self.tx.len() {
            self.tx.clear();
            self.tx_pos = 0;
        } else if self.tx_pos > TX_QUEUE_BYTES / 2 {
            self.tx.drain(..self.tx_pos);
            self.tx_pos = 0;
        }
        Ok(())
    }

    fn disconnect(&mut self) {
        self.conn = None;
        self.tx.clear();
        self.tx_pos = 0;
        self.decoder.reset();
        self.report.disconnects += 1;
        if let Endpoint::Pty { link } = &self.endpoint {
            let _ = std::fs::remove_file(link);
        }
    }

    fn reconnect(&mut self) -> Result<(), EmulatorError> {
        let conn = match &self.endpoint {
            Endpoint::Pty { link } => open_pty(link)?,
            Endpoint::Port { path, baud } => open_serial(path, *baud)?,
        };
        self.conn = Some(conn);
        Ok(())
    }

    /// Runs until `stop` is set or the configured duration ends; returns the report.
    pub fn run(&mut self, stop: &AtomicBool) -> Result<EmulatorReport, EmulatorError> {
        let start = Instant::now();
        let mut period = Duration::from_secs_f64(1.0 / self.source.sample_rate_hz());
        let mut base = start;
        let mut k: u64 = 0;
        let mut next_status = start;
        let mut sched = 0usize;
        let mut disconnected_until: Option<Instant> = None;
        let mut disconnect_done = false;
        let info = self.info();
        self.queue(Body::Info(info), true);
        let st = self.status();
        self.queue(Body::Status(st), true);
        let mut last_status = st;
        while !stop.load(Ordering::SeqCst) {
            let now = Instant::now();
            if self.cfg.duration.is_some_and(|d| now - start >= d) {
                break;
            }
            // Disconnection.
            if let (Some(after), false) = (self.cfg.disconnect_after, disconnect_done)
                && now - start >= after
            {
                disconnect_done = true;
                self.disconnect();
                disconnected_until = Some(now + self.cfg.disconnect_for);
            }
            if let Some(until) = disconnected_until
                && now >= until
            {
                disconnected_until = None;
                self.reconnect()?;
                let info = self.info();
                self.queue(Body::Info(info), true);
            }
            // Commands.
            match self.poll_commands() {
                Ok(true) => {
                    period = Duration::from_secs_f64(1.0 / self.source.sample_rate_hz());
                    base = Instant::now();
                    k = 0;
                }
                Ok(false) => {}
                Err(e) => {
                    tracing::warn!("emulator: read failed: {e}");
                }
            }
            // Samples due.
            let period_s = period.as_secs_f64();
            while base + period.mul_f64(k as f64 + 1.0) <= Instant::now() {
                k += 1;
                self.device_time_s += period_s;
                while sched < self.cfg.schedule.items.len()
                    && self.cfg.schedule.items[sched].0 <= (Instant::now() - start).as_secs_f64()
                {
                    self.source.apply(self.cfg.schedule.items[sched].1);
                    sched += 1;
                }
                let raw = self.source.next_counts();
                self.last_counts = raw;
                let limit_reached = self
                    .cfg
                    .max_samples
                    .is_some_and(|m| self.report.samples_generated >= m);
                if self.streaming && !limit_reached {
                    let counts: [i32; N_CHANNELS] =
                        std::array::from_fn(|i| raw[i].wrapping_sub(self.zero[i]));
                    self.report.samples_generated += 1;
                    let last = self
                        .cfg
                        .max_samples
                        .is_some_and(|m| self.report.samples_generated == m);
                    let ts = (self.device_time_s * 1e6).round() as u64;
                    self.queue(Body::Sample(RawSample::new(ts, &counts)), last);
                }
            }
            // Status.
            let st = self.status();
            if st != last_status || Instant::now() >= next_status {
                self.queue(Body::Status(st), false);
                last_status = st;
                next_status = Instant::now() + self.cfg.status_interval;
            }
            if let Err(e) = self.write_pending() {
                tracing::warn!("emulator: write failed: {e}");
                if let Endpoint::Port { .. } = self.endpoint {
                    self.disconnect();
                    disconnected_until = Some(Instant::now() + self.cfg.disconnect_for);
                }
            }
            // Sleep until the next sample (or briefly, to poll commands and drain the queue).
            let next = base + period.mul_f64(k as f64 + 1.0);
            let now = Instant::now();
            if next > now {
                let nap = (next - now).min(Duration::from_millis(2));
                std::thread::sleep(nap);
            }
        }
        let _ = self.write_pending();
        Ok(self.report.clone())
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        if let Endpoint::Pty { link } = &self.endpoint {
            // Only remove the symlink if it is ours (still points at a pty).
            if std::fs::read_link(link).is_ok() {
                let _ = std::fs::remove_file(link);
            }
        }
    }
}

/// An I/O error that only means "nothing now, try again" on a non-blocking or timed port.
fn retry_later(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::TimedOut
            | std::io::ErrorKind::WouldBlock
            | std::io::ErrorKind::Interrupted
    )
}
