//! The rig emulator: a [`DeviceModel`] (the simulator and sensor model, or a synthetic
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
//!   pitch (offsets subtracted from the counts sent);
//! - the PPDS commands (`PpdsGust`, `PpdsFrequency`, `PpdsAmplitude`) run the gust generator:
//!   the device model gets them as [`RigAction`]s (on the simulator, a harmonic gust; its
//!   angle is what the sniffer channel reads).
//! - the remote commands `TunnelSpeed` and `Kick` go to [`DeviceModel::remote`] when the
//!   model takes them (the simulator does, status bits 3 and 4 set) and
//!   [`EmulatorConfig::remote`] is on; a value the rig refuses is acknowledged as a bad
//!   argument (the reason logged), a device that does not take them answers *refused*.
//! - `Flap` goes to [`DeviceModel::set_flap_command`] when the model has a flap and
//!   [`EmulatorConfig::flap`] is on (status bit 5); otherwise it is refused. The device
//!   watchdog: a non-zero flap command not renewed for [`EmulatorConfig::flap_watchdog`]
//!   (50 ms, [`FLAP_WATCHDOG_MS`]) is replaced by 0, so the servo takes the flap to centre
//!   at its rate limit, and status bit 6 says so until the next `Flap`. A link cut while a
//!   command is held therefore centres the flap.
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

mod faults;
mod port;
mod schedule;
mod source;

pub use faults::Faults;
pub use port::default_link_path;
pub use schedule::{PPDS_DEFAULT_HZ, RigAction, Schedule};
pub use source::{DeviceModel, SyntheticSource};

use super::decoder::Decoder;
use super::protocol::{
    Ack, AckResult, Axis, Body, ChannelInfo, Command, DeviceInfo, FLAP_WATCHDOG_MS, Frame,
    MAX_PPDS_AMPLITUDE_MDEG, MAX_PPDS_FREQUENCY_MHZ, MAX_SAMPLE_RATE_HZ, MAX_TUNNEL_SPEED_MM_S,
    RawSample, RigStatus, encode_frame,
};
use crate::sim::channels::{Channel, N_CHANNELS, N_CHANNELS_BEFORE_FLAP};
use faults::FaultInjector;
use port::{Conn, Endpoint, retry_later};
use serde::Serialize;
use std::io::{Read, Write};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Bound of the transmit queue, bytes.
pub const TX_QUEUE_BYTES: usize = 1 << 18;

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
    /// The device takes `tunnel-speed` and `kick` where its model can obey them (false: a
    /// rig without fan control or kicker: status bits 3 and 4 clear, the commands refused).
    pub remote: bool,
    /// The device takes `flap` where its model has a flap (false: `--no-flap`, a rig without
    /// one: status bit 5 clear, the command refused).
    pub flap: bool,
    /// The flap watchdog's time: a non-zero command not renewed for this long goes to 0.
    pub flap_watchdog: Duration,
    /// Channels declared and sent: [`N_CHANNELS`], or [`N_CHANNELS_BEFORE_FLAP`] for firmware
    /// from before the flap encoder (the first 8; such a device has no flap either).
    pub channels: usize,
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
            remote: true,
            flap: true,
            flap_watchdog: Duration::from_millis(FLAP_WATCHDOG_MS),
            channels: N_CHANNELS,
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
    /// `flap` commands carried out (sent to the servo).
    pub flap_commands: u64,
    /// `flap` commands refused (no flap, or `--no-flap`).
    pub flap_refused: u64,
    /// Times the flap watchdog fired (a held command replaced by 0).
    pub watchdog_trips: u64,
    /// The flap command held when the emulator stopped, rad.
    pub flap_command_rad: f64,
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
    source: Box<dyn DeviceModel>,
    cfg: EmulatorConfig,
    endpoint: Endpoint,
    conn: Option<Conn>,
    /// Counts subtracted by tare and zero.
    zero: [i32; N_CHANNELS],
    last_counts: [i32; N_CHANNELS],
    seq: [u32; 4],
    streaming: bool,
    report: EmulatorReport,
    faults: FaultInjector,
    tx: Vec<u8>,
    tx_pos: usize,
    scratch: Vec<u8>,
    decoder: Decoder,
    device_time_s: f64,
    /// The flap command held, rad, and when it came.
    flap_cmd_rad: f64,
    flap_cmd_at: Instant,
    /// The watchdog fired since the last flap command (status bit 6).
    watchdog_fired: bool,
}

