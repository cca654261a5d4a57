//! What the samples feed besides the screen: the live analysis and the recorder. Both are
//! traits so a session runs with or without them (e.g. recording off), and tests can put a
//! memory sink or a failing disk in the recorder's place.

use crate::analysis::{LcoAnalyzer, LcoReport};
use crate::record::{Event, RecordError, Recorder};
use crate::sim::Sample;

/// The live analysis of plunge and pitch.
pub trait Analyzer {
    fn push(&mut self, t_s: f64, h_m: f64, alpha_rad: f64);
    /// Starts over (after a kick, a seek or lost samples).
    fn reset(&mut self);
    /// The analysis now (shown on the LCO panel, recorded on `/analysis`).
    fn report(&self) -> LcoReport;
}

impl Analyzer for LcoAnalyzer {
    fn push(&mut self, t_s: f64, h_m: f64, alpha_rad: f64) {
        LcoAnalyzer::push(self, t_s, h_m, alpha_rad);
    }

    fn reset(&mut self) {
        LcoAnalyzer::reset(self);
    }

    fn report(&self) -> LcoReport {
        LcoAnalyzer::report(self)
    }
}

/// Where a recording goes.
pub trait RecordSink {
    fn write_sample(&mut self, s: &Sample) -> Result<(), RecordError>;
    fn write_event(&mut self, t_s: f64, e: &Event) -> Result<(), RecordError>;
    fn write_analysis(&mut self, t_s: f64, report: &LcoReport) -> Result<(), RecordError>;
    /// A procedure's message on its own topic (e.g. `/identify`). Sinks that keep no
    /// procedures (tests of the live screen) may leave the default, which keeps nothing.
    fn write_procedure(
        &mut self,
        _topic: &str,
        _t_s: f64,
        _message: &serde_json::Value,
    ) -> Result<(), RecordError> {
        Ok(())
    }
    fn bytes_written(&self) -> u64;
    /// Samples and messages written so far (0 for sinks that do not count).
    fn samples_written(&self) -> u64 {
        0
    }
    fn messages_written(&self) -> u64 {
        0
    }
    fn duration_s(&self) -> f64;
    fn path(&self) -> String;
    /// Called on every tick of the session: closes a chunk that has been open long enough even
    /// when no sample arrives (a quiet source).
    fn tick(&mut self) -> Result<(), RecordError> {
        Ok(())
    }
    /// Closes the file (flushes what is buffered).
    fn finish(self: Box<Self>) -> Result<(), RecordError>;
}

impl RecordSink for Recorder {
    fn write_sample(&mut self, s: &Sample) -> Result<(), RecordError> {
        Recorder::write_sample(self, s)
    }

    fn write_event(&mut self, t_s: f64, e: &Event) -> Result<(), RecordError> {
        Recorder::write_event(self, t_s, e)
    }

    fn write_analysis(&mut self, t_s: f64, report: &LcoReport) -> Result<(), RecordError> {
        Recorder::write_analysis(self, t_s, report)
    }

    fn write_procedure(
        &mut self,
        topic: &str,
        t_s: f64,
        message: &serde_json::Value,
    ) -> Result<(), RecordError> {
        Recorder::write_procedure(self, topic, t_s, message)
    }

    fn bytes_written(&self) -> u64 {
        Recorder::bytes_written(self)
    }

    fn samples_written(&self) -> u64 {
        Recorder::samples_written(self)
    }

    fn messages_written(&self) -> u64 {
        Recorder::messages_written(self)
    }

    fn duration_s(&self) -> f64 {
        Recorder::duration_s(self)
    }

    fn path(&self) -> String {
        Recorder::path(self).display().to_string()
    }

    fn tick(&mut self) -> Result<(), RecordError> {
        Recorder::flush_if_due(self).map(|_| ())
    }

    fn finish(self: Box<Self>) -> Result<(), RecordError> {
        Recorder::finish(*self)
    }
}

/// Opens a new recording (the console's `r` key, and the one at start); the argument names
/// the source.
pub type RecorderFactory = Box<dyn FnMut(&str) -> Result<Box<dyn RecordSink>, RecordError>>;
