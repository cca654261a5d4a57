//! `flutterlab simulate`: one time-domain run of the simulated rig from a displaced start, with
//! the sensor model and the streaming LCO analysis, as the console would see it.
//!
//! The live analysis runs on the sensor readings (quantised encoders), exactly as on the rig;
//! the tail figures (`plunge_amplitude_m`, `pitch_amplitude_rad`, `frequency_hz`) come from
//! the exact simulated motion over the last `--tail` seconds. Like the rig's safety stop, a
//! run ends one second after a safety limit (`profile.limits`) is crossed.

use super::{CliError, emit, load_profile};
use crate::analysis::{LcoAnalyzer, LcoReport, Outcome, analyse_tail};
use crate::model::aero::MAX_LAG_STATES;
use crate::model::{
    AeroKind, AeroModel, Axis, Gust, ModelConfig, PitchStiffness, PlungeDamping, Profile,
};
use crate::sim::{Channel, RigSim, Sample, SensorModel, SimError, Truth};
use clap::Args;
use serde_json::{Value, json};
use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The profile used without `--profile`.
pub const DEFAULT_PROFILE: &str = super::DEFAULT_PROFILE;
/// Tail the amplitudes are taken over without `--tail`, s.
pub const DEFAULT_TAIL_S: f64 = 5.0;
/// Longest run accepted, s (ten hours of simulated time).
pub const MAX_DURATION_S: f64 = 36_000.0;
/// Time the run goes on after a safety limit is crossed, s.
pub const STOP_AFTER_LIMIT_S: f64 = 1.0;

/// One time-domain run from a displaced start: outcome, LCO amplitude and frequency.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Parameter profile (TOML) [default: profiles/nata2.toml, or the built-in copy of it
    /// when that file is not there].
    #[arg(long, value_name = "PATH")]
    pub profile: Option<PathBuf>,
    /// Aerodynamic model: quasi-static, quasi-steady, unsteady, peters, section-6.2.
    #[arg(long, value_name = "M", default_value = "section-6.2")]
    pub model: String,
    /// Peters inflow states N (1 to 12), for the peters model.
    #[arg(long, value_name = "N", default_value_t = crate::model::aero::DEFAULT_LAG_STATES)]
    pub lag_states: usize,
    /// Tunnel speed, m/s (profile units for nondimensional profiles).
    #[arg(long, value_name = "U", allow_negative_numbers = true)]
    pub speed: f64,
    /// Initial plunge displacement, m (down positive), released at rest.
    #[arg(
        long,
        value_name = "M",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    pub h0: f64,
    /// Initial pitch angle, rad (nose up positive), released at rest.
    #[arg(
        long,
        value_name = "RAD",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    pub alpha0: f64,
    /// Simulated time, s.
    #[arg(
        long,
        value_name = "S",
        default_value_t = 30.0,
        allow_negative_numbers = true
    )]
    pub duration: f64,
    /// Pitch stiffness: linear or cam.
    #[arg(long, value_name = "LAW", default_value = "cam")]
    pub stiffness: String,
    /// Plunge damping: viscous or coulomb.
    #[arg(long, value_name = "LAW", default_value = "coulomb")]
    pub damping: String,
    /// Length of the tail the amplitudes and frequency are taken over, s [default: 5, or the
    /// whole run when shorter].
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub tail: Option<f64>,
    /// Noise seed of the sensor model (default: the profile's `sensors.noise_seed`).
    #[arg(long, value_name = "SEED")]
    pub seed: Option<u64>,
    /// Write the whole time history (truth, sensor values and counts, live state) as CSV. The
    /// file must not exist (see --force); it is written whole or not at all.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Replace an existing --csv file (a regular file only; written beside it and renamed
    /// over it when complete).
    #[arg(long)]
    pub force: bool,
    #[command(flatten)]
    pub gust: super::gust::GustArgs,
    /// A controller file (TOML, `flutterlab control design`): the law is stepped at the sample
    /// rate from the sensors' channels and commands the flap (the profile needs a `[flap]`
    /// table, and the controller the profile's sample rate).
    #[arg(long, value_name = "C.toml")]
    pub controller: Option<PathBuf>,
    /// Time the controller is armed at, s (before it the flap command is 0).
    #[arg(
        long,
        value_name = "S",
        default_value_t = 0.0,
        allow_negative_numbers = true,
        requires = "controller"
    )]
    pub arm_at: f64,
    /// Print one JSON document instead of text.
    #[arg(long)]
    pub json: bool,
}

