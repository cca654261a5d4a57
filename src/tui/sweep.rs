//! The bifurcation sweep in the console: what its screen shows ([`SweepScreen`], a plain copy
//! of the procedure's state that the pure renderer draws) and the procedure itself on the event
//! loop's side ([`SweepRun`]: the `session::sweep` state machine fed with the console's samples
//! and alarms, serviced after each poll as `flutterlab sweep` does, and its export), and the
//! model updated from the sweep's points (`u`: `session::update` on a thread of its own, its
//! result polled after each poll, the updated prediction drawn beside the prior's), and the
//! prediction's band by Monte Carlo (`M`: `analysis::monte_carlo` over the profile's
//! uncertainties on the sweep's own prediction plan, on a thread of its own, the band it gives
//! drawn in place of the `[uncertainty]` corners'; the same study as `flutterlab predict
//! --monte-carlo` on those speeds and starts).

use super::shared::{Host, LiveScreen, export_beside, kept_scroll};
use crate::analysis::predict::Prediction;
use crate::model::{ModelConfig, Profile};
use crate::session::Acquisition;
use crate::session::source::SourceKind;
use crate::session::sweep::{
    self as sw, Diagram, Drive, FlutterEstimate, Input, Kick, Phase, Point, Sweep, SweepPlan,
};
use crate::session::update as up;
use crate::sim::Sample;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Instant;

/// The procedure's state, copied for the screen after every poll.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepView {
    pub phase: Phase,
    pub drive: Drive,
    /// What the current point waits for (`Sweep::waiting_for`).
    pub waiting_for: String,
    /// What the operator is asked to do (guided) or the source does (automatic).
    pub prompt: Option<String>,
    /// The point being run: speed set and kick.
    pub current: Option<(f64, Kick)>,
    pub bisection: bool,
    pub points: Vec<Point>,
    pub diagram: Diagram,
    pub flutter: Option<FlutterEstimate>,
    /// Speeds in the plan, and how many are done.
    pub speeds: usize,
    pub speeds_done: usize,
    /// A model prediction is drawn.
    pub has_prediction: bool,
    /// The plan's lowest and highest speed, m/s.
    pub speed_range: (f64, f64),
}

impl Default for SweepView {
    fn default() -> Self {
        SweepView {
            phase: Phase::Flow,
            drive: Drive::Automatic,
            waiting_for: String::new(),
            prompt: None,
            current: None,
            bisection: false,
            points: Vec::new(),
            diagram: Diagram::new(&[], &[], None, None),
            flutter: None,
            speeds: 0,
            speeds_done: 0,
            has_prediction: false,
            speed_range: (0.0, 1.0),
        }
    }
}

/// The sweep's screen: the procedure's view and what the console itself keeps.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepScreen {
    /// The live screen to go back to.
    pub back: LiveScreen,
    pub view: SweepView,
    /// The pitch diagram instead of the plunge one (`t`).
    pub pitch: bool,
    /// What the plan is (`speeds 11:12 m/s, kicks 3.0, 8.0 mm`).
    pub plan: String,
    /// Where the last export went (SVG, CSV), or why it did not.
    pub exported: Option<Result<(String, String), String>>,
    /// Rows the table is scrolled back from the newest point (0: it shows the newest and
    /// follows new points).
    pub scroll: usize,
    /// The model update from the sweep's points (`u`), once asked for.
    pub update: Option<UpdateView>,
    /// Where the prediction's band comes from (`M`).
    pub band: BandView,
}

/// Draws of the console's Monte Carlo band (`M`): 200, above the 120 a 95 % central interval
/// needs (`analysis::monte_carlo::min_samples`), with `flutterlab predict --monte-carlo`'s
/// default seed and coverage.
pub const MC_BAND_SAMPLES: usize = 200;

/// Where the prediction's band on the sweep's screen comes from.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum BandView {
    /// The corners of the profile's `[uncertainty]` ranges (the sweep's own).
    #[default]
    Corners,
    /// The Monte Carlo study runs in the background.
    Running { samples: usize },
    /// A Monte Carlo study's central interval.
    MonteCarlo {
        samples: usize,
        coverage: f64,
        runs: u64,
        wall_s: f64,
    },
}

