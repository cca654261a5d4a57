//! Monte Carlo prediction bands (issue 25): the draws (independent and from a `[covariance]`),
//! determinism whatever the thread count, shards merged into exactly the unsharded document,
//! the refusals, the coverage on a toy whose truth is known, and the covariance identification
//! writes.

use flutterlab::analysis::identify::{Estimate, PitchStaticFit, cam_moment, lstsq};
use flutterlab::analysis::monte_carlo::{
    self as mc, McError, McSpec, Sampler, min_samples, percentiles,
};
use flutterlab::analysis::predict::PredictPlan;
use flutterlab::model::profile::Covariance;
use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Profile};
use flutterlab::session::identify::{StepResult, identified_profile};
use std::path::Path;
use std::process::{Command, Output};

fn flutterlab(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flutterlab"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("flutterlab runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn small_plan() -> PredictPlan {
    PredictPlan {
        duration_s: 20.0,
        bisect_tol_m: Some(1e-3),
        ..PredictPlan::new(
            ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62)),
            vec![11.0, 13.0],
            vec![0.003, 0.012],
        )
    }
}

/// The standard normal's distribution function (erfc by its Chebyshev fit, |error| < 1.2e-7).
fn phi(x: f64) -> f64 {
    let z = x.abs() / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.5 * z);
    let erfc = t
        * (-z * z - 1.26551223
            + t * (1.00002368
                + t * (0.37409196
                    + t * (0.09678418
                        + t * (-0.18628806
                            + t * (0.27886807
                                + t * (-1.13520398
                                    + t * (1.48851587 + t * (-0.82215223 + t * 0.17087277)))))))))
            .exp();
    if x >= 0.0 {
        1.0 - 0.5 * erfc
    } else {
        0.5 * erfc
    }
}

/// Table 3 with only `i_a` uncertain.
fn only_i_a(u: f64) -> Profile {
    let mut p = Profile::nata2();
    p.uncertainty.clear();
    p.uncertainty.insert("inertia.i_a_kg_m2".into(), u);
    p
}

#[test]
fn the_study_is_the_same_whatever_the_thread_count() {
    let p = Profile::nata2();
    let spec = McSpec {
        n: 12,
        seed: 3,
        coverage: 0.5,
    };
    let in_pool = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| mc::monte_carlo(&p, &small_plan(), &spec).unwrap())
    };
    let one = in_pool(1);
    assert_eq!(one, in_pool(3));
    // The band the sweep screen can draw: the central intervals.
    let env = one.0.envelope();
    for (e, s) in env.speeds.iter().zip(&one.0.speeds) {
        assert_eq!(
            e.stable_amplitude_m,
            s.stable_amplitude_m
                .low
                .zip(s.stable_amplitude_m.high)
                .map(|(l, h)| (l.value, h.value))
        );
        assert_eq!(e.stable_in_all, s.stable_amplitude_m.n == 12);
    }
    // Each sample's draw is its own stream's: the same in a shard.
    let shard = mc::run_samples(&p, &small_plan(), &spec, &[4, 9]).unwrap();
    assert_eq!(shard[0], one.1[4]);
    assert_eq!(shard[1], one.1[9]);
    // Another seed draws otherwise.
    let other = mc::run_samples(&p, &small_plan(), &McSpec { seed: 4, ..spec }, &[4]).unwrap();
    assert_ne!(other[0].values, one.1[4].values);
}

