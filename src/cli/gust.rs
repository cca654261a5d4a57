//! Gusts on the command line: the `--gust SPEC` and `--gust-model M` options of `simulate`,
//! `record --sim` and `emulate` (with the reading of recorded gust histories from CSV), and
//! `flutterlab gust-response --predict`, the model's response to harmonic gusts, and
//! `flutterlab gust-response --sim`, the gust response sweep measured on the simulator
//! (`session::gust_sweep`).

use super::predict::parse_grid;
use super::{CliError, emit};
use crate::analysis::gust::{
    self, LinearResponse, ResponsePoint, SimPlan, SimulatedPoint, peak_frequency, polar,
};
use crate::model::gust::{Gust, GustError, GustHistory, GustLength, GustModel, MAX_GUST_RAD};
use crate::model::{
    AeroKind, AeroModel, ModelConfig, PitchStiffness, PlungeDamping, Profile, System,
};
use crate::session::gust_sweep::{self as gs, GustPlan, GustSweep};
use clap::Args;
use serde_json::{Value, json};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What the `--gust` option takes, for messages.
pub const GUST_SPECS: &str = "harmonic:F_HZ:AMP_DEG, 1cos:LEN_S:AMP_DEG (LEN in s, or in semichords as e.g. 20b), \
     step:AMP_DEG or csv:FILE";

/// The gust options shared by `simulate`, `record --sim` and `emulate`.
#[derive(Debug, Clone, Default, Args)]
pub struct GustArgs {
    /// Gust from the start of the run: harmonic:F_HZ:AMP_DEG, 1cos:LEN_S:AMP_DEG (a 1-cos gust
    /// lasting LEN_S seconds, or LENb for a length in semichords, e.g. 1cos:20b:2), step:AMP_DEG,
    /// or csv:FILE (a recorded angle history, columns t_s,alpha_g_rad).
    #[arg(long, value_name = "SPEC", allow_hyphen_values = true)]
    pub gust: Option<String>,
    /// Gust lift model: quasi-steady (the gust angle adds to the angle of attack), kussner
    /// (Sears-Sparks), eq87 (the transfer function identified on the rig).
    #[arg(long, value_name = "M", default_value = "quasi-steady")]
    pub gust_model: String,
}

impl GustArgs {
    /// The gust lift model, the error naming `--gust-model`.
    pub fn model(&self) -> Result<GustModel, CliError> {
        self.gust_model
            .parse()
            .map_err(|e| CliError::usage(format!("--gust-model: {e}")))
    }

    /// The gust, if one was asked for (a CSV file is read here), errors naming `--gust`.
    pub fn gust(&self) -> Result<Option<Gust>, CliError> {
        self.gust.as_deref().map(parse_gust).transpose()
    }

    /// Anything set away from the defaults (for commands where gusts do not apply).
    pub fn is_set(&self) -> bool {
        self.gust.is_some() || self.gust_model != GustModel::QuasiSteady.name()
    }
}

fn gust_error(spec: &str, e: GustError) -> CliError {
    CliError::usage(format!("--gust `{spec}`: {e}"))
}

/// Parses a `--gust` specification (reading the CSV file of `csv:FILE`).
pub fn parse_gust(spec: &str) -> Result<Gust, CliError> {
    let bad = |m: String| CliError::usage(format!("--gust `{spec}`: {m}"));
    let (kind, rest) = spec.split_once(':').unwrap_or((spec, ""));
    let fields: Vec<&str> = if rest.is_empty() {
        Vec::new()
    } else {
        rest.split(':').collect()
    };
    let num = |name: &str, text: &str, unit: &str| -> Result<f64, CliError> {
        match text.trim().parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(bad(format!(
                "{name} `{text}` is not a finite number ({unit})"
            ))),
        }
    };
    let want = |n: usize, form: &str| -> Result<(), CliError> {
        if fields.len() == n {
            Ok(())
        } else {
            Err(bad(format!("expected {form}")))
        }
    };
    let gust = match kind {
        "harmonic" => {
            want(2, "harmonic:F_HZ:AMP_DEG")?;
            Gust::harmonic_deg(
                num("the frequency", fields[0], "Hz")?,
                num("the amplitude", fields[1], "deg")?,
            )
        }
        "1cos" => {
            want(2, "1cos:LEN_S:AMP_DEG (or 1cos:LENb:AMP_DEG in semichords)")?;
            let len = fields[0].trim();
            let length = match len.strip_suffix('b') {
                Some(n) => GustLength::Semichords(num("the length", n, "semichords")?),
                None => GustLength::Seconds(num(
                    "the length",
                    len.strip_suffix('s').unwrap_or(len),
                    "s",
                )?),
            };
            Gust::OneMinusCos {
                length,
                amp_rad: num("the amplitude", fields[1], "deg")?.to_radians(),
            }
        }
        "step" => {
            want(1, "step:AMP_DEG")?;
            Gust::Step {
                amp_rad: num("the amplitude", fields[0], "deg")?.to_radians(),
            }
        }
        "csv" => {
            if rest.is_empty() {
                return Err(bad("expected csv:FILE".into()));
            }
            Gust::Recorded(read_gust_csv(Path::new(rest))?)
        }
        other => {
            return Err(bad(format!(
                "unknown gust `{other}`; expected {GUST_SPECS}"
            )));
        }
    };
    gust.validate().map_err(|e| gust_error(spec, e))?;
    Ok(gust)
}

/// Parses a recorded gust history: a header line naming the columns `t_s` and `alpha_g_rad`
/// (in any order, other columns ignored), then one sample a line, times in s from the gust's
/// start (not negative, strictly increasing), angles in rad. Blank lines and lines starting
/// with `#` are skipped. Errors name the file (`name`) and line.
pub fn parse_gust_csv(text: &str, name: &str) -> Result<GustHistory, CliError> {
    let at =
        |line: usize, m: String| CliError::usage(format!("--gust csv:{name}: line {line}: {m}"));
    // A spreadsheet's byte-order mark is not part of the header.
    let mut lines = text
        .strip_prefix('\u{feff}')
        .unwrap_or(text)
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let Some((hline, header)) = lines.next() else {
        return Err(CliError::usage(format!(
            "--gust csv:{name}: the file is empty; expected a header `t_s,alpha_g_rad` and samples"
        )));
    };
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let find = |c: &str| {
        cols.iter().position(|h| *h == c).ok_or_else(|| {
            at(
                hline,
                format!("the header `{header}` has no column `{c}` (expected t_s,alpha_g_rad)"),
            )
        })
    };
    let (it, ia) = (find("t_s")?, find("alpha_g_rad")?);
    let mut t = Vec::new();
    let mut a = Vec::new();
    for (line, l) in lines {
        let f: Vec<&str> = l.split(',').map(str::trim).collect();
        if f.len() != cols.len() {
            return Err(at(
                line,
                format!("{} fields where the header has {}", f.len(), cols.len()),
            ));
        }
        let value = |i: usize| -> Result<f64, CliError> {
            match f[i].parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(at(
                    line,
                    format!("{} `{}` is not a finite number", cols[i], f[i]),
                )),
            }
        };
        let (ti, ai) = (value(it)?, value(ia)?);
        if ti < 0.0 {
            return Err(at(
                line,
                format!("t_s {ti} is before the gust's start (0 s)"),
            ));
        }
        if let Some(&prev) = t.last()
            && ti <= prev
        {
            return Err(at(line, format!("t_s {ti} does not come after {prev}")));
        }
        if ai.abs() > MAX_GUST_RAD {
            return Err(at(
                line,
                format!(
                    "alpha_g_rad {ai} is beyond the {:.4} rad ({} deg) accepted",
                    MAX_GUST_RAD,
                    MAX_GUST_RAD.to_degrees().round()
                ),
            ));
        }
        t.push(ti);
        a.push(ai);
    }
    GustHistory::new(t, a).map_err(|e| CliError::usage(format!("--gust csv:{name}: {e}")))
}

