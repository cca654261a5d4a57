//! The console loop: one `tokio::select!` over terminal events, the source tick and the frame
//! tick. The tick rate (source pacing, analysis, recording) and the frame rate are separate;
//! frames are coalesced (drawn only when the state changed, at most `fps` per second) and
//! wrapped in synchronized updates. [`Headless`] drives the same [`App`] with scripted keys and
//! a virtual clock, so tests and benches get deterministic frames.

use super::app::{Config, Effect, Screen, State, update};
use super::gust::GustRun;
use super::keymap;
use super::sweep::{SweepRun, SweepSetup};
use super::ui;
use super::wizard::{ProfileOutput, Wizard};
use crate::model::Profile;
use crate::session::acquisition::{Acquisition, Notice};
use crate::session::clock::{Clock, VirtualClock};
use crate::session::pipeline::{Analyzer, RecorderFactory};
use crate::session::source::{Source, SourceKind};
use futures::{Stream, StreamExt};
use ratatui::Terminal;
use ratatui::backend::{Backend, CrosstermBackend, TestBackend};
use ratatui::crossterm::event::{Event, KeyCode, KeyEvent, KeyModifiers};
use std::future::Future;
use std::io::{self, Write};
use std::time::Duration;

/// Source tick period, s: how often the source is brought up to the clock.
pub const TICK_S: f64 = 0.01;
/// The shortest tick, s: with a controller loaded the source is brought up to the clock every
/// sample period (the loop steps each sample as it comes, not ten at a time), but not more
/// often than this.
pub const CONTROL_TICK_MIN_S: f64 = 0.0005;
/// The LCO panel is refreshed this often, s of sample time.
pub const LCO_REFRESH_S: f64 = 0.1;

/// A ratatui backend the console can draw on: adds the bell and synchronized updates.
pub trait ConsoleBackend: Backend {
    fn bell(&mut self) -> io::Result<()>;
    fn begin_sync(&mut self) -> io::Result<()>;
    fn end_sync(&mut self) -> io::Result<()>;
}

impl<W: Write> ConsoleBackend for CrosstermBackend<W> {
    fn bell(&mut self) -> io::Result<()> {
        self.write_all(b"\x07")?;
        Write::flush(self)
    }

    fn begin_sync(&mut self) -> io::Result<()> {
        ratatui::crossterm::queue!(self, ratatui::crossterm::terminal::BeginSynchronizedUpdate)
    }

    fn end_sync(&mut self) -> io::Result<()> {
        ratatui::crossterm::execute!(self, ratatui::crossterm::terminal::EndSynchronizedUpdate)
    }
}

impl ConsoleBackend for TestBackend {
    fn bell(&mut self) -> io::Result<()> {
        Ok(())
    }
    fn begin_sync(&mut self) -> io::Result<()> {
        Ok(())
    }
    fn end_sync(&mut self) -> io::Result<()> {
        Ok(())
    }
}

/// Counters of a console run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Stats {
    pub frames: u64,
    pub samples: u64,
    pub bells: u64,
    /// Largest age of the newest sample on screen when a frame was drawn (console time minus
    /// the sample's time; simulator only, whose sample times are console times), s.
    pub max_latency_s: f64,
}

/// The console: its state on screen, and the acquisition it shows.
pub struct App {
    pub state: State,
    acq: Acquisition,
    profile: Profile,
    rho: f64,
    next_lco_s: f64,
    /// When the rig link's loop latency is next taken for the control screen (sample time).
    next_port_s: f64,
    frame_interval_s: f64,
    last_frame_s: f64,
    /// Console time when the newest sample arrived.
    newest_sample_at_s: Option<f64>,
    pending_bells: u32,
    /// The identification procedure while its wizard is on screen.
    wizard: Option<Wizard>,
    /// Where the wizard writes the identified profile.
    profile_out: ProfileOutput,
    /// The sweep procedure while its screen is open.
    sweep: Option<SweepRun>,
    /// What a sweep runs (plan, prediction, where exports go).
    sweep_setup: SweepSetup,
    /// The parameters the sweep's model update (`u`) fits.
    update_free: String,
    /// The gust response sweep while its screen is open.
    gust: Option<GustRun>,
    /// The sniffer calibration while its screen is open, and the plan it runs.
    sniffer: Option<super::sniffer::SnifferRun>,
    sniffer_plan: crate::session::sniffer_cal::SnifferPlan,
    pub stats: Stats,
}

