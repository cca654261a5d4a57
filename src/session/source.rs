//! Where the console's samples come from: the built-in simulator, the rig link, or a recording.
//!
//! The console only sees the [`Source`] trait: it asks the source to catch up with the console
//! clock ([`Source::poll`]), sends it operator controls ([`Source::control`]) and reads its
//! status for the header ([`Source::status`]). [`TestSource`] is a small deterministic source
//! (an analytic oscillator with a speed-dependent growth rate) that tests and benches use to
//! exercise the console without the simulator.

pub use crate::model::Axis;
use crate::sim::{Calibration, Channel, N_CHANNELS, Sample};

/// What kind of source feeds the console (shown in the header).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SourceKind {
    Sim,
    Rig,
    Replay,
}

impl SourceKind {
    pub fn label(self) -> &'static str {
        match self {
            SourceKind::Sim => "sim",
            SourceKind::Rig => "rig",
            SourceKind::Replay => "replay",
        }
    }
}

/// An operator control sent to the source.
#[derive(Debug, Clone, PartialEq)]
pub enum Control {
    /// Tunnel speed, m/s.
    SetSpeed(f64),
    /// Displace an axis (m for plunge, rad for pitch) and release it.
    Kick { axis: Axis, size: f64 },
    /// Lock or release an axis.
    Lock { axis: Axis, locked: bool },
    /// The operator's hand moves an axis to `target` (m or rad) and holds it there.
    Hold { axis: Axis, target: f64 },
    /// The operator's hand lets go of the wing.
    Release,
    /// Switch to the next aerodynamic model.
    NextModel,
    /// Replay: play or pause.
    SetPlaying(bool),
    /// Replay: playback rate (1 = real time).
    SetRate(f64),
    /// Replay: jump to a time in the recording, s.
    Seek(f64),
    /// The gust generator (the PPDS upstream vane): a harmonic gust from now on, or none.
    Gust(Option<HarmonicGust>),
    /// A gust of the simulator itself from now on (a 1-cos or a step; the PPDS upstream makes
    /// harmonic gusts only, [`Control::Gust`]).
    GustInput(crate::model::gust::Gust),
    /// The gust sniffer's probe turned to this angle to the flow, rad (its circular window
    /// rotated, for the calibration): the sniffer reads the gust angle plus this; the wing is
    /// unaffected.
    ProbeAngle(f64),
    /// The trailing-edge flap commanded to this angle, rad (trailing edge down positive),
    /// held until the next; the armed controller sends one a sample. A source without a flap
    /// refuses it.
    Flap { command_rad: f64 },
}

/// A harmonic gust `alpha_g = amp sin(2 pi f t)` from the time it is set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HarmonicGust {
    pub freq_hz: f64,
    pub amp_rad: f64,
}

impl Control {
    /// What the control does, in a few words (for messages).
    pub fn name(&self) -> &'static str {
        match self {
            Control::SetSpeed(_) => "setting the tunnel speed",
            Control::Kick { .. } => "a kick",
            Control::Lock { .. } => "a lock",
            Control::Hold { .. } => "a hold by hand",
            Control::Release => "letting go of the wing",
            Control::NextModel => "switching the aerodynamic model",
            Control::SetPlaying(_) => "play/pause",
            Control::SetRate(_) => "the playback rate",
            Control::Seek(_) => "seeking",
            Control::Gust(_) => "the gust generator",
            Control::GustInput(_) => "a simulated gust",
            Control::ProbeAngle(_) => "turning the sniffer probe",
            Control::Flap { .. } => "a flap command",
        }
    }
}

/// Why a source refused a control. The procedures match on it; the console shows it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// The control does not apply to this kind of source.
    #[error("{control} is not available on the {on}: {reason}", control = .control.name(), on = .on.label())]
    NotHere {
        control: Control,
        on: SourceKind,
        reason: &'static str,
    },
    /// A value outside what the source accepts.
    #[error("{what} {value} {unit} refused: the {on} takes {min} to {max} {unit}", on = .on.label())]
    OutOfRange {
        on: SourceKind,
        what: &'static str,
        value: f64,
        min: f64,
        max: f64,
        unit: &'static str,
    },
    /// The simulated rig refused the maneuver.
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    /// The command could not be sent to the rig.
    #[error("the rig link could not send it: {0}")]
    Link(String),
}

