//! The acquisition pipeline: a source's samples to the live analysis and the recording, the
//! operator's controls to the source and into the recording as events, the source's alarms
//! and gaps to whoever drives it. The console (`tui`) and the command line drive the same
//! [`Acquisition`]; what one shows, the other records.

use super::pipeline::{Analyzer, RecordSink, RecorderFactory};
use super::source::{
    Control, ControlError, Remote, Source, SourceKind, SourceMarker, SourceStatus,
};
use crate::analysis::LcoReport;
use crate::model::ModelConfig;
use crate::record::{Event, Mark};
use crate::sim::Sample;

/// Marks of a live session kept until the driver takes them ([`Acquisition::take_marks`]);
/// the oldest go first.
pub const PENDING_MARKS: usize = 1000;

/// The analysis is recorded this often, s of sample time.
pub const ANALYSIS_RECORD_S: f64 = 1.0;

/// The state of the recording, for the operator.
#[derive(Debug, Clone, PartialEq)]
pub enum RecStatus {
    /// Not recording, and why.
    Off { reason: String },
    /// Recording stopped by an error (e.g. disk full) at sample time `t_s`; stays until the
    /// next recording starts.
    Failed { reason: String, t_s: f64 },
    On {
        path: String,
        bytes: u64,
        duration_s: f64,
    },
}

/// Something the pipeline tells its driver: the console shows it, the command line prints it.
#[derive(Debug, Clone, PartialEq)]
pub enum Notice {
    /// A status line for the operator (a recording opened or closed).
    Message(String),
    /// An alarm: the source's (the rig link lost, the simulated rig tripped) or the
    /// recorder's (a write failed). Already recorded as an event where a recording is open.
    Alarm { message: String, t_s: f64 },
}

/// A source with its analysis and recording.
pub struct Acquisition {
    source: Box<dyn Source>,
    analyzer: Option<Box<dyn Analyzer>>,
    recorder: Option<Box<dyn RecordSink>>,
    factory: Option<RecorderFactory>,
    rec: RecStatus,
    recordings: Vec<String>,
    buf: Vec<Sample>,
    notices: Vec<Notice>,
    next_analysis_record_s: f64,
    /// Time of the latest sample, s.
    t_s: f64,
    /// The controls, alarms and markers recorded (or that would be, when not recording) since
    /// the driver last took them: what the console draws on the traces.
    marks: Vec<Mark>,
    /// Asked by the procedures' run loops: why to stop now (a signal), if so.
    stop: Option<fn() -> Option<String>>,
    /// The model beside the source (`console --twin`), its pairs since the screen last took
    /// them, and whether its latched alarm has been raised.
    twin: Option<crate::session::twin::Twin>,
    twin_pairs: Vec<crate::session::twin::Pair>,
    twin_alarmed: bool,
}

/// Most twin pairs kept for the screen between two takes (older are dropped).
pub const TWIN_PAIRS_KEPT: usize = 20_000;

impl Acquisition {
    pub fn new(source: Box<dyn Source>) -> Acquisition {
        Acquisition {
            source,
            analyzer: None,
            twin: None,
            twin_pairs: Vec::new(),
            twin_alarmed: false,
            recorder: None,
            factory: None,
            rec: RecStatus::Off {
                reason: "not started".into(),
            },
            recordings: Vec::new(),
            buf: Vec::with_capacity(1024),
            notices: Vec::new(),
            next_analysis_record_s: 0.0,
            t_s: 0.0,
            marks: Vec::new(),
            stop: None,
        }
    }

    /// The procedures' run loops ([`crate::session::sweep::run`] and the others) ask `stop`
    /// each pace and end with its reason (the caller then finishes the recording).
    pub fn with_stop(mut self, stop: fn() -> Option<String>) -> Acquisition {
        self.stop = Some(stop);
        self
    }

    /// Why the run loop must stop now, if it must.
    pub fn stop_requested(&self) -> Option<String> {
        self.stop.and_then(|f| f())
    }

    pub fn with_analyzer(mut self, a: Box<dyn Analyzer>) -> Acquisition {
        self.analyzer = Some(a);
        self
    }

    /// Records through `factory`: opens a recording now (if `start`) and on each
    /// [`Acquisition::start_recording`].
    pub fn with_recorder(mut self, factory: RecorderFactory, start: bool) -> Acquisition {
        self.factory = Some(factory);
        if start {
            self.start_recording();
        } else {
            self.rec = RecStatus::Off {
                reason: "r starts".into(),
            };
        }
        self
    }