impl App {
    pub fn new(config: Config, profile: &Profile, source: Box<dyn Source>) -> App {
        let acq = Acquisition::new(source);
        let status = acq.status();
        let rate = acq.sample_rate_hz();
        // --fps is checked (1 to 60); a Config built in code is held to the same range here,
        // so the frame timer's period is never zero, huge or NaN.
        let fps = if config.fps.is_finite() {
            config.fps.clamp(1.0, 60.0)
        } else {
            20.0
        };
        let frame_interval_s = 1.0 / fps;
        let mut state = State::new(config, profile, status, rate);
        if let Screen::Replay(r) = &mut state.screen {
            r.markers = acq.markers();
            (r.marks, r.start_s) = acq.recorded_marks();
        }
        App {
            state,
            acq,
            profile: profile.clone(),
            rho: profile.air.rho_kg_m3,
            next_lco_s: 0.0,
            next_port_s: 0.0,
            frame_interval_s,
            last_frame_s: f64::NEG_INFINITY,
            newest_sample_at_s: None,
            pending_bells: 0,
            wizard: None,
            profile_out: ProfileOutput::for_profile(profile),
            sweep: None,
            sweep_setup: SweepSetup::default_for(crate::model::ModelConfig::nonlinear(
                crate::model::AeroModel::new(crate::model::AeroKind::Section62),
            )),
            update_free: crate::session::update::EXAMPLE_FREE.to_string(),
            gust: None,
            sniffer: None,
            sniffer_plan: crate::session::sniffer_cal::SnifferPlan::default_plan(),
            stats: Stats::default(),
        }
    }

    /// The wizard writes identified profiles to `dir` as `<rig>-identified-<date>.toml`.
    pub fn with_profile_output(mut self, dir: impl Into<std::path::PathBuf>, rig: &str) -> App {
        self.profile_out = ProfileOutput {
            dir: dir.into(),
            rig: rig.to_string(),
        };
        self
    }

    /// Opens the identification wizard (as `i` does on the live screen).
    pub fn open_identify(mut self) -> App {
        update(&mut self.state, super::app::Action::OpenIdentify);
        self.run_effects();
        self
    }

    /// The sweep runs `setup` (plan, the prediction's model, the export folder).
    pub fn with_sweep_setup(mut self, setup: SweepSetup) -> App {
        self.sweep_setup = setup;
        self
    }

    /// The sweep's model update (`u`) fits these parameters (`flutterlab update --free`'s keys;
    /// default `session::update::EXAMPLE_FREE`).
    pub fn with_update_free(mut self, free: &str) -> App {
        self.update_free = free.to_string();
        self
    }

    /// Takes what runs in the background (the sweep's model update) if it is done, without
    /// moving the source on: the loop does it on every tick.
    pub fn poll_background(&mut self) {
        if let Some(s) = self.sweep.as_mut() {
            s.poll_update(&mut self.state);
            s.poll_band(&mut self.state);
        }
        self.run_effects();
    }

    /// Something runs in the background (the sweep's model update, its Monte Carlo band).
    pub fn background_busy(&self) -> bool {
        self.sweep
            .as_ref()
            .is_some_and(|s| s.updating() || s.banding())
    }

    /// Opens the sweep screen (as `b` does on the live screen).
    pub fn open_sweep(mut self) -> App {
        update(&mut self.state, super::app::Action::OpenSweep);
        self.run_effects();
        self
    }

    /// The sniffer calibration runs `plan` (default: `flutterlab sniffer-cal`'s).
    pub fn with_sniffer_plan(mut self, plan: crate::session::sniffer_cal::SnifferPlan) -> App {
        self.sniffer_plan = plan;
        self
    }

    /// Opens the sniffer calibration (as `S` does on the live screen).
    pub fn open_sniffer(mut self) -> App {
        update(&mut self.state, super::app::Action::OpenSniffer);
        self.run_effects();
        self
    }

    /// The sniffer calibration, while its screen is open.
    pub fn sniffer(&self) -> Option<&crate::session::sniffer_cal::SnifferCal> {
        self.sniffer.as_ref().map(|s| s.procedure())
    }

    /// The sweep procedure, while its screen is open.
    pub fn sweep(&self) -> Option<&crate::session::sweep::Sweep> {
        self.sweep.as_ref().map(|s| s.procedure())
    }

    /// The gust response sweep, while its screen is open.
    pub fn gust_sweep(&self) -> Option<&crate::session::gust_sweep::GustSweep> {
        self.gust.as_ref().map(|g| g.procedure())
    }

    /// The identification procedure, while its wizard is open.
    pub fn identification(&self) -> Option<&crate::session::identify::Identification> {
        self.wizard.as_ref().map(|w| w.procedure())
    }

