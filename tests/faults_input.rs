//! Bad input that the model layer refuses: absurd profile values (named by their key, with
//! numbers printed sanely), a cam that does not restore over the alarm range, speeds outside
//! the tunnel's range, and a simulation that cannot loop forever whatever the speed.

use flutterlab::model::profile::{HODGES_TOML, NATA2_TOML, approx, num};
use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Profile, ProfileError};
use flutterlab::sim::RigSim;

fn with(old: &str, new: &str) -> String {
    assert!(
        NATA2_TOML.contains(old),
        "test setup: `{old}` not in nata2.toml"
    );
    NATA2_TOML.replacen(old, new, 1)
}

fn err(text: &str) -> ProfileError {
    Profile::from_toml_str(text, "bad.toml").expect_err("profile should be rejected")
}

/// The longest run of digits in `s`.
fn longest_digit_run(s: &str) -> usize {
    s.split(|c: char| !c.is_ascii_digit())
        .map(str::len)
        .max()
        .unwrap_or(0)
}

#[test]
fn an_absurd_stiffness_is_blamed_on_the_stiffness_with_sane_numbers() {
    for (old, new, key) in [
        ("k_h_n_m = 2641.8", "k_h_n_m = 1e300", "stiffness.k_h_n_m"),
        (
            "k_a_lin_nm_rad = 23.201",
            "k_a_lin_nm_rad = 1e300",
            "stiffness.k_a_lin_nm_rad",
        ),
    ] {
        let e = err(&with(old, new));
        let msg = e.to_string();
        assert_eq!(e.key.as_deref(), Some(key), "{msg}");
        assert!(msg.contains("1e300"), "{msg}");
        assert!(
            longest_digit_run(&msg) < 12,
            "numbers printed in full: {msg}"
        );
    }
    // A merely slow sample rate is still the rate's fault.
    let e = err(&with("sample_rate_hz = 1000.0", "sample_rate_hz = 20.0"));
    assert_eq!(e.key.as_deref(), Some("rig.sample_rate_hz"), "{e}");
    // Other huge values are printed in exponent form too.
    let e = err(&with("zeta_a = 0.0322", "zeta_a = 1e200"));
    assert!(e.to_string().contains("got 1e200"), "{e}");
    assert!(longest_digit_run(&e.to_string()) < 12, "{e}");
}

#[test]
fn numbers_in_messages_are_short() {
    assert_eq!(num(2641.8), "2641.8");
    assert_eq!(num(0.0), "0");
    assert_eq!(num(1e300), "1e300");
    assert_eq!(num(4.9711652371656626e148), "4.971e148");
    assert_eq!(num(-2.5e-9), "-2.5e-9");
    assert_eq!(num(f64::INFINITY), "inf");
    assert_eq!(approx(-0.23270000000000002), "-0.2327");
    assert_eq!(approx(0.0026544089000004522), "0.002654");
    assert_eq!(approx(1234.5678), "1235");
    assert_eq!(approx(4.9711652371656626e148), "4.971e148");
}

#[test]
fn a_cam_that_pushes_the_wing_away_within_the_alarm_range_is_refused() {
    let cam = "cam_nm = [18.7, 10.6, 933.5, 2302.1]";
    for bad in [
        "cam_nm = [18.7, 10.6, 933.5, 1e30]",
        // Softening so much that it turns round before 0.35 rad.
        "cam_nm = [18.7, 10.6, -300.0, 0.0]",
    ] {
        let e = err(&with(cam, bad));
        let msg = e.to_string();
        assert_eq!(e.key.as_deref(), Some("stiffness.cam_nm"), "{msg}");
        assert!(
            msg.contains("restore") && msg.contains("limits.pitch_alarm_rad"),
            "{msg}"
        );
        assert!(longest_digit_run(&msg) < 8, "{msg}");
    }
    // The built-in profiles restore over their alarm ranges.
    Profile::from_toml_str(NATA2_TOML, "nata2.toml").unwrap();
    Profile::from_toml_str(HODGES_TOML, "hodges.toml").unwrap();
}

#[test]
fn the_tunnel_speed_range_comes_from_the_profile() {
    let p = Profile::nata2();
    assert_eq!(p.limits.tunnel_speed_min_m_s, 0.0);
    assert_eq!(p.limits.tunnel_speed_max_m_s, 50.0);
    p.limits.check_speed("--speed", 13.0).unwrap();
    p.limits.check_speed("--speed", 50.0).unwrap();
    for bad in [1e25, 50.1, -1.0, f64::NAN, f64::INFINITY] {
        let e = p.limits.check_speed("--speed", bad).unwrap_err();
        assert!(
            e.starts_with("--speed: ") && e.contains("limits.tunnel_speed_max_m_s"),
            "{e}"
        );
        assert!(longest_digit_run(&e) < 12, "{e}");
    }
    // A profile without the keys (older files, recordings) gets 0 to 50 m/s.
    let old = NATA2_TOML
        .lines()
        .filter(|l| !l.starts_with("tunnel_speed_"))
        .collect::<Vec<_>>()
        .join("\n");
    assert_ne!(old, NATA2_TOML);
    let p = Profile::from_toml_str(&old, "old.toml").unwrap();
    assert_eq!(
        (p.limits.tunnel_speed_min_m_s, p.limits.tunnel_speed_max_m_s),
        (0.0, 50.0)
    );
    // A range that is no range is refused, naming the key.
    let e = err(&with(
        "tunnel_speed_max_m_s = 50.0",
        "tunnel_speed_max_m_s = 0.0",
    ));
    assert_eq!(e.key.as_deref(), Some("limits.tunnel_speed_max_m_s"), "{e}");
    let e = err(&with(
        "tunnel_speed_min_m_s = 0.0",
        "tunnel_speed_min_m_s = -5.0",
    ));
    assert_eq!(e.key.as_deref(), Some("limits.tunnel_speed_min_m_s"), "{e}");
}

#[test]
fn no_speed_makes_a_step_loop_forever() {
    // 1e25 m/s overflows the loads to NaN: the integrator used to retry the step forever.
    let p = Profile::nata2();
    let model = ModelConfig::nonlinear(AeroModel::new(AeroKind::Peters));
    // The simulated rig refuses such speeds outright...
    let mut rig = RigSim::new(&p, model);
    assert!(rig.set_speed(1e25).is_err());
    assert_eq!(rig.speed(), 0.0);
    // ...and a profile whose tunnel range takes them still cannot make a step loop forever.
    let mut wide = p.clone();
    wide.limits.tunnel_speed_max_m_s = f64::MAX;
    for u in [1e25, 1e200, f64::MAX] {
        let mut rig = RigSim::new(&wide, model);
        rig.set_speed(u).unwrap();
        rig.kick_plunge(0.01).unwrap();
        for _ in 0..5 {
            rig.advance();
        }
        let trip = rig.trip().expect("the simulated rig trips");
        assert!(!trip.reason.is_empty());
        assert!(
            rig.truth().h_m.is_finite(),
            "released at rest inside its stops"
        );
    }
}
