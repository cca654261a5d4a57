//! Gusts (docs/PHYSICS.md, "Gust"): the gust lift models' states against their analytic
//! responses, the simulated steady response against the linearised model's frequency response,
//! the response peak of Fig 46, and the gust as a time-driven input of the simulator (smooth,
//! no restart per sample, nothing changed without one).

use flutterlab::analysis::gust::{
    self as g, ResponsePoint, SimPlan, linear_response, peak_frequency, simulated_response,
};
use flutterlab::model::gust::{EQ87_SPEED_M_S, GustFilter, eq87_response, eq87_step, kussner_psi};
use flutterlab::model::{
    AeroKind, AeroModel, Gust, GustHistory, GustLength, GustModel, ModelConfig, Profile, System,
};
use flutterlab::sim::integrator::Tolerances;
use flutterlab::sim::{RigSim, Truth};
use std::f64::consts::PI;

const B: f64 = 0.149;

/// The rig locked in plunge and pitch at `u`, its gust lift model `gust`, tight tolerances.
fn locked(gust: GustModel, u: f64) -> RigSim {
    let p = Profile::nata2();
    let model = ModelConfig::linear(AeroModel::new(AeroKind::Section62)).with_gust(gust);
    let mut rig = RigSim::new(&p, model).with_tolerances(Tolerances {
        rtol: 1e-11,
        atol: 1e-14,
        max_step_s: 0.01,
    });
    rig.set_speed(u).unwrap();
    rig.lock_plunge(true);
    rig.lock_pitch(true);
    rig
}

/// The quasi-steady gust lift per radian at `u` for the default profile: CLa*rho*U^2*b*s.
fn q_lift(u: f64) -> f64 {
    5.45 * 1.225 * u * u * 0.149 * 1.206
}

#[test]
fn kussner_states_reproduce_the_sears_sparks_function() {
    // A sharp-edged gust on the locked wing: the lift, relative to the quasi-steady lift of the
    // same angle, is psi(s) with s = U t / b.
    let u = 10.0;
    let amp = 1f64.to_radians();
    let mut rig = locked(GustModel::Kussner, u);
    rig.set_gust_input(&Gust::Step { amp_rad: amp }).unwrap();
    let idx = rig.system().gust_state_index().expect("Kussner has states");
    let t0 = rig.time_s();
    let (mut worst_state, mut worst_lift) = (0.0f64, 0.0f64);
    // 80 semichords: past the slow lag's settling.
    while rig.time_s() < t0 + 80.0 * B / u {
        let tr = rig.advance();
        let s = u * (tr.t_s - t0) / B;
        let x = rig.state();
        // The effective gust angle C z of the states (kept scaled, KUSSNER_STATE_SCALE).
        let inp = flutterlab::model::Inputs {
            speed: u,
            gust_rad: amp,
            ..Default::default()
        };
        let psi = rig.system().effective_gust(&x[..idx + 2], &inp) / amp;
        worst_state = worst_state.max((psi - kussner_psi(s)).abs());
        // Locked, the balance reads the lift: F_y = -L.
        let lift = -tr.fy_n / (q_lift(u) * amp);
        worst_lift = worst_lift.max((lift - kussner_psi(s)).abs());
    }
    eprintln!("Kussner: states within {worst_state:e}, lift within {worst_lift:e} of psi(s)");
    assert!(worst_state < 1e-3, "states: {worst_state:e}");
    assert!(worst_lift < 1e-3, "lift: {worst_lift:e}");
    // The pin is 1e-3; the states do far better.
    assert!(worst_state < 1e-8, "states: {worst_state:e}");
}

