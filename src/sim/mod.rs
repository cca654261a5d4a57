//! Simulation: the integrator, the rig emulation (stick-slip, locks, hand loads) and sensors.

pub mod channels;
pub mod noise;
pub mod sensors;

pub use channels::{Calibration, Channel, N_CHANNELS, Sample};
pub use noise::NoiseGen;
pub use sensors::SensorModel;
