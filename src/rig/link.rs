//! The live link to the rig: a reader thread that owns the serial port, decodes frames,
//! converts counts to engineering units, tracks sequence numbers and reconnects by itself.
//!
//! Events reach the console through a **bounded `tokio::sync::mpsc` channel**
//! ([`RigLink::events`]): `recv().await` in the async console loop, `blocking_recv()` or
//! `try_recv()` from plain threads (as [`acquire`] does). The reader thread never blocks on
//! it: if the consumer falls [`LinkConfig::channel_capacity`] events behind, new events are
//! dropped and counted in [`LinkStats::events_dropped`].
//!
//! Calibration: by default the **profile's calibration wins** ([`CalSource::Profile`]): it is
//! the lab's calibrated record and the one stored with recordings. A device-info frame whose
//! scale or offset differs from it (by more than 1 part in 10^6) raises a
//! [`LinkEvent::Warning`] naming the channel. With [`CalSource::Device`] the device's factors
//! are used from its first info frame on.

use super::decoder::{DecodeError, Decoder, DecoderStats, SeqTracker, SeqVerdict, tracker_index};
use super::latency::{LatencyRecorder, LatencySummary};
use super::protocol::{
    Ack, Body, Command, DeviceInfo, Frame, RawSample, RigStatus, encode_frame, kind,
};
use crate::model::Profile;
use crate::sim::channels::{
    Calibration, Channel, N_CHANNELS, N_CHANNELS_BEFORE_FLAP, Sample, speed_from_pitot,
};
use serde::{Deserialize, Serialize};
use std::io::{Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use tokio::sync::mpsc;

/// What the link reports, in stream order.
#[derive(Debug, Clone, PartialEq)]
pub enum LinkEvent {
    /// A device-info frame.
    Info(DeviceInfo),
    /// A sample in engineering units.
    Sample(Sample),
    /// A status frame.
    Status(RigStatus),
    /// `lost` samples are missing before the next sample (sequence gap: corrupted or dropped
    /// frames, or a disconnection). Emitted just before that next sample.
    Gap { lost: u64 },
    /// The device restarted (its sample counter went back to 0, or it announced itself again
    /// with info frame 0): an unknown number of samples may be missing; times continue from
    /// the last sample. With the device's own clock at the last sample before and at the
    /// first after, s.
    DeviceRestart {
        previous_device_t_s: f64,
        device_t_s: f64,
    },
    /// The port failed or went silent; the link retries opening it.
    LinkLost { reason: String },
    /// The port is open again.
    Reconnected,
    /// A command acknowledgement.
    Ack(Ack),
    /// Something worth telling the operator (calibration mismatch, bad sample frame).
    Warning { message: String },
}

/// What the host runs on the link's reader thread on every event as it is decoded, in stream
/// order, before the event is queued for the console: it may rewrite the event (a sample's
/// time onto the session's timeline) and answer a sample with a flap command at once
/// ([`FlapOut::send_flap`]): the armed loop steps there, apart from the console's rendering
/// and polling. It must not block: the reader thread does nothing else meanwhile.
pub trait LinkFilter: Send {
    fn event(&mut self, event: &mut LinkEvent, out: &mut FlapOut<'_>);
}

/// A filter's way to the device: a flap command answering the sample just read.
pub struct FlapOut<'a> {
    shared: &'a Shared,
    port: &'a str,
    arrived: Instant,
    buf: &'a mut Vec<u8>,
}

impl FlapOut<'_> {
    /// When the read that completed the event returned.
    pub fn arrived(&self) -> Instant {
        self.arrived
    }

    /// Writes a `flap` command (rad) to the port at once, on the reader thread (no hand-off
    /// to the writer), answering the event being filtered: its loop latency is measured from
    /// that read to the write's return. Refused as [`RigLink::send_flap`] refuses; a failed
    /// write drops the link as the writer's does.
    pub fn send_flap(&mut self, rad: f64) -> Result<(), RigError> {
        let cmd = flap_command(rad, self.port)?;
        check_command(self.shared, self.port, cmd)?;
        write_command(
            self.shared,
            Queued {
                cmd,
                answers: Some(self.arrived),
            },
            self.buf,
        );
        Ok(())
    }
}

fn flap_command(rad: f64, port: &str) -> Result<Command, RigError> {
    Command::flap_rad(rad).ok_or(RigError::Refused {
        port: port.to_string(),
        command: "flap",
        reason: "the command is not finite or beyond +-30 deg (+-523599 urad)",
    })
}

/// The real-time priority (`SCHED_FIFO`, 1-99) the reader thread asks for when a filter steps
/// a loop there: above every ordinary thread (the console's drawing, a compile beside it), so
/// a sample is answered within its period however busy the machine; below the kernel's own
/// real-time threads (50 and up on a `PREEMPT_RT` kernel's interrupt threads), so the serial
/// port's interrupt is served first.
pub const READER_RT_PRIORITY: i32 = 40;

/// Asks real-time priority for the calling thread: what it got, or why not.
#[cfg(target_os = "linux")]
fn raise_priority() -> String {
    let param = libc::sched_param {
        sched_priority: READER_RT_PRIORITY,
    };
    // SAFETY: `pthread_self()` is the calling thread, and `param` a valid `sched_param` that
    // outlives the call; the call changes only that thread's scheduling.
    let r = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if r == 0 {
        format!("real-time (SCHED_FIFO {READER_RT_PRIORITY})")
    } else {
        format!(
            "normal: real-time priority refused ({}); allow it with `rtprio {READER_RT_PRIORITY}` \
             for this user in /etc/security/limits.conf, or CAP_SYS_NICE",
            std::io::Error::from_raw_os_error(r)
        )
    }
}

#[cfg(not(target_os = "linux"))]
fn raise_priority() -> String {
    "normal (real-time priority is asked for on Linux only)".to_string()
}

/// Which scale factors convert counts to engineering units.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum CalSource {
    #[default]
    Profile,
    Device,
}

