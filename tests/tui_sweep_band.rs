//! The console sweep screen's band by Monte Carlo (`M`, issue 25), driven headless: the study
//! runs on its own thread while the virtual clock stands still, the legend says so, and the
//! band drawn is exactly the one `analysis::monte_carlo` gives for the sweep's prediction plan
//! (what `flutterlab predict --monte-carlo 200` gives on those speeds and starts); without a
//! model prediction `M` says why and starts nothing.

use flutterlab::analysis::lco::LcoAnalyzer;
use flutterlab::analysis::monte_carlo::{self as mc, McSpec};
use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Profile};
use flutterlab::session::SimSource;
use flutterlab::session::sweep::{self as sw, SweepPlan};
use flutterlab::tui::app::Config;
use flutterlab::tui::event_loop::{App, Headless};
use flutterlab::tui::sweep::{BandView, MC_BAND_SAMPLES, SweepSetup};
use ratatui::backend::TestBackend;
use ratatui::crossterm::event::KeyCode;
use std::time::Duration;

fn model() -> ModelConfig {
    ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62))
}

/// Three speeds about the onset, two kicks.
fn plan() -> SweepPlan {
    let plan = SweepPlan::new(
        sw::parse_speeds("11:13:1").unwrap(),
        sw::parse_kicks("0.004,0.012").unwrap(),
    );
    plan.validate().unwrap();
    plan
}

fn console(w: u16, h: u16, with_model: bool) -> Headless<TestBackend> {
    let p = Profile::nata2();
    let app = App::new(
        Config::default(),
        &p,
        Box::new(SimSource::new(&p, model()).with_seed(3)),
    )
    .with_analyzer(Box::new(LcoAnalyzer::new(&p, p.rig.sample_rate_hz)))
    .recording_off("--no-record")
    .with_sweep_setup(SweepSetup {
        plan: plan(),
        model: with_model.then(model),
        export_dir: std::env::temp_dir(),
    });
    Headless::new(app.open_sweep(), TestBackend::new(w, h)).unwrap()
}

fn screen(c: &Headless<TestBackend>) -> String {
    format!("{}", c.backend())
}

fn message(c: &Headless<TestBackend>) -> String {
    c.app.state.message.clone().unwrap_or_default()
}

fn band(c: &Headless<TestBackend>) -> BandView {
    c.app.state.sweep().unwrap().band.clone()
}

#[test]
fn m_draws_the_monte_carlo_band_of_the_sweeps_prediction_plan() {
    let mut c = console(120, 40, true);
    c.draw_now().unwrap();
    let corners = c
        .app
        .sweep()
        .unwrap()
        .model_prediction()
        .expect("a prediction")
        .envelope
        .clone()
        .expect("Table 3's [uncertainty] gives the corner band");
    assert!(screen(&c).contains("band"), "{}", screen(&c));

    c.key(KeyCode::Char('M'));
    assert!(c.app.background_busy());
    assert_eq!(
        band(&c),
        BandView::Running {
            samples: MC_BAND_SAMPLES
        }
    );
    c.draw_now().unwrap();
    assert!(screen(&c).contains("band (MC...)"), "{}", screen(&c));
    c.key(KeyCode::Char('M'));
    assert!(
        message(&c).contains("the Monte Carlo band is running"),
        "{}",
        message(&c)
    );
    assert!(c.wait_background(Duration::from_secs(900)));
    c.draw_now().unwrap();
    let s = screen(&c);
    assert!(s.contains("MC band"), "{s}");
    assert!(
        message(&c).starts_with("band: Monte Carlo"),
        "{}",
        message(&c)
    );
    let BandView::MonteCarlo { samples, runs, .. } = band(&c) else {
        panic!("{:?}", band(&c))
    };
    assert_eq!(samples, MC_BAND_SAMPLES);
    assert!(runs >= 6 * MC_BAND_SAMPLES as u64, "{runs} runs");

    // The band drawn is the study's, on the sweep's own prediction plan.
    let drawn = c
        .app
        .sweep()
        .unwrap()
        .model_prediction()
        .unwrap()
        .envelope
        .clone()
        .unwrap();
    let (summary, _) = mc::monte_carlo(
        &Profile::nata2(),
        &sw::prediction_plan(model(), &plan()),
        &McSpec {
            n: MC_BAND_SAMPLES,
            seed: mc::DEFAULT_SEED,
            coverage: mc::DEFAULT_COVERAGE,
        },
    )
    .unwrap();
    assert_eq!(drawn, summary.envelope());
    assert_ne!(drawn, corners, "the Monte Carlo band is the corners' again");
    // Each interval is ordered and finite; some speed has a stable amplitude interval.
    let mut stable = 0;
    for s in &drawn.speeds {
        for (lo, hi) in [s.stable_amplitude_m, s.unstable_boundary_m]
            .into_iter()
            .flatten()
        {
            assert!(lo.is_finite() && hi.is_finite() && lo <= hi, "{s:?}");
        }
        stable += usize::from(s.stable_amplitude_m.is_some());
    }
    assert!(stable > 0, "{drawn:?}");

    // 80x24: the legend still names it, in short.
    c.resize(80, 24);
    c.draw_now().unwrap();
    assert!(
        screen(&c).contains("model stable unstable MC"),
        "{}",
        screen(&c)
    );
}

#[test]
fn m_without_a_model_prediction_says_why_and_starts_nothing() {
    let mut c = console(80, 24, false);
    c.key(KeyCode::Char('M'));
    assert!(!c.app.background_busy());
    assert!(
        message(&c).contains("no model prediction to band"),
        "{}",
        message(&c)
    );
    assert_eq!(band(&c), BandView::Corners);
}