    pub fn with_analyzer(mut self, a: Box<dyn Analyzer>) -> App {
        self.acq = self.acq.with_analyzer(a);
        self
    }

    /// Records through `factory`: opens a recording now (if `start`) and on each `r`.
    pub fn with_recorder(mut self, factory: RecorderFactory, start: bool) -> App {
        self.acq = self.acq.with_recorder(factory, start);
        self.sync_acquisition();
        self
    }

    /// Recording is off for a reason (e.g. `--no-record`, logs/ not writable).
    pub fn recording_off(mut self, reason: &str) -> App {
        self.acq = self.acq.recording_off(reason);
        self.sync_acquisition();
        self
    }

    pub fn profile(&self) -> &Profile {
        &self.profile
    }

    /// The acquisition the console shows.
    pub fn acquisition(&self) -> &Acquisition {
        &self.acq
    }

    /// Starts the twin beside the source (the source's model, else section 6.2 with the cam
    /// and Coulomb friction), or stops it.
    fn set_twin(&mut self, on: bool) {
        use crate::session::twin::{Twin, TwinConfig};
        if !on {
            self.acq.set_twin(None);
            return;
        }
        let model = self.acq.model_config().unwrap_or_else(|| {
            crate::model::ModelConfig::nonlinear(crate::model::AeroModel::new(
                crate::model::AeroKind::Section62,
            ))
        });
        match Twin::new(&self.profile, model, TwinConfig::default()) {
            Ok(t) => {
                let u = self.acq.status().speed_m_s;
                self.acq.set_twin(Some(t.with_set_point(u)))
            }
            Err(e) => {
                self.state.twin = None;
                self.state.say(format!("twin refused: {e}"));
            }
        }
    }

    /// Runs the twin from the start (`console --twin`).
    pub fn with_twin(mut self) -> App {
        self.state.twin = Some(super::app::TwinView::like(&self.state.display.trace));
        self.set_twin(true);
        self
    }

    /// A controller to arm (`console --controller C.toml`): the acquisition steps it on every
    /// sample; the control screen (`C`) shows it.
    pub fn with_controller(mut self, arming: crate::session::arming::Arming, file: &str) -> App {
        let limits = arming.control_loop().limits();
        let status = arming.status();
        let cal = crate::session::acquisition::MeasureCal::from_profile(&self.profile);
        self.acq = self.acq.with_controller(arming.loaded(file), cal);
        self.state.control = Some(super::control::ControlView::new(
            file,
            limits.deflection_rad,
            limits.rate_rad_s,
            status,
        ));
        self.sync_control();
        self
    }

    /// The clock the armed loop's latency is measured with (tests and benches: one they move,
    /// for reproducible frames).
    pub fn with_loop_timer(mut self, timer: Box<dyn FnMut() -> f64>) -> App {
        self.acq = self.acq.with_loop_timer(timer);
        self
    }

    /// The armed loop's state onto the screen.
    fn sync_control(&mut self) {
        let (Some(view), Some(status)) = (self.state.control.as_mut(), self.acq.arming_status())
        else {
            return;
        };
        let pre = self.acq.arm_preconditions();
        // The link's latency summary sorts its window: taken as often as the LCO panel is
        // refreshed, not on every tick of the loop.
        let t = self.state.t_s;
        if t >= self.next_port_s || t < self.next_port_s - LCO_REFRESH_S {
            self.next_port_s = t + LCO_REFRESH_S;
            let stats = self.acq.link_stats();
            let port = stats
                .as_ref()
                .map(|l| l.loop_latency)
                .filter(|l| l.count > 0);
            let realtime = stats
                .as_ref()
                .filter(|l| !l.reader_priority.is_empty())
                .map(|l| l.reader_priority.starts_with("real-time"));
            if view.port_latency != port || view.realtime != realtime {
                self.state.dirty = true;
            }
            view.port_latency = port;
            view.realtime = realtime;
        }
        if view.status != status || view.preconditions != pre {
            self.state.dirty = true;
        }
        view.update(status, pre, self.state.t_s);
    }

    /// Brings what the pipeline says (recording state, notices) onto the screen.
    fn sync_acquisition(&mut self) {
        if self.state.twin.is_some() {
            let pairs = self.acq.take_twin_pairs();
            let status = self.acq.twin_status();
            self.state.push_twin(&pairs, status);
        }
        self.state.set_rec(self.acq.rec_status().clone());
        // The controls, alarms and markers, as the recording gets them, for the traces.
        let marks = self.acq.take_marks();
        self.state.add_marks(marks);
        for n in self.acq.take_notices() {
            match n {
                Notice::Message(m) => self.state.say(m),
                Notice::Alarm { message, t_s } => {
                    if let Some(s) = self.sweep.as_mut() {
                        s.alarm(&message);
                    }
                    if let Some(g) = self.gust.as_mut() {
                        g.alarm(&message);
                    }
                    if let Some(s) = self.sniffer.as_mut() {
                        s.alarm(&message);
                    }
                    if let Some(w) = self.wizard.as_mut() {
                        w.alarm(&message, &mut self.acq, &mut self.state);
                    }
                    self.state.raise_alarm(message, t_s)
                }
            }
        }
    }