/// Link counters, a snapshot of which [`RigLink::stats`] returns.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct LinkStats {
    /// Samples delivered.
    pub samples: u64,
    /// Frames that passed every check.
    pub frames_good: u64,
    /// Rejected runs of bytes, all reasons (the sum of the counters below).
    pub frames_bad: u64,
    pub crc_errors: u64,
    pub cobs_errors: u64,
    pub oversize: u64,
    pub truncated: u64,
    pub bad_version: u64,
    pub unknown_kind: u64,
    pub malformed: u64,
    /// Samples missing from sequence gaps.
    pub samples_lost: u64,
    /// Gap events.
    pub gaps: u64,
    /// Frames dropped as repeats (any type).
    pub repeats: u64,
    /// Non-sample frames missing from sequence gaps.
    pub other_frames_lost: u64,
    /// Device restarts detected.
    pub restarts: u64,
    /// Sample sequence jumps the device time stamps do not bear out (a forged or corrupted
    /// sequence number that passed the CRC): the counter is followed from there on, and no
    /// samples are counted lost.
    pub resyncs: u64,
    /// Times the link was lost.
    pub link_losses: u64,
    /// Times the port was reopened after a loss.
    pub reconnects: u64,
    /// Bytes read from the port.
    pub bytes: u64,
    /// Events dropped because the consumer fell behind.
    pub events_dropped: u64,
    /// Commands written.
    pub commands_sent: u64,
    /// Commands not queued because the command queue was full (the writer fell
    /// [`COMMAND_QUEUE`] commands behind), or not written because the link went down first.
    #[serde(default)]
    pub commands_dropped: u64,
    /// `flap` commands written.
    #[serde(default)]
    pub flap_commands_sent: u64,
    /// The host loop's latency, from the arrival of the sample a flap command answers to the
    /// command's departure ([`super::latency`]).
    #[serde(default)]
    pub loop_latency: LatencySummary,
    /// The reader thread's scheduling: with a [`LinkFilter`] (the armed loop steps there) it
    /// asks for real-time priority ([`READER_RT_PRIORITY`]); what it got, or why not. Empty
    /// without a filter.
    #[serde(default)]
    pub reader_priority: String,
    pub connected: bool,
    pub last_error: Option<String>,
    /// The latest device info.
    pub device: Option<DeviceInfo>,
    /// The latest device info declares the flap encoder (channel 8 `flap`): without it (a
    /// device of 8 channels) the samples' flap channel is absent (filled with 0 counts, not
    /// measured).
    #[serde(default)]
    pub flap_channel: bool,
    /// The latest status.
    pub status: Option<RigStatus>,
    /// Time of the latest sample, s.
    pub last_sample_t_s: f64,
    /// Tunnel speed from the latest pitot reading, m/s.
    pub speed_m_s: f64,
}

impl LinkStats {
    fn absorb_decoder(&mut self, d: &DecoderStats) {
        self.frames_good = d.frames_good;
        self.crc_errors = d.crc_errors;
        self.cobs_errors = d.cobs_errors;
        self.oversize = d.oversize;
        self.truncated = d.truncated;
        self.bad_version = d.bad_version;
        self.unknown_kind = d.unknown_kind;
        self.malformed = d.malformed;
        self.frames_bad = d.frames_bad();
        self.bytes = d.bytes;
    }
}

/// Errors of the link.
#[derive(Debug, thiserror::Error)]
pub enum RigError {
    #[error("{port}: cannot open serial port: {message}")]
    Open { port: String, message: String },
    #[error("{port}: not connected (the link is retrying)")]
    NotConnected { port: String },
    #[error("the link's reader thread has stopped")]
    Closed,
    #[error("{port}: {command} refused: {reason}")]
    Refused {
        port: String,
        command: &'static str,
        reason: &'static str,
    },
    #[error(
        "{port}: {command} dropped: the command queue is full ({COMMAND_QUEUE} commands behind)"
    )]
    QueueFull { port: String, command: &'static str },
    #[error("{0}")]
    Config(String),
}

/// How to run the link.
#[derive(Debug, Clone)]
pub struct LinkConfig {
    pub port: String,
    pub baud: u32,
    pub cal: Calibration,
    pub cal_source: CalSource,
    /// Air density for the tunnel speed, kg/m^3.
    pub rho_kg_m3: f64,
    /// Poll interval of the reader when no byte arrives.
    pub read_timeout: Duration,
    /// Pause between attempts to reopen a lost port.
    pub retry_interval: Duration,
    /// No byte for this long while samples are expected counts as a lost link.
    pub silence_timeout: Duration,
    /// On every (re)connection send `RequestInfo` and `Start`.
    pub auto_start: bool,
    /// Capacity of the event channel.
    pub channel_capacity: usize,
}

impl LinkConfig {
    pub fn new(port: &str, baud: u32, cal: Calibration) -> LinkConfig {
        LinkConfig {
            port: port.to_string(),
            baud,
            cal,
            cal_source: CalSource::Profile,
            rho_kg_m3: 1.225,
            read_timeout: Duration::from_millis(10),
            retry_interval: Duration::from_millis(250),
            silence_timeout: Duration::from_secs(2),
            auto_start: true,
            channel_capacity: 1 << 16,
        }
    }

    /// Calibration and air density from a profile.
    pub fn from_profile(port: &str, baud: u32, profile: &Profile) -> LinkConfig {
        let mut c = LinkConfig::new(port, baud, Calibration::from_profile(profile));
        c.rho_kg_m3 = profile.air.rho_kg_m3;
        c
    }
}

/// Turns decoded frames into events and keeps the counters: the link's logic without a port.
pub struct LinkCore {
    decoder: Decoder,
    trackers: [SeqTracker; 4],
    cal: Calibration,
    cal_source: CalSource,
    rho: f64,
    stats: LinkStats,
    /// `t_s = t_offset + (timestamp_us - epoch_us) / 1e6`.
    epoch_us: Option<u64>,
    t_offset: f64,
    period_s: f64,
    last_ts_us: u64,
    /// Info frame 0 came out of turn (the device booted again): its next sample begins anew.
    booted: bool,
    /// The port was reopened: the first sample may be a new device's, numbered from 0 again.
    reopened: bool,
}

