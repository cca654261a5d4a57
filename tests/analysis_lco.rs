//! Streaming LCO analysis on synthetic signals with the NATA II encoder quantisation
//! (5 um, 2 pi/65536 rad per count) and noise added.

use flutterlab::analysis::{LcoAnalyzer, LcoReport, Outcome, ResponseState, analyse_tail};
use flutterlab::model::Profile;
use flutterlab::sim::NoiseGen;
use std::f64::consts::TAU;

#[path = "common/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

const FS: f64 = 1000.0;

/// Quantises to encoder counts after adding Gaussian noise of `noise_counts` counts.
struct Encoder {
    q: f64,
    noise_counts: f64,
    rng: NoiseGen,
}

impl Encoder {
    fn new(q: f64, noise_counts: f64, seed: u64) -> Encoder {
        Encoder {
            q,
            noise_counts,
            rng: NoiseGen::new(seed),
        }
    }
    fn read(&mut self, x: f64) -> f64 {
        let n = self.rng.gauss(self.noise_counts);
        (x / self.q + n).round() * self.q
    }
}

fn nata2() -> Profile {
    Profile::nata2()
}

/// Feeds `f(t) -> (h, alpha)` through quantising, noisy encoders from `t0` for `dur` seconds,
/// calling `each` with the report every 100 ms.
fn run(
    an: &mut LcoAnalyzer,
    t0: f64,
    dur: f64,
    noise_counts: f64,
    f: impl Fn(f64) -> (f64, f64),
    mut each: impl FnMut(&LcoReport),
) -> LcoReport {
    let p = nata2();
    let mut eh = Encoder::new(p.sensors.plunge_encoder_m_per_count, noise_counts, 11);
    let mut ea = Encoder::new(p.sensors.pitch_encoder_rad_per_count, noise_counts, 12);
    let n = (dur * FS).round() as usize;
    for i in 0..=n {
        let t = t0 + i as f64 / FS;
        let (h, a) = f(t);
        an.push(t, eh.read(h), ea.read(a));
        if i % 100 == 0 {
            each(&an.report());
        }
    }
    an.report()
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs()
}

#[test]
fn steady_sine_is_an_lco_with_exact_amplitude_and_frequency() {
    let p = nata2();
    let mut an = LcoAnalyzer::new(&p, FS);
    let (ah, aa, f) = (0.008, 0.05, 2.8);
    let r = run(
        &mut an,
        0.0,
        10.0,
        1.0,
        |t| (ah * (TAU * f * t).sin(), aa * (TAU * f * t + 0.5).sin()),
        |_| {},
    );
    assert_eq!(r.state, ResponseState::Lco, "{r:#?}");
    assert_eq!(r.outcome, Outcome::Lco);
    assert!(
        close(r.plunge_amplitude_m, ah, 0.02),
        "{}",
        r.plunge_amplitude_m
    );
    assert!(
        close(r.pitch_amplitude_rad, aa, 0.02),
        "{}",
        r.pitch_amplitude_rad
    );
    let fr = r.frequency_hz.expect("frequency");
    assert!(close(fr, f, 0.01), "{fr}");
    assert!(close(r.pitch.frequency_hz.unwrap(), f, 0.01));
    let z = r.damping_ratio.expect("damping");
    assert!(z.abs() < 0.003, "steady oscillation has no damping: {z}");
    let settle = r.settle_time_s.expect("settle time");
    assert!(
        settle < 1.5,
        "a sine is steady from the start, settled at {settle}"
    );
    assert!(r.plunge.change_per_cycle.unwrap().abs() < 0.01);
    assert_eq!(r.over_limit_at_s, None);
}