    /// Handles a terminal event.
    pub fn handle_event(&mut self, ev: Event) {
        match ev {
            Event::Key(k) => {
                if let Some(a) = keymap::action_for_event(&self.state, &k) {
                    update(&mut self.state, a);
                    self.run_effects();
                }
            }
            Event::Resize(w, h) => update(&mut self.state, super::app::Action::Resize(w, h)),
            _ => {}
        }
    }

    /// Carries out what `update` queued.
    fn run_effects(&mut self) {
        let effects = std::mem::take(&mut self.state.outbox);
        for e in effects {
            match e {
                Effect::Control(ctl) => {
                    let next_model = matches!(ctl, crate::session::Control::NextModel);
                    let gust = match &ctl {
                        crate::session::Control::Gust(g) => Some(*g),
                        _ => None,
                    };
                    let sim_gust = match &ctl {
                        crate::session::Control::GustInput(g) => Some(g.label()),
                        _ => None,
                    };
                    match self.acq.apply(ctl) {
                        Ok(()) => {
                            if let Some(g) = gust {
                                self.state.gust = g;
                                self.state.sim_gust = None;
                            }
                            if let Some(label) = sim_gust {
                                self.state.gust = None;
                                self.state.sim_gust = Some(label);
                            }
                            let status = self.acq.status();
                            if next_model {
                                self.state
                                    .say(format!("aerodynamic model: {}", status.model));
                            }
                            self.state.set_source_status(status);
                        }
                        Err(e) => self.state.say(e.to_string()),
                    }
                }
                Effect::SetTwin(on) => self.set_twin(on),
                Effect::Marker(note) => self.acq.record(crate::record::Event::Marker { note }),
                Effect::StartRecording => self.acq.start_recording(),
                Effect::StopRecording => self.acq.stop_recording("stopped by the operator"),
                Effect::Bell => {
                    self.pending_bells += 1;
                    self.stats.bells += 1;
                }
                Effect::RecordAlarm(message) => self.acq.record_alarm(message),
                Effect::StartIdentification => {
                    if let Some(w) = self.state.wizard_mut() {
                        w.target = self.profile_out.describe();
                    }
                    let mut w = Wizard::new(&self.profile, self.acq.sample_rate_hz());
                    w.service(&mut self.acq, &mut self.state);
                    self.wizard = Some(w);
                }
                Effect::EndIdentification => {
                    if let Some(mut w) = self.wizard.take() {
                        w.stop_rehearsal(&mut self.acq, &mut self.state);
                    }
                }
                Effect::Identify(input) => {
                    if let Some(w) = self.wizard.as_mut() {
                        w.input(input, &mut self.acq, &mut self.state);
                    }
                }
                Effect::Rehearse(on) => {
                    if let Some(w) = self.wizard.as_mut() {
                        w.rehearse(on, &mut self.acq, &mut self.state);
                    }
                }
                Effect::Hand(hold) => self.hand(hold),
                Effect::StartSweep => {
                    let (mut s, problem) = SweepRun::new(
                        &self.sweep_setup,
                        &self.profile,
                        self.state.source.kind,
                        crate::session::sweep::Drive::for_remote(self.acq.remote()),
                        self.acq.sample_rate_hz(),
                    );
                    if let Some(w) = self.state.sweep_mut() {
                        w.plan = super::sweep::plan_label(&self.sweep_setup.plan);
                    }
                    if let Some(p) = problem {
                        self.state.say(p);
                    }
                    s.service(&mut self.acq, &mut self.state);
                    self.sweep = Some(s);
                }
                Effect::EndSweep => self.sweep = None,
                Effect::StartSniffer => {
                    let plan = self.sniffer_plan.clone();
                    let sim = self.state.source.kind == SourceKind::Sim;
                    if let Some(w) = self.state.sniffer_mut() {
                        w.plan = super::sniffer::plan_label(&plan);
                        w.sim = sim;
                        w.profile_cal = (
                            self.profile.sensors.sniffer_v_per_rad.to_radians(),
                            self.profile.sensors.sniffer_offset_v,
                        );
                        w.target = self
                            .profile_out
                            .dir
                            .join(format!("{}-sniffer-<date>.toml", self.profile_out.rig))
                            .display()
                            .to_string();
                    }
                    let mut s = super::sniffer::SnifferRun::new(
                        plan,
                        &self.profile,
                        self.state.source.kind,
                        self.acq.remote(),
                        self.acq.sample_rate_hz(),
                    );
                    s.service(&mut self.acq, &mut self.state);
                    self.sniffer = Some(s);
                }
                Effect::Arm => match self.acq.request_arm() {
                    Ok(()) => self
                        .state
                        .say("arming: the flap check runs (out and back), D disarms".into()),
                    Err(e) => self.state.say(e.to_string()),
                },
                Effect::Disarm => {
                    if !self.acq.disarm() {
                        self.state
                            .say("the controller is not armed: nothing to disarm".into());
                    }
                    self.sync_control();
                }
                Effect::EndSniffer => {
                    if let Some(mut s) = self.sniffer.take() {
                        s.stop(&mut self.acq, &mut self.state);
                    }
                }
                Effect::Sniffer(input) => {
                    if let Some(s) = self.sniffer.as_mut() {
                        s.input(input, &mut self.acq, &mut self.state);
                    }
                }
                Effect::WriteSnifferProfile => {
                    if let Some(s) = self.sniffer.as_ref() {
                        s.write_profile(
                            &self.acq,
                            &mut self.state,
                            &self.profile,
                            &self.profile_out.dir,
                            &self.profile_out.rig,
                        );
                    }
                }
                Effect::Sweep(input) => {
                    if let Some(s) = self.sweep.as_mut() {
                        s.input(input, &mut self.acq, &mut self.state);
                    }
                }
                Effect::UpdateModel => {
                    let setup = super::sweep::UpdateSetup {
                        prior: self.profile.clone(),
                        free: self.update_free.clone(),
                        model: self
                            .sweep_setup
                            .model
                            .or(self.acq.model_config())
                            .unwrap_or_else(|| {
                                crate::model::ModelConfig::nonlinear(crate::model::AeroModel::new(
                                    crate::model::AeroKind::Section62,
                                ))
                            }),
                        has_prediction: self
                            .sweep()
                            .is_some_and(|s| s.model_prediction().is_some()),
                        recording: self.acq.recordings().last().map(std::path::PathBuf::from),
                        dir: self.sweep_setup.export_dir.clone(),
                    };
                    if let Some(s) = self.sweep.as_mut() {
                        s.start_update(setup, &mut self.state);
                    }
                }
                Effect::MonteCarloBand => {
                    let model = self.sweep_setup.model;
                    if let Some(s) = self.sweep.as_mut() {
                        s.start_band(self.profile.clone(), model, &mut self.state);
                    }
                }
                Effect::ExportSweep => {
                    if let Some(s) = self.sweep.as_mut() {
                        s.export(&self.acq, &mut self.state, &self.sweep_setup.export_dir);
                    }
                }
                Effect::StartGust(plan) => {
                    let kind = self.state.source.kind;
                    let drive = crate::session::gust_sweep::Drive::for_remote(self.acq.remote());
                    let aero = self.sweep_setup.model.map_or(
                        crate::model::AeroModel::new(crate::model::AeroKind::Section62),
                        |m| m.aero,
                    );
                    let (mut g, curves, problem) = GustRun::new(
                        plan,
                        &self.profile,
                        kind,
                        drive,
                        self.acq.sample_rate_hz(),
                        aero,
                    );
                    if let Some(w) = self.state.gust_mut() {
                        w.curves = curves;
                        w.model = aero.label();
                    }
                    if let Some(p) = problem {
                        self.state.say(p);
                    }
                    g.service(&mut self.acq, &mut self.state);
                    self.gust = Some(g);
                }
                Effect::EndGust => {
                    if let Some(mut g) = self.gust.take() {
                        g.stop(&mut self.acq, &mut self.state);
                        self.state.set_source_status(self.acq.status());
                    }
                }
                Effect::GustConfirm => {
                    if let Some(g) = self.gust.as_mut() {
                        g.confirm(&mut self.acq, &mut self.state);
                    }
                }
                Effect::ExportGust => {
                    if let Some(g) = self.gust.as_mut() {
                        g.export(&self.acq, &mut self.state, &self.sweep_setup.export_dir);
                    }
                }
                Effect::WriteProfile => {
                    if let Some(w) = self.wizard.as_mut() {
                        w.write_profile(
                            &self.acq,
                            &mut self.state,
                            &self.profile,
                            &self.profile_out,
                        );
                    }
                }
            }
        }
        self.sync_acquisition();
    }