    /// Recording is off for a reason (e.g. `--no-record`, logs/ not writable).
    pub fn recording_off(mut self, reason: &str) -> Acquisition {
        self.rec = RecStatus::Off {
            reason: reason.into(),
        };
        self
    }

    pub fn sample_rate_hz(&self) -> f64 {
        self.source.sample_rate_hz()
    }

    pub fn status(&self) -> SourceStatus {
        self.source.status()
    }

    /// The markers stored in a replayed recording.
    pub fn markers(&self) -> Vec<SourceMarker> {
        self.source.markers()
    }

    /// A recording's marks on the time axis (replay; none live) and the sample time of its
    /// first sample (playback position 0).
    pub fn recorded_marks(&self) -> (Vec<Mark>, f64) {
        (self.source.marks(), self.source.start_s())
    }

    /// The marks of this session since the last call (kicks, speed set points, locks, the
    /// hand, alarms, markers), oldest first: recorded or not, as they happen.
    pub fn take_marks(&mut self) -> Vec<Mark> {
        std::mem::take(&mut self.marks)
    }

    pub fn model_config(&self) -> Option<ModelConfig> {
        self.source.model_config()
    }

    /// What the source carries out itself (the tunnel speed, the kicks).
    pub fn remote(&self) -> Remote {
        self.source.remote()
    }

    /// The link's counters, on a rig link.
    pub fn link_stats(&self) -> Option<crate::rig::LinkStats> {
        self.source.link_stats()
    }

    /// Samples and messages written to the open recording, if one is open.
    pub fn recorded_counts(&self) -> Option<(u64, u64)> {
        self.recorder
            .as_ref()
            .map(|r| (r.samples_written(), r.messages_written()))
    }

    pub fn rec_status(&self) -> &RecStatus {
        &self.rec
    }

    /// The analysis now, if there is one.
    /// Runs the twin beside the source (or stops it): it restarts from the measured state at
    /// the next samples, and at every kick, release or speed change.
    pub fn set_twin(&mut self, twin: Option<crate::session::twin::Twin>) {
        self.twin = twin;
        self.twin_pairs.clear();
        self.twin_alarmed = false;
    }

    /// The twin's comparison now, when it runs.
    pub fn twin_status(&self) -> Option<crate::session::twin::TwinStatus> {
        self.twin.as_ref().map(|t| t.status())
    }

    /// The twin's pairs (measured and model, per sample) since the last take.
    pub fn take_twin_pairs(&mut self) -> Vec<crate::session::twin::Pair> {
        std::mem::take(&mut self.twin_pairs)
    }

    /// The operator acknowledged the twin's alarm: it may be raised again.
    pub fn acknowledge_twin(&mut self) {
        if let Some(t) = self.twin.as_mut() {
            t.acknowledge();
        }
        self.twin_alarmed = false;
    }

    pub fn report(&self) -> Option<LcoReport> {
        self.analyzer.as_ref().map(|a| a.report())
    }

    /// What happened since the last call, oldest first.
    pub fn take_notices(&mut self) -> Vec<Notice> {
        std::mem::take(&mut self.notices)
    }

    /// The recordings made so far (closed ones and the open one).
    pub fn recordings(&self) -> Vec<String> {
        let mut v = self.recordings.clone();
        if let Some(r) = &self.recorder {
            v.push(r.path());
        }
        v
    }

    /// Opens a new recording through the factory; its first events are the model and, on the
    /// simulator, the tunnel speed.
    pub fn start_recording(&mut self) {
        let label = self.source.status().kind.label();
        let Some(factory) = self.factory.as_mut() else {
            self.notices
                .push(Notice::Message("recording is not available here".into()));
            return;
        };
        match factory(label) {
            Ok(rec) => {
                tracing::info!(path = %rec.path(), "recording started");
                self.notices
                    .push(Notice::Message(format!("recording to {}", rec.path())));
                self.recorder = Some(rec);
                self.refresh_rec_status();
                let status = self.source.status();
                if let Some(model) = self.source.model_config() {
                    self.write_event(Event::ModelChanged { model });
                }
                // The speed at the start of the file, not a change: no mark.
                if status.kind == SourceKind::Sim {
                    self.write_event(Event::SpeedSet {
                        u_m_s: status.speed_m_s,
                    });
                }
            }
            Err(e) => {
                tracing::warn!(error = %e, "cannot record");
                self.rec = RecStatus::Off {
                    reason: format!("cannot record: {e}"),
                };
            }
        }
    }

