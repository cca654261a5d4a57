//! The identification wizard in the console, driven headless: snapshots of its screens at
//! 80x24 and 120x40 (seeded simulator, virtual clock, scripted keys: deterministic), and its
//! keys.

use flutterlab::analysis::lco::LcoAnalyzer;
use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Profile};
use flutterlab::session::SimSource;
use flutterlab::session::identify::{Phase, Step as IdStep};
use flutterlab::tui::app::Config;
use flutterlab::tui::event_loop::{App, Headless, Step};
use ratatui::backend::TestBackend;
use ratatui::crossterm::event::KeyCode;

const SIZES: [(u16, u16); 2] = [(80, 24), (120, 40)];

fn sim_app(profile: &Profile) -> App {
    let model = ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62));
    App::new(
        Config::default(),
        profile,
        Box::new(SimSource::new(profile, model)),
    )
    .with_analyzer(Box::new(LcoAnalyzer::new(
        profile,
        profile.rig.sample_rate_hz,
    )))
    .recording_off("--no-record")
}

/// The console started in the wizard (`console --identify`).
fn wizard(w: u16, h: u16) -> Headless<TestBackend> {
    let profile = Profile::nata2();
    let app = sim_app(&profile)
        .with_profile_output("profiles", "nata2")
        .open_identify();
    Headless::new(app, TestBackend::new(w, h)).unwrap()
}

fn screen(h: &Headless<TestBackend>) -> String {
    format!("{}", h.backend())
}

fn phase(c: &Headless<TestBackend>) -> Phase {
    c.app.identification().expect("wizard open").phase().clone()
}

fn step(c: &Headless<TestBackend>) -> IdStep {
    c.app.identification().expect("wizard open").step()
}

/// Lets time pass until `done` holds (checked every 0.1 s), at most `max_s`.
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

/// Key presses, one a character (`\n` is Enter).
fn keys(k: &str) -> Vec<Step> {
    k.chars()
        .map(|ch| {
            Step::Key(match ch {
                '\n' => KeyCode::Enter,
                ' ' => KeyCode::Char(' '),
                c => KeyCode::Char(c),
            })
        })
        .collect()
}

/// The whole session by the rehearsal's hand (`a` at each step, Enter at each result), the
/// mass typed as the scale shows it.
fn rehearse_all(c: &mut Headless<TestBackend>) {
    for _ in 0..7 {
        if step(c) == IdStep::PlungeMass {
            // The prompt is open: the operator types what the scale shows.
            c.run(&[Step::Type("10.25".into()), Step::Key(KeyCode::Enter)])
                .unwrap();
        } else {
            c.run(&keys("a")).unwrap();
        }
        wait_until(c, 200.0, |c| phase(c) == Phase::Result);
        c.run(&keys("\n")).unwrap();
    }
    assert_eq!(phase(c), Phase::Summary, "{}", screen(c));
}

/// Runs a scenario at both sizes and snapshots each final screen as `<name>_<w>x<h>`.
fn scenario(name: &str, script: impl Fn(&mut Headless<TestBackend>)) -> Vec<Headless<TestBackend>> {
    SIZES
        .iter()
        .map(|&(w, h)| {
            let mut c = wizard(w, h);
            script(&mut c);
            c.draw_now().unwrap();
            insta::assert_snapshot!(format!("{name}_{w}x{h}"), screen(&c));
            c
        })
        .collect()
}

#[test]
fn a_step_waiting_for_its_lock() {
    // Step 1 wants pitch locked; the simulator starts with both axes free.
    for c in scenario("waiting_pitch_lock", |c| c.wait(1.5).unwrap()) {
        let s = screen(&c);
        assert_eq!(phase(&c), Phase::Checking);
        assert!(
            s.contains("Step 1/7") && s.contains("waiting for the checks"),
            "{s}"
        );
        assert!(s.contains("NO pitch lock not engaged"), "{s}");
        assert!(
            s.contains("ok tunnel off") && s.contains("ok plunge free"),
            "{s}"
        );
        assert!(
            s.contains("plunge h (mm)") && s.contains("balance F_y (N, raw)"),
            "{s}"
        );
    }
}