#[test]
fn exponential_decay_recovers_damping_and_ends_at_rest() {
    let p = nata2();
    let mut an = LcoAnalyzer::new(&p, FS);
    let (zeta, f): (f64, f64) = (0.04, 2.6);
    let wn = TAU * f;
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    let sig = |t: f64| {
        let env = (-zeta * wn * t).exp();
        (0.010 * env * (wd * t).cos(), 0.02 * env * (wd * t).cos())
    };
    let mut states = Vec::new();
    let r = run(&mut an, 0.0, 3.0, 1.0, sig, |r| states.push(r.state));
    assert_eq!(r.state, ResponseState::Decaying, "{r:#?}");
    assert_eq!(r.outcome, Outcome::Undecided);
    let z = r.damping_ratio.expect("damping ratio");
    assert!(close(z, zeta, 0.10), "zeta {z} vs {zeta}");
    assert!(close(r.frequency_hz.unwrap(), wd / TAU, 0.02));
    // shrinking by exp(-2 pi zeta / sqrt(1 - zeta^2)) = 22 % per cycle
    let c = r.plunge.change_per_cycle.unwrap();
    assert!(
        close(
            c,
            (-TAU * zeta / (1.0 - zeta * zeta).sqrt()).exp() - 1.0,
            0.1
        ),
        "{c}"
    );

    // keep going: the decay sinks below the quantisation and noise band
    let r = run(&mut an, 3.001, 17.0, 1.0, sig, |r| states.push(r.state));
    assert_eq!(r.state, ResponseState::AtRest, "{r:#?}");
    assert_eq!(r.outcome, Outcome::Decayed);
    let settle = r.settle_time_s.unwrap();
    // 10 mm * exp(-zeta wn t) reaches the 15 um hysteresis floor at t = 10 s
    assert!((6.0..12.0).contains(&settle), "settled at {settle}");
    assert!(r.plunge_amplitude_m < 3e-5);
    // the damping estimate stays the one from well-resolved cycles
    assert!(close(r.damping_ratio.unwrap(), zeta, 0.10));
    // at rest only before the release moves the encoders, and once the decay has died out
    let decaying = states
        .iter()
        .position(|s| *s == ResponseState::Decaying)
        .unwrap();
    let rest = states
        .iter()
        .rposition(|s| *s != ResponseState::AtRest)
        .unwrap()
        + 1;
    // From the release it settles (too few cycles to say) and then reads decaying, never
    // anything else.
    assert!(
        states[1..decaying]
            .iter()
            .all(|s| *s == ResponseState::Settling),
        "{states:?}"
    );
    assert!(decaying <= 15, "decided within 1.5 s: {states:?}");
    assert!(
        states[decaying..rest]
            .iter()
            .all(|s| *s == ResponseState::Decaying),
        "{states:?}"
    );
    assert!(rest as f64 * 0.1 > settle, "{states:?}");
}

/// Position of an oscillator with Coulomb friction (`x'' + w^2 x = -(F/m) sign(x')`), released
/// at rest from `x0`: half cycles of cosines about `-+F/k`, stuck once within `F/k` of zero.
fn coulomb(x0: f64, fk: f64, w: f64, t: f64) -> f64 {
    let half = std::f64::consts::PI / w;
    let mut x = x0;
    let mut t0 = 0.0;
    loop {
        if x.abs() <= fk {
            return x;
        }
        let c = fk * x.signum();
        if t < t0 + half {
            return c + (x - c) * (w * (t - t0)).cos();
        }
        x = 2.0 * c - x;
        t0 += half;
    }
}

