//! The model updated from the console's sweep (`u`, issue 25), driven headless: a short
//! simulated sweep run to its end on a rig whose friction and pitch inertia differ from the
//! console's profile (Table 3), `u`, the update on its own thread while the virtual clock
//! stands still, then the updated prediction dashed beside the prior's, the fitted values on
//! the screen, the profile written to a new file (and `-2` on a second run, the first left as
//! it was); before the end `u` says when it works; a refusal says why and writes nothing; a
//! sweep without a model prediction is updated all the same and says so.

use flutterlab::analysis::lco::LcoAnalyzer;
use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Profile};
use flutterlab::session::SimSource;
use flutterlab::session::sweep::{self as sw, Phase, SweepPlan};
use flutterlab::tui::app::Config;
use flutterlab::tui::event_loop::{App, Headless};
use flutterlab::tui::sweep::{SweepSetup, UpdateView};
use ratatui::backend::TestBackend;
use ratatui::crossterm::event::KeyCode;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The longest a test waits for an update, in real time.
const UPDATE_TIMEOUT: Duration = Duration::from_secs(900);

fn model() -> ModelConfig {
    ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62))
}

/// The rig: Table 3 with F_d +20 % and I_a -15 % (the console's profile is Table 3).
fn truth() -> Profile {
    let mut p = Profile::nata2();
    p.damping.coulomb_f_d_n *= 1.2;
    p.inertia.i_a_kg_m2 *= 0.85;
    p
}

/// A short plan: three speeds where the rig's LCOs are, two kicks, a short watch and a coarse
/// bisection.
fn short_plan() -> SweepPlan {
    let mut plan = SweepPlan::new(
        sw::parse_speeds("12:14:1").unwrap(),
        sw::parse_kicks("0.004,0.012").unwrap(),
    );
    plan.decision.watch_s = 2.0;
    plan.bisection.tolerance_m = 2e-3;
    plan.validate().unwrap();
    plan
}

/// The console on the simulated rig, in its sweep, exports and updated profiles to `dir`.
fn console(
    w: u16,
    h: u16,
    dir: &Path,
    with_model: bool,
    free: Option<&str>,
) -> Headless<TestBackend> {
    let prior = Profile::nata2();
    let app = App::new(
        Config::default(),
        &prior,
        Box::new(SimSource::new(&truth(), model()).with_seed(7)),
    )
    .with_analyzer(Box::new(LcoAnalyzer::new(&prior, prior.rig.sample_rate_hz)))
    .recording_off("--no-record")
    .with_sweep_setup(SweepSetup {
        plan: short_plan(),
        model: with_model.then(model),
        export_dir: dir.to_path_buf(),
    });
    let app = match free {
        Some(f) => app.with_update_free(f),
        None => app,
    };
    Headless::new(app.open_sweep(), TestBackend::new(w, h)).unwrap()
}

/// A new folder of a fixed-length name, relative to the package (the screen shows it, and
/// the snapshots are the same on every machine): `./.tui-update-XXXXXX`, removed with the
/// first of the pair.
fn out_dir() -> (tempfile::TempDir, PathBuf) {
    let d = tempfile::Builder::new()
        .prefix(".tui-update-")
        .tempdir_in(".")
        .unwrap();
    let rel = Path::new(".").join(d.path().file_name().unwrap());
    (d, rel)
}

fn screen(c: &Headless<TestBackend>) -> String {
    format!("{}", c.backend())
}

/// The screen with the folder's random name and today's date in fixed stand-ins.
fn normalised(c: &Headless<TestBackend>, dir: &Path) -> String {
    let d = dir.display().to_string();
    let name = dir.file_name().unwrap().to_string_lossy().to_string();
    let stand_in = format!(
        ".tui-update-{}",
        "X".repeat(name.len() - ".tui-update-".len())
    );
    screen(c)
        .replace(&d, &d.replace(&name, &stand_in))
        .replace(&today(), "YYYYMMDD")
}

/// Today's date as the console names files (`YYYYmmdd`).
fn today() -> String {
    flutterlab::tui::shared::today()
}

fn phase(c: &Headless<TestBackend>) -> Phase {
    c.app.sweep().expect("sweep open").phase()
}

fn message(c: &Headless<TestBackend>) -> String {
    c.app.state.message.clone().unwrap_or_default()
}

fn update_view(c: &Headless<TestBackend>) -> Option<UpdateView> {
    c.app.state.sweep().and_then(|w| w.update.clone())
}

/// Lets virtual time pass until `done` holds (checked every 0.1 s), at most `max_s`.
fn wait_until(
    c: &mut Headless<TestBackend>,
    max_s: f64,
    done: impl Fn(&Headless<TestBackend>) -> bool,
) {
    let t0 = c.now_s();
    while !done(c) {
        assert!(
            c.now_s() - t0 < max_s,
            "not done after {max_s} s: {:?}\n{}",
            phase(c),
            screen(c)
        );
        c.wait(0.1).unwrap();
    }
}