impl LinkCore {
    pub fn new(cal: Calibration, cal_source: CalSource, rho_kg_m3: f64) -> LinkCore {
        LinkCore {
            decoder: Decoder::new(),
            trackers: [SeqTracker::new(); 4],
            cal,
            cal_source,
            rho: rho_kg_m3,
            stats: LinkStats::default(),
            epoch_us: None,
            t_offset: 0.0,
            period_s: 1e-3,
            last_ts_us: 0,
            booted: false,
            reopened: false,
        }
    }

    pub fn stats(&self) -> &LinkStats {
        &self.stats
    }

    pub fn stats_mut(&mut self) -> &mut LinkStats {
        &mut self.stats
    }

    pub fn calibration(&self) -> &Calibration {
        &self.cal
    }

    /// The port was lost: drop any partial frame.
    pub fn link_lost(&mut self) {
        self.reopened = true;
        self.decoder.reset();
        self.stats.absorb_decoder(self.decoder.stats());
    }

    /// Feeds bytes read from the port; `emit` receives the events in order.
    pub fn feed(&mut self, bytes: &[u8], mut emit: impl FnMut(LinkEvent)) {
        let mut decoder = std::mem::replace(&mut self.decoder, Decoder::placeholder());
        decoder.feed(bytes, |r| match r {
            Ok(frame) => self.on_frame(frame, &mut emit),
            Err(e) => self.on_error(e),
        });
        self.decoder = decoder;
        self.stats.absorb_decoder(self.decoder.stats());
    }

    fn on_error(&mut self, e: DecodeError) {
        self.stats.last_error = Some(e.to_string());
    }

    fn on_frame(&mut self, frame: Frame, emit: &mut impl FnMut(LinkEvent)) {
        let k = frame.body.kind();
        let Some(ti) = tracker_index(k) else {
            // A command frame coming from the device side: not ours; ignore it.
            self.stats.last_error = Some(format!(
                "unexpected {} frame from the device",
                crate::rig::protocol::kind_name(k)
            ));
            return;
        };
        let mut verdict = self.trackers[ti].observe(frame.seq);
        if let Body::Sample(raw) = &frame.body {
            verdict = self.after_boot(verdict, frame.seq, raw.timestamp_us);
        }
        match verdict {
            SeqVerdict::Repeat => {
                self.stats.repeats += 1;
                return;
            }
            SeqVerdict::Gap(n) if k != kind::SAMPLE => self.stats.other_frames_lost += n as u64,
            _ => {}
        }
        match frame.body {
            Body::Sample(raw) => self.on_sample(raw, verdict, emit),
            Body::Info(info) => {
                if k == kind::INFO
                    && frame.seq == 0
                    && verdict != SeqVerdict::First
                    && verdict != SeqVerdict::InOrder
                {
                    // The device booted again; its sample counter restarts too, and its
                    // next sample is a restart's.
                    self.trackers[1].reset();
                    self.booted = true;
                }
                self.on_info(info, emit)
            }
            Body::Status(st) => {
                self.stats.status = Some(st);
                emit(LinkEvent::Status(st));
            }
            Body::Ack(a) => emit(LinkEvent::Ack(a)),
            Body::Command(_) => {}
        }
    }

    fn on_info(&mut self, info: DeviceInfo, emit: &mut impl FnMut(LinkEvent)) {
        if info.sample_rate_mhz > 0 {
            self.period_s = 1000.0 / info.sample_rate_mhz as f64;
        }
        let n = info.channels.len();
        if n == N_CHANNELS_BEFORE_FLAP {
            emit(LinkEvent::Warning {
                message: format!(
                    "device declares {n} channels, without the flap encoder: its flap is \
                     absent (no flap commands; the flap channel is not measured)"
                ),
            });
        } else if n != N_CHANNELS {
            emit(LinkEvent::Warning {
                message: format!(
                    "device declares {} channels; flutterlab expects {N_CHANNELS}",
                    info.channels.len()
                ),
            });
        }
        for (i, c) in info.channels.iter().enumerate().take(N_CHANNELS) {
            let expected = Channel::ALL[i].name();
            if c.name != expected {
                emit(LinkEvent::Warning {
                    message: format!(
                        "device channel {i} is `{}`; flutterlab expects `{expected}`",
                        c.name
                    ),
                });
            }
        }
        match self.cal_source {
            CalSource::Device => {
                if n == N_CHANNELS || n == N_CHANNELS_BEFORE_FLAP {
                    for (i, c) in info.channels.iter().enumerate() {
                        self.cal.scale[i] = c.scale;
                        self.cal.offset[i] = c.offset;
                    }
                }
            }
            CalSource::Profile => {
                for (i, c) in info.channels.iter().enumerate().take(N_CHANNELS) {
                    let (ps, po) = (self.cal.scale[i], self.cal.offset[i]);
                    let differs = |a: f64, b: f64| {
                        (a - b).abs() > 1e-6 * a.abs().max(b.abs()) && (a - b).abs() > 1e-12
                    };
                    if differs(ps, c.scale) || differs(po, c.offset) {
                        emit(LinkEvent::Warning {
                            message: format!(
                                "channel `{}`: device calibration {} {} per count + {} differs from the profile's {} per count + {}; using the profile's",
                                c.name, c.scale, c.unit, c.offset, ps, po
                            ),
                        });
                    }
                }
            }
        }
        self.stats.flap_channel = info
            .channels
            .get(Channel::Flap as usize)
            .is_some_and(|c| c.name == Channel::Flap.name());
        self.stats.device = Some(info.clone());
        emit(LinkEvent::Info(info));
    }

