//! `flutterlab predict`: the model's bifurcation diagram by simulation
//! ([`crate::analysis::predict`]): per speed and plunge start the outcome and amplitudes, per
//! speed the stable amplitude and the unstable boundary, the LCO onset speed, and with
//! `--bands` the same at the ends of the profile's `[uncertainty]` ranges.

use super::{CliError, emit};
use crate::analysis::Outcome;
use crate::analysis::monte_carlo::{self as mc, McError, McSpec, McSummary, Percentiles};
use crate::analysis::predict::{
    self, Band, DEFAULT_BISECT_TOL_M, DEFAULT_DURATION_S, DEFAULT_TAIL_S, MAX_DURATION_S,
    MAX_POINTS, PredictError, PredictPlan, Prediction, SpeedSummary,
};
use crate::model::{AeroKind, AeroModel, ModelConfig, Profile};
use crate::session::range::{Limits, parse_values};
use clap::Args;
use serde_json::{Value, json};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

/// Speeds without `--speeds`, m/s (61 speeds).
pub const DEFAULT_SPEEDS: &str = "8:20:0.2";
/// Plunge starts without `--starts`, m (12 starts, 2.5 to 30 mm).
pub const DEFAULT_STARTS: &str = "0.0025:0.03:0.0025";

/// The model's bifurcation diagram by simulation: outcome and amplitudes per speed and start,
/// stable amplitude and unstable boundary per speed, LCO onset speed.
#[derive(Debug, Args)]
pub struct PredictArgs {
    /// Parameter profile (TOML) [default: profiles/nata2.toml, or the built-in copy of it
    /// when that file is not there].
    #[arg(long, value_name = "PATH")]
    pub profile: Option<PathBuf>,
    /// Aerodynamic model: quasi-static, quasi-steady, unsteady, peters, section-6.2 (cam
    /// stiffness and Coulomb friction, as `flutterlab simulate` by default).
    #[arg(long, value_name = "M", default_value = "section-6.2")]
    pub model: String,
    /// Tunnel speeds FROM:TO:STEP (up, TO included) or a list A,B,C, m/s.
    #[arg(long, value_name = "FROM:TO:STEP", default_value = DEFAULT_SPEEDS,
          allow_hyphen_values = true)]
    pub speeds: String,
    /// Plunge starts h0 FROM:TO:STEP (up, TO included) or a list A,B,C, m (down, released
    /// at rest).
    #[arg(long, value_name = "FROM:TO:STEP", default_value = DEFAULT_STARTS,
          allow_hyphen_values = true)]
    pub starts: String,
    /// Simulated time per run, s.
    #[arg(long, value_name = "S", default_value_t = DEFAULT_DURATION_S, allow_negative_numbers = true)]
    pub duration: f64,
    /// Tail the amplitudes and frequency are taken over, s [default: 5, or the whole run
    /// when shorter].
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub tail: Option<f64>,
    /// Bisection tolerance of the unstable boundary, m [default: 20e-6].
    #[arg(
        long,
        value_name = "M",
        allow_negative_numbers = true,
        conflicts_with = "no_bisect"
    )]
    pub bisect_tol: Option<f64>,
    /// Skip the bisection: the unstable boundary is the largest decaying start of the grid.
    #[arg(long)]
    pub no_bisect: bool,
    /// Also predict at both ends of each of the profile's `[uncertainty]` ranges.
    #[arg(long)]
    pub bands: bool,
    /// Monte Carlo: predict N parameter sets drawn from the profile's uncertainties
    /// (`[uncertainty]` as 2 sd, `[covariance]` jointly) and give per speed the percentiles of
    /// the stable amplitude and the unstable boundary, and the distribution of the onset.
    #[arg(long, value_name = "N", conflicts_with = "bands")]
    pub monte_carlo: Option<usize>,
    /// Seed of the Monte Carlo draws (sample i's draw depends on the seed and i only)
    /// [default: 1].
    #[arg(long, value_name = "S", requires = "monte_carlo")]
    pub seed: Option<u64>,
    /// Probability of the Monte Carlo's central interval [default: 0.95].
    #[arg(
        long,
        value_name = "C",
        requires = "monte_carlo",
        allow_negative_numbers = true
    )]
    pub coverage: Option<f64>,
    /// Run only shard K of N of the Monte Carlo samples (those i with i % N == K - 1) and
    /// write their raw results to --out, for `flutterlab predict-merge`.
    #[arg(long, value_name = "K/N", requires_all = ["monte_carlo", "out"])]
    pub shard: Option<String>,
    /// Write the Monte Carlo document (or with --shard the shard's results) to this file
    /// (never overwritten; written beside it and renamed when whole).
    #[arg(long, value_name = "PATH", requires = "monte_carlo")]
    pub out: Option<PathBuf>,
    /// Print one JSON document instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Run a grid estimated at more than an hour (its estimate is printed first).
    #[arg(long)]
    pub yes: bool,
}