impl ControlError {
    /// A playback control on a live source, or a live control on a replay.
    pub fn not_here(control: &Control, source: SourceKind) -> ControlError {
        let reason = match (source, control) {
            (SourceKind::Replay, _) => "a recording plays back what was measured",
            (_, Control::SetPlaying(_) | Control::SetRate(_) | Control::Seek(_)) => {
                "playback controls work on a replay only"
            }
            (SourceKind::Rig, Control::SetSpeed(_)) => "the tunnel speed is set at the tunnel",
            (
                SourceKind::Rig,
                Control::Kick { .. }
                | Control::Lock { .. }
                | Control::Hold { .. }
                | Control::Release,
            ) => "kicks, holds and locks are done by hand at the wing",
            (SourceKind::Rig, Control::NextModel) => "the rig has no aerodynamic model to switch",
            (SourceKind::Rig, Control::ProbeAngle(_)) => {
                "the sniffer's window is turned by hand at the test section"
            }
            (_, Control::Flap { .. }) => "the source has no flap",
            _ => "not supported",
        };
        ControlError::NotHere {
            control: control.clone(),
            on: source,
            reason,
        }
    }
}

/// What a source carries out itself for a procedure, rather than the operator at the tunnel
/// and the wing: the tunnel speed ([`Control::SetSpeed`]) and the kicks ([`Control::Kick`],
/// a size of 0 bringing the axis to rest at zero). The simulator takes both; the rig link
/// takes what the device's latest status says it takes (status bits 3 and 4).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Remote {
    /// The source sets the tunnel speed (the rig's `tunnel-speed` command).
    pub speed: bool,
    /// The source kicks the wing (the rig's `kick` command: a kicker is fitted).
    pub kick: bool,
}

impl Remote {
    pub const ALL: Remote = Remote {
        speed: true,
        kick: true,
    };
    pub const NONE: Remote = Remote {
        speed: false,
        kick: false,
    };

    /// Both: a procedure can run automatically.
    pub fn all(self) -> bool {
        self.speed && self.kick
    }

    /// What is missing, as the rig's commands and status bits
    /// (`tunnel-speed (status bit 3)`, `kick (status bit 4)`).
    pub fn missing(self) -> Vec<&'static str> {
        let mut v = Vec::new();
        if !self.speed {
            v.push("tunnel-speed (status bit 3)");
        }
        if !self.kick {
            v.push("kick (status bit 4)");
        }
        v
    }
}

/// How healthy the source is, for the header.
#[derive(Debug, Clone, PartialEq)]
pub enum Health {
    /// Simulator: simulated seconds per console second over the last second.
    RealTime { factor: f64 },
    /// Rig link.
    Link {
        up: bool,
        samples: u64,
        lost: u64,
        crc_errors: u64,
        reconnects: u64,
    },
    /// Recording playback.
    Replay {
        position_s: f64,
        duration_s: f64,
        rate: f64,
        playing: bool,
    },
}

/// What the header shows about the source.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceStatus {
    pub kind: SourceKind,
    /// Source name: `sim`, the port, or the recording's file name.
    pub name: String,
    /// Aerodynamic model label.
    pub model: String,
    /// Tunnel speed, m/s (set point on the simulator, measured on the rig and in replay).
    pub speed_m_s: f64,
    pub plunge_locked: bool,
    pub pitch_locked: bool,
    pub health: Health,
}

/// A marker stored in a recording (replay only).
#[derive(Debug, Clone, PartialEq)]
pub struct SourceMarker {
    pub t_s: f64,
    pub note: String,
}

