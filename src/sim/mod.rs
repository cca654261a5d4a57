//! Simulation: the integrator, the rig emulation (stick-slip, locks, hand loads) and sensors.

pub mod channels;

pub use channels::{Calibration, Channel, N_CHANNELS, Sample};
