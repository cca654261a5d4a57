//! `flutterlab bench`: the simulator's real-time factor and the p-method's time on the standard
//! cases (one thread), what a harmonic gust costs the simulator, the time of the predicted gust
//! response over 31 frequencies, and the time of `flutterlab predict --no-bisect` on its
//! default grid (every core). The criterion benches in `benches/` measure the same with
//! statistics.

use super::simulate::{DEFAULT_TAIL_S, Plan, simulate};
use super::{CliError, load_profile};
use crate::model::flutter::{PMethod, SpeedRange, VgTable};
use crate::model::{AeroKind, AeroModel, Gust, GustModel, ModelConfig, Profile};
use crate::sim::RigSim;
use crate::sim::integrator::Tolerances;
use clap::Args;
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Parameter profile (TOML); the built-in copy of profiles/nata2.toml when that default
    /// is not in the working directory.
    #[arg(long, default_value = "profiles/nata2.toml")]
    pub profile: PathBuf,
    /// Simulated seconds timed per time-domain case.
    #[arg(long, default_value_t = 120.0)]
    pub sim_seconds: f64,
    /// Repetitions of every case: the time-domain cases time this many consecutive stretches
    /// of --sim-seconds, the p-method this many tables (best and median are reported; the
    /// best is what the machine can do, the median how noisy it is).
    #[arg(long, default_value_t = 20)]
    pub repeats: usize,
    /// Print one JSON document.
    #[arg(long)]
    pub json: bool,
    /// Only the rig loop's latency over the emulator's pty: from a sample frame's arrival to
    /// the departure of the flap command answering it (mean, p99, max in us), on
    /// profiles/nata2-flap.toml's simulator.
    #[arg(long)]
    pub rig_latency: bool,
    /// Seconds of streaming timed by --rig-latency.
    #[arg(long, default_value_t = 10.0)]
    pub rig_seconds: f64,
}

#[derive(Debug, Serialize)]
struct TimeDomainCase {
    name: String,
    speed_m_s: f64,
    rtol: f64,
    simulated_s: f64,
    /// Wall time of the fastest stretch, s.
    wall_s: f64,
    /// Best of the stretches.
    real_time_factor: f64,
    median_real_time_factor: f64,
    repeats: usize,
    /// Per stretch.
    steps: u64,
    rhs_evaluations: u64,
    events: u64,
    target_real_time_factor: f64,
}

/// `flutterlab simulate`'s own loop (sensors and live analysis) against the integrator alone,
/// on the same run from the same start.
#[derive(Debug, Serialize)]
struct SimulatePathCase {
    name: String,
    simulated_s: f64,
    repeats: usize,
    /// Best real-time factor of the integrator alone (`RigSim::run`).
    integrator_real_time_factor: f64,
    /// Best real-time factor of `flutterlab simulate`'s loop.
    simulate_real_time_factor: f64,
    median_simulate_real_time_factor: f64,
    /// Best over best.
    ratio: f64,
    /// Median over median.
    median_ratio: f64,
    /// `simulate` keeps at least this share of the integrator's rate.
    target_min_ratio: f64,
}

