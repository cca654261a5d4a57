//! "Table 3 as loaded": every value of the default profile, `profiles/nata2.toml`, read from
//! the file by the crate's profile loader (`Profile::from_toml_str`), against the numbers it
//! comes from.
//!
//! Each value carries, in a comment, the line it comes from: `ref:N` is line N of the physics
//! reference the project was given (its PHYSICS.md, distilled from the dissertation), `diss:N`
//! line N of the dissertation's text (Babbar, Texas A&M 2015; Table 3 is on lines 2588-2602).
//! Values that are the lab rig's and not in either (sensor resolutions and noise, limits) say
//! so. docs/PHYSICS.md lists the same table with the profile keys.

use flutterlab::model::{Param, Params, Profile};
use serde_json::Value;
use std::collections::BTreeMap;

const PROFILE: &str = "profiles/nata2.toml";

/// The default profile as the loader reads it from the file in the repository.
fn loaded() -> Profile {
    let path = format!("{}/{PROFILE}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    Profile::from_toml_str(&text, PROFILE).unwrap_or_else(|e| panic!("{e}"))
}

/// Table 3 (and the two reference values beside it, `rho` and `a`) by profile key.
fn table_3() -> Vec<(&'static str, f64)> {
    vec![
        // ref:11 "`rho` air density (kg/m^3, default 1.225; tunnel at 14-16 C)"; diss:1376
        // "tunnel temperature is maintained between 14°C and 16°C" (the density is not printed).
        ("air.rho_kg_m3", 1.225),
        // ref:12 "`b` semichord (0.149 m)"; diss:2602 "Geometric b : 0.149 m"
        ("geometry.semichord_m", 0.149),
        // ref:12 "`s` span (1.206 m)"; diss:2602 "S : 1.206 m"
        ("geometry.span_m", 1.206),
        // ref:13-14 "the rig pitches about the quarter chord, so `a = -1/2`"; diss:1278 eq 25
        // "a = −1/2"
        ("geometry.pitch_axis_a", -0.5),
        // ref:36 "m_w 4.03 kg"; diss:2590 "Inertial mw : 4.03 kg"
        ("inertia.m_w_kg", 4.03),
        // ref:36 "I_w 0.0260 kg m^2"; diss:2590 "Iw : 0.0260 kg m2"
        ("inertia.i_w_kg_m2", 0.0260),
        // ref:36 "x_w 0.0364 m"; diss:2590 "xw : 0.0364 m"
        ("inertia.x_w_m", 0.0364),
        // ref:36 "m_h 10.25 kg"; diss:2592 "mh : 10.25 kg"
        ("inertia.m_h_kg", 10.25),
        // ref:36 "I_a 0.0587 +/- 0.0025 kg m^2"; diss:2592 "Iα : 0.0587± 0.0025 kg m2"
        ("inertia.i_a_kg_m2", 0.0587),
        // ref:37 "k_h 2641.8 N/m"; diss:2596 "kh : 2641.8 N/m"
        ("stiffness.k_h_n_m", 2641.8),
        // ref:37 "k_a_lin 23.201 N m/rad"; diss:2596 "kα,l : 23.201 N/m" (unit garbled, ref:42)
        ("stiffness.k_a_lin_nm_rad", 23.201),
        // ref:37 "k1 18.7 N m/rad"; diss:2596 "k1 : 18.7 N/m" (unit garbled, ref:42)
        ("stiffness.cam_nm[0]", 18.7),
        // ref:37 "k2 10.6 N m/rad^2"; diss:2594 "k2 : 10.6 Nm/rad3"
        ("stiffness.cam_nm[1]", 10.6),
        // ref:37 "k3 933.5 N m/rad^3"; diss:2594 "k3 : 933.5 Nm/rad2"
        ("stiffness.cam_nm[2]", 933.5),
        // ref:37 "k4 2302.1 N m/rad^4"; diss:2594 "Stiffness k4 : 2302.1 Nm/rad"
        ("stiffness.cam_nm[3]", 2302.1),
        // ref:38 "zeta_a 0.0322"; diss:2598 "Damping ζα : 0.0322"
        ("damping.zeta_a", 0.0322),
        // ref:38 "zeta_h 0.0416 (viscous case)"; diss:2598 "ζh : 0.0416"
        ("damping.zeta_h", 0.0416),
        // ref:38 "F_d 2.0 +/- 0.5 N (Coulomb case)"; diss:2598 "Fd : 2.0± 0.5 N"
        ("damping.coulomb_f_d_n", 2.0),
        // ref:39 "CL_alpha 5.45 /rad"; diss:2600 "Aerodynamic CLα : 5.45"
        ("aero.cl_alpha_per_rad", 5.45),
        // ref:39 "CM_alpha 0.183 /rad"; diss:2600 "CMα : 0.183"
        ("aero.cm_alpha_per_rad", 0.183),
    ]
}

/// Table 3's two spreads, by the key they belong to.
fn table_3_spreads() -> Vec<(&'static str, f64)> {
    vec![
        // ref:36 "I_a 0.0587 +/- 0.0025 kg m^2"; diss:2592 "Iα : 0.0587± 0.0025 kg m2"
        ("inertia.i_a_kg_m2", 0.0025),
        // ref:38 "F_d 2.0 +/- 0.5 N"; diss:2598 "Fd : 2.0± 0.5 N"
        ("damping.coulomb_f_d_n", 0.5),
    ]
}

/// Everything else in the profile: the lab rig's values, not in the reference unless said.
fn rest_of_the_profile() -> Vec<(&'static str, f64)> {
    vec![
        // The lab rig's data acquisition rate.
        ("rig.sample_rate_hz", 1000.0),
        // The lab rig's optical plunge encoder: 5 um per count.
        ("sensors.plunge_encoder_m_per_count", 5.0e-6),
        // The lab rig's pitch encoder: 65536 counts per revolution, 2 pi / 65536 rad.
        ("sensors.pitch_encoder_rad_per_count", 9.587379924285257e-5),
        // The lab rig's balance, accelerometers and pitot: resolution and noise.
        ("sensors.balance_fy_n_per_count", 0.01),
        ("sensors.balance_fy_noise_n", 0.05),
        ("sensors.balance_tz_nm_per_count", 0.001),
        ("sensors.balance_tz_noise_nm", 0.005),
        ("sensors.accel_h_m_s2_per_count", 0.01),
        ("sensors.accel_h_noise_m_s2", 0.05),
        ("sensors.accel_a_rad_s2_per_count", 0.01),
        ("sensors.accel_a_noise_rad_s2", 0.2),
        ("sensors.pitot_pa_per_count", 0.05),
        ("sensors.pitot_noise_pa", 0.3),
        ("sensors.sniffer_v_per_count", 0.001),
        // ref:146 "about 22.5-24.5 V over -5..5 deg" (Fig 42): 0.2 V/deg = 36/pi V/rad.
        ("sensors.sniffer_v_per_rad", 11.459155902616464),
        // ref:146: the middle of 22.5-24.5 V.
        ("sensors.sniffer_offset_v", 23.5),
        ("sensors.sniffer_noise_v", 0.01),
        ("sensors.noise_seed", 1.0),
        // The lab's alarm limits: 40 mm in plunge, 0.35 rad (about 20 deg) in pitch.
        ("limits.plunge_alarm_m", 0.04),
        ("limits.pitch_alarm_rad", 0.35),
        // ref:161 "Tunnel: closed circuit, up to 50 m/s"; diss:1374 "a top speed of 50 m/s".
        ("limits.tunnel_speed_min_m_s", 0.0),
        ("limits.tunnel_speed_max_m_s", 50.0),
    ]
}

/// Every value of a profile by dotted key (array entries as `key[i]`, the quoted keys of
/// `[uncertainty]` as `uncertainty.<section.key>`).
fn leaves(p: &Profile) -> BTreeMap<String, Value> {
    fn walk(prefix: &str, v: &Value, out: &mut BTreeMap<String, Value>) {
        match v {
            Value::Object(m) => {
                for (k, v) in m {
                    let key = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    walk(&key, v, out);
                }
            }
            Value::Array(a) => {
                for (i, v) in a.iter().enumerate() {
                    walk(&format!("{prefix}[{i}]"), v, out);
                }
            }
            _ => {
                out.insert(prefix.to_string(), v.clone());
            }
        }
    }
    let mut out = BTreeMap::new();
    walk("", &serde_json::to_value(p).unwrap(), &mut out);
    out
}

fn number(leaves: &BTreeMap<String, Value>, key: &str) -> f64 {
    leaves
        .get(key)
        .unwrap_or_else(|| panic!("{PROFILE}: no value `{key}`"))
        .as_f64()
        .unwrap_or_else(|| panic!("{PROFILE}: `{key}` is not a number"))
}

#[test]
fn table_3_as_loaded() {
    let p = loaded();
    let v = leaves(&p);
    for (key, want) in table_3() {
        assert_eq!(number(&v, key), want, "{PROFILE}: `{key}` against Table 3");
    }
    for (key, want) in table_3_spreads() {
        assert_eq!(p.spread(key), want, "{PROFILE}: spread of `{key}`");
    }
    // The same through the typed fields, for the ones the physics reads most.
    assert_eq!(p.stiffness.cam_nm, [18.7, 10.6, 933.5, 2302.1]);
    assert_eq!(
        (p.inertia.m_w_kg, p.inertia.x_w_m, p.inertia.i_a_kg_m2),
        (4.03, 0.0364, 0.0587)
    );
    // ref:4: the default profile is the NATA II rig of the dissertation.
    assert_eq!(p.name, "NATA II (Table 3)");
    assert!(!p.nondimensional);
}

#[test]
fn table_3_reaches_the_model() {
    // Every model parameter (`Param::ALL`) is a Table 3 value (or rho, a), and the vector the
    // models are built from holds it as loaded.
    let p = loaded();
    let params = Params::from_profile(&p);
    let table: BTreeMap<&str, f64> = table_3().into_iter().collect();
    assert_eq!(
        table.len(),
        Param::ALL.len(),
        "Table 3 and the model's parameters differ in number"
    );
    for param in Param::ALL {
        let want = table
            .get(param.key())
            .unwrap_or_else(|| panic!("model parameter `{}` is not in Table 3", param.key()));
        assert_eq!(params[param], *want, "`{}` in the model", param.key());
    }
    // ref:44-45 "Uncoupled frequencies: plunge sqrt(k_h/m_h) = 2.55 Hz, pitch
    // sqrt(k_a_lin/I_a) = 3.16 Hz".
    let (fh, fa) = p.uncoupled_frequencies_hz();
    assert!((fh - 2.55).abs() < 0.01, "plunge {fh} Hz");
    assert!((fa - 3.16).abs() < 0.01, "pitch {fa} Hz");
    assert_eq!(p.omega_alpha(), (23.201f64 / 0.0587).sqrt());
    // The compiled-in copy (used outside the repository) is the file.
    assert_eq!(Profile::nata2(), p);
}

#[test]
fn every_value_of_the_profile_is_checked() {
    // A value added to the profile must be added here, with where it comes from.
    let p = loaded();
    let v = leaves(&p);
    let mut want: BTreeMap<String, f64> = table_3()
        .into_iter()
        .chain(rest_of_the_profile())
        .map(|(k, x)| (k.to_string(), x))
        .collect();
    for (k, x) in table_3_spreads() {
        want.insert(format!("uncertainty.{k}"), x);
    }
    let text = ["name", "description", "nondimensional"];
    let got: Vec<&String> = v.keys().filter(|k| !text.contains(&k.as_str())).collect();
    let expected: Vec<&String> = want.keys().collect();
    assert_eq!(
        got, expected,
        "{PROFILE}: the values in the file and the values this test knows differ"
    );
    for (key, x) in &want {
        assert_eq!(number(&v, key), *x, "{PROFILE}: `{key}`");
    }
    // The pitch encoder's resolution is one revolution in 65536 counts.
    let per_count = number(&v, "sensors.pitch_encoder_rad_per_count");
    assert!((per_count - std::f64::consts::TAU / 65536.0).abs() < 1e-20);
    // The sniffer slope is 0.2 V per degree.
    let slope = number(&v, "sensors.sniffer_v_per_rad");
    assert!((slope * std::f64::consts::PI / 180.0 - 0.2).abs() < 1e-12);
}
