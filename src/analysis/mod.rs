//! Analysis layer: pure functions and streaming estimators over measured or simulated
//! signals. [`signal`] holds the shared signal processing (ring buffers, low-pass, noise
//! estimate, peak detector); [`lco`] the streaming response analysis (amplitude, frequency,
//! damping, live state and outcome); [`predict`] the model's bifurcation diagram by
//! simulation (batch runs of the simulator, analysed at the integrator's steps); [`gust`] the
//! response to harmonic gusts (linearised frequency response and by simulation). A new fit
//! (identification, flutter margin) goes here as its own module on top of [`signal`]; the
//! procedures that collect its data live in `session`.

pub mod gust;
pub mod identify;
pub mod lco;
pub mod predict;
pub mod signal;

pub use lco::{
    Axis, AxisReport, LcoAnalyzer, LcoReport, Outcome, ResponseState, TailStats, analyse_tail,
};