/// `flutterlab simulate --speed 13 --h0 0.005 --duration SECONDS` against the integrator
/// alone on the same run, alternating the two `repeats` times.
fn simulate_path_case(
    profile: &Profile,
    seconds: f64,
    repeats: usize,
) -> Result<SimulatePathCase, CliError> {
    let model = ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62));
    let plan = Plan {
        model,
        gust: None,
        speed: 13.0,
        h0: 0.005,
        alpha0: 0.0,
        duration: seconds,
        tail: DEFAULT_TAIL_S.min(seconds),
        controller: None,
    };
    let repeats = repeats.max(1);
    let (mut alone, mut path) = (Vec::with_capacity(repeats), Vec::with_capacity(repeats));
    let mut sink = 0.0;
    for _ in 0..repeats {
        let start = Instant::now();
        let mut sim = RigSim::new(profile, model);
        sim.set_speed(plan.speed)
            .map_err(|e| CliError::failure(e.to_string()))?;
        sim.set_state(plan.h0, 0.0, 0.0, 0.0)
            .map_err(|e| CliError::failure(e.to_string()))?;
        sim.run(seconds, |t| sink += t.h_m);
        alone.push(start.elapsed().as_secs_f64());
        let r = simulate(profile, &plan, None, None)?;
        sink += r.simulated_s;
        path.push(r.wall_s);
    }
    std::hint::black_box(sink);
    alone.sort_by(f64::total_cmp);
    path.sort_by(f64::total_cmp);
    let (a_best, a_med) = (alone[0], alone[repeats / 2]);
    let (p_best, p_med) = (path[0], path[repeats / 2]);
    Ok(SimulatePathCase {
        name: "flutterlab simulate (sensors + live analysis) vs integrator".into(),
        simulated_s: seconds,
        repeats,
        integrator_real_time_factor: seconds / a_best,
        simulate_real_time_factor: seconds / p_best,
        median_simulate_real_time_factor: seconds / p_med,
        ratio: a_best / p_best,
        median_ratio: a_med / p_med,
        target_min_ratio: 0.5,
    })
}

#[derive(Debug, Serialize)]
struct PMethodCase {
    name: String,
    speeds: usize,
    best_ms: f64,
    median_ms: f64,
    target_ms: f64,
}

#[derive(Debug, Serialize)]
struct PredictCase {
    name: String,
    runs: usize,
    /// Simulated seconds per prediction (runs that ended early count what they ran).
    simulated_s: f64,
    threads: usize,
    best_s: f64,
    median_s: f64,
    repeats: usize,
    target_s: f64,
}

/// What a gust costs the simulator: a case with a gust against the same without.
#[derive(Debug, Serialize)]
struct GustCostCase {
    name: String,
    /// Best real-time factor with the gust over the best without.
    real_time_factor_ratio: f64,
    median_real_time_factor_ratio: f64,
    /// The ratio must not fall below this (a gust costs at most 20 %).
    target_min_ratio: f64,
}

#[derive(Debug, Serialize)]
struct GustResponseCase {
    name: String,
    frequencies: usize,
    gust_models: usize,
    best_ms: f64,
    median_ms: f64,
    target_ms: f64,
}

/// What the flap and its controller cost (issue 24): the plain model against the same with
/// the optional code in place (a profile with a `[flap]` table, the flap at rest), a
/// controller's step, and a closed-loop run against the open loop.
#[derive(Debug, Serialize)]
struct ControlCase {
    name: String,
    /// Best and median of the measured quantity (a rate ratio, or a step's time in us).
    best: f64,
    median: f64,
    unit: &'static str,
    /// `>=` for ratios, `<` for times.
    target: f64,
    detail: String,
}

#[derive(Debug, Serialize)]
struct BenchReport {
    time_domain: Vec<TimeDomainCase>,
    simulate_path: Vec<SimulatePathCase>,
    gust_cost: Vec<GustCostCase>,
    p_method: Vec<PMethodCase>,
    gust_response: Vec<GustResponseCase>,
    predict: Vec<PredictCase>,
    control: Vec<ControlCase>,
}

/// The bench's harmonic gust: 3 Hz (near the pitch frequency), 0.5 deg.
fn bench_gust() -> Gust {
    Gust::harmonic_deg(3.0, 0.5)
}

