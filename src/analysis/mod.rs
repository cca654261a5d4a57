//! Analysis layer: streaming LCO analysis of the response (and, from other engineers,
//! identification, sweeps and the flutter margin).

pub mod lco;

pub use lco::{
    Axis, AxisReport, LcoAnalyzer, LcoReport, Outcome, ResponseState, TailStats, analyse_tail,
};