    /// Closes the recording, if one is open.
    pub fn stop_recording(&mut self, reason: &str) {
        if let Some(rec) = self.recorder.take() {
            let path = rec.path();
            self.recordings.push(path.clone());
            let msg = match rec.finish() {
                Ok(()) => format!("recording closed: {path}"),
                Err(e) => {
                    tracing::error!(error = %e, "closing the recording failed");
                    format!("closing {path} failed: {e}")
                }
            };
            self.notices.push(Notice::Message(msg));
        }
        self.rec = RecStatus::Off {
            reason: reason.into(),
        };
    }

    /// A write failed (e.g. disk full): recording stops with an alarm, and the status says so
    /// until the next recording; the file stays readable up to its last closed chunk.
    fn recording_failed(&mut self, e: crate::record::RecordError) {
        tracing::error!(error = %e, "recording write failed");
        if let Some(rec) = self.recorder.take() {
            self.recordings.push(rec.path());
            let _ = rec.finish();
        }
        let t = self.t_s;
        self.rec = RecStatus::Failed {
            reason: format!("write failed: {e}"),
            t_s: t,
        };
        self.notices.push(Notice::Alarm {
            message: format!("recording stopped, write failed: {e}"),
            t_s: t,
        });
    }

    fn refresh_rec_status(&mut self) {
        if let Some(rec) = &self.recorder {
            self.rec = RecStatus::On {
                path: rec.path(),
                bytes: rec.bytes_written(),
                duration_s: rec.duration_s(),
            };
        }
    }

    /// Records an event at the latest sample time (nothing when not recording); a control,
    /// an alarm or a marker is also a mark ([`Acquisition::take_marks`]).
    pub fn record(&mut self, e: Event) {
        if let Some(t) = self.twin.as_mut() {
            t.event(self.t_s, &e);
        }
        if let Some(m) = e.mark(self.t_s) {
            if self.marks.len() == PENDING_MARKS {
                self.marks.remove(0);
            }
            self.marks.push(m);
        }
        self.write_event(e);
    }

    /// Writes an event at the latest sample time (nothing when not recording).
    fn write_event(&mut self, e: Event) {
        let t = self.t_s;
        if let Some(rec) = self.recorder.as_mut()
            && let Err(err) = rec.write_event(t, &e)
        {
            self.recording_failed(err);
        }
    }

    /// Records a procedure's message on its topic at the latest sample time (nothing when not
    /// recording).
    pub fn record_procedure(&mut self, topic: &str, message: &serde_json::Value) {
        let t = self.t_s;
        if let Some(rec) = self.recorder.as_mut()
            && let Err(err) = rec.write_procedure(topic, t, message)
        {
            self.recording_failed(err);
        }
    }

    /// Records an alarm raised above the pipeline (e.g. a safety limit seen by the console).
    pub fn record_alarm(&mut self, message: String) {
        tracing::warn!(%message, "alarm");
        self.record(Event::Alarm { message });
    }

    /// Applies an operator control to the source and records it. A kick or a seek restarts the
    /// analysis.
    pub fn apply(&mut self, control: Control) -> Result<(), ControlError> {
        tracing::info!(?control, "control");
        if let Err(e) = self.source.control(&control) {
            tracing::warn!(error = %e, "control refused");
            return Err(e);
        }
        let event = match control {
            Control::SetSpeed(u) => Some(Event::SpeedSet { u_m_s: u }),
            Control::Kick { axis, size } => {
                self.reset_analysis();
                Some(Event::Kick { axis, size })
            }
            Control::Lock { axis, locked } => Some(Event::Lock { axis, locked }),
            Control::Hold { axis, target } => Some(Event::Hold { axis, target }),
            Control::Release => Some(Event::Release),
            Control::NextModel => Some(match self.source.model_config() {
                Some(model) => Event::ModelChanged { model },
                None => Event::Command {
                    text: format!("model changed to {}", self.source.status().model),
                },
            }),
            Control::Seek(_) => {
                self.reset_analysis();
                None
            }
            Control::SetPlaying(_) | Control::SetRate(_) => None,
            Control::Gust(g) => Some(Event::Command {
                text: match g {
                    Some(g) => format!(
                        "gust generator: harmonic {} Hz, {} deg",
                        g.freq_hz,
                        g.amp_rad.to_degrees()
                    ),
                    None => "gust generator off".into(),
                },
            }),
            Control::GustInput(g) => Some(Event::Command {
                text: format!("simulated gust: {}", g.label()),
            }),
            Control::ProbeAngle(a) => Some(Event::Command {
                text: format!("sniffer probe at {} deg", a.to_degrees()),
            }),
            // The armed loop's commands go to the source directly and to `/control`; one
            // sent by hand is an event.
            Control::Flap { command_rad } => Some(Event::Command {
                text: format!("flap command {} deg", command_rad.to_degrees()),
            }),
        };
        if let Some(e) = event {
            self.record(e);
        }
        Ok(())
    }

