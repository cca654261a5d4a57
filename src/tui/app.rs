//! The console's state, the operator's actions and the one `update` that applies them.
//!
//! The console is on one [`Screen`] at a time, each with its own state and keys; modal steps
//! (typed entries, confirmations, the help) stack above it in [`State::modals`] and get the keys
//! first, the top one before the others. `update` never does I/O: what must happen outside the
//! state (a control for the source, a marker for the recorder, the bell) is queued in
//! [`State::outbox`] as an [`Effect`] that the event loop carries out. Rendering (`ui::render`)
//! is a pure function of the state.

use crate::analysis::LcoReport;
use crate::model::Axis;
use crate::record::Mark;
use crate::session::acquisition::RecStatus;
use crate::session::identify::{Input, Phase};
use crate::session::replay_source::REPLAY_RATES;
use crate::session::source::{Control, Health, Remote, SourceKind, SourceMarker, SourceStatus};
use crate::session::twin::TwinStatus;
use crate::sim::{Channel, Sample};
use std::collections::VecDeque;

pub use super::gust::{GustScreen, GustView};
use super::shared::{Console, Host};
pub use super::shared::{LiveScreen, Modal, Point, parse_number};
pub use super::sniffer::{SnifferScreen, SnifferView};
pub use super::sweep::{SweepScreen, SweepView};
pub use super::wizard::{IdentifyScreen, WizardView};
use crate::session::sniffer_cal::{Input as SnifferInput, Phase as SnifferPhase};
use crate::session::sweep::Input as SweepInput;

/// Time windows of the traces, s (zoom steps).
/// The gust prompt's text: `F A` (frequency in Hz, amplitude in degrees, separated by a
/// space, `:` or `,`) for the PPDS's harmonic gust, or `off` (or `0`). The PPDS makes up to
/// 10 Hz and 20 deg; the sniffer reads linearly within 5 deg.
pub fn parse_gust(text: &str) -> Result<Option<crate::session::HarmonicGust>, String> {
    let t = text.trim();
    if t.eq_ignore_ascii_case("off") || t == "0" {
        return Ok(None);
    }
    let parts: Vec<&str> = t.split([' ', ':', ',']).filter(|p| !p.is_empty()).collect();
    let [f, a] = parts[..] else {
        return Err(format!(
            "`{t}`: type the frequency in Hz and the amplitude in deg (e.g. `3 0.5`), or `off`"
        ));
    };
    let num = |s: &str, what: &str| {
        s.parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("{what} `{s}` is not a number"))
    };
    let f = num(f, "frequency")?;
    let a = num(a, "amplitude")?;
    if !(f > 0.0 && f <= 10.0) {
        return Err(format!(
            "frequency {f} Hz: the PPDS makes above 0 up to 10 Hz"
        ));
    }
    if !(0.0..=20.0).contains(&a) {
        return Err(format!("amplitude {a} deg: the PPDS makes 0 to 20 deg"));
    }
    Ok(Some(crate::session::HarmonicGust {
        freq_hz: f,
        amp_rad: a.to_radians(),
    }))
}

/// What the gust prompt was given: the PPDS's harmonic gust (or off), or on the simulator a
/// gust of its own.
#[derive(Debug, Clone, PartialEq)]
pub enum GustEntry {
    /// `F A` (Hz, deg) or `off`: the gust generator upstream.
    Ppds(Option<crate::session::HarmonicGust>),
    /// `1cos LEN_S A` or `step A` (s, deg): a discrete gust of the simulator from now on.
    Simulated(crate::model::gust::Gust),
}

/// Reads the gust prompt: `F A` (the PPDS's harmonic gust, Hz and deg), `off`, `1cos LEN_S A`
/// (a 1-cos gust lasting LEN_S seconds) or `step A` (deg). Errors say what is wrong.
pub fn parse_gust_entry(text: &str) -> Result<GustEntry, String> {
    use crate::model::gust::{Gust, GustLength};
    let t = text.trim();
    let parts: Vec<&str> = t.split([' ', ':', ',']).filter(|p| !p.is_empty()).collect();
    let num = |s: &str, what: &str| {
        s.parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("{what} `{s}` is not a number"))
    };
    let amp = |s: &str| {
        let a = num(s, "amplitude")?;
        if a.abs() > 20.0 {
            return Err(format!("amplitude {a} deg: at most 20 deg"));
        }
        Ok(a.to_radians())
    };
    let g = match parts.first().map(|p| p.to_ascii_lowercase()).as_deref() {
        Some("1cos") => {
            let [_, len, a] = parts[..] else {
                return Err(format!(
                    "`{t}`: a 1-cos gust is `1cos LEN_S A` (length in s, amplitude in deg)"
                ));
            };
            let len = num(len, "length")?;
            if !(len > 0.0 && len <= 60.0) {
                return Err(format!("length {len} s: above 0 up to 60 s"));
            }
            Gust::OneMinusCos {
                length: GustLength::Seconds(len),
                amp_rad: amp(a)?,
            }
        }
        Some("step") => {
            let [_, a] = parts[..] else {
                return Err(format!("`{t}`: a step gust is `step A` (amplitude in deg)"));
            };
            Gust::Step { amp_rad: amp(a)? }
        }
        _ => return parse_gust(t).map(GustEntry::Ppds),
    };
    g.validate().map_err(|e| e.to_string())?;
    Ok(GustEntry::Simulated(g))
}

/// History kept for the traces, s: a frozen display pans back through it.
pub const HISTORY_S: f64 = 600.0;

/// Cursor steps per window on a frozen display.
pub const CURSOR_STEPS: f64 = 40.0;

pub const WINDOWS_S: [f64; 7] = [2.0, 5.0, 10.0, 20.0, 30.0, 45.0, 60.0];
/// Default time window, s.
pub const DEFAULT_WINDOW_S: f64 = 10.0;
/// A limit alarm counts as one onset while samples cross the limit within this long of each
/// other (the same hold as the analysis's OVER LIMIT state), s.
pub const ALARM_HOLD_S: f64 = crate::analysis::lco::OVER_LIMIT_HOLD_S;
/// Entries the alarm and event log keeps (the oldest go first).
pub const LOG_ENTRIES: usize = 500;
/// A live source whose newest sample is older than this shows its numbers as stale, s.
pub const STALE_AFTER_S: f64 = 0.5;
/// Replay seek step (Left/Right), s.
pub const SEEK_STEP_S: f64 = 5.0;
/// Marks of a live session the console keeps for the traces (the oldest go first).
pub const MARKS_KEPT: usize = 500;
/// Jumping to the previous mark during playback skips one passed less than this long ago (so
/// that `[` just after a jump goes on back), s.
pub const JUMP_BACK_GRACE_S: f64 = 0.5;

/// Console options.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    /// Frame cap, frames per second.
    pub fps: f64,
    /// ASCII markers for the charts instead of Braille.
    pub ascii: bool,
    /// Colours (off with `NO_COLOR`).
    pub color: bool,
    /// Default plunge kick, m.
    pub kick_plunge_m: f64,
    /// Default pitch kick, rad (typed and shown in degrees).
    pub kick_pitch_rad: f64,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            fps: 20.0,
            ascii: false,
            color: true,
            kick_plunge_m: 0.005,
            kick_pitch_rad: 0.05,
        }
    }
}

/// What the chart area shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum View {
    Traces,
    Phase,
}

/// Where the operator is. Each screen has its own state, keys (keymap contexts) and footer.
#[derive(Debug, Clone, PartialEq)]
pub enum Screen {
    /// Traces and the LCO panel of a live source (the simulator or the rig).
    Live(LiveScreen),
    /// The same of a recording, with playback.
    Replay(ReplayScreen),
    /// The guided wind-off identification (`i` from the live screen): one screen per step, then
    /// the summary. The procedure runs in the event loop; this is what it shows.
    Identify(Box<IdentifyScreen>),
    /// The bifurcation sweep (`b` from the live screen): the live diagram, the points and the
    /// flutter prediction. The procedure runs in the event loop; this is what it shows.
    Sweep(Box<SweepScreen>),
    /// The gust response sweep (`G` from the live screen, after its plan prompt): the
    /// frequency response as it grows, the points and the gust-to-lift fit. The procedure runs
    /// in the event loop; this is what it shows.
    Gust(Box<GustScreen>),
    /// The gust sniffer's calibration (`S` from the live screen): the points, the lines with
    /// their uncertainties, the linear range and the speed-independence check.
    Sniffer(Box<SnifferScreen>),
    /// The armed controller (`C` from the live screen): the flap against its command, the
    /// saturation, the loop's timing, the state and the last disarm; `A` arms.
    Control(Box<super::control::ControlScreen>),
}

/// The replay screen's own state.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ReplayScreen {
    /// The markers stored in the recording.
    pub markers: Vec<SourceMarker>,
    /// The recording's controls, alarms and markers as marks on the time axis, in time order.
    pub marks: Vec<Mark>,
    /// Sample time of the recording's first sample (playback position 0), s.
    pub start_s: f64,
}

/// Which screen, without its state (keymap contexts name it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScreenKind {
    Live,
    Replay,
    /// A step of the identification.
    Identify,
    /// The identification's summary (every step done).
    IdentifySummary,
    /// The bifurcation sweep.
    Sweep,
    /// The gust response sweep.
    Gust,
    /// The gust sniffer's calibration.
    Sniffer,
    /// The armed controller's screen.
    Control,
}