    /// The operator's hand on the simulated wing (`]`/`[` hold, Space lets go).
    fn hand(&mut self, hold: Option<(crate::model::Axis, f64)>) {
        use crate::session::Control;
        let control = match hold {
            Some((axis, target)) => Control::Hold { axis, target },
            None => Control::Release,
        };
        match self.acq.apply(control) {
            Ok(()) => {
                let Some(w) = self.state.wizard_mut() else {
                    return; // the wizard closed: its hand let go
                };
                w.hand = hold;
                match hold {
                    // A run of hand steps on one axis is one log entry.
                    Some((axis, x)) => {
                        let prefix = format!("hand: {} held at ", axis.name());
                        let text = format!("{prefix}{}", super::wizard::displacement(axis, x));
                        self.state.say_coalesced(&prefix, text);
                    }
                    None => self.state.say("hand: let go".into()),
                }
            }
            Err(e) => self.state.say(e.to_string()),
        }
    }

    /// Brings the source up to console time `now_s`: samples to the screen, the analysis and
    /// the recording (and the identification, while its wizard is open).
    /// How often the source is brought up to the clock: [`TICK_S`], or with a controller
    /// loaded that the console steps (the simulator) every sample period (at least
    /// [`CONTROL_TICK_MIN_S`]), so that its commands go out a sample after the sample they
    /// answer and not up to a tick later. On the rig the link's reader thread steps the loop
    /// as each sample arrives, and the console polls at [`TICK_S`].
    pub fn tick_period_s(&self) -> f64 {
        if self.acq.has_controller() && !self.acq.loop_on_source() {
            let rate = self.acq.sample_rate_hz();
            if rate.is_finite() && rate > 0.0 {
                return (1.0 / rate).clamp(CONTROL_TICK_MIN_S, TICK_S);
            }
        }
        TICK_S
    }