#[test]
fn linear_coulomb_decay_is_decayed_and_gives_the_friction() {
    let p = nata2();
    let k_h = p.stiffness.k_h_n_m;
    let f_d = p.damping.coulomb_f_d_n;
    let fk = f_d / k_h; // 0.757 mm
    let w = (k_h / p.inertia.m_h_kg).sqrt(); // 2.55 Hz
    let mut an = LcoAnalyzer::new(&p, FS);
    let mut drops = Vec::new();
    let mut states = Vec::new();
    let r = run(
        &mut an,
        0.0,
        4.0,
        0.5,
        |t| (coulomb(0.010, fk, w, t), 0.0),
        |r| {
            states.push(r.state);
            if let Some(d) = r.plunge.drop_per_cycle {
                drops.push(d);
            }
        },
    );
    // extrema 2 F_d/k_h apart: 10 mm, -8.49, 6.97, -5.46, 3.94, -2.43, 0.91, then 0.60 (within
    // F_d/k_h = 0.757 mm of zero: stuck) after 7 half cycles
    let stuck_at = 7.0 * std::f64::consts::PI / w;
    assert_eq!(r.state, ResponseState::AtRest, "{r:#?}");
    assert_eq!(r.outcome, Outcome::Decayed);
    let settle = r.settle_time_s.unwrap();
    assert!(
        (settle - stuck_at).abs() < 0.03,
        "{settle} vs {stuck_at}: {r:#?}"
    );
    assert!(states.contains(&ResponseState::Decaying));
    assert!(!states.contains(&ResponseState::Lco), "{states:?}");
    // PHYSICS.md: the drop between peaks one cycle apart is dy = 4 F_d / k_h, F_d = k_h dy / 4;
    // every drop reported, from the first cycle on (over a cycle, or over its halves before
    // there are two), reads it.
    assert!(drops.len() >= 3, "{drops:?}");
    for dy in drops {
        let f_est = k_h * dy / 4.0;
        assert!(close(f_est, f_d, 0.05), "F_d {f_est} from dy {dy}");
    }
    assert!(close(r.plunge.mean, 0.000_60, 0.05), "{}", r.plunge.mean);
}

#[test]
fn growth_through_the_limit_is_over_limit_and_diverged() {
    let p = nata2();
    let mut an = LcoAnalyzer::new(&p, FS);
    let (sigma, f) = (0.6, 2.9);
    let sig = |t: f64| {
        let env = 0.001 * (sigma * t).exp();
        (env * (TAU * f * t).sin(), 5.0 * env * (TAU * f * t).cos())
    };
    let mut states = Vec::new();
    let mut damping = None;
    let mut crossing = None;
    let n = (8.0 * FS) as usize;
    for i in 0..n {
        let t = i as f64 / FS;
        if crossing.is_none() && sig(t).0.abs() > p.limits.plunge_alarm_m {
            crossing = Some(t);
        }
    }
    let r = run(&mut an, 0.0, 8.0, 1.0, sig, |r| {
        states.push(r.state);
        if r.state == ResponseState::Growing {
            damping = r.damping_ratio;
        }
    });
    assert!(states.contains(&ResponseState::Growing), "{states:?}");
    assert!(states.contains(&ResponseState::OverLimit), "{states:?}");
    assert_eq!(r.outcome, Outcome::Diverged);
    let t_over = r.over_limit_at_s.unwrap();
    assert_eq!(r.settle_time_s, Some(t_over));
    // plunge crosses 40 mm (pitch stays below 0.35 rad here at that time? no: it leads)
    let t_pitch = (0..n)
        .map(|i| i as f64 / FS)
        .find(|&t| sig(t).1.abs() > p.limits.pitch_alarm_rad)
        .unwrap();
    let expect = crossing.unwrap().min(t_pitch);
    assert!((t_over - expect).abs() < 0.02, "{t_over} vs {expect}");
    // negative damping: zeta = -sigma/omega for slow growth
    let z = damping.expect("damping while growing");
    assert!(close(z, -sigma / (TAU * f), 0.1), "{z}");
}

#[test]
fn still_or_noisy_rig_is_at_rest_and_decayed() {
    let p = nata2();
    let mut an = LcoAnalyzer::new(&p, FS);
    let r = run(&mut an, 0.0, 3.0, 2.0, |_| (0.0012, -0.01), |_| {});
    assert_eq!(r.state, ResponseState::AtRest, "{r:#?}");
    assert_eq!(r.outcome, Outcome::Decayed);
    assert_eq!(r.settle_time_s, Some(0.0));
    assert!(r.plunge_amplitude_m < 5.0 * p.sensors.plunge_encoder_m_per_count);
    assert!(close(r.plunge.mean, 0.0012, 0.01));
    // the noise estimate sees the two counts of noise
    let q = p.sensors.plunge_encoder_m_per_count;
    assert!(
        close(r.plunge.noise_sigma, 2.0 * q, 0.25),
        "{}",
        r.plunge.noise_sigma
    );
}

