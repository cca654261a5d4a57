//! The built-in simulator as a console source: `sim::RigSim` (mechanics) and
//! `sim::SensorModel` (quantised, noisy channels), paced in real time at the profile's sample
//! rate by the console clock.

use super::closed_loop::{ClosedLoop, FlapFigures};
use super::source::{
    Axis, Control, ControlError, Health, Pacer, Remote, Source, SourceKind, SourceStatus,
    samples_due,
};
use crate::model::gust::Gust;
use crate::model::{AeroModel, ModelConfig, Profile};
use crate::sim::{Hand, RigSim, Sample, SensorModel};

pub struct SimSource {
    rig: RigSim,
    sensors: SensorModel,
    rate_hz: f64,
    k: u64,
    pacer: Pacer,
    /// Interlock trips already reported.
    trips_seen: u64,
    /// A controller in the loop, stepped on every sample as `simulate --controller` steps it.
    closed: Option<ClosedLoop>,
}

impl SimSource {
    /// The rig at rest, wind off, with the profile's sensors (seeded from the profile).
    pub fn new(profile: &Profile, model: ModelConfig) -> SimSource {
        SimSource {
            rig: RigSim::new(profile, model),
            sensors: SensorModel::new(profile),
            rate_hz: profile.rig.sample_rate_hz,
            k: 0,
            pacer: Pacer::default(),
            trips_seen: 0,
            closed: None,
        }
    }

    /// A controller in the loop from now on: each sample's command goes out with the next
    /// sample ([`ClosedLoop::sim_step`]), with the simulator's own timing (no console or
    /// link between; `console --controller` arms one through the acquisition instead).
    pub fn with_closed_loop(mut self, closed: ClosedLoop) -> SimSource {
        self.closed = Some(closed);
        self
    }

    /// A different sensor noise seed.
    pub fn with_seed(mut self, seed: u64) -> SimSource {
        self.sensors = self.sensors.with_seed(seed);
        self
    }

    pub fn rig(&self) -> &RigSim {
        &self.rig
    }

    /// Other sensors (e.g. a sniffer with a speed-dependent slope, to test the calibration's
    /// check); the sample count goes on.
    pub fn with_sensors(mut self, sensors: SensorModel) -> SimSource {
        self.sensors = sensors;
        self
    }

    /// The sniffer probe's angle to the flow, rad ([`Control::ProbeAngle`]).
    pub fn probe_rad(&self) -> f64 {
        self.sensors.probe_rad()
    }
}

impl Source for SimSource {
    fn sample_rate_hz(&self) -> f64 {
        self.rate_hz
    }

    fn poll(&mut self, now_s: f64, out: &mut Vec<Sample>) {
        let (steps, done) = samples_due(now_s, self.rate_hz, self.k);
        for _ in 0..steps {
            let truth = self.rig.advance();
            out.push(match self.closed.as_mut() {
                Some(c) => c.sim_step(&mut self.rig, &mut self.sensors, &truth).0,
                None => self.sensors.measure(&truth),
            });
        }
        self.k = done;
        self.pacer.update(now_s, self.k as f64 / self.rate_hz);
    }

    /// The simulated rig's interlock tripped (the wing reached a stop): the tunnel is off.
    fn take_alarm(&mut self) -> Option<String> {
        if self.rig.trips() == self.trips_seen {
            return None;
        }
        self.trips_seen = self.rig.trips();
        self.rig
            .trip()
            .map(|t| format!("simulated rig tripped: {}", t.reason))
    }

    fn control(&mut self, control: &Control) -> Result<(), ControlError> {
        match *control {
            Control::SetSpeed(u) => self.rig.set_speed(u)?,
            Control::Kick {
                axis: Axis::Plunge,
                size,
            } => self.rig.kick_plunge(size)?,
            Control::Kick {
                axis: Axis::Pitch,
                size,
            } => self.rig.kick_pitch(size)?,
            Control::Lock {
                axis: Axis::Plunge,
                locked,
            } => self.rig.lock_plunge(locked),
            Control::Lock {
                axis: Axis::Pitch,
                locked,
            } => self.rig.lock_pitch(locked),
            Control::Hold {
                axis: Axis::Plunge,
                target,
            } => self.rig.set_hand(Hand::HoldPlunge { target_m: target })?,
            Control::Hold {
                axis: Axis::Pitch,
                target,
            } => self.rig.set_hand(Hand::HoldPitch { target_rad: target })?,
            Control::Release => self.rig.set_hand(Hand::Free)?,
            Control::NextModel => {
                let mut m = self.rig.model();
                let old = m.aero;
                m.aero = AeroModel {
                    kind: old.kind.next(),
                    ..old
                };
                self.rig.set_model(m);
            }
            Control::Gust(Some(g)) => self.rig.set_gust_input(&Gust::Harmonic {
                freq_hz: g.freq_hz,
                amp_rad: g.amp_rad,
                phase_rad: 0.0,
            })?,
            Control::Gust(None) => self.rig.clear_gust(),
            Control::GustInput(ref g) => self.rig.set_gust_input(g)?,
            Control::ProbeAngle(a) => {
                let max = crate::sim::sensors::MAX_PROBE_RAD;
                if !(a.is_finite() && a.abs() <= max) {
                    return Err(ControlError::OutOfRange {
                        on: SourceKind::Sim,
                        what: "probe angle",
                        value: a.to_degrees(),
                        min: -max.to_degrees(),
                        max: max.to_degrees(),
                        unit: "deg",
                    });
                }
                self.sensors.set_probe_rad(a);
            }
            Control::SetPlaying(_) | Control::SetRate(_) | Control::Seek(_) => {
                return Err(ControlError::not_here(control, SourceKind::Sim));
            }
            Control::Flap { command_rad } => {
                if !self.rig.has_flap() {
                    return Err(ControlError::NotHere {
                        control: control.clone(),
                        on: SourceKind::Sim,
                        reason: "the profile has no [flap] table",
                    });
                }
                if !command_rad.is_finite() {
                    return Err(ControlError::OutOfRange {
                        on: SourceKind::Sim,
                        what: "flap command",
                        value: command_rad,
                        min: f64::MIN,
                        max: f64::MAX,
                        unit: "rad",
                    });
                }
                self.rig.set_flap_command(command_rad);
            }
        }
        Ok(())
    }

    fn status(&self) -> SourceStatus {
        let m = self.rig.model();
        SourceStatus {
            kind: SourceKind::Sim,
            name: "sim".into(),
            model: format!(
                "{} {}/{}",
                m.aero.label(),
                m.stiffness.name(),
                m.damping.name()
            ),
            speed_m_s: self.rig.speed(),
            plunge_locked: self.rig.plunge_locked(),
            pitch_locked: self.rig.pitch_locked(),
            health: Health::RealTime {
                factor: self.pacer.factor(),
            },
        }
    }

    fn model_config(&self) -> Option<ModelConfig> {
        Some(self.rig.model())
    }

    fn remote(&self) -> Remote {
        Remote::ALL
    }

    fn has_flap(&self) -> bool {
        self.rig.has_flap()
    }

    fn flap_figures(&self) -> Option<FlapFigures> {
        self.closed.as_ref().map(ClosedLoop::figures)
    }
}
