//! The console's gust prompt (`g` on the live screen): a harmonic gust from the PPDS typed as
//! `F A` (Hz, deg) or `off`, shown in the header, recorded, and read back on the sniffer's
//! trace (`c` to the second chart's sniffer channel). Snapshots of the prompt at 80x24 and
//! 120x40 on the seeded simulator with the virtual clock.

use flutterlab::analysis::lco::LcoAnalyzer;
use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Profile};
use flutterlab::session::SimSource;
use flutterlab::tui::app::{Config, Modal, parse_gust};
use flutterlab::tui::event_loop::{App, Headless, Step};
use ratatui::backend::TestBackend;
use ratatui::crossterm::event::KeyCode;

fn sim_console(w: u16, h: u16) -> Headless<TestBackend> {
    let profile = Profile::nata2();
    let model = ModelConfig::linear(AeroModel::new(AeroKind::Section62));
    let app = App::new(
        Config::default(),
        &profile,
        Box::new(SimSource::new(&profile, model)),
    )
    .with_analyzer(Box::new(LcoAnalyzer::new(
        &profile,
        profile.rig.sample_rate_hz,
    )))
    .recording_off("--no-record");
    Headless::new(app, TestBackend::new(w, h)).unwrap()
}

fn screen(h: &Headless<TestBackend>) -> String {
    format!("{}", h.backend())
}

fn key(c: char) -> Step {
    Step::Key(KeyCode::Char(c))
}

fn typed(first: char, text: &str) -> Vec<Step> {
    vec![
        key(first),
        Step::Type(text.into()),
        Step::Key(KeyCode::Enter),
    ]
}

#[test]
fn the_prompt_reads_frequency_and_amplitude_or_off() {
    let g = parse_gust("3 0.5").unwrap().unwrap();
    assert_eq!(g.freq_hz, 3.0);
    assert!((g.amp_rad.to_degrees() - 0.5).abs() < 1e-12);
    assert_eq!(parse_gust("2.5:1").unwrap().unwrap().freq_hz, 2.5);
    assert_eq!(parse_gust(" off ").unwrap(), None);
    assert_eq!(parse_gust("0").unwrap(), None);
    for (bad, says) in [
        (
            "12 1",
            "frequency 12 Hz: the PPDS makes above 0 up to 10 Hz",
        ),
        ("3 25", "amplitude 25 deg: the PPDS makes 0 to 20 deg"),
        ("3", "type the frequency in Hz and the amplitude in deg"),
        ("x 1", "frequency `x` is not a number"),
        ("0 1", "frequency 0 Hz"),
    ] {
        let e = parse_gust(bad).unwrap_err();
        assert!(e.contains(says), "{bad}: {e}");
    }
}

#[test]
fn g_opens_the_gust_prompt() {
    for (w, h) in [(80, 24), (120, 40)] {
        let mut c = sim_console(w, h);
        c.run(&typed('s', "10")).unwrap();
        c.run(&[Step::Wait(1.0), key('g'), Step::Type("3 0.5".into())])
            .unwrap();
        assert!(matches!(c.app.state.modal(), Some(Modal::Gust(_))));
        c.draw_now().unwrap();
        let s = screen(&c);
        insta::assert_snapshot!(format!("gust_prompt_{w}x{h}"), s);
        assert!(
            s.contains("Gust: F A (Hz deg), 1cos LEN_S A, step A, off"),
            "{s}"
        );
    }
}