    fn reset_analysis(&mut self) {
        if let Some(a) = self.analyzer.as_mut() {
            a.reset();
        }
    }

    /// Brings the source up to `now_s` seconds of session time: every new sample goes to the
    /// analysis, the recording and then `on_sample` (the screen), oldest first. Lost samples
    /// are recorded as a gap and restart the analysis; the source's alarms become notices.
    pub fn poll(&mut self, now_s: f64, mut on_sample: impl FnMut(&Sample)) -> usize {
        self.buf.clear();
        self.source.poll(now_s, &mut self.buf);
        while let Some(e) = self.source.take_event() {
            self.record(e);
        }
        // Lost samples are recorded; the analysis bridges short gaps in time and restarts
        // after long ones by itself (analysis::lco::BRIDGE_PERIOD_FRACTION).
        if let Some(lost) = self.source.take_gap() {
            self.record(Event::Gap {
                lost_samples: lost,
                reason: "samples lost on the link".into(),
            });
        }
        while let Some(text) = self.source.take_note() {
            self.record(Event::Note { text: text.clone() });
            self.notices.push(Notice::Message(text));
        }
        if let Some(message) = self.source.take_alarm() {
            self.record_alarm(message.clone());
            self.notices.push(Notice::Alarm {
                message,
                t_s: self.t_s,
            });
        }
        let buf = std::mem::take(&mut self.buf);
        for s in &buf {
            if s.t_s < self.t_s {
                // Time went back (a replay sought back or played again from its start): the
                // analysis starts over on the data at the new time, rather than skip it as
                // out of order.
                self.reset_analysis();
                if let Some(t) = self.twin.as_mut() {
                    t.restart_now(s.t_s, "replay sought");
                }
            }
            if let Some(t) = self.twin.as_mut()
                && let Some(p) = t.sample(s)
            {
                if self.twin_pairs.len() == TWIN_PAIRS_KEPT {
                    // nobody took them: keep the newer half
                    self.twin_pairs.drain(..TWIN_PAIRS_KEPT / 2);
                }
                self.twin_pairs.push(p);
            }
            if let Some(a) = self.analyzer.as_mut() {
                a.push(
                    s.t_s,
                    s.get(crate::sim::Channel::Plunge),
                    s.get(crate::sim::Channel::Pitch),
                );
            }
            self.t_s = s.t_s;
            if let Some(rec) = self.recorder.as_mut()
                && let Err(e) = rec.write_sample(s)
            {
                self.recording_failed(e);
            }
            on_sample(s);
        }
        let n = buf.len();
        self.buf = buf;
        if !self.twin_alarmed
            && let Some(alarm) = self.twin.as_ref().and_then(|t| t.status().alarm)
        {
            self.twin_alarmed = true;
            self.record_alarm(alarm.message.clone());
            self.notices.push(Notice::Alarm {
                message: alarm.message,
                t_s: alarm.t_s,
            });
        }
        if let Some(rec) = self.recorder.as_mut()
            && let Err(e) = rec.tick()
        {
            self.recording_failed(e);
        }
        if self.recorder.is_some()
            && self.t_s >= self.next_analysis_record_s
            && let Some(report) = self.report()
        {
            self.next_analysis_record_s = self.t_s + ANALYSIS_RECORD_S;
            let t = self.t_s;
            if let Some(rec) = self.recorder.as_mut()
                && let Err(e) = rec.write_analysis(t, &report)
            {
                self.recording_failed(e);
            }
        }
        self.refresh_rec_status();
        n
    }

    /// Closes the recording; call once at the end.
    pub fn finish(&mut self) {
        self.stop_recording("closed");
    }
}