impl Emulator {
    fn build(
        source: Box<dyn DeviceModel>,
        cfg: EmulatorConfig,
        endpoint: Endpoint,
        conn: Conn,
    ) -> Emulator {
        let faults = FaultInjector::new(cfg.faults);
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
            faults,
            tx: Vec::with_capacity(TX_QUEUE_BYTES),
            tx_pos: 0,
            scratch: Vec::with_capacity(2048),
            decoder: Decoder::new(),
            device_time_s: 0.0,
            flap_cmd_rad: 0.0,
            flap_cmd_at: Instant::now(),
            watchdog_fired: false,
        }
    }

    fn check(cfg: &EmulatorConfig, source: &dyn DeviceModel) -> Result<(), EmulatorError> {
        cfg.faults.validate().map_err(EmulatorError::Config)?;
        if cfg.channels != N_CHANNELS && cfg.channels != N_CHANNELS_BEFORE_FLAP {
            return Err(EmulatorError::Config(format!(
                "channels: {} declared; the device declares {N_CHANNELS} (with the flap \
                 encoder) or {N_CHANNELS_BEFORE_FLAP} (firmware before it)",
                cfg.channels
            )));
        }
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
        source: Box<dyn DeviceModel>,
        cfg: EmulatorConfig,
        link: Option<PathBuf>,
    ) -> Result<Emulator, EmulatorError> {
        Self::check(&cfg, source.as_ref())?;
        let endpoint = Endpoint::Pty {
            link: link.unwrap_or_else(default_link_path),
        };
        let conn = endpoint.open()?;
        Ok(Self::build(source, cfg, endpoint, conn))
    }

    /// An emulator serving a real serial port.
    pub fn on_port(
        source: Box<dyn DeviceModel>,
        cfg: EmulatorConfig,
        path: &str,
        baud: u32,
    ) -> Result<Emulator, EmulatorError> {
        Self::check(&cfg, source.as_ref())?;
        let endpoint = Endpoint::Port {
            path: path.to_string(),
            baud,
        };
        let conn = endpoint.open()?;
        Ok(Self::build(source, cfg, endpoint, conn))
    }

    /// The path a reader opens: the pty symlink, or the serial port.
    pub fn path(&self) -> PathBuf {
        self.endpoint.path()
    }

    pub fn report(&self) -> &EmulatorReport {
        &self.report
    }

    fn info(&self) -> DeviceInfo {
        let cal = self.source.calibration();
        DeviceInfo {
            firmware: self.cfg.firmware,
            sample_rate_mhz: (self.source.sample_rate_hz() * 1000.0).round() as u32,
            channels: Channel::ALL[..self.cfg.channels]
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
        let st = self.source.status();
        RigStatus {
            streaming: self.streaming,
            takes_tunnel_speed: st.takes_tunnel_speed && self.cfg.remote,
            takes_kick: st.takes_kick && self.cfg.remote,
            has_flap: self.has_flap(),
            watchdog: self.watchdog_fired,
            ..st
        }
    }

    /// The device has a flap it drives (the model has one, and not `--no-flap`).
    fn has_flap(&self) -> bool {
        self.cfg.flap && self.cfg.channels == N_CHANNELS && self.source.has_flap()
    }

    /// A `flap` command: to the servo and the watchdog re-armed, or refused without a flap.
    fn flap(&mut self, microradians: i32) -> AckResult {
        if !self.has_flap() {
            self.report.flap_refused += 1;
            tracing::info!("emulated rig: flap refused (no flap fitted)");
            return AckResult::Refused;
        }
        let rad = microradians as f64 * 1e-6;
        self.source.set_flap_command(rad);
        self.flap_cmd_rad = rad;
        self.flap_cmd_at = Instant::now();
        self.watchdog_fired = false;
        self.report.flap_commands += 1;
        AckResult::Ok
    }

    /// The device watchdog: a non-zero flap command older than the watchdog's time is
    /// replaced by 0 (the servo takes the flap to centre at its rate limit).
    fn flap_watchdog(&mut self, now: Instant) {
        if self.flap_cmd_rad != 0.0 && now - self.flap_cmd_at >= self.cfg.flap_watchdog {
            tracing::warn!(
                held_rad = self.flap_cmd_rad,
                "emulated rig: flap watchdog fired, flap to centre"
            );
            self.source.set_flap_command(0.0);
            self.flap_cmd_rad = 0.0;
            self.watchdog_fired = true;
            self.report.watchdog_trips += 1;
        }
    }

    /// A remote command the device takes (`takes`): carried out by the model, or a bad
    /// argument with the rig's reason logged; refused when the device does not take it.
    fn remote(&mut self, takes: bool, cmd: Command, action: RigAction) -> AckResult {
        if !takes {
            tracing::info!(command = cmd.name(), "emulated rig: not taken (refused)");
            return AckResult::Refused;
        }
        match self.source.remote(action) {
            Ok(()) => {
                tracing::info!(?action, "emulated rig: {}", cmd.name());
                AckResult::Ok
            }
            Err(reason) => {
                tracing::warn!(command = cmd.name(), %reason, "emulated rig: bad argument");
                AckResult::BadArgument
            }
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
        if !protect && self.faults.drop_frame() {
            self.report.frames_dropped += 1;
            self.report.sample_frames_dropped += is_sample as u64;
            return;
        }
        self.scratch.clear();
        if !protect && self.faults.garbage(&mut self.scratch) {
            self.report.garbage_bursts += 1;
        }
        let start = self.scratch.len();
        encode_frame(&Frame { seq, body }, &mut self.scratch).expect("device frames encode");
        let corrupted = !protect && self.faults.corrupt(&mut self.scratch[start..]);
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
            Command::PpdsGust { on } => {
                self.source.apply(RigAction::PpdsGust(on));
                AckResult::Ok
            }
            Command::PpdsFrequency { millihertz } => {
                if (1..=MAX_PPDS_FREQUENCY_MHZ).contains(&millihertz) {
                    self.source
                        .apply(RigAction::PpdsFrequency(millihertz as f64 / 1000.0));
                    AckResult::Ok
                } else {
                    AckResult::BadArgument
                }
            }
            Command::PpdsAmplitude { millidegrees } => {
                if millidegrees <= MAX_PPDS_AMPLITUDE_MDEG {
                    let rad = (millidegrees as f64 / 1000.0).to_radians();
                    self.source.apply(RigAction::PpdsAmplitude(rad));
                    AckResult::Ok
                } else {
                    AckResult::BadArgument
                }
            }
            Command::TunnelSpeed { mm_per_s } => {
                let takes = self.status().takes_tunnel_speed;
                if takes && mm_per_s > MAX_TUNNEL_SPEED_MM_S {
                    tracing::warn!(mm_per_s, "emulated rig: tunnel-speed above 60000 mm/s");
                    AckResult::BadArgument
                } else {
                    let u = mm_per_s as f64 / 1000.0;
                    self.remote(takes, cmd, RigAction::Speed(u))
                }
            }
            Command::Kick { axis, size } => {
                let takes = self.status().takes_kick;
                let x = size as f64 * 1e-6;
                let action = match axis {
                    Axis::Plunge => RigAction::KickPlunge(x),
                    Axis::Pitch => RigAction::KickPitch(x),
                };
                self.remote(takes, cmd, action)
            }
            Command::Flap { microradians } => self.flap(microradians),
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
            rate_changed |= self.receive(&buf[..n]);
        }
    }

    /// Handles bytes as if read from the port: the commands among them that pass every check
    /// (COBS, CRC, version, layout) are carried out and acknowledged; anything else is
    /// dropped. True if the sample rate changed.
    pub fn receive(&mut self, bytes: &[u8]) -> bool {
        let mut cmds = Vec::new();
        self.decoder.feed(bytes, |r| {
            if let Ok(Frame {
                seq,
                body: Body::Command(c),
            }) = r
            {
                cmds.push((seq, c));
            }
        });
        let mut rate_changed = false;
        for (seq, c) in cmds {
            rate_changed |= self.on_command(seq, c);
        }
        rate_changed
    }

    /// The flap command the device holds, rad (0 after the watchdog fired).
    pub fn flap_command_rad(&self) -> f64 {
        self.flap_cmd_rad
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
        self.conn = Some(self.endpoint.open()?);
        Ok(())
    }

    /// Runs until `stop` is set or the configured duration ends; returns the report.
    pub fn run(&mut self, stop: &AtomicBool) -> Result<EmulatorReport, EmulatorError> {
        let start = Instant::now();
        let mut pace = Pace::new(start, self.source.sample_rate_hz());
        let mut link = LinkPlan::new(&self.cfg);
        let mut sched = 0usize;
        let info = self.info();
        self.queue(Body::Info(info), true);
        let st = self.status();
        self.queue(Body::Status(st), true);
        let mut status = StatusClock {
            last: st,
            next: start,
        };
        while !stop.load(Ordering::SeqCst) {
            let now = Instant::now();
            if self.cfg.duration.is_some_and(|d| now - start >= d) {
                break;
            }
            self.connection(&mut link, now - start, now)?;
            self.flap_watchdog(now);
            match self.poll_commands() {
                Ok(true) => pace = Pace::new(Instant::now(), self.source.sample_rate_hz()),
                Ok(false) => {}
                Err(e) => tracing::warn!("emulator: read failed: {e}"),
            }
            while pace.sample_due(Instant::now()) {
                self.device_time_s += pace.period_s;
                sched = self.apply_schedule(sched, (Instant::now() - start).as_secs_f64());
                self.produce_sample();
            }
            self.send_status(&mut status);
            if let Err(e) = self.write_pending() {
                tracing::warn!("emulator: write failed: {e}");
                if let Endpoint::Port { .. } = self.endpoint {
                    self.disconnect();
                    link.down_until = Some(Instant::now() + self.cfg.disconnect_for);
                }
            }
            pace.nap();
        }
        let _ = self.write_pending();
        self.report.flap_command_rad = self.flap_cmd_rad;
        Ok(self.report.clone())
    }

    /// The configured disconnection: drops the connection once, and re-creates it when the
    /// disconnection is over (announcing the device again with an info frame).
    fn connection(
        &mut self,
        link: &mut LinkPlan,
        elapsed: Duration,
        now: Instant,
    ) -> Result<(), EmulatorError> {
        if link
            .disconnect_after
            .take_if(|after| elapsed >= *after)
            .is_some()
        {
            self.disconnect();
            link.down_until = Some(now + self.cfg.disconnect_for);
        }
        if link.down_until.take_if(|until| now >= *until).is_some() {
            self.reconnect()?;
            let info = self.info();
            self.queue(Body::Info(info), true);
        }
        Ok(())
    }

    /// Applies the schedule's actions due by `elapsed_s` from item `next` on; returns the
    /// next item not applied.
    fn apply_schedule(&mut self, mut next: usize, elapsed_s: f64) -> usize {
        let items = &self.cfg.schedule.items;
        while next < items.len() && items[next].0 <= elapsed_s {
            self.source.apply(items[next].1);
            next += 1;
        }
        next
    }

    /// One sample period of the rig: its counts, sent while streaming (up to
    /// [`EmulatorConfig::max_samples`], the last of which is never faulted).
    fn produce_sample(&mut self) {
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
            let n = self.cfg.channels;
            self.queue(Body::Sample(RawSample::new(ts, &counts[..n])), last);
        }
    }

    /// A status frame after every change and every [`EmulatorConfig::status_interval`].
    fn send_status(&mut self, clock: &mut StatusClock) {
        let st = self.status();
        if st != clock.last || Instant::now() >= clock.next {
            self.queue(Body::Status(st), false);
            clock.last = st;
            clock.next = Instant::now() + self.cfg.status_interval;
        }
    }
}

