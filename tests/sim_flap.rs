//! The trailing-edge flap in the simulator (issue 24): the servo, the flap's loads in the
//! equations of motion (against the linear model of `model::flap`), the flap encoder channel,
//! and recordings of the layout before the flap channel.

use flutterlab::model::aero::{AeroKind, AeroModel};
use flutterlab::model::flap::linear_model_from;
use flutterlab::model::{ModelConfig, Params, Profile};
use flutterlab::record::{RecordOptions, Recorder, Recording, SampleEncoding};
use flutterlab::sim::channels::N_CHANNELS_BEFORE_FLAP;
use flutterlab::sim::{Channel, N_CHANNELS, RigSim, Simulator};
use nalgebra::{DMatrix, DVector};
use std::borrow::Cow;
use std::sync::Arc;

fn linear(kind: AeroKind) -> ModelConfig {
    ModelConfig::linear(AeroModel::new(kind))
}

#[test]
fn a_wing_without_a_flap_ignores_the_command_and_reads_zero() {
    let profile = Profile::nata2();
    assert!(profile.flap.is_none());
    let mut sim = Simulator::new(&profile, linear(AeroKind::Section62));
    assert!(!sim.rig.has_flap());
    sim.rig.set_speed(8.0).unwrap();
    sim.rig.kick_plunge(0.005).unwrap();
    let mut reference = Simulator::new(&profile, linear(AeroKind::Section62));
    reference.rig.set_speed(8.0).unwrap();
    reference.rig.kick_plunge(0.005).unwrap();
    for k in 0..500 {
        if k == 10 {
            sim.set_flap_command(0.1);
        }
        let (t, s) = sim.next();
        let (tr, _) = reference.next();
        assert_eq!(t.flap_rad, 0.0);
        assert_eq!(t.flap_cmd_rad, 0.0);
        assert_eq!(s.get(Channel::Flap), 0.0);
        assert_eq!(t.h_m, tr.h_m, "the command must change nothing, sample {k}");
    }
}

#[test]
fn the_flap_channel_is_the_ninth_named_flap_in_rad() {
    assert_eq!(N_CHANNELS, 9);
    assert_eq!(Channel::Flap as usize, 8);
    assert_eq!(Channel::ALL[8], Channel::Flap);
    assert_eq!(Channel::Flap.name(), "flap");
    assert_eq!(Channel::Flap.unit(), "rad");
}

/// Wind off the flap makes no load: the servo alone, checked for its delay, its final value,
/// its limits and the encoder's quantisation.
#[test]
fn wind_off_the_servo_moves_the_flap_within_its_limits_after_the_delay() {
    let profile = Profile::nata2_flap();
    let flap = profile.flap.clone().unwrap();
    let mut sim = Simulator::new(&profile, linear(AeroKind::Section62));
    assert!(sim.rig.has_flap());
    let dt = sim.rig.sample_period_s();
    // A step far beyond the deflection limit: clamped to it, moved at the rate limit.
    sim.set_flap_command(1.0);
    let mut max_rate: f64 = 0.0;
    let mut max_flap: f64 = 0.0;
    let mut first_motion = None;
    for k in 1..=1000 {
        let (t, s) = sim.next();
        assert_eq!(t.flap_cmd_rad, flap.deflection_limit_rad);
        assert_eq!(t.h_m, 0.0, "wind off the flap must not move the wing");
        assert_eq!(t.alpha_rad, 0.0);
        if first_motion.is_none() && t.flap_rad != 0.0 {
            first_motion = Some(k as f64 * dt);
        }
        max_rate = max_rate.max(t.flap_rate_rad_s.abs());
        max_flap = max_flap.max(t.flap_rad.abs());
        let q = flap.encoder_rad_per_count;
        assert!((s.get(Channel::Flap) - t.flap_rad).abs() <= 0.5 * q + 1e-15);
        assert_eq!(s.get(Channel::Flap), s.counts[8] as f64 * q);
    }
    // It starts moving only after the delay (1 ms: the first sample after it).
    let first = first_motion.expect("the flap moved");
    assert!(first > flap.servo_delay_s, "moved at {first} s");
    assert!(
        max_rate <= flap.rate_limit_rad_s * (1.0 + 1e-9),
        "{max_rate}"
    );
    assert!(
        max_rate > 0.99 * flap.rate_limit_rad_s,
        "a step this large reaches the rate limit: {max_rate}"
    );
    let (t, _) = sim.next();
    assert!(
        (t.flap_rad - flap.deflection_limit_rad).abs() < 1e-6,
        "settles at the limit: {}",
        t.flap_rad
    );
    assert!(
        // (to the flap states' absolute tolerance, 1e-8 rad: the approach is asymptotic)
        max_flap <= flap.deflection_limit_rad + 1e-8,
        "the flap must not overshoot its deflection limit: {max_flap}"
    );
}

