//! Every kind of bad profile gives an error naming the file, line, column and key, and saying
//! what is wrong.

use flutterlab::model::profile::{HODGES_TOML, NATA2_TOML};
use flutterlab::model::{Profile, ProfileError};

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

fn line_of(text: &str, needle: &str) -> usize {
    text.lines()
        .position(|l| l.contains(needle))
        .expect("needle present")
        + 1
}

#[test]
fn shipped_profiles_load_with_table_3_values() {
    let p = Profile::nata2();
    // PHYSICS.md Table 3.
    assert_eq!(p.inertia.m_w_kg, 4.03);
    assert_eq!(p.inertia.i_a_kg_m2, 0.0587);
    assert_eq!(p.spread("inertia.i_a_kg_m2"), 0.0025);
    assert_eq!(p.damping.coulomb_f_d_n, 2.0);
    assert_eq!(p.spread("damping.coulomb_f_d_n"), 0.5);
    assert_eq!(p.stiffness.cam_nm, [18.7, 10.6, 933.5, 2302.1]);
    assert_eq!(p.rig.sample_rate_hz, 1000.0);
    // Uncoupled frequencies: plunge 2.55 Hz, pitch 3.16 Hz.
    let (fh, fa) = p.uncoupled_frequencies_hz();
    assert!((fh - 2.55).abs() < 0.01, "{fh}");
    assert!((fa - 3.16).abs() < 0.01, "{fa}");
    let h = Profile::from_toml_str(HODGES_TOML, "hodges.toml").unwrap();
    assert!(h.nondimensional);
    assert!((h.omega_alpha() - 1.0).abs() < 1e-12);
}

#[test]
fn profile_round_trips_through_toml() {
    let p = Profile::nata2();
    let text = p.to_toml_string();
    let q = Profile::from_toml_str(&text, "roundtrip.toml").unwrap();
    assert_eq!(p, q);
}

#[test]
fn unknown_key_is_rejected_with_position() {
    let text = with("m_w_kg = 4.03", "m_w_kg = 4.03\nwing_colour = 3");
    let e = err(&text);
    assert_eq!(e.key.as_deref(), Some("wing_colour"), "{e}");
    let loc = e.location.clone().expect("location");
    assert_eq!(loc.line, line_of(&text, "wing_colour"));
    let msg = e.to_string();
    assert!(msg.starts_with("bad.toml:"), "{msg}");
    assert!(msg.contains("unknown field"), "{msg}");
}

#[test]
fn missing_key_is_named() {
    let text = with("k_h_n_m = 2641.8             # plunge springs\n", "");
    let e = err(&text);
    assert_eq!(e.key.as_deref(), Some("k_h_n_m"), "{e}");
    assert!(e.to_string().contains("missing"), "{e}");
}

#[test]
fn wrong_type_is_reported_at_its_line() {
    let text = with("m_h_kg = 10.25", "m_h_kg = \"heavy\"");
    let e = err(&text);
    let loc = e.location.clone().expect("location");
    assert_eq!(loc.line, line_of(&text, "m_h_kg"));
    assert!(loc.column > 1);
}

#[test]
fn syntax_error_has_line_and_column() {
    let text = with("[damping]", "[damping");
    let e = err(&text);
    let loc = e.location.clone().expect("location");
    assert_eq!(loc.line, line_of(&text, "[damping"));
}

fn physical(old: &str, new: &str, key: &str, why: &str) {
    let text = with(old, new);
    let e = err(&text);
    assert_eq!(e.key.as_deref(), Some(key), "{e}");
    let msg = e.to_string();
    assert!(msg.contains(why), "`{msg}` should say `{why}`");
    let loc = e
        .location
        .clone()
        .unwrap_or_else(|| panic!("no location: {e}"));
    assert_eq!(
        loc.line,
        line_of(&text, new.split('=').next().unwrap().trim())
    );
}

#[test]
fn physical_checks_name_the_key_and_the_reason() {
    physical(
        "m_w_kg = 4.03",
        "m_w_kg = -4.03",
        "inertia.m_w_kg",
        "must be positive",
    );
    physical(
        "i_a_kg_m2 = 0.0587",
        "i_a_kg_m2 = 0.0",
        "inertia.i_a_kg_m2",
        "must be positive",
    );
    physical(
        "k_h_n_m = 2641.8",
        "k_h_n_m = -1.0",
        "stiffness.k_h_n_m",
        "stiffness",
    );
    physical(
        "zeta_a = 0.0322",
        "zeta_a = 1.0",
        "damping.zeta_a",
        "0 <= zeta < 1",
    );
    physical(
        "zeta_h = 0.0416",
        "zeta_h = -0.1",
        "damping.zeta_h",
        "0 <= zeta < 1",
    );
    physical(
        "coulomb_f_d_n = 2.0",
        "coulomb_f_d_n = -2.0",
        "damping.coulomb_f_d_n",
        "cannot be negative",
    );
    physical(
        "sample_rate_hz = 1000.0",
        "sample_rate_hz = 5000.0",
        "rig.sample_rate_hz",
        "between 1 and 2000",
    );
    physical(
        "sample_rate_hz = 1000.0",
        "sample_rate_hz = 20.0",
        "rig.sample_rate_hz",
        "too slow",
    );
    physical(
        "m_w_kg = 4.03",
        "m_w_kg = 40.3",
        "inertia.m_w_kg",
        "exceeds the whole plunging mass",
    );
    physical(
        "pitch_axis_a = -0.5",
        "pitch_axis_a = -1.5",
        "geometry.pitch_axis_a",
        "on the chord",
    );
    physical(
        "plunge_encoder_m_per_count = 5.0e-6",
        "plunge_encoder_m_per_count = 0.0",
        "sensors.plunge_encoder_m_per_count",
        "non-zero",
    );
    physical(
        "balance_fy_noise_n = 0.05",
        "balance_fy_noise_n = -0.05",
        "sensors.balance_fy_noise_n",
        "non-negative",
    );
    physical(
        "plunge_alarm_m = 0.04",
        "plunge_alarm_m = 0.0",
        "limits.plunge_alarm_m",
        "must be positive",
    );
    physical(
        "rho_kg_m3 = 1.225",
        "rho_kg_m3 = nan",
        "air.rho_kg_m3",
        "finite",
    );
}

#[test]
fn uncertainty_must_name_a_parameter() {
    let text = with(
        "\"damping.coulomb_f_d_n\" = 0.5",
        "\"damping.coulomb_f_d_n\" = 0.5\n\"damping.fudge\" = 1.0",
    );
    let e = err(&text);
    assert_eq!(e.key.as_deref(), Some("uncertainty.damping.fudge"), "{e}");
    assert!(e.to_string().contains("names no parameter"), "{e}");
    assert_eq!(
        e.location.clone().unwrap().line,
        line_of(&text, "damping.fudge")
    );
}

#[test]
fn cam_polynomial_needs_four_terms() {
    let text = with(
        "cam_nm = [18.7, 10.6, 933.5, 2302.1]",
        "cam_nm = [18.7, 10.6, 933.5]",
    );
    let e = err(&text);
    assert!(e.location.is_some(), "{e}");
    assert_eq!(
        e.location.clone().unwrap().line,
        line_of(&text, "cam_nm = [18.7, 10.6, 933.5]")
    );
}
