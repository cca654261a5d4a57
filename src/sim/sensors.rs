//! The sensor model: turns the simulated rig's exact state ([`Truth`]) into a [`Sample`] as the
//! rig's data acquisition would report it.
//!
//! - Plunge and pitch encoders: the displacement quantised to whole counts, no noise.
//! - Balance `F_y`, `T_z` (the convention of [`crate::sim::channels`]), accelerometers `hdd`,
//!   `add`, pitot dynamic pressure `q = rho*U^2/2`: the true value plus Gaussian noise of the
//!   profile's standard deviation, quantised.
//! - Flap encoder: the flap angle quantised at the `[flap]` table's `encoder_rad_per_count`, no
//!   noise; 0 on a profile without a flap.
//! - Gust sniffer: `offset + slope*angle` plus noise, linear for |angle| < 5 deg; beyond, the
//!   hot film saturates smoothly (see [`sniffer_angle_rad`]).
//!
//! The rig link carries counts only, so every engineering value in a [`Sample`] is exactly
//! `Calibration::value` of its count. The noise sequence is fixed by the profile's
//! `sensors.noise_seed` (or [`SensorModel::with_seed`]); nothing is allocated per sample.

use super::channels::{Calibration, Channel, N_CHANNELS, Sample, Truth};
use super::noise::NoiseGen;
use crate::model::Profile;

/// Flow angle up to which the gust sniffer is linear, rad (5 deg).
pub const SNIFFER_LINEAR_RAD: f64 = 5.0 * std::f64::consts::PI / 180.0;
/// Width of the sniffer's saturation knee beyond the linear range, rad (2 deg): the output
/// never exceeds that of `SNIFFER_LINEAR_RAD + SNIFFER_KNEE_RAD` (7 deg).
pub const SNIFFER_KNEE_RAD: f64 = 2.0 * std::f64::consts::PI / 180.0;

/// Largest angle the sniffer probe's window is turned to, rad (20 deg).
pub const MAX_PROBE_RAD: f64 = 20.0 * std::f64::consts::PI / 180.0;

/// The flow angle the sniffer's output corresponds to: the true angle for |angle| < 5 deg,
/// then a smooth (C1) tanh knee that levels off at 7 deg, keeping the sign.
#[inline]
pub fn sniffer_angle_rad(gust_rad: f64) -> f64 {
    let a = gust_rad.abs();
    if a <= SNIFFER_LINEAR_RAD {
        gust_rad
    } else {
        let sat = SNIFFER_LINEAR_RAD
            + SNIFFER_KNEE_RAD * ((a - SNIFFER_LINEAR_RAD) / SNIFFER_KNEE_RAD).tanh();
        sat.copysign(gust_rad)
    }
}

/// Turns [`Truth`] into [`Sample`]s: quantisation, calibration and seeded noise.
#[derive(Debug, Clone)]
pub struct SensorModel {
    cal: Calibration,
    /// Noise standard deviation per channel, engineering units.
    sigma: [f64; N_CHANNELS],
    rho: f64,
    sniffer_v_per_rad: f64,
    sniffer_offset_v: f64,
    /// The probe's angle to the flow (its window turned for the calibration), rad.
    probe_rad: f64,
    /// Relative change of the sniffer's slope per m/s of tunnel speed (0: the hot film's
    /// slope is independent of speed, as Fig 42 shows; set only to test the calibration).
    sniffer_slope_per_m_s: f64,
    seed: u64,
    rng: NoiseGen,
}

impl SensorModel {
    /// The sensors the profile describes, seeded from `profile.sensors.noise_seed`.
    pub fn new(profile: &Profile) -> SensorModel {
        let s = &profile.sensors;
        let mut sigma = [0.0; N_CHANNELS];
        sigma[Channel::BalanceFy as usize] = s.balance_fy_noise_n;
        sigma[Channel::BalanceTz as usize] = s.balance_tz_noise_nm;
        sigma[Channel::AccelH as usize] = s.accel_h_noise_m_s2;
        sigma[Channel::AccelA as usize] = s.accel_a_noise_rad_s2;
        sigma[Channel::Pitot as usize] = s.pitot_noise_pa;
        sigma[Channel::Sniffer as usize] = s.sniffer_noise_v;
        SensorModel {
            cal: Calibration::from_profile(profile),
            sigma,
            rho: profile.air.rho_kg_m3,
            sniffer_v_per_rad: s.sniffer_v_per_rad,
            sniffer_offset_v: s.sniffer_offset_v,
            probe_rad: 0.0,
            sniffer_slope_per_m_s: 0.0,
            seed: s.noise_seed,
            rng: NoiseGen::new(s.noise_seed),
        }
    }

