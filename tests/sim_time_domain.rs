//! Time-domain behaviour of the chapter 8 model (PHYSICS.md "Time-domain behaviour": model 5
//! "section-6.2", cam stiffness, Coulomb F_d = 2 N, profiles/nata2.toml).
//!
//! "Amplitude" is half the peak-to-peak plunge over the last 5 s of the run.

use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Profile};
use flutterlab::sim::RigSim;

const RUN_S: f64 = 30.0;

struct Run {
    /// Half peak-to-peak of h over the last 5 s, m.
    amplitude: f64,
    /// The same over the 5 s before that, m.
    amplitude_before: f64,
    /// Largest |h| seen, m.
    peak: f64,
    /// Ended with the carriage stuck.
    at_rest: bool,
}

fn run(model: ModelConfig, u: f64, h0: f64, limit: Option<f64>) -> Run {
    let p = Profile::nata2();
    let mut rig = RigSim::new(&p, model);
    rig.set_speed(u).expect("speed in range");
    rig.kick_plunge(h0).expect("start within the stops");
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut lo0, mut hi0) = (f64::INFINITY, f64::NEG_INFINITY);
    let mut peak: f64 = 0.0;
    let n = (RUN_S / rig.sample_period_s()).round() as u64;
    for _ in 0..n {
        let t = rig.advance();
        peak = peak.max(t.h_m.abs());
        if limit.is_some_and(|l| peak > l) {
            break;
        }
        if t.t_s > RUN_S - 5.0 {
            lo = lo.min(t.h_m);
            hi = hi.max(t.h_m);
        } else if t.t_s > RUN_S - 10.0 {
            lo0 = lo0.min(t.h_m);
            hi0 = hi0.max(t.h_m);
        }
    }
    Run {
        amplitude: 0.5 * (hi - lo),
        amplitude_before: 0.5 * (hi0 - lo0),
        peak,
        at_rest: rig.truth().sticking,
    }
}

fn chapter8() -> ModelConfig {
    ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62))
}

fn nonlinear(u: f64, h0: f64) -> Run {
    run(chapter8(), u, h0, None)
}

fn assert_decays(u: f64, h0: f64) {
    let r = nonlinear(u, h0);
    assert!(
        r.at_rest && r.amplitude < 1e-9,
        "U {u} m/s, h0 {h0} m: expected decay, amplitude {} m",
        r.amplitude
    );
}

/// Returns the LCO amplitude after checking it is steady and well above the start's decay.
fn assert_lco(u: f64, h0: f64) -> f64 {
    let r = nonlinear(u, h0);
    assert!(
        r.amplitude > 2e-3 && !r.at_rest,
        "U {u} m/s, h0 {h0} m: expected an LCO, amplitude {} m",
        r.amplitude
    );
    let drift = (r.amplitude - r.amplitude_before).abs() / r.amplitude;
    assert!(
        drift < 1e-3,
        "U {u} m/s, h0 {h0} m: amplitude still drifting by {drift}"
    );
    r.amplitude
}

#[test]
fn at_13_m_s_the_outcome_depends_on_the_start() {
    // Fig 39: h0 = 4 mm decays, h0 = 5 mm goes to an LCO.
    assert_decays(13.0, 0.004);
    assert_lco(13.0, 0.005);
}

#[test]
fn at_11_m_s_small_starts_decay_and_large_ones_reach_about_10_mm() {
    // Fig 53: starts below about 5 mm decay; larger ones reach an LCO of about 10 mm.
    assert_decays(11.0, 0.005);
    let a = assert_lco(11.0, 0.010);
    assert!((0.006..0.012).contains(&a), "LCO amplitude {a} m at 11 m/s");
}

#[test]
fn at_10_m_s_every_start_decays() {
    // Fig 38: 10 m/s, h0 = 5 mm decays in about a second; below LCO onset (9.5-11 m/s for
    // F_d 1.5-2.5 N, Fig 55) larger starts decay too.
    for h0 in [0.002, 0.005, 0.010, 0.015, 0.020] {
        assert_decays(10.0, h0);
    }
}

#[test]
fn lco_amplitude_is_independent_of_the_start_and_grows_with_speed() {
    // Figs 51, 53: independent of the start, growing about linearly with U.
    let speeds = [12.0, 13.0, 14.0];
    let mut amps = Vec::new();
    for u in speeds {
        let a = assert_lco(u, 0.010);
        let b = assert_lco(u, 0.020);
        assert!((a - b).abs() < 1e-3 * a, "U {u}: {a} vs {b}");
        amps.push(a);
    }
    assert!(amps[0] < amps[1] && amps[1] < amps[2], "{amps:?}");
    let (d1, d2) = (amps[1] - amps[0], amps[2] - amps[1]);
    assert!(
        (d1 - d2).abs() < 0.3 * d1,
        "not about linear in U: {amps:?}"
    );
}

#[test]
fn linear_viscous_model_diverges_from_every_start_at_13_m_s() {
    // Fig 40: linear stiffness and viscous damping: no LCO, divergent flutter above the flutter
    // speed (about 10.4-10.45 m/s in the time domain, Fig 49), independent of the start.
    let p = Profile::nata2();
    let limit = p.limits.plunge_alarm_m;
    for h0 in [0.001, 0.005, 0.020] {
        let r = run(
            ModelConfig::linear(AeroModel::new(AeroKind::Section62)),
            13.0,
            h0,
            Some(limit),
        );
        assert!(
            r.peak > limit,
            "h0 {h0}: peak {} m within {limit} m",
            r.peak
        );
    }
    // Below the flutter speed the same model decays.
    let r = run(
        ModelConfig::linear(AeroModel::new(AeroKind::Section62)),
        9.0,
        0.01,
        Some(limit),
    );
    assert!(r.amplitude < 1e-4, "9 m/s: amplitude {}", r.amplitude);
}