#[allow(clippy::too_many_arguments)]
fn time_domain(
    profile: &Profile,
    name: &str,
    model: ModelConfig,
    (speed, kick): (f64, f64),
    gust: Option<&Gust>,
    seconds: f64,
    repeats: usize,
    target: f64,
) -> TimeDomainCase {
    let tol = Tolerances::default();
    let mut sim = RigSim::new(profile, model).with_tolerances(tol);
    sim.set_speed(speed)
        .expect("the bench's speeds are in range");
    sim.kick_plunge(kick)
        .expect("the bench's kicks are within the stops");
    if let Some(g) = gust {
        sim.set_gust_input(g).expect("the bench's gust is valid");
    }
    // Settle into the limit cycle before timing.
    let mut sink = 0.0;
    sim.run(30.0, |t| sink += t.h_m);
    let repeats = repeats.max(1);
    let mut walls = Vec::with_capacity(repeats);
    let before = sim.stats();
    for _ in 0..repeats {
        let start = Instant::now();
        sim.run(seconds, |t| sink += t.h_m);
        walls.push(start.elapsed().as_secs_f64());
    }
    std::hint::black_box(sink);
    let after = sim.stats();
    walls.sort_by(f64::total_cmp);
    let (wall, median) = (walls[0], walls[walls.len() / 2]);
    let per = |a: u64, b: u64| (a - b) / repeats as u64;
    TimeDomainCase {
        name: name.to_string(),
        speed_m_s: speed,
        rtol: tol.rtol,
        simulated_s: seconds,
        wall_s: wall,
        real_time_factor: seconds / wall,
        median_real_time_factor: seconds / median,
        repeats,
        steps: per(after.steps, before.steps),
        rhs_evaluations: per(after.rhs_evals, before.rhs_evals),
        events: per(after.events, before.events),
        target_real_time_factor: target,
    }
}

fn p_method(profile: &Profile, repeats: usize) -> Result<PMethodCase, CliError> {
    let aero = AeroModel::new(AeroKind::Peters);
    let range = SpeedRange::new(0.1, 30.0, (30.0 - 0.1) / 299.0)
        .map_err(|e| CliError::failure(e.to_string()))?;
    let mut pm = PMethod::new(profile, aero).map_err(|e| CliError::failure(e.to_string()))?;
    let mut table = VgTable::default();
    let mut times = Vec::with_capacity(repeats.max(1));
    for _ in 0..repeats.max(1) {
        let start = Instant::now();
        let r = pm
            .analyze_into(&range, &mut table)
            .map_err(|e| CliError::failure(e.to_string()))?;
        times.push(start.elapsed().as_secs_f64() * 1e3);
        std::hint::black_box(r);
    }
    times.sort_by(f64::total_cmp);
    Ok(PMethodCase {
        name: "p-method, peters N=6".into(),
        speeds: range.len(),
        best_ms: times[0],
        median_ms: times[times.len() / 2],
        target_ms: 10.0,
    })
}

/// `flutterlab predict --no-bisect` on its default grid (61 speeds x 12 starts x 60 s), on
/// every core; at most five repetitions (each takes a good fraction of a second).
fn predict_case(profile: &Profile, repeats: usize) -> Result<PredictCase, CliError> {
    use crate::analysis::predict::{PredictPlan, predict};
    use crate::cli::predict::{DEFAULT_SPEEDS, DEFAULT_STARTS, parse_grid};
    let plan = PredictPlan {
        bisect_tol_m: None,
        ..PredictPlan::new(
            ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62)),
            parse_grid("--speeds", DEFAULT_SPEEDS, "m/s")?,
            parse_grid("--starts", DEFAULT_STARTS, "m")?,
        )
    };
    let repeats = repeats.clamp(1, 5);
    let mut times = Vec::with_capacity(repeats);
    let mut simulated_s = 0.0;
    let mut runs = 0;
    for _ in 0..repeats {
        let start = Instant::now();
        let p = predict(profile, &plan).map_err(|e| CliError::failure(e.to_string()))?;
        times.push(start.elapsed().as_secs_f64());
        simulated_s = p.runs.iter().map(|r| r.simulated_s).sum();
        runs = p.runs.len();
    }
    times.sort_by(f64::total_cmp);
    Ok(PredictCase {
        name: format!(
            "predict --no-bisect, {} speeds x {} starts x {} s",
            plan.speeds_m_s.len(),
            plan.starts_m.len(),
            plan.duration_s
        ),
        runs,
        simulated_s,
        threads: rayon::current_num_threads(),
        best_s: times[0],
        median_s: times[times.len() / 2],
        repeats,
        target_s: 1.0,
    })
}