/// The linear model's response `x' = A x + B u(t - delay)` to a step command, by RK4 on a
/// fine grid.
fn linear_step_response(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    u: f64,
    delay: f64,
    t_end: f64,
) -> Vec<(f64, DVector<f64>)> {
    let n = a.nrows();
    let h = 1e-5;
    let mut x = DVector::zeros(n);
    let mut out = vec![(0.0, x.clone())];
    let steps = (t_end / h).round() as usize;
    let f = |t: f64, x: &DVector<f64>| {
        let uu = if t >= delay { u } else { 0.0 };
        a * x + b * uu
    };
    for k in 0..steps {
        let t = k as f64 * h;
        let k1 = f(t, &x);
        let k2 = f(t + h / 2.0, &(&x + &k1 * (h / 2.0)));
        let k3 = f(t + h / 2.0, &(&x + &k2 * (h / 2.0)));
        let k4 = f(t + h, &(&x + &k3 * h));
        x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        out.push(((k + 1) as f64 * h, x.clone()));
    }
    out
}

/// The flap's loads in the simulator's equations of motion are the linear model's: a small
/// step command (within the rate limit) at 8 m/s gives the same plunge, pitch and flap
/// history in every aerodynamic model.
#[test]
fn a_flap_step_moves_the_wing_as_the_linear_model_says_in_every_model() {
    let profile = Profile::nata2_flap();
    let flap = profile.flap.clone().unwrap();
    let params = Params::from_profile(&profile);
    let u = 0.02;
    let speed = 8.0;
    for kind in [
        AeroKind::QuasiSteady,
        AeroKind::Unsteady,
        AeroKind::Peters,
        AeroKind::Section62,
    ] {
        let config = linear(kind);
        let lm = linear_model_from(&params, &flap, config, speed).unwrap();
        let mut rig = RigSim::new(&profile, config);
        rig.set_speed(speed).unwrap();
        rig.set_flap_command(u);
        let t_end = 0.6;
        let reference = linear_step_response(&lm.a, &lm.b, u, lm.delay_s, t_end);
        let fb = lm.flap_index();
        let (mut h_max, mut err_h, mut err_a, mut err_b): (f64, f64, f64, f64) =
            (0.0, 0.0, 0.0, 0.0);
        let mut a_max: f64 = 0.0;
        rig.run(t_end, |tr| {
            let k = (tr.t_s / 1e-5).round() as usize;
            let x = &reference[k].1;
            h_max = h_max.max(x[0].abs());
            a_max = a_max.max(x[2].abs());
            err_h = err_h.max((tr.h_m - x[0]).abs());
            err_a = err_a.max((tr.alpha_rad - x[2]).abs());
            err_b = err_b.max((tr.flap_rad - x[fb]).abs());
        });
        assert!(
            h_max > 1e-5 && a_max > 1e-5,
            "{kind:?}: the flap moves the wing"
        );
        assert!(
            err_h < 1e-3 * h_max,
            "{kind:?}: plunge off by {err_h} of {h_max}"
        );
        assert!(
            err_a < 1e-3 * a_max,
            "{kind:?}: pitch off by {err_a} of {a_max}"
        );
        // (the reference switches the command on its 10 us grid)
        assert!(err_b < 1e-3 * u, "{kind:?}: flap off by {err_b}");
    }
}

/// A flap at rest with no command is not integrated: a run on the flap profile is the run
/// on the profile without it, sample for sample.
#[test]
fn a_flap_at_rest_changes_nothing() {
    let config = ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62));
    let mut with = RigSim::new(&Profile::nata2_flap(), config);
    let mut without = RigSim::new(&Profile::nata2(), config);
    for r in [&mut with, &mut without] {
        r.set_speed(13.0).unwrap();
        r.kick_plunge(0.01).unwrap();
    }
    for _ in 0..2000 {
        let (a, b) = (with.advance(), without.advance());
        assert_eq!(a.h_m, b.h_m);
        assert_eq!(a.alpha_rad, b.alpha_rad);
        assert_eq!(a.flap_rad, 0.0);
    }
}

