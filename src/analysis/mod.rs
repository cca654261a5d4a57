//! Analysis layer: pure functions and streaming estimators over measured or simulated
//! signals. [`signal`] holds the shared signal processing (ring buffers, low-pass, noise
//! estimate, peak detector); [`lco`] the streaming response analysis (amplitude, frequency,
//! damping, live state and outcome); [`predict`] the model's bifurcation diagram by
//! simulation (batch runs of the simulator, analysed at the integrator's steps); [`envelope`] what a sweep
//! point decides from the envelope (steady for N cycles, spread, jumps of semi-stable LCOs);
//! [`modal`] the two modes of a free decay (matrix pencil); [`margin`] the flutter speed
//! extrapolated from subcritical decays (flutter margin, damping); [`gust`] the response to
//! harmonic gusts (linearised frequency response and by simulation); [`identify`] the wind-off
//! identification fits; [`sniffer`] the gust sniffer's calibration line; [`uncertain`] the one rounding rule for a value
//! with its uncertainty. A new fit goes here as its own module on top of [`signal`]; the
//! procedures that collect its data live in `session`.

pub mod envelope;
pub mod gust;
pub mod identify;
pub mod lco;
pub mod margin;
pub mod modal;
pub mod monte_carlo;
pub mod predict;
pub mod signal;
pub mod sniffer;
pub mod uncertain;

pub use lco::{
    Axis, AxisReport, LcoAnalyzer, LcoReport, Outcome, ResponseState, TailStats, analyse_tail,
};