/// Reads a recorded gust history file ([`parse_gust_csv`]).
pub fn read_gust_csv(path: &Path) -> Result<GustHistory, CliError> {
    let text = super::runner::read_text(path, super::runner::InputKind::GustHistory, "--gust csv")?;
    parse_gust_csv(&text, &path.display().to_string())
}

/// Default gust frequencies of `gust-response`, Hz (the dissertation's Fig 46: 1.5-4.5 Hz;
/// 31 frequencies).
pub const DEFAULT_FREQS: &str = "1.5:4.5:0.1";
/// Default gust amplitude of `gust-response`, deg.
pub const DEFAULT_AMP_DEG: f64 = 1.0;

/// The response to harmonic gusts: plunge, pitch, lift and the balance's F_y per unit gust
/// angle, frequency by frequency: the model alone (`--predict`), or the gust response sweep
/// measured on the simulator (`--sim`).
#[derive(Debug, Args)]
pub struct GustResponseArgs {
    /// The model alone.
    #[arg(long, conflicts_with_all = ["sim", "rig"])]
    pub predict: bool,
    /// The gust response sweep on the built-in simulator (with sensor noise), automatic.
    #[arg(long, conflicts_with = "rig")]
    pub sim: bool,
    /// The gust response sweep on the rig through its link: automatic when the device takes
    /// tunnel-speed (status bit 3; the PPDS commands go out on the link, the device's acks say
    /// if the gust generator did not take them), otherwise guided: the operator sets the speed
    /// and the PPDS as prompted on stderr. The locks are worked at the rig when asked (the
    /// device's status frame shows them; or Enter). On stdin: Enter (done), q (quit).
    #[arg(long, value_name = "PORT")]
    pub rig: Option<String>,
    /// On the rig: auto (the sweep sets the speed and the gust through the link; the device
    /// must take tunnel-speed) or guided (the operator does) [default: auto when the device
    /// takes tunnel-speed, else guided].
    #[arg(long, value_name = "MODE", value_parser = ["auto", "guided"])]
    pub drive: Option<String>,
    /// Baud rate of the rig link.
    #[arg(long, value_name = "BAUD", default_value_t = 921_600)]
    pub baud: u32,
    /// Parameter profile (TOML) [default: profiles/nata2.toml, or the built-in copy of it
    /// when that file is not there].
    #[arg(long, value_name = "PATH")]
    pub profile: Option<PathBuf>,
    /// Aerodynamic model: quasi-static, quasi-steady, unsteady, peters, section-6.2.
    #[arg(long, value_name = "M", default_value = "section-6.2")]
    pub model: String,
    /// Tunnel speed, m/s (required but with --from).
    #[arg(
        long,
        value_name = "U",
        allow_negative_numbers = true,
        required_unless_present = "from"
    )]
    pub speed: Option<f64>,
    /// Rebuild a recorded gust sweep (its /gust_sweep points; the transfer function fitted
    /// again) and report it as --sim does.
    #[arg(long, value_name = "RECORDING", conflicts_with_all = ["predict", "sim", "rig", "speed", "out", "seed"])]
    pub from: Option<PathBuf>,
    /// Gust frequencies FROM:TO:STEP, Hz (both ends included) [default: 1.5:4.5:0.1 with
    /// --predict, 1.5:4.5:0.5 with --sim].
    #[arg(long, value_name = "GRID", allow_hyphen_values = true)]
    pub freqs: Option<String>,
    /// Gust amplitude, deg (scales the linear response; the simulated gust's amplitude)
    /// [default: 1 with --predict, 0.5 with --sim].
    #[arg(long, value_name = "A", allow_negative_numbers = true)]
    pub amp_deg: Option<f64>,
    /// Gust lift model: quasi-steady, kussner, eq87, or all (--predict); the simulator's with
    /// --sim (all there means eq87, the model identified on the rig; the prediction shows all).
    #[arg(long, value_name = "M", default_value = "all")]
    pub gust_model: String,
    /// linear: the frequency response of the linearised model (linear stiffness, viscous
    /// damping) from its state matrices; simulation: harmonic gusts on the simulated rig,
    /// first harmonics fitted after the response settles.
    #[arg(long, value_name = "METHOD", default_value = "linear")]
    pub method: String,
    /// Pitch stiffness for --method simulation [default: cam] and --sim [default: linear, the
    /// prediction's]: linear or cam.
    #[arg(long, value_name = "LAW")]
    pub stiffness: Option<String>,
    /// Plunge damping for --method simulation [default: coulomb] and --sim [default: viscous]:
    /// viscous or coulomb.
    #[arg(long, value_name = "LAW")]
    pub damping: Option<String>,
    /// Time from the gust's start to the fit for --method simulation, s [default: long enough
    /// for the linearised model's free motion to decay by 1e-6, 10 to 600 s].
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub settle: Option<f64>,
    /// Gust periods fitted for --method simulation (1 to 1000).
    #[arg(long, value_name = "N", default_value_t = gust::DEFAULT_FIT_CYCLES,
          value_parser = super::runner::count(1, MAX_FIT_CYCLES))]
    pub cycles: usize,
    /// Print one JSON document instead of text.
    #[arg(long)]
    pub json: bool,
    /// Sensor noise seed of the simulator (--sim).
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
    /// --sim: gust periods in each window of the steadiness test and the fit (at most 1000).
    #[arg(long, value_name = "N", default_value_t = gs::DEFAULT_WINDOW_CYCLES,
          value_parser = super::runner::count(0, MAX_FIT_CYCLES))]
    pub window_cycles: usize,
    /// --sim: steady when the plunge and pitch per gust angle of two successive windows differ
    /// by at most this fraction.
    #[arg(long, value_name = "FRACTION", default_value_t = gs::DEFAULT_TOLERANCE, allow_negative_numbers = true)]
    pub tolerance: f64,
    /// --sim: longest wait for the steady response at one frequency, s.
    #[arg(long, value_name = "S", default_value_t = gs::DEFAULT_TIME_LIMIT_S, allow_negative_numbers = true)]
    pub time_limit: f64,
    /// --sim: leave out the locked wing's gust lift (and so the transfer function fit).
    #[arg(long)]
    pub no_locked_lift: bool,
    /// --sim: write the frequency response (plunge and pitch per gust angle, measured and the
    /// model's) as SVG.
    #[arg(long, value_name = "FILE")]
    pub svg: Option<PathBuf>,
    /// --sim: write the points as CSV.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// --sim: record the session (samples, events, the /gust_sweep topic) to this MCAP file.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Replace existing output files (written beside and renamed over them when complete).
    #[arg(long)]
    pub force: bool,
}