#[test]
fn a_gust_is_set_shown_and_read_on_the_sniffer_trace() {
    let mut c = sim_console(80, 24);
    c.run(&typed('s', "10")).unwrap();
    c.run(&typed('g', "3 0.5")).unwrap();
    c.run(&[Step::Wait(4.0)]).unwrap();
    let s = screen(&c);
    assert!(s.contains("gust 3.00 Hz 0.50 deg"), "{s}");
    let g = c.app.state.gust.expect("the gust is on");
    assert_eq!(g.freq_hz, 3.0);
    // the sniffer's gust angle swings with the gust: its standard deviation is the sine's
    // (0.5 deg over root 2) with the sniffer's noise (through its slope) in quadrature
    let profile = Profile::nata2();
    let noise_deg =
        (profile.sensors.sniffer_noise_v / profile.sensors.sniffer_v_per_rad).to_degrees();
    let want = (0.5f64 * 0.5 / 2.0 + noise_deg * noise_deg).sqrt();
    let pts: Vec<f64> = c
        .app
        .state
        .shown_trace()
        .since(3.0)
        .map(|p| p.gust_rad.to_degrees())
        .collect();
    let n = pts.len() as f64;
    let mean = pts.iter().sum::<f64>() / n;
    let sd = (pts.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n).sqrt();
    assert!(
        (sd / want - 1.0).abs() < 0.1,
        "sniffer sd {sd} deg against {want} deg"
    );
    for _ in 0..6 {
        c.run(&[key('c')]).unwrap();
    }
    c.draw_now().unwrap();
    assert!(
        screen(&c).contains("gust angle (sniffer) (deg, auto)"),
        "{}",
        screen(&c)
    );
    // a bad entry is refused with the reason and changes nothing
    c.run(&typed('g', "12 1")).unwrap();
    let m = c.app.state.message.clone().unwrap_or_default();
    assert!(m.contains("gust not set: frequency 12 Hz"), "{m}");
    assert!(c.app.state.gust.is_some());
    // off
    c.run(&typed('g', "off")).unwrap();
    c.run(&[Step::Wait(0.5)]).unwrap();
    assert!(c.app.state.gust.is_none());
    assert!(!screen(&c).contains("gust 3.00 Hz"), "{}", screen(&c));
}

#[test]
fn the_simulator_takes_a_1_cos_and_a_step_gust_at_the_prompt() {
    // On the simulator the prompt also starts a gust of its own: `1cos LEN_S A` (a 1-cos
    // gust of LEN_S seconds) or `step A`; shown in the header, read on the sniffer's trace,
    // and refused with the reason when malformed.
    use flutterlab::tui::app::{GustEntry, parse_gust_entry};
    assert!(matches!(
        parse_gust_entry("3 0.5"),
        Ok(GustEntry::Ppds(Some(_)))
    ));
    assert_eq!(parse_gust_entry("off"), Ok(GustEntry::Ppds(None)));
    for (bad, want) in [
        ("1cos 0.5", "1cos LEN_S A"),
        ("1cos -1 2", "length -1 s"),
        ("step", "step A"),
        ("step 45", "amplitude 45 deg"),
        ("1cos x 2", "length `x` is not a number"),
    ] {
        let e = parse_gust_entry(bad).unwrap_err();
        assert!(e.contains(want), "{bad}: {e}");
    }
    let mut c = sim_console(80, 24);
    c.run(&typed('s', "10")).unwrap();
    c.run(&[Step::Wait(1.0)]).unwrap();
    c.run(&typed('g', "1cos 0.5 2")).unwrap();
    // the 1-cos peaks at its middle, 0.25 s on: the sniffer reads 2 deg there, with its noise
    // (0.01 V over 0.2 V/deg, 0.05 deg; the largest of some 200 samples near the peak within
    // about 4 sigma)
    c.run(&[Step::Wait(1.0)]).unwrap();
    let s = screen(&c);
    assert!(s.contains("gust 1-cos"), "{s}");
    assert!(c.app.state.gust.is_none() && c.app.state.sim_gust.is_some());
    let peak = c
        .app
        .state
        .shown_trace()
        .since(1.0)
        .map(|p| p.gust_rad.to_degrees())
        .fold(f64::MIN, f64::max);
    assert!((peak - 2.0).abs() < 0.25, "sniffer peak {peak} deg");
    c.run(&typed('g', "step 1")).unwrap();
    c.run(&[Step::Wait(1.0)]).unwrap();
    let t_end = c.app.state.shown_trace().since(0.0).last().unwrap().t_s;
    let held: Vec<f64> = c
        .app
        .state
        .shown_trace()
        .since(t_end - 0.5)
        .map(|p| p.gust_rad.to_degrees())
        .collect();
    let mean = held.iter().sum::<f64>() / held.len() as f64;
    assert!((mean - 1.0).abs() < 0.02, "step held at {mean} deg");
    assert!(screen(&c).contains("gust step"), "{}", screen(&c));
    c.run(&typed('g', "step 45")).unwrap();
    let m = c.app.state.message.clone().unwrap_or_default();
    assert!(m.contains("gust not set: amplitude 45 deg"), "{m}");
}