#[test]
fn eq87_states_reproduce_its_step_response_and_fig_44() {
    // Eq 87 reads as lift in N for a gust angle in degrees at 10 m/s: a one-degree step on the
    // locked wing at 10 m/s gives eq 87's step response in N.
    let u = EQ87_SPEED_M_S;
    let mut rig = locked(GustModel::Eq87, u);
    rig.set_gust_input(&Gust::Step {
        amp_rad: 1f64.to_radians(),
    })
    .unwrap();
    let t0 = rig.time_s();
    let mut worst = 0.0f64;
    let mut trace = Vec::new();
    while rig.time_s() < t0 + 100.0 * B / u {
        let tr = rig.advance();
        let s = u * (tr.t_s - t0) / B;
        let lift = -tr.fy_n;
        worst = worst.max((lift - eq87_step(s)).abs());
        trace.push((s, lift));
    }
    eprintln!("eq 87 step response within {worst:e} N");
    assert!(worst < 1e-6, "step response off by {worst:e} N");
    // Fig 44: the lift dips first (the wrong way), comes back through zero after about 5
    // semichords and settles after about 40.
    let fin = 0.03611 / 0.1092;
    let (s_min, l_min) = trace
        .iter()
        .copied()
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap();
    assert!(
        l_min < -0.4 * fin && (1.0..2.5).contains(&s_min),
        "dip {l_min} N at s = {s_min}"
    );
    let zero = trace
        .iter()
        .find(|(s, l)| *s > s_min && *l > 0.0)
        .unwrap()
        .0;
    assert!(
        (5.0..8.0).contains(&zero),
        "back through zero at s = {zero}"
    );
    let settled = trace
        .iter()
        .rev()
        .find(|(_, l)| (l - fin).abs() > 0.05 * fin)
        .unwrap()
        .0;
    assert!(
        (35.0..45.0).contains(&settled),
        "within 5 % from s = {settled}"
    );
}

#[test]
fn eq87_states_reproduce_its_frequency_response() {
    // The states' transfer function, C (ik - A)^-1 B, is eq 87's (scaled to an angle), and so
    // is what the simulated locked wing does under a harmonic gust at 10 m/s.
    let q_u2 = 5.45 * 1.225 * 0.149 * 1.206;
    let filter: GustFilter = GustModel::Eq87.filter(q_u2).unwrap();
    let scale = 180.0 / PI / (q_u2 * EQ87_SPEED_M_S * EQ87_SPEED_M_S);
    for k in [0.0, 0.01, 0.05, 0.1, 0.3, 0.6, 1.0, 3.0] {
        let (r, i) = filter.response(k);
        let (er, ei) = eq87_response(k);
        let err = ((r / scale - er).powi(2) + (i / scale - ei).powi(2)).sqrt();
        assert!(err < 1e-12, "k {k}: {err:e}");
    }
    // The linearised system's lift response with both axes locked is not a state-matrix case
    // (the state matrix has the axes free), so check the simulator: the lift's first harmonic
    // over whole periods after the transient, against eq 87 at k = omega b / U.
    let u = EQ87_SPEED_M_S;
    for f in [0.5, 1.5, 3.0, 4.5] {
        let mut rig = locked(GustModel::Eq87, u);
        let amp = 1f64.to_radians();
        rig.set_gust_input(&Gust::Harmonic {
            freq_hz: f,
            amp_rad: amp,
            phase_rad: 0.0,
        })
        .unwrap();
        // The slow pole, 0.0902 U/b = 6.05 /s, decays by e^-30 in 5 s.
        rig.run(5.0, |_| {});
        let w = 2.0 * PI * f;
        let n = (20.0 / f / rig.sample_period_s()).round() as usize;
        let (mut t, mut y) = (Vec::new(), Vec::new());
        for _ in 0..n {
            let tr = rig.advance();
            t.push(tr.t_s);
            y.push(-tr.fy_n);
        }
        let (pr, qr) = first_harmonic(&t, &y, w);
        // Lift per degree: p + i q.
        let (er, ei) = eq87_response(w * B / u);
        let err = ((pr - er).powi(2) + (qr - ei).powi(2)).sqrt();
        eprintln!("eq 87 at {f} Hz: within {err:e} N/deg");
        assert!(
            err < 1e-6,
            "{f} Hz: ({pr}, {qr}) vs ({er}, {ei}): {err:e} N/deg"
        );
    }
}

/// Least-squares `y = c + p sin(w t) + q cos(w t)`: `(p, q)`.
fn first_harmonic(t: &[f64], y: &[f64], w: f64) -> (f64, f64) {
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    let mut r = nalgebra::Vector3::<f64>::zeros();
    for (&ti, &yi) in t.iter().zip(y) {
        let v = nalgebra::Vector3::new(1.0, (w * ti).sin(), (w * ti).cos());
        m += v * v.transpose();
        r += v * yi;
    }
    let s = m.lu().solve(&r).unwrap();
    (s[1], s[2])
}

fn freqs(from: f64, to: f64, step: f64) -> Vec<f64> {
    let n = ((to - from) / step).round() as usize;
    (0..=n).map(|i| from + i as f64 * step).collect()
}

