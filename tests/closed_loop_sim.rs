//! Issue 24's demonstrations on the simulator, with a controller in the loop
//! (`session::closed_loop`, the loop `simulate --controller` runs):
//!
//! 1. time domain: an LQR design at 12 m/s; a linear, viscous run 3 % below its closed-loop
//!    flutter speed (from the discrete closed loop's spectral radius over speed) decays, 3 %
//!    above grows;
//! 2. from the 16.13 mm LCO at 13 m/s (section-6.2, cam, Coulomb), arming the controller brings
//!    the plunge amplitude under 0.5 mm within 5 s, the flap within its limits.
//!
//! The design is the control layer's (dlqr and the Kalman observer on `model::flap`'s linear
//! model, the weights of `flutterlab control design`'s defaults: Bryson's rule for 1 mm,
//! 20 mm/s, 0.01 rad, 0.2 rad/s and 0.1 rad of flap), with the loop's delay: one sample of the
//! loop's own and the servo's 1 ms.

use flutterlab::control::analysis::{LinearLaw, Plant, spectral_radius_with_delay};
use flutterlab::control::file::{ControllerFile, Provenance};
use flutterlab::control::observer::LqrDesign;
use flutterlab::control::{Channel as CtlChannel, Limits, LqrObserver};
use flutterlab::model::aero::{AeroKind, AeroModel};
use flutterlab::model::flap::linear_model_from;
use flutterlab::model::{ModelConfig, Params, Profile};
use flutterlab::session::closed_loop::{ClosedLoop, FlapFigures, LOOP_DELAY_SAMPLES, Measuring};
use flutterlab::sim::{RigSim, SensorModel, Truth};
use nalgebra::{DMatrix, DVector};

/// The open loop's p-method flutter speed, section-6.2 (PHYSICS.md), m/s.
const OPEN_LOOP_FLUTTER_M_S: f64 = 10.84;

fn aero() -> AeroModel {
    AeroModel::new(AeroKind::Section62)
}

fn diag(v: &[f64]) -> DMatrix<f64> {
    DMatrix::from_diagonal(&DVector::from_column_slice(v))
}

/// The linear plant at `speed` with the encoders (pitch, plunge, flap) as its outputs.
fn plant_at(profile: &Profile, speed: f64) -> Plant {
    let flap = profile.flap.as_ref().unwrap();
    let lm = linear_model_from(
        &Params::from_profile(profile),
        flap,
        ModelConfig::linear(aero()),
        speed,
    )
    .unwrap();
    let rows = [1usize, 0, 2];
    let mut c = DMatrix::zeros(rows.len(), lm.dim());
    for (i, r) in rows.iter().enumerate() {
        c.row_mut(i).copy_from(&lm.c.row(*r));
    }
    Plant {
        a: lm.a.clone(),
        b: DMatrix::from_column_slice(lm.dim(), 1, lm.b.as_slice()),
        c,
        channels: vec![CtlChannel::Alpha, CtlChannel::H, CtlChannel::Flap],
        dt_s: 1.0 / profile.rig.sample_rate_hz,
    }
}

/// The loop's whole delay: the loop's own sample and the servo's pure delay, s.
fn loop_delay_s(profile: &Profile) -> f64 {
    LOOP_DELAY_SAMPLES as f64 / profile.rig.sample_rate_hz
        + profile.flap.as_ref().unwrap().servo_delay_s
}

