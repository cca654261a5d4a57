//! The console's pipeline traits on the real analysis and recorder.

use super::app::{LcoView, LiveState};
use super::pipeline::{Analyzer, ConsoleEvent, RecordSink};
use super::source::Axis;
use crate::analysis::lco::{LcoAnalyzer, ResponseState};
use crate::record::{self, Event, Recorder};
use crate::sim::Sample;

impl Analyzer for LcoAnalyzer {
    fn push(&mut self, t_s: f64, h_m: f64, alpha_rad: f64) {
        LcoAnalyzer::push(self, t_s, h_m, alpha_rad);
    }

    fn reset(&mut self) {
        LcoAnalyzer::reset(self);
    }

    fn view(&self) -> LcoView {
        let r = self.report();
        LcoView {
            state: match r.state {
                ResponseState::AtRest => LiveState::AtRest,
                ResponseState::Decaying => LiveState::Decaying,
                ResponseState::Lco => LiveState::Lco,
                ResponseState::Growing => LiveState::Growing,
                ResponseState::OverLimit => LiveState::OverLimit,
            },
            plunge_amplitude_m: r.plunge_amplitude_m,
            pitch_amplitude_rad: r.pitch_amplitude_rad,
            frequency_hz: r.frequency_hz,
            damping_ratio: r.damping_ratio,
        }
    }

    fn report_json(&self) -> serde_json::Value {
        serde_json::to_value(self.report()).unwrap_or(serde_json::Value::Null)
    }
}

fn axis(a: Axis) -> record::Axis {
    match a {
        Axis::Plunge => record::Axis::Plunge,
        Axis::Pitch => record::Axis::Pitch,
    }
}

/// The recorded form of a console event.
pub fn to_record_event(e: &ConsoleEvent) -> Event {
    match e {
        ConsoleEvent::SpeedSet { u_m_s } => Event::SpeedSet { u_m_s: *u_m_s },
        ConsoleEvent::Kick { axis: a, size } => Event::Kick {
            axis: axis(*a),
            size: *size,
        },
        ConsoleEvent::Lock { axis: a, locked } => Event::Lock {
            axis: axis(*a),
            locked: *locked,
        },
        ConsoleEvent::ModelChanged { model: Some(m), .. } => Event::ModelChanged { model: *m },
        ConsoleEvent::ModelChanged { model: None, label } => Event::Command {
            text: format!("model changed to {label}"),
        },
        ConsoleEvent::Marker { note } => Event::Marker { note: note.clone() },
        ConsoleEvent::Alarm { message } => Event::Alarm {
            message: message.clone(),
        },
        ConsoleEvent::Gap {
            lost_samples,
            reason,
        } => Event::Gap {
            lost_samples: *lost_samples,
            reason: reason.clone(),
        },
    }
}

impl RecordSink for Recorder {
    fn write_sample(&mut self, s: &Sample) -> Result<(), String> {
        Recorder::write_sample(self, s).map_err(|e| e.to_string())
    }

    fn write_event(&mut self, t_s: f64, e: &ConsoleEvent) -> Result<(), String> {
        Recorder::write_event(self, t_s, &to_record_event(e)).map_err(|e| e.to_string())
    }

    fn write_analysis(&mut self, t_s: f64, report: &serde_json::Value) -> Result<(), String> {
        Recorder::write_analysis(self, t_s, report).map_err(|e| e.to_string())
    }

    fn bytes_written(&self) -> u64 {
        Recorder::bytes_written(self)
    }

    fn duration_s(&self) -> f64 {
        Recorder::duration_s(self)
    }

    fn path(&self) -> String {
        Recorder::path(self).display().to_string()
    }

    fn tick(&mut self) -> Result<(), String> {
        Recorder::flush_if_due(self)
            .map(|_| ())
            .map_err(|e| e.to_string())
    }

    fn finish(self: Box<Self>) -> Result<(), String> {
        Recorder::finish(*self).map_err(|e| e.to_string())
    }
}