fn phase_diff_deg(a: nalgebra::Complex<f64>, b: nalgebra::Complex<f64>) -> f64 {
    (a / b).arg().to_degrees().abs()
}

#[test]
fn the_simulated_steady_response_is_the_linear_frequency_response() {
    // Linear stiffness, viscous damping, a small harmonic gust (0.1 deg): the simulated
    // steady response equals the frequency response of the linearised model from its state
    // matrices, to 0.5 % in amplitude and 1 deg in phase, across 1.5-4.5 Hz.
    let p = Profile::nata2();
    let f = freqs(1.5, 4.5, 0.25);
    let mut worst = (0.0f64, 0.0f64);
    for (aero, u) in [
        (AeroKind::Section62, 10.0),
        (AeroKind::Section62, 6.0),
        (AeroKind::Peters, 10.0),
        (AeroKind::Unsteady, 8.0),
    ] {
        for gust in GustModel::ALL {
            let model = ModelConfig::linear(AeroModel::new(aero)).with_gust(gust);
            let lin = linear_response(&System::new(&p, model), u, &f).unwrap();
            assert!(lin.stable, "{aero:?} at {u} m/s is below flutter");
            let sim =
                simulated_response(&p, model, u, &f, &SimPlan::new(0.1f64.to_radians())).unwrap();
            for (l, s) in lin.points.iter().zip(&sim) {
                let s = &s.response;
                let what = format!("{aero:?} {gust} {u} m/s {} Hz", l.frequency_hz);
                for (name, a, b) in [
                    ("plunge", l.plunge, s.plunge),
                    ("pitch", l.pitch, s.pitch),
                    ("lift", l.lift, s.lift),
                    ("F_y", l.balance_fy, s.balance_fy),
                ] {
                    let amp = (b.norm() / a.norm() - 1.0).abs();
                    let ph = phase_diff_deg(b, a);
                    assert!(amp < 0.005, "{what} {name}: amplitude off by {amp:e}");
                    assert!(ph < 1.0, "{what} {name}: phase off by {ph} deg");
                    worst = (worst.0.max(amp), worst.1.max(ph));
                }
            }
        }
    }
    // Far inside the pins: the two are the same model.
    eprintln!(
        "simulated vs linear: amplitude within {:e}, phase within {:e} deg",
        worst.0, worst.1
    );
    assert!(worst.0 < 1e-5 && worst.1 < 1e-3, "worst {worst:?}");
}

fn pitch_amp(p: &ResponsePoint) -> f64 {
    p.pitch.norm()
}

#[test]
fn at_10_m_s_the_response_peaks_near_the_pitch_frequency() {
    // Fig 46 (U ~ 10 m/s, 1.5-4.5 Hz): little response below the plunge frequency (2.55 Hz),
    // the largest near the pitch frequency (3.16 Hz), smaller again above. In the model the
    // peak is the coupled mode's, at 2.9 Hz at 10 m/s (its flutter frequency at 10.84 m/s).
    let p = Profile::nata2();
    let f = freqs(1.5, 4.5, 0.1);
    let (f_h, f_a) = (2.55, 3.16);
    let linear = ModelConfig::linear(AeroModel::new(AeroKind::Section62));
    let chapter8 = ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62));
    let mut cases: Vec<(ModelConfig, f64)> =
        GustModel::ALL.map(|g| (linear.with_gust(g), 1.0)).to_vec();
    // The chapter 8 rig (cam, stick-slip friction): a gust too small to break the carriage
    // away leaves it stuck, so a 2 deg gust with the quasi-steady lift.
    cases.push((chapter8, 2.0));
    for (model, amp_deg) in cases {
        let sim =
            simulated_response(&p, model, 10.0, &f, &SimPlan::new(amp_deg.to_radians())).unwrap();
        let pts: Vec<ResponsePoint> = sim.iter().map(|s| s.response).collect();
        let what = format!("{:?} {} {amp_deg} deg", model.stiffness, model.gust);
        let pitch = peak_frequency(&pts, pitch_amp).expect("a pitch peak");
        assert!(
            pitch > f_h && (pitch - f_a).abs() < 0.3,
            "{what}: pitch peaks at {pitch} Hz"
        );
        let plunge = peak_frequency(&pts, |p| p.plunge.norm()).expect("a plunge peak");
        eprintln!("{what}: peaks at {pitch:.3} Hz (pitch), {plunge:.3} Hz (plunge)");
        assert!(
            plunge > f_h && plunge < f_a + 0.15,
            "{what}: plunge peaks at {plunge} Hz"
        );
        let top = pts.iter().map(pitch_amp).fold(0.0, f64::max);
        for end in [&pts[0], &pts[pts.len() - 1]] {
            assert!(
                pitch_amp(end) < 0.2 * top,
                "{what}: pitch at {} Hz is {} of the peak",
                end.frequency_hz,
                pitch_amp(end) / top
            );
        }
    }
}