/// Simulated seconds a core runs per second of wall time in `predict`, for its estimate (the
/// simulator at the profile's sample rate, no early end; measured with `bench`, rounded down).
pub const SIM_S_PER_WALL_S: f64 = 20_000.0;

/// The wall time of a plan, s, at most (every run for its whole duration, every core).
fn estimate_s(plan: &PredictPlan, bands: bool) -> f64 {
    let runs = (plan.speeds_m_s.len() * plan.starts_m.len()) as f64;
    // The bisection adds about a dozen runs a speed; the bands two plans a range.
    let runs = runs
        + plan
            .bisect_tol_m
            .map_or(0.0, |_| 12.0 * plan.speeds_m_s.len() as f64);
    let runs = if bands { runs * 9.0 } else { runs };
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get()) as f64;
    runs * plan.duration_s / (SIM_S_PER_WALL_S * cores)
}

/// Parses a grid of values in `unit` by the one rule of [`crate::session::range`] (a list
/// `A,B,C` or `FROM:TO:STEP` with `FROM <= TO`, TO included), at most [`MAX_POINTS`] values;
/// errors name `flag`.
pub fn parse_grid(flag: &str, text: &str, unit: &'static str) -> Result<Vec<f64>, CliError> {
    let limits = Limits {
        item: "value",
        items: "values",
        unit,
        max_count: MAX_POINTS,
        descending: false,
    };
    parse_values(text, &limits).map_err(|e| CliError::usage(format!("{flag}: {e}")))
}

fn finite(flag: &str, v: f64, unit: &str) -> Result<f64, CliError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(CliError::usage(format!(
            "{flag}: must be a finite number ({unit}), got {v}"
        )))
    }
}

/// The plan from the arguments, checked against the profile.
fn plan(args: &PredictArgs, profile: &Profile) -> Result<PredictPlan, CliError> {
    let kind: AeroKind = args
        .model
        .parse()
        .map_err(|e| CliError::usage(format!("--model: {e}")))?;
    let speeds = parse_grid("--speeds", &args.speeds, "m/s")?;
    for &u in &speeds {
        profile
            .limits
            .check_speed("--speeds", u)
            .map_err(CliError::usage)?;
    }
    let starts = parse_grid("--starts", &args.starts, "m")?;
    let duration = finite("--duration", args.duration, "s")?;
    let tail = finite(
        "--tail",
        args.tail.unwrap_or(DEFAULT_TAIL_S.min(duration.max(0.0))),
        "s",
    )?;
    let bisect_tol_m = if args.no_bisect {
        None
    } else {
        Some(finite(
            "--bisect-tol",
            args.bisect_tol.unwrap_or(DEFAULT_BISECT_TOL_M),
            "m",
        )?)
    };
    let plan = PredictPlan {
        duration_s: duration,
        tail_s: tail,
        bisect_tol_m,
        ..PredictPlan::new(ModelConfig::nonlinear(AeroModel::new(kind)), speeds, starts)
    };
    plan.validate(profile).map_err(plan_error)?;
    Ok(plan)
}