/// A source of samples.
pub trait Source {
    /// Samples per second.
    fn sample_rate_hz(&self) -> f64;
    /// Brings the source up to `now_s` seconds of console time since the console started and
    /// appends the new samples to `out`, oldest first.
    fn poll(&mut self, now_s: f64, out: &mut Vec<Sample>);
    /// Applies an operator control; an error says why it is not possible (e.g. on a replay).
    fn control(&mut self, control: &Control) -> Result<(), ControlError>;
    /// Status for the header.
    fn status(&self) -> SourceStatus;
    /// The markers of a recording (empty for live sources).
    fn markers(&self) -> Vec<SourceMarker> {
        Vec::new()
    }
    /// The events of a recording that are marks on the time axis: controls, alarms, markers
    /// (empty for live sources; the acquisition keeps a live session's own).
    fn marks(&self) -> Vec<crate::record::Mark> {
        Vec::new()
    }
    /// Sample time of a recording's first sample, s: playback position 0 (0 for live sources).
    fn start_s(&self) -> f64 {
        0.0
    }
    /// Samples lost since the last call, if any (the analysis restarts).
    fn take_gap(&mut self) -> Option<u64> {
        None
    }
    /// An alarm the source raises (e.g. the rig link was lost), once.
    fn take_alarm(&mut self) -> Option<String> {
        None
    }
    /// Something to note in the recording and tell the operator (e.g. a new link epoch with
    /// both clocks), once.
    fn take_note(&mut self) -> Option<String> {
        None
    }
    /// An event of the source itself to record as it is (the rig link lost, back), once.
    fn take_event(&mut self) -> Option<crate::record::Event> {
        None
    }
    /// The link's counters, for a source on a rig link.
    fn link_stats(&self) -> Option<crate::rig::LinkStats> {
        None
    }
    /// The simulated model, when there is one (recorded with a model change).
    fn model_config(&self) -> Option<crate::model::ModelConfig> {
        None
    }
    /// What the source carries out itself (the tunnel speed, the kicks); none by default.
    fn remote(&self) -> Remote {
        Remote::NONE
    }
    /// The source has a trailing-edge flap that takes [`Control::Flap`] (none by default).
    fn has_flap(&self) -> bool {
        false
    }
    /// Steps the armed loop itself on each sample as it arrives (the rig link's reader
    /// thread), apart from the console's polling and rendering: true when it took it. Else
    /// (by default) the acquisition steps it on each poll, one sample period at a time.
    fn attach_loop(&mut self, _lp: super::arming::SharedLoop) -> bool {
        false
    }
    /// What the flap did under a controller the source runs in its own loop (the simulator's
    /// [`super::SimSource::with_closed_loop`]); none by default.
    fn flap_figures(&self) -> Option<super::closed_loop::FlapFigures> {
        None
    }
}

/// Catch-up bound: a source never produces more than this much signal in one poll, so a stalled
/// console does not freeze while it computes the backlog (the real-time factor then shows it).
pub const MAX_CATCH_UP_S: f64 = 0.25;

/// What a source paced at `rate_hz` owes at console time `now_s` when it has produced `done`
/// samples: how many to produce now (at most [`MAX_CATCH_UP_S`] of signal), and how many it
/// then counts as done. Samples too far behind are skipped, not owed: the real-time factor
/// shows the shortfall.
pub fn samples_due(now_s: f64, rate_hz: f64, done: u64) -> (u64, u64) {
    let target = (now_s * rate_hz + 1e-9).floor() as u64;
    let max_steps = (MAX_CATCH_UP_S * rate_hz).ceil() as u64;
    let steps = target.saturating_sub(done).min(max_steps);
    (steps, target.saturating_sub(max_steps).max(done + steps))
}

/// Tracks the real-time factor of a paced source: simulated time over console time, over the
/// last second or so.
#[derive(Debug, Clone)]
pub struct Pacer {
    window_start_console_s: f64,
    window_start_sim_s: f64,
    factor: f64,
}

impl Default for Pacer {
    fn default() -> Self {
        Pacer {
            window_start_console_s: 0.0,
            window_start_sim_s: 0.0,
            factor: 1.0,
        }
    }
}

