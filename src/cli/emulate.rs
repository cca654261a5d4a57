//! `flutterlab emulate`: act as the rig on a pseudo-terminal or a serial port, with the
//! simulator behind the protocol (docs/PROTOCOL.md), paced in real time.

use super::{CliError, load_profile, note};
use crate::model::{AeroKind, AeroModel, ModelConfig};
use crate::rig::emulator::{
    DeviceModel, Emulator, EmulatorConfig, Faults, RigAction, Schedule, SyntheticSource,
};
use crate::rig::sim_device::SimDevice;
use crate::sim::channels::Calibration;
use clap::Args;
use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Emulate the rig: the simulator behind the serial protocol, in real time.
#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("endpoint").required(true).args(["pty", "port"])))]
pub struct EmulateArgs {
    /// Serve on a new pseudo-terminal; its path (a symlink the emulator keeps pointing at the
    /// pty, re-pointed after a disconnect) is printed alone on the first line of stdout.
    #[arg(long)]
    pub pty: bool,
    /// Symlink path for --pty (default /tmp/flutterlab-emu-<pid>).
    #[arg(long, value_name = "PATH", requires = "pty")]
    pub link: Option<PathBuf>,
    /// Serve on a real serial port.
    #[arg(long, value_name = "PATH")]
    pub port: Option<String>,
    /// Baud rate for --port (at 2 kHz the stream needs about 1.1 Mbaud).
    #[arg(long, default_value_t = 921_600)]
    pub baud: u32,
    /// Parameter profile (TOML); the built-in copy of profiles/nata2.toml when that default
    /// is not in the working directory.
    #[arg(long, value_name = "PATH", default_value = "profiles/nata2.toml")]
    pub profile: PathBuf,
    /// Aerodynamic model of the simulated rig.
    #[arg(long, value_name = "M", default_value = "section-6.2")]
    pub model: String,
    /// Initial tunnel speed, m/s.
    #[arg(
        long,
        value_name = "U",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    pub speed: f64,
    /// Timed actions `T:key=value;...` (T in s): speed=U, kick=H0 (m), kick-pitch=A0 (rad),
    /// lock-plunge=on|off, lock-pitch=on|off, gust=RAD, hold-plunge=H (m), hold-pitch=A (rad),
    /// release=now, the PPDS gust generator ppds=on|off, ppds-frequency=HZ,
    /// ppds-amplitude=DEG, and the sniffer probe's window turned to probe=DEG. E.g. "0:speed=11;5:kick=0.005;8:ppds-amplitude=1;8:ppds=on".
    #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
    pub schedule: Option<String>,
    /// Probability per frame of flipping bits of one byte.
    #[arg(
        long,
        value_name = "F",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    pub corrupt_rate: f64,
    /// Probability per frame of dropping it.
    #[arg(
        long,
        value_name = "F",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    pub drop_rate: f64,
    /// Probability per frame of a garbage burst before it.
    #[arg(
        long,
        value_name = "F",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    pub garbage_rate: f64,
    /// Seed of the fault injection.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Disconnect once after this many seconds (pty: closed and re-created).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub disconnect_after: Option<f64>,
    /// Length of the disconnection, s.
    #[arg(
        long,
        value_name = "S",
        default_value_t = 1.0,
        allow_negative_numbers = true
    )]
    pub disconnect_for: f64,
    /// Stream from the start instead of waiting for the Start command.
    #[arg(long)]
    pub stream: bool,
    /// Stop after this many seconds (default: until interrupted).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Noise-free sensors (the exact state quantised) instead of the profile's sensor model.
    #[arg(long)]
    pub ideal_sensors: bool,
    /// Serve a synthetic signal (damped sinusoids) instead of the simulator. It takes no
    /// tunnel-speed or kick command (status bits 3 and 4 clear; the commands are refused).
    #[arg(long)]
    pub synthetic: bool,
    /// Emulate a rig without fan control or kicker: status bits 3 and 4 clear, tunnel-speed
    /// and kick refused (a sweep on it runs guided).
    #[arg(long)]
    pub no_remote: bool,
    /// Emulate a rig without a trailing-edge flap: status bit 5 clear, `flap` commands
    /// refused (result 2). Without it, a profile with a `[flap]` table has one; the device's
    /// watchdog centres the flap when no command came for 50 ms while one was held.
    #[arg(long)]
    pub no_flap: bool,
    /// Pitch stiffness of the simulated rig: cam (the rig's) or linear.
    #[arg(long, value_name = "LAW", default_value = "cam")]
    pub stiffness: String,
    /// Plunge damping of the simulated rig: coulomb (the rig's) or viscous.
    #[arg(long, value_name = "LAW", default_value = "coulomb")]
    pub damping: String,
    #[command(flatten)]
    pub gust: super::gust::GustArgs,
}

