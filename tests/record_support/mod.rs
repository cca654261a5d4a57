//! Realistic synthetic samples for the recorder's tests and bench: an LCO at 2.5 Hz with
//! sensor noise, quantised by the profile's calibration (the shape of what the simulator and
//! the rig report; no dependency on them).
#![allow(dead_code)]

use flutterlab::model::Profile;
use flutterlab::sim::{Calibration, Channel, N_CHANNELS, Sample};

/// xorshift64* noise with a Box-Muller normal.
pub struct Noise(u64);

impl Noise {
    pub fn new(seed: u64) -> Noise {
        Noise(seed.max(1))
    }
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        ((self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    pub fn normal(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

pub struct Synth {
    pub cal: Calibration,
    pub rate_hz: f64,
    noise: Noise,
    sigma: [f64; N_CHANNELS],
    n: u64,
}

impl Synth {
    pub fn new(profile: &Profile) -> Synth {
        let s = &profile.sensors;
        Synth {
            cal: Calibration::from_profile(profile),
            rate_hz: profile.rig.sample_rate_hz,
            noise: Noise::new(s.noise_seed ^ 0x5eed),
            sigma: [
                0.0,
                0.0,
                s.balance_fy_noise_n,
                s.balance_tz_noise_nm,
                s.accel_h_noise_m_s2,
                s.accel_a_noise_rad_s2,
                s.pitot_noise_pa,
                s.sniffer_noise_v,
                // the flap encoder: quantised, no noise
                0.0,
            ],
            n: 0,
        }
    }

    /// The next sample: t = n / rate.
    pub fn next_sample(&mut self) -> Sample {
        let t = self.n as f64 / self.rate_hz;
        self.n += 1;
        let w = std::f64::consts::TAU * 2.5;
        let (h0, a0) = (0.012, 0.09);
        let h = h0 * (w * t).sin();
        let a = a0 * (w * t + 0.6).sin();
        let hdd = -w * w * h;
        let add = -w * w * a;
        let q = 0.5 * 1.225 * 11.0f64.powi(2);
        let truth = [
            h,
            a,
            -4.03 * (hdd + 0.0364 * add),
            -(0.026 * add + 4.03 * 0.0364 * hdd),
            hdd,
            add,
            q,
            2.5,
            // the flap, moving with the wing
            0.05 * (w * t + 1.1).sin(),
        ];
        let mut counts = [0i32; N_CHANNELS];
        for ch in Channel::ALL {
            let i = ch as usize;
            let v = truth[i] + self.sigma[i] * self.noise.normal();
            counts[i] = self.cal.counts(i, v);
        }
        Sample::from_counts(t, counts, &self.cal)
    }

    pub fn take(&mut self, n: usize) -> Vec<Sample> {
        (0..n).map(|_| self.next_sample()).collect()
    }
}