    /// A sample's verdict after a boot or a reopened port. After info frame 0 out of turn, the
    /// counter's first sample is a restart's; on a reopened port, a sample the counter takes
    /// for a repeat (or a gap) but whose clock is behind the last sample's is a new device's, numbered
    /// from 0 again (taken for repeats, its samples would be dropped until its counter
    /// caught up with the old one, and the times then joined to the old ones).
    fn after_boot(&mut self, verdict: SeqVerdict, seq: u32, timestamp_us: u64) -> SeqVerdict {
        let booted = std::mem::take(&mut self.booted);
        let reopened = std::mem::take(&mut self.reopened);
        match verdict {
            SeqVerdict::First if booted && self.stats.samples > 0 => SeqVerdict::Restart,
            SeqVerdict::Repeat | SeqVerdict::Gap(_)
                if reopened && timestamp_us < self.last_ts_us =>
            {
                self.trackers[1].reset();
                self.trackers[1].observe(seq);
                SeqVerdict::Restart
            }
            v => v,
        }
    }

    /// Whether a jump of the sample counter by `lost + 1` agrees with the device's clock:
    /// the time stamp must have moved on by as many sample periods (within half a period and
    /// 1 %, the clock's jitter and a rate known only to 1 part in 10^6).
    fn gap_agrees_with_clock(&self, lost: u32, timestamp_us: u64) -> bool {
        if self.stats.samples == 0 || self.epoch_us.is_none() {
            return true;
        }
        let dt_s = (timestamp_us as f64 - self.last_ts_us as f64) * 1e-6;
        let periods = dt_s / self.period_s;
        let want = lost as f64 + 1.0;
        dt_s > 0.0 && (periods - want).abs() <= 0.5 + 0.01 * want
    }

    fn on_sample(&mut self, raw: RawSample, verdict: SeqVerdict, emit: &mut impl FnMut(LinkEvent)) {
        let n = raw.n_channels as usize;
        if n != N_CHANNELS && n != N_CHANNELS_BEFORE_FLAP {
            self.stats.malformed += 1;
            emit(LinkEvent::Warning {
                message: format!(
                    "sample frame carries {} channels; expected {N_CHANNELS} (or \
                     {N_CHANNELS_BEFORE_FLAP} without the flap encoder): dropped",
                    raw.n_channels
                ),
            });
            return;
        }
        match verdict {
            SeqVerdict::Gap(n) if !self.gap_agrees_with_clock(n, raw.timestamp_us) => {
                self.stats.resyncs += 1;
                // Said once, then at every power of ten (a stream of forged frames must not
                // flood the events).
                let r = self.stats.resyncs;
                if power_of_ten(r) {
                    emit(LinkEvent::Warning {
                        message: format!(
                            "sample counter jumped by {} but the device clock by {} us: \
                             resynchronised, no samples counted lost ({r} so far)",
                            n as u64 + 1,
                            raw.timestamp_us as i128 - self.last_ts_us as i128
                        ),
                    });
                }
            }
            SeqVerdict::Gap(n) => {
                self.stats.samples_lost += n as u64;
                self.stats.gaps += 1;
                emit(LinkEvent::Gap { lost: n as u64 });
            }
            SeqVerdict::Restart => {
                self.stats.restarts += 1;
                self.epoch_us = None;
                emit(LinkEvent::DeviceRestart {
                    previous_device_t_s: self.last_ts_us as f64 * 1e-6,
                    device_t_s: raw.timestamp_us as f64 * 1e-6,
                });
            }
            _ => {}
        }
        let epoch = match self.epoch_us {
            Some(e) if raw.timestamp_us >= e => e,
            Some(_) => {
                // Time went backwards without a counter restart: continue from the last time.
                self.t_offset = self.stats.last_sample_t_s + self.period_s;
                self.epoch_us = Some(raw.timestamp_us);
                raw.timestamp_us
            }
            None => {
                if self.stats.samples > 0 {
                    self.t_offset = self.stats.last_sample_t_s + self.period_s;
                }
                self.epoch_us = Some(raw.timestamp_us);
                raw.timestamp_us
            }
        };
        self.last_ts_us = raw.timestamp_us;
        let t_s = self.t_offset + (raw.timestamp_us - epoch) as f64 / 1e6;
        // A device without the flap encoder: its flap channel is 0 counts (absent, as
        // `LinkStats::flap_channel` says).
        let mut counts = [0i32; N_CHANNELS];
        counts[..n].copy_from_slice(&raw.counts[..n]);
        let s = Sample::from_counts(t_s, counts, &self.cal);
        self.stats.samples += 1;
        self.stats.last_sample_t_s = t_s;
        self.stats.speed_m_s = speed_from_pitot(s.get(Channel::Pitot), self.rho);
        emit(LinkEvent::Sample(s));
    }
}

/// 1, 10, 100, ...
fn power_of_ten(mut n: u64) -> bool {
    while n >= 10 && n.is_multiple_of(10) {
        n /= 10;
    }
    n == 1
}

/// Tunnel speed of a sample from its pitot channel, m/s.
pub fn tunnel_speed(sample: &Sample, rho_kg_m3: f64) -> f64 {
    speed_from_pitot(sample.get(Channel::Pitot), rho_kg_m3)
}

/// Commands the link queues for its writer; one more is dropped and counted
/// ([`LinkStats::commands_dropped`]), so that a sender never waits.
pub const COMMAND_QUEUE: usize = 256;

/// The live link: owns the reader thread, which owns the port, and the writer thread, which
/// writes the commands to a clone of it as soon as they are queued. A [`LinkFilter`]'s flap
/// commands are written by the reader thread itself, right after the read they answer.
pub struct RigLink {
    events: Option<mpsc::Receiver<LinkEvent>>,
    cmd_tx: std::sync::mpsc::SyncSender<Queued>,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
    writer: Option<JoinHandle<()>>,
    port: String,
}

