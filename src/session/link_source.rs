//! The rig link as a console source: samples, gaps and link health from `rig::RigLink`.
//! The tunnel speed and the kicks go to the device as its `tunnel-speed` and `kick` commands
//! when its latest status says it takes them (status bits 3 and 4: fan control, a kicker);
//! otherwise, and for the locks and holds, they are worked at the rig, not from the console,
//! and refused with that reason. A device that answers one of those commands with anything
//! but ok raises an alarm naming the command and the result.
//!
//! [`Control::Flap`] goes to the device as its `flap` command (i32 microradians) when its
//! latest status says it has a flap (bit 5), refused otherwise; each answers the newest
//! sample read from the link, so the link measures the loop's latency from that sample's
//! arrival to the command's departure ([`crate::rig::LinkStats::loop_latency`]).
//!
//! The link's reader thread runs this source's [`crate::rig::LinkFilter`] on every event as it
//! is decoded: each sample's device time goes onto the session's timeline there, and an armed
//! loop ([`Source::attach_loop`]) is stepped there on each sample as it arrives, its command
//! queued for the writer at once, whatever the console is doing (drawing a frame, writing the
//! recording). The console polls the events afterwards.

use super::source::{Control, ControlError, Health, Remote, Source, SourceKind, SourceStatus};
use super::timeline::Timeline;
use crate::model::Profile;
use crate::rig::protocol::{MAX_FLAP_URAD, MAX_TUNNEL_SPEED_MM_S, kind, kind_name};
use crate::rig::{
    AckResult, Command, FlapOut, LinkConfig, LinkEvent, LinkFilter, RigError, RigLink, RigStatus,
};
use crate::session::arming::{LinkHealth, SharedLoop};
use crate::sim::Sample;
use std::collections::VecDeque;
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

/// How an alarm for a remote command the device did not carry out begins (the command and
/// the result follow): `the rig did not carry out kick (command 7): result 1, bad argument`.
pub const NOT_CARRIED_OUT: &str = "the rig did not carry out";

pub struct LinkSource {
    link: RigLink,
    events: tokio::sync::mpsc::Receiver<LinkEvent>,
    rate_hz: f64,
    lost: u64,
    alarms: VecDeque<String>,
    plunge_locked: bool,
    pitch_locked: bool,
    /// The latest status frame.
    status: Option<RigStatus>,
    /// Samples that came while waiting for the first status, for the next poll.
    held: Vec<Sample>,
    /// The new link epochs noted by the filter, for the recording and the operator.
    notes: Arc<Mutex<Vec<String>>>,
    /// The armed loop the filter steps, once one is attached.
    armed: Arc<OnceLock<SharedLoop>>,
    /// The link's own events to record as they are (lost, back).
    link_events: VecDeque<crate::record::Event>,
}

/// What runs on the link's reader thread: the session timeline, and the armed loop.
struct SessionFilter {
    /// Device time onto one session timeline across the rig's restarts.
    timeline: Timeline,
    /// When the latest sample arrived (the pause before a new epoch).
    last_sample_at: Option<Instant>,
    notes: Arc<Mutex<Vec<String>>>,
    armed: Arc<OnceLock<SharedLoop>>,
}