#[test]
fn reset_starts_a_new_run() {
    let p = nata2();
    let mut an = LcoAnalyzer::new(&p, FS);
    let r = run(
        &mut an,
        0.0,
        6.0,
        0.0,
        |t| (0.05 * (TAU * 2.0 * t).sin(), 0.0),
        |_| {},
    );
    // A steady 50 mm oscillation is an LCO over the 40 mm limit, not a divergence.
    assert_eq!(r.state, ResponseState::OverLimit);
    assert_eq!(r.outcome, Outcome::Lco);
    assert!(r.over_limit_at_s.is_some());
    an.reset();
    let r = an.report();
    assert_eq!(r.outcome, Outcome::Undecided);
    assert_eq!(r.state, ResponseState::AtRest);
    assert_eq!(r.plunge.extrema, 0);
    let r = run(
        &mut an,
        10.0,
        6.0,
        0.0,
        |t| (0.004 * (TAU * 2.0 * t).sin(), 0.0),
        |_| {},
    );
    assert_eq!(r.outcome, Outcome::Lco, "{r:#?}");
    assert!(r.settle_time_s.unwrap() >= 10.0);
    assert!(close(r.plunge_amplitude_m, 0.004, 0.02));
}

#[test]
fn bad_samples_are_skipped() {
    let p = nata2();
    let mut an = LcoAnalyzer::new(&p, FS);
    an.push(0.0, 0.0, 0.0);
    an.push(0.001, f64::NAN, 0.0);
    an.push(0.001, 0.0, 0.0);
    an.push(0.0005, 0.0, 0.0);
    an.push(0.002, 0.0, f64::INFINITY);
    assert_eq!(an.skipped(), 3);
    assert_eq!(an.report().t_s, 0.001);
}

#[test]
fn push_does_not_allocate() {
    let p = nata2();
    let mut an = LcoAnalyzer::new(&p, FS);
    let mut enc = Encoder::new(p.sensors.plunge_encoder_m_per_count, 1.0, 3);
    let before = allocations();
    for i in 0..20_000 {
        let t = i as f64 / FS;
        let x = 0.01 * (TAU * 2.7 * t).sin() * (1.0 + 0.1 * t).recip();
        an.push(t, enc.read(x), 0.1 * x);
        let r = an.report();
        std::hint::black_box(r);
    }
    an.reset();
    assert_eq!(allocations(), before);
}

#[test]
fn report_serialises() {
    let p = nata2();
    let mut an = LcoAnalyzer::new(&p, FS);
    let r = run(
        &mut an,
        0.0,
        4.0,
        1.0,
        |t| (0.006 * (TAU * 2.5 * t).sin(), 0.0),
        |_| {},
    );
    let json = serde_json::to_value(r).unwrap();
    assert_eq!(json["state"], "lco");
    assert_eq!(json["outcome"], "lco");
    assert!(json["plunge_amplitude_m"].is_f64());
    assert!(json["frequency_hz"].is_f64());
    let back: LcoReport = serde_json::from_value(json).unwrap();
    assert_eq!(back, r);
}

#[test]
fn tail_statistics_of_a_decaying_then_steady_history() {
    let n = 20_000;
    let times: Vec<f64> = (0..n).map(|i| i as f64 / FS).collect();
    // a transient that dies out within 10 s, then a steady 2.7 Hz oscillation about an offset
    let h: Vec<f64> = times
        .iter()
        .map(|&t| 0.001 + 0.006 * (TAU * 2.7 * t).sin() + 0.02 * (-t).exp())
        .collect();
    let a: Vec<f64> = times
        .iter()
        .map(|&t| 0.03 * (TAU * 2.7 * t).cos())
        .collect();
    let s = analyse_tail(&times, &h, &a, 5.0);
    assert!((s.from_s - 14.999).abs() < 1.5e-3, "{}", s.from_s);
    assert_eq!(s.to_s, 19.999);
    assert_eq!(s.samples, 5001);
    assert!(close(s.plunge_amplitude_m, 0.006, 0.002));
    assert!(close(s.plunge_mid_m, 0.001, 0.01));
    assert!(close(s.pitch_amplitude_rad, 0.03, 0.002));
    assert!(
        close(s.frequency_hz.unwrap(), 2.7, 0.005),
        "{:?}",
        s.frequency_hz
    );
    // the whole history: the transient's first peak sets the amplitude
    let all = analyse_tail(&times, &h, &a, f64::INFINITY);
    assert_eq!(all.samples, n);
    assert!(all.plunge_amplitude_m > 0.01);
    // a still signal has no frequency
    let flat = vec![0.002; n];
    let s = analyse_tail(&times, &flat, &flat, 5.0);
    assert_eq!(s.plunge_amplitude_m, 0.0);
    assert_eq!(s.frequency_hz, None);
    // empty history
    let e = analyse_tail(&[], &[], &[], 5.0);
    assert_eq!(e.samples, 0);
}