/// How `gust-response` computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    Linear,
    Simulation,
}

/// The checked options of `gust-response`.
#[derive(Debug, Clone)]
pub struct ResponsePlan {
    pub models: Vec<ModelConfig>,
    pub speed: f64,
    pub freqs_hz: Vec<f64>,
    pub amp_rad: f64,
    pub method: Method,
    pub settle_s: Option<f64>,
    pub cycles: usize,
}

/// Checks the options of `gust-response` (the speed against the profile's tunnel range).
pub fn response_plan(args: &GustResponseArgs, profile: &Profile) -> Result<ResponsePlan, CliError> {
    let kind: AeroKind = args
        .model
        .parse()
        .map_err(|e| CliError::usage(format!("--model: {e}")))?;
    let method = match args.method.as_str() {
        "linear" => Method::Linear,
        "simulation" => Method::Simulation,
        other => {
            return Err(CliError::usage(format!(
                "--method: unknown method `{other}`; expected linear or simulation"
            )));
        }
    };
    let stiffness: PitchStiffness = match (&args.stiffness, method) {
        (None, Method::Linear) => PitchStiffness::Linear,
        (None, Method::Simulation) => PitchStiffness::Cam,
        (Some(s), _) => s
            .parse()
            .map_err(|e| CliError::usage(format!("--stiffness: {e}")))?,
    };
    let damping: PlungeDamping = match (&args.damping, method) {
        (None, Method::Linear) => PlungeDamping::Viscous,
        (None, Method::Simulation) => PlungeDamping::Coulomb,
        (Some(s), _) => s
            .parse()
            .map_err(|e| CliError::usage(format!("--damping: {e}")))?,
    };
    if method == Method::Linear
        && (stiffness != PitchStiffness::Linear || damping != PlungeDamping::Viscous)
    {
        return Err(CliError::usage(format!(
            "--stiffness/--damping: the linear method is for linear stiffness and viscous \
             damping (got {stiffness} and {damping}); use --method simulation for the others"
        )));
    }
    if method == Method::Linear && (args.settle.is_some()) {
        return Err(CliError::usage(
            "--settle: applies to --method simulation only",
        ));
    }
    let speed = args
        .speed
        .ok_or_else(|| CliError::usage("--speed: the tunnel speed in m/s is required"))?;
    if !speed.is_finite() || speed <= 0.0 {
        return Err(CliError::usage(format!(
            "--speed: a gust needs the wind on: expected a positive speed in m/s, got {}",
            speed
        )));
    }
    profile
        .limits
        .check_speed("--speed", speed)
        .map_err(CliError::usage)?;
    let freqs_hz = parse_grid(
        "--freqs",
        args.freqs.as_deref().unwrap_or(DEFAULT_FREQS),
        "Hz",
    )?;
    if let Some(f) = freqs_hz.iter().find(|f| **f <= 0.0) {
        return Err(CliError::usage(format!(
            "--freqs: gust frequencies must be positive, got {f} Hz"
        )));
    }
    let amp_deg = args.amp_deg.unwrap_or(DEFAULT_AMP_DEG);
    if !amp_deg.is_finite() || amp_deg <= 0.0 {
        return Err(CliError::usage(format!(
            "--amp-deg: expected a positive gust amplitude in deg, got {amp_deg}"
        )));
    }
    let amp_rad = amp_deg.to_radians();
    if amp_rad > MAX_GUST_RAD {
        return Err(CliError::usage(format!(
            "--amp-deg: {amp_deg} deg is beyond the {} deg accepted",
            MAX_GUST_RAD.to_degrees().round()
        )));
    }
    if let Some(s) = args.settle
        && !(s.is_finite() && (0.0..=MAX_SETTLE_S).contains(&s))
    {
        return Err(CliError::usage(format!(
            "--settle: expected a time from 0 to {MAX_SETTLE_S} s, got {} s",
            super::runner::num(s)
        )));
    }
    if let Some(f) = freqs_hz.iter().find(|f| **f > MAX_PREDICT_FREQ_HZ) {
        return Err(CliError::usage(format!(
            "--freqs: gust frequencies up to {MAX_PREDICT_FREQ_HZ} Hz, got {} Hz",
            super::runner::num(*f)
        )));
    }
    if method == Method::Simulation {
        // Simulated time per model: the settling (at most 600 s when computed) and the fit.
        let settle = args.settle.unwrap_or(600.0);
        let total: f64 = freqs_hz
            .iter()
            .map(|f| settle + args.cycles as f64 / f)
            .sum();
        if total > MAX_GUST_SWEEP_S {
            return Err(CliError::usage(format!(
                "--freqs/--cycles/--settle: the simulation would run about {} s of simulated \
                 time a model, beyond the {MAX_GUST_SWEEP_S} s allowed",
                super::runner::num(total.round())
            )));
        }
    }
    if args.cycles == 0 {
        return Err(CliError::usage("--cycles: at least one gust period"));
    }
    let gust_models: Vec<GustModel> = if args.gust_model == "all" {
        GustModel::ALL.to_vec()
    } else {
        vec![
            args.gust_model
                .parse()
                .map_err(|e| CliError::usage(format!("--gust-model: {e} (or all)")))?,
        ]
    };
    let aero = AeroModel::new(kind);
    let models = gust_models
        .into_iter()
        .map(|gust| ModelConfig {
            aero,
            stiffness,
            damping,
            gust,
        })
        .collect();
    Ok(ResponsePlan {
        models,
        speed,
        freqs_hz,
        amp_rad,
        method,
        settle_s: args.settle,
        cycles: args.cycles,
    })
}