#[test]
fn a_static_step_in_progress_with_holds_captured() {
    // Step 3 by hand: pitch locked, then held at 3, 6 and 9 mm down, 2 s each.
    let holds = |c: &mut Headless<TestBackend>| {
        c.run(&keys("ssL")).unwrap();
        wait_until(c, 10.0, |c| phase(c) == Phase::Collecting);
        for _ in 0..3 {
            c.run(&keys("]]]")).unwrap();
            c.wait(2.0).unwrap();
        }
    };
    for c in scenario("plunge_static_holds", holds) {
        let s = screen(&c);
        assert_eq!(step(&c), IdStep::PlungeStatic);
        assert!(s.contains("holds captured: 3 (3 reached"), "{s}");
        let progress = &c.app.state.wizard().unwrap().view.progress;
        assert!(
            progress[0].starts_with("holds captured: 3 (3 reached moving down, 0 moving up)"),
            "{progress:?}"
        );
        assert!(s.contains("hand: plunge held at 9 mm"), "{s}");
        assert!(s.contains("balance F_y (N, tared)"), "{s}");
        let (axis, target) = c.app.state.wizard().unwrap().hand.expect("held");
        assert_eq!(axis, flutterlab::model::Axis::Plunge);
        assert!((target - 9e-3).abs() < 1e-12, "{target}");
        let h = c.app.state.display.trace.last().unwrap().h_m;
        assert!((h - 9e-3).abs() < 1e-4, "held at {h}");
    }
}

#[test]
fn a_pitch_decay_released_too_far_is_refused_with_the_reason() {
    // Step 5 by hand: plunge locked, twisted to 0.1 rad (ten steps) and let go: beyond the
    // cam's small-amplitude range.
    let refused = |c: &mut Headless<TestBackend>| {
        c.run(&keys("ssssl")).unwrap();
        assert_eq!(step(c), IdStep::PitchDecay);
        wait_until(c, 10.0, |c| phase(c) == Phase::Collecting);
        c.run(&keys("]]]]]]]]]]")).unwrap();
        c.wait(2.0).unwrap();
        c.run(&keys(" ")).unwrap();
        wait_until(c, 60.0, |c| matches!(phase(c), Phase::Refused { .. }));
    };
    for c in scenario("pitch_decay_refused", refused) {
        let s = screen(&c);
        assert!(s.contains("REFUSED"), "{s}");
        assert!(s.contains("too large: released from 0.1"), "{s}");
        assert!(s.contains("r redoes the step"), "{s}");
        assert_eq!(c.app.state.wizard().unwrap().hand, None);
    }
}

#[test]
fn a_steps_result_with_its_fit() {
    // Step 3 by the rehearsal's hand: the holds both ways, then F_y against h with the fit.
    let result = |c: &mut Headless<TestBackend>| {
        c.run(&keys("ssa")).unwrap();
        wait_until(c, 80.0, |c| phase(c) == Phase::Result);
    };
    for c in scenario("plunge_static_result", result) {
        let s = screen(&c);
        assert!(s.contains("k_h [N/m] = "), "{s}");
        assert!(
            s.contains("F_y [N] against h [mm]") && s.contains("h [mm]"),
            "{s}"
        );
        assert!(s.contains("Enter accepts and goes to step 4"), "{s}");
        // The rehearsal did this step only.
        assert!(!c.app.state.wizard().unwrap().rehearsing);
    }
}