#[test]
#[should_panic(expected = "differ in length")]
fn tail_rejects_mismatched_lengths() {
    analyse_tail(&[0.0, 1.0], &[0.0], &[0.0, 1.0], 1.0);
}

#[test]
fn lco_at_two_kilohertz_with_heavy_noise() {
    let p = nata2();
    let fs = 2000.0;
    let mut an = LcoAnalyzer::new(&p, fs);
    let qh = p.sensors.plunge_encoder_m_per_count;
    let qa = p.sensors.pitch_encoder_rad_per_count;
    let mut eh = Encoder::new(qh, 4.0, 21);
    let mut ea = Encoder::new(qa, 4.0, 22);
    let (ah, aa, f) = (0.003, 0.02, 3.05);
    let mut states = Vec::new();
    for i in 0..(8.0 * fs) as usize {
        let t = i as f64 / fs;
        an.push(
            t,
            eh.read(ah * (TAU * f * t).cos()),
            ea.read(aa * (TAU * f * t - 1.0).cos()),
        );
        if i % 200 == 0 && t > 2.0 {
            states.push(an.state());
        }
    }
    let r = an.report();
    assert!(
        states.iter().all(|s| *s == ResponseState::Lco),
        "{states:?}"
    );
    assert_eq!(r.outcome, Outcome::Lco);
    // noise of 4 counts: the filter and the hysteresis keep the peaks clean
    assert!(
        close(r.plunge_amplitude_m, ah, 0.03),
        "{}",
        r.plunge_amplitude_m
    );
    assert!(
        close(r.pitch_amplitude_rad, aa, 0.03),
        "{}",
        r.pitch_amplitude_rad
    );
    assert!(close(r.frequency_hz.unwrap(), f, 0.01));
    assert!(
        close(r.plunge.noise_sigma, 4.0 * qh, 0.3),
        "{}",
        r.plunge.noise_sigma
    );
    assert!(r.plunge.hysteresis >= 3.0 * qh);
}

#[test]
fn nondimensional_profile_rates_work() {
    // Hodges section: omega_alpha = 1 rad/s (0.16 Hz), 100 Hz sampling
    let p = Profile::hodges();
    let fs = p.rig.sample_rate_hz;
    let mut an = LcoAnalyzer::new(&p, fs);
    let w = 0.6;
    for i in 0..(200.0 * fs) as usize {
        let t = i as f64 / fs;
        an.push(t, 0.1 * (w * t).sin(), 0.05 * (w * t).cos());
    }
    let r = an.report();
    assert_eq!(r.outcome, Outcome::Lco, "{r:#?}");
    assert!(close(r.frequency_hz.unwrap(), w / TAU, 0.01));
    assert!(close(r.plunge_amplitude_m, 0.1, 0.01));
}

