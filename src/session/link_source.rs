//! The rig link as a console source: samples, gaps and link health from `rig::RigLink`.
//! The tunnel and the wing are worked at the rig, not from the console: the simulator's
//! controls are refused with that reason.

use super::source::{Control, ControlError, Health, Source, SourceKind, SourceStatus};
use super::timeline::Timeline;
use crate::model::Profile;
use crate::rig::{Command, LinkConfig, LinkEvent, RigError, RigLink};
use crate::sim::Sample;

pub struct LinkSource {
    link: RigLink,
    events: tokio::sync::mpsc::Receiver<LinkEvent>,
    rate_hz: f64,
    lost: u64,
    alarm: Option<String>,
    plunge_locked: bool,
    pitch_locked: bool,
    /// Device time onto one session timeline across the rig's restarts.
    timeline: Timeline,
    notes: Vec<String>,
}

impl LinkSource {
    /// Opens the port and starts streaming at the profile's sample rate. Errors name the port.
    pub fn open(port: &str, baud: u32, profile: &Profile) -> Result<LinkSource, RigError> {
        let mut link = RigLink::open_with(LinkConfig::from_profile(port, baud, profile))?;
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
            alarm: None,
            plunge_locked: false,
            pitch_locked: false,
            timeline: Timeline::new(1.0 / profile.rig.sample_rate_hz),
            notes: Vec::new(),
        })
    }
}

impl Source for LinkSource {
    fn sample_rate_hz(&self) -> f64 {
        self.rate_hz
    }

    fn poll(&mut self, _now_s: f64, out: &mut Vec<Sample>) {
        while let Ok(ev) = self.events.try_recv() {
            match ev {
                LinkEvent::Sample(mut s) => {
                    let (t, change) = self.timeline.map(s.t_s);
                    if let Some(c) = change {
                        tracing::info!(note = %c.describe(), "new link epoch");
                        self.notes.push(c.describe());
                    }
                    s.t_s = t;
                    out.push(s)
                }
                LinkEvent::Gap { lost } => self.lost += lost,
                LinkEvent::Status(st) => {
                    self.plunge_locked = st.plunge_locked;
                    self.pitch_locked = st.pitch_locked;
                }
                LinkEvent::LinkLost { reason } => {
                    tracing::warn!(%reason, "rig link lost");
                    self.alarm = Some(format!("rig link lost: {reason}"));
                }
                LinkEvent::Reconnected => {
                    tracing::info!("rig link back");
                    // Streaming resumes on the device's side; ask again in case it restarted.
                    let _ = self.link.send(Command::Start);
                }
                LinkEvent::DeviceRestart => {
                    // The link continues the rig's new clock after the last sample (and the
                    // timeline here catches what it lets through): say so where it happened.
                    self.notes.push(format!(
                        "the rig restarted (its sample counter went back to 0); its samples \
                         go on after session time {:.3} s",
                        self.timeline.last_session_s().unwrap_or(0.0)
                    ));
                    let _ = self.link.send(Command::Start);
                }
                LinkEvent::Warning { message } => tracing::warn!(%message, "rig link"),
                LinkEvent::Info(_) | LinkEvent::Ack(_) => {}
            }
        }
    }

    fn control(&mut self, control: &Control) -> Result<(), ControlError> {
        Err(ControlError::not_here(control, SourceKind::Rig))
    }

    fn status(&self) -> SourceStatus {
        let st = self.link.stats();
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
        self.alarm.take()
    }

    fn take_note(&mut self) -> Option<String> {
        (!self.notes.is_empty()).then(|| self.notes.remove(0))
    }
}