#[test]
fn the_summary() {
    let mut c = wizard(120, 40);
    rehearse_all(&mut c);
    c.wait(0.5).unwrap();
    for (w, h) in [(120, 40), (80, 24)] {
        c.resize(w, h);
        c.draw_now().unwrap();
        insta::assert_snapshot!(format!("summary_{w}x{h}"), screen(&c));
        let s = screen(&c);
        assert!(s.contains("7 of 7 steps accepted"), "{s}");
        for name in [
            "m_w [kg]",
            "k_a_lin [N m/rad]",
            "cam k4 [N m]",
            "F_d [N]",
            "m_h [kg]",
        ] {
            assert!(s.contains(name), "summary lacks {name}:\n{s}");
        }
        assert!(s.contains("flutter speed (p-method): identified "), "{s}");
        assert!(
            s.contains("w writes profiles/nata2-identified-<date>.toml"),
            "{s}"
        );
    }
    let v = &c.app.state.wizard().unwrap().view;
    let sum = v.summary.as_ref().unwrap();
    assert_eq!(sum.rows.len(), 14);
    assert!(sum.flutter_now.is_some() && sum.flutter_new.is_some());
    let rows = sum.rows.clone();
    let first = v.warnings[0].clone();
    // Issue 21: the table's value and sd with the digits the sd supports (format_pm's rule),
    // and the warnings whole (wrapped), not cut with "...".
    for (w, h) in [(120, 40), (80, 24)] {
        c.resize(w, h);
        c.draw_now().unwrap();
        let s = screen(&c);
        for r in &rows {
            let pm = flutterlab::analysis::uncertain::format_pm(r.value, r.uncertainty);
            let (value, sd) = pm.split_once(" +- ").unwrap();
            let line = s
                .lines()
                .find(|l| l.contains(&format!(" {value} ")))
                .unwrap_or_else(|| panic!("{} {pm} not on the screen:\n{s}", r.key));
            assert!(line.contains(&format!(" {sd} ")), "{pm}: {line}");
        }
        for l in s.lines().filter(|l| l.contains("warning")) {
            assert!(!l.trim_end_matches(['"', ' ']).ends_with("..."), "{l}\n{s}");
        }
        if w == 120 {
            // Room for them: the first warning whole, its end on the screen.
            let tail: Vec<&str> = first.split_whitespace().rev().take(3).collect();
            let tail: Vec<&str> = tail.into_iter().rev().collect();
            assert!(
                s.contains(&tail.join(" ")),
                "the first warning's end ({first}) not on the screen:\n{s}"
            );
        } else {
            // No room for a whole one: they are counted and the log has them.
            assert!(s.contains("... and 2 more warnings (h: the log)"), "{s}");
        }
    }
}

// The wizard's keys.

#[test]
fn the_help_lists_the_wizards_keys() {
    use flutterlab::session::SourceKind;
    use flutterlab::tui::app::ScreenKind;
    let mut c = wizard(80, 24);
    c.run(&[Step::Wait(0.5), Step::Key(KeyCode::Char('?'))])
        .unwrap();
    insta::assert_snapshot!("wizard_help_80x24", screen(&c));
    let s = screen(&c);
    for b in flutterlab::tui::keymap::bindings_for(ScreenKind::Identify, SourceKind::Sim) {
        assert!(s.contains(b.help), "help lacks `{}`:\n{s}", b.help);
    }
    assert!(s.contains("hand steps: 1 mm plunge, 0.01 rad pitch"), "{s}");
}

fn wizard_of(c: &Headless<TestBackend>) -> &flutterlab::tui::app::IdentifyScreen {
    c.app.state.wizard().expect("the wizard is on screen")
}

fn message(c: &Headless<TestBackend>) -> String {
    c.app.state.message.clone().unwrap_or_default()
}

#[test]
fn i_opens_the_wizard_and_esc_leaves_asking_once_a_step_has_data() {
    let profile = Profile::nata2();
    let mut c = Headless::new(sim_app(&profile), TestBackend::new(80, 24)).unwrap();
    c.wait(0.5).unwrap();
    assert!(c.app.state.wizard().is_none());
    c.run(&keys("i")).unwrap();
    assert_eq!(step(&c), IdStep::PlungeInertia);
    let s = screen(&c);
    assert!(s.contains("Step 1/7") && s.contains("Enter ok"), "{s}");
    // Nothing done yet: Esc leaves at once.
    c.run(&[Step::Key(KeyCode::Esc)]).unwrap();
    assert!(c.app.state.wizard().is_none() && c.app.identification().is_none());
    assert!(
        screen(&c).contains("plunge h (mm"),
        "the live screen is back"
    );
    // A step with data: Esc asks; any other key stays, y leaves.
    c.run(&keys("iL")).unwrap();
    wait_until(&mut c, 10.0, |c| phase(c) == Phase::Collecting);
    c.run(&keys("]]]]]]]]]]")).unwrap();
    c.wait(1.0).unwrap();
    c.run(&[Step::Key(KeyCode::Esc)]).unwrap();
    assert_eq!(
        c.app.state.modal(),
        Some(&flutterlab::tui::app::Modal::ConfirmLeave)
    );
    assert!(
        screen(&c).contains("Leave the identification?"),
        "{}",
        screen(&c)
    );
    c.run(&keys("n")).unwrap();
    assert_eq!(c.app.state.modal(), None);
    assert_eq!(phase(&c), Phase::Collecting, "still identifying");
    c.run(&[Step::Key(KeyCode::Esc)]).unwrap();
    c.run(&keys("y")).unwrap();
    assert!(c.app.state.wizard().is_none());
    // The hand let go of the wing with the wizard: it rings down and stops near rest (the
    // bearings' friction holds it within F_d/k_h, 0.8 mm).
    c.wait(6.0).unwrap();
    let h = c.app.state.display.trace.last().unwrap().h_m;
    assert!(h.abs() < 1e-3, "h {h}");
}