#[test]
fn an_lco_whose_peaks_cross_the_limit_stays_over_limit_between_peaks() {
    // A steady 45 mm, 2.5 Hz plunge LCO against the profile's 40 mm limit: the samples are
    // beyond the limit only near the peaks, but the state holds "over limit" all the way
    // through (it used to fall back to "LCO" between the peaks).
    let p = nata2();
    assert_eq!(p.limits.plunge_alarm_m, 0.040);
    let mut an = LcoAnalyzer::new(&p, FS);
    let sig = |t: f64| (0.045 * (TAU * 2.5 * t).sin(), 0.05 * (TAU * 2.5 * t).cos());
    let mut after = Vec::new();
    let r = run(&mut an, 0.0, 10.0, 1.0, sig, |r| {
        if r.over_limit_at_s.is_some() {
            after.push(r.state);
        }
    });
    assert!(r.over_limit_at_s.unwrap() < 0.2, "{:?}", r.over_limit_at_s);
    assert!(after.len() > 90, "{} reports", after.len());
    assert!(
        after.iter().all(|s| *s == ResponseState::OverLimit),
        "{after:?}"
    );
    // Brought back inside the limit: over limit ends OVER_LIMIT_HOLD_S after the last
    // excursion.
    let small = |t: f64| (0.020 * (TAU * 2.5 * t).sin(), 0.05 * (TAU * 2.5 * t).cos());
    let r = run(&mut an, 10.001, 1.5, 1.0, small, |_| {});
    assert_eq!(r.state, ResponseState::OverLimit, "held");
    let r = run(
        &mut an,
        11.502,
        flutterlab::analysis::lco::OVER_LIMIT_HOLD_S,
        1.0,
        small,
        |_| {},
    );
    assert_ne!(r.state, ResponseState::OverLimit, "released");
    assert_ne!(r.outcome, Outcome::Diverged, "back inside the limit");
    // Steady below the limit for ten cycles: an LCO, and the report keeps the crossing.
    let r = run(&mut an, 13.503, 5.0, 1.0, small, |_| {});
    assert_eq!(r.outcome, Outcome::Lco, "{r:#?}");
    assert!(r.over_limit_at_s.is_some(), "the report keeps the crossing");
}

/// Issue 14: a slow monotonic change of the envelope, within the per-cycle tolerance, is not
/// an LCO: the linear section just below or above its flutter speed decays or grows by well
/// under 3 % a cycle, and must read decaying or growing, with its drift reported.
#[test]
fn a_slow_monotonic_envelope_is_not_an_lco() {
    let p = nata2();
    for (per_cycle, want) in [
        (-0.006f64, ResponseState::Decaying),
        (0.006, ResponseState::Growing),
    ] {
        let mut an = LcoAnalyzer::new(&p, FS);
        let f = 2.9;
        // amplitude * (1 + per_cycle)^(f t)
        let sig = move |t: f64| {
            let a = 0.01 * (1.0 + per_cycle).powf(f * t);
            (a * (TAU * f * t).sin(), 0.0)
        };
        let mut lco_after = None;
        let r = run(&mut an, 0.0, 20.0, 1.0, sig, |r| {
            if r.t_s > 6.0 && r.state == ResponseState::Lco && lco_after.is_none() {
                lco_after = Some(r.t_s);
            }
        });
        assert_eq!(lco_after, None, "{per_cycle}: called an LCO");
        assert_eq!(r.state, want, "{per_cycle}: {r:#?}");
        assert_ne!(r.outcome, Outcome::Lco);
        // The drift over ten cycles is about ten times the change per cycle.
        let drift = r.plunge.drift.unwrap();
        assert!(
            (drift / (10.0 * per_cycle) - 1.0).abs() < 0.25,
            "{per_cycle}: drift {drift}"
        );
    }
}

/// Issue 14: after a kick the state claims nothing for the first cycles ("settling"), and
/// the report says how long and how many cycles it has been.
#[test]
fn after_a_kick_the_state_is_settling_until_the_cycles_show_more() {
    let p = nata2();
    let mut an = LcoAnalyzer::new(&p, FS);
    let sig = |t: f64| (0.006 * (TAU * 3.0 * t).sin(), 0.0);
    let r = run(&mut an, 0.0, 0.8, 1.0, sig, |_| {});
    assert_eq!(r.state, ResponseState::Settling, "{r:#?}");
    assert!((r.run_s - 0.8).abs() < 1e-9);
    assert!(r.plunge.extrema >= 4, "{}", r.plunge.extrema);
    let r = run(&mut an, 0.801, 5.0, 1.0, sig, |_| {});
    assert_eq!(r.state, ResponseState::Lco);
}