/// Coverage on a toy whose truth is known: the uncoupled pitch frequency
/// `sqrt(k_a_lin / I_a) / 2 pi`, decreasing in `I_a ~ N(mu, sd)`. The central interval of the
/// drawn frequencies holds, of the true distribution, the coverage asked within its stated
/// Monte Carlo standard error (4 of them: a 1-in-15 000 chance of failing by sampling), and
/// each end is within 4 of its standard errors of the exact quantile.
#[test]
fn the_central_interval_covers_as_stated_on_a_known_toy() {
    let u = 0.0025;
    let p = only_i_a(u);
    let sampler = Sampler::new(&p).unwrap();
    let (mu, sd) = (p.inertia.i_a_kg_m2, u / 2.0);
    let k = p.stiffness.k_a_lin_nm_rad;
    let f = |i_a: f64| (k / i_a).sqrt() / std::f64::consts::TAU;
    let n = 4000;
    for (seed, coverage, z) in [(1, 0.95, 1.959964), (2, 0.8, 1.281552), (3, 0.5, 0.674490)] {
        let freqs: Vec<f64> = (0..n)
            .map(|i| {
                let (drawn, values, attempts) = sampler.draw(&p, seed, i).unwrap();
                assert_eq!(attempts, 1);
                assert_eq!(values[0], drawn.inertia.i_a_kg_m2);
                drawn.uncoupled_frequencies_hz().1
            })
            .collect();
        let pc = percentiles(freqs.iter().copied(), coverage);
        let (lo, hi) = (pc.low.unwrap(), pc.high.unwrap());
        // The inertias the interval's ends stand for (f decreasing).
        let i_hi = k / (std::f64::consts::TAU * lo.value).powi(2);
        let i_lo = k / (std::f64::consts::TAU * hi.value).powi(2);
        let held = phi((i_hi - mu) / sd) - phi((i_lo - mu) / sd);
        let se = (coverage * (1.0 - coverage) / n as f64).sqrt();
        assert!(
            (held - coverage).abs() < 4.0 * se,
            "coverage {coverage}: the interval holds {held} of the truth (se {se})"
        );
        // The exact quantiles: f at mu -/+ z sd.
        for (q, exact) in [(lo, f(mu + z * sd)), (hi, f(mu - z * sd))] {
            assert!(q.mc_se > 0.0);
            assert!(
                (q.value - exact).abs() < 4.0 * q.mc_se,
                "coverage {coverage}: quantile {} = {} +- {}, exact {exact}",
                q.q,
                q.value,
                q.mc_se
            );
        }
    }
}

/// Two keys with a strong correlation: the draws' sample covariance matches the given one
/// within its sampling error, and a quantity of both (the pitch frequency of k_a_lin and I_a)
/// has a different band than with the same sds uncorrelated.
#[test]
fn a_covariance_is_drawn_as_given_and_changes_the_band() {
    let (uk, ui) = (1.0, 0.0025);
    let (sk, si) = (uk / 2.0, ui / 2.0);
    let rho = 0.9;
    let mut p = Profile::nata2();
    p.uncertainty.clear();
    p.uncertainty.insert("stiffness.k_a_lin_nm_rad".into(), uk);
    p.uncertainty.insert("inertia.i_a_kg_m2".into(), ui);
    let independent = p.clone();
    p.covariance = Some(Covariance {
        keys: vec![
            "inertia.i_a_kg_m2".into(),
            "stiffness.k_a_lin_nm_rad".into(),
        ],
        matrix: vec![vec![si * si, rho * si * sk], vec![rho * si * sk, sk * sk]],
    });
    p.validate().unwrap();
    let correlated = Sampler::new(&p).unwrap();
    assert_eq!(correlated.correlated.len(), 2);
    let uncorrelated = Sampler::new(&independent).unwrap();
    assert!(uncorrelated.correlated.is_empty());
    let n = 20_000;
    let draw = |s: &Sampler, prof: &Profile| -> Vec<Vec<f64>> {
        (0..n)
            .map(|i| s.draw(prof, 11, i).unwrap().1)
            .collect::<Vec<_>>()
    };
    // Keys in the profile's order: inertia.i_a_kg_m2, stiffness.k_a_lin_nm_rad.
    assert_eq!(correlated.keys[0], "inertia.i_a_kg_m2");
    let x = draw(&correlated, &p);
    let mean = |j: usize| x.iter().map(|v| v[j]).sum::<f64>() / n as f64;
    let (m0, m1) = (mean(0), mean(1));
    let cov = |a: usize, b: usize, ma: f64, mb: f64| {
        x.iter().map(|v| (v[a] - ma) * (v[b] - mb)).sum::<f64>() / (n - 1) as f64
    };
    let (c00, c11, c01) = (cov(0, 0, m0, m0), cov(1, 1, m1, m1), cov(0, 1, m0, m1));
    // Sampling sd of a variance: sqrt(2/n) relative; of a covariance: sqrt((1 + rho^2)/n)
    // of s_a s_b.
    let nf = n as f64;
    assert!(
        (c00 / (si * si) - 1.0).abs() < 4.0 * (2.0 / nf).sqrt(),
        "{c00}"
    );
    assert!(
        (c11 / (sk * sk) - 1.0).abs() < 4.0 * (2.0 / nf).sqrt(),
        "{c11}"
    );
    assert!(
        (c01 - rho * si * sk).abs() < 4.0 * ((1.0 + rho * rho) / nf).sqrt() * si * sk,
        "{c01} against {}",
        rho * si * sk
    );
    // The pitch frequency's band: narrower when k and I_a move together.
    let band = |s: &Sampler, prof: &Profile| {
        let f: Vec<f64> = (0..4000)
            .map(|i| s.draw(prof, 5, i).unwrap().0.uncoupled_frequencies_hz().1)
            .collect();
        let pc = percentiles(f.into_iter(), 0.95);
        let (lo, hi) = (pc.low.unwrap(), pc.high.unwrap());
        (hi.value - lo.value, hi.mc_se.hypot(lo.mc_se))
    };
    let (wc, ec) = band(&correlated, &p);
    let (wu, eu) = band(&uncorrelated, &independent);
    // Expected widths: relative sd of f is 0.5 sqrt(r_k^2 + r_i^2 - 2 rho r_k r_i).
    assert!(
        wu - wc > 4.0 * ec.hypot(eu),
        "correlated {wc} +- {ec}, not {wu} +- {eu}"
    );
}

