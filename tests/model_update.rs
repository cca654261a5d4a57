//! Model updating from a measured sweep (issue 25): a sweep simulated with a profile whose
//! Coulomb friction and pitch inertia differ from Table 3 (F_d +20 %, I_a -15 %), updated from
//! Table 3, recovers both within 5 % and its stable amplitudes within 1 %; another noise seed
//! (data it was not tuned on) does the same; a unit slip in the prior is refused or flagged;
//! bad keys and bad files are refused naming them; the written profile keeps its provenance and
//! never replaces a file.

use flutterlab::analysis::{LcoAnalyzer, Outcome};
use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Param, Profile};
use flutterlab::session::sweep::{Drive, Kick, Sweep, SweepPlan};
use flutterlab::session::update::{self as up, UpdateError};
use flutterlab::session::{Acquisition, SimSource, procedure};
use std::process::Command;

const F_D: &str = "damping.coulomb_f_d_n";
const I_A: &str = "inertia.i_a_kg_m2";

fn model() -> ModelConfig {
    ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62))
}

/// Table 3 with F_d +20 % and I_a -15 %.
fn truth() -> Profile {
    let mut p = Profile::nata2();
    p.damping.coulomb_f_d_n *= 1.2;
    p.inertia.i_a_kg_m2 *= 0.85;
    p
}

fn plan() -> SweepPlan {
    SweepPlan::new(
        vec![12.0, 13.0, 14.0],
        vec![Kick::plunge(0.004), Kick::plunge(0.012)],
    )
}

/// The sweep on the simulator of `profile` (sensor noise of `seed`), headless.
fn sweep(profile: &Profile, seed: Option<u64>) -> Sweep {
    let rate = profile.rig.sample_rate_hz;
    let mut src = SimSource::new(profile, model());
    if let Some(s) = seed {
        src = src.with_seed(s);
    }
    let mut acq =
        Acquisition::new(Box::new(src)).with_analyzer(Box::new(LcoAnalyzer::new(profile, rate)));
    let mut sw = Sweep::new(plan(), profile, Drive::Automatic, rate);
    procedure::run(&mut acq, &mut sw, 0.0, 20_000.0, |_| {}).expect("the sweep finishes");
    sw
}

fn update(sw: &Sweep, prior: &Profile, free: &str) -> up::Update {
    let data = up::data(sw.points(), &sw.speeds());
    let free = up::parse_free(free, prior).expect("good keys");
    up::fit(prior, model(), &plan(), data, &free).expect("the update runs")
}

fn value(u: &up::Update, key: &str) -> f64 {
    u.parameters
        .iter()
        .find(|f| f.key == key)
        .unwrap_or_else(|| panic!("{key} fitted: {:?}", u.refused))
        .value
}

/// Recovered within 5 %, stable amplitudes within 1 %, every outcome right.
fn check_recovered(u: &up::Update, sw: &Sweep) {
    let t = truth();
    let (fd, ia) = (value(u, F_D), value(u, I_A));
    assert!(
        (fd / t.damping.coulomb_f_d_n - 1.0).abs() < 0.05,
        "F_d {fd} against {}",
        t.damping.coulomb_f_d_n
    );
    assert!(
        (ia / t.inertia.i_a_kg_m2 - 1.0).abs() < 0.05,
        "I_a {ia} against {}",
        t.inertia.i_a_kg_m2
    );
    assert!(u.refused.is_empty(), "{:?}", u.refused);
    // The updated model's stable amplitudes against the measured ones, point by point.
    let mut lcos = 0;
    for (d, r) in u.data.points.iter().zip(&u.after_forward.runs) {
        assert_eq!(d.outcome, r.outcome, "point {}", d.point);
        if d.outcome == Outcome::Lco {
            lcos += 1;
            let a = d.amplitude_m.unwrap();
            assert!(
                (r.plunge_amplitude_m / a - 1.0).abs() < 0.01,
                "point {}: model {} against measured {a}",
                d.point,
                r.plunge_amplitude_m
            );
        }
    }
    assert!(lcos >= 4, "{lcos} LCO points");
    assert_eq!(u.after.outcomes_wrong, 0);
    // And per speed, the table's stable amplitude.
    for row in sw.speeds() {
        if let Some(a) = row.stable_amplitude_m {
            let m = u
                .data
                .points
                .iter()
                .zip(&u.after_forward.runs)
                .filter(|(d, r)| {
                    (d.speed_m_s - row.speed_m_s).abs() < 0.1 && r.outcome == Outcome::Lco
                })
                .map(|(_, r)| r.plunge_amplitude_m)
                .fold(0.0, f64::max);
            assert!(
                (m / a - 1.0).abs() < 0.01,
                "{} m/s: {m} against {a}",
                row.speed_m_s
            );
        }
    }
    // The start was wrong: the update improved it.
    assert!(u.before.outcomes_wrong > 0 || u.before.max_lco_amplitude_rel > 0.05);
    assert!(u.after.rms_amplitude_mm < 0.1 * u.before.rms_amplitude_mm);
    // Uncertainties and correlation are numbers.
    for f in &u.parameters {
        assert!(f.uncertainty.is_finite() && f.uncertainty >= 0.0, "{f:?}");
        // the truth within a few standard uncertainties, or the misfit at the noise level
        assert!(f.uncertainty < 0.05 * f.value.abs(), "{f:?}");
    }
    assert_eq!(u.correlation.len(), 2);
    assert!(u.correlation[0][1].abs() <= 1.0 && u.correlation[0][0] == 1.0);
}

