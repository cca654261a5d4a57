//! The simulated rig behind the emulator: [`RigSim`] and a sensor model.

use super::emulator::{DeviceModel, RigAction};
use super::protocol::RigStatus;
use crate::model::gust::Gust;
use crate::model::{ModelConfig, Profile};
use crate::sim::channels::{Calibration, N_CHANNELS, Truth};
use crate::sim::rig::{Hand, RigSim};
use crate::sim::sensors::SensorModel;

/// Turns the rig's exact state into raw counts.
pub type Measure = Box<dyn FnMut(&Truth) -> [i32; N_CHANNELS] + Send>;

/// Noise-free sensors: every channel's engineering value from the exact state, quantised with
/// the calibration.
pub fn ideal_sensors(profile: &Profile) -> (Calibration, Measure) {
    let sensors = SensorModel::new(profile);
    let cal = sensors.calibration();
    let measure = move |t: &Truth| {
        let v = sensors.ideal(t);
        std::array::from_fn(|i| cal.counts(i, v[i]))
    };
    (cal, Box::new(measure))
}

/// The simulator as a [`DeviceModel`].
pub struct SimDevice {
    rig: RigSim,
    profile: Profile,
    cal: Calibration,
    measure: Measure,
    /// The PPDS gust generator: on, frequency (Hz), amplitude (rad).
    ppds: (bool, f64, f64),
    /// The sniffer probe's angle to the flow, rad (`RigAction::Probe`).
    probe: f64,
}

impl SimDevice {
    /// The rig at rest, wind off, with noise-free sensors ([`ideal_sensors`]).
    pub fn new(profile: &Profile, model: ModelConfig) -> SimDevice {
        let (cal, measure) = ideal_sensors(profile);
        SimDevice {
            rig: RigSim::new(profile, model),
            profile: profile.clone(),
            cal,
            measure,
            ppds: (false, super::emulator::PPDS_DEFAULT_HZ, 0.0),
            probe: 0.0,
        }
    }

    /// The rig with the profile's sensor model (noise seeded from the profile, or `seed`).
    pub fn with_sensor_model(
        profile: &Profile,
        model: ModelConfig,
        seed: Option<u64>,
    ) -> SimDevice {
        let mut sensors = SensorModel::new(profile);
        if let Some(s) = seed {
            sensors = sensors.with_seed(s);
        }
        let cal = sensors.calibration();
        SimDevice::new(profile, model)
            .with_sensors(cal, Box::new(move |t: &Truth| sensors.measure(t).counts))
    }

    /// Replaces the sensors (e.g. the sensor model with its noise and quantisation).
    pub fn with_sensors(mut self, cal: Calibration, measure: Measure) -> SimDevice {
        self.cal = cal;
        self.measure = measure;
        self
    }

    pub fn rig(&self) -> &RigSim {
        &self.rig
    }

    /// Starts a gust now (e.g. `emulate --gust`): it runs until a PPDS command or another gust
    /// replaces it.
    pub fn set_gust(&mut self, gust: &Gust) -> Result<(), crate::sim::SimError> {
        self.rig.set_gust_input(gust)
    }

    /// The PPDS gust generator's state: on, frequency (Hz), amplitude (rad).
    pub fn ppds(&self) -> (bool, f64, f64) {
        self.ppds
    }

    /// Runs the PPDS's harmonic gust at its current settings, continuing the phase of the
    /// harmonic gust running, if any (a new frequency does not make the angle jump).
    fn run_ppds(&mut self) -> Result<(), crate::sim::SimError> {
        let (on, freq_hz, amp_rad) = self.ppds;
        if !on {
            self.rig.clear_gust();
            return Ok(());
        }
        let t = self.rig.time_s();
        let phase_rad = self
            .rig
            .gust_signal()
            .and_then(|g| g.harmonic_phase(t))
            .unwrap_or(0.0);
        self.rig.set_gust_input(&Gust::Harmonic {
            freq_hz,
            amp_rad,
            phase_rad,
        })
    }
}

impl DeviceModel for SimDevice {
    fn sample_rate_hz(&self) -> f64 {
        1.0 / self.rig.sample_period_s()
    }