/// A command waiting for the writer, with the arrival of the sample it answers (for the
/// loop latency).
struct Queued {
    cmd: Command,
    answers: Option<Instant>,
}

/// How many arrival times of the latest samples the link keeps to match flap commands to.
const ARRIVALS_KEPT: usize = 4096;

struct Shared {
    stats: Mutex<LinkStats>,
    stop: AtomicBool,
    /// The port's write half (a clone of the reader's), `None` while the link is down.
    writer: Mutex<Option<Box<dyn serialport::SerialPort>>>,
    /// The writer's counters and the reason its last write failed (the reader then drops
    /// the link).
    written: Mutex<Written>,
    /// A `Start` was written and no `Stop` since: samples are expected.
    expect_data: AtomicBool,
    /// (sample time on the link, when the read that completed it returned), newest last.
    arrivals: Mutex<std::collections::VecDeque<(f64, Instant)>>,
    /// The next command's sequence number.
    cmd_seq: std::sync::atomic::AtomicU32,
}

#[derive(Default)]
struct Written {
    sent: u64,
    dropped: u64,
    flap_sent: u64,
    latency: LatencyRecorder,
    failed: Option<String>,
}

impl Shared {
    fn new(stats: LinkStats) -> Shared {
        Shared {
            stats: Mutex::new(stats),
            stop: AtomicBool::new(false),
            writer: Mutex::new(None),
            written: Mutex::new(Written::default()),
            expect_data: AtomicBool::new(false),
            arrivals: Mutex::new(std::collections::VecDeque::with_capacity(ARRIVALS_KEPT)),
            cmd_seq: std::sync::atomic::AtomicU32::new(0),
        }
    }

    fn written(&self) -> std::sync::MutexGuard<'_, Written> {
        self.written.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn set_writer(&self, port: Option<Box<dyn serialport::SerialPort>>) {
        *self.writer.lock().unwrap_or_else(|p| p.into_inner()) = port;
    }

    /// The writer's counters over a snapshot of the reader's; with `latency`, the loop
    /// latency's summary too (its percentile sorts the window, under the writer's lock).
    fn merge_written(&self, s: &mut LinkStats, latency: bool) {
        let w = self.written();
        s.commands_sent = w.sent;
        s.commands_dropped = w.dropped;
        s.flap_commands_sent = w.flap_sent;
        if latency {
            s.loop_latency = w.latency.summary();
        }
    }

    /// When the sample of link time `t_s` arrived (the newest if `None`).
    fn arrival(&self, t_s: Option<f64>) -> Option<Instant> {
        let a = self.arrivals.lock().unwrap_or_else(|p| p.into_inner());
        match t_s {
            None => a.back().map(|x| x.1),
            Some(t) => a.iter().rev().find(|x| x.0 == t).map(|x| x.1),
        }
    }
}

impl Shared {
    /// The counters. A lock poisoned by a reader thread that panicked holding it gives the
    /// last counters with the link down and why, not a panic in the console.
    fn stats(&self) -> std::sync::MutexGuard<'_, LinkStats> {
        self.stats.lock().unwrap_or_else(|poisoned| {
            let mut s = poisoned.into_inner();
            s.connected = false;
            s.last_error =
                Some("the link's reader thread stopped unexpectedly (it panicked)".into());
            s
        })
    }
}

fn open_port(cfg: &LinkConfig) -> Result<Box<dyn serialport::SerialPort>, String> {
    serialport::new(&cfg.port, cfg.baud)
        .timeout(cfg.read_timeout)
        .open()
        .map_err(|e| e.to_string())
}

impl RigLink {
    /// Opens the port with the profile-free defaults of [`LinkConfig::new`].
    pub fn open(port: &str, baud: u32, cal: Calibration) -> Result<RigLink, RigError> {
        RigLink::open_with(LinkConfig::new(port, baud, cal))
    }

    /// Opens the port (an error if it cannot be opened now) and starts the reader thread.
    pub fn open_with(cfg: LinkConfig) -> Result<RigLink, RigError> {
        RigLink::open_filtered(cfg, None)
    }

    /// As [`RigLink::open_with`], with a [`LinkFilter`] run on the reader thread on every
    /// event before it is queued.
    pub fn open_filtered(
        cfg: LinkConfig,
        filter: Option<Box<dyn LinkFilter>>,
    ) -> Result<RigLink, RigError> {
        if cfg.channel_capacity == 0 {
            return Err(RigError::Config(
                "channel capacity must be at least 1".into(),
            ));
        }
        if cfg.baud == 0 {
            return Err(RigError::Config(format!(
                "{}: baud rate must be positive",
                cfg.port
            )));
        }
        let port = open_port(&cfg).map_err(|message| RigError::Open {
            port: cfg.port.clone(),
            message,
        })?;
        let (ev_tx, ev_rx) = mpsc::channel(cfg.channel_capacity);
        let (cmd_tx, cmd_rx) = std::sync::mpsc::sync_channel(COMMAND_QUEUE);
        let shared = Arc::new(Shared::new(LinkStats {
            connected: true,
            ..LinkStats::default()
        }));
        // The write half before either thread starts: a command sent right after opening is
        // written, not taken for one sent while the link was down.
        shared.set_writer(Some(port.try_clone().map_err(|e| RigError::Open {
            port: cfg.port.clone(),
            message: format!("cannot share the port with the writer: {e}"),
        })?));
        let name = cfg.port.clone();
        let sh = shared.clone();
        let writer = std::thread::Builder::new()
            .name(format!("rig-link-tx {name}"))
            .spawn(move || writer_thread(cmd_rx, sh))
            .map_err(|e| RigError::Config(format!("cannot start the writer thread: {e}")))?;
        let sh = shared.clone();
        let hello = cmd_tx.clone();
        let thread = std::thread::Builder::new()
            .name(format!("rig-link {name}"))
            .spawn(move || reader_thread(cfg, port, ev_tx, hello, sh, filter))
            .map_err(|e| RigError::Config(format!("cannot start the reader thread: {e}")))?;
        Ok(RigLink {
            events: Some(ev_rx),
            cmd_tx,
            shared,
            thread: Some(thread),
            writer: Some(writer),
            port: name,
        })
    }