/// A sine whose amplitude changes by the factor `per_cycle` every cycle, from `a0`.
fn drifting(a0: f64, f: f64, per_cycle: f64) -> impl Fn(f64) -> (f64, f64) {
    move |t: f64| {
        let env = a0 * per_cycle.powf(f * t);
        (
            env * (TAU * f * t).sin(),
            5.0 * env * (TAU * f * t + 0.5).sin(),
        )
    }
}

#[test]
fn slowly_growing_and_decaying_oscillations_are_not_lcos() {
    // 5 % per cycle either way is beyond the steadiness tolerance (STEADY_TOLERANCE, 3 %):
    // growing or decaying throughout, never an LCO. (With the tolerance raised to 10 % both
    // would read as LCOs.)
    let p = nata2();
    let f = 2.8;
    for (per_cycle, want) in [
        (1.05, ResponseState::Growing),
        (1.0 / 1.05, ResponseState::Decaying),
    ] {
        let mut an = LcoAnalyzer::new(&p, FS);
        let a0 = if per_cycle > 1.0 { 0.002 } else { 0.015 };
        let mut states = Vec::new();
        let r = run(&mut an, 0.0, 8.0, 1.0, drifting(a0, f, per_cycle), |r| {
            if r.t_s > 2.0 {
                states.push(r.state);
            }
        });
        assert!(
            states.iter().all(|s| *s == want),
            "{per_cycle} per cycle: {states:?}"
        );
        assert_eq!(r.outcome, Outcome::Undecided, "{per_cycle}: {r:#?}");
        let c = r.plunge.change_per_cycle.unwrap();
        assert!(close(c, per_cycle - 1.0, 0.1), "{per_cycle}: change {c}");
        // The damping ratio of a 5 % change per cycle: zeta = -ln(1.05)/sqrt(4 pi^2 + ...).
        let d = -per_cycle.ln();
        let z = r.damping_ratio.unwrap();
        assert!(
            close(z, d / (TAU * TAU + d * d).sqrt(), 0.1),
            "{per_cycle}: zeta {z}"
        );
    }
}

#[test]
fn a_wobble_within_the_tolerance_is_an_lco() {
    // An envelope that wobbles by +-1 % (over three cycles) is within the 3 % steadiness
    // tolerance and goes nowhere: an LCO (the console's "steady"), with the amplitude of the
    // latest cycle. (A monotonic drift of the same size per cycle is not: see
    // `a_slow_monotonic_envelope_is_not_an_lco`.)
    let p = nata2();
    let f = 2.8;
    let env = |t: f64| 0.008 * (1.0 + 0.01 * (TAU * f / 3.0 * t).sin());
    let sig = move |t: f64| (env(t) * (TAU * f * t).sin(), 0.0);
    let mut an = LcoAnalyzer::new(&p, FS);
    let r = run(&mut an, 0.0, 8.0, 1.0, sig, |_| {});
    assert_eq!(r.state, ResponseState::Lco, "{r:#?}");
    assert_eq!(r.outcome, Outcome::Lco);
    assert!(close(r.plunge_amplitude_m, env(8.0), 0.02), "{r:#?}");
}