/// `gust-response --predict` over its 31 default frequencies for every gust lift model
/// (linear method, section-6.2 at 10 m/s).
fn gust_response_case(profile: &Profile, repeats: usize) -> Result<GustResponseCase, CliError> {
    use crate::cli::gust::{DEFAULT_FREQS, Method, ResponsePlan, respond};
    use crate::cli::predict::parse_grid;
    let aero = AeroModel::new(AeroKind::Section62);
    let plan = ResponsePlan {
        models: GustModel::ALL
            .map(|g| ModelConfig::linear(aero).with_gust(g))
            .to_vec(),
        speed: 10.0,
        freqs_hz: parse_grid("--freqs", DEFAULT_FREQS, "Hz")?,
        amp_rad: 1f64.to_radians(),
        method: Method::Linear,
        settle_s: None,
        cycles: 1,
    };
    let mut times = Vec::with_capacity(repeats.max(1));
    for _ in 0..repeats.max(1) {
        let start = Instant::now();
        let r = respond(profile, &plan)?;
        times.push(start.elapsed().as_secs_f64() * 1e3);
        std::hint::black_box(r);
    }
    times.sort_by(f64::total_cmp);
    Ok(GustResponseCase {
        name: format!(
            "gust-response --predict, {} frequencies x {} gust models",
            plan.freqs_hz.len(),
            plan.models.len()
        ),
        frequencies: plan.freqs_hz.len(),
        gust_models: plan.models.len(),
        best_ms: times[0],
        median_ms: times[times.len() / 2],
        target_ms: 500.0,
    })
}

/// An LQR design at `speed` on the flap profile's linear model (section-6.2), the weights of
/// `control design`'s defaults (Bryson's rule), with the loop's delay (one sample and the
/// servo's): the controller the control cases time.
fn bench_controller(profile: &Profile, speed: f64) -> Result<crate::control::Loop, CliError> {
    use crate::control::observer::LqrDesign;
    use nalgebra::{DMatrix, DVector};
    let fail = |e: String| CliError::failure(format!("bench controller: {e}"));
    let flap = profile
        .flap
        .as_ref()
        .ok_or_else(|| fail("the profile has no [flap] table".into()))?;
    let rate = profile.rig.sample_rate_hz;
    let lm = crate::model::flap::linear_model(profile, AeroModel::new(AeroKind::Section62), speed)
        .map_err(|e| fail(e.to_string()))?;
    let n = lm.dim();
    let rows = [1usize, 0, 2];
    let mut c = DMatrix::zeros(3, n);
    for (i, r) in rows.iter().enumerate() {
        c.row_mut(i).copy_from(&lm.c.row(*r));
    }
    use crate::control::Channel as C;
    let plant = crate::control::analysis::Plant {
        a: lm.a.clone(),
        b: DMatrix::from_column_slice(n, 1, lm.b.as_slice()),
        c,
        channels: vec![C::Alpha, C::H, C::Flap],
        dt_s: 1.0 / rate,
    };
    let diag = |v: &[f64]| DMatrix::from_diagonal(&DVector::from_column_slice(v));
    let mut q = vec![0.0; n];
    q[..4].copy_from_slice(&[1.0e6, 2.5e3, 1.0e4, 25.0]);
    let mut w = vec![1e-12; n];
    w[1] = 1e-6;
    w[3] = 1e-4;
    let s = &profile.sensors;
    let quant = |c: f64| c * c / 12.0;
    let delay_s =
        crate::session::closed_loop::LOOP_DELAY_SAMPLES as f64 / rate + flap.servo_delay_s;
    let obs = crate::control::LqrObserver::design(&LqrDesign {
        plant,
        delay_samples: (delay_s * rate).round() as usize,
        q: diag(&q),
        r: diag(&[100.0]),
        w: diag(&w),
        v: diag(&[
            quant(s.pitch_encoder_rad_per_count),
            quant(s.plunge_encoder_m_per_count),
            quant(flap.encoder_rad_per_count),
        ]),
    })
    .map_err(|e| fail(e.to_string()))?;
    let limits = crate::control::Limits {
        deflection_rad: flap.deflection_limit_rad,
        rate_rad_s: flap.rate_limit_rad_s,
    };
    crate::control::file::ControllerFile::from_lqr(&obs, limits, speed, Default::default())
        .build_loop()
        .map_err(|e| fail(e.to_string()))
}