/// `u`, then the update waited for in real time (the virtual clock stands still); its wall
/// time, s.
fn update(c: &mut Headless<TestBackend>) -> f64 {
    c.key(KeyCode::Char('u'));
    let start = Instant::now();
    assert!(
        c.wait_background(UPDATE_TIMEOUT),
        "the update did not end within {UPDATE_TIMEOUT:?}"
    );
    let wall = start.elapsed().as_secs_f64();
    c.draw_now().unwrap();
    wall
}

fn updated_profiles(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    v.sort();
    v
}

#[test]
fn u_updates_the_model_from_the_ended_sweep_draws_it_and_writes_a_new_profile() {
    let (_keep, dir) = out_dir();
    let mut c = console(120, 40, dir.as_path(), true, None);
    // Before the end: u says when it works, and starts nothing.
    wait_until(&mut c, 300.0, |c| {
        !c.app.sweep().unwrap().points().is_empty()
    });
    c.key(KeyCode::Char('u'));
    assert_eq!(
        message(&c),
        "u: the model is updated when the sweep has ended"
    );
    assert!(update_view(&c).is_none() && !c.app.background_busy());
    c.draw_now().unwrap();
    assert!(!screen(&c).contains("u update"), "{}", screen(&c));
    wait_until(&mut c, 1500.0, |c| phase(c) == Phase::Finished);
    let points = c.app.sweep().unwrap().points().len();
    c.draw_now().unwrap();
    let s = screen(&c);
    assert!(
        s.contains("u update") && s.contains("u updates the model"),
        "{s}"
    );

    // u: it runs in the background, and says so; u again only says it runs.
    c.key(KeyCode::Char('u'));
    let start = Instant::now();
    assert!(c.app.background_busy());
    c.draw_now().unwrap();
    let s = screen(&c);
    let running = format!("updating the model from {points} points...");
    assert!(s.contains(&running), "{s}");
    c.key(KeyCode::Char('u'));
    assert!(
        message(&c).contains("the model update is running"),
        "{}",
        message(&c)
    );
    let t_before = c.now_s();
    assert!(
        c.wait_background(UPDATE_TIMEOUT),
        "the update did not end within {UPDATE_TIMEOUT:?}"
    );
    let wall = start.elapsed().as_secs_f64();
    eprintln!("the model update from {points} points took {wall:.1} s");
    assert_eq!(c.now_s(), t_before, "the virtual clock stood still");
    c.draw_now().unwrap();

    // What it found, on the screen and in the message.
    let Some(UpdateView::Done(sum)) = update_view(&c) else {
        panic!("not updated: {:?}\n{}", update_view(&c), screen(&c));
    };
    let keys: Vec<&str> = sum.parameters.iter().map(|p| p.0.as_str()).collect();
    assert_eq!(keys, ["F_d", "I_a"]);
    for (sym, v, sd, prior) in &sum.parameters {
        assert!(
            v.is_finite() && *sd > 0.0 && *prior > 0.0,
            "{sym} {v} {sd} {prior}"
        );
    }
    // The rig's friction is 20 % above the prior: the update moves F_d up.
    assert!(sum.parameters[0].1 > sum.parameters[0].3, "{sum:?}");
    assert!(sum.misfit_mm.1 <= sum.misfit_mm.0, "{sum:?}");
    let first = format!("sweep-{}.updated.toml", today());
    let written = sum.written.clone().expect("written");
    assert_eq!(Path::new(&written), dir.as_path().join(&first));
    let s = screen(&c);
    for want in [
        "updated ╌╌",
        "F_d ",
        "I_a ",
        "± ",
        "(prior ",
        "misfit ",
        "mm",
        "outcomes",
    ] {
        assert!(s.contains(want), "{want:?} missing:\n{s}");
    }
    assert!(s.contains(&first), "{s}");
    let msg = message(&c);
    assert!(
        msg.starts_with("model updated from") && msg.ends_with(&written),
        "{msg}"
    );
    // The updated prediction is drawn beside the prior's.
    let d = &c.app.state.sweep().unwrap().view.diagram;
    assert!(!d.updated_stable.is_empty() && !d.predicted_stable.is_empty());
    assert_ne!(d.updated_stable, d.predicted_stable);
    // The profile reads back, with the fitted values and their provenance.
    let text = std::fs::read_to_string(dir.as_path().join(&first)).unwrap();
    let p = Profile::from_toml_str(&text, &first).expect("reads back");
    assert_eq!(p.damping.coulomb_f_d_n, sum.parameters[0].1);
    assert!(p.provenance["damping.coulomb_f_d_n"].contains("not recorded"));
    insta::assert_snapshot!("updated_120x40", normalised(&c, dir.as_path()));
    c.resize(80, 24);
    c.draw_now().unwrap();
    let s = screen(&c);
    assert!(s.contains("u update") && s.contains("updated"), "{s}");
    insta::assert_snapshot!("updated_80x24", normalised(&c, dir.as_path()));

    // A second update: the next free name, the first file left as it was.
    update(&mut c);
    let mut both = vec![first.clone(), format!("sweep-{}.updated-2.toml", today())];
    both.sort();
    assert_eq!(updated_profiles(dir.as_path()), both);
    assert_eq!(
        std::fs::read_to_string(dir.as_path().join(&first)).unwrap(),
        text
    );
    assert!(message(&c).contains("updated-2.toml"), "{}", message(&c));
}