#[test]
fn a_covariance_that_is_not_positive_semi_definite_is_refused_naming_the_table() {
    let base = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/profiles/nata2.toml"))
        .unwrap();
    // i_a: U 0.0025 (sd 0.00125); F_d: U 0.5 (sd 0.25). A correlation of 1.5.
    let text = format!(
        "{base}\n[covariance]\nkeys = [\"inertia.i_a_kg_m2\", \"damping.coulomb_f_d_n\"]\n\
         matrix = [[1.5625e-6, 4.6875e-4], [4.6875e-4, 0.0625]]\n"
    );
    let e = Profile::from_toml_str(&text, "bad.toml")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("bad.toml")
            && e.contains("covariance.matrix")
            && e.contains("not positive semi-definite"),
        "{e}"
    );
    // Not symmetric.
    let text = format!(
        "{base}\n[covariance]\nkeys = [\"inertia.i_a_kg_m2\", \"damping.coulomb_f_d_n\"]\n\
         matrix = [[1.5625e-6, 1e-5], [2e-5, 0.0625]]\n"
    );
    let e = Profile::from_toml_str(&text, "bad.toml")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("covariance.matrix") && e.contains("not symmetric"),
        "{e}"
    );
    // A variance that disagrees with [uncertainty].
    let text = format!(
        "{base}\n[covariance]\nkeys = [\"inertia.i_a_kg_m2\", \"damping.coulomb_f_d_n\"]\n\
         matrix = [[4e-6, 0.0], [0.0, 0.0625]]\n"
    );
    let e = Profile::from_toml_str(&text, "bad.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("uncertainty.inertia.i_a_kg_m2"), "{e}");
    // A consistent one is accepted, and a correlation of exactly 1 (semi-definite) too.
    let text = format!(
        "{base}\n[covariance]\nkeys = [\"inertia.i_a_kg_m2\", \"damping.coulomb_f_d_n\"]\n\
         matrix = [[1.5625e-6, 3.125e-4], [3.125e-4, 0.0625]]\n"
    );
    let p = Profile::from_toml_str(&text, "ok.toml").unwrap();
    let back = Profile::from_toml_str(&p.to_toml_string(), "again.toml").unwrap();
    assert_eq!(back.covariance, p.covariance);
    Sampler::new(&p).unwrap();
}