/// The longest time argument of `emulate`, s (a week).
pub const MAX_EMULATE_S: f64 = 7.0 * 86_400.0;

fn seconds(name: &str, v: f64) -> Result<Duration, CliError> {
    if v.is_finite() && (0.0..=MAX_EMULATE_S).contains(&v) {
        Ok(Duration::from_secs_f64(v))
    } else {
        Err(CliError::usage(format!(
            "--{name}: expected from 0 to {MAX_EMULATE_S} s (a week), got {} s",
            super::runner::num(v)
        )))
    }
}

pub fn run(args: EmulateArgs) -> Result<(), CliError> {
    let profile = load_profile(&args.profile)?;
    profile
        .limits
        .check_speed("--speed", args.speed)
        .map_err(CliError::usage)?;
    let kind: AeroKind = args
        .model
        .parse()
        .map_err(|e: String| CliError::usage(format!("--model: {e}")))?;
    let model = ModelConfig {
        stiffness: args
            .stiffness
            .parse()
            .map_err(|e| CliError::usage(format!("--stiffness: {e}")))?,
        damping: args
            .damping
            .parse()
            .map_err(|e| CliError::usage(format!("--damping: {e}")))?,
        ..ModelConfig::nonlinear(AeroModel::new(kind)).with_gust(args.gust.model()?)
    };
    if args.synthetic && args.gust.is_set() {
        return Err(CliError::usage(
            "--gust, --gust-model: for the simulator only (not with --synthetic)",
        ));
    }
    let gust = args.gust.gust()?;
    if let Some(g) = &gust {
        let b = profile.geometry.semichord_m;
        g.start(0.0, args.speed, b)
            .map_err(|e| CliError::usage(format!("--gust: {e}")))?;
    }
    let mut schedule = match &args.schedule {
        Some(s) => Schedule::parse(s).map_err(|e| CliError::usage(format!("--schedule: {e}")))?,
        None => Schedule::default(),
    };
    check_schedule(&profile, model, &schedule)?;
    schedule
        .items
        .insert(0, (0.0, RigAction::Speed(args.speed)));
    let faults = Faults {
        corrupt_rate: args.corrupt_rate,
        drop_rate: args.drop_rate,
        garbage_rate: args.garbage_rate,
        seed: args.seed,
    };
    faults
        .validate()
        .map_err(|e| CliError::usage(format!("--{e}")))?;
    let cfg = EmulatorConfig {
        faults,
        schedule,
        stream_at_start: args.stream,
        disconnect_after: args
            .disconnect_after
            .map(|s| seconds("disconnect-after", s))
            .transpose()?,
        disconnect_for: seconds("disconnect-for", args.disconnect_for)?,
        duration: args.duration.map(|s| seconds("duration", s)).transpose()?,
        remote: !args.no_remote,
        flap: !args.no_flap,
        ..EmulatorConfig::default()
    };
    let source: Box<dyn DeviceModel> = if args.synthetic {
        Box::new(SyntheticSource::new(
            Calibration::from_profile(&profile),
            profile.rig.sample_rate_hz,
            profile.air.rho_kg_m3,
            args.seed,
        ))
    } else {
        let mut device = if args.ideal_sensors {
            SimDevice::new(&profile, model)
        } else {
            SimDevice::with_sensor_model(&profile, model, None)
        };
        if let Some(g) = &gust {
            // The speed is the schedule's first item: a 1-cos length in semichords is taken
            // at --speed.
            device.apply(RigAction::Speed(args.speed));
            device
                .set_gust(g)
                .map_err(|e| CliError::usage(format!("--gust: {e}")))?;
        }
        Box::new(device)
    };
    if let Some(link) = &args.link {
        check_link(link)?;
    }
    let mut emu = match (&args.port, args.pty) {
        (Some(port), _) => Emulator::on_port(source, cfg, port, args.baud),
        (None, _) => Emulator::on_pty(source, cfg, args.link.clone()),
    }
    .map_err(|e| CliError::failure(e.to_string()))?;
    {
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "{}", emu.path().display());
        let _ = out.flush();
    }
    let stop = Arc::new(AtomicBool::new(false));
    watch_signals(stop.clone());
    let report = emu
        .run(&stop)
        .map_err(|e| CliError::failure(e.to_string()))?;
    let link_note = match &args.link {
        Some(l) if args.pty => format!("; the link {} removed", l.display()),
        _ => String::new(),
    };
    note(&format!(
        "emulate: {} samples ({} sent clean), {} frames corrupted, {} dropped, {} garbage bursts, {} disconnects, {} overruns, {} commands, {} flap commands ({} refused), {} flap watchdog trips",
        report.samples_generated,
        report.samples_sent,
        report.frames_corrupted,
        report.frames_dropped,
        report.garbage_bursts,
        report.disconnects,
        report.overruns,
        report.commands,
        report.flap_commands,
        report.flap_refused,
        report.watchdog_trips
    ));
    match super::runner::interrupted() {
        Some(sig) => Err(super::runner::stopped(
            sig,
            &format!("the emulator stopped{link_note}"),
        )),
        None => Ok(()),
    }
}