#[test]
fn an_update_from_table_3_recovers_friction_and_pitch_inertia_of_the_sweep() {
    let sw = sweep(&truth(), None);
    let u = update(&sw, &Profile::nata2(), &format!("{F_D},{I_A}"));
    check_recovered(&u, &sw);
    // The JSON document: keyed like identify's, no NaN.
    let doc = up::report_json(&u);
    let p = &doc["parameters"][F_D];
    assert!(p["value"].is_f64() && p["uncertainty"].is_f64());
    assert_eq!(p["prior"].as_f64(), Some(2.0));
    assert!(!serde_json::to_string(&doc).unwrap().contains("NaN"));
    assert_eq!(doc["misfit"]["after"]["outcomes_wrong"], 0);
}

#[test]
fn another_noise_seed_gives_the_same_update() {
    // The sensor noise of another seed: data the update was not tuned on.
    let sw = sweep(&truth(), Some(4242));
    let u = update(&sw, &Profile::nata2(), &format!("{I_A},{F_D}"));
    check_recovered(&u, &sw);
}

#[test]
fn a_unit_slip_in_the_prior_is_refused_or_flagged() {
    let sw = sweep(&truth(), None);
    // I_a typed ten times too large (a slip of units or a digit).
    let mut prior = Profile::nata2();
    prior.inertia.i_a_kg_m2 *= 10.0;
    let u = update(&sw, &prior, &format!("{F_D},{I_A}"));
    let refused = u.refused.iter().any(|r| r.keys.iter().any(|k| k == I_A));
    let flagged = u.warnings.iter().any(|w| {
        (w.kind == "far_from_prior" && w.key.as_deref() == Some(I_A)) || w.kind == "outcomes_wrong"
    });
    assert!(refused || flagged, "{:?} {:?}", u.refused, u.warnings);
}

#[test]
fn bad_keys_are_refused_naming_the_key() {
    let p = Profile::nata2();
    let e = up::parse_free("damping.coulomb_f_d_n,damping.nope", &p).unwrap_err();
    assert!(matches!(&e, UpdateError::UnknownKey { key } if key == "damping.nope"));
    assert!(e.to_string().contains("`damping.nope`"), "{e}");
    let e = up::parse_free("name", &p).unwrap_err();
    assert!(
        matches!(&e, UpdateError::NotNumeric { key, .. } if key == "name"),
        "{e}"
    );
    assert!(e.to_string().contains("`name` is text"), "{e}");
    let e = up::parse_free("rig.sample_rate_hz", &p).unwrap_err();
    assert!(matches!(&e, UpdateError::NotFittable { .. }), "{e}");
    let e = up::parse_free("inertia.i_a_kg_m2, inertia.i_a_kg_m2", &p).unwrap_err();
    assert!(matches!(&e, UpdateError::Twice { .. }), "{e}");
    assert!(matches!(
        up::parse_free(" , ", &p),
        Err(UpdateError::NoFree)
    ));
    // The cam is its four terms.
    let cam = up::parse_free("stiffness.cam_nm", &p).unwrap();
    assert_eq!(cam, (0..4).map(Param::Cam).collect::<Vec<_>>());
}