/// One gust lift model's response.
#[derive(Debug, Clone)]
pub struct ModelResponse {
    pub model: ModelConfig,
    pub points: Vec<ResponsePoint>,
    /// The simulated points' extra data (simulation only).
    pub simulated: Option<Vec<SimulatedPoint>>,
    /// The linearised model's stability and slowest decay rate, 1/s.
    pub stable: bool,
    pub slowest_decay_per_s: f64,
}

/// Computes the response of every model of the plan.
pub fn respond(profile: &Profile, plan: &ResponsePlan) -> Result<Vec<ModelResponse>, CliError> {
    let fail = |e: gust::GustResponseError| CliError::failure(e.to_string());
    plan.models
        .iter()
        .map(|&model| {
            let lin_sys = System::new(
                profile,
                ModelConfig::linear(model.aero).with_gust(model.gust),
            );
            let lin: LinearResponse = gust::linear_response(
                &lin_sys,
                plan.speed,
                if plan.method == Method::Linear {
                    &plan.freqs_hz
                } else {
                    &[]
                },
            )
            .map_err(fail)?;
            let (points, simulated) = match plan.method {
                Method::Linear => (lin.points, None),
                Method::Simulation => {
                    let sim_plan = SimPlan {
                        amplitude_rad: plan.amp_rad,
                        settle_s: plan.settle_s,
                        cycles: plan.cycles,
                    };
                    let pts = gust::simulated_response(
                        profile,
                        model,
                        plan.speed,
                        &plan.freqs_hz,
                        &sim_plan,
                    )
                    .map_err(fail)?;
                    (pts.iter().map(|p| p.response).collect(), Some(pts))
                }
            };
            Ok(ModelResponse {
                model,
                points,
                simulated,
                stable: lin.stable,
                slowest_decay_per_s: lin.slowest_decay_per_s,
            })
        })
        .collect()
}

/// Which responses of a point have a phase: all of the linear model's; a simulated one's
/// where the simulated sensors resolve it ([`gust::resolved_by_sensors`]).
fn point_resolved(
    profile: &Profile,
    amp_rad: f64,
    p: &ResponsePoint,
    sim: Option<&SimulatedPoint>,
) -> [bool; 4] {
    match sim {
        Some(_) => gust::resolved_by_sensors(profile, amp_rad, p),
        None => [true; 4],
    }
}

/// The phase where the response is resolved, else none.
fn phase_if(z: nalgebra::Complex<f64>, resolved: bool) -> Option<f64> {
    resolved.then(|| polar(z).phase_deg)
}

fn point_json(
    p: &ResponsePoint,
    amp_rad: f64,
    sim: Option<&SimulatedPoint>,
    resolved: [bool; 4],
) -> Value {
    let (h, a, l, f) = (
        polar(p.plunge),
        polar(p.pitch),
        polar(p.lift),
        polar(p.balance_fy),
    );
    let mut v = json!({
        "frequency_hz": p.frequency_hz,
        "plunge_m_per_rad": h.amplitude,
        "plunge_phase_deg": phase_if(p.plunge, resolved[0]),
        "pitch_rad_per_rad": a.amplitude,
        "pitch_phase_deg": phase_if(p.pitch, resolved[1]),
        "lift_n_per_rad": l.amplitude,
        "lift_phase_deg": phase_if(p.lift, resolved[2]),
        "balance_fy_n_per_rad": f.amplitude,
        "balance_fy_phase_deg": phase_if(p.balance_fy, resolved[3]),
        "plunge_amplitude_m": h.amplitude * amp_rad,
        "pitch_amplitude_rad": a.amplitude * amp_rad,
        "lift_amplitude_n": l.amplitude * amp_rad,
    });
    if let Some(s) = sim {
        let o = v.as_object_mut().expect("an object");
        o.insert("plunge_half_p2p_m".into(), json!(s.plunge_half_p2p_m));
        o.insert("pitch_half_p2p_rad".into(), json!(s.pitch_half_p2p_rad));
        o.insert("plunge_mean_m".into(), json!(s.plunge_mean_m));
        o.insert("pitch_mean_rad".into(), json!(s.pitch_mean_rad));
        o.insert("settle_s".into(), json!(s.settle_s));
        o.insert("fit_s".into(), json!(s.fit_s));
        for (k, name) in ["plunge", "pitch", "lift", "balance_fy"].iter().enumerate() {
            o.insert(format!("{name}_resolved"), json!(resolved[k]));
        }
    }
    v
}