/// `--link` names the symlink the emulator makes and removes on exit: an existing file there
/// that is not a symlink (an earlier emulator's) would be lost, so it is refused.
fn check_link(link: &std::path::Path) -> Result<(), CliError> {
    match std::fs::symlink_metadata(link) {
        Ok(m) if !m.file_type().is_symlink() => Err(CliError::usage(format!(
            "{}: --link: exists and is not a symlink; the emulator makes its symlink there \
             and removes it on exit, so name a free path",
            link.display()
        ))),
        _ => Ok(()),
    }
}

/// Refuses what the simulator would refuse: speeds outside the profile's tunnel range and
/// kicks beyond the rig's stops, naming the schedule item.
fn check_schedule(
    profile: &crate::model::Profile,
    model: ModelConfig,
    schedule: &Schedule,
) -> Result<(), CliError> {
    let stops = crate::sim::RigSim::new(profile, model).stops();
    for (i, (t, action)) in schedule.items.iter().enumerate() {
        let what = format!("--schedule: item {} at {t} s", i + 1);
        let r = match *action {
            RigAction::Speed(u) => profile.limits.check_speed(&format!("{what}, speed"), u),
            RigAction::HoldPlunge(h) if h.abs() > stops.plunge_m => Err(format!(
                "{what}: hold-plunge={h} m is beyond the rig's plunge stops at +-{} m",
                stops.plunge_m
            )),
            RigAction::HoldPitch(a) if !(stops.pitch_rad.0..=stops.pitch_rad.1).contains(&a) => {
                Err(format!(
                    "{what}: hold-pitch={a} rad is beyond the rig's pitch stops at {:.4} / {:.4} rad",
                    stops.pitch_rad.0, stops.pitch_rad.1
                ))
            }
            RigAction::HoldPlunge(_) | RigAction::HoldPitch(_) | RigAction::Release => Ok(()),
            RigAction::KickPlunge(h) if h.abs() > stops.plunge_m => Err(format!(
                "{what}: kick={h} m is beyond the rig's plunge stops at +-{} m (twice the \
                 profile's limits.plunge_alarm_m)",
                stops.plunge_m
            )),
            RigAction::KickPitch(a) if !(stops.pitch_rad.0..=stops.pitch_rad.1).contains(&a) => {
                Err(format!(
                    "{what}: kick-pitch={a} rad is beyond the rig's pitch stops at {:.4} / \
                     {:.4} rad (twice the profile's limits.pitch_alarm_rad, within the range \
                     where the pitch spring restores)",
                    stops.pitch_rad.0, stops.pitch_rad.1
                ))
            }
            RigAction::KickPlunge(_) | RigAction::KickPitch(_) => Ok(()),
            RigAction::LockPlunge(_) | RigAction::LockPitch(_) | RigAction::Gust(_) => Ok(()),
            // Checked by the schedule's parser.
            RigAction::PpdsGust(_)
            | RigAction::PpdsFrequency(_)
            | RigAction::PpdsAmplitude(_)
            | RigAction::Probe(_) => Ok(()),
        };
        r.map_err(CliError::usage)?;
    }
    Ok(())
}

/// Sets `stop` on SIGINT, SIGTERM or SIGHUP (the runner's one mechanism), so that the
/// emulator removes its symlink on the way out.
fn watch_signals(stop: Arc<AtomicBool>) {
    super::runner::watch_signals();
    std::thread::spawn(move || {
        while super::runner::interrupted().is_none() {
            std::thread::sleep(Duration::from_millis(20));
        }
        stop.store(true, Ordering::SeqCst);
    });
}
