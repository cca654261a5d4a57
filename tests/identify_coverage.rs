//! The honesty of the identification's stated 1-sd uncertainties (issue 21): the same simulated
//! rig, a rig that is not Table 3 (its masses, stiffnesses and friction changed by 10-30 %),
//! identified with fresh sensor noise over 24 seeds (the `identify --sim --seed N` path, through
//! the library). Per parameter the truth must lie within one stated sd in at least half of the
//! runs (a 1-sd interval holds 68 %) and within four in every run, the method's own bias
//! included. The table of coverage and bias is printed (`--nocapture`) for docs/PHYSICS.md.

use flutterlab::analysis::identify::{PitchStaticFit, cam_moment};
use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Profile};
use flutterlab::session::identify::{self as id, Identification, StepResult};
use flutterlab::session::{Acquisition, SimSource};

const SEEDS: u64 = 24;

/// A rig unlike Table 3: each identified value changed by 10 to 30 %.
fn rig() -> Profile {
    let mut p = Profile::nata2();
    p.inertia.m_w_kg *= 1.20;
    p.inertia.x_w_m *= 0.80;
    p.inertia.i_w_kg_m2 *= 1.15;
    p.inertia.m_h_kg *= 1.10;
    p.inertia.i_a_kg_m2 *= 0.85;
    p.stiffness.k_h_n_m *= 1.25;
    p.stiffness.k_a_lin_nm_rad *= 0.80;
    for (k, f) in p.stiffness.cam_nm.iter_mut().zip([0.85, 1.20, 0.90, 1.15]) {
        *k *= f;
    }
    p.damping.zeta_a *= 1.20;
    p.damping.zeta_h *= 0.80;
    p.damping.coulomb_f_d_n *= 1.30;
    p.name = "a rig 10-30 % unlike Table 3".into();
    p.validate().expect("a valid rig");
    p
}

/// `identify --sim --seed N`'s session: the rig simulated with seed `seed`, the operator's
/// profile the rig itself (as `--sim --profile` does).
fn session(truth: &Profile, seed: u64) -> Identification {
    let model = ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62));
    let src = SimSource::new(truth, model).with_seed(seed);
    let mut acq = Acquisition::new(Box::new(src));
    id::rehearse(&mut acq, truth, truth.inertia.m_h_kg, 900.0).expect("the session finishes")
}

/// The truth of each checked value (as in tests/identify.rs): the profile's, except `k_a_lin`,
/// the least-squares slope of the true cam at the hold angles within 0.05 rad, and `zeta_a`,
/// the true `c_a` expressed with that `k_a_lin`; the cam's terms are the true cam's.
fn truths(truth: &Profile, statik: &PitchStaticFit) -> Vec<(String, f64)> {
    let cam = truth.stiffness.cam_nm;
    let small: Vec<f64> = statik
        .holds
        .iter()
        .map(|h| h.x)
        .filter(|a| a.abs() <= 0.051)
        .collect();
    let n = small.len() as f64;
    let ma = small.iter().sum::<f64>() / n;
    let mf = small.iter().map(|&a| cam_moment(&cam, a)).sum::<f64>() / n;
    let k_lin = small
        .iter()
        .map(|&a| (a - ma) * (cam_moment(&cam, a) - mf))
        .sum::<f64>()
        / small.iter().map(|&a| (a - ma).powi(2)).sum::<f64>();
    let c_a = 2.0
        * truth.damping.zeta_a
        * (truth.inertia.i_a_kg_m2 * truth.stiffness.k_a_lin_nm_rad).sqrt();
    let zeta = c_a / (2.0 * (truth.inertia.i_a_kg_m2 * k_lin).sqrt());
    let mut v: Vec<(String, f64)> = [
        ("inertia.m_w_kg", truth.inertia.m_w_kg),
        ("inertia.x_w_m", truth.inertia.x_w_m),
        ("inertia.i_w_kg_m2", truth.inertia.i_w_kg_m2),
        ("stiffness.k_h_n_m", truth.stiffness.k_h_n_m),
        ("stiffness.k_a_lin_nm_rad", k_lin),
        ("inertia.i_a_kg_m2", truth.inertia.i_a_kg_m2),
        ("damping.zeta_a", zeta),
        ("damping.coulomb_f_d_n", truth.damping.coulomb_f_d_n),
        ("inertia.m_h_kg", truth.inertia.m_h_kg),
    ]
    .into_iter()
    .map(|(k, t)| (k.to_string(), t))
    .collect();
    for (i, &k) in cam.iter().enumerate() {
        v.push((format!("stiffness.cam_nm[{i}]"), k));
    }
    v
}

/// (key, estimate, stated 1 sd, truth) for every checked value of a session.
fn compared(s: &Identification, truth: &Profile) -> Vec<(String, f64, f64, f64)> {
    let Some(StepResult::PitchStatic(statik)) = s.result(id::Step::PitchStatic) else {
        panic!("no static pitch result");
    };
    let rows = id::summary_rows(&s.identified(), truth);
    truths(truth, statik)
        .into_iter()
        .map(|(key, t)| {
            let r = rows
                .iter()
                .find(|r| r.key == key)
                .unwrap_or_else(|| panic!("{key} not identified"));
            (key, r.value, r.uncertainty, t)
        })
        .collect()
}

#[test]
fn stated_1_sd_uncertainties_cover_the_truth_over_24_seeds() {
    let truth = rig();
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get().min(4)) as u64;
    let runs: Vec<Vec<(String, f64, f64, f64)>> = std::thread::scope(|sc| {
        let handles: Vec<_> = (0..threads)
            .map(|k| {
                let truth = &truth;
                sc.spawn(move || {
                    (1..=SEEDS)
                        .filter(|s| s % threads == k)
                        .map(|seed| compared(&session(truth, seed), truth))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    });
    assert_eq!(runs.len() as u64, SEEDS);
    let keys: Vec<String> = runs[0].iter().map(|r| r.0.clone()).collect();
    let mut failures = Vec::new();
    eprintln!(
        "{:<26} {:>9} {:>9} {:>10} {:>10} {:>8}",
        "parameter", "in 1 sd", "in 2 sd", "bias %", "bias/sd", "max |z|"
    );
    for (i, key) in keys.iter().enumerate() {
        let z: Vec<f64> = runs.iter().map(|r| (r[i].1 - r[i].3) / r[i].2).collect();
        let rel: Vec<f64> = runs.iter().map(|r| (r[i].1 - r[i].3) / r[i].3).collect();
        let n = z.len() as f64;
        let in1 = z.iter().filter(|z| z.abs() <= 1.0).count();
        let in2 = z.iter().filter(|z| z.abs() <= 2.0).count();
        let bias = rel.iter().sum::<f64>() / n;
        let bias_sd = z.iter().sum::<f64>() / n;
        let worst = z.iter().fold(0.0f64, |m, z| m.max(z.abs()));
        eprintln!(
            "{key:<26} {:>8.0}% {:>8.0}% {:>+10.3} {:>+10.2} {worst:>8.2}",
            100.0 * in1 as f64 / n,
            100.0 * in2 as f64 / n,
            100.0 * bias,
            bias_sd,
        );
        assert!(z.iter().all(|z| z.is_finite()), "{key}: {z:?}");
        if 2 * in1 < z.len() || worst > 4.0 {
            failures.push(format!(
                "{key}: within 1 sd in {in1} of {}, largest |z| {worst:.2}",
                z.len()
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