/// A refused plan, said with the argument that gave it.
fn plan_error(e: PredictError) -> CliError {
    let flag = match &e {
        PredictError::Empty { what } | PredictError::TooMany { what, .. } => {
            if *what == "speeds" {
                "--speeds"
            } else {
                "--starts"
            }
        }
        PredictError::Speed { .. } => "--speeds",
        PredictError::StartNotPositive { .. } | PredictError::Start { .. } => "--starts",
        PredictError::Duration { .. } => "--duration",
        PredictError::Tail { .. } => "--tail",
        PredictError::BisectTol { .. } => "--bisect-tol",
        PredictError::Band { .. } => "--bands",
    };
    let msg = match e {
        PredictError::Duration { duration_s } if duration_s > MAX_DURATION_S => {
            format!("{duration_s} s is longer than the {MAX_DURATION_S} s a run may last")
        }
        e => e.to_string(),
    };
    CliError::usage(format!("{flag}: {msg}"))
}

fn opt(v: Option<f64>) -> Value {
    v.map_or(Value::Null, |x| json!(x))
}

fn speeds_json(speeds: &[SpeedSummary]) -> Value {
    serde_json::to_value(speeds).expect("summaries serialise")
}

fn bands_json(bands: &[Band]) -> Value {
    Value::Array(
        bands
            .iter()
            .map(|b| {
                json!({
                    "parameter": b.key,
                    "end": b.end.name(),
                    "value": b.value,
                    "speeds": speeds_json(&b.prediction.speeds),
                    "onset_speed_m_s": opt(b.prediction.onset_speed_m_s),
                })
            })
            .collect(),
    )
}

/// One letter per outcome in the table.
fn mark(r: &predict::Run) -> char {
    match r.outcome {
        Outcome::Decayed => '.',
        Outcome::Lco if r.over_limit => 'O',
        Outcome::Lco => 'o',
        Outcome::Diverged => 'x',
        Outcome::Undecided => '?',
    }
}

fn mm(v: Option<f64>, width: usize) -> String {
    v.map_or(format!("{:>width$}", "-"), |m| {
        format!("{:>width$.3}", m * 1e3)
    })
}

fn table(
    profile: &Profile,
    plan: &PredictPlan,
    p: &Prediction,
    bands: Option<&[Band]>,
    wall_s: f64,
) -> String {
    let mut s = String::new();
    let first = plan.starts_m.first().copied().unwrap_or(0.0);
    let last = plan.starts_m.last().copied().unwrap_or(0.0);
    let _ = writeln!(
        s,
        "{}: {}, {} stiffness, {} damping",
        profile.name,
        plan.model.aero.label(),
        plan.model.stiffness,
        plan.model.damping
    );
    let _ = writeln!(
        s,
        "{} speeds x {} starts ({}..{} mm), {} s runs, amplitudes over the last {} s; {}",
        plan.speeds_m_s.len(),
        plan.starts_m.len(),
        first * 1e3,
        last * 1e3,
        plan.duration_s,
        plan.tail_s,
        match plan.bisect_tol_m {
            Some(tol) => format!("unstable boundary by bisection to {} mm", tol * 1e3),
            None => "no bisection".to_string(),
        }
    );
    let _ = writeln!(
        s,
        "runs by start: . decayed  o LCO  O LCO over the alarm limit  x diverged (stops)  ? undecided"
    );
    let env = bands.map(|b| predict::envelope(p, b));
    let band_col = env.is_some();
    let _ = write!(
        s,
        "\n{:>6} {:>10} {:>10} {:>11}",
        "U m/s", "stable mm", "pitch deg", "boundary mm"
    );
    if band_col {
        let _ = write!(s, " {:>17}", "stable band mm");
    }
    let _ = writeln!(s, "  runs");
    let n = plan.starts_m.len();
    for (i, sp) in p.speeds.iter().enumerate() {
        let marks: String = p.runs[i * n..(i + 1) * n].iter().map(mark).collect();
        let pitch = sp
            .stable_pitch_amplitude_rad
            .map_or(format!("{:>10}", "-"), |a| {
                format!("{:>10.2}", a.to_degrees())
            });
        let _ = write!(
            s,
            "{:>6.2} {} {} {}",
            sp.speed_m_s,
            mm(sp.stable_amplitude_m, 10),
            pitch,
            mm(sp.unstable_boundary_m, 11)
        );
        if let Some(env) = &env {
            let e = &env.speeds[i];
            let cell = match e.stable_amplitude_m {
                None => "-".to_string(),
                Some((lo, hi)) => format!(
                    "{:.3}..{:.3}{}",
                    lo * 1e3,
                    hi * 1e3,
                    if e.stable_in_all { "" } else { "*" }
                ),
            };
            let _ = write!(s, " {cell:>17}");
        }
        let _ = writeln!(s, "  {marks}");
    }
    let onset = |o: Option<f64>| o.map_or("none in the speeds".to_string(), |u| format!("{u} m/s"));
    let _ = writeln!(
        s,
        "\nonset (the largest start, {} mm, reaches an LCO): {}",
        last.max(first) * 1e3,
        onset(p.onset_speed_m_s)
    );
    if let Some(bands) = bands {
        if bands.is_empty() {
            let _ = writeln!(s, "bands: the profile's [uncertainty] gives no ranges");
        } else {
            let _ = writeln!(
                s,
                "bands (ends of the profile's [uncertainty] ranges; * in the table: not every end has an LCO there):"
            );
            for b in bands {
                let _ = writeln!(
                    s,
                    "  {} = {} ({}): onset {}",
                    b.key,
                    crate::model::profile::approx(b.value),
                    b.end.name(),
                    onset(b.prediction.onset_speed_m_s)
                );
            }
            if let Some((lo, hi)) = env.as_ref().and_then(|e| e.onset_speed_m_s) {
                let _ = writeln!(
                    s,
                    "  onset over the prediction and its bands: {lo} to {hi} m/s"
                );
            }
        }
    }
    let runs = p.runs.len() + bands.map_or(0, |b| b.iter().map(|x| x.prediction.runs.len()).sum());
    let _ = writeln!(s, "{runs} runs in {wall_s:.2} s");
    s
}