/// A controller file read and checked, with where it came from.
#[derive(Debug, Clone)]
pub(crate) struct ControllerPlan {
    pub(crate) file: crate::control::file::ControllerFile,
    pub(crate) path: PathBuf,
    /// Arming time, s.
    pub(crate) arm_at_s: f64,
}

/// Checks a controller against the profile it is to run on
/// ([`crate::cli::control::check_for_profile`]).
pub(crate) fn check_controller(
    flag: &str,
    c: &ControllerPlan,
    profile: &Profile,
) -> Result<(), CliError> {
    crate::cli::control::check_for_profile(&c.path, flag, &c.file, profile)
}

/// The checked options of one run.
#[derive(Debug, Clone)]
pub(crate) struct Plan {
    pub(crate) model: ModelConfig,
    /// A gust from the start of the run.
    pub(crate) gust: Option<Gust>,
    pub(crate) speed: f64,
    pub(crate) h0: f64,
    pub(crate) alpha0: f64,
    pub(crate) duration: f64,
    pub(crate) tail: f64,
    /// A controller in the loop.
    pub(crate) controller: Option<ControllerPlan>,
}

fn finite(name: &str, v: f64, unit: &str) -> Result<f64, CliError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(CliError::usage(format!(
            "{name}: must be a finite number ({unit}), got {v}"
        )))
    }
}

fn plan(args: &SimulateArgs) -> Result<Plan, CliError> {
    let kind: AeroKind = args
        .model
        .parse()
        .map_err(|e| CliError::usage(format!("--model: {e}")))?;
    if !(1..=MAX_LAG_STATES).contains(&args.lag_states) {
        return Err(CliError::usage(format!(
            "--lag-states: N = {} is out of range; use 1 to {MAX_LAG_STATES}",
            args.lag_states
        )));
    }
    let stiffness: PitchStiffness = args
        .stiffness
        .parse()
        .map_err(|e| CliError::usage(format!("--stiffness: {e}")))?;
    let damping: PlungeDamping = args
        .damping
        .parse()
        .map_err(|e| CliError::usage(format!("--damping: {e}")))?;
    let speed = finite("--speed", args.speed, "m/s")?;
    if speed < 0.0 {
        return Err(CliError::usage(format!(
            "--speed: a tunnel speed cannot be negative, got {speed} m/s"
        )));
    }
    // The upper end is the profile's (checked in `run`, once the profile is loaded).
    let h0 = finite("--h0", args.h0, "m")?;
    let alpha0 = finite("--alpha0", args.alpha0, "rad")?;
    let duration = finite("--duration", args.duration, "s")?;
    if duration <= 0.0 {
        return Err(CliError::usage(format!(
            "--duration: must be positive, got {duration} s"
        )));
    }
    if duration > MAX_DURATION_S {
        return Err(CliError::usage(format!(
            "--duration: {duration} s is longer than the {MAX_DURATION_S} s a run may last"
        )));
    }
    let tail = finite(
        "--tail",
        args.tail.unwrap_or(DEFAULT_TAIL_S.min(duration)),
        "s",
    )?;
    if tail <= 0.0 {
        return Err(CliError::usage(format!(
            "--tail: must be positive, got {tail} s"
        )));
    }
    if tail > duration {
        return Err(CliError::usage(format!(
            "--tail: {tail} s is longer than the run (--duration {duration} s)"
        )));
    }
    let controller = match &args.controller {
        Some(path) => {
            let arm_at_s = finite("--arm-at", args.arm_at, "s")?;
            if !(0.0..=duration).contains(&arm_at_s) {
                return Err(CliError::usage(format!(
                    "--arm-at: {arm_at_s} s is outside the run, 0 to {duration} s (--duration)"
                )));
            }
            Some(ControllerPlan {
                file: crate::cli::control::load_controller(path, "--controller")?,
                path: path.clone(),
                arm_at_s,
            })
        }
        None => None,
    };
    let mut aero = AeroModel::new(kind);
    aero.lag_states = args.lag_states;
    Ok(Plan {
        model: ModelConfig {
            aero,
            stiffness,
            damping,
            gust: args.gust.model()?,
        },
        gust: args.gust.gust()?,
        speed,
        h0,
        alpha0,
        duration,
        tail,
        controller,
    })
}

