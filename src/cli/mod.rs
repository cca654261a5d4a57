//! Command-line interface (clap). Each subcommand lives in its own file with its `Args` and
//! `run`; `--json` prints one JSON document on stdout. Bad arguments exit with status 2.

pub mod bench;
pub mod console;
pub mod control;
pub mod emulate;
pub mod flags;
pub mod flutter;
pub mod gust;
pub mod identify;
pub mod predict;
pub mod predict_merge;
pub mod record;
pub mod runner;
pub mod simulate;
pub mod sniffer;
pub mod sweep;
pub mod twin;
pub mod update;

use clap::{Parser, Subcommand};

/// flutterlab: console for nonlinear aeroelastic wind-tunnel testing (NATA II rig).
#[derive(Debug, Parser)]
#[command(
    name = "flutterlab",
    version,
    about,
    args_conflicts_with_subcommands = true
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<CliCommand>,
    /// Console options without a subcommand (`flutterlab` alone is `flutterlab console`).
    #[command(flatten)]
    pub console: console::ConsoleArgs,
}

#[derive(Debug, Subcommand)]
pub enum CliCommand {
    /// The live console (the default): simulator, rig link or a recording on one screen.
    Console(console::ConsoleArgs),
    /// Flutter speed and frequency by the p-method, per aerodynamic model.
    Flutter(flutter::FlutterArgs),
    /// Controllers for the trailing-edge flap: `control design` at a tunnel speed.
    Control(control::ControlArgs),
    /// Real-time factor of the simulator, time of the p-method and of `predict` on the
    /// standard cases.
    Bench(bench::BenchArgs),
    /// One time-domain run from a displaced start: outcome, LCO amplitude and frequency.
    Simulate(simulate::SimulateArgs),
    /// The model's bifurcation diagram by simulation: outcome and amplitudes per speed and
    /// start, stable amplitude and unstable boundary per speed, LCO onset speed.
    Predict(predict::PredictArgs),
    /// Combine the shards of a Monte Carlo prediction (`predict --monte-carlo N --shard K/S
    /// --out FILE`) into the document the unsharded run gives.
    PredictMerge(predict_merge::PredictMergeArgs),
    /// The bifurcation sweep point by point (simulator automatic, rig guided, or a recorded
    /// sweep's table): outcomes, LCO amplitudes, unstable boundary by bisection, flutter
    /// prediction from the decays below onset.
    Sweep(sweep::SweepArgs),
    /// Summary of a recording: channels, messages per topic, duration, markers.
    Info(record::InfoArgs),
    /// Make a cut recording (writer killed, disk full) whole again.
    Recover(record::RecoverArgs),
    /// Record a headless simulator run to MCAP.
    Record(record::RecordArgs),
    /// Wind-off identification (simulator, a recorded session, or CSV files): masses,
    /// stiffnesses and damping with uncertainties, and a new profile.
    Identify(identify::IdentifyArgs),
    /// Act as the rig on a pseudo-terminal or serial port (simulator behind the protocol).
    Emulate(emulate::EmulateArgs),
    /// The model's response to harmonic gusts (plunge, pitch, lift per unit gust angle,
    /// frequency by frequency), from its linearised state matrices or by simulation.
    GustResponse(gust::GustResponseArgs),
    /// The gust sniffer's calibration (simulator automatic, rig guided): sensor voltage
    /// against the probe's flow angle per speed, slope and offset with uncertainties, linear
    /// range, speed independence, and a profile with the new calibration.
    SnifferCal(sniffer::SnifferCalArgs),
    /// The model run beside a recording from its measured states: residuals, amplitude and
    /// phase drift per segment, and whether the rig still matches its profile.
    Twin(twin::TwinArgs),
    /// Model updating from a recorded sweep: the chosen profile parameters fitted so that the
    /// simulator reproduces the sweep's points; a new profile with their uncertainties.
    Update(update::UpdateArgs),
}