/// Runs `flutterlab predict`.
pub fn run(args: PredictArgs) -> Result<(), CliError> {
    let (profile, profile_name) = super::load_profile_named(args.profile.as_deref())?;
    let plan = plan(&args, &profile)?;
    if let Some(n) = args.monte_carlo {
        return run_monte_carlo(&args, n, &profile, &profile_name, &plan);
    }
    super::runner::confirm_long(
        estimate_s(&plan, args.bands),
        &format!(
            "predict: {} runs of {} s",
            plan.speeds_m_s.len() * plan.starts_m.len(),
            plan.duration_s
        ),
        args.yes,
    )?;
    let start = Instant::now();
    let (nominal, bands) = if args.bands {
        // Check the bands before the long work.
        predict::band_profiles(&profile).map_err(plan_error)?;
        let (n, b) = rayon::join(
            || predict::predict(&profile, &plan),
            || predict::predict_bands(&profile, &plan),
        );
        (n.map_err(plan_error)?, Some(b.map_err(plan_error)?))
    } else {
        (predict::predict(&profile, &plan).map_err(plan_error)?, None)
    };
    let wall_s = start.elapsed().as_secs_f64();
    if args.json {
        let v = json!({
            "profile": profile_name,
            "model": plan.model.aero.label(),
            "stiffness": plan.model.stiffness.name(),
            "damping": plan.model.damping.name(),
            "duration_s": plan.duration_s,
            "tail_s": plan.tail_s,
            "bisect_tol_m": opt(plan.bisect_tol_m),
            "runs": serde_json::to_value(&nominal.runs).expect("runs serialise"),
            "speeds": speeds_json(&nominal.speeds),
            "onset_speed_m_s": opt(nominal.onset_speed_m_s),
            "bands": bands.as_deref().map_or(Value::Null, bands_json),
            "wall_s": wall_s,
        });
        emit(&format!(
            "{}\n",
            serde_json::to_string_pretty(&v).expect("JSON serialises")
        ))
    } else {
        emit(&table(&profile, &plan, &nominal, bands.as_deref(), wall_s))
    }
}

/// Default seed of `--monte-carlo`.
pub const DEFAULT_SEED: u64 = mc::DEFAULT_SEED;
/// Default coverage of `--monte-carlo`.
pub const DEFAULT_COVERAGE: f64 = mc::DEFAULT_COVERAGE;
/// The `format` of a shard file.
pub const SHARD_FORMAT: &str = "flutterlab predict shard 1";