/// A sweep paused once `n` points are logged (it has ended: `u` works).
fn paused_with_points(c: &mut Headless<TestBackend>, n: usize) {
    wait_until(c, 600.0, |c| c.app.sweep().unwrap().points().len() >= n);
    c.key(KeyCode::Char('p'));
    assert_eq!(phase(c), Phase::Paused);
}

#[test]
fn a_refused_update_says_why_and_draws_and_writes_nothing() {
    let (_keep, dir) = out_dir();
    // Under Coulomb damping no point depends on the viscous plunge damping ratio.
    let mut c = console(80, 24, dir.as_path(), true, Some("damping.zeta_h"));
    paused_with_points(&mut c, 4);
    update(&mut c);
    let Some(UpdateView::Refused { reason }) = update_view(&c) else {
        panic!("not refused: {:?}", update_view(&c));
    };
    assert!(reason.contains("no point depends on zeta_h"), "{reason}");
    let s = screen(&c);
    assert!(s.contains("model not updated"), "{s}");
    assert!(
        message(&c).contains("no point depends on zeta_h"),
        "{}",
        message(&c)
    );
    assert!(
        c.app
            .state
            .sweep()
            .unwrap()
            .view
            .diagram
            .updated_stable
            .is_empty()
    );
    assert!(updated_profiles(dir.as_path()).is_empty());
}

#[test]
fn without_a_model_prediction_the_update_runs_and_says_so() {
    let (_keep, dir) = out_dir();
    let mut c = console(120, 40, dir.as_path(), false, Some("damping.coulomb_f_d_n"));
    paused_with_points(&mut c, 4);
    update(&mut c);
    let Some(UpdateView::Done(sum)) = update_view(&c) else {
        panic!("not updated: {:?}\n{}", update_view(&c), screen(&c));
    };
    assert!(sum.no_prior_prediction);
    assert!(
        message(&c).contains("no model prediction"),
        "{}",
        message(&c)
    );
    let d = &c.app.state.sweep().unwrap().view.diagram;
    assert!(d.predicted_stable.is_empty());
    assert_eq!(updated_profiles(dir.as_path()).len(), 1);
}

#[test]
fn a_recorded_sweep_gets_its_updated_profile_beside_the_recording() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec.mcap");
    let prior = Profile::nata2();
    let (p, prof) = (rec.clone(), prior.clone());
    let app = App::new(
        Config::default(),
        &prior,
        Box::new(SimSource::new(&truth(), model()).with_seed(7)),
    )
    .with_analyzer(Box::new(LcoAnalyzer::new(&prior, prior.rig.sample_rate_hz)))
    .with_recorder(
        Box::new(move |src: &str| {
            flutterlab::record::Recorder::create(&p, &prof, src)
                .map(|r| Box::new(r) as Box<dyn flutterlab::session::RecordSink>)
        }),
        true,
    )
    .with_sweep_setup(SweepSetup {
        plan: short_plan(),
        model: Some(model()),
        export_dir: dir.path().join("elsewhere"),
    })
    .with_update_free("damping.coulomb_f_d_n");
    let mut c = Headless::new(app.open_sweep(), TestBackend::new(120, 40)).unwrap();
    paused_with_points(&mut c, 4);
    update(&mut c);
    let Some(UpdateView::Done(sum)) = update_view(&c) else {
        panic!("not updated: {:?}\n{}", update_view(&c), screen(&c));
    };
    let beside = dir.path().join("rec.updated.toml");
    assert_eq!(sum.written, Ok(beside.display().to_string()));
    let text = std::fs::read_to_string(&beside).unwrap();
    let p = Profile::from_toml_str(&text, "rec.updated.toml").expect("reads back");
    assert!(
        p.provenance["damping.coulomb_f_d_n"].contains("rec.mcap"),
        "{:?}",
        p.provenance
    );
    assert!(!dir.path().join("elsewhere").exists());
    c.app.finish();
}

#[test]
fn the_help_lists_u_on_the_sweep_screen() {
    let (_keep, dir) = out_dir();
    let mut c = console(80, 24, dir.as_path(), true, None);
    c.wait(0.2).unwrap();
    c.key(KeyCode::Char('?'));
    c.draw_now().unwrap();
    let s = screen(&c);
    assert!(s.contains("u  update the model from the points"), "{s}");
    // The second column keeps its words (the help's first column is no wider for `u`).
    assert!(s.contains("End  table: newest"), "{s}");
}