    /// The event channel (`recv().await`, `blocking_recv()`, `try_recv()`).
    ///
    /// # Panics
    /// If [`RigLink::take_events`] took it.
    pub fn events(&mut self) -> &mut mpsc::Receiver<LinkEvent> {
        self.events
            .as_mut()
            .expect("the event receiver was taken with take_events")
    }

    /// Moves the event receiver out (e.g. into a `tokio::select!` loop).
    pub fn take_events(&mut self) -> Option<mpsc::Receiver<LinkEvent>> {
        self.events.take()
    }

    /// Queues a command for the device without waiting: the writer thread writes it at once.
    /// An error while the link is down, when the queue is full (the command is dropped and
    /// counted), and for a `flap` command to a device whose latest status does not say it
    /// has a flap (bit 5). A `flap` command answers the newest sample (its loop latency is
    /// measured from that sample's arrival).
    pub fn send(&self, cmd: Command) -> Result<(), RigError> {
        self.queue(cmd, None)
    }

    /// `flap` for a command in rad, answering the sample of link time `sample_t_s` (the
    /// loop latency is measured from its arrival; the newest sample's if `None`). Refused
    /// when the value is not finite or beyond 30 deg.
    pub fn send_flap(&self, rad: f64, sample_t_s: Option<f64>) -> Result<(), RigError> {
        let cmd = flap_command(rad, &self.port)?;
        self.queue(cmd, sample_t_s)
    }

    /// Whether the device has a flap: its latest status says so (bit 5) and its info frame
    /// declares the flap encoder.
    pub fn has_flap(&self) -> bool {
        let s = self.shared.stats();
        s.flap_channel && s.status.is_some_and(|s| s.has_flap)
    }

    fn queue(&self, cmd: Command, sample_t_s: Option<f64>) -> Result<(), RigError> {
        let answers = match cmd {
            Command::Flap { .. } => self.shared.arrival(sample_t_s),
            _ => None,
        };
        queue_on(&self.shared, &self.cmd_tx, &self.port, cmd, answers)
    }

    /// A snapshot of the counters.
    pub fn stats(&self) -> LinkStats {
        let mut s = self.shared.stats().clone();
        self.shared.merge_written(&mut s, true);
        s
    }

    /// [`RigLink::stats`] without the loop latency's summary (left at its default): the
    /// counters a source's status needs on every poll, without sorting the latency window
    /// under the writer's lock each time.
    pub fn counters(&self) -> LinkStats {
        let mut s = self.shared.stats().clone();
        self.shared.merge_written(&mut s, false);
        s
    }

    pub fn port(&self) -> &str {
        &self.port
    }

    /// Stops the reader thread and closes the port; returns the final counters.
    pub fn close(mut self) -> LinkStats {
        self.stop_thread();
        self.stats()
    }

    fn stop_thread(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        if let Some(t) = self.writer.take() {
            let _ = t.join();
        }
        self.shared.set_writer(None);
    }
}

impl Drop for RigLink {
    fn drop(&mut self) {
        self.stop_thread();
    }
}

/// Queues `cmd` for the writer (answering the read at `answers`, for a flap command's
/// latency), after the checks a command to the device needs: the link is up; a `flap` goes
/// only to a device whose latest status says it has a flap and whose info frame declares its
/// encoder. A full queue drops the command and counts it.
fn queue_on(
    shared: &Shared,
    cmd_tx: &std::sync::mpsc::SyncSender<Queued>,
    port: &str,
    cmd: Command,
    answers: Option<Instant>,
) -> Result<(), RigError> {
    check_command(shared, port, cmd)?;
    match cmd_tx.try_send(Queued { cmd, answers }) {
        Ok(()) => Ok(()),
        Err(std::sync::mpsc::TrySendError::Full(_)) => {
            shared.written().dropped += 1;
            Err(RigError::QueueFull {
                port: port.to_string(),
                command: cmd.name(),
            })
        }
        Err(std::sync::mpsc::TrySendError::Disconnected(_)) => Err(RigError::Closed),
    }
}

/// The checks of [`queue_on`] before a command goes to the device.
fn check_command(shared: &Shared, port: &str, cmd: Command) -> Result<(), RigError> {
    let (connected, status, flap_channel) = {
        let s = shared.stats();
        (s.connected, s.status, s.flap_channel)
    };
    if !connected {
        return Err(RigError::NotConnected {
            port: port.to_string(),
        });
    }
    if let Command::Flap { .. } = cmd {
        let reason = match status {
            None => Some("no status frame from the device yet says it has a flap"),
            Some(st) if !st.has_flap => Some(
                "the device has no flap (status bit 5 clear: no flap servo, or older firmware)",
            ),
            Some(_) if !flap_channel => {
                Some("the device has no flap encoder (its info frame declares no `flap` channel)")
            }
            Some(_) => None,
        };
        if let Some(reason) = reason {
            return Err(RigError::Refused {
                port: port.to_string(),
                command: "flap",
                reason,
            });
        }
    }
    Ok(())
}

/// Writes the queued commands as they come, numbered with the host's counter, to the
/// reader's port clone; measures the loop latency of the `flap` commands.
fn writer_thread(cmd_rx: std::sync::mpsc::Receiver<Queued>, shared: Arc<Shared>) {
    let mut out = Vec::with_capacity(64);
    while !shared.stop.load(Ordering::SeqCst) {
        let q = match cmd_rx.recv_timeout(Duration::from_millis(20)) {
            Ok(q) => q,
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => continue,
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
        };
        write_command(&shared, q, &mut out);
    }
}