#[test]
fn time_gaps_in_a_steady_lco() {
    // A link that loses samples: a steady 2.8 Hz LCO fed with holes in its time axis. Short
    // gaps (20 ms, the samples of a few lost frames) change nothing. A long one (0.5 s, 1.4
    // cycles) swallows extrema; the frequency comes from the extremum spacing over up to four
    // cycles, so it reads low (about 2.25 Hz) until the gap has left that window, and the
    // analysis is back on the LCO with the right amplitude and frequency five cycles after it.
    let p = nata2();
    let (ah, aa, f) = (0.008, 0.05, 2.8);
    let sig = |t: f64| (ah * (TAU * f * t).sin(), aa * (TAU * f * t + 0.5).sin());
    let mut eh = Encoder::new(p.sensors.plunge_encoder_m_per_count, 1.0, 21);
    let mut ea = Encoder::new(p.sensors.pitch_encoder_rad_per_count, 1.0, 22);
    let mut an = LcoAnalyzer::new(&p, FS);
    let lost = |i: usize| {
        let t = i as f64 / FS;
        // short gaps: 20 ms every 0.7 s from 1 s to 6 s; a long one 6.0-6.5 s
        (1.0..6.0).contains(&t) && (i % 700) < 20 || (6.0..6.5).contains(&t)
    };
    let mut checked = 0;
    for i in 0..=12_000 {
        if lost(i) {
            continue;
        }
        let t = i as f64 / FS;
        let (h, a) = sig(t);
        an.push(t, eh.read(h), ea.read(a));
        // At the end of the short-gap stretch and from five cycles after the long gap on.
        let steady_due = (5.9..6.0).contains(&t) || t > 6.5 + 5.0 / f;
        if steady_due && i % 50 == 0 {
            let r = an.report();
            assert_eq!(r.state, ResponseState::Lco, "t {t}: {r:#?}");
            assert!(close(r.plunge_amplitude_m, ah, 0.02), "t {t}: {r:#?}");
            assert!(close(r.pitch_amplitude_rad, aa, 0.02), "t {t}: {r:#?}");
            assert!(close(r.frequency_hz.unwrap(), f, 0.01), "t {t}: {r:#?}");
            checked += 1;
        }
    }
    assert!(checked > 40, "{checked}");
    assert_eq!(an.skipped(), 0, "gaps are not bad samples");
    let r = an.report();
    assert_eq!(r.over_limit_at_s, None);
    // The 20 ms gaps are bridged (a tenth of the fastest structural period, 32 ms for NATA
    // II); the 0.5 s one restarted the cycle analysis once.
    assert!((r.max_bridged_gap_s - 0.1 / 3.16).abs() < 1e-3, "{r:#?}");
    assert!(r.gaps_bridged >= 7, "{r:#?}");
    assert!((r.longest_bridged_gap_s - 0.021).abs() < 1.5e-3, "{r:#?}");
    assert_eq!(r.gap_restarts, 1);
    assert!((r.restarted_at_s.unwrap() - 6.5).abs() < 1e-3);
}

#[test]
fn an_offset_lco_reports_its_mid_level() {
    // An LCO about a shifted rest position (the Coulomb friction can leave the wing off
    // centre): the mid level over the latest cycle is the offset, the amplitude unchanged.
    let p = nata2();
    let mut an = LcoAnalyzer::new(&p, FS);
    let (ah, h0, aa, a0, f) = (0.008, 0.002, 0.05, -0.01, 2.8);
    let r = run(
        &mut an,
        0.0,
        10.0,
        1.0,
        |t| {
            (
                h0 + ah * (TAU * f * t).sin(),
                a0 + aa * (TAU * f * t + 0.5).sin(),
            )
        },
        |_| {},
    );
    assert_eq!(r.state, ResponseState::Lco, "{r:#?}");
    assert!(close(r.plunge.mean, h0, 0.01), "{}", r.plunge.mean);
    assert!(close(r.pitch.mean, a0, 0.01), "{}", r.pitch.mean);
    assert!(close(r.plunge_amplitude_m, ah, 0.02));
}

/// A wing resting off zero (5 mm, 1 deg, with encoder noise) is at rest from the start and
/// stays so: the rest window is judged on the samples it has had, before it is full.
#[test]
fn a_wing_resting_off_zero_is_at_rest_from_the_start() {
    let p = nata2();
    let mut an = LcoAnalyzer::new(&p, FS);
    let mut states = Vec::new();
    let r = run(
        &mut an,
        0.0,
        3.0,
        0.5,
        |_| (0.005, 1f64.to_radians()),
        |r| states.push((r.t_s, r.state)),
    );
    assert_eq!(r.state, ResponseState::AtRest, "{r:#?}");
    assert!(
        states.iter().all(|(_, s)| *s == ResponseState::AtRest),
        "{states:?}"
    );
    assert!((r.plunge.mean - 0.005).abs() < 5e-6, "{}", r.plunge.mean);
}