#[test]
fn too_few_samples_for_the_coverage_are_refused_with_the_reason() {
    let spec = McSpec {
        n: 40,
        seed: 1,
        coverage: 0.95,
    };
    assert_eq!(
        spec.validate(),
        Err(McError::TooFew {
            n: 40,
            coverage: 0.95,
            min: 120
        })
    );
    assert_eq!(min_samples(0.95), 120);
    let e = mc::monte_carlo(&Profile::nata2(), &small_plan(), &spec)
        .unwrap_err()
        .to_string();
    assert!(e.contains("N >= 120"), "{e}");
    let dir = tempfile::tempdir().unwrap();
    let o = flutterlab(
        dir.path(),
        &[
            "predict",
            "--monte-carlo",
            "40",
            "--speeds",
            "11",
            "--starts",
            "0.003",
        ],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("--monte-carlo: 40 samples are too few for a coverage of 0.95"),
        "{}",
        stderr(&o)
    );
    let o = flutterlab(
        dir.path(),
        &[
            "predict",
            "--monte-carlo",
            "40",
            "--coverage",
            "1.5",
            "--speeds",
            "11",
            "--starts",
            "0.003",
        ],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--coverage:"), "{}", stderr(&o));
    // A profile whose uncertainty draws mostly unphysical values is refused, not truncated
    // silently; a mildly truncated one counts its redraws.
    let only_zeta = |u: f64| {
        let mut p = Profile::nata2();
        p.uncertainty.clear();
        p.uncertainty.insert("damping.zeta_a".into(), u);
        p
    };
    // zeta_a = 0.0322 with sd 0.025: about 10 % of the draws are negative.
    let wide = only_zeta(0.05);
    let s = Sampler::new(&wide).unwrap();
    let redrawn: u32 = (0..200).map(|i| s.draw(&wide, 1, i).unwrap().2 - 1).sum();
    assert!((5..60).contains(&redrawn), "{redrawn}");
    let absurd = only_zeta(1e6);
    let e = Sampler::new(&absurd)
        .unwrap()
        .draw(&absurd, 1, 0)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("sample 0") && e.contains("damping.zeta_a"),
        "{e}"
    );
}

const STUDY: &[&str] = &[
    "predict",
    "--monte-carlo",
    "40",
    "--coverage",
    "0.8",
    "--seed",
    "5",
    "--speeds",
    "11,13",
    "--starts",
    "0.003,0.012",
    "--duration",
    "20",
    "--bisect-tol",
    "0.001",
];

fn with<'a>(extra: &[&'a str]) -> Vec<&'a str> {
    STUDY.iter().copied().chain(extra.iter().copied()).collect()
}