/// Writes one command to the port, numbered with the host's counter (shared by the writer
/// thread and a filter's flap commands written on the reader thread), and counts it; a
/// `flap` command's loop latency is measured from the read it answers to the write's return.
/// A failed write is counted and kept for the reader, which then drops the link.
fn write_command(shared: &Shared, q: Queued, out: &mut Vec<u8>) {
    out.clear();
    let mut w = shared.writer.lock().unwrap_or_else(|p| p.into_inner());
    let Some(port) = w.as_mut() else {
        // The link went down after the command was queued.
        drop(w);
        shared.written().dropped += 1;
        return;
    };
    let frame = Frame {
        seq: shared.cmd_seq.fetch_add(1, Ordering::SeqCst),
        body: Body::Command(q.cmd),
    };
    encode_frame(&frame, out).expect("commands always encode");
    let r = port.write_all(out);
    let departed = Instant::now();
    // No flush: on a serial port it is tcdrain, a wait for the bytes to be on the wire (on a
    // pty, for the other side to read them); the kernel sends what was written anyway.
    drop(w);
    let mut wr = shared.written();
    match r {
        Ok(()) => {
            match q.cmd {
                Command::Start => shared.expect_data.store(true, Ordering::SeqCst),
                Command::Stop => shared.expect_data.store(false, Ordering::SeqCst),
                Command::Flap { .. } => {
                    wr.flap_sent += 1;
                    if let Some(a) = q.answers {
                        wr.latency
                            .record(departed.duration_since(a).as_secs_f64() * 1e6);
                    }
                }
                _ => {}
            }
            wr.sent += 1;
        }
        Err(e) => {
            wr.dropped += 1;
            wr.failed = Some(format!("write failed: {e}"));
        }
    }
}

