//! Simulation: the integrator, the rig emulation (stick-slip, locks, hand loads) and sensors.

pub mod channels;
pub mod integrator;
pub mod noise;
pub mod rig;
pub mod sensors;
pub mod servo;

pub use channels::{Calibration, Channel, N_CHANNELS, Sample, Truth};
pub use integrator::{Dopri5, Stats, ToleranceError, Tolerances};
pub use noise::NoiseGen;
pub use rig::{
    HAND_MOVE_S, Hand, MAX_STEPS_PER_SAMPLE, PitchRegime, PlungeRegime, RigSim, SimError, StepSpan,
    StepsEnd, Stops, Trip,
};
pub use sensors::SensorModel;
pub use servo::Servo;

use crate::model::{ModelConfig, Profile};

/// The simulated rig with its sensors: mechanics ([`RigSim`]) and measurement
/// ([`SensorModel`]), one [`Sample`] per sample period.
#[derive(Debug, Clone)]
pub struct Simulator {
    pub rig: RigSim,
    pub sensors: SensorModel,
}

impl Simulator {
    /// The rig at rest, wind off, with the profile's sensors (seeded from the profile).
    pub fn new(profile: &Profile, model: ModelConfig) -> Simulator {
        Simulator {
            rig: RigSim::new(profile, model),
            sensors: SensorModel::new(profile),
        }
    }

    /// Advances one sample period: the exact state and what the sensors report of it. The rig
    /// never runs out, so this is a method rather than an `Iterator`.
    #[allow(clippy::should_implement_trait)]
    pub fn next(&mut self) -> (Truth, Sample) {
        let truth = self.rig.advance();
        let sample = self.sensors.measure(&truth);
        (truth, sample)
    }

    /// Commands the flap, rad (trailing edge down positive): see [`RigSim::set_flap_command`].
    pub fn set_flap_command(&mut self, rad: f64) {
        self.rig.set_flap_command(rad);
    }
}