#[test]
fn a_parameter_no_point_depends_on_is_refused_with_the_reason_and_the_rest_fitted() {
    let sw = sweep(&truth(), None);
    // Under Coulomb damping the viscous plunge damping ratio acts on nothing.
    let u = update(&sw, &Profile::nata2(), &format!("{F_D},damping.zeta_h"));
    let r = u
        .refused
        .iter()
        .find(|r| r.keys == ["damping.zeta_h"])
        .unwrap_or_else(|| panic!("{:?}", u.refused));
    assert!(
        r.reason.contains("no point depends on zeta_h"),
        "{}",
        r.reason
    );
    // F_d alone is fitted (I_a stays wrong, so only the trend is checked).
    let fd = value(&u, F_D);
    assert!(fd > Profile::nata2().damping.coulomb_f_d_n, "{fd}");
    assert!(u.after.rms_amplitude_mm < u.before.rms_amplitude_mm);
    // No points to compare: refused saying why.
    let data = up::data(sw.points(), &sw.speeds());
    let empty = up::Data {
        points: vec![],
        boundaries: vec![],
        unused: data.unused.clone(),
        total: 0,
    };
    let e = up::fit(
        &Profile::nata2(),
        model(),
        &plan(),
        empty,
        &[Param::CoulombFdN],
    )
    .unwrap_err();
    assert!(matches!(e, UpdateError::NoData { .. }), "{e}");
}

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_flutterlab"))
}

#[test]
fn the_command_writes_a_new_profile_with_provenance_and_never_over_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let truth_path = dir.path().join("truth.toml");
    std::fs::write(&truth_path, truth().to_toml_string()).unwrap();
    let rec = dir.path().join("s.mcap");
    let out = bin()
        .args(["sweep", "--sim", "--no-prediction", "--speeds", "12,13,14"])
        .args(["--kicks", "0.004,0.012", "--profile"])
        .arg(&truth_path)
        .arg("--out")
        .arg(&rec)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let nata2 = concat!(env!("CARGO_MANIFEST_DIR"), "/profiles/nata2.toml");
    let out = bin()
        .args(["update", "--json", "--profile", nata2, "--from"])
        .arg(&rec)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // The default output: beside the sweep, a new name.
    let written = dir.path().join("s.updated.toml");
    assert_eq!(doc["profile_written"], written.display().to_string());
    let text = std::fs::read_to_string(&written).unwrap();
    assert!(
        text.starts_with("# Updated by `flutterlab update`"),
        "{text}"
    );
    let p = Profile::from_toml_str(&text, "s.updated.toml").expect("reads back");
    let prov = &p.provenance[F_D];
    assert!(
        prov.contains("s.mcap") && prov.contains("points") && prov.contains("mm"),
        "{prov}"
    );
    let fd = doc["parameters"][F_D]["value"].as_f64().unwrap();
    assert_eq!(p.damping.coulomb_f_d_n, fd);
    assert!(p.uncertainty[F_D] > 0.0);
    // A second update: the next free name, the first file untouched.
    let out = bin()
        .args(["update", "--profile", nata2, "--from"])
        .arg(&rec)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(dir.path().join("s.updated-2.toml").exists());
    assert_eq!(std::fs::read_to_string(&written).unwrap(), text);
    // An existing --out is refused, naming it, and left as it was.
    let out = bin()
        .args(["update", "--profile", nata2, "--from"])
        .arg(&rec)
        .arg("--out")
        .arg(&written)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("s.updated.toml") && err.contains("--out"),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(&written).unwrap(), text);
    // A bad key, named.
    let out = bin()
        .args(["update", "--free", "damping.zeta_q", "--from"])
        .arg(&rec)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("`damping.zeta_q`"));
    // A recording that is not a sweep, named.
    let plain = dir.path().join("plain.mcap");
    let out = bin()
        .args(["record", "--sim", "--duration", "0.5", "--out"])
        .arg(&plain)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = bin()
        .args(["update", "--from"])
        .arg(&plain)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("plain.mcap") && err.contains("not a recorded sweep"),
        "{err}"
    );
}
