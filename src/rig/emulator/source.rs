//! What the emulator serves ([`DeviceModel`]) and the synthetic stand-in for the rig.

use super::schedule::RigAction;
use crate::rig::protocol::RigStatus;
use crate::sim::NoiseGen;
use crate::sim::channels::{Calibration, N_CHANNELS};

/// What the emulator serves: the rig's measurements, one sample period at a time.
pub trait DeviceModel: Send {
    fn sample_rate_hz(&self) -> f64;
    /// Changes the sample rate (already checked to be within 1 Hz..=2 kHz).
    fn set_sample_rate(&mut self, hz: f64) -> Result<(), String>;
    /// The calibration the device reports in its info frame.
    fn calibration(&self) -> Calibration;
    /// Advances one sample period and returns the raw counts of every channel.
    fn next_counts(&mut self) -> [i32; N_CHANNELS];
    fn apply(&mut self, action: RigAction);
    /// Locks engaged (the emulator fills in streaming), sensor faults, and whether the device
    /// takes the remote commands `tunnel-speed` and `kick`.
    fn status(&self) -> RigStatus;
    /// Carries out a remote command (`tunnel-speed` as [`RigAction::Speed`], `kick` as
    /// [`RigAction::KickPlunge`] or [`RigAction::KickPitch`]) on a device whose status says it
    /// takes it; `Err(reason)` when the rig refuses the value (outside the tunnel's range,
    /// beyond the stops). A device without fan control or kicker refuses everything.
    fn remote(&mut self, action: RigAction) -> Result<(), String> {
        Err(format!(
            "{action:?}: this device has no fan control or kicker"
        ))
    }
    /// Whether a flap (servo and encoder) is fitted; none by default.
    fn has_flap(&self) -> bool {
        false
    }
    /// The flap's command, rad, held until the next (its servo moves the flap within its
    /// deflection and rate limits); called only when [`DeviceModel::has_flap`].
    fn set_flap_command(&mut self, _rad: f64) {}
}

/// A deterministic stand-in for the rig: damped oscillations after kicks, the pitot's dynamic
/// pressure for the set speed, and a small pseudo-random noise. It takes no remote commands
/// (its status bits 3 and 4 are 0): its oscillation is not the rig's response to a kick.
pub struct SyntheticSource {
    cal: Calibration,
    rate_hz: f64,
    rho: f64,
    t: f64,
    speed: f64,
    gust: f64,
    /// The sniffer probe's angle to the flow, rad.
    probe: f64,
    /// The PPDS gust generator: on, frequency (Hz), amplitude (rad).
    ppds: (bool, f64, f64),
    h_amp: f64,
    a_amp: f64,
    kick_t: f64,
    locks: (bool, bool),
    rng: NoiseGen,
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
            probe: 0.0,
            ppds: (false, super::schedule::PPDS_DEFAULT_HZ, 0.0),
            h_amp: 0.0,
            a_amp: 0.0,
            kick_t: 0.0,
            locks: (false, false),
            rng: NoiseGen::new(seed),
        }
    }
}

impl DeviceModel for SyntheticSource {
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
        let (on, f, amp) = self.ppds;
        let ppds = if on {
            amp * (std::f64::consts::TAU * f * self.t).sin()
        } else {
            0.0
        };
        let v = [
            h,
            a,
            2641.8 * h,
            23.2 * a,
            -w_h * w_h * h,
            -w_a * w_a * a,
            q,
            23.5 + 11.459 * (self.gust + ppds + self.probe),
        ];
        // No flap: its channel reads 0 counts.
        let mut c = [0i32; N_CHANNELS];
        for (i, c) in c.iter_mut().enumerate().take(v.len()) {
            let noise = (self.rng.uniform() - 0.5) * 2.0 * self.cal.scale[i];
            *c = self.cal.counts(i, v[i] + noise);
        }
        c
    }
    fn apply(&mut self, action: RigAction) {
        match action {
            RigAction::Speed(u) => self.speed = u,
            RigAction::KickPlunge(h) => {
                self.h_amp = h;
                self.kick_t = self.t;
            }
            RigAction::KickPitch(a) => {
                self.a_amp = a;
                self.kick_t = self.t;
            }
            RigAction::LockPlunge(l) => self.locks.0 = l,
            RigAction::LockPitch(l) => self.locks.1 = l,
            RigAction::Gust(g) => self.gust = g,
            // The synthetic signal has no hand: a hold displaces like a kick, a release is a
            // no-op.
            RigAction::HoldPlunge(h) => {
                self.h_amp = h;
                self.kick_t = self.t;
            }
            RigAction::HoldPitch(a) => {
                self.a_amp = a;
                self.kick_t = self.t;
            }
            RigAction::Release => {}
            RigAction::PpdsGust(on) => self.ppds.0 = on,
            RigAction::PpdsFrequency(f) => self.ppds.1 = f,
            RigAction::PpdsAmplitude(a) => self.ppds.2 = a,
            RigAction::Probe(p) => self.probe = p,
        }
    }
    fn status(&self) -> RigStatus {
        RigStatus {
            plunge_locked: self.locks.0,
            pitch_locked: self.locks.1,
            streaming: false,
            takes_tunnel_speed: false,
            takes_kick: false,
            has_flap: false,
            watchdog: false,
            sensor_faults: 0,
        }
    }
}
