//! Simulation: the integrator, the rig emulation (stick-slip, locks, hand loads) and sensors.

pub mod channels;
pub mod integrator;
pub mod noise;
pub mod rig;
pub mod sensors;

pub use channels::{Calibration, Channel, N_CHANNELS, Sample, Truth};
pub use integrator::{Dopri5, Stats, Tolerances};
pub use noise::NoiseGen;
pub use rig::{HAND_MOVE_S, Hand, PitchRegime, PlungeRegime, RigSim};
pub use sensors::SensorModel;