#[test]
fn the_linear_response_is_refused_for_nonlinear_laws_and_bad_frequencies() {
    let p = Profile::nata2();
    let sys = System::new(
        &p,
        ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62)),
    );
    assert!(matches!(
        linear_response(&sys, 10.0, &[3.0]),
        Err(g::GustResponseError::NotLinear { .. })
    ));
    let sys = System::new(&p, ModelConfig::linear(AeroModel::new(AeroKind::Section62)));
    assert!(matches!(
        linear_response(&sys, 10.0, &[3.0, 0.0]),
        Err(g::GustResponseError::BadFrequency(_))
    ));
    // Above the flutter speed there is no steady response: flagged.
    let r = linear_response(&sys, 12.0, &[3.0]).unwrap();
    assert!(!r.stable && r.slowest_decay_per_s < 0.0);
}

fn chapter8_at(u: f64, h0: f64) -> RigSim {
    let p = Profile::nata2();
    let mut rig = RigSim::new(
        &p,
        ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62)),
    );
    rig.set_speed(u).unwrap();
    rig.set_state(h0, 0.0, 0.0, 0.0).unwrap();
    rig
}

fn run_truths(rig: &mut RigSim, seconds: f64) -> Vec<Truth> {
    let mut v = Vec::new();
    rig.run(seconds, |t| v.push(*t));
    v
}

#[test]
fn a_zero_gust_changes_nothing() {
    // The LCO at 13 m/s from 5 mm: no gust, a constant zero gust, and a harmonic gust of zero
    // amplitude started with the run give the same samples exactly.
    let plain = run_truths(&mut chapter8_at(13.0, 0.005), 10.0);
    let mut rig = chapter8_at(13.0, 0.005);
    rig.set_gust(0.0).unwrap();
    assert_eq!(run_truths(&mut rig, 10.0), plain);
    let mut rig = chapter8_at(13.0, 0.005);
    rig.set_gust_input(&Gust::harmonic_deg(3.0, 0.0)).unwrap();
    assert_eq!(run_truths(&mut rig, 10.0), plain);
}

#[test]
fn a_gust_is_a_smooth_input_not_a_restart_per_sample() {
    let mut rig = chapter8_at(13.0, 0.005);
    let before = rig.stats();
    rig.set_gust_input(&Gust::harmonic_deg(3.0, 0.5)).unwrap();
    let v = run_truths(&mut rig, 20.0);
    let st = rig.stats();
    // Restarts come from the friction's stick-slip events (and the gust's start), not from
    // the 20 000 samples.
    assert!(
        st.restarts - before.restarts <= st.events - before.events + 2,
        "{st:?}"
    );
    // The sniffer's gust angle is the harmonic's at every sample.
    for t in &v {
        let want = 0.5f64.to_radians() * (2.0 * PI * 3.0 * t.t_s).sin();
        assert!((t.gust_rad - want).abs() < 1e-12, "{} s", t.t_s);
    }
    // A 1-cos gust of 20 semichords at 10 m/s lasts 0.298 s: the integrator stops at its end
    // once, and the angle is back at zero after it.
    let mut rig = chapter8_at(10.0, 0.0);
    rig.set_gust_input(&Gust::OneMinusCos {
        length: GustLength::Semichords(20.0),
        amp_rad: 0.05,
    })
    .unwrap();
    let v = run_truths(&mut rig, 1.0);
    let peak = v
        .iter()
        .max_by(|a, b| a.gust_rad.total_cmp(&b.gust_rad))
        .unwrap();
    assert!((peak.t_s - 0.149).abs() < 1e-3 && (peak.gust_rad - 0.05).abs() < 1e-6);
    assert!(
        v.iter()
            .filter(|t| t.t_s > 0.2981)
            .all(|t| t.gust_rad == 0.0)
    );
    // The gust lift moved the wing (the quasi-steady lift: 2.1 N/deg at 10 m/s, beyond F_d).
    assert!(v.iter().any(|t| t.h_m.abs() > 1e-5));
    // Wind off, a length in semichords is refused.
    let mut rig = chapter8_at(0.0, 0.0);
    assert!(
        rig.set_gust_input(&Gust::OneMinusCos {
            length: GustLength::Semichords(20.0),
            amp_rad: 0.05
        })
        .is_err()
    );
}