/// The control cases ([`ControlCase`]).
fn control_cases(
    profile: &Profile,
    seconds: f64,
    repeats: usize,
) -> Result<Vec<ControlCase>, CliError> {
    use crate::session::closed_loop::{ClosedLoop, Measuring};
    use crate::sim::SensorModel;
    let repeats = repeats.max(1);
    let section62 = ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62));
    let flap_profile = match profile.flap {
        Some(_) => profile.clone(),
        None => Profile::nata2_flap(),
    };
    let mut plain_profile = flap_profile.clone();
    plain_profile.flap = None;
    let sorted = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        (v[0], v[v.len() / 2])
    };
    let mut out = Vec::new();
    // 1. The plain model with and without the optional code, alternated.
    let (mut with, mut without) = (Vec::new(), Vec::new());
    for _ in 0..repeats {
        for (p, times) in [(&plain_profile, &mut without), (&flap_profile, &mut with)] {
            let c = time_domain(p, "", section62, (13.0, 0.005), None, seconds, 1, 0.0);
            times.push(c.real_time_factor);
        }
    }
    let (w_best, w_med) = sorted(with.clone());
    let (o_best, o_med) = sorted(without.clone());
    let w_max = with.iter().copied().fold(0.0, f64::max);
    let o_max = without.iter().copied().fold(0.0, f64::max);
    out.push(ControlCase {
        name: "plain model: with the flap code (flap at rest) / without".into(),
        best: w_max / o_max,
        median: w_med / o_med,
        unit: "ratio",
        target: 0.95,
        detail: format!(
            "{:.0}x / {:.0}x best, {:.0}x / {:.0}x median (section-6.2, cam, Coulomb, 13 m/s); \
             slowest {:.0}x / {:.0}x",
            w_max, o_max, w_med, o_med, w_best, o_best
        ),
    });
    // 2. A controller's step (the LQR with its observer), on the measured LCO.
    let mut lp = bench_controller(&flap_profile, 12.0)?;
    let measuring = Measuring::from_profile(&flap_profile);
    let mut rig = RigSim::new(&flap_profile, section62);
    rig.set_speed(13.0)
        .map_err(|e| CliError::failure(e.to_string()))?;
    rig.kick_plunge(0.01)
        .map_err(|e| CliError::failure(e.to_string()))?;
    let mut sensors = SensorModel::new(&flap_profile);
    let samples: Vec<_> = (0..2000)
        .map(|_| measuring.measured(&sensors.measure(&rig.advance())))
        .collect();
    let mut steps = Vec::with_capacity(repeats);
    let mut sink = 0.0;
    for _ in 0..repeats {
        let start = Instant::now();
        for m in &samples {
            sink += lp.step(m).flap_rad;
        }
        steps.push(start.elapsed().as_secs_f64() * 1e6 / samples.len() as f64);
    }
    std::hint::black_box(sink);
    let (s_best, s_med) = sorted(steps);
    out.push(ControlCase {
        name: "controller step (LQR + observer, 12 m/s design)".into(),
        best: s_best,
        median: s_med,
        unit: "us",
        target: 20.0,
        detail: format!("mean over {} samples of the 13 m/s LCO", samples.len()),
    });
    // 3. A closed-loop run against the open loop: the same run with its sensors, the
    //    controller armed (the LCO suppressed) or not.
    // `closed`: the law armed from the start, its commands kept; `replay`: no law, those
    // commands given at the same samples (the flap's physics without the loop's cost).
    let run = |closed: bool,
               replay: Option<&[Option<f64>]>|
     -> Result<(f64, Vec<Option<f64>>), CliError> {
        let mut rig = RigSim::new(&flap_profile, section62);
        rig.set_speed(13.0)
            .map_err(|e| CliError::failure(e.to_string()))?;
        rig.kick_plunge(0.01)
            .map_err(|e| CliError::failure(e.to_string()))?;
        let mut sensors = SensorModel::new(&flap_profile);
        let dt = rig.sample_period_s();
        let mut cl = ClosedLoop::new(
            bench_controller(&flap_profile, 12.0)?,
            measuring,
            if closed { 0.0 } else { f64::INFINITY },
            dt,
        );
        let n = (seconds / dt).round() as usize;
        let mut sink = 0.0;
        let mut commands = Vec::with_capacity(if replay.is_some() { 0 } else { n });
        let start = Instant::now();
        if let Some(replay) = replay {
            for k in 0..n {
                let t = rig.advance();
                if let Some(Some(u)) = k.checked_sub(1).and_then(|j| replay.get(j)) {
                    rig.set_flap_command(*u);
                }
                sink += sensors.measure(&t).values[0];
            }
        } else {
            for _ in 0..n {
                let t = rig.advance();
                let (s, c) = cl.sim_step(&mut rig, &mut sensors, &t);
                sink += s.values[0];
                commands.push(c.map(|c| c.flap_rad));
            }
        }
        std::hint::black_box(sink);
        Ok((seconds / start.elapsed().as_secs_f64(), commands))
    };
    let (mut closed, mut open, mut replayed) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..repeats.min(5) {
        open.push(run(false, None)?.0);
        let (rate, commands) = run(true, None)?;
        closed.push(rate);
        replayed.push(run(false, Some(&commands))?.0);
    }
    let c_max = closed.iter().copied().fold(0.0, f64::max);
    let o_max = open.iter().copied().fold(0.0, f64::max);
    let r_max = replayed.iter().copied().fold(0.0, f64::max);
    let (_, c_med) = sorted(closed);
    let (_, o_med) = sorted(open);
    let (_, r_med) = sorted(replayed);
    out.push(ControlCase {
        name: "closed-loop run / its flap commands replayed (the loop's own cost)".into(),
        best: c_max / r_max,
        median: c_med / r_med,
        unit: "ratio",
        target: 0.8,
        detail: format!(
            "{c_max:.0}x / {r_max:.0}x best: the law, its measured channels and the \
             command path against the same commands given with no law"
        ),
    });
    out.push(ControlCase {
        name: "closed-loop run / open loop (sensors each sample)".into(),
        best: c_max / o_max,
        median: c_med / o_med,
        unit: "ratio",
        target: 0.8,
        detail: format!(
            "{c_max:.0}x / {o_max:.0}x best (section-6.2, cam, Coulomb, 13 m/s, from 10 mm){}",
            if c_max / o_max < 0.8 {
                "; a command a sample is a step of the servo's input a sample, each a stop \
                 and a fresh transient for the integrator: the replay's ratio is the loop's \
                 own cost"
            } else {
                ""
            }
        ),
    });
    Ok(out)
}