impl Screen {
    pub fn kind(&self) -> ScreenKind {
        match self {
            Screen::Live(_) => ScreenKind::Live,
            Screen::Replay(_) => ScreenKind::Replay,
            Screen::Identify(w) if w.view.phase == Phase::Summary => ScreenKind::IdentifySummary,
            Screen::Identify(_) => ScreenKind::Identify,
            Screen::Sweep(_) => ScreenKind::Sweep,
            Screen::Gust(_) => ScreenKind::Gust,
            Screen::Sniffer(_) => ScreenKind::Sniffer,
            Screen::Control(_) => ScreenKind::Control,
        }
    }
}

/// What the chart area shows and how.
#[derive(Debug, Clone)]
pub struct Display {
    pub trace: Trace,
    /// A copy of the trace taken when the display was frozen.
    pub frozen: Option<Trace>,
    pub window_s: f64,
    pub autoscale: bool,
    pub view: View,
    /// Frozen: how far the view's end lies before the frozen trace's end, s.
    pub pan_s: f64,
    /// Frozen: the cursor's time, s (none until Left/Right).
    pub cursor_s: Option<f64>,
    /// The second chart's channel.
    pub second: SecondTrace,
}

/// What a log entry is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogKind {
    /// Latched until the operator acknowledges it.
    Alarm,
    /// A control applied, a recording opened or closed, a refusal.
    Event,
}

/// One line of the alarm and event log.
#[derive(Debug, Clone, PartialEq)]
pub struct LogEntry {
    /// Sample time, s.
    pub t_s: f64,
    pub kind: LogKind,
    pub text: String,
    /// Alarms only: the operator has seen it (`x`).
    pub acknowledged: bool,
}

/// A marker dropped during this session.
#[derive(Debug, Clone, PartialEq)]
pub struct Marker {
    pub t_s: f64,
    pub note: String,
}

/// Something the event loop must do outside the state.
#[derive(Debug, Clone, PartialEq)]
pub enum Effect {
    Control(Control),
    /// Run the twin beside the source (true) or stop it.
    SetTwin(bool),
    Marker(String),
    StartRecording,
    StopRecording,
    Bell,
    /// Record a limit alarm (its onset) with its message.
    RecordAlarm(String),
    /// Start the identification procedure (the wizard screen is up).
    StartIdentification,
    /// Drop the identification procedure (the live screen is back).
    EndIdentification,
    /// An operator input to the identification procedure.
    Identify(Input),
    /// The operator's hand on the simulated wing: hold an axis at a target, or let go.
    Hand(Option<(Axis, f64)>),
    /// Start or stop the rehearsal's hand on the current step.
    Rehearse(bool),
    /// Write the identified profile to `profiles/`.
    WriteProfile,
    /// Start the sweep procedure (the sweep screen is up).
    StartSweep,
    /// Drop the sweep procedure (the live screen is back).
    EndSweep,
    /// An operator input to the sweep.
    Sweep(SweepInput),
    /// Export the sweep's diagram (SVG) and points (CSV).
    ExportSweep,
    /// Update the model from the sweep's points, in the background (the screen says it runs).
    UpdateModel,
    /// The prediction's band by Monte Carlo, in the background (the screen says it runs).
    MonteCarloBand,
    /// Start the gust response sweep of this plan (its screen is up).
    StartGust(crate::session::gust_sweep::GustPlan),
    /// Drop the gust response sweep, its gust stopped (the live screen is back).
    EndGust,
    /// The operator did what the gust sweep asked (Enter).
    GustConfirm,
    /// Export the gust sweep's frequency response (SVG) and points (CSV).
    ExportGust,
    /// Start the sniffer calibration (its screen is up).
    StartSniffer,
    /// Drop the sniffer calibration (the live screen is back).
    EndSniffer,
    /// The operator confirmed arming the controller (the flap check starts).
    Arm,
    /// Disarm the controller (the operator's `D`, from every screen).
    Disarm,
    /// An operator input to the sniffer calibration.
    Sniffer(crate::session::sniffer_cal::Input),
    /// Write the calibrated profile to `profiles/`.
    WriteSnifferProfile,
}

/// An operator action (from the keymap) or a console event.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    /// The model beside the source on or off.
    ToggleTwin,
    SpeedStep(f64),
    SpeedEntry,
    SpeedZero,
    Kick(Axis),
    KickEntry(Axis),
    ToggleLock(Axis),
    NextModel,
    ToggleFreeze,
    MarkerEntry,
    ToggleRecording,
    Quit,
    ForceQuit,
    ZoomIn,
    ZoomOut,
    ToggleAutoscale,
    TogglePhase,
    ToggleHelp,
    PlayPause,
    ReplayFaster,
    ReplaySlower,
    SeekBy(f64),
    SeekStart,
    /// Replay: to the end.
    SeekEnd,
    /// Replay: a page (the trace window's length) on (+1) or back (-1).
    SeekPage(i8),
    /// Replay: to the next (+1) or the previous (-1) event or marker.
    SeekMark(i8),
    /// Replay: type a time to go to.
    SeekEntry,
    /// Live: the gust prompt (the PPDS's harmonic gust, or off).
    GustEntry,
    /// Acknowledge the alarms on the alarm line.
    AcknowledgeAlarms,
    /// Open the alarm and event log.
    ShowLog,
    /// Open the identification wizard.
    OpenIdentify,
    /// Wizard: accept the result, fit now while collecting, or type the mass.
    IdentifyEnter,
    /// Wizard: redo the step.
    IdentifyRedo,
    /// Wizard: skip the step.
    IdentifySkip,
    /// Wizard: back to the live screen (asks if a step has data).
    IdentifyLeave,
    /// Wizard, simulator: the hand moves the step's axis one increment (+1 further in the
    /// positive direction, -1 the other way) and holds it there.
    HandStep(i8),
    /// Wizard, simulator: the hand lets go.
    HandRelease,
    /// Wizard, simulator: the rehearsal does the step's maneuvers (again: stops it).
    Rehearse,
    /// Wizard summary: write the identified profile.
    WriteProfile,
    /// Open the sweep screen.
    OpenSweep,
    /// Sweep: an input to the procedure (log now, stop, skip, redo).
    SweepInput(SweepInput),
    /// Sweep: pause, or resume when paused.
    SweepPause,
    /// Sweep: export the diagram and the points.
    SweepExport,
    /// Sweep: plunge or pitch diagram.
    SweepToggleAxis,
    /// Sweep: update the model from the points, once the sweep has ended.
    SweepUpdate,
    /// Sweep: the prediction's band by Monte Carlo over the profile's uncertainties.
    SweepMonteCarlo,
    /// Sweep: scroll the table of points by rows toward older points (negative: newer;
    /// `i32::MAX` the first point, `i32::MIN` back to the newest, following new points).
    SweepScroll(i32),
    /// Sweep: back to the live screen (asks if points are logged).
    SweepLeave,
    /// Live: the gust response sweep's plan prompt.
    OpenGust,
    /// Gust sweep: the operator's steps are done (guided, or the locks on the rig).
    GustConfirm,
    /// Gust sweep: export the chart and the points.
    GustExport,
    /// Gust sweep: plunge or pitch chart.
    GustToggleAxis,
    /// Gust sweep: scroll the table (as [`Action::SweepScroll`]).
    GustScroll(i32),
    /// Gust sweep: back to the live screen (asks while it runs).
    GustLeave,
    /// Open the sniffer calibration.
    OpenSniffer,
    /// Sniffer calibration: the speed or the probe is set as asked.
    SnifferEnter,
    /// Sniffer calibration on the rig: type the angle the probe's window shows.
    SnifferAngleEntry,
    /// Sniffer calibration: leave the current angle out.
    SnifferSkip,
    /// Sniffer calibration, simulator: the calibration turns the probe, or the keys do.
    SnifferAuto,
    /// Sniffer calibration, simulator: turn the probe one step (+1 up, -1 down).
    ProbeStep(i8),
    /// Sniffer calibration: write the calibrated profile.
    SnifferWrite,
    /// Sniffer calibration: back to the live screen.
    SnifferLeave,
    /// Open the control screen.
    OpenControl,
    /// Control screen: arm (asks for a confirmation showing the preconditions).
    ArmRequest,
    /// Disarm the controller: one key from every screen, above any modal step while the flap
    /// is driven.
    Disarm,
    /// Control screen: back to the live screen.
    ControlLeave,
    /// Frozen display: move the cursor by steps of a fortieth of the window (the view pans
    /// when it passes an edge).
    CursorStep(i32),
    /// Frozen display: pan the view by this many windows (negative: back in time).
    Pan(f64),
    /// The second chart's channel: the next one ([`SecondTrace`]).
    NextChannel,
    // Modal editing.
    Input(char),
    Backspace,
    Submit,
    Cancel,
    /// The terminal was resized.
    Resize(u16, u16),
}

/// What the second chart shows (`c` steps through them): pitch by default, or one of the
/// other recorded channels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SecondTrace {
    #[default]
    Pitch,
    BalanceFy,
    BalanceTz,
    AccelH,
    AccelA,
    Speed,
    Sniffer,
}

impl SecondTrace {
    pub const ALL: [SecondTrace; 7] = [
        SecondTrace::Pitch,
        SecondTrace::BalanceFy,
        SecondTrace::BalanceTz,
        SecondTrace::AccelH,
        SecondTrace::AccelA,
        SecondTrace::Speed,
        SecondTrace::Sniffer,
    ];

    pub fn next(self) -> SecondTrace {
        let i = Self::ALL.iter().position(|c| *c == self).unwrap_or(0);
        Self::ALL[(i + 1) % Self::ALL.len()]
    }