/// Real-time pacing of the samples: sample `k` is due at `base + k * period`.
struct Pace {
    base: Instant,
    period: Duration,
    period_s: f64,
    /// Samples produced since `base`.
    k: u64,
}

impl Pace {
    fn new(base: Instant, rate_hz: f64) -> Pace {
        // The rate is the profile's, checked when it was read; a rate that is not (zero,
        // negative, NaN) paces at 1 kHz rather than panic in the emulator's thread.
        let period = Duration::try_from_secs_f64(1.0 / rate_hz)
            .ok()
            .filter(|d| !d.is_zero())
            .unwrap_or(Duration::from_millis(1));
        Pace {
            base,
            period,
            period_s: period.as_secs_f64(),
            k: 0,
        }
    }

    fn next_due(&self) -> Instant {
        self.base + self.period.mul_f64(self.k as f64 + 1.0)
    }

    /// Whether the next sample is due at `now`; counts it if so.
    fn sample_due(&mut self, now: Instant) -> bool {
        let due = self.next_due() <= now;
        self.k += due as u64;
        due
    }

    /// Sleeps until the next sample, at most 2 ms (to poll commands and drain the queue).
    fn nap(&self) {
        let next = self.next_due();
        let now = Instant::now();
        if next > now {
            std::thread::sleep((next - now).min(Duration::from_millis(2)));
        }
    }
}

/// The configured disconnection: when it starts (until it has), and when it ends.
struct LinkPlan {
    disconnect_after: Option<Duration>,
    down_until: Option<Instant>,
}

impl LinkPlan {
    fn new(cfg: &EmulatorConfig) -> LinkPlan {
        LinkPlan {
            disconnect_after: cfg.disconnect_after,
            down_until: None,
        }
    }
}

/// The last status sent and when the next periodic one is due.
struct StatusClock {
    last: RigStatus,
    next: Instant,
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