    pub fn tick(&mut self, now_s: f64) {
        let (state, rho) = (&mut self.state, self.rho);
        let cond = match &self.wizard {
            Some(_) => crate::session::identify::conditions(&self.acq.status()),
            None => Default::default(),
        };
        let wizard = &mut self.wizard;
        let sweep = &mut self.sweep;
        let gust = &mut self.gust;
        let sniffer = &mut self.sniffer;
        let n = self.acq.poll(now_s, |s| {
            state.push_sample(s, rho);
            if let Some(w) = wizard.as_mut() {
                w.push(s, cond);
            }
            if let Some(w) = sweep.as_mut() {
                w.push(s);
            }
            if let Some(g) = gust.as_mut() {
                g.push(s);
            }
            if let Some(w) = sniffer.as_mut() {
                w.push(s);
            }
        });
        if let Some(w) = self.wizard.as_mut() {
            w.service(&mut self.acq, &mut self.state);
        }
        if self.sweep.is_some() {
            // The source's alarms (a trip) reach the sweep before it decides.
            self.sync_acquisition();
            if let Some(s) = self.sweep.as_mut() {
                s.service(&mut self.acq, &mut self.state);
            }
        }
        if self.gust.is_some() {
            // The source's alarms (a trip, a PPDS command refused) reach the sweep first.
            self.sync_acquisition();
            if let Some(g) = self.gust.as_mut() {
                g.service(&mut self.acq, &mut self.state);
            }
        }
        if self.sniffer.is_some() {
            // The source's alarms (a trip) reach the calibration before it goes on.
            self.sync_acquisition();
            if let Some(s) = self.sniffer.as_mut() {
                s.service(&mut self.acq, &mut self.state);
            }
        }
        self.stats.samples += n as u64;
        if n > 0 {
            self.newest_sample_at_s = Some(now_s);
        }
        // A live source's numbers are stale once its newest sample is late (a replay that is
        // paused is not late: it shows what it shows on purpose).
        let stale = match self.state.source.kind {
            SourceKind::Replay => None,
            SourceKind::Sim | SourceKind::Rig => {
                let since = self.newest_sample_at_s.unwrap_or(0.0);
                let age = now_s - since;
                (age > super::app::STALE_AFTER_S).then_some(age)
            }
        };
        self.state.set_stale(stale);
        let t = self.state.t_s;
        // Time gone back (a seek back, a replay played again from its start): the analysis
        // started over on the data there, and the panel shows it at once.
        let went_back = t < self.next_lco_s - LCO_REFRESH_S;
        if (t >= self.next_lco_s || went_back)
            && let Some(report) = self.acq.report()
        {
            self.next_lco_s = t + LCO_REFRESH_S;
            self.state.set_lco(report);
        }
        self.state.set_source_status(self.acq.status());
        self.state.set_remote(self.acq.remote());
        self.sync_control();
        self.sync_acquisition();
        self.run_effects();
    }