/// A refused Monte Carlo study, with the flag that gave it.
pub fn mc_error(e: McError) -> CliError {
    let flag = match &e {
        McError::Coverage { .. } => "--coverage",
        McError::TooFew { .. } | McError::TooMany { .. } => "--monte-carlo",
        McError::NothingUncertain | McError::Unphysical { .. } | McError::Covariance { .. } => {
            "--profile"
        }
        McError::Shard { .. } => "--shard",
        McError::Plan(p) => return plan_error(p.clone()),
    };
    CliError::usage(format!("{flag}: {e}"))
}

/// `K/N` of `--shard`.
fn parse_shard(text: &str) -> Result<(usize, usize), CliError> {
    let bad = || {
        CliError::usage(format!(
            "--shard: expected K/N with 1 <= K <= N (e.g. 3/10), got {text:?}"
        ))
    };
    let (k, n) = text.split_once('/').ok_or_else(bad)?;
    let k: usize = k.trim().parse().map_err(|_| bad())?;
    let n: usize = n.trim().parse().map_err(|_| bad())?;
    if k == 0 || n == 0 || k > n {
        return Err(bad());
    }
    Ok((k, n))
}

/// What the study depends on, as every document and shard of it says it: the profile (name
/// and the fingerprint of its contents), the model and plan, the drawn keys, the study.
pub fn mc_inputs(
    profile: &Profile,
    profile_name: &str,
    plan: &PredictPlan,
    keys: &[mc::KeyInfo],
    spec: &McSpec,
) -> Value {
    json!({
        "profile": profile_name,
        "profile_fingerprint": mc::fingerprint(&profile.to_toml_string()),
        "model": plan.model.aero.label(),
        "stiffness": plan.model.stiffness.name(),
        "damping": plan.model.damping.name(),
        "speeds_m_s": plan.speeds_m_s,
        "starts_m": plan.starts_m,
        "duration_s": plan.duration_s,
        "tail_s": plan.tail_s,
        "bisect_tol_m": opt(plan.bisect_tol_m),
        "stop_on_repeat": plan.stop_on_repeat,
        "parameters": serde_json::to_value(keys).expect("keys serialise"),
        "samples": spec.n,
        "seed": spec.seed,
        "coverage": spec.coverage,
    })
}

/// The fingerprint of a study's inputs.
pub fn inputs_fingerprint(inputs: &Value) -> String {
    mc::fingerprint(&serde_json::to_string(inputs).expect("JSON serialises"))
}

/// The Monte Carlo document (the same from one run and from the merge of its shards).
pub fn mc_document(inputs: &Value, summary: &McSummary) -> String {
    let v = json!({
        "fingerprint": inputs_fingerprint(inputs),
        "inputs": inputs,
        "monte_carlo": serde_json::to_value(summary).expect("summary serialises"),
    });
    format!(
        "{}\n",
        serde_json::to_string_pretty(&v).expect("JSON serialises")
    )
}

fn pct_cell(p: &Percentiles, scale: f64) -> String {
    match (&p.low, &p.median, &p.high) {
        (Some(l), Some(m), Some(h)) => format!(
            "{:.3} [{:.3}..{:.3}]",
            m.value * scale,
            l.value * scale,
            h.value * scale
        ),
        _ => "-".to_string(),
    }
}

