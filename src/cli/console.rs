//! `flutterlab console` (and `flutterlab` alone): the live console on the simulator, the rig
//! or a recording.

use super::{CliError, load_profile};
use crate::analysis::lco::LcoAnalyzer;
use crate::model::{AeroKind, AeroModel, ModelConfig, Profile};
use crate::record::{self, Recorder};
use crate::session::clock::WallClock;
use crate::session::pipeline::{RecordSink, RecorderFactory};
use crate::session::{LinkSource, ReplaySource, SimSource, Source};
use crate::tui::app::Config;
use crate::tui::event_loop::App;
use crate::tui::{self, term};
use clap::Args;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

/// Options of the console.
#[derive(Debug, Clone, Args)]
pub struct ConsoleArgs {
    /// Run on the built-in simulator (the default).
    #[arg(long, conflicts_with = "replay")]
    pub sim: bool,
    /// Parameter profile (TOML); the built-in copy of profiles/nata2.toml when that default
    /// is not in the working directory.
    #[arg(long, default_value = "profiles/nata2.toml")]
    pub profile: PathBuf,
    /// Aerodynamic model of the simulator.
    #[arg(long, default_value = "section-6.2", value_parser = parse_model)]
    pub model: AeroKind,
    /// Frame cap, frames per second (1 to 60).
    #[arg(long, default_value_t = 20.0)]
    pub fps: f64,
    /// Draw the whole screen in 7-bit ASCII (chart points, borders and axes).
    #[arg(long)]
    pub ascii: bool,
    /// Do not record.
    #[arg(long)]
    pub no_record: bool,
    /// Run the model beside the source from the measured state (the twin; `w` on the live
    /// and replay screens turns it on and off).
    #[arg(long)]
    pub twin: bool,
    /// Show a recording (MCAP) instead of a live source.
    #[arg(long, value_name = "FILE", conflicts_with = "rig")]
    pub replay: Option<PathBuf>,
    /// Acquire from the rig on this serial port (e.g. /dev/ttyUSB0, or an emulator's pty).
    #[arg(long, value_name = "PORT", conflicts_with = "sim")]
    pub rig: Option<String>,
    /// Baud rate of the rig's serial link.
    #[arg(long, default_value_t = 921_600, requires = "rig")]
    pub baud: u32,
    /// Folder for recordings and the diagnostics log.
    #[arg(long, default_value = "logs", value_name = "DIR")]
    pub logs: PathBuf,
    /// Start in the identification wizard (the wind-off maneuvers, step by step; `i` opens
    /// it from the live screen). Live sources only.
    #[arg(long, conflicts_with = "replay")]
    pub identify: bool,
    /// Start in the bifurcation sweep (`b` opens it from the live screen), with the plan of
    /// this TOML file (as `flutterlab sweep --plan` reads it) or, without one, the default
    /// plan. Live sources only.
    #[arg(long, value_name = "PLAN", num_args = 0..=1, conflicts_with_all = ["replay", "identify"])]
    pub sweep: Option<Option<PathBuf>>,
    /// A controller to arm from the control screen (`C`, then `A`; `D` disarms from every
    /// screen): a controller file (TOML, as `flutterlab control design` writes it) made for
    /// the profile's sample rate. Live sources only.
    #[arg(long, value_name = "C.toml", conflicts_with = "replay")]
    pub controller: Option<PathBuf>,
    /// The profile parameters the sweep screen's `u` fits (dotted profile keys, as
    /// `flutterlab update --free` takes them), checked against the profile at start.
    #[arg(long, value_name = "KEY,KEY,...", default_value = crate::session::update::EXAMPLE_FREE)]
    pub update_free: String,
}

impl Default for ConsoleArgs {
    fn default() -> Self {
        ConsoleArgs {
            sim: true,
            profile: PathBuf::from("profiles/nata2.toml"),
            model: AeroKind::Section62,
            fps: 20.0,
            ascii: false,
            no_record: false,
            twin: false,
            replay: None,
            rig: None,
            baud: 921_600,
            logs: PathBuf::from("logs"),
            identify: false,
            sweep: None,
            controller: None,
            update_free: crate::session::update::EXAMPLE_FREE.to_string(),
        }
    }
}

fn parse_model(s: &str) -> Result<AeroKind, String> {
    s.parse()
}