#[test]
fn i_on_a_replay_says_why_not() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("r.mcap");
    let profile = Profile::nata2();
    {
        let p = path.clone();
        let prof = profile.clone();
        let app = sim_app(&profile).with_recorder(
            Box::new(move |src: &str| {
                flutterlab::record::Recorder::create(&p, &prof, src)
                    .map(|r| Box::new(r) as Box<dyn flutterlab::session::RecordSink>)
            }),
            true,
        );
        let mut c = Headless::new(app, TestBackend::new(80, 24)).unwrap();
        c.wait(1.0).unwrap();
        c.app.finish();
    }
    let replay = flutterlab::session::ReplaySource::open(&path).unwrap();
    let app = App::new(Config::default(), &profile, Box::new(replay)).recording_off("replay");
    let mut c = Headless::new(app, TestBackend::new(80, 24)).unwrap();
    c.run(&keys("i")).unwrap();
    assert!(c.app.state.wizard().is_none());
    let m = message(&c);
    assert!(
        m.contains("needs a live source") && m.contains("identify --from"),
        "{m}"
    );
    // The help says so too.
    c.run(&keys("?")).unwrap();
    assert!(screen(&c).contains("identify: live only"), "{}", screen(&c));
}

#[test]
fn enter_fits_now_r_redoes_and_s_skips() {
    let mut c = wizard(80, 24);
    c.wait(1.5).unwrap();
    c.run(&keys("\n")).unwrap();
    assert!(
        message(&c).contains("waiting for the preconditions: pitch lock"),
        "{}",
        message(&c)
    );
    c.run(&keys("L")).unwrap();
    wait_until(&mut c, 10.0, |c| phase(c) == Phase::Collecting);
    c.wait(1.0).unwrap();
    // Enter while recording: the procedure fits now; with no release there is nothing to
    // fit, and it says why.
    c.run(&keys("\n")).unwrap();
    let Phase::Refused { reason } = phase(&c) else {
        panic!("{:?}", phase(&c))
    };
    assert!(screen(&c).contains("REFUSED"), "{}", screen(&c));
    assert!(!reason.is_empty());
    // r: the step again, its data dropped.
    c.run(&keys("r")).unwrap();
    assert!(
        matches!(phase(&c), Phase::Checking | Phase::Taring { .. }),
        "{:?}",
        phase(&c)
    );
    assert_eq!(c.app.identification().unwrap().collected_s(), 0.0);
    assert_eq!(step(&c), IdStep::PlungeInertia);
    // s: the next step, this one's values stay the profile's.
    c.run(&keys("s")).unwrap();
    assert_eq!(step(&c), IdStep::PitchInertia);
    assert!(message(&c).contains("skipped"), "{}", message(&c));
    c.draw_now().unwrap();
    assert!(screen(&c).contains("Step 2/7"), "{}", screen(&c));
}