fn design(profile: &Profile, speed: f64) -> ControllerFile {
    let plant = plant_at(profile, speed);
    let n = plant.a.nrows();
    let mut q = vec![0.0; n];
    q[..4].copy_from_slice(&[1.0e6, 2.5e3, 1.0e4, 25.0]);
    let s = &profile.sensors;
    let flap = profile.flap.as_ref().unwrap();
    let quant = |c: f64| c * c / 12.0;
    let v = diag(&[
        quant(s.pitch_encoder_rad_per_count),
        quant(s.plunge_encoder_m_per_count),
        quant(flap.encoder_rad_per_count),
    ]);
    let mut w = vec![1e-12; n];
    w[1] = 1e-6;
    w[3] = 1e-4;
    let delay_samples = (loop_delay_s(profile) * profile.rig.sample_rate_hz).round() as usize;
    let obs = LqrObserver::design(&LqrDesign {
        plant,
        delay_samples,
        q: diag(&q),
        r: diag(&[100.0]),
        w: diag(&w),
        v,
    })
    .unwrap();
    ControllerFile::from_lqr(
        &obs,
        Limits {
            deflection_rad: flap.deflection_limit_rad,
            rate_rad_s: flap.rate_limit_rad_s,
        },
        speed,
        Provenance::default(),
    )
}

fn rho(profile: &Profile, law: &LinearLaw, speed: f64) -> f64 {
    spectral_radius_with_delay(&plant_at(profile, speed), law, loop_delay_s(profile)).unwrap()
}