    /// The same sensors with another noise seed (the sequence restarts).
    pub fn with_seed(mut self, seed: u64) -> SensorModel {
        self.seed = seed;
        self.rng = NoiseGen::new(seed);
        self
    }

    /// The sniffer probe turned to `rad` to the flow: the sniffer reads the gust angle plus
    /// this (through the same saturation); the wing is unaffected.
    pub fn set_probe_rad(&mut self, rad: f64) {
        self.probe_rad = rad;
    }

    /// The sniffer probe's angle to the flow, rad.
    pub fn probe_rad(&self) -> f64 {
        self.probe_rad
    }

    /// A sniffer whose slope changes by `per_m_s` (relative) per m/s of tunnel speed above
    /// 9 m/s, the middle of Fig 42's speeds: not the rig's hot film (its slope is independent
    /// of speed), a fault to show that the calibration's speed-independence check can fail.
    pub fn with_speed_dependent_sniffer(mut self, per_m_s: f64) -> SensorModel {
        self.sniffer_slope_per_m_s = per_m_s;
        self
    }

    /// The seed of the noise sequence.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The calibration that turns this model's counts into engineering values.
    pub fn calibration(&self) -> Calibration {
        self.cal
    }

    /// Noise standard deviation of a channel, in its engineering unit (zero for the encoders).
    pub fn noise_sigma(&self, ch: Channel) -> f64 {
        self.sigma[ch as usize]
    }

    /// The noiseless value each channel senses for a truth, in engineering units (before
    /// noise and quantisation).
    pub fn ideal(&self, truth: &Truth) -> [f64; N_CHANNELS] {
        let mut v = [0.0; N_CHANNELS];
        v[Channel::Plunge as usize] = truth.h_m;
        v[Channel::Pitch as usize] = truth.alpha_rad;
        v[Channel::BalanceFy as usize] = truth.fy_n;
        v[Channel::BalanceTz as usize] = truth.tz_nm;
        v[Channel::AccelH as usize] = truth.hdd_m_s2;
        v[Channel::AccelA as usize] = truth.add_rad_s2;
        v[Channel::Pitot as usize] = 0.5 * self.rho * truth.speed_m_s * truth.speed_m_s;
        let slope =
            self.sniffer_v_per_rad * (1.0 + self.sniffer_slope_per_m_s * (truth.speed_m_s - 9.0));
        v[Channel::Sniffer as usize] =
            self.sniffer_offset_v + slope * sniffer_angle_rad(truth.gust_rad + self.probe_rad);
        v[Channel::Flap as usize] = truth.flap_rad;
        v
    }

    /// One sample: every channel's sensed value plus noise, quantised to counts; the values
    /// are exactly what the calibration gives for those counts.
    pub fn measure(&mut self, truth: &Truth) -> Sample {
        let ideal = self.ideal(truth);
        let mut counts = [0i32; N_CHANNELS];
        for (ch, c) in counts.iter_mut().enumerate() {
            let v = ideal[ch] + self.rng.gauss(self.sigma[ch]);
            *c = self.cal.counts(ch, v);
        }
        Sample::from_counts(truth.t_s, counts, &self.cal)
    }

    /// The encoders alone: plunge (m) and pitch (rad) exactly as [`SensorModel::measure`]
    /// gives them (quantised to counts; the encoders carry no noise), without sensing the
    /// other channels. For runs that only analyse the motion (`flutterlab simulate` without
    /// `--csv`, `predict`): the other channels' noise, which such a run never reads, is not
    /// drawn, so a later `measure` continues the noise sequence from where it stood.
    #[inline]
    pub fn measure_encoders(&self, truth: &Truth) -> (f64, f64) {
        debug_assert!(
            self.sigma[Channel::Plunge as usize] == 0.0
                && self.sigma[Channel::Pitch as usize] == 0.0
        );
        let h = Channel::Plunge as usize;
        let a = Channel::Pitch as usize;
        (
            self.cal.value(h, self.cal.counts(h, truth.h_m)),
            self.cal.value(a, self.cal.counts(a, truth.alpha_rad)),
        )
    }
}