    /// True when a frame should be drawn at `now_s` (state changed, frame interval elapsed).
    pub fn frame_due(&self, now_s: f64) -> bool {
        self.state.dirty && now_s - self.last_frame_s >= self.frame_interval_s - 1e-9
    }

    /// Draws a frame (bell first if an alarm began).
    pub fn draw<B: ConsoleBackend>(
        &mut self,
        terminal: &mut Terminal<B>,
        now_s: f64,
    ) -> io::Result<()>
    where
        B::Error: std::fmt::Display,
    {
        let be = |e: B::Error| io::Error::other(e.to_string());
        if self.pending_bells > 0 {
            self.pending_bells = 0;
            terminal.backend_mut().bell()?;
        }
        terminal.backend_mut().begin_sync()?;
        let mut area = ratatui::layout::Rect::default();
        terminal
            .draw(|f| {
                area = f.area();
                ui::render(&self.state, f)
            })
            .map_err(be)?;
        self.state.width = area.width;
        self.state.height = area.height;
        terminal.backend_mut().end_sync()?;
        self.state.dirty = false;
        self.last_frame_s = now_s;
        self.stats.frames += 1;
        // A paced live source makes sample t at console time t: the age of the newest sample
        // on screen is the display latency.
        if self.state.source.kind == SourceKind::Sim && self.newest_sample_at_s.is_some() {
            self.stats.max_latency_s = self.stats.max_latency_s.max(now_s - self.state.t_s);
        }
        Ok(())
    }

    /// Closes the recording; call once the loop ends.
    pub fn finish(&mut self) {
        self.acq.finish();
        self.sync_acquisition();
    }

    /// The recordings made so far (closed ones and the open one).
    pub fn recordings(&self) -> Vec<String> {
        self.acq.recordings()
    }

    pub fn source_kind(&self) -> SourceKind {
        self.state.source.kind
    }
}

/// Runs the console until quit, the end of the event stream or `shutdown` (e.g. SIGTERM).
pub async fn run<B, E, F>(
    app: &mut App,
    terminal: &mut Terminal<B>,
    mut events: E,
    clock: &dyn Clock,
    shutdown: F,
) -> io::Result<()>
where
    B: ConsoleBackend,
    B::Error: std::fmt::Display,
    E: Stream<Item = io::Result<Event>> + Unpin,
    F: Future<Output = ()>,
{
    let mut tick_s = app.tick_period_s();
    let mut tick = interval(tick_s, TICK_S);
    let mut frame = interval(app.frame_interval_s, 1.0 / 20.0);
    tokio::pin!(shutdown);
    let result = loop {
        tokio::select! {
            ev = events.next() => match ev {
                Some(Ok(ev)) => app.handle_event(ev),
                Some(Err(e)) => break Err(e),
                None => app.state.quit = true,
            },
            _ = tick.tick() => app.tick(clock.now_s()),
            _ = frame.tick() => {
                // The frame interval caps the rate; draw only when something changed.
                if app.state.dirty
                    && let Err(e) = app.draw(terminal, clock.now_s())
                {
                    break Err(e);
                }
            }
            _ = &mut shutdown => {
                tracing::info!("shutdown signal");
                app.state.quit = true;
            }
        }
        if app.state.quit {
            break Ok(());
        }
        // A controller loaded or dropped changes the tick.
        let want = app.tick_period_s();
        if want != tick_s {
            tick_s = want;
            tick = interval(tick_s, TICK_S);
        }
    };
    app.finish();
    result
}

/// A tokio interval of `period_s` that skips missed ticks; a period that is not a positive
/// duration (NaN, infinite, zero, beyond `Duration`) takes `fallback_s` instead.
fn interval(period_s: f64, fallback_s: f64) -> tokio::time::Interval {
    let mut i = tokio::time::interval(period(period_s, fallback_s));
    i.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    i
}

/// `period_s` as a positive duration, else `fallback_s` (a constant of this module).
fn period(period_s: f64, fallback_s: f64) -> Duration {
    Duration::try_from_secs_f64(period_s)
        .ok()
        .filter(|d| !d.is_zero())
        .or_else(|| Duration::try_from_secs_f64(fallback_s).ok())
        .filter(|d| !d.is_zero())
        .unwrap_or(Duration::from_millis(10))
}