/// The closed loop's flutter speed: the lowest speed (from 5 m/s) at which the discrete
/// closed loop's spectral radius reaches 1, to 1 mm/s.
fn closed_loop_flutter_speed(profile: &Profile, law: &LinearLaw) -> f64 {
    let mut lo = 5.0;
    assert!(rho(profile, law, lo) < 1.0);
    let mut hi = lo;
    while rho(profile, law, hi) < 1.0 {
        lo = hi;
        hi += 0.25;
        assert!(hi < 40.0, "no closed-loop flutter below 40 m/s");
    }
    while hi - lo > 1e-3 {
        let mid = 0.5 * (lo + hi);
        if rho(profile, law, mid) < 1.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// A run with the controller armed at `arm_at_s`: `f` sees every sample's truth.
#[allow(clippy::too_many_arguments)]
fn run(
    profile: &Profile,
    config: ModelConfig,
    speed: f64,
    h0: f64,
    file: &ControllerFile,
    arm_at_s: f64,
    duration_s: f64,
    mut f: impl FnMut(&Truth),
) -> FlapFigures {
    let mut rig = RigSim::new(profile, config);
    rig.set_speed(speed).unwrap();
    rig.set_state(h0, 0.0, 0.0, 0.0).unwrap();
    let mut sensors = SensorModel::new(profile);
    let dt = rig.sample_period_s();
    let mut cl = ClosedLoop::new(
        file.build_loop().unwrap(),
        Measuring::from_profile(profile),
        arm_at_s,
        dt,
    );
    let n = (duration_s / dt).round() as usize;
    for _ in 0..n {
        let t = rig.advance();
        cl.sim_step(&mut rig, &mut sensors, &t);
        f(&t);
    }
    assert_eq!(rig.trips(), 0, "the rig tripped: {:?}", rig.trip());
    cl.figures()
}

/// Half the peak-to-peak plunge over `[from, to)` of a history.
fn half_p2p(h: &[(f64, f64)], from: f64, to: f64) -> f64 {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for &(_, v) in h.iter().filter(|(t, _)| *t >= from && *t < to) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    0.5 * (hi - lo)
}

#[test]
fn demonstration_1_the_time_domain_agrees_with_the_closed_loop_flutter_speed() {
    let profile = Profile::nata2_flap();
    let file = design(&profile, 12.0);
    let law = file.linear().unwrap().unwrap();
    let u_cl = closed_loop_flutter_speed(&profile, &law);
    eprintln!(
        "closed-loop flutter speed {u_cl:.3} m/s (open loop {OPEN_LOOP_FLUTTER_M_S} m/s, +{:.1} %)",
        100.0 * (u_cl / OPEN_LOOP_FLUTTER_M_S - 1.0)
    );
    assert!(u_cl > OPEN_LOOP_FLUTTER_M_S, "{u_cl}");
    let config = ModelConfig::linear(aero());
    let mut amp = Vec::new();
    for factor in [0.97, 1.03] {
        let speed = factor * u_cl;
        let mut h = Vec::new();
        let duration = 20.0;
        // A start small enough for the flap to stay within its limits (linear), large against
        // the plunge encoder's 5 um count.
        let fig = run(&profile, config, speed, 2e-4, &file, 0.0, duration, |t| {
            h.push((t.t_s, t.h_m))
        });
        let early = half_p2p(&h, 0.0, 1.0);
        let late = half_p2p(&h, duration - 3.0, duration);
        eprintln!(
            "{factor} x {u_cl:.3} = {speed:.3} m/s: plunge {:.4} mm (0-1 s) -> {:.4} mm ({}-{} s); \
             flap max {:.3} deg, rate max {:.2} deg/s, saturated {:.3} s",
            early * 1e3,
            late * 1e3,
            duration - 3.0,
            duration,
            fig.flap_max_rad.to_degrees(),
            fig.flap_rate_max_rad_s.to_degrees(),
            fig.saturated_s
        );
        if factor < 1.0 {
            // The decay is the loop's, not the limits': the flap stays far inside them (the
            // command's chatter on the encoders' counts at the rate limit aside).
            assert!(
                fig.flap_max_rad < 0.1 * profile.flap.as_ref().unwrap().deflection_limit_rad,
                "{fig:?}"
            );
        }
        amp.push((early, late));
    }
    let (below, above) = (amp[0], amp[1]);
    assert!(
        below.1 < 0.5 * below.0,
        "3 % below the closed-loop flutter speed the motion must decay: {below:?}"
    );
    assert!(
        above.1 > 2.0 * above.0,
        "3 % above it the motion must grow: {above:?}"
    );
}

#[test]
fn demonstration_2_arming_the_controller_suppresses_the_13_m_s_lco() {
    let profile = Profile::nata2_flap();
    let flap = profile.flap.clone().unwrap();
    let file = design(&profile, 12.0);
    let config = ModelConfig::nonlinear(aero());
    let arm_at = 30.0;
    let mut h = Vec::new();
    let mut flap_max: f64 = 0.0;
    let mut rate_max: f64 = 0.0;
    let fig = run(
        &profile,
        config,
        13.0,
        0.01,
        &file,
        arm_at,
        arm_at + 10.0,
        |t| {
            h.push((t.t_s, t.h_m));
            flap_max = flap_max.max(t.flap_rad.abs());
            rate_max = rate_max.max(t.flap_rate_rad_s.abs());
        },
    );
    let lco = half_p2p(&h, arm_at - 5.0, arm_at);
    // The first time from which every 1 s window's amplitude stays under 0.5 mm.
    let mut settled = None;
    let mut t = arm_at;
    while t + 1.0 <= arm_at + 10.0 {
        if half_p2p(&h, t, t + 1.0) < 0.5e-3 {
            settled.get_or_insert(t);
        } else {
            settled = None;
        }
        t += 0.05;
    }
    let after5 = half_p2p(&h, arm_at + 4.0, arm_at + 5.0);
    eprintln!(
        "LCO before arming {:.3} mm; after arming: plunge amplitude under 0.5 mm from {} s \
         after arming, {:.4} mm over 4-5 s; flap max {:.3} deg (limit {:.1}), rate max {:.2} \
         deg/s (limit {:.1}), saturated {:.3} s",
        lco * 1e3,
        settled.map_or("never".to_string(), |s| format!("{:.2}", s - arm_at)),
        after5 * 1e3,
        flap_max.to_degrees(),
        flap.deflection_limit_rad.to_degrees(),
        rate_max.to_degrees(),
        flap.rate_limit_rad_s.to_degrees(),
        fig.saturated_s
    );
    assert!(
        (lco - 16.13e-3).abs() < 0.5e-3,
        "the 16.13 mm LCO at 13 m/s: {lco}"
    );
    let settled = settled.expect("the plunge amplitude must fall under 0.5 mm");
    assert!(
        settled - arm_at <= 4.0,
        "under 0.5 mm only {} s after arming",
        settled - arm_at
    );
    assert!(after5 < 0.5e-3, "{after5}");
    assert!(
        flap_max <= flap.deflection_limit_rad * (1.0 + 1e-9),
        "{flap_max}"
    );
    assert!(
        rate_max <= flap.rate_limit_rad_s * (1.0 + 1e-9),
        "{rate_max}"
    );
    assert_eq!(fig.flap_max_rad, flap_max);
}

fn flutterlab(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_flutterlab"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("runs the binary")
}

/// `simulate --controller`: the LCO suppressed from `--arm-at`, the flap figures in the JSON;
/// a profile without a flap and a controller for another sample rate refused.
#[test]
fn simulate_with_a_controller_suppresses_the_lco_and_refuses_what_cannot_run() {
    let profile = Profile::nata2_flap();
    let flap = profile.flap.clone().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.toml");
    let mut file = design(&profile, 12.0);
    std::fs::write(&path, file.to_toml().unwrap()).unwrap();
    let c = path.to_str().unwrap();
    let out = flutterlab(&[
        "simulate",
        "--profile",
        "profiles/nata2-flap.toml",
        "--speed",
        "13",
        "--h0",
        "0.01",
        "--duration",
        "12",
        "--arm-at",
        "6",
        "--controller",
        c,
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    eprintln!(
        "simulate --controller: plunge {} m over the last 5 s, flap max {} rad, rate max {} \
         rad/s, saturated {} s",
        v["plunge_amplitude_m"], v["flap_max_rad"], v["flap_rate_max_rad_s"], v["saturated_s"]
    );
    assert_eq!(v["arm_at_s"], 6.0);
    assert!(v["plunge_amplitude_m"].as_f64().unwrap() < 0.5e-3, "{v}");
    let fmax = v["flap_max_rad"].as_f64().unwrap();
    assert!(
        fmax > 0.0 && fmax <= flap.deflection_limit_rad * (1.0 + 1e-9),
        "{fmax}"
    );
    let rmax = v["flap_rate_max_rad_s"].as_f64().unwrap();
    assert!(
        rmax > 0.0 && rmax <= flap.rate_limit_rad_s * (1.0 + 1e-9),
        "{rmax}"
    );
    assert!(v["saturated_s"].as_f64().unwrap() >= 0.0);

    let refused = |args: &[&str], needles: &[&str]| {
        let out = flutterlab(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        for n in needles {
            assert!(err.contains(n), "`{n}` not in: {err}");
        }
    };
    // The default profile has no flap.
    refused(
        &["simulate", "--speed", "13", "--controller", c],
        &["--controller", "has no [flap] table"],
    );
    // A controller for 500 Hz on the rig's 1 kHz.
    file.sample_rate_hz = 500.0;
    let p500 = dir.path().join("c500.toml");
    std::fs::write(&p500, file.to_toml().unwrap()).unwrap();
    refused(
        &[
            "simulate",
            "--profile",
            "profiles/nata2-flap.toml",
            "--speed",
            "13",
            "--controller",
            p500.to_str().unwrap(),
        ],
        &["--controller", "500 Hz", "1000 Hz", "sample_rate_hz"],
    );
    // Arming outside the run.
    refused(
        &[
            "simulate",
            "--profile",
            "profiles/nata2-flap.toml",
            "--speed",
            "13",
            "--duration",
            "2",
            "--arm-at",
            "3",
            "--controller",
            c,
        ],
        &["--arm-at", "outside the run"],
    );
    // A file that is not a controller: its line named.
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "kind = \"lqr\"\nsample_rate_hz = \"fast\"\n").unwrap();
    refused(
        &[
            "simulate",
            "--speed",
            "13",
            "--controller",
            bad.to_str().unwrap(),
        ],
        &["--controller", "bad.toml", "line 2"],
    );
}