#[test]
fn a_recorded_history_drives_the_rig_like_the_gust_it_recorded() {
    // A harmonic gust sampled at 1 kHz and replayed through the spline gives the harmonic's
    // response (the spline is C2; its error at 1 kHz on 3 Hz is about 1e-9 of the amplitude).
    let amp = 1f64.to_radians();
    let t: Vec<f64> = (0..=10_000).map(|i| i as f64 * 1e-3).collect();
    let a: Vec<f64> = t.iter().map(|t| amp * (2.0 * PI * 3.0 * t).sin()).collect();
    let hist = GustHistory::new(t, a).unwrap();
    let lin =
        ModelConfig::linear(AeroModel::new(AeroKind::Section62)).with_gust(GustModel::Kussner);
    let p = Profile::nata2();
    let run = |g: &Gust| {
        let mut rig = RigSim::new(&p, lin);
        rig.set_speed(8.0).unwrap();
        rig.set_gust_input(g).unwrap();
        run_truths(&mut rig, 9.0)
    };
    let a = run(&Gust::Recorded(hist));
    let b = run(&Gust::harmonic_deg(3.0, 1.0));
    let scale = b.iter().map(|t| t.h_m.abs()).fold(0.0, f64::max);
    let worst = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x.h_m - y.h_m).abs())
        .fold(0.0, f64::max);
    assert!(
        scale > 1e-4 && worst < 1e-6 * scale,
        "{worst:e} of {scale:e}"
    );
}

#[test]
fn gust_states_carry_through_a_kick_and_restart_with_a_new_model() {
    let p = Profile::nata2();
    let lin = ModelConfig::linear(AeroModel::new(AeroKind::Peters)).with_gust(GustModel::Eq87);
    let mut rig = RigSim::new(&p, lin);
    rig.set_speed(10.0).unwrap();
    rig.set_gust_input(&Gust::Step { amp_rad: 0.01 }).unwrap();
    rig.run(0.5, |_| {});
    let i = rig.system().gust_state_index().unwrap();
    assert_eq!(i, 4 + 6);
    let z = rig.state()[i];
    assert!(z != 0.0);
    rig.set_state(0.002, 0.0, 0.0, 0.0).unwrap();
    assert_eq!(rig.state()[i], z, "the flow's history is not the wing's");
    rig.set_model(lin.with_gust(GustModel::Kussner));
    assert_eq!(rig.state()[i], 0.0);
    assert!(rig.gust_signal().is_some(), "the gust goes on");
}

#[test]
fn a_recorded_gust_holds_its_ends_and_runs_on_its_start() {
    // A recorded history (CSV `t_s,alpha_g_rad`) started at t0 = 5 s: zero before, its first
    // value at the start, smooth between samples (rising here), its last value (rate zero)
    // after its end.
    use flutterlab::model::gust::{Gust, GustHistory};
    let h = GustHistory::new(vec![0.0, 1.0, 2.0], vec![0.01, 0.03, 0.02]).unwrap();
    let g = Gust::Recorded(h).start(5.0, 10.0, 0.1).unwrap();
    assert_eq!(g.start_s(), 5.0);
    assert_eq!(g.shifted(2.0).start_s(), 7.0);
    assert_eq!(g.at(4.0), (0.0, 0.0));
    assert_eq!(g.at(5.0).0, 0.01);
    let (a, rate) = g.at(5.5);
    assert!(a > 0.01 && a < 0.03 && rate > 0.0, "{a} {rate}");
    assert_eq!(g.at(9.0), (0.02, 0.0));
    assert_eq!(g.shifted(2.0).at(11.0), (0.02, 0.0));
}

