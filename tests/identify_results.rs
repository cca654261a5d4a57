//! What `flutterlab identify` writes and when it refuses (issue 21, "Results that are right or
//! refuse"): a profile is written only when every value is plausible (signs, magnitudes against
//! the current profile with the unit slip named, the sample rate, the profile's own checks,
//! the steps against each other) and every step gave its value, unless `--partial`; the
//! `[uncertainty]` table written holds expanded uncertainties at the stated coverage.

use flutterlab::model::Profile;
use flutterlab::model::profile::UNCERTAINTY_COVERAGE_K;
use flutterlab::session::identify as id;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

fn flutterlab(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flutterlab"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("flutterlab runs")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn json(out: &Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("not JSON ({e}): {}\nstderr: {}", stdout(out), stderr(out)))
}

/// One simulated session on the default profile, recorded: the JSON report of `--sim --out`,
/// the recording, the profile it wrote; made once for the whole file.
struct Session {
    _dir: tempfile::TempDir,
    mcap: PathBuf,
    report: serde_json::Value,
    written: PathBuf,
}

fn session() -> &'static Session {
    static S: OnceLock<Session> = OnceLock::new();
    S.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let mcap = dir.path().join("session.mcap");
        let written = dir.path().join("sim.toml");
        let out = flutterlab(&[
            "identify",
            "--sim",
            "--seed",
            "5",
            "--json",
            "--record",
            mcap.to_str().unwrap(),
            "--out",
            written.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{}", stderr(&out));
        Session {
            report: json(&out),
            _dir: dir,
            mcap,
            written,
        }
    })
}

/// The session's steps as CSV files in `dir`, each channel through `edit(step, column, value)`
/// (columns t_s, h_m, alpha_rad, fy_n, tz_nm).
fn write_csv(dir: &Path, edit: impl Fn(id::Step, &str, f64) -> f64) {
    let rec = flutterlab::record::Recording::open(&session().mcap).unwrap();
    let (records, _) = id::recorded_session(&rec).unwrap();
    std::fs::create_dir_all(dir).unwrap();
    for (step, r) in &records {
        let mut text = String::from("t_s,h_m,alpha_rad,fy_n,tz_nm\n");
        for i in 0..r.len() {
            text += &format!(
                "{:e},{:e},{:e},{:e},{:e}\n",
                edit(*step, "t_s", r.t(i)),
                edit(*step, "h_m", r.h_m[i]),
                edit(*step, "alpha_rad", r.alpha_rad[i]),
                edit(*step, "fy_n", r.fy_n[i]),
                edit(*step, "tz_nm", r.tz_nm[i])
            );
        }
        std::fs::write(dir.join(step.csv_file().unwrap()), text).unwrap();
    }
}