    /// Its name on the chart and in messages.
    pub fn name(self) -> &'static str {
        match self {
            SecondTrace::Pitch => "pitch alpha",
            SecondTrace::BalanceFy => "balance F_y",
            SecondTrace::BalanceTz => "balance T_z",
            SecondTrace::AccelH => "plunge accel",
            SecondTrace::AccelA => "pitch accel",
            SecondTrace::Speed => "tunnel speed (pitot)",
            SecondTrace::Sniffer => "gust angle (sniffer)",
        }
    }

    /// The unit it is drawn in.
    pub fn unit(self) -> &'static str {
        match self {
            SecondTrace::Pitch => "deg",
            SecondTrace::BalanceFy => "N",
            SecondTrace::BalanceTz => "N m",
            SecondTrace::AccelH => "m/s^2",
            SecondTrace::AccelA => "rad/s^2",
            SecondTrace::Speed => "m/s",
            SecondTrace::Sniffer => "deg",
        }
    }

    /// The point's value in that unit.
    pub fn value(self, p: &Point) -> f64 {
        match self {
            SecondTrace::Pitch => p.alpha_rad.to_degrees(),
            SecondTrace::BalanceFy => p.fy_n,
            SecondTrace::BalanceTz => p.tz_nm,
            SecondTrace::AccelH => p.accel_h,
            SecondTrace::AccelA => p.accel_a,
            SecondTrace::Speed => p.speed_m_s,
            SecondTrace::Sniffer => p.gust_rad.to_degrees(),
        }
    }
}

/// The twin as the screen shows it: the model's plunge and pitch (a trace like the measured
/// one) and its comparison.
#[derive(Debug, Clone)]
pub struct TwinView {
    pub trace: Trace,
    pub status: Option<TwinStatus>,
}

impl TwinView {
    /// An empty twin with room for as much history as `trace`.
    pub fn like(trace: &Trace) -> TwinView {
        TwinView {
            trace: Trace {
                points: VecDeque::with_capacity(trace.capacity),
                capacity: trace.capacity,
            },
            status: None,
        }
    }
}

/// A bounded ring buffer of the latest points (up to the longest window).
#[derive(Debug, Clone, Default)]
pub struct Trace {
    points: VecDeque<Point>,
    capacity: usize,
}

impl Trace {
    pub fn new(sample_rate_hz: f64) -> Trace {
        let capacity =
            (HISTORY_S.max(WINDOWS_S[WINDOWS_S.len() - 1]) * sample_rate_hz).ceil() as usize + 2;
        Trace {
            points: VecDeque::with_capacity(capacity),
            capacity,
        }
    }

    pub fn push(&mut self, p: Point) {
        if self.points.len() == self.capacity {
            self.points.pop_front();
        }
        self.points.push_back(p);
    }

    pub fn clear(&mut self) {
        self.points.clear();
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    pub fn last(&self) -> Option<&Point> {
        self.points.back()
    }

    /// The first and the last point's time, s (zeros when empty).
    pub fn span(&self) -> (f64, f64) {
        match (self.points.front(), self.points.back()) {
            (Some(a), Some(b)) => (a.t_s, b.t_s),
            _ => (0.0, 0.0),
        }
    }

    /// Points with `t0 <= t <= t1`, oldest first.
    pub fn between(&self, t0: f64, t1: f64) -> impl Iterator<Item = &Point> {
        let start = self.points.partition_point(|p| p.t_s < t0);
        let end = self.points.partition_point(|p| p.t_s <= t1);
        self.points.range(start..end.max(start))
    }

    /// The point nearest to `t`.
    pub fn nearest(&self, t: f64) -> Option<&Point> {
        let i = self.points.partition_point(|p| p.t_s < t);
        let after = self.points.get(i);
        let before = i.checked_sub(1).and_then(|j| self.points.get(j));
        match (before, after) {
            (Some(b), Some(a)) => Some(if t - b.t_s <= a.t_s - t { b } else { a }),
            (b, a) => b.or(a),
        }
    }

    /// Points with `t >= t0`, oldest first (binary search; the buffer is in time order).
    pub fn since(&self, t0: f64) -> impl Iterator<Item = &Point> {
        let start = self.points.partition_point(|p| p.t_s < t0);
        self.points.range(start..)
    }
}

/// Safety limits from the profile.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    pub plunge_m: f64,
    pub pitch_rad: f64,
    /// The tunnel's speed range, m/s.
    pub speed_m_s: (f64, f64),
}

/// Console state.
#[derive(Debug, Clone)]
pub struct State {
    pub config: Config,
    pub screen: Screen,
    /// Modal steps above the screen, the top one last; it gets the keys first.
    pub modals: Vec<Modal>,
    pub profile_name: String,
    /// The gust the generator was last told to make (shown in the header and recorded).
    pub gust: Option<crate::session::HarmonicGust>,
    /// The simulator's own gust last started (`1cos`, `step` at the gust prompt), its label.
    pub sim_gust: Option<String>,
    /// The sniffer's calibration: offset, V, and slope, V/rad (the profile's).
    pub sniffer_cal: (f64, f64),
    pub limits: Limits,
    pub source: SourceStatus,
    /// What the source carries out itself (on the rig: what the device's status says it
    /// takes; the kick keys are offered where it kicks).
    pub remote: Remote,
    pub display: Display,
    pub lco: Option<LcoReport>,
    /// The model beside the source (`w`, `console --twin`): its traces and comparison.
    pub twin: Option<TwinView>,
    /// Alarms (latched until acknowledged) and events, oldest first.
    pub log: VecDeque<LogEntry>,
    /// A limit alarm is in progress until this sample time (a new one is not raised before).
    limit_alarm_until_s: f64,
    /// Age of the newest sample of a live source when it is late (the numbers on screen are
    /// stale), s; `None` while the data is current.
    pub stale_s: Option<f64>,
    pub rec: RecStatus,
    /// Markers dropped during this session.
    pub markers: Vec<Marker>,
    /// This live session's controls, alarms and markers as marks on the time axis, oldest
    /// first (at most [`MARKS_KEPT`]; a replay's are its screen's).
    pub marks: VecDeque<Mark>,
    /// One-line status message (last control applied, or an error).
    pub message: Option<String>,
    pub width: u16,
    pub height: u16,
    /// Latest sample time, s.
    pub t_s: f64,
    /// Latest tunnel speed measured by the pitot, m/s.
    pub pitot_speed_m_s: f64,
    pub quit: bool,
    /// Something changed since the last frame.
    pub dirty: bool,
    pub outbox: Vec<Effect>,
    /// The loaded controller and its armed loop, as the acquisition last said.
    pub control: Option<super::control::ControlView>,
}

impl State {
    pub fn new(
        config: Config,
        profile: &crate::model::Profile,
        source: SourceStatus,
        sample_rate_hz: f64,
    ) -> State {
        let screen = match source.kind {
            SourceKind::Replay => Screen::Replay(ReplayScreen::default()),
            SourceKind::Sim | SourceKind::Rig => Screen::Live(LiveScreen {
                kick_plunge_m: config.kick_plunge_m,
                kick_pitch_rad: config.kick_pitch_rad,
            }),
        };
        State {
            config,
            screen,
            modals: Vec::new(),
            profile_name: profile.name.clone(),
            gust: None,
            sim_gust: None,
            sniffer_cal: (
                profile.sensors.sniffer_offset_v,
                if profile.sensors.sniffer_v_per_rad != 0.0 {
                    profile.sensors.sniffer_v_per_rad
                } else {
                    1.0
                },
            ),
            limits: Limits {
                plunge_m: profile.limits.plunge_alarm_m,
                pitch_rad: profile.limits.pitch_alarm_rad,
                speed_m_s: (
                    profile.limits.tunnel_speed_min_m_s,
                    profile.limits.tunnel_speed_max_m_s,
                ),
            },
            remote: match source.kind {
                SourceKind::Sim => Remote::ALL,
                SourceKind::Rig | SourceKind::Replay => Remote::NONE,
            },
            source,
            display: Display {
                trace: Trace::new(sample_rate_hz),
                frozen: None,
                window_s: DEFAULT_WINDOW_S,
                autoscale: true,
                view: View::Traces,
                pan_s: 0.0,
                cursor_s: None,
                second: SecondTrace::Pitch,
            },
            lco: None,
            twin: None,
            log: VecDeque::new(),
            limit_alarm_until_s: f64::NEG_INFINITY,
            stale_s: None,
            rec: RecStatus::Off {
                reason: "not started".into(),
            },
            markers: Vec::new(),
            marks: VecDeque::new(),
            message: None,
            width: 80,
            height: 24,
            t_s: 0.0,
            pitot_speed_m_s: 0.0,
            quit: false,
            dirty: true,
            outbox: Vec::new(),
            control: None,
        }
    }

    /// The newest alarm not yet acknowledged, and how many others are waiting.
    pub fn alarm(&self) -> Option<(&LogEntry, usize)> {
        let mut open = self
            .log
            .iter()
            .rev()
            .filter(|e| e.kind == LogKind::Alarm && !e.acknowledged);
        let newest = open.next()?;
        Some((newest, open.count()))
    }

    fn push_log(&mut self, kind: LogKind, text: String, t_s: f64) {
        if self.log.len() == LOG_ENTRIES {
            self.log.pop_front();
        }
        self.log.push_back(LogEntry {
            t_s,
            kind,
            text,
            acknowledged: false,
        });
        self.dirty = true;
    }

