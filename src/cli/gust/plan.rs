//! The gust-response command's flags and the plan they make.

use super::*;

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
    /// Gust frequencies FROM:TO:STEP (both ends included) or a list, Hz [default: 1.5:4.5:0.1
    /// with --predict, 1.5:4.5:0.5 with --sim].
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
    /// Time from the gust's start to the fit for --method simulation, s [default: long enough
    /// for the linearised model's free motion to decay by 1e-6, 10 to 600 s].
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub settle: Option<f64>,
    /// Gust periods fitted for --method simulation (1 to 1000).
    #[arg(long, value_name = "N", default_value_t = gust::DEFAULT_FIT_CYCLES,
          value_parser = super::runner::count(1, MAX_FIT_CYCLES))]
    pub cycles: usize,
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
    /// --sim: record the session (samples, events, the /gust_sweep topic) to this MCAP file.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// --predict or --sim: a controller file (docs/CONTROL.md): the closed loop's response
    /// (feedback and sniffer feed-forward) next to the open loop's; --predict adds a 1-cos
    /// gust's peak plunge both ways, --sim runs the sweep twice (flap at centre, then the
    /// controller armed) with the prediction beside [default profile then:
    /// profiles/nata2-flap.toml].
    #[arg(long, value_name = "C.toml")]
    pub controller: Option<PathBuf>,
    /// --controller: the loop's own delay, ms (the servo's is added) [default: 1].
    #[arg(long, value_name = "D", allow_negative_numbers = true)]
    pub delay_ms: Option<f64>,
    /// --controller: how far the sniffer's reading leads the gust at the wing, ms
    /// [default: 0, the simulator's sniffer, which reads the gust angle at the wing].
    #[arg(long, value_name = "MS", allow_negative_numbers = true)]
    pub sniffer_lead_ms: Option<f64>,
    /// --predict --controller: the 1-cos gust's length, s [default: one period of the open
    /// loop's peak plunge frequency].
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub one_cos_s: Option<f64>,
    #[command(flatten)]
    pub sim_flags: crate::cli::flags::SimFlags,
    #[command(flatten)]
    pub model_flags: crate::cli::flags::ModelFlags,
    #[command(flatten)]
    pub table: crate::cli::flags::TableFlags,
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
    let kind: AeroKind = args.model_flags.aero()?;
    let method = match args.method.as_str() {
        "linear" => Method::Linear,
        "simulation" => Method::Simulation,
        other => {
            return Err(CliError::usage(format!(
                "--method: unknown method `{other}`; expected linear or simulation"
            )));
        }
    };
    // Without the flags: linear and viscous (the linearised model's), cam and Coulomb with
    // --method simulation.
    let stiffness = args.model_flags.stiffness_or(match method {
        Method::Linear => PitchStiffness::Linear,
        Method::Simulation => PitchStiffness::Cam,
    })?;
    let damping = args.model_flags.damping_or(match method {
        Method::Linear => PlungeDamping::Viscous,
        Method::Simulation => PlungeDamping::Coulomb,
    })?;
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
