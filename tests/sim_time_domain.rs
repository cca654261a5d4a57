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
    // "about 10 mm" in the document; the independent integrator's 8.544 mm (PHYSICS.md, from
    // 30 mm; the amplitude does not depend on the start) within 0.5 %.
    assert!(
        (a - 0.008544).abs() < 0.005 * 0.008544,
        "LCO amplitude {a} m at 11 m/s, independent integrator 0.008544 m"
    );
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

/// PHYSICS.md's reference run: 60 s from h0 = 30 mm, half peak-to-peak of h (and alpha) over
/// the last 5 s; returns (plunge amplitude m, pitch amplitude rad).
fn reference_lco(u: f64) -> (f64, f64) {
    const RUN: f64 = 60.0;
    let p = Profile::nata2();
    let mut rig = RigSim::new(&p, chapter8());
    rig.set_speed(u).unwrap();
    rig.kick_plunge(0.030).unwrap();
    let (mut hl, mut hh) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut al, mut ah) = (f64::INFINITY, f64::NEG_INFINITY);
    let n = (RUN / rig.sample_period_s()).round() as u64;
    for _ in 0..n {
        let t = rig.advance();
        if t.t_s >= RUN - 5.0 {
            hl = hl.min(t.h_m);
            hh = hh.max(t.h_m);
            al = al.min(t.alpha_rad);
            ah = ah.max(t.alpha_rad);
        }
    }
    assert_eq!(rig.trips(), 0, "U {u}: the rig tripped: {:?}", rig.trip());
    (0.5 * (hh - hl), 0.5 * (ah - al))
}

#[test]
fn lco_amplitudes_match_the_independent_integrator() {
    // PHYSICS.md, "Independent integrator (exact stick-slip, 60 s from h0 = 30 mm, half
    // peak-to-peak of h over the last 5 s): LCO plunge amplitude 8.544 mm at 11 m/s, 16.130 mm
    // at 13, 27.974 mm at 16, 45.674 mm at 20 m/s; pitch 0.1128 rad at 13 m/s." Within 0.5 %.
    for (u, want_mm) in [
        (11.0, 8.544),
        (13.0, 16.130),
        (16.0, 27.974),
        (20.0, 45.674),
    ] {
        let (h, alpha) = reference_lco(u);
        let got_mm = h * 1e3;
        assert!(
            (got_mm - want_mm).abs() < 0.005 * want_mm,
            "U {u} m/s: plunge LCO amplitude {got_mm:.4} mm, independent integrator {want_mm} mm"
        );
        if u == 13.0 {
            assert!(
                (alpha - 0.1128).abs() < 0.005 * 0.1128,
                "U 13 m/s: pitch LCO amplitude {alpha:.5} rad, independent integrator 0.1128 rad"
            );
        }
    }
}

/// Linear stiffness, viscous damping, section-6.2 from h0 = 5 mm: the largest |h| over
/// [10, 15) s and over [35, 40) s (after the damped mode has died out).
fn linear_envelopes(u: f64) -> (f64, f64) {
    let p = Profile::nata2();
    let mut rig = RigSim::new(&p, ModelConfig::linear(AeroModel::new(AeroKind::Section62)));
    rig.set_speed(u).unwrap();
    rig.kick_plunge(0.005).unwrap();
    let (mut early, mut late) = (0.0f64, 0.0f64);
    let n = (40.0 / rig.sample_period_s()).round() as u64;
    for _ in 0..n {
        let t = rig.advance();
        if (10.0..15.0).contains(&t.t_s) {
            early = early.max(t.h_m.abs());
        } else if t.t_s >= 35.0 {
            late = late.max(t.h_m.abs());
        }
    }
    assert_eq!(rig.trips(), 0, "U {u}: {:?}", rig.trip());
    (early, late)
}

#[test]
fn linear_time_domain_boundary_is_the_p_method_flutter_speed() {
    // PHYSICS.md: "Linear stiffness and viscous damping: no LCO, divergent flutter above the
    // flutter speed"; the time-domain boundary of the linearised section-6.2 model must agree
    // with its p-method flutter speed within 0.5 %: a decay 0.5 % below, growth 0.5 % above.
    // (The document's Fig 49 puts its boundary at about 10.4-10.45 m/s, 4 % below its
    // equations' value; that is not what is tested here.)
    use flutterlab::model::flutter::{SpeedRange, analyze};
    let p = Profile::nata2();
    let a = analyze(
        &p,
        AeroModel::new(AeroKind::Section62),
        &SpeedRange::new(0.1, 30.0, 0.05).unwrap(),
    )
    .unwrap();
    let uf = a.flutter.expect("section-6.2 flutters").flutter_speed;
    let (e_lo, l_lo) = linear_envelopes(uf * 0.995);
    let (e_hi, l_hi) = linear_envelopes(uf * 1.005);
    assert!(
        l_lo < 0.9 * e_lo,
        "0.5 % below U_F = {uf} m/s: envelope {e_lo} m at 10-15 s, {l_lo} m at 35-40 s"
    );
    assert!(
        l_hi > 1.1 * e_hi,
        "0.5 % above U_F = {uf} m/s: envelope {e_hi} m at 10-15 s, {l_hi} m at 35-40 s"
    );
}
