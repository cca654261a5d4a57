//! The acquisition pipeline: a source's samples to the live analysis and the recording, the
//! operator's controls to the source and into the recording as events, the source's alarms
//! and gaps to whoever drives it. The console (`tui`) and the command line drive the same
//! [`Acquisition`]; what one shows, the other records.

use super::arming::{
    ArmError, Arming, ArmingStatus, DisarmCause, LinkHealth, Precondition, SharedLoop,
};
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
    /// The armed controller, when one is loaded, with what it reads the channels with.
    arming: Option<SharedLoop>,
    /// The source steps the loop itself, on each sample as it arrives.
    loop_on_source: bool,
    /// Seconds on a monotonic clock: the loop's latency is measured with it.
    timer: Box<dyn FnMut() -> f64>,
    /// Session time the source was last polled to, and the newest sample came at, s.
    polled_to_s: f64,
    sample_at_s: f64,
}

/// How the armed loop reads the tunnel speed and the sniffer from a sample: the same
/// calibration the simulator's closed loop reads them with.
pub use super::closed_loop::Measuring as MeasureCal;

/// The flap encoder's reading of a sample, rad.
pub fn flap_reading(s: &Sample) -> Option<f64> {
    Some(s.get(crate::sim::Channel::Flap))
}

fn monotonic_timer() -> Box<dyn FnMut() -> f64> {
    let start = std::time::Instant::now();
    Box::new(move || start.elapsed().as_secs_f64())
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
            arming: None,
            loop_on_source: false,
            timer: monotonic_timer(),
            polled_to_s: 0.0,
            sample_at_s: 0.0,
        }
    }

    /// A controller to arm ([`crate::session::arming`]): a source that steps the loop itself
    /// ([`Source::attach_loop`]: the rig link, on its reader thread as each sample arrives)
    /// is given it; otherwise from now on the source is polled one sample period at a time
    /// and the loop stepped on every sample, before the analysis, the recording and the
    /// screen. Its `/control` records go to the recording.
    pub fn with_controller(mut self, arming: Arming, cal: MeasureCal) -> Acquisition {
        if self.recorder.is_some() {
            let m = arming.loaded_record().to_json();
            self.record_procedure(crate::record::control::CONTROL_TOPIC, &m);
        }
        let lp = SharedLoop::new(arming, cal);
        self.loop_on_source = self.source.attach_loop(lp.clone());
        self.arming = Some(lp);
        self.flush_control();
        self
    }

    /// The armed loop is stepped by the source as samples arrive, not on the polls: the
    /// console need not poll every sample period.
    pub fn loop_on_source(&self) -> bool {
        self.loop_on_source
    }

    /// A controller is loaded.
    pub fn has_controller(&self) -> bool {
        self.arming.is_some()
    }

    /// The clock the loop's latency is measured with (seconds, monotonic); tests give one
    /// that they move.
    pub fn with_loop_timer(mut self, timer: Box<dyn FnMut() -> f64>) -> Acquisition {
        self.timer = timer;
        self
    }

    /// The armed controller's state, when a controller is loaded.
    pub fn arming_status(&self) -> Option<ArmingStatus> {
        self.arming.as_ref().map(|l| l.lock().arming.status())
    }

    /// `f` on the armed controller, when one is loaded (under its lock: keep it short).
    pub fn with_arming<R>(&self, f: impl FnOnce(&Arming) -> R) -> Option<R> {
        self.arming.as_ref().map(|l| f(&l.lock().arming))
    }

    /// The source has a flap.
    pub fn has_flap(&self) -> bool {
        self.source.has_flap()
    }

    fn link_health(&self) -> LinkHealth {
        match self.source.status().health {
            super::source::Health::Link { up: false, .. } => LinkHealth {
                up: false,
                detail: "the rig link is down".into(),
            },
            _ => LinkHealth::UP,
        }
    }

    /// The preconditions of arming as they are now (none without a controller).
    pub fn arm_preconditions(&self) -> Vec<Precondition> {
        let link = self.link_health();
        let flap = self.source.has_flap();
        self.arming
            .as_ref()
            .map_or_else(Vec::new, |l| l.lock().arming.preconditions(flap, &link))
    }

    /// The operator confirmed arming: the flap check starts, or the refusal says why.
    pub fn request_arm(&mut self) -> Result<(), ArmError> {
        let link = self.link_health();
        let flap = self.source.has_flap();
        let r = match self.arming.as_mut() {
            None => Err(ArmError::NoController),
            Some(l) => l.lock().arming.request_arm(flap, &link),
        };
        self.flush_control();
        r
    }

    /// The operator's disarm: always taken; false when nothing was armed.
    pub fn disarm(&mut self) -> bool {
        let done = self
            .arming
            .as_ref()
            .is_some_and(|l| l.lock().arming.disarm(DisarmCause::Operator));
        self.flush_control();
        done
    }

    /// Writes the armed loop's records to `/control`; an automatic disarm is an alarm too.
    fn flush_control(&mut self) {
        let Some(l) = self.arming.as_ref() else {
            return;
        };
        let records = l.lock().arming.take_records(false);
        for (_, r) in records {
            if let crate::record::control::ControlRecord::Disarm { cause, reason } = &r {
                if cause == "operator" {
                    self.notices
                        .push(Notice::Message(format!("controller {reason}")));
                } else {
                    let message = format!("controller disarmed: {reason}");
                    self.record_alarm(message.clone());
                    self.notices.push(Notice::Alarm {
                        message,
                        t_s: self.t_s,
                    });
                }
            }
            self.record_procedure(crate::record::control::CONTROL_TOPIC, &r.to_json());
        }
    }

    /// The armed loop's step on one sample: the command goes to the source at once.
    fn step_loop(&mut self, s: &Sample, link: &LinkHealth, arrival_s: f64) {
        let Some(l) = self.arming.as_ref() else {
            return;
        };
        let source = &mut self.source;
        let timer = &mut self.timer;
        l.lock().step(
            s,
            link,
            |c| {
                source
                    .control(&Control::Flap { command_rad: c })
                    .map_err(|e| e.to_string())
            },
            || timer() - arrival_s,
        );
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
    /// What the flap did under a controller the source runs itself ([`Source::flap_figures`]).
    pub fn flap_figures(&self) -> Option<super::closed_loop::FlapFigures> {
        self.source.flap_figures()
    }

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
                // The controller loaded, first on `/control`.
                if let Some(l) = &self.arming {
                    let m = l.lock().arming.loaded_record().to_json();
                    self.record_procedure(crate::record::control::CONTROL_TOPIC, &m);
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
    /// With a controller loaded the source is polled one sample period at a time (at most
    /// [`super::source::MAX_CATCH_UP_S`] of them), so each command goes out before the next
    /// sample is made or read.
    pub fn poll(&mut self, now_s: f64, mut on_sample: impl FnMut(&Sample)) -> usize {
        if self.arming.is_none() || self.loop_on_source {
            return self.poll_to(now_s, &mut on_sample);
        }
        let dt = 1.0 / self.source.sample_rate_hz();
        let max = (super::source::MAX_CATCH_UP_S / dt).ceil() as u64;
        let from = self.polled_to_s.max(now_s - max as f64 * dt);
        let mut n = 0;
        let mut k = 1;
        while from + k as f64 * dt < now_s && k < max {
            n += self.poll_to(from + k as f64 * dt, &mut on_sample);
            k += 1;
        }
        n + self.poll_to(now_s, &mut on_sample)
    }

    fn poll_to(&mut self, now_s: f64, on_sample: &mut impl FnMut(&Sample)) -> usize {
        let prev_poll_s = std::mem::replace(&mut self.polled_to_s, now_s);
        self.buf.clear();
        self.source.poll(now_s, &mut self.buf);
        let arrival_s = (self.timer)();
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
        if self.arming.is_some() {
            let link = self.link_health();
            if buf.is_empty() {
                let dt = now_s - prev_poll_s.min(now_s);
                let age = now_s - self.sample_at_s;
                let dt = dt.max(1.0 / self.source.sample_rate_hz());
                let c = self
                    .arming
                    .as_ref()
                    .and_then(|l| l.lock().arming.idle(age, dt));
                if let Some(c) = c {
                    // The link is stale: the centring command goes on console time (the
                    // device's watchdog centres the flap if it cannot arrive).
                    let _ = self.source.control(&Control::Flap { command_rad: c });
                }
            } else {
                self.sample_at_s = now_s;
            }
            if !self.loop_on_source {
                for s in &buf {
                    self.step_loop(s, &link, arrival_s);
                }
            }
        }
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
        // The loop's records after the samples they were made on (times in order).
        self.flush_control();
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