#[test]
fn the_mass_prompt_takes_kg_and_shows_the_procedures_error() {
    use flutterlab::tui::app::Modal;
    let mut c = wizard(80, 24);
    c.run(&keys("ssssss")).unwrap();
    assert_eq!(phase(&c), Phase::Typing);
    // The prompt opens by itself.
    assert!(matches!(
        c.app.state.modal(),
        Some(Modal::Mass { error: None, .. })
    ));
    c.run(&[Step::Type("3".into()), Step::Key(KeyCode::Enter)])
        .unwrap();
    let Some(Modal::Mass { error: Some(e), .. }) = c.app.state.modal() else {
        panic!("{:?}", c.app.state.modal())
    };
    assert!(
        e.contains("refused: the plunging mass includes the wing"),
        "{e}"
    );
    assert!(screen(&c).contains("includes the wing"), "{}", screen(&c));
    assert_eq!(phase(&c), Phase::Typing);
    // Letters are not taken; a malformed number is refused in the prompt.
    c.run(&[Step::Type("x1..2".into()), Step::Key(KeyCode::Enter)])
        .unwrap();
    let Some(Modal::Mass {
        error: Some(e),
        text,
    }) = c.app.state.modal()
    else {
        panic!("{:?}", c.app.state.modal())
    };
    assert!(e.contains("`1..2` is not a number"), "{e}");
    assert_eq!(text, "1..2");
    // Esc closes it; Enter opens it again.
    c.run(&[Step::Key(KeyCode::Esc)]).unwrap();
    assert_eq!(c.app.state.modal(), None);
    assert!(message(&c).contains("no mass typed"), "{}", message(&c));
    c.run(&keys("\n")).unwrap();
    assert!(matches!(c.app.state.modal(), Some(Modal::Mass { .. })));
    c.run(&[Step::Type("10.4".into()), Step::Key(KeyCode::Enter)])
        .unwrap();
    assert_eq!(phase(&c), Phase::Result);
    assert_eq!(c.app.state.modal(), None);
    assert!(
        screen(&c).contains("m_h [kg] = 10.4000 +- 0.0050"),
        "{}",
        screen(&c)
    );
    c.run(&keys("\n")).unwrap();
    assert_eq!(phase(&c), Phase::Summary);
}

#[test]
fn hand_keys_hold_step_by_step_and_let_go() {
    let mut c = wizard(80, 24);
    c.run(&keys("ssL")).unwrap();
    wait_until(&mut c, 10.0, |c| phase(c) == Phase::Collecting);
    c.run(&keys("]]]")).unwrap();
    c.wait(1.0).unwrap();
    let h = |c: &Headless<TestBackend>| c.app.state.display.trace.last().unwrap().h_m;
    assert!((h(&c) - 3e-3).abs() < 1e-4, "{}", h(&c));
    c.run(&keys("[")).unwrap();
    c.wait(1.0).unwrap();
    assert!((h(&c) - 2e-3).abs() < 1e-4, "{}", h(&c));
    assert!(
        message(&c).contains("hand: plunge held at 2 mm"),
        "{}",
        message(&c)
    );
    c.run(&keys(" ")).unwrap();
    assert_eq!(wizard_of(&c).hand, None);
    assert_eq!(message(&c), "hand: let go");
    // The rehearsal's hand, and the operator's taking over from it.
    c.run(&keys("a")).unwrap();
    assert!(wizard_of(&c).rehearsing);
    c.wait(1.0).unwrap();
    c.run(&keys("]")).unwrap();
    assert!(!wizard_of(&c).rehearsing);
    assert!(wizard_of(&c).hand.is_some());
}