impl LinkFilter for SessionFilter {
    fn event(&mut self, event: &mut LinkEvent, out: &mut FlapOut<'_>) {
        match event {
            LinkEvent::Sample(s) => {
                // The time since the last sample arrived: a new epoch keeps the outage.
                let at = out.arrived();
                let pause = self
                    .last_sample_at
                    .map_or(0.0, |t| at.saturating_duration_since(t).as_secs_f64());
                self.last_sample_at = Some(at);
                let (t, change) = self.timeline.map_after_pause(s.t_s, pause);
                if let Some(c) = change {
                    tracing::info!(note = %c.describe(), "new link epoch");
                    self.notes
                        .lock()
                        .unwrap_or_else(|p| p.into_inner())
                        .push(c.describe());
                }
                s.t_s = t;
                if let Some(lp) = self.armed.get() {
                    lp.lock().step(
                        s,
                        &LinkHealth::UP,
                        |c| out.send_flap(c).map_err(|e| e.to_string()),
                        || at.elapsed().as_secs_f64(),
                    );
                }
            }
            // What arrives now is a new epoch, after the outage.
            LinkEvent::Reconnected => self.timeline.restart_next("the link reconnected"),
            // The link continues the rig's new clock after the last sample: its first sample
            // begins a new epoch here all the same (noted as a restart with the rig's own
            // clocks, after the outage), so the analysis does not join it to the old one.
            LinkEvent::DeviceRestart {
                previous_device_t_s,
                device_t_s,
            } => self
                .timeline
                .rig_restarted_next(*previous_device_t_s, *device_t_s),
            LinkEvent::LinkLost { reason } => {
                if let Some(lp) = self.armed.get() {
                    lp.lock().link_lost(reason);
                }
            }
            _ => {}
        }
    }
}

fn result_text(r: AckResult) -> &'static str {
    match r {
        AckResult::Ok => "ok",
        AckResult::BadArgument => "bad argument",
        AckResult::Refused => "refused",
        AckResult::Unknown => "unknown command",
    }
}

impl LinkSource {
    /// Opens the port and starts streaming at the profile's sample rate. Errors name the port.
    pub fn open(port: &str, baud: u32, profile: &Profile) -> Result<LinkSource, RigError> {
        LinkSource::open_with(LinkConfig::from_profile(port, baud, profile), profile)
    }

    /// As [`LinkSource::open`], with the link's settings given (its timeouts, for example).
    pub fn open_with(cfg: LinkConfig, profile: &Profile) -> Result<LinkSource, RigError> {
        let notes = Arc::new(Mutex::new(Vec::new()));
        let armed = Arc::new(OnceLock::new());
        let filter = SessionFilter {
            timeline: Timeline::new(1.0 / profile.rig.sample_rate_hz),
            last_sample_at: None,
            notes: notes.clone(),
            armed: armed.clone(),
        };
        let mut link = RigLink::open_filtered(cfg, Some(Box::new(filter)))?;
        let events = link.take_events().ok_or(RigError::Closed)?;
        if let Some(rate) = Command::set_rate_hz(profile.rig.sample_rate_hz) {
            link.send(rate)?;
        }
        link.send(Command::Start)?;
        Ok(LinkSource {
            link,
            events,
            rate_hz: profile.rig.sample_rate_hz,
            lost: 0,
            alarms: VecDeque::new(),
            plunge_locked: false,
            pitch_locked: false,
            status: None,
            held: Vec::new(),
            notes,
            armed,
            link_events: VecDeque::new(),
        })
    }

    /// The device's latest status frame, if one came.
    pub fn rig_status(&self) -> Option<RigStatus> {
        self.status
    }

    /// Waits up to `timeout` for the device's first status frame (it says what the device
    /// takes); the samples that come meanwhile are kept for the next poll.
    pub fn wait_for_status(&mut self, timeout: Duration) -> Option<RigStatus> {
        let end = Instant::now() + timeout;
        let mut held = std::mem::take(&mut self.held);
        while self.status.is_none() && Instant::now() < end {
            self.poll(0.0, &mut held);
            std::thread::sleep(Duration::from_millis(10));
        }
        self.held = held;
        self.status
    }

    /// Refuses `control` for want of a capability the device's status does not show.
    fn missing(&self, control: &Control, what: &'static str) -> ControlError {
        let reason = match (self.status.is_some(), what) {
            (false, _) => "no status frame from the device yet says it takes it",
            (true, "tunnel-speed") => {
                "the device does not take tunnel-speed (status bit 3 clear): the tunnel speed \
                 is set at the tunnel"
            }
            _ => {
                "the device does not take kick (no kicker, status bit 4 clear): kicks are done \
                 by hand at the wing"
            }
        };
        ControlError::NotHere {
            control: control.clone(),
            on: SourceKind::Rig,
            reason,
        }
    }