pub fn run(args: BenchArgs) -> Result<(), CliError> {
    if args.rig_latency {
        return rig_latency(&args);
    }
    if !(args.sim_seconds.is_finite() && args.sim_seconds > 0.0) {
        return Err(CliError::usage(format!(
            "--sim-seconds must be positive, got {}",
            args.sim_seconds
        )));
    }
    let profile = load_profile(&args.profile)?;
    let gust = bench_gust();
    let section62 = ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62));
    let cases = [
        (
            "section-6.2, cam, stick-slip Coulomb, LCO at 13 m/s",
            section62,
            (13.0, 0.005),
            None,
            15_000.0,
        ),
        // The same with a harmonic gust (quasi-steady gust lift): at most 20 % slower than
        // without. Then Kussner's gust lift (two more states) without and with the gust.
        (
            "the same + harmonic gust 3 Hz 0.5 deg",
            section62,
            (13.0, 0.005),
            Some(&gust),
            12_000.0,
        ),
        (
            "the same, kussner gust lift, no gust",
            section62.with_gust(GustModel::Kussner),
            (13.0, 0.005),
            None,
            12_000.0,
        ),
        (
            "the same, kussner gust lift + harmonic gust",
            section62.with_gust(GustModel::Kussner),
            (13.0, 0.005),
            Some(&gust),
            9_600.0,
        ),
        // Peters N = 6 flutters at 12.5 m/s: at 13 m/s a 5 mm start decays, so time its
        // limit cycle at 14 m/s from 10 mm.
        (
            "peters N=6, cam, stick-slip Coulomb, LCO at 14 m/s",
            ModelConfig::nonlinear(AeroModel::new(AeroKind::Peters)),
            (14.0, 0.010),
            None,
            4_000.0,
        ),
    ];
    let time_domain: Vec<_> = cases
        .into_iter()
        .map(|(name, model, start, gust, target)| {
            time_domain(
                &profile,
                name,
                model,
                start,
                gust,
                args.sim_seconds,
                args.repeats,
                target,
            )
        })
        .collect();
    // What the gust costs, each lift model against itself without a gust.
    let ratio = |with: &TimeDomainCase, without: &TimeDomainCase, name: &str| GustCostCase {
        name: name.to_string(),
        real_time_factor_ratio: with.real_time_factor / without.real_time_factor,
        median_real_time_factor_ratio: with.median_real_time_factor
            / without.median_real_time_factor,
        target_min_ratio: 0.8,
    };
    let gust_cost = vec![
        ratio(
            &time_domain[1],
            &time_domain[0],
            "harmonic gust, quasi-steady lift",
        ),
        ratio(
            &time_domain[3],
            &time_domain[2],
            "harmonic gust, kussner lift",
        ),
    ];
    let report = BenchReport {
        simulate_path: vec![simulate_path_case(
            &profile,
            args.sim_seconds,
            args.repeats,
        )?],
        gust_cost,
        time_domain,
        p_method: vec![p_method(&profile, args.repeats)?],
        gust_response: vec![gust_response_case(&profile, args.repeats)?],
        predict: vec![predict_case(&profile, args.repeats)?],
        control: control_cases(&profile, args.sim_seconds, args.repeats)?,
    };
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report).expect("report serialises")
        );
    } else {
        println!("time domain (rtol 1e-8, output at the profile's sample rate, one thread):");
        for c in &report.time_domain {
            println!(
                "  {:<52} {:>7.0}x best, {:.0}x median of {} (target {:.0}x)  per {} s: {} steps, {} rhs, {} events",
                c.name,
                c.real_time_factor,
                c.median_real_time_factor,
                c.repeats,
                c.target_real_time_factor,
                c.simulated_s,
                c.steps,
                c.rhs_evaluations,
                c.events
            );
        }
        for c in &report.simulate_path {
            println!(
                "  {:<52} {:>7.3} of the integrator's rate, best ({:.3} median) (target >= {})  {:.0}x vs {:.0}x",
                c.name,
                c.ratio,
                c.median_ratio,
                c.target_min_ratio,
                c.simulate_real_time_factor,
                c.integrator_real_time_factor
            );
        }
        for c in &report.gust_cost {
            println!(
                "  {:<52} {:>7.3} of the rate without, best ({:.3} median) (target >= {})",
                c.name,
                c.real_time_factor_ratio,
                c.median_real_time_factor_ratio,
                c.target_min_ratio
            );
        }
        for c in &report.p_method {
            println!(
                "  {:<52} {:>9.3} ms best, {:.3} ms median, {} speeds (target < {} ms)",
                c.name, c.best_ms, c.median_ms, c.speeds, c.target_ms
            );
        }
        for c in &report.gust_response {
            println!(
                "  {:<52} {:>9.3} ms best, {:.3} ms median (target < {} ms)",
                c.name, c.best_ms, c.median_ms, c.target_ms
            );
        }
        for c in &report.control {
            let cmp = if c.unit == "us" { "<" } else { ">=" };
            println!(
                "  {:<52} {:>9.3} {} best, {:.3} median (target {cmp} {})  {}",
                c.name, c.best, c.unit, c.median, c.target, c.detail
            );
        }
        for c in &report.predict {
            println!(
                "  {:<52} {:>9.3} s best, {:.3} s median of {}, {} threads (target < {} s)  {} runs, {:.0} s simulated",
                c.name,
                c.best_s,
                c.median_s,
                c.repeats,
                c.threads,
                c.target_s,
                c.runs,
                c.simulated_s
            );
        }
    }
    Ok(())
}