/// An error the CLI reports: a message and the exit status.
#[derive(Debug)]
pub struct CliError {
    pub message: String,
    pub status: i32,
}

impl CliError {
    /// Bad input (arguments, profile, file): exit status 2.
    pub fn usage(message: impl Into<String>) -> Self {
        CliError {
            message: message.into(),
            status: 2,
        }
    }

    /// A failure while running: exit status 1.
    pub fn failure(message: impl Into<String>) -> Self {
        CliError {
            message: message.into(),
            status: 1,
        }
    }
}

impl From<crate::model::ProfileError> for CliError {
    fn from(e: crate::model::ProfileError) -> Self {
        CliError::usage(e.to_string())
    }
}

/// Writes to stdout; a closed pipe (e.g. `| head -1`) ends the output quietly, not with an
/// error or a panic.
pub fn emit(text: &str) -> Result<(), CliError> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(CliError::failure(format!("cannot write to stdout: {e}")))
        }
        _ => Ok(()),
    }
}

/// Writes a line to stderr, ignoring a closed stderr (never a panic).
pub fn note(text: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr().lock(), "{text}");
}

/// Lets a write to a closed pipe end the process the conventional way (killed by SIGPIPE,
/// quietly) for the commands that only print and write no files of their own; the Rust
/// runtime ignores SIGPIPE, which turns `println!` into a panic.
fn default_sigpipe() {
    // SAFETY: installs the default disposition of SIGPIPE; no handler runs.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// The default profile of every command.
pub const DEFAULT_PROFILE: &str = "profiles/nata2.toml";

/// The profile's TOML text: the file, or for the default profile missing from the working
/// directory the built-in copy of it (with a note on stderr, the same for every command).
pub fn profile_text(path: &std::path::Path) -> Result<String, CliError> {
    match runner::read_text(path, runner::InputKind::Profile, "--profile") {
        Ok(text) => Ok(text),
        Err(runner::ReadError::NotFound(_)) if path == std::path::Path::new(DEFAULT_PROFILE) => {
            note(&format!(
                "flutterlab: {DEFAULT_PROFILE} is not in this directory; using the built-in copy"
            ));
            tracing::info!("{DEFAULT_PROFILE} not found; using the built-in copy");
            Ok(crate::model::profile::NATA2_TOML.to_string())
        }
        Err(e) => Err(e.into()),
    }
}

/// Reads and checks a profile file ([`profile_text`]); errors name the file, line, column
/// and key.
pub fn load_profile(path: &std::path::Path) -> Result<crate::model::Profile, CliError> {
    let text = profile_text(path)?;
    Ok(crate::model::Profile::from_toml_str(
        &text,
        &path.display().to_string(),
    )?)
}

/// The profile at `path`, or the default one (the built-in copy when its file is not here,
/// as [`profile_text`] says), with the name it is reported under.
pub(crate) fn load_profile_named(
    path: Option<&std::path::Path>,
) -> Result<(crate::model::Profile, String), CliError> {
    let p = path.unwrap_or(std::path::Path::new(DEFAULT_PROFILE));
    let built_in = path.is_none() && std::fs::symlink_metadata(p).is_err();
    let profile = load_profile(p)?;
    let name = if built_in {
        format!("{DEFAULT_PROFILE} (built in)")
    } else {
        p.display().to_string()
    };
    Ok((profile, name))
}

/// Plans a file a command writes, `flag` naming it in errors: its directory must exist, and it
/// must not unless `force` (then the new file is written beside it and renamed over it only
/// when complete). The one rule for every output (`record::OutputFile`).
/// A planned output file shared with the recorder that writes it, until it is committed.
pub(crate) type OutCell = std::rc::Rc<std::cell::RefCell<Option<crate::record::OutputFile>>>;

/// The recorder factory for one planned recording of a procedure run on an `Acquisition`
/// (written beside `path` and put in place by [`commit_output`]); a second recording is
/// refused with `what` (e.g. "one recording per sweep").
pub(crate) fn planned_recorder(
    plan: crate::record::OutputFile,
    path: &std::path::Path,
    profile: &crate::model::Profile,
    what: &'static str,
) -> (crate::session::RecorderFactory, OutCell) {
    planned_recorder_with(
        plan,
        path,
        profile,
        what,
        crate::record::RecordOptions::default(),
    )
}

/// [`planned_recorder`] with the recorder's options (calibration, sample encoding, ...).
pub(crate) fn planned_recorder_with(
    plan: crate::record::OutputFile,
    path: &std::path::Path,
    profile: &crate::model::Profile,
    what: &'static str,
    options: crate::record::RecordOptions,
) -> (crate::session::RecorderFactory, OutCell) {
    let cell = std::rc::Rc::new(std::cell::RefCell::new(Some(plan)));
    let inner = cell.clone();
    let profile = profile.clone();
    let record_path = path.to_path_buf();
    let factory: crate::session::RecorderFactory = Box::new(move |source| {
        let mut guard = inner.borrow_mut();
        let plan = guard
            .as_mut()
            .ok_or_else(|| crate::record::RecordError::Invalid {
                path: record_path.clone(),
                what: what.into(),
            })?;
        let file = plan.create()?;
        let rec = crate::record::Recorder::new(
            std::io::BufWriter::with_capacity(256 * 1024, file),
            plan.path(),
            &profile,
            source,
            options.clone(),
        )?;
        Ok(Box::new(rec) as Box<dyn crate::session::RecordSink>)
    });
    (factory, cell)
}

/// What a finished recording left: the recording closed and complete, or none.
pub(crate) const KEPT_RECORDING: &str = "the recording is closed and complete";
/// What a command without a recording left.
pub(crate) const KEPT_NOTHING: &str = "nothing recorded";

/// Finishes the acquisition's recording and puts it in place; returns what was kept. A
/// recording whose write failed (disk full) or whose closing failed is an error (exit 1, the
/// reason): a replacement's temporary file is removed (the old file stays as it was), a new
/// file stays, cut, for `flutterlab recover`.
pub(crate) fn finish_recording(
    acq: &mut crate::session::Acquisition,
    cell: Option<OutCell>,
) -> Result<String, CliError> {
    use crate::session::acquisition::{Notice, RecStatus};
    let failed = match acq.rec_status() {
        RecStatus::Failed { reason, t_s } => {
            Some(format!("the recording stopped at t = {t_s:.3} s: {reason}"))
        }
        _ => None,
    };
    acq.finish();
    let close_failed = acq.take_notices().into_iter().find_map(|n| match n {
        Notice::Message(m) if m.starts_with("closing ") && m.contains(" failed: ") => Some(m),
        _ => None,
    });
    let Some(cell) = cell else {
        return Ok(KEPT_NOTHING.into());
    };
    if let Some(why) = failed.or(close_failed) {
        let plan = cell.borrow_mut().take();
        let (shown, kept) = match plan {
            Some(p) if p.write_path() != p.path() => {
                let shown = p.path().display().to_string();
                p.discard();
                (shown, "not replaced: the old file is as it was")
            }
            Some(p) => (
                p.path().display().to_string(),
                "the cut file is kept for `flutterlab recover`",
            ),
            None => (String::new(), ""),
        };
        return Err(CliError::failure(format!("{shown}: {why}; {kept}")));
    }
    // What was kept names the file (the final path, also for a replacement).
    let shown = cell
        .borrow()
        .as_ref()
        .map(|p| p.path().display().to_string());
    commit_output(cell)?;
    Ok(match shown {
        Some(p) => format!("{KEPT_RECORDING}: {p}"),
        None => KEPT_NOTHING.into(),
    })
}

/// Puts a planned recording in place (after the acquisition finished it).
pub(crate) fn commit_output(cell: OutCell) -> Result<(), CliError> {
    if let Some(plan) = cell.borrow_mut().take() {
        let kept = plan
            .commit()
            .map_err(|e| CliError::failure(e.to_string()))?;
        runner::note_kept(&kept);
    }
    Ok(())
}

pub(crate) fn plan_file(
    path: &std::path::Path,
    force: bool,
    flag: &str,
) -> Result<crate::record::OutputFile, CliError> {
    use crate::record::{RecordError, Refusal};
    runner::reserve(path, force, flag)?;
    crate::record::OutputFile::plan(path, force).map_err(|e| match e {
        RecordError::Refused {
            path,
            reason: Refusal::Exists,
        } => CliError::usage(format!(
            "{}: {flag}: the file exists; pass --force to replace it (the new file is written \
             beside it and replaces it only when complete)",
            path.display()
        )),
        RecordError::Refused { path, reason } => {
            CliError::usage(format!("{}: {flag}: {reason}", path.display()))
        }
        e => CliError::usage(e.to_string()),
    })
}

/// Writes `text` into a planned file ([`plan_file`]): the whole file or none (a failed write
/// removes what it wrote, so a text file is never left cut at its target path, and a rerun
/// does not meet a 0-byte "file exists"); a stop signal during the write waits for its end.
pub(crate) fn write_planned(
    mut plan: crate::record::OutputFile,
    text: &str,
    flag: &str,
) -> Result<(), CliError> {
    use std::io::Write;
    let shown = plan.path().display().to_string();
    let fail = |e: String| CliError::failure(format!("{shown}: {flag}: cannot write: {e}"));
    // A stop signal now waits for the file to be whole (then the command exits 128+n).
    runner::watch_signals();
    let mut f = match plan.create() {
        Ok(f) => f,
        Err(e) => return Err(fail(e.to_string())),
    };
    if let Err(e) = f.write_all(text.as_bytes()).and_then(|_| f.sync_all()) {
        drop(f);
        plan.discard();
        return Err(fail(e.to_string()));
    }
    drop(f);
    plan.commit().map_err(|e| fail(e.to_string()))?;
    runner::note_kept(std::path::Path::new(&shown));
    Ok(())
}

/// Entry point of the binary; returns the process exit code.
pub fn main() -> i32 {
    runner::reset();
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return e.exit_code();
        }
    };
    match run(cli) {
        // A signal noted while the command finished its outputs: they are whole.
        Ok(()) => match runner::interrupted() {
            Some(sig) => {
                note(&format!(
                    "flutterlab: stopped by {}; {}",
                    runner::signal_name(sig),
                    runner::kept_outputs()
                ));
                128 + sig
            }
            None => 0,
        },
        Err(e) => {
            if !e.message.is_empty() {
                note(&format!("flutterlab: {}", e.message));
            }
            e.status
        }
    }
}

fn run(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        None => console::run(cli.console),
        Some(CliCommand::Console(args)) => console::run(args),
        Some(CliCommand::Flutter(args)) => flutter::run(args),
        Some(CliCommand::Control(args)) => control::run(args),
        Some(CliCommand::Bench(args)) => {
            default_sigpipe();
            bench::run(args)
        }
        Some(CliCommand::Simulate(args)) => simulate::run(args),
        Some(CliCommand::Predict(args)) => predict::run(args),
        Some(CliCommand::PredictMerge(args)) => predict_merge::run(args),
        Some(CliCommand::Sweep(args)) => sweep::run(args),
        Some(CliCommand::Info(args)) => record::run_info(args),
        Some(CliCommand::Recover(args)) => record::run_recover(args),
        Some(CliCommand::Record(args)) => record::run_record(args),
        Some(CliCommand::Emulate(args)) => emulate::run(args),
        Some(CliCommand::Identify(args)) => identify::run(args),
        Some(CliCommand::GustResponse(args)) => gust::run_response(args),
        Some(CliCommand::SnifferCal(args)) => sniffer::run(args),
        Some(CliCommand::Twin(args)) => twin::run(args),
        Some(CliCommand::Update(args)) => update::run(args),
    }
}