    fn send(&self, cmd: Command) -> Result<(), ControlError> {
        self.link
            .send(cmd)
            .map_err(|e| ControlError::Link(e.to_string()))
    }
}

impl Source for LinkSource {
    fn sample_rate_hz(&self) -> f64 {
        self.rate_hz
    }

    fn poll(&mut self, _now_s: f64, out: &mut Vec<Sample>) {
        out.append(&mut self.held);
        while let Ok(ev) = self.events.try_recv() {
            match ev {
                // On the session's timeline already (the filter).
                LinkEvent::Sample(s) => out.push(s),
                LinkEvent::Gap { lost } => self.lost += lost,
                LinkEvent::Status(st) => {
                    self.plunge_locked = st.plunge_locked;
                    self.pitch_locked = st.pitch_locked;
                    self.status = Some(st);
                }
                LinkEvent::LinkLost { reason } => {
                    tracing::warn!(%reason, "rig link lost");
                    self.alarms.push_back(format!("rig link lost: {reason}"));
                    self.link_events
                        .push_back(crate::record::Event::LinkLost { reason });
                }
                LinkEvent::Reconnected => {
                    tracing::info!("rig link back");
                    self.link_events
                        .push_back(crate::record::Event::Reconnected);
                    // Streaming resumes on the device's side; ask again in case it restarted.
                    let _ = self.link.send(Command::Start);
                }
                // The filter began a new epoch; the device is asked to stream again.
                LinkEvent::DeviceRestart { .. } => {
                    let _ = self.link.send(Command::Start);
                }
                // A device that does not match the profile, a frame dropped as malformed, a
                // counter that jumped: the operator and the recording are told.
                LinkEvent::Warning { message } => {
                    tracing::warn!(%message, "rig link");
                    self.alarms.push_back(message);
                }
                LinkEvent::Ack(a)
                    if matches!(
                        a.command_kind,
                        kind::TUNNEL_SPEED
                            | kind::KICK
                            | kind::PPDS_GUST
                            | kind::PPDS_FREQUENCY
                            | kind::PPDS_AMPLITUDE
                            | kind::FLAP
                    ) && a.result != AckResult::Ok =>
                {
                    let message = format!(
                        "{NOT_CARRIED_OUT} {} (command {}): result {}, {}",
                        kind_name(a.command_kind),
                        a.command_seq,
                        a.result.code(),
                        result_text(a.result)
                    );
                    tracing::warn!(%message, "rig command");
                    self.alarms.push_back(message);
                }
                LinkEvent::Info(_) | LinkEvent::Ack(_) => {}
            }
        }
    }