#[test]
fn three_shards_merge_into_exactly_the_unsharded_document_and_bad_sets_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let profile = concat!(env!("CARGO_MANIFEST_DIR"), "/profiles/nata2.toml");
    let mut base = with(&["--profile", profile]);
    let whole = flutterlab(
        d,
        &[base.clone(), vec!["--json", "--out", "whole.json"]].concat(),
    );
    assert!(whole.status.success(), "{}", stderr(&whole));
    for k in 1..=3 {
        let shard = format!("{k}/3");
        let out = format!("part-{k}.json");
        let o = flutterlab(
            d,
            &[base.clone(), vec!["--shard", &shard, "--out", &out]].concat(),
        );
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let merged = flutterlab(
        d,
        &[
            "predict-merge",
            "part-3.json",
            "part-1.json",
            "part-2.json",
            "--json",
            "--out",
            "merged.json",
        ],
    );
    assert!(merged.status.success(), "{}", stderr(&merged));
    assert_eq!(
        String::from_utf8(merged.stdout).unwrap(),
        String::from_utf8(whole.stdout).unwrap()
    );
    assert_eq!(
        std::fs::read(d.join("merged.json")).unwrap(),
        std::fs::read(d.join("whole.json")).unwrap()
    );
    let doc: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("whole.json")).unwrap()).unwrap();
    let m = &doc["monte_carlo"];
    assert_eq!(m["samples"], 40);
    assert!(m["coverage_mc_se"].as_f64().unwrap() > 0.0);
    let at13 = &m["speeds"][1]["stable_amplitude_m"];
    let (lo, med, hi) = (
        at13["low"]["value"].as_f64().unwrap(),
        at13["median"]["value"].as_f64().unwrap(),
        at13["high"]["value"].as_f64().unwrap(),
    );
    assert!(lo < med && med < hi, "{at13}");
    assert!(at13["median"]["mc_se"].as_f64().unwrap() > 0.0);
    let hist: u64 = m["onset_histogram"]
        .as_array()
        .unwrap()
        .iter()
        .map(|h| h["count"].as_u64().unwrap())
        .sum();
    assert_eq!(hist + m["onset_none"].as_u64().unwrap(), 40);

    // Never overwrite an existing output.
    let again = flutterlab(
        d,
        &[
            "predict-merge",
            "part-1.json",
            "part-2.json",
            "part-3.json",
            "--out",
            "merged.json",
        ],
    );
    assert_eq!(again.status.code(), Some(2));
    assert!(
        stderr(&again).contains("merged.json: --out: the file exists"),
        "{}",
        stderr(&again)
    );
    // A missing shard.
    let o = flutterlab(d, &["predict-merge", "part-1.json", "part-3.json"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("shard 2/3 missing"), "{}", stderr(&o));
    // A repeated one.
    std::fs::copy(d.join("part-2.json"), d.join("copy-2.json")).unwrap();
    let o = flutterlab(
        d,
        &[
            "predict-merge",
            "part-1.json",
            "part-2.json",
            "copy-2.json",
            "part-3.json",
        ],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("copy-2.json: shard 2/3 again (also part-2.json)"),
        "{}",
        stderr(&o)
    );
    // A shard of another study (another seed).
    base = with(&["--profile", profile]);
    let i = base.iter().position(|a| *a == "5").unwrap();
    base[i] = "6";
    let o = flutterlab(
        d,
        &[base, vec!["--shard", "2/3", "--out", "seed6-2.json"]].concat(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = flutterlab(
        d,
        &[
            "predict-merge",
            "part-1.json",
            "seed6-2.json",
            "part-3.json",
        ],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("seed6-2.json: a shard of another study than part-1.json")
            && stderr(&o).contains("differs in seed"),
        "{}",
        stderr(&o)
    );
    // A cut file: the line and column of the break.
    let text = std::fs::read_to_string(d.join("part-2.json")).unwrap();
    std::fs::write(d.join("cut-2.json"), &text[..text.len() / 2]).unwrap();
    let o = flutterlab(
        d,
        &["predict-merge", "part-1.json", "cut-2.json", "part-3.json"],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("cut-2.json: not a whole shard file")
            && stderr(&o).contains("line 1 column"),
        "{}",
        stderr(&o)
    );
    // An edited one: its fingerprint no longer matches.
    std::fs::write(
        d.join("edit-2.json"),
        text.replace("\"seed\":5", "\"seed\":7"),
    )
    .unwrap();
    let o = flutterlab(
        d,
        &["predict-merge", "part-1.json", "edit-2.json", "part-3.json"],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("edit-2.json: its fingerprint"),
        "{}",
        stderr(&o)
    );
    // The shard's output is refused before the work when it exists.
    let o = flutterlab(
        d,
        &[
            with(&["--profile", profile]),
            vec!["--shard", "1/3", "--out", "part-1.json"],
        ]
        .concat(),
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("part-1.json: --out: the file exists"),
        "{}",
        stderr(&o)
    );
}

/// The static pitch fit's covariance of the cam terms is written into the identified
/// profile's `[covariance]` (the fit's correlations at the written uncertainties), the profile
/// reads back, and the Monte Carlo draws the cam terms together from it.
#[test]
fn identification_writes_the_cam_covariance_and_the_monte_carlo_uses_it() {
    let cam = [18.7, 10.6, 933.5, 2302.1];
    // Holds from -0.3 to 0.3 rad with a deterministic "noise" of 0.02 N m.
    let xs: Vec<f64> = (-15..=15).map(|i| f64::from(i) * 0.02).collect();
    let rows: Vec<Vec<f64>> = xs
        .iter()
        .map(|&a| vec![a, a * a, a.powi(3), a.powi(4), 1.0])
        .collect();
    let y: Vec<f64> = xs
        .iter()
        .enumerate()
        .map(|(i, &a)| cam_moment(&cam, a) + 0.02 * ((i * 7 % 11) as f64 / 5.0 - 1.0))
        .collect();
    let fit = lstsq(&rows, &y).unwrap();
    let mut cam_cov = [[0.0; 4]; 4];
    for (i, row) in cam_cov.iter_mut().enumerate() {
        for (j, c) in row.iter_mut().enumerate() {
            *c = fit.cov[i][j];
        }
    }
    let r13 = cam_cov[0][2] / (cam_cov[0][0] * cam_cov[2][2]).sqrt();
    // k1 and k3 trade off strongly over these holds.
    assert!(r13 < -0.8, "{r13}");
    let statik = PitchStaticFit {
        cam: [0, 1, 2, 3].map(|i| Estimate::new(fit.coef[i], cam_cov[i][i].sqrt())),
        cam_cov,
        k_a_lin: Estimate::new(20.3, 0.1),
        offset_nm: fit.coef[4],
        resid_nm: fit.resid_rms,
        holds: vec![],
    };
    let values = StepResult::PitchStatic(statik).values();
    let written = identified_profile(&Profile::nata2(), &values, "identified", |_| String::new());
    let c = written
        .covariance
        .clone()
        .expect("a [covariance] is written");
    assert_eq!(
        c.keys,
        [0, 1, 2, 3].map(|i| format!("stiffness.cam_nm[{i}]"))
    );
    let w13 = c.matrix[0][2] / (c.matrix[0][0] * c.matrix[2][2]).sqrt();
    assert!((w13 - r13).abs() < 1e-12, "{w13} against {r13}");
    let back = Profile::from_toml_str(&written.to_toml_string(), "identified.toml").unwrap();
    assert_eq!(back.covariance, written.covariance);
    let s = Sampler::new(&back).unwrap();
    assert!(s.correlated.contains(&"stiffness.cam_nm[0]".to_string()));
    // The draws of k1 and k3 carry the correlation (sampling sd of r about (1 - r^2)/sqrt(n)).
    let k1 = s
        .keys
        .iter()
        .position(|k| k == "stiffness.cam_nm[0]")
        .unwrap();
    let k3 = s
        .keys
        .iter()
        .position(|k| k == "stiffness.cam_nm[2]")
        .unwrap();
    let n = 5000;
    let x: Vec<Vec<f64>> = (0..n)
        .map(|i| s.draw_values(&mut mc::SampleStream::new(2, i)))
        .collect();
    let m = |j: usize| x.iter().map(|v| v[j]).sum::<f64>() / n as f64;
    let (m1, m3) = (m(k1), m(k3));
    let sxy = x.iter().map(|v| (v[k1] - m1) * (v[k3] - m3)).sum::<f64>();
    let sxx = x.iter().map(|v| (v[k1] - m1).powi(2)).sum::<f64>();
    let syy = x.iter().map(|v| (v[k3] - m3).powi(2)).sum::<f64>();
    let r = sxy / (sxx * syy).sqrt();
    assert!(
        (r - r13).abs() < 4.0 * (1.0 - r13 * r13) / (n as f64).sqrt(),
        "{r} against {r13}"
    );
}

// The draws and the quantiles themselves.
#[test]
fn the_stream_depends_on_the_seed_and_the_index_only() {
    let a: Vec<u64> = (0..4)
        .map(|_| mc::SampleStream::new(7, 3).next_u64())
        .collect();
    assert!(a.windows(2).all(|w| w[0] == w[1]));
    assert_ne!(
        mc::SampleStream::new(7, 3).next_u64(),
        mc::SampleStream::new(7, 4).next_u64()
    );
    assert_ne!(
        mc::SampleStream::new(7, 3).next_u64(),
        mc::SampleStream::new(8, 3).next_u64()
    );
}

#[test]
fn normals_have_mean_zero_and_unit_variance() {
    let mut s = mc::SampleStream::new(1, 0);
    let n = 200_000;
    let z: Vec<f64> = (0..n).map(|_| s.normal()).collect();
    let m = z.iter().sum::<f64>() / n as f64;
    let v = z.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n as f64;
    // Sampling errors: 1/sqrt(n) = 0.0022 for the mean, sqrt(2/n) = 0.0032 for the variance.
    assert!(m.abs() < 4.0 * 0.0022, "{m}");
    assert!((v - 1.0).abs() < 4.0 * 0.0032, "{v}");
}

#[test]
fn the_minimum_samples_follow_the_coverage() {
    assert_eq!(min_samples(0.95), 120);
    assert_eq!(min_samples(0.8), 30);
    assert_eq!(min_samples(0.5), 12);
}

#[test]
fn quantiles_interpolate_and_bracket_their_error() {
    let x: Vec<f64> = (0..101).map(f64::from).collect();
    let q = mc::quantile(&x, 0.25);
    assert_eq!(q.value, 25.0);
    // n q = 25.25, sqrt(n q (1 - q)) = 4.35: order statistics 20 and 30 (1-based).
    assert_eq!(q.mc_se, 0.5 * (29.0 - 19.0));
}