/// The CSV header: time, the truth, every channel's value and counts, the live state.
pub fn csv_header() -> String {
    let mut cols: Vec<String> = [
        "t_s",
        "h_m",
        "hd_m_s",
        "alpha_rad",
        "ad_rad_s",
        "hdd_m_s2",
        "add_rad_s2",
        "fy_n",
        "tz_nm",
        "speed_m_s",
        "gust_rad",
        "hand_force_n",
        "hand_moment_nm",
        "plunge_locked",
        "pitch_locked",
        "sticking",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    for ch in Channel::ALL {
        cols.push(format!("{}_value", ch.name()));
    }
    for ch in Channel::ALL {
        cols.push(format!("{}_counts", ch.name()));
    }
    for c in ["flap_rad", "flap_rate_rad_s", "flap_cmd_rad"] {
        cols.push(c.to_string());
    }
    cols.push("state".to_string());
    cols.join(",")
}

fn csv_row(w: &mut impl Write, tr: &Truth, s: &Sample, state: &str) -> std::io::Result<()> {
    let b = |v: bool| if v { 1 } else { 0 };
    write!(
        w,
        "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
        tr.t_s,
        tr.h_m,
        tr.hd_m_s,
        tr.alpha_rad,
        tr.ad_rad_s,
        tr.hdd_m_s2,
        tr.add_rad_s2,
        tr.fy_n,
        tr.tz_nm,
        tr.speed_m_s,
        tr.gust_rad,
        tr.hand_force_n,
        tr.hand_moment_nm,
        b(tr.plunge_locked),
        b(tr.pitch_locked),
        b(tr.sticking)
    )?;
    for v in s.values {
        write!(w, ",{v}")?;
    }
    for c in s.counts {
        write!(w, ",{c}")?;
    }
    write!(
        w,
        ",{},{},{}",
        tr.flap_rad, tr.flap_rate_rad_s, tr.flap_cmd_rad
    )?;
    writeln!(w, ",{state}")
}

/// What a run produced.
pub(crate) struct RunResult {
    samples: usize,
    pub(crate) simulated_s: f64,
    stopped_early: bool,
    report: LcoReport,
    tail: crate::analysis::TailStats,
    pub(crate) wall_s: f64,
    stats: crate::sim::Stats,
    /// The simulated rig's interlock tripped (the wing reached a stop): the run ends there.
    trip: Option<crate::sim::Trip>,
    /// What the flap did with a controller in the loop (from arming on).
    pub(crate) flap: Option<crate::session::closed_loop::FlapFigures>,
}

fn csv_error(path: &Path, e: std::io::Error) -> CliError {
    CliError::failure(format!(
        "{}: cannot write the CSV file: {e}",
        path.display()
    ))
}

pub(crate) fn simulate(
    profile: &Profile,
    plan: &Plan,
    seed: Option<u64>,
    csv: Option<&mut crate::record::OutputFile>,
) -> Result<RunResult, CliError> {
    let mut out = match csv {
        Some(target) => {
            let path = target.path().to_path_buf();
            let f: File = target.create().map_err(|e| {
                CliError::failure(format!(
                    "--csv: {}: cannot create the file: {e}",
                    path.display()
                ))
            })?;
            let mut w = BufWriter::new(f);
            writeln!(w, "{}", csv_header()).map_err(|e| csv_error(&path, e))?;
            Some((w, path))
        }
        None => None,
    };
    let start = Instant::now();
    let mut rig = RigSim::new(profile, plan.model);
    rig.set_speed(plan.speed)
        .map_err(|e| CliError::usage(format!("--speed: {e}")))?;
    rig.set_state(plan.h0, 0.0, plan.alpha0, 0.0)
        .map_err(start_error)?;
    if let Some(g) = &plan.gust {
        rig.set_gust_input(g)
            .map_err(|e| CliError::usage(format!("--gust: {e}")))?;
    }
    let mut sensors = SensorModel::new(profile);
    if let Some(s) = seed {
        sensors = sensors.with_seed(s);
    }
    let rate = profile.rig.sample_rate_hz;
    let mut control = match &plan.controller {
        Some(c) => {
            check_controller("--controller", c, profile)?;
            let lp = c
                .file
                .build_loop()
                .map_err(|e| CliError::usage(format!("--controller: {}: {e}", c.path.display())))?;
            Some(crate::session::closed_loop::ClosedLoop::new(
                lp,
                crate::session::closed_loop::Measuring::from_profile(profile),
                c.arm_at_s,
                1.0 / rate,
            ))
        }
        None => None,
    };
    let mut analyzer = LcoAnalyzer::new(profile, rate);
    let n = (plan.duration * rate).round() as usize;
    let keep = (plan.tail * rate).ceil() as usize + 1;
    // the last `keep` samples (t, h, alpha) of the truth, a ring
    let mut tail: Vec<[f64; 3]> = Vec::with_capacity(keep);
    let mut tail_next = 0usize;
    let mut samples = 0usize;
    let mut stopped_early = false;
    let mut truth = rig.truth();
    for k in 0..=n {
        if k > 0 {
            truth = rig.advance();
        }
        if out.is_some() || control.is_some() {
            let s = match control.as_mut() {
                Some(cl) => cl.sim_step(&mut rig, &mut sensors, &truth).0,
                None => sensors.measure(&truth),
            };
            analyzer.push(s.t_s, s.get(Channel::Plunge), s.get(Channel::Pitch));
            if let Some((w, path)) = out.as_mut() {
                let state = analyzer.state();
                csv_row(w, &truth, &s, state.key()).map_err(|e| csv_error(path, e))?;
            }
        } else {
            // only the encoders are analysed: the other channels are not sensed (the figures
            // are the same as with --csv, which senses every channel)
            let (h, a) = sensors.measure_encoders(&truth);
            analyzer.push(truth.t_s, h, a);
        }
        let point = [truth.t_s, truth.h_m, truth.alpha_rad];
        if tail.len() < keep {
            tail.push(point);
        } else {
            tail[tail_next] = point;
            tail_next = if tail_next + 1 == keep {
                0
            } else {
                tail_next + 1
            };
        }
        samples += 1;
        if rig.trips() > 0 {
            stopped_early = k < n;
            break;
        }
        if let Some(t_over) = analyzer.over_limit_at_s()
            && truth.t_s - t_over >= STOP_AFTER_LIMIT_S
            && k < n
        {
            stopped_early = true;
            break;
        }
    }
    if let Some((w, path)) = out {
        w.into_inner()
            .map_err(|e| e.into_error())
            .and_then(|f| f.sync_all())
            .map_err(|e| csv_error(&path, e))?;
    }
    // oldest first
    tail.rotate_left(tail_next);
    let column = |i: usize| tail.iter().map(|p| p[i]).collect::<Vec<f64>>();
    let tail = analyse_tail(&column(0), &column(1), &column(2), plan.tail);
    Ok(RunResult {
        samples,
        simulated_s: truth.t_s,
        stopped_early,
        report: analyzer.report(),
        tail,
        wall_s: start.elapsed().as_secs_f64(),
        stats: rig.stats(),
        trip: rig.trip().cloned(),
        flap: control.as_ref().map(|c| c.figures()),
    })
}

/// A start beyond the rig's stops is refused (the rig would trip at once).
fn check_start(profile: &Profile, plan: &Plan) -> Result<(), CliError> {
    RigSim::new(profile, plan.model)
        .stops()
        .check_start(plan.h0, plan.alpha0)
        .map_err(start_error)
}

/// A refused start, said with the argument that gave it (`--h0` for plunge, `--alpha0` for
/// pitch).
pub(crate) fn start_error(e: SimError) -> CliError {
    match e {
        SimError::BeyondStops {
            axis,
            value,
            lo,
            hi,
            why,
        } => {
            let flag = match axis {
                Axis::Plunge => "--h0",
                Axis::Pitch => "--alpha0",
            };
            let unit = crate::sim::rig::axis_unit(axis);
            let range = crate::sim::rig::stops_range(lo, hi, unit);
            CliError::usage(format!(
                "{flag} {value} {unit} is beyond the rig's {} stops {range} ({why})",
                axis.name()
            ))
        }
        e => CliError::usage(format!("the start: {e}")),
    }
}

fn opt(v: Option<f64>) -> Value {
    v.map_or(Value::Null, |x| json!(x))
}

/// Runs `flutterlab simulate`.
pub fn run(args: SimulateArgs) -> Result<(), CliError> {
    let plan = plan(&args)?;
    let (profile, profile_name) = match &args.profile {
        Some(p) => (load_profile(p)?, p.display().to_string()),
        None => {
            let default = Path::new(DEFAULT_PROFILE);
            if default.exists() {
                (load_profile(default)?, DEFAULT_PROFILE.to_string())
            } else {
                (Profile::nata2(), format!("{DEFAULT_PROFILE} (built in)"))
            }
        }
    };
    profile
        .limits
        .check_speed("--speed", plan.speed)
        .map_err(CliError::usage)?;
    check_start(&profile, &plan)?;
    if let Some(c) = &plan.controller {
        check_controller("--controller", c, &profile)?;
    }
    // The CSV output is reserved before the run (an existing file, a device, a profile named
    // again are refused); a run that fails removes what it wrote.
    let mut csv = args
        .csv
        .as_ref()
        .map(|p| super::plan_file(p, args.force, "--csv"))
        .transpose()?;
    let r = match simulate(&profile, &plan, args.seed, csv.as_mut()) {
        Ok(r) => r,
        Err(e) => {
            if let Some(c) = csv {
                c.discard();
            }
            return Err(e);
        }
    };
    if let Some(c) = csv {
        c.commit()
            .map_err(|e| CliError::failure(format!("--csv: {e}")))?;
    }
    // a decayed run's tail is still: its frequency is the one of the decay
    let frequency = if r.report.outcome == Outcome::Decayed {
        r.report.frequency_hz
    } else {
        r.tail.frequency_hz.or(r.report.frequency_hz)
    };
    // A run the interlock stopped went beyond the stops, past the safety limits: diverged.
    let outcome = if r.trip.is_some() {
        Outcome::Diverged
    } else {
        r.report.outcome
    };
    if args.json {
        let v = json!({
            "profile": profile_name,
            "model": plan.model.aero.label(),
            "lag_states": plan.model.aero.states(),
            "stiffness": plan.model.stiffness.name(),
            "damping": plan.model.damping.name(),
            "gust": plan.gust.as_ref().map(|g| g.label()),
            "gust_model": plan.model.gust.name(),
            "speed_m_s": plan.speed,
            "h0_m": plan.h0,
            "alpha0_rad": plan.alpha0,
            "duration_s": plan.duration,
            "tail_s": plan.tail,
            "sample_rate_hz": profile.rig.sample_rate_hz,
            "samples": r.samples,
            "simulated_s": r.simulated_s,
            "stopped_early": r.stopped_early,
            "outcome": outcome.name(),
            "settle_time_s": opt(r.report.settle_time_s),
            "plunge_amplitude_m": r.tail.plunge_amplitude_m,
            "pitch_amplitude_rad": r.tail.pitch_amplitude_rad,
            "plunge_mid_m": r.tail.plunge_mid_m,
            "pitch_mid_rad": r.tail.pitch_mid_rad,
            "frequency_hz": opt(frequency),
            "damping_ratio": opt(r.report.damping_ratio),
            "final_state": r.report.state,
            "over_limit_at_s": opt(r.report.over_limit_at_s),
            "trip": r.trip.as_ref().map(|t| json!({ "t_s": t.t_s, "reason": t.reason })),
            "controller": plan.controller.as_ref().map(|c| c.path.display().to_string()),
            "arm_at_s": plan.controller.as_ref().map(|c| c.arm_at_s),
            "flap_max_rad": r.flap.map(|f| f.flap_max_rad),
            "flap_rate_max_rad_s": r.flap.map(|f| f.flap_rate_max_rad_s),
            "saturated_s": r.flap.map(|f| f.saturated_s),
            "analysis": r.report,
            "csv": args.csv.as_ref().map(|p| p.display().to_string()),
            "wall_s": r.wall_s,
            "integrator": {
                "steps": r.stats.steps,
                "rejected": r.stats.rejected,
                "rhs_evals": r.stats.rhs_evals,
                "events": r.stats.events,
            },
        });
        emit(&format!(
            "{}\n",
            serde_json::to_string_pretty(&v).expect("JSON serialises")
        ))?;
    } else {
        let mut text = String::new();
        let mm = |m: f64| m * 1e3;
        let deg = |r: f64| r.to_degrees();
        let _ = writeln!(
            text,
            "{} | {} stiffness, {} damping | U = {} m/s | h0 = {} mm, alpha0 = {:.3} deg",
            plan.model.aero.label(),
            plan.model.stiffness,
            plan.model.damping,
            plan.speed,
            mm(plan.h0),
            deg(plan.alpha0)
        );
        if let Some(g) = &plan.gust {
            let _ = writeln!(text, "gust: {} ({} gust lift)", g.label(), plan.model.gust);
        }
        let settle = r
            .report
            .settle_time_s
            .map_or("-".to_string(), |t| format!("{t:.2} s"));
        let _ = writeln!(text, "outcome: {} (settled at {settle})", outcome.name());
        if let Some(t) = &r.trip {
            let _ = writeln!(text, "rig tripped at {:.3} s: {}", t.t_s, t.reason);
        } else if r.stopped_early {
            let _ = writeln!(
                text,
                "safety limit crossed at {:.2} s: run stopped at {:.2} s",
                r.report.over_limit_at_s.unwrap_or(r.simulated_s),
                r.simulated_s
            );
        }
        let _ = writeln!(
            text,
            "last {} s: plunge {:.3} mm, pitch {:.3} deg (half peak-to-peak), frequency {}",
            plan.tail,
            mm(r.tail.plunge_amplitude_m),
            deg(r.tail.pitch_amplitude_rad),
            frequency.map_or("-".to_string(), |f| format!("{f:.3} Hz"))
        );
        if let (Some(c), Some(f)) = (&plan.controller, &r.flap) {
            let _ = writeln!(
                text,
                "controller {} armed at {} s: flap up to {:.2} deg, rate up to {:.1} deg/s, \
                 saturated {:.3} s",
                c.path.display(),
                c.arm_at_s,
                deg(f.flap_max_rad),
                deg(f.flap_rate_max_rad_s),
                f.saturated_s
            );
        }
        if let Some(z) = r.report.damping_ratio
            && outcome != Outcome::Lco
        {
            let _ = writeln!(text, "damping ratio (latest cycles): {z:.4}");
        }
        let _ = writeln!(
            text,
            "{} samples, {:.1} s simulated in {:.2} s",
            r.samples, r.simulated_s, r.wall_s
        );
        if let Some(p) = &args.csv {
            let _ = writeln!(text, "time history: {}", p.display());
        }
        emit(&text)?;
    }
    Ok(())
}