    fn control(&mut self, control: &Control) -> Result<(), ControlError> {
        let remote = self.remote();
        match *control {
            Control::SetSpeed(u) => {
                if !remote.speed {
                    return Err(self.missing(control, "tunnel-speed"));
                }
                let cmd = Command::tunnel_speed_m_s(u).ok_or(ControlError::OutOfRange {
                    on: SourceKind::Rig,
                    what: "speed",
                    value: u,
                    min: 0.0,
                    max: MAX_TUNNEL_SPEED_MM_S as f64 / 1000.0,
                    unit: "m/s",
                })?;
                self.send(cmd)
            }
            Control::Kick { axis, size } => {
                if !remote.kick {
                    return Err(self.missing(control, "kick"));
                }
                let cmd = Command::kick_si(axis, size).ok_or(ControlError::OutOfRange {
                    on: SourceKind::Rig,
                    what: "kick",
                    value: size,
                    min: i32::MIN as f64 * 1e-6,
                    max: i32::MAX as f64 * 1e-6,
                    unit: crate::sim::rig::axis_unit(axis),
                })?;
                self.send(cmd)
            }
            // The device passes the PPDS commands to the gust generator's controller (its
            // acks say if it did not): the frequency and the amplitude, then on; or off.
            Control::Gust(Some(g)) => {
                let deg = g.amp_rad.to_degrees();
                let freq =
                    Command::ppds_frequency_hz(g.freq_hz).ok_or(ControlError::OutOfRange {
                        on: SourceKind::Rig,
                        what: "gust frequency",
                        value: g.freq_hz,
                        min: 0.001,
                        max: 10.0,
                        unit: "Hz",
                    })?;
                let amp = Command::ppds_amplitude_deg(deg).ok_or(ControlError::OutOfRange {
                    on: SourceKind::Rig,
                    what: "gust amplitude",
                    value: deg,
                    min: 0.0,
                    max: 20.0,
                    unit: "deg",
                })?;
                self.send(freq)?;
                self.send(amp)?;
                self.send(Command::PpdsGust { on: true })
            }
            Control::Gust(None) => self.send(Command::PpdsGust { on: false }),
            Control::Flap { command_rad } => {
                if !self.has_flap() {
                    return Err(ControlError::NotHere {
                        control: control.clone(),
                        on: SourceKind::Rig,
                        reason: match self.status {
                            None => "no status frame from the device yet says it has a flap",
                            Some(st) if !st.has_flap => {
                                "the device has no flap (status bit 5 clear: no flap servo, \
                                 or older firmware)"
                            }
                            Some(_) => {
                                "the device has no flap encoder (its info frame declares no \
                                 `flap` channel)"
                            }
                        },
                    });
                }
                if Command::flap_rad(command_rad).is_none() {
                    let max = MAX_FLAP_URAD as f64 * 1e-6;
                    return Err(ControlError::OutOfRange {
                        on: SourceKind::Rig,
                        what: "flap command",
                        value: command_rad,
                        min: -max,
                        max,
                        unit: "rad",
                    });
                }
                self.link
                    .send_flap(command_rad, None)
                    .map_err(|e| ControlError::Link(e.to_string()))
            }
            _ => Err(ControlError::not_here(control, SourceKind::Rig)),
        }
    }

    fn status(&self) -> SourceStatus {
        let st = self.link.counters();
        SourceStatus {
            kind: SourceKind::Rig,
            name: self.link.port().to_string(),
            model: "measured".into(),
            speed_m_s: st.speed_m_s,
            plunge_locked: self.plunge_locked,
            pitch_locked: self.pitch_locked,
            health: Health::Link {
                up: st.connected,
                samples: st.samples,
                lost: st.samples_lost,
                crc_errors: st.crc_errors,
                reconnects: st.reconnects,
            },
        }
    }

    fn take_gap(&mut self) -> Option<u64> {
        (self.lost > 0).then(|| std::mem::take(&mut self.lost))
    }

    fn take_alarm(&mut self) -> Option<String> {
        self.alarms.pop_front()
    }

    fn take_note(&mut self) -> Option<String> {
        let mut n = self.notes.lock().unwrap_or_else(|p| p.into_inner());
        (!n.is_empty()).then(|| n.remove(0))
    }

    /// The loop is stepped on the link's reader thread, on each sample as it arrives.
    fn attach_loop(&mut self, lp: SharedLoop) -> bool {
        self.armed.set(lp).is_ok()
    }

    fn take_event(&mut self) -> Option<crate::record::Event> {
        self.link_events.pop_front()
    }

    fn link_stats(&self) -> Option<crate::rig::LinkStats> {
        Some(self.link.stats())
    }

    /// The device's latest status says it has a flap (bit 5) and its info frame declares the
    /// flap encoder (a device of 8 channels has none: its flap is absent).
    fn has_flap(&self) -> bool {
        self.link.has_flap()
    }

    /// What the latest status frame says the device takes.
    fn remote(&self) -> Remote {
        self.status.map_or(Remote::NONE, |st| Remote {
            speed: st.takes_tunnel_speed,
            kick: st.takes_kick,
        })
    }
}