/// The Monte Carlo table.
pub fn mc_table(inputs: &Value, s: &McSummary) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "{}: {}; Monte Carlo of {} samples (seed {}), median [central {} % interval]",
        inputs["profile"].as_str().unwrap_or("?"),
        inputs["model"].as_str().unwrap_or("?"),
        s.samples,
        s.seed,
        s.coverage * 100.0
    );
    let _ = writeln!(
        t,
        "drawn: {}",
        s.parameters
            .iter()
            .map(|p| format!(
                "{} = {} +/- {} (1 sd{})",
                p.key,
                crate::model::profile::approx(p.nominal),
                crate::model::profile::approx(p.sd),
                if p.correlated { ", correlated" } else { "" }
            ))
            .collect::<Vec<_>>()
            .join("; ")
    );
    let _ = writeln!(
        t,
        "unphysical draws redrawn: {} (in {} samples); the interval's probability has a Monte \
         Carlo standard error of {:.3}",
        s.redraws, s.samples_redrawn, s.coverage_mc_se
    );
    let _ = writeln!(
        t,
        "\n{:>6} {:>5} {:>26} {:>5} {:>26}",
        "U m/s", "n LCO", "stable mm", "n bd", "boundary mm"
    );
    for sp in &s.speeds {
        let _ = writeln!(
            t,
            "{:>6.2} {:>5} {:>26} {:>5} {:>26}",
            sp.speed_m_s,
            sp.stable_amplitude_m.n,
            pct_cell(&sp.stable_amplitude_m, 1e3),
            sp.unstable_boundary_m.n,
            pct_cell(&sp.unstable_boundary_m, 1e3)
        );
    }
    let _ = writeln!(
        t,
        "\nonset m/s: {} over {} samples with an onset ({} without)",
        pct_cell(&s.onset_speed_m_s, 1.0),
        s.onset_speed_m_s.n,
        s.onset_none
    );
    let hist: Vec<String> = s
        .onset_histogram
        .iter()
        .filter(|h| h.count > 0)
        .map(|h| format!("{}: {}", h.speed_m_s, h.count))
        .collect();
    let _ = writeln!(t, "onset histogram (speed: samples): {}", hist.join(", "));
    t
}

/// A shard file: the study's inputs and fingerprint, which share it is, its raw samples.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShardFile {
    pub format: String,
    pub fingerprint: String,
    pub inputs: Value,
    pub shard: usize,
    pub shards: usize,
    pub samples: Vec<mc::Sample>,
}

fn run_monte_carlo(
    args: &PredictArgs,
    n: usize,
    profile: &Profile,
    profile_name: &str,
    plan: &PredictPlan,
) -> Result<(), CliError> {
    let spec = McSpec {
        n,
        seed: args.seed.unwrap_or(DEFAULT_SEED),
        coverage: args.coverage.unwrap_or(DEFAULT_COVERAGE),
    };
    spec.validate().map_err(mc_error)?;
    let sampler = mc::Sampler::new(profile).map_err(mc_error)?;
    let shard = args.shard.as_deref().map(parse_shard).transpose()?;
    let indices = match shard {
        Some((k, s)) => spec.shard_indices(k, s).map_err(mc_error)?,
        None => (0..n).collect(),
    };
    // Refuse an existing output before the long work.
    let out = match &args.out {
        Some(p) => Some(super::plan_file(p, false, "--out")?),
        None => None,
    };
    super::runner::confirm_long(
        estimate_s(plan, false) * indices.len() as f64,
        &format!(
            "predict --monte-carlo: {} samples of {} runs of {} s",
            indices.len(),
            plan.speeds_m_s.len() * plan.starts_m.len(),
            plan.duration_s
        ),
        args.yes,
    )?;
    let start = Instant::now();
    let samples = mc::run_samples(profile, plan, &spec, &indices).map_err(mc_error)?;
    let wall_s = start.elapsed().as_secs_f64();
    let keys = sampler.key_info();
    let inputs = mc_inputs(profile, profile_name, plan, &keys, &spec);
    let runs: usize = samples.iter().map(|s| s.runs).sum();
    super::note(&format!(
        "predict --monte-carlo: {} samples ({runs} runs) in {wall_s:.2} s: {:.3} s a sample on {} threads",
        samples.len(),
        wall_s / samples.len().max(1) as f64,
        rayon::current_num_threads()
    ));
    if let Some((k, shards)) = shard {
        let file = ShardFile {
            format: SHARD_FORMAT.to_string(),
            fingerprint: inputs_fingerprint(&inputs),
            inputs,
            shard: k,
            shards,
            samples,
        };
        let text = format!(
            "{}\n",
            serde_json::to_string(&file).expect("shard serialises")
        );
        let out = out.expect("--shard requires --out");
        return super::write_planned(out, &text, "--out");
    }
    let summary = mc::summarise(&keys, &plan.speeds_m_s, &spec, &samples);
    let doc = mc_document(&inputs, &summary);
    if let Some(out) = out {
        super::write_planned(out, &doc, "--out")?;
    }
    if args.json {
        emit(&doc)
    } else {
        emit(&mc_table(&inputs, &summary))
    }
}