// A test at the module's own level (no inner module importing `super::*`, which the
// layer audit in tests/tui_layers.rs reads as an import of the whole console).
#[cfg(test)]
#[test]
fn a_period_that_is_no_duration_takes_the_fallback() {
    let fb = Duration::try_from_secs_f64(TICK_S).unwrap();
    assert_eq!(period(0.001, TICK_S), Duration::from_millis(1));
    for bad in [f64::NAN, f64::INFINITY, -1.0, 0.0, 1e300] {
        assert_eq!(period(bad, TICK_S), fb, "{bad}");
    }
}

/// A step of a headless script.
#[derive(Debug, Clone, PartialEq)]
pub enum Step {
    /// A key press.
    Key(KeyCode),
    /// Each character typed as a key press.
    Type(String),
    /// Let virtual time pass, s.
    Wait(f64),
    /// The terminal is resized.
    Resize(u16, u16),
}

/// The console without a terminal: a backend, scripted keys and a virtual clock.
pub struct Headless<B: ConsoleBackend> {
    pub app: App,
    pub terminal: Terminal<B>,
    pub clock: VirtualClock,
}

impl<B: ConsoleBackend> Headless<B>
where
    B::Error: std::fmt::Display,
{
    pub fn new(app: App, backend: B) -> io::Result<Headless<B>> {
        let terminal = Terminal::new(backend).map_err(|e| io::Error::other(e.to_string()))?;
        Ok(Headless::with_terminal(app, terminal))
    }

    /// On a terminal made by the caller (e.g. a fixed viewport on a backend without a tty).
    pub fn with_terminal(app: App, terminal: Terminal<B>) -> Headless<B> {
        Headless {
            app,
            terminal,
            clock: VirtualClock::new(),
        }
    }

    pub fn now_s(&self) -> f64 {
        self.clock.now_s()
    }

    pub fn key(&mut self, code: KeyCode) {
        let mods = match code {
            KeyCode::Char(c) if c.is_ascii_uppercase() => KeyModifiers::SHIFT,
            _ => KeyModifiers::NONE,
        };
        self.app.handle_event(Event::Key(KeyEvent::new(code, mods)));
    }

    pub fn ctrl_c(&mut self) {
        self.app.handle_event(Event::Key(KeyEvent::new(
            KeyCode::Char('c'),
            KeyModifiers::CONTROL,
        )));
    }

    pub fn type_text(&mut self, text: &str) {
        for c in text.chars() {
            self.key(KeyCode::Char(c));
        }
    }

    /// Lets `secs` of virtual time pass in source ticks, drawing frames as the live loop would.
    pub fn wait(&mut self, secs: f64) -> io::Result<()> {
        let tick_us = (TICK_S * 1e6).round() as u64;
        let steps = (secs / TICK_S).round() as u64;
        for _ in 0..steps {
            self.clock.advance_us(tick_us);
            let now = self.clock.now_s();
            self.app.tick(now);
            if self.app.frame_due(now) {
                self.app.draw(&mut self.terminal, now)?;
            }
        }
        Ok(())
    }

    pub fn resize(&mut self, w: u16, h: u16)
    where
        B: Resizable,
    {
        self.terminal.backend_mut().resize_to(w, h);
        self.app.handle_event(Event::Resize(w, h));
    }

    /// Runs a script, then draws the final frame.
    pub fn run(&mut self, steps: &[Step]) -> io::Result<()>
    where
        B: Resizable,
    {
        for s in steps {
            match s {
                Step::Key(k) => self.key(*k),
                Step::Type(t) => self.type_text(t),
                Step::Wait(secs) => self.wait(*secs)?,
                Step::Resize(w, h) => self.resize(*w, *h),
            }
        }
        self.draw_now()
    }

    /// Waits, in real time, up to `timeout` for what runs in the background (the sweep's model
    /// update) to be done, the virtual clock standing still (the source does not move on);
    /// false if it is still running then.
    pub fn wait_background(&mut self, timeout: Duration) -> bool {
        let start = std::time::Instant::now();
        loop {
            self.app.poll_background();
            if !self.app.background_busy() {
                return true;
            }
            if start.elapsed() >= timeout {
                return false;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Draws a frame now, whether due or not.
    pub fn draw_now(&mut self) -> io::Result<()> {
        let now = self.clock.now_s();
        self.app.draw(&mut self.terminal, now)
    }

    pub fn backend(&self) -> &B {
        self.terminal.backend()
    }
}

/// Backends whose size a headless run can change.
pub trait Resizable {
    fn resize_to(&mut self, w: u16, h: u16);
}

impl Resizable for TestBackend {
    fn resize_to(&mut self, w: u16, h: u16) {
        self.resize(w, h);
    }
}