impl Pacer {
    /// Records that the source has reached `sim_s` at console time `now_s`.
    pub fn update(&mut self, now_s: f64, sim_s: f64) {
        let dt = now_s - self.window_start_console_s;
        if dt >= 1.0 {
            self.factor = (sim_s - self.window_start_sim_s) / dt;
            self.window_start_console_s = now_s;
            self.window_start_sim_s = sim_s;
        }
    }

    pub fn factor(&self) -> f64 {
        self.factor
    }
}

/// A deterministic test source: plunge `h = A sin(2 pi f t)` and pitch `alpha = g A sin(2 pi f t +
/// 0.6)` with an amplitude `A` that decays below 10 m/s, and above grows towards an LCO
/// amplitude of 3 mm per m/s above 10 m/s. Kicks set the amplitude; locks hold an axis at zero.
/// No noise: frames built from it are reproducible.
#[derive(Debug, Clone)]
pub struct TestSource {
    rate_hz: f64,
    k: u64,
    speed: f64,
    amplitude_m: f64,
    plunge_locked: bool,
    pitch_locked: bool,
    model: usize,
    cal: Calibration,
    rho: f64,
    pacer: Pacer,
}

/// Frequency of the test source's oscillation, Hz.
pub const TEST_FREQUENCY_HZ: f64 = 5.0;
/// Pitch per plunge of the test source's mode, rad/m.
pub const TEST_PITCH_PER_PLUNGE: f64 = 4.0;
/// Highest speed the test source takes, m/s.
pub const TEST_MAX_SPEED_M_S: f64 = 50.0;
const TEST_MODELS: [&str; 2] = ["test-signal", "test-signal-b"];

impl TestSource {
    pub fn new(rate_hz: f64) -> TestSource {
        let mut cal = Calibration {
            scale: [1e-6; N_CHANNELS],
            offset: [0.0; N_CHANNELS],
        };
        cal.scale[Channel::Pitch as usize] = 1e-5;
        cal.scale[Channel::Pitot as usize] = 0.05;
        TestSource {
            rate_hz,
            k: 0,
            speed: 0.0,
            amplitude_m: 0.0,
            plunge_locked: false,
            pitch_locked: false,
            model: 0,
            cal,
            rho: 1.225,
            pacer: Pacer::default(),
        }
    }

    /// Amplitude growth rate at a speed, 1/s.
    fn growth(&self) -> f64 {
        0.6 * (self.speed - 10.0)
    }

    fn lco_amplitude_m(&self) -> f64 {
        (self.speed - 10.0).max(0.0) * 3e-3
    }

    fn time_s(&self) -> f64 {
        self.k as f64 / self.rate_hz
    }

    fn step(&mut self) -> Sample {
        self.k += 1;
        let dt = 1.0 / self.rate_hz;
        let sigma = self.growth();
        let a_lco = self.lco_amplitude_m();
        let a = self.amplitude_m;
        let da = if sigma > 0.0 && a_lco > 0.0 {
            sigma * a * (1.0 - (a / a_lco).powi(2))
        } else {
            sigma.min(-0.5) * a
        };
        self.amplitude_m = (a + da * dt).max(0.0);
        let t = self.time_s();
        let w = std::f64::consts::TAU * TEST_FREQUENCY_HZ;
        let mut values = [0.0; N_CHANNELS];
        if !self.plunge_locked {
            values[Channel::Plunge as usize] = self.amplitude_m * (w * t).sin();
        }
        if !self.pitch_locked {
            values[Channel::Pitch as usize] =
                TEST_PITCH_PER_PLUNGE * self.amplitude_m * (w * t + 0.6).sin();
        }
        values[Channel::Pitot as usize] = 0.5 * self.rho * self.speed * self.speed;
        let counts = std::array::from_fn(|i| self.cal.counts(i, values[i]));
        Sample::from_counts(t, counts, &self.cal)
    }
}

impl Source for TestSource {
    fn sample_rate_hz(&self) -> f64 {
        self.rate_hz
    }