    /// A status message for the operator: on the alarm line while no alarm waits, and in the
    /// log.
    pub fn say(&mut self, text: String) {
        let t = self.t_s;
        self.push_log(LogKind::Event, text.clone(), t);
        self.message = Some(text);
        self.dirty = true;
    }

    /// A status message that replaces the log's last entry when that one starts with
    /// `prefix` too (one entry for a run of hand steps, not one a key).
    pub fn say_coalesced(&mut self, prefix: &str, text: String) {
        match self.log.back_mut() {
            Some(e) if e.kind == LogKind::Event && e.text.starts_with(prefix) => {
                e.text = text.clone();
                e.t_s = self.t_s;
                self.message = Some(text);
                self.dirty = true;
            }
            _ => self.say(text),
        }
    }

    /// An event for the log only (the alarm line keeps its message).
    pub fn note(&mut self, text: String) {
        let t = self.t_s;
        self.push_log(LogKind::Event, text, t);
    }

    /// Marks the data late (`Some(age)`) or current (`None`).
    pub fn set_stale(&mut self, age_s: Option<f64>) {
        // Redraw when it changes state, and as the age grows by a tenth of a second.
        let tenth = |a: Option<f64>| a.map(|a| (a * 10.0) as u64);
        if tenth(age_s) != tenth(self.stale_s) {
            self.dirty = true;
        }
        self.stale_s = age_s;
    }

    /// The modal step on top, which gets the keys first.
    pub fn modal(&self) -> Option<&Modal> {
        self.modals.last()
    }

    /// The markers of a replayed recording (none on a live screen).
    pub fn replay_markers(&self) -> &[SourceMarker] {
        match &self.screen {
            Screen::Replay(r) => &r.markers,
            Screen::Live(_)
            | Screen::Identify(_)
            | Screen::Sweep(_)
            | Screen::Gust(_)
            | Screen::Sniffer(_)
            | Screen::Control(_) => &[],
        }
    }

    /// The identification wizard on screen, if it is.
    pub fn wizard(&self) -> Option<&IdentifyScreen> {
        match &self.screen {
            Screen::Identify(w) => Some(w),
            _ => None,
        }
    }

    /// The sweep screen, if it is on.
    pub fn sweep(&self) -> Option<&SweepScreen> {
        match &self.screen {
            Screen::Sweep(w) => Some(w),
            _ => None,
        }
    }

    pub fn sweep_mut(&mut self) -> Option<&mut SweepScreen> {
        match &mut self.screen {
            Screen::Sweep(w) => Some(w),
            _ => None,
        }
    }

    /// The gust response screen, if it is on.
    pub fn gust_screen(&self) -> Option<&GustScreen> {
        match &self.screen {
            Screen::Gust(w) => Some(w),
            _ => None,
        }
    }

    pub fn gust_mut(&mut self) -> Option<&mut GustScreen> {
        match &mut self.screen {
            Screen::Gust(w) => Some(w),
            _ => None,
        }
    }

    pub fn wizard_mut(&mut self) -> Option<&mut IdentifyScreen> {
        match &mut self.screen {
            Screen::Identify(w) => Some(w),
            _ => None,
        }
    }

    /// The trace on screen (the frozen copy while frozen).
    /// The twin's pairs and comparison since the last frame (nothing while the twin is off).
    pub fn push_twin(&mut self, pairs: &[crate::session::twin::Pair], status: Option<TwinStatus>) {
        if let Some(tw) = self.twin.as_mut() {
            for p in pairs {
                tw.trace.push(Point {
                    t_s: p.t_s,
                    h_m: p.twin_h_m,
                    alpha_rad: p.twin_alpha_rad,
                    ..Point::default()
                });
            }
            tw.status = status;
        }
    }

    pub fn shown_trace(&self) -> &Trace {
        self.display.frozen.as_ref().unwrap_or(&self.display.trace)
    }

    pub fn recording(&self) -> bool {
        matches!(self.rec, RecStatus::On { .. })
    }

    /// Adds a sample; checks the safety limits (alarm onset rings the bell once).
    pub fn push_sample(&mut self, s: &Sample, rho: f64) {
        let speed_m_s = crate::sim::channels::speed_from_pitot(s.get(Channel::Pitot), rho);
        let p = Point {
            t_s: s.t_s,
            h_m: s.get(Channel::Plunge),
            alpha_rad: s.get(Channel::Pitch),
            fy_n: s.get(Channel::BalanceFy),
            tz_nm: s.get(Channel::BalanceTz),
            accel_h: s.get(Channel::AccelH),
            accel_a: s.get(Channel::AccelA),
            speed_m_s,
            sniffer_v: s.get(Channel::Sniffer),
            gust_rad: (s.get(Channel::Sniffer) - self.sniffer_cal.0) / self.sniffer_cal.1,
        };
        self.display.trace.push(p);
        self.t_s = s.t_s;
        self.pitot_speed_m_s = speed_m_s;
        let over_h = p.h_m.abs() > self.limits.plunge_m;
        let over_a = p.alpha_rad.abs() > self.limits.pitch_rad;
        if over_h || over_a {
            let onset = s.t_s > self.limit_alarm_until_s;
            self.limit_alarm_until_s = s.t_s + ALARM_HOLD_S;
            if onset {
                let msg = if over_h {
                    format!(
                        "plunge {:.1} mm beyond the {:.1} mm limit",
                        p.h_m * 1e3,
                        self.limits.plunge_m * 1e3
                    )
                } else {
                    format!(
                        "pitch {:.1} deg beyond the {:.1} deg limit",
                        p.alpha_rad.to_degrees(),
                        self.limits.pitch_rad.to_degrees()
                    )
                };
                self.outbox.push(Effect::Bell);
                self.outbox.push(Effect::RecordAlarm(msg.clone()));
                self.push_log(LogKind::Alarm, msg, s.t_s);
            }
        }
        self.dirty = true;
    }

    /// Shows an alarm that does not come from a limit (a trip, a lost link, a failed write;
    /// the pipeline has recorded it); bell once.
    pub fn raise_alarm(&mut self, message: String, t_s: f64) {
        self.outbox.push(Effect::Bell);
        self.push_log(LogKind::Alarm, message, t_s);
    }

    pub fn set_source_status(&mut self, status: SourceStatus) {
        if status != self.source {
            self.source = status;
            self.dirty = true;
        }
    }

    pub fn set_remote(&mut self, remote: Remote) {
        if remote != self.remote {
            self.remote = remote;
            self.dirty = true;
        }
    }

    pub fn set_lco(&mut self, view: LcoReport) {
        if self.lco != Some(view) {
            self.lco = Some(view);
            self.dirty = true;
        }
    }

    pub fn set_rec(&mut self, rec: RecStatus) {
        if rec != self.rec {
            self.rec = rec;
            self.dirty = true;
        }
    }

    fn control(&mut self, c: Control) {
        self.outbox.push(Effect::Control(c));
    }

    fn live(&self) -> bool {
        self.source.kind != SourceKind::Replay
    }

    fn replay_health(&self) -> Option<(f64, f64, f64, bool)> {
        match self.source.health {
            Health::Replay {
                position_s,
                duration_s,
                rate,
                playing,
            } => Some((position_s, duration_s, rate, playing)),
            _ => None,
        }
    }

    fn live_screen(&mut self) -> Option<&mut LiveScreen> {
        match &mut self.screen {
            Screen::Live(l) => Some(l),
            Screen::Replay(_)
            | Screen::Identify(_)
            | Screen::Sweep(_)
            | Screen::Gust(_)
            | Screen::Sniffer(_)
            | Screen::Control(_) => None,
        }
    }

    fn set_speed(&mut self, u: f64) {
        let (lo, hi) = self.limits.speed_m_s;
        let u = (u.clamp(lo, hi) * 10.0).round() / 10.0;
        let u = if u < lo { 0.0 } else { u };
        self.control(Control::SetSpeed(u));
        self.say(format!("tunnel speed set to {u:.1} m/s"));
    }

    fn kick(&mut self, axis: Axis, size: f64) {
        self.control(Control::Kick { axis, size });
        self.say(match axis {
            Axis::Plunge => format!("plunge kick {:.1} mm", size * 1e3),
            Axis::Pitch => format!("pitch kick {:.2} deg", size.to_degrees()),
        });
    }

    /// Opens the identification wizard from the live screen.
    fn open_identify(&mut self) {
        match &self.screen {
            _ if self.source.kind == SourceKind::Replay => self.say(
                "the identification needs a live source: it asks for each maneuver and checks \
                 it as it is done; refit a recorded session with `flutterlab identify --from \
                 FILE`"
                    .into(),
            ),
            Screen::Live(l) => {
                self.screen = Screen::Identify(Box::new(IdentifyScreen::new(l.clone())));
                self.outbox.push(Effect::StartIdentification);
                self.say(
                    "identification: step 1 of 7; the checks on the left say what is missing"
                        .into(),
                );
            }
            Screen::Identify(_)
            | Screen::Replay(_)
            | Screen::Sweep(_)
            | Screen::Gust(_)
            | Screen::Sniffer(_)
            | Screen::Control(_) => {}
        }
    }