/// Writes a recording as a build before the flap channel would have: the channel list, the
/// calibrations and the samples with 8 channels.
fn to_old_layout(bytes: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    {
        let mut w = mcap::Writer::new(std::io::Cursor::new(&mut out)).unwrap();
        let mut channels: std::collections::HashMap<u16, Arc<mcap::Channel>> = Default::default();
        for m in mcap::MessageStream::new(bytes).unwrap() {
            let m = m.unwrap();
            let ch = channels
                .entry(m.channel.id)
                .or_insert_with(|| {
                    let mut c = (*m.channel).clone();
                    for key in ["calibration.scale", "calibration.offset"] {
                        if let Some(v) = c.metadata.get_mut(key) {
                            let mut a: Vec<f64> = serde_json::from_str(v).unwrap();
                            a.truncate(N_CHANNELS_BEFORE_FLAP);
                            *v = serde_json::to_string(&a).unwrap();
                        }
                    }
                    Arc::new(c)
                })
                .clone();
            let data: Vec<u8> = match ch.topic.as_str() {
                "/profile" => {
                    let mut v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
                    v["channels"].as_array_mut().unwrap().truncate(8);
                    for key in ["scale", "offset"] {
                        v["calibration"][key].as_array_mut().unwrap().truncate(8);
                    }
                    serde_json::to_vec(&v).unwrap()
                }
                "/samples" if ch.message_encoding == "cdr" => m.data[..m.data.len() - 4].to_vec(),
                "/samples" => {
                    let mut v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
                    for key in ["counts", "values"] {
                        if let Some(o) = v.get_mut(key).and_then(|c| c.as_object_mut()) {
                            o.remove("flap");
                        }
                    }
                    serde_json::to_vec(&v).unwrap()
                }
                _ => m.data.to_vec(),
            };
            w.write(&mcap::Message {
                channel: ch,
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.publish_time,
                data: Cow::Owned(data),
            })
            .unwrap();
        }
        w.finish().unwrap();
    }
    out
}

#[test]
fn a_recording_made_before_the_flap_channel_opens_with_the_flap_zero_and_a_note() {
    let dir = tempfile::tempdir().unwrap();
    let profile = Profile::nata2_flap();
    for encoding in [SampleEncoding::Cdr, SampleEncoding::JsonBlocks] {
        let path = dir.path().join("new.mcap");
        let options = RecordOptions {
            sample_encoding: encoding,
            time_zero_unix_ns: Some(0),
            ..RecordOptions::default()
        };
        let mut rec = Recorder::create_with(&path, &profile, "sim", options).unwrap();
        let mut sim = Simulator::new(&profile, linear(AeroKind::Section62));
        sim.set_flap_command(0.05);
        let mut written = Vec::new();
        for _ in 0..300 {
            let (_, s) = sim.next();
            rec.write_sample(&s).unwrap();
            written.push(s);
        }
        rec.finish().unwrap();
        // This build's recording carries the flap and no note.
        let new = Recording::open(&path).unwrap();
        assert!(new.notes().is_empty());
        assert!(new.info().notes.is_empty());
        let read = new.read_samples().unwrap();
        assert_eq!(read, written, "{encoding:?}");
        assert!(read.last().unwrap().get(Channel::Flap) > 0.04);

        let old_path = dir.path().join("old.mcap");
        std::fs::write(&old_path, to_old_layout(&std::fs::read(&path).unwrap())).unwrap();
        let old = Recording::open(&old_path).unwrap();
        assert!(old.before_flap(), "{encoding:?}");
        let notes = old.notes();
        assert_eq!(notes.len(), 1);
        assert!(
            notes[0].contains("before the flap encoder channel"),
            "{notes:?}"
        );
        assert_eq!(old.info().notes, notes);
        assert_eq!(old.channel_names().len(), N_CHANNELS);
        assert_eq!(old.channel_names()[8], "flap");
        let samples = old.read_samples().unwrap();
        assert_eq!(samples.len(), written.len(), "{encoding:?}");
        for (s, w) in samples.iter().zip(&written) {
            assert_eq!(s.get(Channel::Flap), 0.0);
            assert_eq!(s.counts[8], 0);
            assert_eq!(s.counts[..8], w.counts[..8]);
            assert_eq!(s.values[..8], w.values[..8]);
        }
        // And it replays.
        use flutterlab::session::source::{Control, Source};
        let mut replay = flutterlab::session::ReplaySource::open(&old_path).unwrap();
        replay.control(&Control::SetPlaying(true)).unwrap();
        let mut out = Vec::new();
        replay.poll(0.0, &mut out);
        replay.poll(1000.0, &mut out);
        assert_eq!(out.len(), written.len(), "{encoding:?}");
        assert!(out.iter().all(|s| s.get(Channel::Flap) == 0.0));
        assert_eq!(
            out.last().unwrap().values[..8],
            written.last().unwrap().values[..8]
        );
    }
}