/// True when `NO_COLOR` asks for no colours (set and not empty).
pub fn no_color() -> bool {
    std::env::var_os("NO_COLOR").is_some_and(|v| !v.is_empty())
}

/// A fresh recording path in `dir` (a suffix keeps two recordings of one second apart).
fn fresh_log_path(dir: &Path) -> PathBuf {
    let base = record::default_log_path(dir);
    if !base.exists() {
        return base;
    }
    let stem = base
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "flutterlab".into());
    (2..)
        .map(|i| dir.join(format!("{stem}-{i}.mcap")))
        .find(|p| !p.exists())
        .expect("an unused name")
}

/// Checks that `dir` can hold files: creates it and a probe file.
fn writable_dir(dir: &Path) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let probe = dir.join(".flutterlab-write-probe");
    std::fs::write(&probe, b"").map_err(|e| format!("cannot write in {}: {e}", dir.display()))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// A factory of recordings in `dir`.
pub fn recorder_factory(dir: PathBuf, profile: Profile) -> RecorderFactory {
    Box::new(move |source: &str| {
        let path = fresh_log_path(&dir);
        Recorder::create(&path, &profile, source).map(|r| Box::new(r) as Box<dyn RecordSink>)
    })
}

/// Everything that can fail before the screen opens: arguments, profile, recording file.
pub fn build_app(args: &ConsoleArgs) -> Result<App, CliError> {
    if !(1.0..=60.0).contains(&args.fps) {
        return Err(CliError::usage(format!(
            "--fps {}: the frame cap must lie between 1 and 60",
            args.fps
        )));
    }
    let config = Config {
        fps: args.fps,
        ascii: args.ascii,
        color: !no_color(),
        ..Config::default()
    };
    let (profile, source): (Profile, Box<dyn Source>) = match (&args.replay, &args.rig) {
        (Some(path), _) => {
            let data =
                super::runner::read_bytes(path, super::runner::InputKind::Recording, "--replay")?;
            let rec = crate::record::Recording::from_bytes(path, data)
                .map_err(|e| CliError::usage(e.to_string()))?;
            let replay =
                ReplaySource::from_recording(rec).map_err(|e| CliError::usage(e.to_string()))?;
            (replay.profile().clone(), Box::new(replay))
        }
        (None, Some(port)) => {
            let profile = load_profile(&args.profile)?;
            let rig = LinkSource::open(port, args.baud, &profile)
                .map_err(|e| CliError::usage(e.to_string()))?;
            (profile, Box::new(rig))
        }
        (None, None) => {
            let profile = load_profile(&args.profile)?;
            let model = ModelConfig::nonlinear(AeroModel::new(args.model));
            let sim = SimSource::new(&profile, model);
            (profile, Box::new(sim))
        }
    };
    let rate = source.sample_rate_hz();
    let replay = args.replay.is_some();
    // Identified profiles go beside the others, named after the rig's profile file.
    let rig = crate::tui::wizard::rig_from_path(&args.profile)
        .unwrap_or_else(|| crate::tui::wizard::rig_from_name(&profile.name));
    let mut setup = crate::tui::sweep::SweepSetup::default_for(ModelConfig::nonlinear(
        AeroModel::new(args.model),
    ));
    setup.export_dir = args.logs.clone();
    if let Some(Some(path)) = &args.sweep {
        let text = super::runner::read_text(path, super::runner::InputKind::Plan, "--sweep")?;
        let plan =
            crate::session::sweep::SweepPlan::from_toml_str(&text, &path.display().to_string())
                .map_err(|e| CliError::usage(format!("--sweep: {e}")))?;
        plan.validate()
            .map_err(|(k, m)| CliError::usage(format!("{}: --sweep: {k}: {m}", path.display())))?;
        setup.plan = plan;
    }
    let arming = match &args.controller {
        Some(path) => Some(load_controller(path, &profile)?),
        None => None,
    };
    crate::session::update::parse_free(&args.update_free, &profile).map_err(|e| {
        let e = e.to_string();
        CliError::usage(format!(
            "--update-free: {}",
            e.strip_prefix("--free: ").unwrap_or(&e)
        ))
    })?;
    let app = App::new(config, &profile, source)
        .with_analyzer(Box::new(LcoAnalyzer::new(&profile, rate)))
        .with_profile_output("profiles", &rig)
        .with_sweep_setup(setup)
        .with_update_free(&args.update_free);
    let app = if replay {
        app.recording_off("replay")
    } else if args.no_record {
        app.recording_off("--no-record")
    } else {
        match writable_dir(&args.logs) {
            Ok(()) => app.with_recorder(recorder_factory(args.logs.clone(), profile), true),
            Err(e) => app.recording_off(&e),
        }
    };
    let app = if args.twin { app.with_twin() } else { app };
    let app = match arming {
        Some((arming, file)) => app.with_controller(arming, &file),
        None => app,
    };
    Ok(if args.identify {
        app.open_identify()
    } else if args.sweep.is_some() {
        app.open_sweep()
    } else {
        app
    })
}