/// Runs `flutterlab gust-response`.
pub fn run_response(args: GustResponseArgs) -> Result<(), CliError> {
    if args.drive.is_some() && args.rig.is_none() {
        return Err(CliError::usage(
            "--drive: for --rig only (the simulator's gust sweep is automatic)",
        ));
    }
    if args.rig.is_some() && args.seed.is_some() {
        return Err(CliError::usage("--seed: applies to --sim only"));
    }
    if args.sim || args.rig.is_some() || args.from.is_some() {
        return run_sweep(&args);
    }
    if !args.predict {
        return Err(CliError::usage(
            "gust-response: say what to run: --predict (the model alone), --sim (the sweep on \
             the simulator) or --rig PORT (the sweep on the rig)",
        ));
    }
    for (set, flag) in [
        (args.svg.is_some(), "--svg"),
        (args.csv.is_some(), "--csv"),
        (args.out.is_some(), "--out"),
        (args.seed.is_some(), "--seed"),
        (args.no_locked_lift, "--no-locked-lift"),
    ] {
        if set {
            return Err(CliError::usage(format!("{flag}: applies to --sim only")));
        }
    }
    let (profile, profile_name) = super::load_profile_named(args.profile.as_deref())?;
    let plan = response_plan(&args, &profile)?;
    let start = Instant::now();
    let responses = respond(&profile, &plan)?;
    let wall_s = start.elapsed().as_secs_f64();
    let method = match plan.method {
        Method::Linear => "linear",
        Method::Simulation => "simulation",
    };
    let first = plan.models[0];
    if args.json {
        let models: Vec<Value> = responses
            .iter()
            .map(|r| {
                let points: Vec<Value> = r
                    .points
                    .iter()
                    .enumerate()
                    .map(|(i, p)| {
                        let sim = r.simulated.as_ref().map(|s| &s[i]);
                        let res = point_resolved(&profile, plan.amp_rad, p, sim);
                        point_json(p, plan.amp_rad, sim, res)
                    })
                    .collect();
                let (peak_h, peak_a) = peaks(&profile, plan.amp_rad, r);
                json!({
                    "gust_model": r.model.gust.name(),
                    "linear_stable": r.stable,
                    "slowest_decay_per_s": r.slowest_decay_per_s,
                    "peak_plunge_frequency_hz": peak_h,
                    "peak_pitch_frequency_hz": peak_a,
                    "points": points,
                })
            })
            .collect();
        let v = json!({
            "profile": profile_name,
            "model": first.aero.label(),
            "stiffness": first.stiffness.name(),
            "damping": first.damping.name(),
            "method": method,
            "speed_m_s": plan.speed,
            "amplitude_deg": plan.amp_rad.to_degrees(),
            "models": models,
            "wall_s": wall_s,
        });
        emit(&format!(
            "{}\n",
            serde_json::to_string_pretty(&v).expect("JSON serialises")
        ))
    } else {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{} | {} stiffness, {} damping | U = {} m/s | gust amplitude {} deg | {method}",
            first.aero.label(),
            first.stiffness,
            first.damping,
            plan.speed,
            plan.amp_rad.to_degrees()
        );
        for r in &responses {
            let (peak_h, peak_a) = peaks(&profile, plan.amp_rad, r);
            let _ = writeln!(
                s,
                "\ngust model {}: peaks at {} (plunge), {} (pitch){}",
                r.model.gust,
                peak_text(peak_h),
                peak_text(peak_a),
                match (r.stable, peak_h.is_some() && peak_a.is_some()) {
                    (false, _) => " (the linearised model is unstable here: no steady response)",
                    (true, false) => " (-: no response)",
                    (true, true) => "",
                }
            );
            let _ = writeln!(
                s,
                "{:>7}  {:>10} {:>7}  {:>10} {:>7}  {:>9} {:>7}",
                "f Hz", "plunge mm", "deg", "pitch deg", "deg", "lift N", "deg"
            );
            let mut unresolved = false;
            for (i, p) in r.points.iter().enumerate() {
                let (h, a, l) = (polar(p.plunge), polar(p.pitch), polar(p.lift));
                let res = point_resolved(
                    &profile,
                    plan.amp_rad,
                    p,
                    r.simulated.as_ref().map(|s| &s[i]),
                );
                unresolved |= res[..3].contains(&false);
                let ph =
                    |z, ok| phase_if(z, ok).map_or_else(|| "-".to_string(), |d| format!("{d:.1}"));
                let _ = writeln!(
                    s,
                    "{:>7.3}  {:>10.4} {:>7}  {:>10.4} {:>7}  {:>9.4} {:>7}",
                    p.frequency_hz,
                    h.amplitude * plan.amp_rad * 1e3,
                    ph(p.plunge, res[0]),
                    (a.amplitude * plan.amp_rad).to_degrees(),
                    ph(p.pitch, res[1]),
                    l.amplitude * plan.amp_rad,
                    ph(p.lift, res[2])
                );
            }
            if unresolved {
                let _ = writeln!(
                    s,
                    "(deg -: a response below half a count of the simulated sensor has no phase)"
                );
            }
        }
        let _ = writeln!(s, "\n{} frequencies in {wall_s:.3} s", plan.freqs_hz.len());
        emit(&s)
    }
}

/// The peak frequencies of plunge and pitch over the responses that have a phase.
fn peaks(profile: &Profile, amp_rad: f64, r: &ModelResponse) -> (Option<f64>, Option<f64>) {
    let res: Vec<[bool; 4]> = r
        .points
        .iter()
        .enumerate()
        .map(|(i, p)| point_resolved(profile, amp_rad, p, r.simulated.as_ref().map(|s| &s[i])))
        .collect();
    // A response without a phase takes no part in the peak (NaN to peak_frequency).
    let nan = nalgebra::Complex::new(f64::NAN, 0.0);
    let masked: Vec<ResponsePoint> = r
        .points
        .iter()
        .zip(&res)
        .map(|(p, ok)| ResponsePoint {
            plunge: if ok[0] { p.plunge } else { nan },
            pitch: if ok[1] { p.pitch } else { nan },
            ..*p
        })
        .collect();
    (
        peak_frequency(&masked, |p| p.plunge.norm()),
        peak_frequency(&masked, |p| p.pitch.norm()),
    )
}

/// Longest simulated time the gust response sweep may take, s.
pub const MAX_GUST_SWEEP_S: f64 = 36_000.0;
/// Most gust periods in a fit (`--cycles`) or a window (`--window-cycles`).
pub const MAX_FIT_CYCLES: usize = 1000;
/// Longest `--settle`, s.
pub const MAX_SETTLE_S: f64 = 3600.0;
/// Highest gust frequency of `gust-response --predict`, Hz.
pub const MAX_PREDICT_FREQ_HZ: f64 = 100.0;
/// Longest `--time-limit` of `gust-response --sim`, s.
pub const MAX_GUST_TIME_LIMIT_S: f64 = 3600.0;

/// The checked options of `gust-response --sim`.
struct SweepSetup {
    model: ModelConfig,
    plan: GustPlan,
}

fn sweep_setup(
    args: &GustResponseArgs,
    profile: &Profile,
    speed: f64,
) -> Result<SweepSetup, CliError> {
    if args.method != "linear" || args.settle.is_some() || args.cycles != gust::DEFAULT_FIT_CYCLES {
        return Err(CliError::usage(
            "--method/--settle/--cycles: apply to --predict only (--sim waits for the steady \
             response itself: see --window-cycles, --tolerance, --time-limit)",
        ));
    }
    let kind: AeroKind = args
        .model
        .parse()
        .map_err(|e| CliError::usage(format!("--model: {e}")))?;
    let stiffness: PitchStiffness = args
        .stiffness
        .as_deref()
        .unwrap_or("linear")
        .parse()
        .map_err(|e| CliError::usage(format!("--stiffness: {e}")))?;
    let damping: PlungeDamping = args
        .damping
        .as_deref()
        .unwrap_or("viscous")
        .parse()
        .map_err(|e| CliError::usage(format!("--damping: {e}")))?;
    let gust_model = if args.gust_model == "all" {
        GustModel::Eq87
    } else {
        args.gust_model
            .parse()
            .map_err(|e| CliError::usage(format!("--gust-model: {e}")))?
    };
    if !speed.is_finite() || speed <= 0.0 {
        return Err(CliError::usage(format!(
            "--speed: a gust needs the wind on: expected a positive speed in m/s, got {}",
            speed
        )));
    }
    profile
        .limits
        .check_speed("--speed", speed)
        .map_err(CliError::usage)?;
    let freqs_hz = parse_grid(
        "--freqs",
        args.freqs.as_deref().unwrap_or(gs::DEFAULT_FREQS),
        "Hz",
    )?;
    let amp_deg = args.amp_deg.unwrap_or(gs::DEFAULT_AMP_DEG);
    let mut plan = GustPlan::new(speed, freqs_hz, amp_deg.to_radians());
    plan.window_cycles = args.window_cycles;
    plan.tolerance = args.tolerance;
    plan.time_limit_s = args.time_limit;
    plan.locked_lift = !args.no_locked_lift;
    if args.time_limit > MAX_GUST_TIME_LIMIT_S {
        return Err(CliError::usage(format!(
            "--time-limit: at most {MAX_GUST_TIME_LIMIT_S} s a frequency, got {} s",
            super::runner::num(args.time_limit)
        )));
    }
    // Two windows are compared for steadiness: at the lowest frequency they must fit in the
    // time limit, or every frequency would run to it.
    if let Some(f) = plan.freqs_hz.iter().copied().reduce(f64::min)
        && f > 0.0
        && args.time_limit > 0.0
        && 2.0 * args.window_cycles as f64 / f > args.time_limit
    {
        return Err(CliError::usage(format!(
            "--freqs/--window-cycles: at {} Hz two windows of {} gust periods last {} s, beyond \
             --time-limit {} s",
            super::runner::num(f),
            args.window_cycles,
            super::runner::num((2.0 * args.window_cycles as f64 / f).round()),
            super::runner::num(args.time_limit)
        )));
    }
    plan.validate().map_err(|(what, m)| {
        let flag = match what {
            "speed" => "--speed",
            "freqs" => "--freqs",
            "amp" => "--amp-deg",
            "window_cycles" => "--window-cycles",
            "tolerance" => "--tolerance",
            _ => "--time-limit",
        };
        CliError::usage(format!("{flag}: {m}"))
    })?;
    Ok(SweepSetup {
        model: ModelConfig {
            aero: AeroModel::new(kind),
            stiffness,
            damping,
            gust: gust_model,
        },
        plan,
    })
}