/// The model update (`u`) as the sweep's screen shows it.
#[derive(Debug, Clone, PartialEq)]
pub enum UpdateView {
    /// Running in the background, from this many logged points.
    Running { points: usize },
    /// Done and kept: the updated prediction is drawn beside the prior's.
    Done(UpdateSummary),
    /// Refused, or failed: why; nothing drawn or written.
    Refused { reason: String },
}

/// What a kept update says.
#[derive(Debug, Clone, PartialEq)]
pub struct UpdateSummary {
    /// Points compared, of those logged.
    pub compared: usize,
    pub total: usize,
    /// Each fitted parameter: its symbol, value, standard uncertainty and prior value.
    pub parameters: Vec<(String, f64, f64, f64)>,
    /// RMS amplitude misfit before and after, mm.
    pub misfit_mm: (f64, f64),
    /// Outcomes the model gets wrong before and after.
    pub wrong: (usize, usize),
    /// The updated profile written (its path), or why not.
    pub written: Result<String, String>,
    /// Why the updated prediction is not drawn, if it is not.
    pub no_curve: Option<String>,
    /// The sweep had no model prediction (no model): the updated one is drawn alone.
    pub no_prior_prediction: bool,
}

impl UpdateSummary {
    /// `F_d 2.391 ± 0.012 (prior 2), I_a ...`
    pub fn parameters_text(&self, pm: &str) -> String {
        self.parameters
            .iter()
            .map(|(sym, v, sd, prior)| {
                format!(
                    "{sym} {} {pm} {} (prior {})",
                    text_sig(*v, 4),
                    text_sig(*sd, 2),
                    text_sig(*prior, 4)
                )
            })
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// A number with `n` significant digits (the screens' one formatting).
fn text_sig(v: f64, n: usize) -> String {
    super::ui::text_fit::sig(v, n)
}

impl SweepScreen {
    pub fn new(back: LiveScreen) -> SweepScreen {
        SweepScreen {
            back,
            view: SweepView::default(),
            pitch: false,
            plan: String::new(),
            exported: None,
            scroll: 0,
            update: None,
            band: BandView::Corners,
        }
    }
}

/// What the console's sweep runs: the plan, the model of the prediction (none: no prediction)
/// and where exports go without a recording.
#[derive(Debug, Clone)]
pub struct SweepSetup {
    pub plan: SweepPlan,
    pub model: Option<ModelConfig>,
    pub export_dir: PathBuf,
}

impl SweepSetup {
    /// `flutterlab sweep`'s default plan, the console's model, exports to `logs/`.
    pub fn default_for(model: ModelConfig) -> SweepSetup {
        let speeds = sw::parse_speeds(sw::DEFAULT_SPEEDS).expect("default speeds");
        let kicks = sw::parse_kicks(sw::DEFAULT_KICKS).expect("default kicks");
        SweepSetup {
            plan: SweepPlan::new(speeds, kicks),
            model: Some(model),
            export_dir: PathBuf::from("logs"),
        }
    }
}

/// The sweep has ended, so that the model may be updated from its points: it finished, or it
/// was paused with points logged.
pub fn ended(v: &SweepView) -> bool {
    v.phase == Phase::Finished || (v.phase == Phase::Paused && !v.points.is_empty())
}

/// A plan in a few words, for the screen's title.
pub fn plan_label(plan: &SweepPlan) -> String {
    let s = &plan.speeds_m_s;
    let speeds = match (s.first(), s.last()) {
        (Some(a), Some(b)) if s.len() > 1 => format!("{a}..{b} m/s ({} speeds)", s.len()),
        (Some(a), _) => format!("{a} m/s"),
        _ => "no speeds".into(),
    };
    let kicks: Vec<String> = plan.kicks.iter().map(|k| k.label()).collect();
    format!("{speeds}, kicks {}", kicks.join(" "))
}

/// What the model update (`u`) runs: the prior (the console's profile), the parameters to fit
/// (`session::update::parse_free`'s keys), the model (the sweep's prediction's, else the
/// source's, else section 6.2 with the cam and Coulomb friction), and where the updated
/// profile goes: beside the sweep's recording, or in `dir` without one.
#[derive(Debug, Clone)]
pub struct UpdateSetup {
    pub prior: Profile,
    pub free: String,
    pub model: ModelConfig,
    /// The sweep had a model prediction.
    pub has_prediction: bool,
    /// The sweep's recording, if it is recorded.
    pub recording: Option<PathBuf>,
    /// Where the updated profile goes without a recording.
    pub dir: PathBuf,
}

/// The update's result from its thread.
struct UpdateResult {
    update: up::Update,
    prediction: Result<Prediction, String>,
    wall_s: f64,
}

/// The update running on its thread.
struct UpdateJob {
    rx: mpsc::Receiver<Result<UpdateResult, String>>,
    setup: UpdateSetup,
}

/// A Monte Carlo band's result from its thread: the band, and the study's samples, coverage,
/// runs and wall time.
type BandResult = Result<(crate::analysis::predict::Envelope, BandView), String>;

/// The procedure on the event loop's side.
pub struct SweepRun {
    sweep: Sweep,
    title: String,
    /// Points logged when the screen was last brought up to date.
    last_points: usize,
    last_phase: Phase,
    /// The model update while it runs.
    job: Option<UpdateJob>,
    /// The updated model's prediction, drawn beside the prior's.
    updated: Option<Prediction>,
    /// The Monte Carlo band while it runs.
    band_job: Option<mpsc::Receiver<BandResult>>,
}

impl SweepRun {
    /// A sweep of `setup`'s plan on a source of `kind`, `drive`n as the source allows
    /// (automatic where it takes the speed and the kicks: the simulator, a rig whose device
    /// does; guided otherwise), with the model's prediction when `setup` names a model.
    pub fn new(
        setup: &SweepSetup,
        profile: &Profile,
        kind: SourceKind,
        drive: Drive,
        sample_rate_hz: f64,
    ) -> (SweepRun, Option<String>) {
        let mut sweep = Sweep::new(setup.plan.clone(), profile, drive, sample_rate_hz);
        let mut problem = None;
        let mut title = format!("sweep on the {}, {}", kind_name(kind), profile.name);
        if let Some(model) = setup.model {
            sweep = sweep.with_p_method(sw::p_method(profile, model.aero));
            match sw::model_prediction(profile, model, &setup.plan) {
                Ok(m) => sweep.set_model_prediction(m),
                Err(e) => problem = Some(format!("no model prediction: {e}")),
            }
            title = format!("{title}; prediction: {}", model.aero.label());
        }
        let phase = sweep.phase();
        (
            SweepRun {
                sweep,
                title,
                last_points: 0,
                last_phase: phase,
                job: None,
                updated: None,
                band_job: None,
            },
            problem,
        )
    }

    pub fn procedure(&self) -> &Sweep {
        &self.sweep
    }

    pub fn push(&mut self, s: &Sample) {
        self.sweep.push(s);
    }

    /// An alarm of the source (a trip ends the point as diverged).
    pub fn alarm(&mut self, message: &str) {
        self.sweep.alarm(message);
    }

    /// After a poll: the analysis, the controls it needs and its messages to the recording,
    /// then the screen brought up to date.
    pub fn service(&mut self, acq: &mut Acquisition, state: &mut impl Host<SweepScreen>) {
        if let Err(e) = crate::session::procedure::service(acq, &mut self.sweep) {
            state.say(e.to_string());
        }
        self.poll_update(state);
        self.poll_band(state);
        self.sync(state);
    }

    /// Starts the Monte Carlo band ([`MC_BAND_SAMPLES`] draws of `profile`'s uncertainties,
    /// the sweep's prediction plan for `model`) on a thread of its own; its result is taken by
    /// [`SweepRun::poll_band`]. Refused without a model prediction to band.
    pub fn start_band(
        &mut self,
        profile: Profile,
        model: Option<ModelConfig>,
        state: &mut impl Host<SweepScreen>,
    ) {
        if self.band_job.is_some() {
            state.say("the Monte Carlo band is running: it comes on this screen".into());
            return;
        }
        let (Some(model), Some(_)) = (model, self.sweep.model_prediction()) else {
            self.band_refused("the sweep has no model prediction to band".into(), state);
            return;
        };
        let plan = sw::prediction_plan(model, self.sweep.plan());
        let spec = crate::analysis::monte_carlo::McSpec {
            n: MC_BAND_SAMPLES,
            seed: crate::analysis::monte_carlo::DEFAULT_SEED,
            coverage: crate::analysis::monte_carlo::DEFAULT_COVERAGE,
        };
        let (tx, rx) = mpsc::channel();
        let spawned = std::thread::Builder::new()
            .name("monte-carlo-band".into())
            .spawn(move || {
                let start = Instant::now();
                let result = crate::analysis::monte_carlo::monte_carlo(&profile, &plan, &spec)
                    .map(|(summary, _)| {
                        (
                            summary.envelope(),
                            BandView::MonteCarlo {
                                samples: summary.samples,
                                coverage: summary.coverage,
                                runs: summary.runs,
                                wall_s: start.elapsed().as_secs_f64(),
                            },
                        )
                    })
                    .map_err(|e| e.to_string());
                // The sweep's screen may be gone: then nobody waits for the result.
                let _ = tx.send(result);
            });
        match spawned {
            Ok(_) => self.band_job = Some(rx),
            Err(e) => self.band_refused(format!("cannot start it: {e}"), state),
        }
    }

    /// The Monte Carlo band is running.
    pub fn banding(&self) -> bool {
        self.band_job.is_some()
    }

    /// Takes the Monte Carlo band once it is there: drawn in place of the corners' (the
    /// recording's `model_prediction` message says it again, with the band); a refusal says
    /// why and keeps the band there was.
    pub fn poll_band(&mut self, state: &mut impl Host<SweepScreen>) {
        let Some(rx) = &self.band_job else { return };
        let result = match rx.try_recv() {
            Ok(r) => r,
            Err(mpsc::TryRecvError::Empty) => return,
            Err(mpsc::TryRecvError::Disconnected) => {
                Err("the study stopped without a result".into())
            }
        };
        self.band_job = None;
        let Some(mut m) = self.sweep.model_prediction().cloned() else {
            self.band_refused("the sweep has no model prediction to band".into(), state);
            return;
        };
        match result {
            Err(e) => self.band_refused(e, state),
            Ok((envelope, view)) => {
                m.envelope = Some(envelope);
                self.sweep.set_model_prediction(m);
                if let BandView::MonteCarlo {
                    samples,
                    coverage,
                    runs,
                    wall_s,
                } = &view
                {
                    state.say(format!(
                        "band: Monte Carlo, the central {:.0} % of {samples} draws of the \
                         profile's uncertainties ({runs} runs, {wall_s:.1} s)",
                        coverage * 100.0
                    ));
                }
                if let Some(w) = state.screen_mut() {
                    w.band = view;
                }
                state.changed();
            }
        }
    }

    fn band_refused(&mut self, reason: String, state: &mut impl Host<SweepScreen>) {
        state.say(format!(
            "no Monte Carlo band, the band stays as it was: {reason}"
        ));
        if let Some(w) = state.screen_mut()
            && matches!(w.band, BandView::Running { .. })
        {
            w.band = BandView::Corners;
        }
        state.changed();
    }

    /// Starts the model update from the points logged so far on a thread of its own (the
    /// screen already says it runs); its result is taken by [`SweepRun::poll_update`].
    pub fn start_update(&mut self, setup: UpdateSetup, state: &mut impl Host<SweepScreen>) {
        if self.job.is_some() {
            state.say("the model update is running: its result comes here".into());
            return;
        }
        let points = self.sweep.points().to_vec();
        let rows = self.sweep.speeds();
        let plan = self.sweep.plan().clone();
        let (prior, free, model) = (setup.prior.clone(), setup.free.clone(), setup.model);
        let (tx, rx) = mpsc::channel();
        let spawned = std::thread::Builder::new()
            .name("model-update".into())
            .spawn(move || {
                let start = Instant::now();
                let result = (|| {
                    let free = up::parse_free(&free, &prior).map_err(|e| e.to_string())?;
                    let data = up::data(&points, &rows);
                    let update =
                        up::fit(&prior, model, &plan, data, &free).map_err(|e| e.to_string())?;
                    let prediction = if update.accepted() {
                        sw::nominal_prediction(&update.profile, model, &plan)
                            .map_err(|e| e.to_string())
                    } else {
                        Err("refused".into())
                    };
                    Ok(UpdateResult {
                        update,
                        prediction,
                        wall_s: start.elapsed().as_secs_f64(),
                    })
                })();
                // The sweep's screen may be gone: then nobody waits for the result.
                let _ = tx.send(result);
            });
        self.updated = None;
        match spawned {
            Ok(_) => self.job = Some(UpdateJob { rx, setup }),
            Err(e) => self.refuse(format!("cannot start the update: {e}"), state),
        }
        self.sync(state);
    }

    /// The model update is running.
    pub fn updating(&self) -> bool {
        self.job.is_some()
    }

    /// Takes the update's result once it is there: a kept one is written (a new file, never
    /// over one) and its prediction drawn; a refusal says why.
    pub fn poll_update(&mut self, state: &mut impl Host<SweepScreen>) {
        let Some(job) = &self.job else { return };
        let result = match job.rx.try_recv() {
            Ok(r) => r,
            Err(mpsc::TryRecvError::Empty) => return,
            Err(mpsc::TryRecvError::Disconnected) => {
                Err("the update stopped without a result".into())
            }
        };
        let Some(job) = self.job.take() else { return };
        match result {
            Err(e) => self.refuse(e, state),
            Ok(f) => match f.update.refusal() {
                Some(why) => self.refuse(why, state),
                None => self.keep(f, &job.setup, state),
            },
        }
        self.sync(state);
    }

    fn refuse(&mut self, reason: String, state: &mut impl Host<SweepScreen>) {
        state.say(format!("model not updated, no profile written: {reason}"));
        if let Some(w) = state.screen_mut() {
            w.update = Some(UpdateView::Refused { reason });
        }
        state.changed();
    }

    fn keep(&mut self, f: UpdateResult, setup: &UpdateSetup, state: &mut impl Host<SweepScreen>) {
        let u = &f.update;
        let date = up::now_utc();
        let (dir, stem, sweep_name) = match &setup.recording {
            Some(r) => {
                let (dir, stem) = up::beside(r);
                (dir, stem, r.display().to_string())
            }
            None => (
                setup.dir.clone(),
                format!("sweep-{}", super::shared::today()),
                format!("run in the console on {date} (not recorded)"),
            ),
        };
        let written = up::profile_text(u, &setup.prior, &sweep_name, &date, &stem)
            .and_then(|text| up::write_new(&dir, &stem, &text))
            .map(|p| p.display().to_string())
            .map_err(|e| e.to_string());
        let summary = UpdateSummary {
            compared: u.data.points.len(),
            total: u.data.total,
            parameters: u
                .parameters
                .iter()
                .map(|p| (up::symbol(p.param), p.value, p.uncertainty, p.prior))
                .collect(),
            misfit_mm: (u.before.rms_amplitude_mm, u.after.rms_amplitude_mm),
            wrong: (u.before.outcomes_wrong, u.after.outcomes_wrong),
            written,
            no_curve: f.prediction.as_ref().err().cloned(),
            no_prior_prediction: !setup.has_prediction,
        };
        // The message names the file; the log has the values too.
        let mut msg = format!("model updated from {} points", summary.compared);
        match &summary.written {
            Ok(p) => msg.push_str(&format!(", profile written: {p}")),
            Err(e) => msg.push_str(&format!(", profile not written: {e}")),
        }
        if summary.no_prior_prediction {
            msg.push_str("; the sweep had no model prediction: the updated one is drawn alone");
        }
        if let Some(e) = &summary.no_curve {
            msg.push_str(&format!("; the updated prediction is not drawn: {e}"));
        }
        state.say(msg);
        state.note(format!(
            "model update: {}; RMS amplitude misfit {:.4} -> {:.4} mm, outcomes wrong {} -> {}",
            summary.parameters_text("+-"),
            summary.misfit_mm.0,
            summary.misfit_mm.1,
            summary.wrong.0,
            summary.wrong.1
        ));
        state.note(format!(
            "the model update took {:.1} s: {} iterations, {} runs",
            f.wall_s, u.iterations, u.forward_runs
        ));
        for w in &u.warnings {
            state.note(format!("model update: {}", w.message));
        }
        self.updated = f.prediction.ok();
        if let Some(w) = state.screen_mut() {
            w.update = Some(UpdateView::Done(summary));
        }
        state.changed();
    }

    /// An operator input; the procedure's refusal is shown.
    pub fn input(
        &mut self,
        input: Input,
        acq: &mut Acquisition,
        state: &mut impl Host<SweepScreen>,
    ) {
        match self.sweep.input(input) {
            Ok(()) => state.say(match input {
                Input::LogNow => "point logged by hand".into(),
                Input::Stop => "run stopped: the point is logged as diverged".into(),
                Input::Skip => "point skipped".into(),
                Input::Redo => "last point thrown away: it is done again".into(),
                Input::Pause => "sweep paused: p resumes".into(),
                Input::Resume => "sweep resumed".into(),
            }),
            Err(e) => state.say(e.to_string()),
        }
        if let Err(e) = crate::session::procedure::service(acq, &mut self.sweep) {
            state.say(e.to_string());
        }
        self.sync(state);
    }

    /// Writes the diagram (SVG) and the points (CSV) beside the recording (or in `dir` without
    /// one), never over a file; the screen says where.
    pub fn export(&mut self, acq: &Acquisition, state: &mut impl Host<SweepScreen>, dir: &Path) {
        let mut d = self.sweep.diagram();
        if let Some(p) = &self.updated {
            d.set_updated(p);
        }
        let svg = d.to_svg(&self.title);
        let csv = sw::points_csv(self.sweep.points());
        let result = export_beside(acq, state, dir, "sweep", &svg, &csv);
        if let Some(w) = state.screen_mut() {
            w.exported = Some(result);
        }
    }

    fn sync(&mut self, state: &mut impl Host<SweepScreen>) {
        let view = self.view();
        if view.points.len() > self.last_points
            && let Some(p) = view.points.last()
        {
            state.say(format!(
                "point {} logged at {:.2} m/s: {}",
                p.index + 1,
                p.speed_m_s,
                p.outcome.name()
            ));
        }
        if view.phase != self.last_phase && view.phase == Phase::Finished {
            state.say(format!(
                "sweep finished: {} points; e exports diagram and table, u updates the model",
                view.points.len()
            ));
        }
        self.last_points = view.points.len();
        self.last_phase = view.phase;
        if let Some(w) = state.screen_mut()
            && w.view != view
        {
            // a table scrolled back keeps its rows as points come (a redo may also take one)
            w.scroll = kept_scroll(w.scroll, w.view.points.len(), view.points.len());
            w.view = view;
            state.changed();
        }
    }

    fn view(&self) -> SweepView {
        let s = &self.sweep;
        let rows = s.speeds();
        let points = s.points().to_vec();
        let speeds_done = match (s.phase(), s.current()) {
            (Phase::Finished, _) => rows.len(),
            (_, Some((u, _))) => s
                .plan()
                .speeds_m_s
                .iter()
                .position(|x| *x == u)
                .unwrap_or(0),
            _ => 0,
        };
        SweepView {
            phase: s.phase(),
            drive: s.drive(),
            waiting_for: s.waiting_for(),
            prompt: s.prompt(),
            current: s.current(),
            bisection: s.current_is_bisection(),
            diagram: {
                let mut d = Diagram::new(&points, &rows, s.model_prediction(), s.current());
                if let Some(p) = &self.updated {
                    d.set_updated(p);
                }
                d
            },
            points,
            flutter: s.flutter().cloned(),
            speeds: rows.len(),
            speeds_done,
            has_prediction: s.model_prediction().is_some(),
            speed_range: s
                .plan()
                .speeds_m_s
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), u| {
                    (a.min(*u), b.max(*u))
                }),
        }
    }
}

fn kind_name(kind: SourceKind) -> &'static str {
    match kind {
        SourceKind::Sim => "simulator",
        SourceKind::Rig => "rig",
        SourceKind::Replay => "replay",
    }
}
