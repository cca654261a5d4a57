//! A controller in the loop, stepped once per sample from the measured channels to a flap
//! command: [`measured`] turns a [`Sample`] into the control layer's [`Measured`], and
//! [`ClosedLoop`] arms a [`Loop`] at a time and keeps the flap figures a run reports
//! (largest flap angle and rate, time saturated). The simulator's runs (`simulate
//! --controller`, `gust-response --sim --controller`) use it; a live source may too.

use crate::control::{Command, Loop, Measured};
use crate::model::Profile;
use crate::sim::channels::speed_from_pitot;
use crate::sim::{Channel, Sample};

/// How the sensors' readings become the control layer's measured channels: the sniffer's
/// calibration (offset, V; slope, V/rad) and the air density for the pitot's speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measuring {
    pub sniffer_offset_v: f64,
    pub sniffer_v_per_rad: f64,
    pub rho_kg_m3: f64,
}

impl Measuring {
    /// The profile's sensor calibration.
    pub fn from_profile(profile: &Profile) -> Measuring {
        Measuring {
            sniffer_offset_v: profile.sensors.sniffer_offset_v,
            sniffer_v_per_rad: profile.sensors.sniffer_v_per_rad,
            rho_kg_m3: profile.air.rho_kg_m3,
        }
    }

    /// The measured channels of one sample.
    #[inline]
    pub fn measured(&self, s: &Sample) -> Measured {
        measured(s, self)
    }
}

/// The measured channels of a sample: the encoders (plunge, pitch, flap), the accelerometers,
/// the sniffer's angle through its calibration and the tunnel speed from the pitot.
#[inline]
pub fn measured(s: &Sample, m: &Measuring) -> Measured {
    let sniffer = (m.sniffer_v_per_rad != 0.0)
        .then(|| (s.get(Channel::Sniffer) - m.sniffer_offset_v) / m.sniffer_v_per_rad);
    Measured {
        alpha_rad: s.get(Channel::Pitch),
        h_m: s.get(Channel::Plunge),
        flap_rad: s.get(Channel::Flap),
        sniffer_rad: sniffer,
        speed_m_s: speed_from_pitot(s.get(Channel::Pitot), m.rho_kg_m3),
        accel_h_m_s2: Some(s.get(Channel::AccelH)),
        accel_alpha_rad_s2: Some(s.get(Channel::AccelA)),
    }
}

/// What the flap did while the loop was armed (figures of a run).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FlapFigures {
    /// Largest |flap angle| seen ([`FlapFigures::observe`]), rad.
    pub flap_max_rad: f64,
    /// Largest |flap rate| seen, rad/s.
    pub flap_rate_max_rad_s: f64,
    /// Time the command was held by a limit (deflection or rate), s.
    pub saturated_s: f64,
    /// Samples the law gave no usable demand for.
    pub invalid_samples: u64,
    /// Samples stepped.
    pub steps: u64,
}

impl FlapFigures {
    /// One flap angle (rad) and rate (rad/s), e.g. the simulator's exact ones or the encoder's
    /// and its difference.
    pub fn observe(&mut self, flap_rad: f64, rate_rad_s: f64) {
        if flap_rad.is_finite() {
            self.flap_max_rad = self.flap_max_rad.max(flap_rad.abs());
        }
        if rate_rad_s.is_finite() {
            self.flap_rate_max_rad_s = self.flap_rate_max_rad_s.max(rate_rad_s.abs());
        }
    }
}

/// A [`Loop`] armed at `arm_at_s`: before it the command stays 0 and the law is not stepped.
pub struct ClosedLoop {
    lp: Loop,
    measuring: Measuring,
    arm_at_s: f64,
    armed: bool,
    dt_s: f64,
    figures: FlapFigures,
}

impl ClosedLoop {
    /// `lp` stepped every `dt_s` from `arm_at_s` on.
    pub fn new(lp: Loop, measuring: Measuring, arm_at_s: f64, dt_s: f64) -> ClosedLoop {
        ClosedLoop {
            lp,
            measuring,
            arm_at_s,
            armed: false,
            dt_s,
            figures: FlapFigures::default(),
        }
    }

    /// Whether the loop is armed.
    pub fn armed(&self) -> bool {
        self.armed
    }

    /// One sample: the command to send, or `None` before arming. The saturation counts from
    /// arming on; the flap's angle and rate are the caller's to [`ClosedLoop::observe`].
    pub fn step(&mut self, s: &Sample) -> Option<Command> {
        if !self.armed {
            // The time stamps are k / rate: a tolerance of a thousandth of a sample.
            if s.t_s + 1e-3 * self.dt_s < self.arm_at_s {
                return None;
            }
            self.armed = true;
            self.lp.reset();
        }
        let m = self.measuring.measured(s);
        let c = self.lp.step(&m);
        let f = &mut self.figures;
        f.steps += 1;
        if c.saturated {
            f.saturated_s += self.dt_s;
        }
        if c.invalid {
            f.invalid_samples += 1;
        }
        Some(c)
    }

    /// The flap's angle (rad) and rate (rad/s) at a sample, counted once armed.
    pub fn observe(&mut self, flap_rad: f64, rate_rad_s: f64) {
        if self.armed {
            self.figures.observe(flap_rad, rate_rad_s);
        }
    }

    /// The flap figures so far.
    pub fn figures(&self) -> FlapFigures {
        self.figures
    }

    /// The loop.
    pub fn control_loop(&self) -> &Loop {
        &self.lp
    }
}