/// Every kind of gust is checked before it starts, with a typed error naming what is wrong:
/// angles beyond 20 deg either way, frequencies not positive or above 100 Hz, lengths not
/// positive, numbers not finite; the limits themselves are accepted.
#[test]
fn gusts_out_of_range_are_refused_with_what_is_wrong() {
    use flutterlab::model::gust::{GustError, MAX_GUST_HZ, MAX_GUST_RAD};
    let harmonic = |freq_hz, amp_rad| Gust::Harmonic {
        freq_hz,
        amp_rad,
        phase_rad: 0.0,
    };
    let one_cos = |s, amp_rad| Gust::OneMinusCos {
        length: GustLength::Seconds(s),
        amp_rad,
    };
    let over = 1.01 * MAX_GUST_RAD;
    for g in [
        harmonic(3.0, MAX_GUST_RAD),
        harmonic(MAX_GUST_HZ, -MAX_GUST_RAD),
        one_cos(0.5, MAX_GUST_RAD),
        Gust::Step {
            amp_rad: -MAX_GUST_RAD,
        },
    ] {
        assert_eq!(g.validate(), Ok(()), "{g:?}");
        assert!(g.start(1.0, 10.0, B).is_ok(), "{g:?}");
    }
    for (g, want) in [
        (harmonic(3.0, over), GustError::TooLarge { value: over }),
        (harmonic(3.0, -over), GustError::TooLarge { value: -over }),
        (one_cos(0.5, over), GustError::TooLarge { value: over }),
        (
            Gust::Step { amp_rad: -over },
            GustError::TooLarge { value: -over },
        ),
        (harmonic(101.0, 0.01), GustError::TooFast(101.0)),
        (
            harmonic(0.0, 0.01),
            GustError::NotPositive {
                what: "gust frequency",
                value: 0.0,
                unit: "Hz",
            },
        ),
        (
            one_cos(-0.5, 0.01),
            GustError::NotPositive {
                what: "gust length",
                value: -0.5,
                unit: "s",
            },
        ),
    ] {
        assert_eq!(g.validate(), Err(want.clone()), "{g:?}");
        assert_eq!(g.start(1.0, 10.0, B).err(), Some(want), "{g:?}");
    }
    let e = harmonic(3.0, over).validate().unwrap_err().to_string();
    assert!(e.contains("beyond the 20 deg accepted"), "{e}");
    assert!(matches!(
        harmonic(f64::NAN, 0.01).validate(),
        Err(GustError::NotFinite {
            what: "gust frequency",
            ..
        })
    ));
    assert!(matches!(
        Gust::Step {
            amp_rad: f64::INFINITY
        }
        .validate(),
        Err(GustError::NotFinite {
            what: "gust amplitude",
            ..
        })
    ));
}

/// A harmonic gust with a phase starts at `A sin(phase)` with the rate `A w cos(phase)`, every
/// way of evaluating it agrees, and its phase carries a change of frequency without a jump.
#[test]
fn a_harmonic_gusts_phase_is_kept() {
    use flutterlab::model::gust::HarmonicNear;
    let (f, amp, phase) = (3.0, 0.02, 1.0);
    let w = 2.0 * PI * f;
    let g = Gust::Harmonic {
        freq_hz: f,
        amp_rad: amp,
        phase_rad: phase,
    }
    .start(2.0, 10.0, B)
    .unwrap();
    let mut near = HarmonicNear::new(&g).unwrap();
    for tau in [0.0, 0.01, 0.1, 0.37, 2.5] {
        let t = 2.0 + tau;
        let want = amp * (w * tau + phase).sin();
        let (a, rate) = g.eval(t, 1);
        assert!((a - want).abs() < 1e-15, "tau {tau}: {a} vs {want}");
        let rate_want = amp * w * (w * tau + phase).cos();
        assert!((rate - rate_want).abs() < 1e-13, "tau {tau}: {rate}");
        assert!((g.angle(t, 1) - want).abs() < 1e-15, "tau {tau}");
        assert!((near.angle(t) - want).abs() < 1e-15, "tau {tau}");
        assert!((near.angle_at(t + 1e-3) - amp * (w * (tau + 1e-3) + phase).sin()).abs() < 1e-15);
        let p = g.harmonic_phase(t).unwrap();
        let p_want = (w * tau + phase).rem_euclid(2.0 * PI);
        assert!(
            (p - p_want).abs() < 1e-12,
            "tau {tau}: phase {p} vs {p_want}"
        );
    }
    // At 2.37 s the frequency becomes 3.5 Hz, from the phase reached: the angle goes on.
    let t = 2.37;
    let next = Gust::Harmonic {
        freq_hz: 3.5,
        amp_rad: amp,
        phase_rad: g.harmonic_phase(t).unwrap(),
    }
    .start(t, 10.0, B)
    .unwrap();
    assert!((next.eval(t, 1).0 - g.eval(t, 1).0).abs() < 1e-15);
}