    /// Opens the sweep screen from the live screen.
    fn open_sweep(&mut self) {
        match &self.screen {
            _ if self.source.kind == SourceKind::Replay => self.say(
                "the sweep needs a live source: it sets the speed and kicks (or asks for them) and \
                 decides each point as it happens; rebuild a recorded sweep with `flutterlab \
                 sweep --from FILE`"
                    .into(),
            ),
            Screen::Live(l) => {
                self.screen = Screen::Sweep(Box::new(SweepScreen::new(l.clone())));
                self.outbox.push(Effect::StartSweep);
                self.say("sweep: the first point waits for steady flow".into());
            }
            Screen::Identify(_)
            | Screen::Replay(_)
            | Screen::Sweep(_)
            | Screen::Gust(_)
            | Screen::Sniffer(_)
            | Screen::Control(_) => {}
        }
    }

    /// Back to the live screen; the procedure is dropped (what it recorded stays).
    fn leave_sweep(&mut self) {
        if let Screen::Sweep(w) = &self.screen {
            self.screen = Screen::Live(w.back.clone());
            self.outbox.push(Effect::EndSweep);
            self.say("sweep left".into());
        }
    }

    /// A sweep key.
    fn sweep_action(&mut self, action: Action) {
        let Some(w) = self.sweep() else {
            self.say("that key works on the sweep screen (b opens it)".into());
            return;
        };
        let paused = w.view.phase == crate::session::sweep::Phase::Paused;
        let logged = !w.view.points.is_empty();
        match action {
            Action::SweepInput(i) => self.outbox.push(Effect::Sweep(i)),
            Action::SweepPause => self.outbox.push(Effect::Sweep(if paused {
                SweepInput::Resume
            } else {
                SweepInput::Pause
            })),
            Action::SweepExport => self.outbox.push(Effect::ExportSweep),
            Action::SweepUpdate => {
                let points = w.view.points.len();
                let running = matches!(w.update, Some(super::sweep::UpdateView::Running { .. }));
                if !super::sweep::ended(&w.view) {
                    self.say("u: the model is updated when the sweep has ended".into());
                } else if running {
                    self.say("the model update is running: its result comes on this screen".into());
                } else {
                    if let Some(w) = self.sweep_mut() {
                        w.update = Some(super::sweep::UpdateView::Running { points });
                    }
                    self.outbox.push(Effect::UpdateModel);
                    self.say(format!("updating the model from {points} points..."));
                }
            }
            Action::SweepMonteCarlo => {
                if !w.view.has_prediction {
                    self.say(
                        "M: the sweep has no model prediction to band (a sweep started with a \
                         model has one)"
                            .into(),
                    );
                } else if matches!(w.band, super::sweep::BandView::Running { .. }) {
                    self.say("the Monte Carlo band is running: it comes on this screen".into());
                } else {
                    let samples = super::sweep::MC_BAND_SAMPLES;
                    if let Some(w) = self.sweep_mut() {
                        w.band = super::sweep::BandView::Running { samples };
                    }
                    self.outbox.push(Effect::MonteCarloBand);
                    self.say(format!(
                        "Monte Carlo band: {samples} samples of the profile's uncertainties..."
                    ));
                }
            }
            Action::SweepToggleAxis => {
                if let Some(w) = self.sweep_mut() {
                    w.pitch = !w.pitch;
                    let which = if w.pitch { "pitch" } else { "plunge" };
                    self.say(format!("{which} diagram"));
                }
            }
            Action::SweepScroll(rows) => {
                let (width, height) = (self.width, self.height);
                if let Some(w) = self.sweep_mut() {
                    let room = super::ui::sweep::table_room(width, height, w);
                    w.scroll = super::shared::scrolled(w.scroll, rows, w.view.points.len(), room);
                }
            }
            Action::SweepLeave => {
                if logged {
                    self.modals.push(Modal::ConfirmLeaveSweep);
                } else {
                    self.leave_sweep();
                }
            }
            _ => {}
        }
    }

    /// The gust response sweep's plan prompt, from the live screen.
    fn open_gust(&mut self) {
        match &self.screen {
            _ if self.source.kind == SourceKind::Replay => self.say(
                "the gust response sweep needs a live source: it sets the gust (or asks for it) \
                 and waits for each steady response"
                    .into(),
            ),
            Screen::Live(_) => {
                let text = super::gust::default_plan_text(self.source.speed_m_s);
                self.modals.push(Modal::GustPlan { text, error: None });
            }
            _ => {}
        }
    }

    /// Back to the live screen; the procedure is dropped, its gust stopped (what it recorded
    /// stays).
    fn leave_gust(&mut self) {
        if let Screen::Gust(w) = &self.screen {
            self.screen = Screen::Live(w.back.clone());
            self.outbox.push(Effect::EndGust);
            self.say("gust sweep left".into());
        }
    }

    /// A gust sweep key.
    fn gust_action(&mut self, action: Action) {
        let Some(w) = self.gust_screen() else {
            self.say("that key works on the gust response screen (G opens it)".into());
            return;
        };
        let running = w.running();
        match action {
            Action::GustConfirm => self.outbox.push(Effect::GustConfirm),
            Action::GustExport => self.outbox.push(Effect::ExportGust),
            Action::GustToggleAxis => {
                if let Some(w) = self.gust_mut() {
                    w.pitch = !w.pitch;
                    let which = if w.pitch { "pitch" } else { "plunge" };
                    self.say(format!("{which} frequency response"));
                }
            }
            Action::GustScroll(rows) => {
                let (width, height) = (self.width, self.height);
                if let Some(w) = self.gust_mut() {
                    let room = super::ui::gust::table_room(width, height, w);
                    w.scroll = super::shared::scrolled(w.scroll, rows, w.view.points.len(), room);
                }
            }
            Action::GustLeave => {
                if running {
                    self.modals.push(Modal::ConfirmLeaveGust);
                } else {
                    self.leave_gust();
                }
            }
            _ => {}
        }
    }

    /// Back to the live screen; the procedure is dropped (what it recorded stays).
    fn leave_identify(&mut self) {
        if let Screen::Identify(w) = &self.screen {
            let held = w.hand.is_some();
            self.screen = Screen::Live(w.back.clone());
            // The operator's hand lets go with the wizard.
            if held {
                self.outbox.push(Effect::Hand(None));
            }
            self.outbox.push(Effect::EndIdentification);
            self.say("identification left".into());
        }
    }

    /// A wizard key: its effect on the procedure for the phase on screen.
    fn wizard_action(&mut self, action: Action) {
        let Some(w) = self.wizard() else {
            self.say("that key works in the identification wizard (i opens it)".into());
            return;
        };
        let phase = w.view.phase.clone();
        let step = w.view.step;
        let summary = phase == Phase::Summary;
        let sim = self.source.kind == SourceKind::Sim;
        match action {
            Action::IdentifyEnter => match phase {
                Phase::Collecting => self.outbox.push(Effect::Identify(Input::FitNow)),
                Phase::Result => self.outbox.push(Effect::Identify(Input::Accept)),
                Phase::Typing => self.modals.push(Modal::Mass {
                    text: String::new(),
                    error: None,
                }),
                Phase::Checking | Phase::Taring { .. } => {
                    let missing = w.view.checks.iter().find(|c| !c.ok).map(|c| c.what.clone());
                    self.say(match missing {
                        Some(m) => format!("waiting for the preconditions: {m}"),
                        None if matches!(phase, Phase::Taring { .. }) => {
                            "taring the balance: keep the wing still".into()
                        }
                        None => "checking the preconditions".into(),
                    })
                }
                Phase::Refused { .. } => self.say("refused: r redoes the step, s skips it".into()),
                Phase::Summary => self.say("w writes the profile, Esc leaves".into()),
            },
            Action::IdentifyRedo | Action::IdentifySkip if summary => {
                self.say("the session is finished: w writes the profile, Esc leaves".into())
            }
            Action::IdentifyRedo => self.outbox.push(Effect::Identify(Input::Redo)),
            Action::IdentifySkip => self.outbox.push(Effect::Identify(Input::Skip)),
            Action::IdentifyLeave => {
                let written = matches!(w.written, Some(Ok(_)));
                if w.view.has_data && !written {
                    self.modals.push(Modal::ConfirmLeave);
                } else {
                    self.leave_identify();
                }
            }
            Action::HandStep(_) | Action::HandRelease | Action::Rehearse if !sim => self
                .say("on the rig the operator moves the wing by hand; the screen checks it".into()),
            Action::HandStep(dir) => match step.moving() {
                None => self.say("no maneuver in this step: type the mass".into()),
                Some(_) if summary => self.say("the session is finished".into()),
                // The step records nothing yet: a maneuver now would be lost.
                Some(_) if matches!(phase, Phase::Checking | Phase::Taring { .. }) => {
                    let missing = w.view.checks.iter().find(|c| !c.ok).map(|c| c.what.clone());
                    self.say(format!(
                        "hand not moved: the step is not recording yet ({}); move the wing \
                         once it records",
                        match missing {
                            Some(m) => format!("waiting for: {m}"),
                            None if matches!(phase, Phase::Taring { .. }) => {
                                "taring the balance: keep the wing still".into()
                            }
                            None => "checking the preconditions".into(),
                        }
                    ))
                }
                Some(axis) => {
                    let target = w.next_hand_target(axis, dir, self.display.trace.last());
                    let rehearsing = w.rehearsing;
                    if rehearsing {
                        self.outbox.push(Effect::Rehearse(false));
                    }
                    self.outbox.push(Effect::Hand(Some((axis, target))));
                }
            },
            Action::HandRelease => {
                if w.rehearsing {
                    self.outbox.push(Effect::Rehearse(false));
                }
                self.outbox.push(Effect::Hand(None));
            }
            Action::Rehearse => {
                let on = !w.rehearsing;
                self.outbox.push(Effect::Rehearse(on));
            }
            Action::WriteProfile if summary => self.outbox.push(Effect::WriteProfile),
            Action::WriteProfile => self.say(format!(
                "the profile is written at the summary, after step 7 (now step {})",
                step.number()
            )),
            _ => {}
        }
    }

