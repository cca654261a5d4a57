//! The twin on the console (issue 25): `w` runs the model beside the simulator from the
//! measured state; its traces are drawn dotted over the measured ones, the panel gives the
//! residual; a simulator of another profile than the twin's raises the latched alarm, which
//! is recorded.

use flutterlab::analysis::lco::LcoAnalyzer;
use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Profile};
use flutterlab::session::SimSource;
use flutterlab::session::twin::TwinState;
use flutterlab::tui::app::Config;
use flutterlab::tui::event_loop::{App, Headless};
use ratatui::backend::TestBackend;
use ratatui::crossterm::event::KeyCode;

fn console(truth: &Profile, twin_profile: &Profile, w: u16, h: u16) -> Headless<TestBackend> {
    let model = ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62));
    // the console's profile is the twin's; the simulator runs `truth`
    let app = App::new(
        Config::default(),
        twin_profile,
        Box::new(SimSource::new(truth, model)),
    )
    .with_analyzer(Box::new(LcoAnalyzer::new(twin_profile, 1000.0)))
    .recording_off("test");
    Headless::new(app, TestBackend::new(w, h)).unwrap()
}

fn lco_at_13(c: &mut Headless<TestBackend>) {
    c.type_text("s13");
    c.key(KeyCode::Enter);
    c.wait(1.0).unwrap();
    c.key(KeyCode::Char('k'));
}

#[test]
fn w_runs_the_twin_beside_the_simulator_at_the_noise_level_at_80_and_120_columns() {
    let p = Profile::nata2();
    for (w, h) in [(80, 24), (120, 40)] {
        let mut c = console(&p, &p, w, h);
        let joined_late = w == 80;
        if joined_late {
            // joined mid-LCO: the twin starts from the state it finds
            lco_at_13(&mut c);
            c.wait(3.0).unwrap();
            c.key(KeyCode::Char('w'));
        } else {
            // on before the kick: the twin restarts from the measured state at the kick
            c.key(KeyCode::Char('w'));
            lco_at_13(&mut c);
        }
        c.wait(12.0).unwrap();
        let tw = c.app.state.twin.as_ref().expect("twin on");
        let st = tw.status.as_ref().expect("twin status");
        assert_eq!(st.state, TwinState::Running, "{st:?}");
        let cmp = st.comparison.expect("compared");
        assert!(cmp.cycles >= 5, "{cmp:?}");
        if joined_late {
            // measured here: 0.020 mm, 0.18 % of the motion
            assert!(cmp.residual_ratio < 0.01, "{cmp:?}");
        } else {
            // within one 5 um encoder count (measured: 4.7 um; offline, on a recording,
            // 1.4 um = the quantisation's 5 um / sqrt 12)
            assert!(cmp.residual_h_m < 5e-6, "{cmp:?}");
            assert!(cmp.phase_drift_deg.abs() < 0.1, "{cmp:?}");
        }
        assert!(st.alarm.is_none(), "{st:?}");
        assert!(!tw.trace.is_empty());
        let screen = format!("{}", c.backend());
        assert!(screen.contains("model dotted"), "{screen}");
        if w == 80 {
            assert!(screen.contains("twin res 0 %"), "{screen}");
        } else {
            assert!(screen.contains("res h      0.00"), "{screen}");
        }
        // w again: off
        c.key(KeyCode::Char('w'));
        c.wait(0.5).unwrap();
        assert!(c.app.state.twin.is_none());
        let screen = format!("{}", c.backend());
        assert!(!screen.contains("model dotted"), "{screen}");
    }
}

#[test]
fn a_rig_that_parts_from_its_profile_raises_the_latched_twin_alarm() {
    let table3 = Profile::nata2();
    let mut truth = Profile::nata2();
    truth.inertia.i_a_kg_m2 *= 1.15;
    truth.damping.coulomb_f_d_n *= 1.2;
    let mut c = console(&truth, &table3, 120, 40);
    c.key(KeyCode::Char('w'));
    // the twin restarts from the measured state at the kick
    lco_at_13(&mut c);
    c.wait(15.0).unwrap();
    let st = c.app.state.twin.as_ref().unwrap().status.clone().unwrap();
    let alarm = st
        .alarm
        .clone()
        .unwrap_or_else(|| panic!("alarm latched: {st:?}"));
    assert!(
        alarm.message.contains("no longer matches its profile"),
        "{}",
        alarm.message
    );
    let shown = c.app.state.alarm().expect("console alarm").0.text.clone();
    assert!(shown.contains("no longer matches its profile"), "{shown}");
    let screen = format!("{}", c.backend());
    assert!(screen.contains("PARTS: amplitude differs"), "{screen}");
}