/// Reads a controller file for the console: its loop, with the profile's alarm limits and
/// sample rate (a file made for another rate is refused, naming both).
pub fn load_controller(
    path: &Path,
    profile: &Profile,
) -> Result<(crate::session::arming::Arming, String), CliError> {
    let shown = path.display().to_string();
    let file = crate::cli::control::controller_for(path, "--controller", profile)?;
    let lp = file
        .build_loop()
        .map_err(|e| CliError::usage(format!("--controller {shown}: {e}")))?;
    let limits = crate::session::arming::ArmingLimits::from_profile(profile);
    Ok((crate::session::arming::Arming::new(lp, limits), shown))
}

/// Diagnostics go to `dir/flutterlab-console.log`, never to the screen.
fn init_tracing(dir: &Path) -> Option<tracing_appender::non_blocking::WorkerGuard> {
    writable_dir(dir).ok()?;
    let appender = tracing_appender::rolling::never(dir, "flutterlab-console.log");
    let (writer, guard) = tracing_appender::non_blocking(appender);
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    tracing_subscriber::fmt()
        .with_writer(writer)
        .with_ansi(false)
        .with_env_filter(filter)
        .try_init()
        .ok()?;
    Some(guard)
}

pub fn run(args: ConsoleArgs) -> Result<(), CliError> {
    let _log = init_tracing(&args.logs);
    let mut app = build_app(&args)?;
    if !std::io::stdout().is_terminal() {
        return Err(CliError::usage(
            "the console needs a terminal: standard output is not one",
        ));
    }
    tracing::info!(?args, "console starting");
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| CliError::failure(format!("cannot start the runtime: {e}")))?;
    let result = rt.block_on(async {
        let (mut terminal, guard) = term::setup()
            .map_err(|e| CliError::failure(format!("cannot set up the terminal: {e}")))?;
        let events = ratatui::crossterm::event::EventStream::new();
        let clock = WallClock::new();
        // SIGTERM, SIGHUP and SIGINT from outside (in raw mode Ctrl-C is a key, not a
        // signal): the loop ends, the recording is finished and the terminal restored; the
        // exit status is then 128 + the signal's number, as `record`'s.
        let caught = std::cell::Cell::new(None::<(i32, &str)>);
        let shutdown = async {
            use tokio::signal::unix::{SignalKind, signal};
            match (
                signal(SignalKind::terminate()),
                signal(SignalKind::hangup()),
                signal(SignalKind::interrupt()),
            ) {
                (Ok(mut term), Ok(mut hup), Ok(mut int)) => {
                    let sig = tokio::select! {
                        _ = term.recv() => (libc::SIGTERM, "SIGTERM"),
                        _ = hup.recv() => (libc::SIGHUP, "SIGHUP"),
                        _ = int.recv() => (libc::SIGINT, "SIGINT"),
                    };
                    caught.set(Some(sig));
                }
                _ => std::future::pending::<()>().await,
            }
        };
        let r = tui::run(&mut app, &mut terminal, events, &clock, shutdown).await;
        drop(terminal);
        drop(guard);
        r.map_err(|e| CliError::failure(format!("console: {e}")))?;
        Ok(caught.get())
    });
    let result = match result {
        Ok(Some((sig, name))) => Err(CliError {
            message: if app.recordings().is_empty() {
                format!("{name} ended the console")
            } else {
                format!("{name} ended the console; its recording is closed and readable")
            },
            status: 128 + sig,
        }),
        Ok(None) => Ok(()),
        Err(e) => Err(e),
    };
    for path in app.recordings() {
        println!("flutterlab: recorded {path}");
    }
    tracing::info!("console closed");
    result
}