/// `identify --csv` on the session's files edited by `edit`, with `--out`: the output, and
/// whether the profile was written.
fn identify_csv(edit: impl Fn(id::Step, &str, f64) -> f64, extra: &[&str]) -> (Output, bool) {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("csv");
    write_csv(&csv, edit);
    let out_path = dir.path().join("out.toml");
    let mut args = vec![
        "identify",
        "--csv",
        csv.to_str().unwrap(),
        "--plunge-mass-kg",
        "10.25",
        "--out",
        out_path.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let out = flutterlab(&args);
    let written = out_path.exists();
    if written {
        // Whatever is written loads.
        let text = std::fs::read_to_string(&out_path).unwrap();
        Profile::from_toml_str(&text, "out.toml").expect("a written profile loads");
    }
    (out, written)
}

fn all_text(out: &Output) -> String {
    format!("{}\n{}", stdout(out), stderr(out))
}

#[test]
fn the_unedited_files_are_identified_and_written() {
    // The control for every refusal below: the same files, unedited, give a profile.
    let (out, written) = identify_csv(|_, _, v| v, &[]);
    assert!(out.status.success(), "{}", all_text(&out));
    assert!(written);
    assert!(!all_text(&out).contains("refused"), "{}", all_text(&out));
}

#[test]
fn a_reversed_force_is_refused_naming_the_channel_and_the_file() {
    // F_y reversed in plunge_static.csv: k_h was -2641.8 and F_d -2.0, written with exit 0.
    let (out, written) = identify_csv(
        |s, c, v| {
            if s == id::Step::PlungeStatic && c == "fy_n" {
                -v
            } else {
                v
            }
        },
        &["--json"],
    );
    assert_eq!(out.status.code(), Some(1), "{}", all_text(&out));
    assert!(!written, "nothing written");
    let doc = json(&out);
    let e = doc["steps"]["plunge_static"]["error"].as_str().unwrap();
    assert!(
        e.contains("plunge_static.csv")
            && e.contains("F_y")
            && e.contains("reversed")
            && e.contains("k_h"),
        "{e}"
    );
    // The decay falls back on the profile's k_h: its F_d stays positive.
    let f_d = doc["parameters"]["damping.coulomb_f_d_n"]["value"]
        .as_f64()
        .unwrap();
    assert!(f_d > 0.0, "{f_d}");
    assert!(stderr(&out).contains("plunge_static"), "{}", stderr(&out));
}

#[test]
fn a_reversed_moment_is_refused_for_the_pitch_steps() {
    // T_z reversed everywhere: negative k_a_lin, cam k1 and I_w, I_a were written.
    let (out, written) = identify_csv(|_, c, v| if c == "tz_nm" { -v } else { v }, &["--json"]);
    assert_eq!(out.status.code(), Some(1), "{}", all_text(&out));
    assert!(!written);
    let doc = json(&out);
    for step in ["pitch_inertia", "pitch_static"] {
        let e = doc["steps"][step]["error"].as_str().unwrap_or_default();
        assert!(
            e.contains(&format!("{step}.csv")) && e.contains("T_z") && e.contains("reversed"),
            "{step}: {e}"
        );
    }
    // A reversed balance is not "noisy (residual 0 % of the load)": the mass is negative.
    let e = doc["steps"]["pitch_inertia"]["error"].as_str().unwrap();
    assert!(e.contains("negative") && !e.contains("noisy"), "{e}");
    for (key, p) in doc["parameters"].as_object().unwrap() {
        let v = p["value"]
            .as_f64()
            .unwrap_or_else(|| p["value"][0].as_f64().unwrap());
        if key != "inertia.x_w_m" {
            assert!(v > 0.0, "{key} = {v}");
        }
    }
}

#[test]
fn a_sign_flipped_wing_mass_is_called_negative() {
    // F_y reversed in plunge_inertia.csv: the fit is clean, its mass negative.
    let (out, _) = identify_csv(
        |s, c, v| {
            if s == id::Step::PlungeInertia && c == "fy_n" {
                -v
            } else {
                v
            }
        },
        &["--json"],
    );
    let e = json(&out)["steps"]["plunge_inertia"]["error"]
        .as_str()
        .unwrap()
        .to_string();
    assert!(
        e.contains("wing mass m_w is negative") && e.contains("F_y") && e.contains("reversed"),
        "{e}"
    );
    assert!(!e.contains("noisy"), "{e}");
}

#[test]
fn a_force_in_kilonewtons_is_named() {
    // F_y in kN: m_w 0.00403 kg, k_h 2.64 N/m, F_d 0.002 N were written with exit 0.
    let (out, written) = identify_csv(
        |_, c, v| if c == "fy_n" { v * 1e-3 } else { v },
        &["--json"],
    );
    assert_eq!(out.status.code(), Some(1), "{}", all_text(&out));
    assert!(!written);
    let doc = json(&out);
    for step in ["plunge_inertia", "plunge_static"] {
        let e = doc["steps"][step]["error"].as_str().unwrap_or_default();
        assert!(
            e.contains(&format!("{step}.csv")) && e.contains("F_y looks like kN"),
            "{step}: {e}"
        );
    }
    // The pitch steps do not use F_y (the c.g. offset does, with the plunge inertia), nor does
    // the plunge decay, which then takes the profile's k_h: its F_d is right.
    assert!(doc["parameters"]["inertia.i_w_kg_m2"]["value"].is_number());
    let f_d = doc["parameters"]["damping.coulomb_f_d_n"]["value"]
        .as_f64()
        .unwrap();
    assert!((f_d - 2.0).abs() < 0.1, "{f_d}");
    assert!(doc["warnings"].to_string().contains("profile's k_h"));
}

#[test]
fn a_plunge_in_millimetres_is_named() {
    let (out, written) = identify_csv(|_, c, v| if c == "h_m" { v * 1e3 } else { v }, &["--json"]);
    assert_eq!(out.status.code(), Some(1), "{}", all_text(&out));
    assert!(!written);
    let doc = json(&out);
    for step in ["plunge_inertia", "plunge_static"] {
        let e = doc["steps"][step]["error"].as_str().unwrap_or_default();
        assert!(e.contains("h looks like mm"), "{step}: {e}");
    }
}

#[test]
fn an_absurd_scale_gives_no_number_that_is_not_one() {
    // F_y x 1e200: m_w 4.0e200 kg with uncertainty NaN was written with exit 0.
    let (out, written) = identify_csv(
        |_, c, v| if c == "fy_n" { v * 1e200 } else { v },
        &["--json"],
    );
    assert_eq!(out.status.code(), Some(1), "{}", all_text(&out));
    assert!(!written);
    let text = stdout(&out);
    assert!(!text.contains("NaN") && !text.contains("nan"), "{text}");
    let doc = json(&out);
    let e = doc["steps"]["plunge_inertia"]["error"].as_str().unwrap();
    assert!(e.contains("plunge_inertia.csv") && e.contains("F_y"), "{e}");
    assert!(doc["parameters"].get("inertia.m_w_kg").is_none(), "{doc}");
}

#[test]
fn a_time_column_in_milliseconds_is_named() {
    // t_s in ms: k_a_lin came out 16.61 (18 % low), nothing said about the sample step.
    let (out, written) = identify_csv(|_, c, v| if c == "t_s" { v * 1e3 } else { v }, &["--json"]);
    assert_eq!(out.status.code(), Some(1), "{}", all_text(&out));
    assert!(!written);
    let doc = json(&out);
    for step in [
        "plunge_inertia",
        "pitch_inertia",
        "plunge_static",
        "pitch_static",
        "pitch_decay",
        "plunge_decay",
    ] {
        let e = doc["steps"][step]["error"].as_str().unwrap_or_default();
        assert!(
            e.contains(&format!("{step}.csv"))
                && e.contains("t_s looks like ms")
                && e.contains("1000 Hz"),
            "{step}: {e}"
        );
    }
    assert!(
        doc["parameters"].get("stiffness.k_a_lin_nm_rad").is_none(),
        "{doc}"
    );
}

#[test]
fn a_sample_rate_unlike_the_profiles_is_said() {
    // Twice the profile's rate (time column halved): identified, with a warning naming both.
    let (out, _) = identify_csv(|_, c, v| if c == "t_s" { v * 0.5 } else { v }, &["--json"]);
    let doc = json(&out);
    let w = doc["warnings"].to_string();
    assert!(
        w.contains("sampled at 2000 Hz") && w.contains("1000 Hz"),
        "{w}"
    );
}

#[test]
fn a_typed_mass_below_the_wing_is_refused_before_writing() {
    // --plunge-mass-kg 0.001: written with exit 0, then refused on loading.
    let dir = tempfile::tempdir().unwrap();
    let out_path = dir.path().join("pm.toml");
    let out = flutterlab(&[
        "identify",
        "--from",
        session().mcap.to_str().unwrap(),
        "--plunge-mass-kg",
        "0.001",
        "--out",
        out_path.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1), "{}", all_text(&out));
    assert!(!out_path.exists());
    let e = stderr(&out);
    assert!(
        e.contains("would be refused on loading")
            && e.contains("exceeds the whole plunging mass")
            && e.contains("typed plunge mass"),
        "{e}"
    );
}

#[test]
fn from_a_recording_the_k_a_lin_warning_is_given_as_by_the_console() {
    let out = flutterlab(&[
        "identify",
        "--from",
        session().mcap.to_str().unwrap(),
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let w = json(&out)["warnings"].to_string();
    assert!(w.contains("is not its cam's linearisation"), "{w}");
    assert!(
        session().report["warnings"]
            .to_string()
            .contains("is not its cam's linearisation")
    );
}

#[test]
fn a_partial_session_names_what_is_missing_and_fails_unless_asked() {
    // A recording cut short and recovered: the steps after the cut have no result.
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(&session().mcap).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 5]).unwrap();
    let rec = dir.path().join("rec.mcap");
    let out = flutterlab(&[
        "recover",
        cut.to_str().unwrap(),
        "--out",
        rec.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let out_path = dir.path().join("partial.toml");
    let run = |extra: &[&str]| {
        let mut args = vec![
            "identify",
            "--from",
            rec.to_str().unwrap(),
            "--out",
            out_path.to_str().unwrap(),
            "--json",
        ];
        args.extend_from_slice(extra);
        flutterlab(&args)
    };
    let out = run(&[]);
    assert_eq!(out.status.code(), Some(1), "{}", all_text(&out));
    assert!(
        !out_path.exists(),
        "a partial result is not written unasked"
    );
    let doc = json(&out);
    let got = doc["parameters"].as_object().unwrap().len();
    assert!(got > 0 && got < 11, "{got} parameters");
    let e = doc["steps"]["plunge_mass"]["error"].as_str().unwrap();
    assert!(
        e.contains("rec.mcap") && e.contains("--plunge-mass-kg"),
        "{e}"
    );
    let e = doc["steps"]["plunge_decay"]["error"].as_str().unwrap();
    assert!(
        e.contains("rec.mcap") && e.contains("no accepted result of step 6"),
        "{e}"
    );
    assert!(
        stderr(&out).contains("--partial") && stderr(&out).contains("plunge_decay"),
        "{}",
        stderr(&out)
    );
    // Asked for, the partial result is written and says so.
    let out = run(&["--partial"]);
    assert!(out.status.success(), "{}", all_text(&out));
    let doc = json(&out);
    assert_eq!(doc["partial"], true);
    assert!(doc["warnings"].to_string().contains("partial result"));
    let text = std::fs::read_to_string(&out_path).unwrap();
    let p = Profile::from_toml_str(&text, "partial.toml").unwrap();
    assert!(
        !p.provenance.contains_key("damping.coulomb_f_d_n"),
        "{text}"
    );
    assert_eq!(
        p.damping.coulomb_f_d_n,
        Profile::nata2().damping.coulomb_f_d_n
    );
}

#[test]
fn a_missing_csv_file_fails_unless_a_partial_result_is_asked() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("csv");
    write_csv(&csv, |_, _, v| v);
    std::fs::remove_file(csv.join("plunge_decay.csv")).unwrap();
    let out_path = dir.path().join("out.toml");
    let args = [
        "identify",
        "--csv",
        csv.to_str().unwrap(),
        "--plunge-mass-kg",
        "10.25",
        "--out",
        out_path.to_str().unwrap(),
    ];
    let out = flutterlab(&args);
    assert_eq!(out.status.code(), Some(1), "{}", all_text(&out));
    assert!(!out_path.exists());
    assert!(stderr(&out).contains("plunge_decay"), "{}", stderr(&out));
    let mut with = args.to_vec();
    with.push("--partial");
    let out = flutterlab(&with);
    assert!(out.status.success(), "{}", all_text(&out));
    assert!(out_path.exists());
}

#[test]
fn the_uncertainty_table_written_holds_the_stated_coverage() {
    // The report gives 1-sd values; the profile's [uncertainty] holds U = k sd (k = 2), the
    // table's one meaning, so the prediction bands from it span +-2 sd.
    let s = session();
    let text = std::fs::read_to_string(&s.written).unwrap();
    let p = Profile::from_toml_str(&text, "sim.toml").unwrap();
    assert_eq!(UNCERTAINTY_COVERAGE_K, 2.0);
    let params = s.report["parameters"].as_object().unwrap();
    let mut checked = 0;
    for (key, v) in params {
        let Some(u) = v["uncertainty"].as_f64() else {
            continue;
        };
        let w = p.uncertainty[key.as_str()];
        assert!(
            (w - UNCERTAINTY_COVERAGE_K * u).abs() <= 1e-12 * w.abs(),
            "{key}: written {w}, 1 sd {u}"
        );
        assert!(
            (p.standard_uncertainty(key) - u).abs() <= 1e-12 * u.abs(),
            "{key}"
        );
        checked += 1;
    }
    assert_eq!(checked, 10, "{params:?}");
    let cam_u = params["stiffness.cam_nm"]["uncertainty"][2]
        .as_f64()
        .unwrap();
    assert!((p.uncertainty["stiffness.cam_nm[2]"] - 2.0 * cam_u).abs() <= 1e-12 * cam_u);
    // The bands go to the value -+ the table's entry.
    let bands = flutterlab::analysis::predict::band_profiles(&p).unwrap();
    let f_d = bands
        .iter()
        .filter(|b| b.key == "damping.coulomb_f_d_n")
        .map(|b| b.value)
        .collect::<Vec<_>>();
    let u = params["damping.coulomb_f_d_n"]["uncertainty"]
        .as_f64()
        .unwrap();
    let v = p.damping.coulomb_f_d_n;
    assert_eq!(f_d.len(), 2);
    assert!((f_d[0] - (v - 2.0 * u)).abs() < 1e-12 && (f_d[1] - (v + 2.0 * u)).abs() < 1e-12);
    // The shipped profile documents the same meaning.
    let shipped =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("profiles/nata2.toml"))
            .unwrap();
    let line = shipped
        .lines()
        .find(|l| l.starts_with("[uncertainty]"))
        .unwrap();
    assert!(line.contains("k = 2") && line.contains("2 sd"), "{line}");
}

#[test]
fn steps_that_disagree_are_refused_together() {
    // A typed mass of 5 kg passes the profile's checks (above the wing's 4 kg), but the plunge
    // decay rings at the frequency of a 10.2 kg carriage on k_h: refused, naming both.
    let dir = tempfile::tempdir().unwrap();
    let out_path = dir.path().join("m.toml");
    let out = flutterlab(&[
        "identify",
        "--from",
        session().mcap.to_str().unwrap(),
        "--plunge-mass-kg",
        "5",
        "--out",
        out_path.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(1), "{}", all_text(&out));
    assert!(!out_path.exists());
    let refused = json(&out)["refused"].to_string();
    assert!(
        refused.contains("the steps disagree")
            && refused.contains("m_h = 5 kg")
            && refused.contains("plunging mass of 10.2"),
        "{refused}"
    );
    // The recorded mass (10.25 kg) agrees.
    let out = flutterlab(&[
        "identify",
        "--from",
        session().mcap.to_str().unwrap(),
        "--json",
    ]);
    assert!(out.status.success(), "{}", all_text(&out));
    assert_eq!(json(&out)["refused"], serde_json::json!([]));
}