/// The model's curves for the SVG: the linearised model on 121 frequencies over the plan's.
fn curves(
    profile: &Profile,
    aero: AeroModel,
    plan: &GustPlan,
) -> Result<Vec<(GustModel, LinearResponse)>, CliError> {
    gs::plan_curves(profile, aero, plan).map_err(CliError::failure)
}

/// A peak frequency for the text, `- Hz` when there is none.
fn peak_text(f: Option<f64>) -> String {
    match f {
        Some(f) => format!("{f:.3} Hz"),
        None => "- Hz".into(),
    }
}

fn coefficients_json(c: &gust::LiftTransfer) -> Value {
    json!({ "n1": c.n1, "n0": c.n0, "d1": c.d1, "d0": c.d0,
            "steady_gain_n_per_deg": c.steady_gain() })
}

/// A recorded gust sweep's messages ([`gs::rebuild`]), and its file.
fn from_recording(path: &Path) -> Result<(gs::Rebuilt, PathBuf, Option<Profile>), CliError> {
    let rec = super::record::open_recording(path, "--from")?;
    let msgs = rec.procedure(gs::GUST_SWEEP_TOPIC);
    if msgs.is_empty() {
        return Err(CliError::usage(format!(
            "{}: --from: no {} messages: not a recorded gust sweep",
            path.display(),
            gs::GUST_SWEEP_TOPIC
        )));
    }
    let r = gs::rebuild(msgs)
        .map_err(|e| CliError::usage(format!("{}: --from: {e}", path.display())))?;
    Ok((r, path.to_path_buf(), rec.profile().ok()))
}

/// How long `gust-response --rig` waits for the device's first status frame.
pub const STATUS_WAIT: std::time::Duration = std::time::Duration::from_secs(2);

/// The drive on the rig: what `--drive` asks for, or what the device takes (its status), and
/// why; `--drive auto` on a device that does not take tunnel-speed is a usage error naming the
/// missing status bit.
fn rig_drive(
    asked: Option<&str>,
    port: &str,
    status: Option<crate::rig::RigStatus>,
    remote: crate::session::Remote,
) -> Result<(gs::Drive, String), CliError> {
    let missing = gs::Drive::missing(remote).join(" and ");
    let lacks = match status {
        None => format!(
            "no status frame from the device in {} s, so nothing says it takes tunnel-speed \
             (status bit 3)",
            STATUS_WAIT.as_secs()
        ),
        Some(_) => format!("the device does not take {missing}"),
    };
    let auto = gs::Drive::for_remote(remote) == gs::Drive::Automatic;
    match (asked, auto) {
        (Some("guided"), _) => Ok((gs::Drive::Guided, "--drive guided".into())),
        (Some(_), false) => Err(CliError::usage(format!(
            "--drive auto: {port}: {lacks}; run guided (--drive guided) or on a device with fan \
             control"
        ))),
        (_, true) => Ok((
            gs::Drive::Automatic,
            if asked.is_some() {
                "--drive auto".into()
            } else {
                "the device takes tunnel-speed".into()
            },
        )),
        (None, false) => Ok((gs::Drive::Guided, lacks)),
    }
}