    fn submit_modal(&mut self, modal: Modal) {
        match modal {
            Modal::Speed(text) => match parse_number(&text) {
                Ok(u)
                    if u == 0.0
                        || (self.limits.speed_m_s.0..=self.limits.speed_m_s.1).contains(&u) =>
                {
                    self.set_speed(u)
                }
                Ok(u) => self.say(format!(
                    "speed {u} m/s refused: the tunnel runs {} to {} m/s (the profile's limits)",
                    self.limits.speed_m_s.0, self.limits.speed_m_s.1
                )),
                Err(e) => self.say(format!("speed not set: {e}")),
            },
            Modal::Kick { axis, text } => match parse_number(&text) {
                Ok(v) if v != 0.0 => match axis {
                    Axis::Plunge if v.abs() <= self.limits.plunge_m * 1e3 => {
                        if let Some(l) = self.live_screen() {
                            l.kick_plunge_m = v * 1e-3;
                        }
                        self.kick(axis, v * 1e-3);
                    }
                    Axis::Pitch if v.abs() <= self.limits.pitch_rad.to_degrees() => {
                        let rad = v.to_radians();
                        if let Some(l) = self.live_screen() {
                            l.kick_pitch_rad = rad;
                        }
                        self.kick(axis, rad);
                    }
                    _ => self.say(format!(
                        "kick {v} refused: larger than the {} limit",
                        axis.name()
                    )),
                },
                Ok(_) => self.say("kick of zero ignored".into()),
                Err(e) => self.say(format!("no kick: {e}")),
            },
            Modal::Marker(note) => {
                let note = note.trim().to_string();
                self.markers.push(Marker {
                    t_s: self.t_s,
                    note: note.clone(),
                });
                self.say(format!("marker at {:.3} s: {note}", self.t_s));
                self.outbox.push(Effect::Marker(note));
            }
            Modal::Mass { text, .. } => match super::wizard::parse_mass(&text) {
                Ok(kg) => self.outbox.push(Effect::Identify(Input::Mass {
                    kg,
                    uncertainty_kg: super::wizard::MASS_UNCERTAINTY_KG,
                })),
                // Stays open: the step cannot go on without it.
                Err(e) => {
                    self.modals.push(Modal::Mass {
                        text,
                        error: Some(format!("mass not taken: {e}")),
                    });
                }
            },
            Modal::SeekTime(text) => self.seek_typed(&text),
            Modal::Gust(text) => match parse_gust_entry(&text) {
                Ok(GustEntry::Simulated(g)) => {
                    self.say(format!("gust: {} (simulated)", g.label()));
                    self.control(crate::session::Control::GustInput(g));
                }
                Ok(GustEntry::Ppds(g)) => {
                    let said = match g {
                        Some(g) => format!(
                            "gust: {:.2} Hz, {:.2} deg",
                            g.freq_hz,
                            g.amp_rad.to_degrees()
                        ),
                        None => "gust off".to_string(),
                    };
                    self.say(said);
                    self.control(crate::session::Control::Gust(g));
                }
                Err(e) => self.say(format!("gust not set: {e}")),
            },
            Modal::ConfirmQuit => self.quit = true,
            Modal::ConfirmLeave => self.leave_identify(),
            Modal::ConfirmLeaveSweep => self.leave_sweep(),
            Modal::GustPlan { text, .. } => {
                match super::gust::parse_plan(&text, self.limits.speed_m_s) {
                    Ok(plan) => {
                        if let Screen::Live(l) = &self.screen {
                            let back = l.clone();
                            self.say(format!("gust sweep: {}", super::gust::plan_label(&plan)));
                            self.screen =
                                Screen::Gust(Box::new(GustScreen::new(back, plan.clone())));
                            self.outbox.push(Effect::StartGust(plan));
                        }
                    }
                    // Stays open with the reason: the operator corrects the field.
                    Err(e) => self.modals.push(Modal::GustPlan {
                        text,
                        error: Some(e),
                    }),
                }
            }
            Modal::ConfirmLeaveGust => self.leave_gust(),
            Modal::ConfirmArm => self.outbox.push(Effect::Arm),
            Modal::ProbeAngle(text) => self.submit_probe_angle(&text),
            Modal::Help | Modal::Log => {}
        }
    }
}

/// Replay: playback, seeks and jumps; the marks on the traces.
impl State {
    /// Takes a live session's new marks (a replay shows its recording's instead).
    pub fn add_marks(&mut self, marks: Vec<Mark>) {
        if !self.live() || marks.is_empty() {
            return;
        }
        for m in marks {
            if self.marks.len() == MARKS_KEPT {
                self.marks.pop_front();
            }
            self.marks.push_back(m);
        }
        self.dirty = true;
    }

    /// The marks the traces show: the recording's on a replay, this session's live.
    pub fn chart_marks(&self) -> Vec<&Mark> {
        match &self.screen {
            Screen::Replay(r) => r.marks.iter().collect(),
            _ => self.marks.iter().collect(),
        }
    }

    /// A playback key.
    fn replay_action(&mut self, action: Action) {
        let Some((pos, dur, rate, playing)) = self.replay_health() else {
            self.say("playback keys work on a replay only".into());
            return;
        };
        let i = REPLAY_RATES
            .iter()
            .position(|r| (*r - rate).abs() < 1e-9)
            .unwrap_or(2);
        match action {
            Action::PlayPause => self.control(Control::SetPlaying(!playing)),
            Action::ReplayFaster => self.control(Control::SetRate(
                REPLAY_RATES[(i + 1).min(REPLAY_RATES.len() - 1)],
            )),
            Action::ReplaySlower => {
                self.control(Control::SetRate(REPLAY_RATES[i.saturating_sub(1)]))
            }
            Action::SeekBy(d) => self.seek(pos + d),
            Action::SeekStart => self.seek(0.0),
            Action::SeekEnd => self.seek(dur),
            Action::SeekPage(dir) => self.seek(pos + f64::from(dir) * self.display.window_s),
            Action::SeekMark(dir) => self.jump(dir, pos, dur, playing),
            Action::SeekEntry => self.modals.push(Modal::SeekTime(String::new())),
            _ => {}
        }
    }

    /// Seeks the replay to `position_s` (clamped to the recording): the traces start again
    /// there, and the header shows the new position at once.
    fn seek(&mut self, position_s: f64) {
        let Some((_, dur, ..)) = self.replay_health() else {
            return;
        };
        let p = position_s.clamp(0.0, dur);
        self.display.trace.clear();
        self.display.frozen = None;
        if let Health::Replay { position_s, .. } = &mut self.source.health {
            *position_s = p;
        }
        self.control(Control::Seek(p));
    }

    /// Jumps to the next (`dir` > 0) or previous event or marker; the message says what and
    /// when (playback position).
    fn jump(&mut self, dir: i8, pos: f64, dur: f64, playing: bool) {
        let Screen::Replay(r) = &self.screen else {
            return;
        };
        if r.marks.is_empty() {
            self.say("the recording has no events or markers to jump to".into());
            return;
        }
        let start = r.start_s;
        let at = |m: &Mark| (m.t_s - start).clamp(0.0, dur);
        let back_from = pos - if playing { JUMP_BACK_GRACE_S } else { 1e-6 };
        let target = if dir > 0 {
            r.marks.iter().map(at).find(|p| *p > pos + 1e-6)
        } else {
            r.marks.iter().map(at).rev().find(|p| *p < back_from)
        };
        let Some(target) = target else {
            self.say(if dir > 0 {
                format!("no event or marker after {pos:.1} s (the recording ends at {dur:.1} s)")
            } else {
                format!("no event or marker before {pos:.1} s")
            });
            return;
        };
        let what: Vec<&str> = r
            .marks
            .iter()
            .filter(|m| (at(m) - target).abs() < 1e-6)
            .map(|m| m.label.as_str())
            .collect();
        let text = format!(
            "{}: {} at {target:.3} s",
            if dir > 0 { "next" } else { "previous" },
            what.join("; ")
        );
        self.seek(target);
        self.say(text);
    }

    /// The typed time of the go-to prompt.
    fn seek_typed(&mut self, text: &str) {
        let Some((_, dur, ..)) = self.replay_health() else {
            return;
        };
        let typed = text.trim();
        match parse_time(typed) {
            Ok(t) if t <= dur + 1e-9 => {
                self.seek(t);
                self.say(format!("to {t:.1} s of {dur:.1} s"));
            }
            Ok(_) => self.say(format!("time {typed}: the recording ends at {dur:.1} s")),
            Err(e) if typed.is_empty() => self.say(format!("no seek: {e}")),
            Err(e) => self.say(format!("time {typed}: {e}")),
        }
    }
}

/// The sniffer calibration's keys.
impl State {
    pub fn sniffer(&self) -> Option<&SnifferScreen> {
        match &self.screen {
            Screen::Sniffer(w) => Some(w),
            _ => None,
        }
    }

    pub fn sniffer_mut(&mut self) -> Option<&mut SnifferScreen> {
        match &mut self.screen {
            Screen::Sniffer(w) => Some(w),
            _ => None,
        }
    }