/// `flutterlab bench --rig-latency`: the host loop's latency over the emulator's pty.
fn rig_latency(args: &BenchArgs) -> Result<(), CliError> {
    if !(args.rig_seconds.is_finite() && args.rig_seconds > 0.0 && args.rig_seconds <= 3600.0) {
        return Err(CliError::usage(format!(
            "--rig-seconds: expected above 0 up to 3600 s, got {}",
            args.rig_seconds
        )));
    }
    let profile = Profile::nata2_flap();
    let model = ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62));
    let b = crate::rig::latency::bench_over_emulator(&profile, model, args.rig_seconds)
        .map_err(|e| CliError::failure(format!("--rig-latency: {e}")))?;
    // The console's own path: the armed loop on the link's reader thread, on a clean link and
    // on a faulty one.
    let faulty = crate::rig::emulator::Faults {
        drop_rate: 0.002,
        corrupt_rate: 0.01,
        seed: 24,
        ..Default::default()
    };
    let mut armed = Vec::new();
    for faults in [crate::rig::emulator::Faults::default(), faulty] {
        armed.push(
            crate::session::live_bench::armed_over_emulator(
                &profile,
                model,
                args.rig_seconds,
                faults,
            )
            .map_err(|e| CliError::failure(format!("--rig-latency, the armed loop: {e}")))?,
        );
    }
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({"link": b, "armed_loop": armed}))
                .expect("report serialises")
        );
    } else {
        let l = &b.latency;
        println!(
            "rig loop latency ({}, {:.1} s at {} Hz):",
            b.name, b.seconds, b.sample_rate_hz
        );
        println!(
            "  mean {:.1} us, p99 {:.1} us (latest {}), max {:.1} us over {} commands; {} samples, {} dropped, {} carried out by the device, {} watchdog trips",
            l.mean_us,
            l.p99_us,
            crate::rig::latency::LATENCY_WINDOW.min(l.count as usize),
            l.max_us,
            l.count,
            b.samples,
            b.commands_dropped,
            b.device_flap_commands,
            b.watchdog_trips
        );
        for a in &armed {
            let l = &a.port_to_port;
            println!(
                "{} (dropped {:.1} %, corrupted {:.1} %), {:.1} s armed, reader thread {}:",
                a.name,
                a.faults.drop_rate * 100.0,
                a.faults.corrupt_rate * 100.0,
                a.seconds,
                a.reader_priority
            );
            println!(
                "  port to port mean {:.1} us, p99 {:.1} us, max {:.1} us; step mean {:.1} us, max {:.1} us (last {} steps); {} samples ({} lost), {} steps, {} commands; deadline misses {}; {}",
                l.mean_us,
                l.p99_us,
                l.max_us,
                a.step_mean_us,
                a.step_max_us,
                crate::session::arming::timing::TIMING_WINDOW,
                a.samples,
                a.samples_lost,
                a.steps,
                a.commands_sent,
                a.misses,
                a.disarmed
                    .as_deref()
                    .map_or("held armed".to_string(), |r| format!("disarmed: {r}"))
            );
        }
    }
    Ok(())
}
