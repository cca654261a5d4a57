//! What the console feeds its samples to besides the screen: the live analysis and the
//! recorder. Both are traits so the console runs with or without them (e.g. recording off).

use super::app::LcoView;
use super::source::Axis;
use crate::model::ModelConfig;
use crate::sim::Sample;

/// An operator control or a console event, as recorded.
#[derive(Debug, Clone, PartialEq)]
pub enum ConsoleEvent {
    SpeedSet {
        u_m_s: f64,
    },
    Kick {
        axis: Axis,
        size: f64,
    },
    Lock {
        axis: Axis,
        locked: bool,
    },
    /// The new model: its configuration when the source knows it, and its label.
    ModelChanged {
        model: Option<ModelConfig>,
        label: String,
    },
    Marker {
        note: String,
    },
    Alarm {
        message: String,
    },
    Gap {
        lost_samples: u64,
        reason: String,
    },
}

/// The live analysis of plunge and pitch.
pub trait Analyzer {
    fn push(&mut self, t_s: f64, h_m: f64, alpha_rad: f64);
    /// Starts over (after a kick, a seek or lost samples).
    fn reset(&mut self);
    /// What the LCO panel shows.
    fn view(&self) -> LcoView;
    /// The full report, as recorded.
    fn report_json(&self) -> serde_json::Value;
}

/// Where a recording goes. Errors are messages for the operator.
pub trait RecordSink {
    fn write_sample(&mut self, s: &Sample) -> Result<(), String>;
    fn write_event(&mut self, t_s: f64, e: &ConsoleEvent) -> Result<(), String>;
    fn write_analysis(&mut self, t_s: f64, report: &serde_json::Value) -> Result<(), String>;
    fn bytes_written(&self) -> u64;
    fn duration_s(&self) -> f64;
    fn path(&self) -> String;
    /// Called on every console tick: closes a chunk that has been open long enough even when
    /// no sample arrives (a quiet source).
    fn tick(&mut self) -> Result<(), String> {
        Ok(())
    }
    /// Closes the file (flushes what is buffered).
    fn finish(self: Box<Self>) -> Result<(), String>;
}

/// Opens a new recording (the `r` key, and the one at start); the argument names the source.
pub type RecorderFactory = Box<dyn FnMut(&str) -> Result<Box<dyn RecordSink>, String>>;