/// The flap states' looser tolerance (`sim::rig::FLAP_ERROR_WEIGHT`) against the same run held
/// to the wing's tolerance and against a reference at rtol 1e-11: a command every sample (a
/// 3 Hz sine of 5 deg with a ramp and a step on it, the kind a closed loop gives) from the
/// 13 m/s LCO (section-6.2, cam, Coulomb). The wing's and the flap's truth agree far below the
/// encoders' counts (plunge 5 um, pitch 9.6e-5 rad, flap 1.5e-3 rad), and
/// the default takes fewer steps than the tight weight.
#[test]
fn the_flap_states_looser_tolerance_keeps_the_wing_and_the_flap_exact() {
    use flutterlab::sim::Tolerances;
    let profile = Profile::nata2_flap();
    let model = ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62));
    let make = |weight: Option<f64>, rtol: f64| {
        let tol = Tolerances {
            rtol,
            atol: 1e-10 * rtol / 1e-8,
            ..Tolerances::default()
        };
        let mut rig = RigSim::new(&profile, model).with_tolerances(tol);
        if let Some(w) = weight {
            rig = rig.with_flap_error_weight(w);
        }
        rig.set_speed(13.0).unwrap();
        rig.kick_plunge(0.01).unwrap();
        rig
    };
    let command = |t: f64| {
        let mut u = 5f64.to_radians() * (2.0 * std::f64::consts::PI * 3.0 * t).sin();
        if t > 1.0 {
            u += 0.02 * (t - 1.0);
        }
        if t > 1.5 {
            u -= 2f64.to_radians();
        }
        u
    };
    let run = |mut rig: RigSim| {
        // 1 s of the LCO, then 2 s commanded.
        let mut out = Vec::new();
        for k in 0..3000 {
            let tr = rig.advance();
            if k >= 1000 {
                rig.set_flap_command(command(tr.t_s));
                out.push([tr.h_m, tr.alpha_rad, tr.flap_rad, tr.hdd_m_s2]);
            }
        }
        (out, rig.stats().steps)
    };
    let (loose, loose_steps) = run(make(None, 1e-8));
    let (tight, tight_steps) = run(make(Some(1.0), 1e-8));
    let (reference, _) = run(make(Some(1.0), 1e-11));
    let worst = |a: &[[f64; 4]], b: &[[f64; 4]], i: usize| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x[i] - y[i]).abs())
            .fold(0.0, f64::max)
    };
    let flap_peak = reference.iter().map(|x| x[2].abs()).fold(0.0, f64::max);
    assert!(
        flap_peak > 3f64.to_radians(),
        "the flap moved {flap_peak} rad"
    );
    for (name, run) in [("default", &loose), ("tight", &tight)] {
        let (dh, da, db) = (
            worst(run, &reference, 0),
            worst(run, &reference, 1),
            worst(run, &reference, 2),
        );
        eprintln!("{name}: |dh| {dh:.2e} m, |dalpha| {da:.2e} rad, |dbeta| {db:.2e} rad");
        // A thousandth of an encoder count or better on every axis.
        assert!(dh < 5e-9, "{name}: plunge off by {dh} m");
        assert!(da < 9.6e-8, "{name}: pitch off by {da} rad");
        assert!(db < 1.5e-6, "{name}: flap off by {db} rad");
    }
    eprintln!("steps: default {loose_steps}, tight {tight_steps}");
    assert!(
        loose_steps < tight_steps,
        "the looser flap tolerance took {loose_steps} steps, the tight {tight_steps}"
    );
}