#[test]
fn w_writes_a_new_profile_and_a_second_w_does_not_overwrite_it() {
    let dir = tempfile::tempdir().unwrap();
    let rec_path = dir.path().join("session.mcap");
    let profiles = dir.path().join("profiles");
    let profile = Profile::nata2();
    let p = rec_path.clone();
    let prof = profile.clone();
    let app = sim_app(&profile)
        .with_recorder(
            Box::new(move |src: &str| {
                flutterlab::record::Recorder::create(&p, &prof, src)
                    .map(|r| Box::new(r) as Box<dyn flutterlab::session::RecordSink>)
            }),
            true,
        )
        .with_profile_output(&profiles, "nata2")
        .open_identify();
    let mut c = Headless::new(app, TestBackend::new(80, 24)).unwrap();
    // w is a key of the summary only.
    c.run(&keys("w")).unwrap();
    assert!(!profiles.exists());
    // Step 3 by the rehearsal, the others skipped, the mass typed.
    c.run(&keys("ssa")).unwrap();
    wait_until(&mut c, 80.0, |c| phase(c) == Phase::Result);
    c.run(&keys("\nsss")).unwrap();
    c.run(&[Step::Type("10.25".into()), Step::Key(KeyCode::Enter)])
        .unwrap();
    c.run(&keys("\n")).unwrap();
    assert_eq!(phase(&c), Phase::Summary);
    // r and s are the steps' keys: the finished session keeps its results.
    c.run(&keys("rs")).unwrap();
    assert_eq!(phase(&c), Phase::Summary);
    c.run(&keys("w")).unwrap();
    let first = match &wizard_of(&c).written {
        Some(Ok(p)) => std::path::PathBuf::from(p),
        w => panic!("{w:?}"),
    };
    let name = first.file_name().unwrap().to_str().unwrap().to_string();
    assert!(first.starts_with(&profiles), "{}", first.display());
    assert!(
        name.starts_with("nata2-identified-20")
            && name.len() == "nata2-identified-20261216.toml".len(),
        "{name}"
    );
    assert!(screen(&c).contains("written: "), "{}", screen(&c));
    let text = std::fs::read_to_string(&first).unwrap();
    let written = Profile::from_toml_str(&text, &name).unwrap();
    assert_eq!(written.inertia.m_h_kg, 10.25);
    assert!((written.stiffness.k_h_n_m - 2641.8).abs() < 1.0);
    assert!(written.uncertainty.contains_key("stiffness.k_h_n_m"));
    let prov = &written.provenance["stiffness.k_h_n_m"];
    assert!(
        prov.contains("session.mcap") && prov.contains("step plunge_static"),
        "{prov}"
    );
    assert!(prov.contains(" s; "), "the step's times: {prov}");
    assert!(written.provenance["inertia.m_h_kg"].contains("plunge_mass"));
    // Skipped steps keep the profile's values.
    assert_eq!(written.inertia.m_w_kg, profile.inertia.m_w_kg);
    // Again: a new file beside it, the first untouched.
    c.run(&keys("w")).unwrap();
    let second = match &wizard_of(&c).written {
        Some(Ok(p)) => std::path::PathBuf::from(p),
        w => panic!("{w:?}"),
    };
    assert_eq!(
        second.file_name().unwrap().to_str().unwrap(),
        name.replace(".toml", "-2.toml")
    );
    assert_eq!(std::fs::read_to_string(&first).unwrap(), text);
    // Written: Esc leaves without asking.
    c.run(&[Step::Key(KeyCode::Esc)]).unwrap();
    assert!(c.app.state.wizard().is_none());
    c.app.finish();
    // The recording holds the session: `flutterlab identify --from` refits it.
    let rec = flutterlab::record::Recording::open(&rec_path).unwrap();
    let (steps, mass) = flutterlab::session::identify::recorded_session(&rec).unwrap();
    assert_eq!(
        steps.iter().map(|(s, _)| *s).collect::<Vec<_>>(),
        vec![IdStep::PlungeStatic]
    );
    assert_eq!(mass.map(|m| m.value), Some(10.25));
}

#[test]
fn a_profile_is_never_written_over_an_existing_file() {
    let dir = tempfile::tempdir().unwrap();
    let date = "20261216";
    for n in ["", "-2"] {
        std::fs::write(
            dir.path().join(format!("nata2-identified-{date}{n}.toml")),
            "x",
        )
        .unwrap();
    }
    let p = flutterlab::tui::wizard::write_new_profile(dir.path(), "nata2", date, "new").unwrap();
    assert_eq!(p.file_name().unwrap(), "nata2-identified-20261216-3.toml");
    assert_eq!(
        std::fs::read_to_string(dir.path().join("nata2-identified-20261216.toml")).unwrap(),
        "x"
    );
    assert_eq!(std::fs::read_to_string(p).unwrap(), "new");
    // A folder that cannot be made is an error naming it.
    let file = dir.path().join("plain-file");
    std::fs::write(&file, "").unwrap();
    let e = flutterlab::tui::wizard::write_new_profile(&file.join("sub"), "nata2", date, "new")
        .unwrap_err();
    assert!(e.contains("cannot create the folder"), "{e}");
}

#[test]
fn rig_names_for_the_profile_file() {
    use flutterlab::tui::wizard::{rig_from_name, rig_from_path};
    use std::path::Path;
    assert_eq!(
        rig_from_path(Path::new("profiles/nata2.toml")).as_deref(),
        Some("nata2")
    );
    assert_eq!(
        rig_from_path(Path::new("profiles/nata2-identified-20261216-2.toml")).as_deref(),
        Some("nata2")
    );
    assert_eq!(rig_from_name("NATA II (Table 3)"), "nata-ii");
}

#[test]
fn console_identify_starts_in_the_wizard() {
    use flutterlab::cli::console::{ConsoleArgs, build_app};
    let dir = tempfile::tempdir().unwrap();
    let args = ConsoleArgs {
        identify: true,
        no_record: true,
        logs: dir.path().join("logs"),
        ..ConsoleArgs::default()
    };
    let app = build_app(&args).unwrap();
    assert!(app.state.wizard().is_some() && app.identification().is_some());
    let w = app.state.wizard().unwrap();
    assert_eq!(w.target, "profiles/nata2-identified-<date>.toml");
}