/// The sweep on the rig: driven by wall time (the link's samples come as the rig makes them),
/// prompts on stderr, the operator's Enter (done) and q (quit) on stdin. Returns the sweep and
/// the length of the session in the rig's time.
fn sweep_on_rig(
    args: &GustResponseArgs,
    port: &str,
    profile: &Profile,
    plan: &GustPlan,
    out: Option<(crate::record::OutputFile, &Path)>,
) -> Result<(GustSweep, f64, gs::Drive), CliError> {
    use crate::session::Source as _;
    use crate::session::acquisition::Notice;
    let mut src = crate::session::LinkSource::open(port, args.baud, profile)
        .map_err(|e| CliError::usage(format!("--rig: {e}")))?;
    let status = src.wait_for_status(STATUS_WAIT);
    let (drive, why) = rig_drive(args.drive.as_deref(), port, status, src.remote())?;
    let rate = src.sample_rate_hz();
    let mut acq = crate::session::Acquisition::new(Box::new(src));
    let mut target = None;
    if let Some((plan, path)) = out {
        let (factory, cell) =
            super::planned_recorder(plan, path, profile, "one recording per sweep");
        target = Some(cell);
        acq = acq.with_recorder(factory, true);
    }
    let mut sweep = GustSweep::with_drive(plan.clone(), profile, rate, drive, true);
    super::note(&format!(
        "flutterlab gust-response: {} on the rig ({why}){}; the locks are worked at the rig \
         when asked. Type Enter when a step asked for is done, q to quit.",
        drive.name(),
        match drive {
            gs::Drive::Automatic => ": the sweep sets the tunnel speed and the PPDS gust",
            gs::Drive::Guided => ": set the tunnel speed and the PPDS as prompted",
        }
    ));
    // A bound on the whole: the flow, and each frequency's free and locked waits; the
    // runner's rig loop holds it as a wall-clock limit, with stdin and the signals.
    let max_s = plan.flow_s + 60.0 + plan.freqs_hz.len() as f64 * 2.0 * (plan.time_limit_s + 10.0);
    let mut ops = super::runner::RigLoop::start(Some((max_s, "--time-limit")))
        .with_silence_limit(plan.time_limit_s, "--time-limit");
    let clock = Instant::now();
    let (mut last_prompt, mut last_status) = (String::new(), 0.0);
    let mut stopped: Option<String> = None;
    let mut signal: Option<i32> = None;
    while sweep.phase() != gs::Phase::Finished {
        let t = match ops.tick() {
            Ok(t) => t,
            Err(stop) => {
                if let super::runner::LoopStop::Signal(sig) = stop {
                    signal = Some(sig);
                }
                stopped = Some(format!(
                    "{} (waiting for {})",
                    stop.error("the gust sweep").message,
                    sweep.waiting_for()
                ));
                break;
            }
        };
        let mut n = 0;
        acq.poll(t, |s| {
            n += 1;
            sweep.push(s)
        });
        ops.samples(n);
        for n in acq.take_notices() {
            match n {
                Notice::Alarm { message, .. } => {
                    super::note(&format!("ALARM: {message}"));
                    sweep.alarm(&message);
                }
                Notice::Message(m) => super::note(&m),
            }
        }
        if let Err(e) = gs::service(&mut acq, &mut sweep) {
            stopped = Some(e);
            break;
        }
        let lines = ops.lines();
        if ops.stdin_closed() && drive == gs::Drive::Guided && sweep.prompt().is_some() {
            stopped = Some(
                super::runner::LoopStop::StdinClosed
                    .error("the gust sweep")
                    .message,
            );
            break;
        }
        for cmd in lines {
            match cmd.as_str() {
                "" | "d" => {
                    if let Err(e) = sweep.confirm() {
                        super::note(&e);
                    }
                }
                "q" => {
                    stopped = Some("the gust sweep was quit before its end".into());
                    sweep.fail("quit by the operator".into());
                }
                other => super::note(&format!("unknown input `{other}`: Enter (done), q (quit)")),
            }
        }
        if let Err(e) = gs::service(&mut acq, &mut sweep) {
            stopped = Some(e);
            break;
        }
        let prompt = sweep.prompt().unwrap_or_default();
        if !prompt.is_empty() && prompt != last_prompt {
            super::note(&format!(">> {prompt}"));
        }
        last_prompt = prompt;
        if t - last_status >= 2.0 {
            last_status = t;
            super::note(&format!("   {}", sweep.waiting_for()));
        }
    }
    let t_end = clock.elapsed().as_secs_f64();
    let failed = stopped.or_else(|| sweep.failed().map(str::to_string));
    if failed.is_some() && drive == gs::Drive::Automatic {
        // The sweep stopped before its end: its gust goes off.
        let _ = acq.apply(crate::session::Control::Gust(None));
    }
    let kept = super::finish_recording(&mut acq, target)?;
    if let Some(sig) = signal {
        return Err(CliError {
            message: format!("{}; {kept}", failed.unwrap_or_default()),
            status: 128 + sig,
        });
    }
    match failed {
        Some(r) => Err(CliError::failure(r)),
        None => Ok((sweep, t_end, drive)),
    }
}