    /// Opens the calibration from the live screen.
    fn open_sniffer(&mut self) {
        match &self.screen {
            _ if self.source.kind == SourceKind::Replay => self.say(
                "the sniffer calibration needs a live source: it sets (or asks for) the speed \
                 and the probe's angle and averages the sensor as it goes"
                    .into(),
            ),
            Screen::Live(l) => {
                self.screen = Screen::Sniffer(Box::new(SnifferScreen::new(l.clone())));
                self.outbox.push(Effect::StartSniffer);
                self.say("sniffer calibration: the first speed waits for the flow".into());
            }
            _ => {}
        }
    }

    /// The control screen, from the live screen.
    fn open_control(&mut self) {
        match &self.screen {
            _ if self.source.kind == SourceKind::Replay => {
                self.say("the control screen needs a live source: a replay has no flap".into())
            }
            Screen::Live(l) => {
                self.screen =
                    Screen::Control(Box::new(super::control::ControlScreen { back: l.clone() }));
                self.say(match &self.control {
                    Some(c) => format!("control: {} loaded; A arms", c.file),
                    None => "control: no controller loaded (console --controller C.toml)".into(),
                });
            }
            _ => {}
        }
    }

    fn leave_control(&mut self) {
        if let Screen::Control(w) = &self.screen {
            self.screen = Screen::Live(w.back.clone());
        }
    }

    /// `A` on the control screen: the confirmation with the preconditions.
    fn arm_request(&mut self) {
        match &self.control {
            None => self.say("no controller loaded: console --controller C.toml".into()),
            Some(c) if c.status.phase.active() => self.say(format!(
                "the controller is {}: D disarms",
                c.status.phase.label()
            )),
            Some(_) => self.modals.push(Modal::ConfirmArm),
        }
    }

    fn leave_sniffer(&mut self) {
        if let Screen::Sniffer(w) = &self.screen {
            self.screen = Screen::Live(w.back.clone());
            self.outbox.push(Effect::EndSniffer);
            self.say("sniffer calibration left".into());
        }
    }

    /// A key of the calibration's screen.
    fn sniffer_action(&mut self, action: Action) {
        let sim = self.source.kind == SourceKind::Sim;
        let Some(w) = self.sniffer() else {
            self.say("that key works on the sniffer calibration (S opens it)".into());
            return;
        };
        let v = &w.view;
        let finished = v.phase == SnifferPhase::Finished;
        let probe_asked = v.asks && v.phase == SnifferPhase::Probe;
        let probe_deg = w.probe_deg;
        match action {
            Action::SnifferEnter if finished => match &v.result {
                Some(r) if r.problem().is_none() => {
                    self.say("w writes the calibrated profile, Esc leaves".into())
                }
                _ => self.say("nothing to write: Esc leaves".into()),
            },
            // On the simulator by hand: the probe is where the keys turned it.
            Action::SnifferEnter if probe_asked && sim => self
                .outbox
                .push(Effect::Sniffer(SnifferInput::Angle(probe_deg))),
            Action::SnifferEnter if v.asks => {
                self.outbox.push(Effect::Sniffer(SnifferInput::Confirm))
            }
            Action::SnifferEnter => self.say(format!("nothing to confirm: {}", v.waiting_for)),
            Action::SnifferAngleEntry if probe_asked => {
                self.modals.push(Modal::ProbeAngle(String::new()))
            }
            Action::SnifferAngleEntry => self.say("the probe's angle is not asked now".into()),
            Action::SnifferSkip => self.outbox.push(Effect::Sniffer(SnifferInput::Skip)),
            Action::SnifferAuto if finished => self.say("the calibration is finished".into()),
            Action::SnifferAuto => {
                let on = !v.drive.probe;
                self.outbox
                    .push(Effect::Sniffer(SnifferInput::ProbeByProcedure(on)));
                self.say(if on {
                    "the calibration turns the probe".into()
                } else {
                    "the probe by hand: ]/[ turn it, Enter takes the angle".into()
                });
            }
            Action::ProbeStep(_) if v.drive.probe && !finished => {
                self.say("the calibration turns the probe: a turns it by hand".into())
            }
            Action::ProbeStep(dir) => {
                let max = crate::sim::sensors::MAX_PROBE_RAD.to_degrees();
                let deg =
                    (probe_deg + f64::from(dir) * super::sniffer::PROBE_STEP_DEG).clamp(-max, max);
                if let Some(w) = self.sniffer_mut() {
                    w.probe_deg = deg;
                }
                self.outbox
                    .push(Effect::Control(crate::session::Control::ProbeAngle(
                        deg.to_radians(),
                    )));
                self.say(format!("probe turned to {deg:+.1} deg"));
            }
            Action::SnifferWrite if finished => self.outbox.push(Effect::WriteSnifferProfile),
            Action::SnifferWrite => {
                self.say("the profile is written once the calibration is finished".into())
            }
            Action::SnifferLeave => self.leave_sniffer(),
            _ => {}
        }
    }

    /// The typed probe angle (`t` on the rig).
    fn submit_probe_angle(&mut self, text: &str) {
        match parse_number(text) {
            Ok(deg) => self.outbox.push(Effect::Sniffer(SnifferInput::Angle(deg))),
            Err(e) => self.say(format!("angle not taken: {e}")),
        }
    }
}

/// The narrow view of the console a screen's procedure gets (the screens do not name `State`).
impl Console for State {
    fn say(&mut self, text: String) {
        State::say(self, text);
    }

    fn note(&mut self, text: String) {
        State::note(self, text);
    }

    fn changed(&mut self) {
        self.dirty = true;
    }

    fn now_s(&self) -> f64 {
        self.t_s
    }

    fn modals(&mut self) -> &mut Vec<Modal> {
        &mut self.modals
    }

    fn set_source_status(&mut self, status: SourceStatus) {
        State::set_source_status(self, status);
    }

    fn gust_shown(&mut self) -> &mut Option<crate::session::HarmonicGust> {
        &mut self.gust
    }
}

impl Host<SweepScreen> for State {
    fn screen_mut(&mut self) -> Option<&mut SweepScreen> {
        self.sweep_mut()
    }
}

impl Host<GustScreen> for State {
    fn screen_mut(&mut self) -> Option<&mut GustScreen> {
        self.gust_mut()
    }
}

impl Host<SnifferScreen> for State {
    fn screen_mut(&mut self) -> Option<&mut SnifferScreen> {
        self.sniffer_mut()
    }
}

impl Host<IdentifyScreen> for State {
    fn screen_mut(&mut self) -> Option<&mut IdentifyScreen> {
        self.wizard_mut()
    }
}

/// Parses a typed time: seconds (`75.5`) or minutes and seconds (`1:15.5`).
pub fn parse_time(text: &str) -> Result<f64, String> {
    const HOW: &str = "type seconds (e.g. 75.5) or m:ss (e.g. 1:15.5)";
    let t = text.trim();
    if t.is_empty() {
        return Err("nothing typed".into());
    }
    let seconds = |s: &str| match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 && !s.starts_with('+') => Ok(v),
        _ => Err(format!("`{s}` is not a number of seconds; {HOW}")),
    };
    match t.split(':').collect::<Vec<_>>()[..] {
        [s] => seconds(s),
        [m, s] => {
            let minutes = match m.parse::<u64>() {
                Ok(m) => m,
                Err(_) => return Err(format!("`{m}` is not a number of minutes; {HOW}")),
            };
            let secs = seconds(s)?;
            if secs >= 60.0 {
                return Err("seconds must be below 60".into());
            }
            Ok(minutes as f64 * 60.0 + secs)
        }
        _ => Err(HOW.into()),
    }
}

fn window_index(w: f64) -> usize {
    WINDOWS_S
        .iter()
        .position(|x| (*x - w).abs() < 1e-9)
        .unwrap_or(2)
}