    fn poll(&mut self, now_s: f64, out: &mut Vec<Sample>) {
        let (steps, _) = samples_due(now_s, self.rate_hz, self.k);
        for _ in 0..steps {
            out.push(self.step());
        }
        self.pacer.update(now_s, self.time_s());
    }

    fn control(&mut self, control: &Control) -> Result<(), ControlError> {
        match *control {
            Control::SetSpeed(u) => {
                if !(0.0..=TEST_MAX_SPEED_M_S).contains(&u) {
                    return Err(ControlError::OutOfRange {
                        on: SourceKind::Sim,
                        what: "speed",
                        value: u,
                        min: 0.0,
                        max: TEST_MAX_SPEED_M_S,
                        unit: "m/s",
                    });
                }
                self.speed = u;
            }
            Control::Kick { axis, size } => {
                let a = match axis {
                    Axis::Plunge => size,
                    Axis::Pitch => size / TEST_PITCH_PER_PLUNGE,
                };
                self.amplitude_m = a.abs();
            }
            Control::Lock { axis, locked } => match axis {
                Axis::Plunge => self.plunge_locked = locked,
                Axis::Pitch => self.pitch_locked = locked,
            },
            Control::NextModel => self.model = (self.model + 1) % TEST_MODELS.len(),
            Control::Hold { .. } | Control::Release => {
                return Err(ControlError::NotHere {
                    control: control.clone(),
                    on: SourceKind::Sim,
                    reason: "the test signal has no hand",
                });
            }
            Control::Gust(_) | Control::GustInput(_) | Control::ProbeAngle(_) => {
                return Err(ControlError::NotHere {
                    control: control.clone(),
                    on: SourceKind::Sim,
                    reason: "the test signal has no gust or sniffer",
                });
            }
            Control::SetPlaying(_) | Control::SetRate(_) | Control::Seek(_) => {
                return Err(ControlError::not_here(control, SourceKind::Sim));
            }
            Control::Flap { .. } => {
                return Err(ControlError::NotHere {
                    control: control.clone(),
                    on: SourceKind::Sim,
                    reason: "the test signal has no flap",
                });
            }
        }
        Ok(())
    }

    fn status(&self) -> SourceStatus {
        SourceStatus {
            kind: SourceKind::Sim,
            name: "test".into(),
            model: TEST_MODELS[self.model].into(),
            speed_m_s: self.speed,
            plunge_locked: self.plunge_locked,
            pitch_locked: self.pitch_locked,
            health: Health::RealTime {
                factor: self.pacer.factor(),
            },
        }
    }

    fn remote(&self) -> Remote {
        Remote::ALL
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_due_catches_up_at_most_a_quarter_second_and_skips_the_rest() {
        // On time: what the clock says, all counted done.
        assert_eq!(samples_due(0.5, 1000.0, 400), (100, 500));
        // Ahead of the clock: nothing.
        assert_eq!(samples_due(0.5, 1000.0, 600), (0, 600));
        // 2 s behind: 250 samples now, and all but one more catch-up window skipped.
        assert_eq!(samples_due(3.0, 1000.0, 1000), (250, 2750));
    }

    #[test]
    fn test_source_paces_to_the_clock_and_grows_to_an_lco() {
        let mut s = TestSource::new(1000.0);
        let mut out = Vec::new();
        s.poll(0.1, &mut out);
        assert_eq!(out.len(), 100);
        assert!((out[99].t_s - 0.1).abs() < 1e-12);
        s.control(&Control::SetSpeed(13.0)).unwrap();
        s.control(&Control::Kick {
            axis: Axis::Plunge,
            size: 0.005,
        })
        .unwrap();
        let mut now = 0.1;
        while now < 20.0 {
            now += 0.01;
            out.clear();
            s.poll(now, &mut out);
        }
        // LCO amplitude 3 mm per m/s above 10 m/s: 9 mm at 13 m/s.
        assert!((s.amplitude_m - 0.009).abs() < 2e-4, "{}", s.amplitude_m);
        assert!(s.control(&Control::SetSpeed(-1.0)).is_err());
    }
}