    /// A new `RigSim` at the new rate, carrying over the structural state, speed, gust and
    /// locks (aerodynamic lag states restart from zero).
    fn set_sample_rate(&mut self, hz: f64) -> Result<(), String> {
        let mut p = self.profile.clone();
        p.rig.sample_rate_hz = hz;
        p.validate().map_err(|e| e.to_string())?;
        let t = self.rig.truth();
        let mut rig = RigSim::new(&p, self.rig.model());
        let carried = rig
            .set_speed(self.rig.speed())
            .and_then(|()| rig.set_gust(self.rig.gust()))
            .and_then(|()| rig.set_state(t.h_m, t.hd_m_s, t.alpha_rad, t.ad_rad_s));
        carried.map_err(|e| format!("the state does not carry over to {hz} Hz: {e}"))?;
        // A time-driven gust goes on where it was: its start moves to the new clock.
        if let Some(g) = self.rig.gust_signal() {
            rig.set_gust_signal(g.shifted(-self.rig.time_s()));
        }
        rig.lock_plunge(self.rig.plunge_locked());
        rig.lock_pitch(self.rig.pitch_locked());
        self.rig = rig;
        self.profile = p;
        Ok(())
    }

    fn calibration(&self) -> Calibration {
        self.cal
    }

    fn next_counts(&mut self) -> [i32; N_CHANNELS] {
        let mut t = self.rig.advance();
        // The probe turned to the flow: the sniffer senses the gust angle plus its angle (the
        // wing's state is already advanced).
        t.gust_rad += self.probe;
        (self.measure)(&t)
    }

    fn apply(&mut self, action: RigAction) {
        let r = match action {
            RigAction::Speed(u) => self.rig.set_speed(u),
            RigAction::KickPlunge(h) => self.rig.kick_plunge(h),
            RigAction::KickPitch(a) => self.rig.kick_pitch(a),
            RigAction::LockPlunge(l) => {
                self.rig.lock_plunge(l);
                Ok(())
            }
            RigAction::LockPitch(l) => {
                self.rig.lock_pitch(l);
                Ok(())
            }
            RigAction::Gust(g) => self.rig.set_gust(g),
            RigAction::HoldPlunge(h) => self.rig.set_hand(Hand::HoldPlunge { target_m: h }),
            RigAction::HoldPitch(a) => self.rig.set_hand(Hand::HoldPitch { target_rad: a }),
            RigAction::Release => self.rig.set_hand(Hand::Free),
            RigAction::PpdsGust(on) => {
                self.ppds.0 = on;
                self.run_ppds()
            }
            RigAction::PpdsFrequency(f) => {
                self.ppds.1 = f;
                if self.ppds.0 { self.run_ppds() } else { Ok(()) }
            }
            RigAction::PpdsAmplitude(a) => {
                self.ppds.2 = a;
                if self.ppds.0 { self.run_ppds() } else { Ok(()) }
            }
            RigAction::Probe(p) => {
                self.probe = p;
                Ok(())
            }
        };
        if let Err(e) = r {
            tracing::warn!(?action, error = %e, "emulated rig refused the action");
        }
    }

    fn status(&self) -> RigStatus {
        RigStatus {
            plunge_locked: self.rig.plunge_locked(),
            pitch_locked: self.rig.pitch_locked(),
            streaming: false,
            takes_tunnel_speed: true,
            takes_kick: true,
            has_flap: self.rig.has_flap(),
            watchdog: false,
            sensor_faults: 0,
        }
    }

    /// The tunnel speed and the kicks by remote command: exactly what the schedule's `speed`,
    /// `kick` and `kick-pitch` do (a kick of 0 brings the axis to rest at zero), refused with
    /// the simulated rig's reason (outside the profile's tunnel range, beyond the stops).
    /// A profile with a `[flap]` table has the flap (its servo in the simulator).
    fn has_flap(&self) -> bool {
        self.rig.has_flap()
    }

    /// To the simulator's servo (`RigSim::set_flap_command`): held until the next, moved
    /// within the profile's deflection and rate limits.
    fn set_flap_command(&mut self, rad: f64) {
        self.rig.set_flap_command(rad);
    }

    fn remote(&mut self, action: RigAction) -> Result<(), String> {
        let r = match action {
            RigAction::Speed(u) => self.rig.set_speed(u),
            RigAction::KickPlunge(h) => self.rig.kick_plunge(h),
            RigAction::KickPitch(a) => self.rig.kick_pitch(a),
            other => return Err(format!("{other:?} is not a remote command")),
        };
        r.map_err(|e| e.to_string())
    }
}