#[test]
fn the_wizard_lays_out_down_to_the_smallest_terminal_in_ascii() {
    let profile = Profile::nata2();
    let model = ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62));
    let app = App::new(
        Config {
            ascii: true,
            ..Config::default()
        },
        &profile,
        Box::new(SimSource::new(&profile, model)),
    )
    .recording_off("--no-record")
    .with_profile_output("profiles", "nata2")
    .open_identify();
    let mut c = Headless::new(app, TestBackend::new(60, 16)).unwrap();
    let check = |c: &mut Headless<TestBackend>, want: &str| {
        c.draw_now().unwrap();
        let s = screen(c);
        assert!(s.is_ascii(), "non-ASCII: {s}");
        assert!(s.contains(want), "{want}:\n{s}");
    };
    c.wait(1.5).unwrap();
    check(&mut c, "Step 1/7");
    c.run(&keys("ssa")).unwrap();
    wait_until(&mut c, 80.0, |c| phase(c) == Phase::Result);
    check(&mut c, "k_h [N/m]");
    c.run(&keys("\nsss")).unwrap();
    c.run(&[Step::Type("10.25".into()), Step::Key(KeyCode::Enter)])
        .unwrap();
    check(&mut c, "m_h [kg] = 10.25");
    c.run(&keys("\n")).unwrap();
    check(&mut c, "Identification summary");
    // Smaller still: the app's own notice, as on every screen.
    c.resize(50, 12);
    check(&mut c, "Terminal too small");
}

#[test]
fn the_mass_prompt_takes_a_decimal_comma() {
    use flutterlab::tui::app::Modal;
    // Issue 21: `10,25` was read as 1025 (the comma dropped as it was typed).
    let mut c = wizard(80, 24);
    c.run(&keys("ssssss")).unwrap();
    assert_eq!(phase(&c), Phase::Typing);
    c.run(&[Step::Type("1,000.5".into()), Step::Key(KeyCode::Enter)])
        .unwrap();
    let Some(Modal::Mass { error: Some(e), .. }) = c.app.state.modal() else {
        panic!("{:?}", c.app.state.modal())
    };
    assert!(
        e.contains("one decimal separator, a point or a comma"),
        "{e}"
    );
    c.run(&[Step::Key(KeyCode::Esc)]).unwrap();
    c.run(&keys("\n")).unwrap();
    c.run(&[Step::Type("10,25".into()), Step::Key(KeyCode::Enter)])
        .unwrap();
    assert_eq!(phase(&c), Phase::Result);
    let Some(flutterlab::session::identify::StepResult::PlungeMass { m_h }) =
        c.app.identification().unwrap().result(IdStep::PlungeMass)
    else {
        panic!("no mass")
    };
    assert_eq!(m_h.value, 10.25);
}

#[test]
fn hand_keys_before_the_step_records_say_so_and_a_twist_is_one_log_entry() {
    let mut c = wizard(80, 24);
    // Step 2 waits for its plunge lock: a hand key moves nothing and says why.
    c.run(&keys("s")).unwrap();
    c.wait(1.5).unwrap();
    assert_eq!(phase(&c), Phase::Checking);
    c.run(&keys("]")).unwrap();
    assert!(
        message(&c).starts_with("hand not moved: the step is not recording yet (waiting for: "),
        "{}",
        message(&c)
    );
    assert_eq!(wizard_of(&c).hand, None);
    c.run(&keys("l")).unwrap();
    wait_until(&mut c, 10.0, |c| phase(c) == Phase::Collecting);
    let hand_entries = |c: &Headless<TestBackend>| {
        c.app
            .state
            .log
            .iter()
            .filter(|e| e.text.starts_with("hand: pitch held at"))
            .count()
    };
    c.run(&keys("]]]]]]]]]]")).unwrap();
    assert_eq!(hand_entries(&c), 1);
    assert!(
        message(&c).contains("hand: pitch held at 0.10 rad"),
        "{}",
        message(&c)
    );
    c.run(&keys(" ")).unwrap();
    c.wait(0.5).unwrap();
    c.run(&keys("[[")).unwrap();
    assert_eq!(
        hand_entries(&c),
        2,
        "a new twist after a let-go is a new entry"
    );
}