/// Applies an action to the state.
pub fn update(state: &mut State, action: Action) {
    state.dirty = true;
    // The disarm goes before any modal step, which stays open.
    if action == Action::Disarm {
        match &state.control {
            Some(_) => state.outbox.push(Effect::Disarm),
            None => state.say("no controller loaded: nothing to disarm".into()),
        }
        return;
    }
    // The modal step on top gets the action first; it is put back unless it is done.
    if let Some(modal) = state.modals.pop() {
        let push = |state: &mut State, m: Modal| state.modals.push(m);
        match (modal, action) {
            (Modal::Help, Action::ToggleHelp | Action::Cancel | Action::Submit) => {}
            (Modal::Help, _) => push(state, Modal::Help),
            (Modal::Log, Action::ShowLog | Action::Cancel | Action::Submit) => {}
            (Modal::Log, _) => push(state, Modal::Log),
            (Modal::ConfirmQuit, Action::Submit | Action::Input('y' | 'Y')) => state.quit = true,
            (Modal::ConfirmQuit, Action::ForceQuit) => state.quit = true,
            (Modal::ConfirmQuit, _) => state.say("quit cancelled".into()),
            (Modal::ConfirmLeave, Action::Submit | Action::Input('y' | 'Y')) => {
                state.leave_identify()
            }
            (Modal::ConfirmLeave, Action::ForceQuit) => state.quit = true,
            (Modal::ConfirmLeave, _) => state.say("the identification goes on".into()),
            (Modal::ConfirmLeaveSweep, Action::Submit | Action::Input('y' | 'Y')) => {
                state.leave_sweep()
            }
            (Modal::ConfirmLeaveSweep, Action::ForceQuit) => state.quit = true,
            (Modal::ConfirmLeaveSweep, _) => state.say("the sweep goes on".into()),
            (Modal::ConfirmLeaveGust, Action::Submit | Action::Input('y' | 'Y')) => {
                state.leave_gust()
            }
            (Modal::ConfirmLeaveGust, Action::ForceQuit) => state.quit = true,
            (Modal::ConfirmLeaveGust, _) => state.say("the gust sweep goes on".into()),
            (Modal::ConfirmArm, Action::Submit | Action::Input('y' | 'Y')) => {
                state.outbox.push(Effect::Arm)
            }
            (Modal::ConfirmArm, Action::ForceQuit) => state.quit = true,
            (Modal::ConfirmArm, _) => state.say("arming cancelled".into()),
            (Modal::Mass { .. }, Action::Cancel) => {
                state.say("no mass typed: Enter types it, s skips the step".into())
            }
            (_, Action::ForceQuit) => state.quit = true,
            (m, Action::Cancel) => {
                if !matches!(m, Modal::Help | Modal::Log) {
                    state.say("cancelled".into());
                }
            }
            (m, Action::Submit) => state.submit_modal(m),
            (mut m, Action::Input(c)) => {
                if let Some(mut input) = m.input() {
                    input.push(c);
                }
                push(state, m);
            }
            (mut m, Action::Backspace) => {
                if let Some(mut input) = m.input() {
                    input.pop();
                }
                push(state, m);
            }
            (m, Action::ToggleHelp) => {
                push(state, m);
                push(state, Modal::Help);
            }
            (m, Action::Resize(w, h)) => {
                state.width = w;
                state.height = h;
                push(state, m);
            }
            (m, _) => push(state, m),
        }
        return;
    }
    let live = state.live();
    let live_only = |state: &mut State| {
        state.say("not available in replay".into());
    };
    match action {
        Action::SpeedStep(d) if live => state.set_speed(state.source.speed_m_s + d),
        Action::SpeedZero if live => state.set_speed(0.0),
        Action::SpeedEntry if live => state.modals.push(Modal::Speed(String::new())),
        Action::GustEntry if live => state.modals.push(Modal::Gust(String::new())),
        Action::Kick(axis) if live => {
            if let Screen::Live(l) = &state.screen {
                let size = match axis {
                    Axis::Plunge => l.kick_plunge_m,
                    Axis::Pitch => l.kick_pitch_rad,
                };
                state.kick(axis, size);
            }
        }
        Action::KickEntry(axis) if live => state.modals.push(Modal::Kick {
            axis,
            text: String::new(),
        }),
        Action::ToggleLock(axis) if live => {
            let locked = match axis {
                Axis::Plunge => !state.source.plunge_locked,
                Axis::Pitch => !state.source.pitch_locked,
            };
            state.control(Control::Lock { axis, locked });
            state.say(format!(
                "{} {}",
                axis.name(),
                if locked { "locked" } else { "released" }
            ));
        }
        Action::NextModel if live => {
            state.control(Control::NextModel);
            state.say("switching aerodynamic model".into());
        }
        Action::ToggleRecording if live => {
            if state.recording() {
                state.outbox.push(Effect::StopRecording);
            } else {
                state.outbox.push(Effect::StartRecording);
            }
        }
        Action::SpeedStep(_)
        | Action::SpeedZero
        | Action::SpeedEntry
        | Action::GustEntry
        | Action::Kick(_)
        | Action::KickEntry(_)
        | Action::ToggleLock(_)
        | Action::NextModel
        | Action::ToggleRecording => live_only(state),
        Action::ToggleFreeze => {
            let d = &mut state.display;
            d.pan_s = 0.0;
            d.cursor_s = None;
            if d.frozen.take().is_none() {
                d.frozen = Some(d.trace.clone());
                state.say(format!(
                    "display frozen at {:.3} s: Left/Right cursor, ,/. pan back and on",
                    state.t_s
                ));
            } else {
                state.say("display live".into());
            }
        }
        Action::CursorStep(_) | Action::Pan(_) if state.display.frozen.is_none() => {
            state.say("the cursor and panning work on a frozen display: f freezes".into());
        }
        Action::CursorStep(steps) => {
            let d = &mut state.display;
            let (first, last) = d.frozen.as_ref().map_or((0.0, 0.0), |t| t.span());
            let end = last - d.pan_s;
            let step = d.window_s / CURSOR_STEPS;
            let t = (d.cursor_s.unwrap_or(end) + f64::from(steps) * step).clamp(first, last);
            d.cursor_s = Some(t);
            // the view follows the cursor past its edges
            if t > end {
                d.pan_s = (last - t).max(0.0);
            } else if t < end - d.window_s {
                d.pan_s = (last - t - d.window_s).max(0.0);
            }
        }
        Action::Pan(windows) => {
            let d = &mut state.display;
            let (first, last) = d.frozen.as_ref().map_or((0.0, 0.0), |t| t.span());
            let most = (last - first - d.window_s).max(0.0);
            d.pan_s = (d.pan_s - windows * d.window_s).clamp(0.0, most);
            let end = last - d.pan_s;
            if let Some(c) = d.cursor_s {
                d.cursor_s = Some(c.clamp(end - d.window_s, end).max(first));
            }
            let msg = if d.pan_s > 0.0 {
                format!("frozen view ends {:.1} s before the freeze", d.pan_s)
            } else {
                "frozen view at the freeze".to_string()
            };
            state.say(msg);
        }
        Action::NextChannel => {
            let d = &mut state.display;
            d.second = d.second.next();
            let c = d.second;
            state.say(format!(
                "second chart: {} ({}); c for the next",
                c.name(),
                c.unit()
            ));
        }
        // A replay is read, not written: a marker typed there would be lost, so it is refused.
        Action::MarkerEntry if !live => state.say(
            "markers are not saved on a replay (the recording is read only); note the time \
             shown in the header"
                .into(),
        ),
        Action::MarkerEntry => state.modals.push(Modal::Marker(String::new())),
        Action::Quit => {
            if state.recording() {
                state.modals.push(Modal::ConfirmQuit);
            } else {
                state.quit = true;
            }
        }
        Action::ForceQuit => state.quit = true,
        Action::ZoomIn => {
            let d = &mut state.display;
            d.window_s = WINDOWS_S[window_index(d.window_s).saturating_sub(1)]
        }
        Action::ZoomOut => {
            let d = &mut state.display;
            d.window_s = WINDOWS_S[(window_index(d.window_s) + 1).min(WINDOWS_S.len() - 1)]
        }
        Action::ToggleAutoscale => state.display.autoscale = !state.display.autoscale,
        Action::TogglePhase => {
            state.display.view = match state.display.view {
                View::Traces => View::Phase,
                View::Phase => View::Traces,
            }
        }
        Action::OpenIdentify => state.open_identify(),
        Action::IdentifyEnter
        | Action::IdentifyRedo
        | Action::IdentifySkip
        | Action::IdentifyLeave
        | Action::HandStep(_)
        | Action::HandRelease
        | Action::Rehearse
        | Action::WriteProfile => state.wizard_action(action),
        Action::OpenSweep => state.open_sweep(),
        Action::SweepInput(_)
        | Action::SweepPause
        | Action::SweepExport
        | Action::SweepToggleAxis
        | Action::SweepUpdate
        | Action::SweepMonteCarlo
        | Action::SweepScroll(_)
        | Action::SweepLeave => state.sweep_action(action),
        Action::OpenGust => state.open_gust(),
        Action::GustConfirm
        | Action::GustExport
        | Action::GustToggleAxis
        | Action::GustScroll(_)
        | Action::GustLeave => state.gust_action(action),
        Action::OpenSniffer => state.open_sniffer(),
        Action::OpenControl => state.open_control(),
        Action::ArmRequest => state.arm_request(),
        Action::ControlLeave => state.leave_control(),
        Action::SnifferEnter
        | Action::SnifferAngleEntry
        | Action::SnifferSkip
        | Action::SnifferAuto
        | Action::ProbeStep(_)
        | Action::SnifferWrite
        | Action::SnifferLeave => state.sniffer_action(action),
        Action::ToggleHelp => state.modals.push(Modal::Help),
        Action::ToggleTwin => {
            let on = state.twin.is_none();
            state.twin = on.then(|| TwinView::like(&state.display.trace));
            state.outbox.push(Effect::SetTwin(on));
            state.say(if on {
                "twin on: the model runs beside the source from the measured state (w: off)".into()
            } else {
                "twin off".into()
            });
        }
        Action::ShowLog => state.modals.push(Modal::Log),
        Action::AcknowledgeAlarms => {
            let mut n = 0;
            for e in state.log.iter_mut() {
                if e.kind == LogKind::Alarm && !e.acknowledged {
                    e.acknowledged = true;
                    n += 1;
                }
            }
            if n == 0 {
                state.say("no alarm to acknowledge".into());
            } else {
                state.say(format!("{n} alarm(s) acknowledged (h shows the log)"));
            }
        }
        Action::PlayPause
        | Action::ReplayFaster
        | Action::ReplaySlower
        | Action::SeekBy(_)
        | Action::SeekStart
        | Action::SeekEnd
        | Action::SeekPage(_)
        | Action::SeekMark(_)
        | Action::SeekEntry => state.replay_action(action),
        Action::Resize(w, h) => {
            state.width = w;
            state.height = h;
        }
        Action::Input(_) | Action::Backspace | Action::Submit | Action::Cancel => {
            state.dirty = false;
        }
        // Taken above, before the modal steps.
        Action::Disarm => {}
    }
}