fn reader_thread(
    cfg: LinkConfig,
    port: Box<dyn serialport::SerialPort>,
    ev_tx: mpsc::Sender<LinkEvent>,
    cmd_tx: std::sync::mpsc::SyncSender<Queued>,
    shared: Arc<Shared>,
    mut filter: Option<Box<dyn LinkFilter>>,
) {
    let mut core = LinkCore::new(cfg.cal, cfg.cal_source, cfg.rho_kg_m3);
    if filter.is_some() {
        let got = raise_priority();
        tracing::info!(priority = %got, "rig link reader thread");
        core.stats_mut().reader_priority = got;
    }
    let port_name = cfg.port.clone();
    let mut cmd_buf = Vec::with_capacity(64);
    // Every event through the filter (when there is one), in stream order, then queued.
    let mut emit = |pending: &mut Vec<LinkEvent>, mut e: LinkEvent, arrived: Instant| {
        if let Some(f) = filter.as_mut() {
            let mut out = FlapOut {
                shared: &shared,
                port: &port_name,
                arrived,
                buf: &mut cmd_buf,
            };
            f.event(&mut e, &mut out);
        }
        pending.push(e);
    };
    let mut port = Some(port);
    let mut buf = vec![0u8; 4096];
    let mut last_byte = Instant::now();
    let mut dropped = 0u64;
    let mut pending: Vec<LinkEvent> = Vec::with_capacity(256);
    let mut need_hello = cfg.auto_start;
    let mut arrived: Vec<f64> = Vec::with_capacity(64);

    let publish = |core: &LinkCore, connected: bool, dropped: u64| {
        let mut s = shared.stats();
        *s = core.stats().clone();
        s.connected = connected;
        s.events_dropped = dropped;
        shared.merge_written(&mut s, false);
    };

    while !shared.stop.load(Ordering::SeqCst) {
        let Some(p) = port.as_mut() else {
            // Retry in small steps so that a stop request is seen quickly.
            let until = Instant::now() + cfg.retry_interval;
            while Instant::now() < until && !shared.stop.load(Ordering::SeqCst) {
                std::thread::sleep(Duration::from_millis(10));
            }
            if shared.stop.load(Ordering::SeqCst) {
                break;
            }
            if let Ok(p) = open_port(&cfg) {
                shared.set_writer(p.try_clone().ok());
                port = Some(p);
                core.stats_mut().reconnects += 1;
                emit(&mut pending, LinkEvent::Reconnected, Instant::now());
                last_byte = Instant::now();
                need_hello = cfg.auto_start;
                shared.expect_data.store(false, Ordering::SeqCst);
            }
            dropped += flush(&ev_tx, &mut pending);
            publish(&core, port.is_some(), dropped);
            continue;
        };

        let mut failure: Option<String> = shared.written().failed.take();
        if need_hello {
            for cmd in [Command::RequestInfo, Command::Start] {
                if cmd_tx.try_send(Queued { cmd, answers: None }).is_err() {
                    shared.written().dropped += 1;
                }
            }
            need_hello = false;
        }

        if failure.is_none() {
            match p.read(&mut buf) {
                Ok(0) => failure = Some("port closed (end of file)".into()),
                Ok(n) => {
                    last_byte = Instant::now();
                    arrived.clear();
                    let at = last_byte;
                    core.feed(&buf[..n], |e| {
                        if let LinkEvent::Sample(s) = &e {
                            arrived.push(s.t_s);
                        }
                        emit(&mut pending, e, at)
                    });
                    if !arrived.is_empty() {
                        shared.expect_data.store(true, Ordering::SeqCst);
                        let mut a = shared.arrivals.lock().unwrap_or_else(|p| p.into_inner());
                        for &t in &arrived {
                            if a.len() == ARRIVALS_KEPT {
                                a.pop_front();
                            }
                            a.push_back((t, last_byte));
                        }
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {
                    if shared.expect_data.load(Ordering::SeqCst)
                        && last_byte.elapsed() > cfg.silence_timeout
                    {
                        failure = Some(format!(
                            "no data for {:.1} s",
                            cfg.silence_timeout.as_secs_f64()
                        ));
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => failure = Some(format!("read failed: {e}")),
            }
        }

        if let Some(reason) = failure {
            shared.set_writer(None);
            port = None;
            core.link_lost();
            core.stats_mut().link_losses += 1;
            core.stats_mut().last_error = Some(reason.clone());
            emit(&mut pending, LinkEvent::LinkLost { reason }, Instant::now());
        }
        dropped += flush(&ev_tx, &mut pending);
        publish(&core, port.is_some(), dropped);
    }
}

/// Sends the pending events without blocking; returns how many were dropped.
fn flush(tx: &mpsc::Sender<LinkEvent>, pending: &mut Vec<LinkEvent>) -> u64 {
    let mut dropped = 0;
    for e in pending.drain(..) {
        match tx.try_send(e) {
            Ok(()) => {}
            Err(mpsc::error::TrySendError::Full(_)) => dropped += 1,
            Err(mpsc::error::TrySendError::Closed(_)) => {}
        }
    }
    dropped
}

/// Headless acquisition: opens the link, hands every event to `on_event` for `duration` (or
/// until `stop` is set), then closes the link and returns the final counters.
pub fn acquire_until(
    cfg: LinkConfig,
    duration: Option<Duration>,
    stop: &AtomicBool,
    on_event: impl FnMut(&LinkEvent),
) -> Result<LinkStats, RigError> {
    let link = RigLink::open_with(cfg)?;
    Ok(acquire_on(link, duration, stop, on_event))
}

/// [`acquire_until`] on a link opened already (so that a caller can open its source before
/// it creates its output).
pub fn acquire_on(
    mut link: RigLink,
    duration: Option<Duration>,
    stop: &AtomicBool,
    mut on_event: impl FnMut(&LinkEvent),
) -> LinkStats {
    let start = Instant::now();
    let mut rx = link.take_events().expect("fresh link has its receiver");
    loop {
        if stop.load(Ordering::SeqCst) || duration.is_some_and(|d| start.elapsed() >= d) {
            break;
        }
        match rx.try_recv() {
            Ok(e) => on_event(&e),
            Err(mpsc::error::TryRecvError::Empty) => std::thread::sleep(Duration::from_millis(1)),
            Err(mpsc::error::TryRecvError::Disconnected) => break,
        }
    }
    let stats = link.close();
    // Events already queued when the time ran out are still delivered.
    while let Ok(e) = rx.try_recv() {
        on_event(&e);
    }
    stats
}

/// [`acquire_until`] for a fixed duration.
pub fn acquire(
    cfg: LinkConfig,
    duration: Duration,
    on_event: impl FnMut(&LinkEvent),
) -> Result<LinkStats, RigError> {
    acquire_until(cfg, Some(duration), &AtomicBool::new(false), on_event)
}

#[cfg(test)]
mod poison_tests {
    use super::*;

    fn unthreaded(status: Option<RigStatus>, flap_channel: bool, queue: usize) -> RigLink {
        let shared = Arc::new(Shared::new(LinkStats {
            connected: true,
            status,
            flap_channel,
            ..LinkStats::default()
        }));
        let (cmd_tx, cmd_rx) = std::sync::mpsc::sync_channel(queue);
        // The receiver is kept (nobody drains it): the queue fills.
        std::mem::forget(cmd_rx);
        RigLink {
            events: None,
            cmd_tx,
            shared,
            thread: None,
            writer: None,
            port: "/dev/test".into(),
        }
    }

    #[test]
    fn a_full_command_queue_drops_and_counts_without_waiting() {
        let flap = RigStatus {
            has_flap: true,
            ..RigStatus::default()
        };
        let link = unthreaded(Some(flap), true, 2);
        assert!(link.has_flap());
        link.send_flap(0.01, None).unwrap();
        link.send(Command::Tare).unwrap();
        let e = link.send_flap(0.02, None).unwrap_err();
        assert!(
            matches!(
                e,
                RigError::QueueFull {
                    command: "flap",
                    ..
                }
            ),
            "{e:?}"
        );
        assert!(e.to_string().contains("command queue is full"), "{e}");
        assert_eq!(link.stats().commands_dropped, 1);
        let e = link.send_flap(f64::NAN, None).unwrap_err();
        assert!(e.to_string().contains("not finite"), "{e}");
    }

    #[test]
    fn flap_commands_are_refused_without_the_flap_bit_or_the_flap_channel() {
        for (status, channel, why) in [
            (None, true, "no status frame"),
            (Some(RigStatus::default()), true, "status bit 5 clear"),
            (
                Some(RigStatus {
                    has_flap: true,
                    ..RigStatus::default()
                }),
                false,
                "no flap encoder",
            ),
        ] {
            let link = unthreaded(status, channel, 4);
            assert!(!link.has_flap());
            let e = link.send(Command::flap_rad(0.01).unwrap()).unwrap_err();
            assert!(matches!(e, RigError::Refused { .. }), "{e:?}");
            assert!(e.to_string().contains(why), "{why}: {e}");
            // Other commands still go.
            link.send(Command::Tare).unwrap();
        }
    }

    #[test]
    fn a_reader_thread_that_panicked_holding_the_counters_does_not_panic_the_console() {
        let shared = Arc::new(Shared::new(LinkStats {
            connected: true,
            samples: 7,
            ..LinkStats::default()
        }));
        let sh = shared.clone();
        let reader = std::thread::spawn(move || {
            let _held = sh.stats.lock().unwrap();
            panic!("reader thread fails while publishing");
        });
        assert!(reader.join().is_err());
        assert!(shared.stats.is_poisoned());
        let (cmd_tx, _cmd_rx) = std::sync::mpsc::sync_channel(1);
        let link = RigLink {
            events: None,
            cmd_tx,
            shared,
            thread: None,
            writer: None,
            port: "/dev/test".into(),
        };
        let s = link.stats();
        assert_eq!(s.samples, 7, "the last counters");
        assert!(!s.connected);
        let why = s.last_error.unwrap_or_default();
        assert!(why.contains("reader thread"), "{why}");
        assert!(matches!(
            link.send(Command::Start),
            Err(RigError::NotConnected { .. })
        ));
        assert!(!link.close().connected);
    }
}