/// `flutterlab gust-response --sim` and `--rig PORT`: the gust response sweep on the
/// simulator or on the rig.
fn run_sweep(args: &GustResponseArgs) -> Result<(), CliError> {
    let (profile, profile_name) = super::load_profile_named(args.profile.as_deref())?;
    let (profile, profile_name, rebuilt) = match &args.from {
        // The recording's profile (its sniffer, wing and semichord), where it holds one.
        Some(path) => {
            let (r, path, recorded) = from_recording(path)?;
            match recorded {
                Some(p) => {
                    let name = format!("{} (recorded)", p.name);
                    (p, name, Some((r, path)))
                }
                None => (profile, profile_name, Some((r, path))),
            }
        }
        None => (profile, profile_name, None),
    };
    let speed = match (&rebuilt, args.speed) {
        (Some(r), _) => r.0.plan.speed_m_s,
        (None, Some(u)) => u,
        (None, None) => {
            return Err(CliError::usage(
                "--speed: the tunnel speed in m/s is required",
            ));
        }
    };
    let mut setup = sweep_setup(args, &profile, speed)?;
    if let Some(r) = &rebuilt {
        setup.plan = r.0.plan.clone();
    }
    // Every output is checked before the sweep runs.
    let planned = |path: &Option<PathBuf>, flag| -> Result<_, CliError> {
        path.as_ref()
            .map(|p| super::plan_file(p, args.force, flag))
            .transpose()
    };
    let out_plan = planned(&args.out, "--out")?;
    let (svg_plan, csv_plan) = (planned(&args.svg, "--svg")?, planned(&args.csv, "--csv")?);
    let start = Instant::now();
    let model = setup.model;
    let out = out_plan.zip(args.out.as_deref());
    let (points, transfer, sim_s, drive, on) = match (&args.rig, rebuilt) {
        (_, Some((r, path))) => {
            let transfer = r.plan.locked_lift.then(|| {
                gs::transfer_report(
                    &r.points,
                    r.plan.speed_m_s,
                    profile.geometry.semichord_m,
                    gust::quasi_steady_lift_per_deg(&profile),
                )
            });
            let state = match (&r.failed, r.finished) {
                (Some(why), _) => format!(", stopped: {why}"),
                (None, false) => ", not finished".to_string(),
                (None, true) => String::new(),
            };
            (
                r.points,
                transfer,
                r.t_end_s,
                r.drive,
                format!("{} (recorded, {}{state})", path.display(), r.drive.name()),
            )
        }
        (Some(port), None) => {
            let (sweep, t, drive) = sweep_on_rig(args, port, &profile, &setup.plan, out)?;
            (
                sweep.points().to_vec(),
                sweep.transfer_outcome().cloned(),
                t,
                drive,
                format!("the rig at {port} ({})", drive.name()),
            )
        }
        (None, None) => {
            let mut src = crate::session::SimSource::new(&profile, model);
            if let Some(seed) = args.seed {
                src = src.with_seed(seed);
            }
            let rate = profile.rig.sample_rate_hz;
            // A signal ends the run loop; the recording is then finished.
            super::runner::watch_signals();
            let mut acq = crate::session::Acquisition::new(Box::new(src))
                .with_stop(super::runner::stop_reason);
            let mut target = None;
            if let Some((plan, path)) = out {
                let (factory, cell) =
                    super::planned_recorder(plan, path, &profile, "one recording per sweep");
                target = Some(cell);
                acq = acq.with_recorder(factory, true);
            }
            let mut sweep = GustSweep::new(setup.plan.clone(), &profile, rate);
            let ran = gs::run(&mut acq, &mut sweep, 0.0, MAX_GUST_SWEEP_S, |_| {});
            let kept = super::finish_recording(&mut acq, target)?;
            let sim_s = ran.map_err(|e| {
                super::runner::signal_exit(&e, &kept).unwrap_or_else(|| CliError::failure(e))
            })?;
            (
                sweep.points().to_vec(),
                sweep.transfer_outcome().cloned(),
                sim_s,
                gs::Drive::Automatic,
                "the simulator".to_string(),
            )
        }
    };
    let points = &points[..];
    let plan = &setup.plan;
    let predictions = gs::model_predictions(&profile, model.aero, plan.speed_m_s, &plan.freqs_hz)
        .map_err(CliError::failure)?;
    let title = if args.rig.is_some() || args.from.is_some() {
        format!(
            "gust response at {} m/s on {on}, gust {} deg; prediction: {} (linearised)",
            plan.speed_m_s,
            plan.amp_rad.to_degrees(),
            model.aero.label()
        )
    } else {
        format!(
            "gust response at {} m/s on {on}: {} ({} stiffness, {} damping, {} gust lift), \
             gust {} deg",
            plan.speed_m_s,
            model.aero.label(),
            model.stiffness.name(),
            model.damping.name(),
            model.gust.name(),
            plan.amp_rad.to_degrees()
        )
    };
    if let Some(p) = svg_plan {
        let c = curves(&profile, model.aero, plan)?;
        super::write_planned(p, &gs::svg(points, &c, &title), "--svg")?;
    }
    if let Some(p) = csv_plan {
        super::write_planned(p, &gs::points_csv(points), "--csv")?;
    }
    // A response not resolved is NaN here: it takes no part in the peak.
    let nan = nalgebra::Complex::new(f64::NAN, f64::NAN);
    let measured: Vec<ResponsePoint> = points
        .iter()
        .map(|p| ResponsePoint {
            frequency_hz: p.frequency_hz,
            plunge: p.plunge().unwrap_or(nan),
            pitch: p.pitch().unwrap_or(nan),
            lift: nalgebra::Complex::new(0.0, 0.0),
            balance_fy: nalgebra::Complex::new(0.0, 0.0),
        })
        .collect();
    let still = points.iter().filter(|p| !p.plunge_resolved).count();
    if still > 0 {
        super::note(&format!(
            "flutterlab: the plunge did not move beyond its noise at {still} of {} frequencies \
             (with Coulomb friction a small gust leaves the carriage stuck): those are shown \
             below the noise, with no phase, and take no part in the peak",
            points.len()
        ));
    }
    let peak_h = peak_frequency(&measured, |p| p.plunge.norm());
    let peak_a = peak_frequency(&measured, |p| p.pitch.norm());
    let wall_s = start.elapsed().as_secs_f64();
    if args.json {
        let pts: Vec<Value> = points
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let mut v = serde_json::to_value(p).expect("a point serialises");
                let mut m = serde_json::Map::new();
                for (g, r) in &predictions {
                    let q = &r.points[i];
                    let (h, a, l) = (polar(q.plunge), polar(q.pitch), polar(q.lift));
                    m.insert(
                        g.name().into(),
                        json!({
                            "plunge_per_gust_m_per_rad": h.amplitude,
                            "plunge_phase_deg": h.phase_deg,
                            "pitch_per_gust_rad_per_rad": a.amplitude,
                            "pitch_phase_deg": a.phase_deg,
                            "lift_per_gust_n_per_rad": l.amplitude,
                            "lift_phase_deg": l.phase_deg,
                        }),
                    );
                }
                v["model"] = Value::Object(m);
                v
            })
            .collect();
        let left_out = |l: &[gs::LeftOut]| -> Value {
            l.iter()
                .map(|l| json!({ "frequency_hz": l.frequency_hz, "reason": l.reason }))
                .collect()
        };
        let transfer = transfer.as_ref().map(|t| match t {
            Ok(t) => json!({
                "form": "(n1 p + n0) / (p^2 + d1 p + d0), lift in N per deg of gust at 10 m/s, \
                         p the Laplace variable of s = U t / b",
                "fitted": coefficients_json(&t.fitted),
                "uncertainty": { "n1": t.uncertainty.n1, "n0": t.uncertainty.n0,
                                 "d1": t.uncertainty.d1, "d0": t.uncertainty.d0,
                                 "meaning": "one standard uncertainty of each fitted coefficient" },
                "eq87": coefficients_json(&t.eq87),
                "kussner": coefficients_json(&t.kussner),
                "points": t.points,
                "used_frequencies_hz": t.used_hz,
                "left_out": left_out(&t.left_out),
                "stable": t.stable,
                "reduced_frequency_min": t.k_min,
                "reduced_frequency_max": t.k_max,
                "relative_rms_misfit": t.relative_rms_misfit,
                "chi2_per_dof": t.chi2_per_dof,
            }),
            Err(r) => json!({
                "refused": r.refused,
                "advice": r.advice,
                "used_frequencies_hz": r.used_hz,
                "left_out": left_out(&r.left_out),
            }),
        });
        let v = json!({
            "profile": profile_name,
            "source": if args.from.is_some() {
                "recording"
            } else if args.rig.is_some() {
                "rig"
            } else {
                "sim"
            },
            "port": args.rig,
            "drive": drive,
            "model": model.aero.label(),
            "stiffness": model.stiffness.name(),
            "damping": model.damping.name(),
            "gust_model": model.gust.name(),
            "seed": if args.rig.is_some() || args.from.is_some() {
                None
            } else {
                Some(args.seed.unwrap_or(profile.sensors.noise_seed))
            },
            "speed_m_s": plan.speed_m_s,
            "amplitude_deg": plan.amp_rad.to_degrees(),
            "window_cycles": plan.window_cycles,
            "tolerance": plan.tolerance,
            "time_limit_s": plan.time_limit_s,
            "points": pts,
            "peak_plunge_frequency_hz": peak_h,
            "peak_pitch_frequency_hz": peak_a,
            "transfer_function": transfer,
            "sim_time_s": sim_s,
            "wall_s": wall_s,
        });
        emit(&format!(
            "{}\n",
            serde_json::to_string_pretty(&v).expect("JSON serialises")
        ))
    } else {
        emit(&format!(
            "{title}\n{}\npeaks at {} (plunge), {} (pitch){}\n{} frequencies, \
             {sim_s:.1} s {} in {wall_s:.2} s\n",
            gs::table_text(points, &predictions, transfer.as_ref()),
            peak_text(peak_h),
            peak_text(peak_a),
            if peak_h.is_none() || peak_a.is_none() {
                " (-: no response above the noise)"
            } else {
                ""
            },
            points.len(),
            if args.rig.is_some() {
                "on the rig"
            } else {
                "simulated"
            }
        ))
    }
}
