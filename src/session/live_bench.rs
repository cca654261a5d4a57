//! The armed loop's timing on the console's own path, over the emulator's pseudo-terminal:
//! the simulator of a profile behind the pty (its faults as given), the rig link with this
//! session's filter (the loop stepped on the reader thread as each sample arrives), and an
//! acquisition polled every 10 ms as the console polls on the rig. A rate-feedback law is
//! armed through the flap check, then timed: the link's port-to-port latency (the read that
//! completed a sample's frame to the write of its command) and the loop's own step (that read
//! to the command queued), the deadline misses and any disarm. `flutterlab bench
//! --rig-latency` prints it next to the bare link's figure.

use crate::control::file::ControllerFile;
use crate::model::{ModelConfig, Profile};
use crate::rig::emulator::{Emulator, EmulatorConfig, Faults};
use crate::rig::{LatencySummary, LinkConfig};
use crate::session::LinkSource;
use crate::session::acquisition::{Acquisition, MeasureCal};
use crate::session::arming::{Arming, ArmingLimits, Phase};
use serde::Serialize;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// The console's poll period on the rig.
pub const POLL: Duration = Duration::from_millis(10);

/// Why the bench did not time a loop.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LiveBenchError {
    /// The setup failed: the profile (no flap), the time, the emulator, the link.
    #[error("{0}")]
    Setup(String),
    /// The loop did not arm: a precondition that did not hold, a refusal, a failed check.
    #[error("{0}")]
    NotArmed(String),
}

/// What the armed loop did over the emulator.
#[derive(Debug, Clone, Serialize)]
pub struct ArmedLoopBench {
    pub name: String,
    pub faults: Faults,
    /// Wall time armed and timed, s.
    pub seconds: f64,
    /// Samples the link read while armed, and those it counted lost.
    pub samples: u64,
    pub samples_lost: u64,
    /// The loop's steps and the flap commands written while armed.
    pub steps: u64,
    pub commands_sent: u64,
    /// Read to write, over the link's window of commands, us.
    pub port_to_port: LatencySummary,
    /// Read to queued, over the loop's window of steps, us.
    pub step_mean_us: f64,
    pub step_max_us: f64,
    /// Deadline misses (a step later than one sample period) while armed.
    pub misses: u64,
    /// Why the loop disarmed, if it did before the end.
    pub disarmed: Option<String>,
    /// The reader thread's scheduling (real-time priority, or why not).
    pub reader_priority: String,
}

fn rate_feedback(profile: &Profile) -> Result<ControllerFile, String> {
    let f = profile
        .flap
        .as_ref()
        .ok_or_else(|| format!("profile `{}` has no [flap] table", profile.name))?;
    ControllerFile::parse(&format!(
        "kind = \"rate-feedback\"\nsample_rate_hz = {}\ndesign_speed_m_s = 0.0\n\
         [limits]\ndeflection_rad = {}\nrate_rad_s = {}\n\
         [rate_feedback]\nk_alpha_dot_s = 0.0\nk_h_dot_rad_s_per_m = 0.2\ncutoff_hz = 25.0\n",
        profile.rig.sample_rate_hz, f.deflection_limit_rad, f.rate_limit_rad_s
    ))
    .map_err(|e| e.to_string())
}

/// Arms a rate-feedback law over the emulator of `profile` (with `faults`) and times it for
/// `seconds` of wall time.
pub fn armed_over_emulator(
    profile: &Profile,
    model: ModelConfig,
    seconds: f64,
    faults: Faults,
) -> Result<ArmedLoopBench, LiveBenchError> {
    setup(profile, model, seconds, faults).map_err(LiveBenchError::Setup)?
}

/// The emulator and the link set up, then the loop timed (its own error inside).
fn setup(
    profile: &Profile,
    model: ModelConfig,
    seconds: f64,
    faults: Faults,
) -> Result<Result<ArmedLoopBench, LiveBenchError>, String> {
    if !(seconds.is_finite() && seconds > 0.0) {
        return Err(format!(
            "the loop bench needs a positive time, got {seconds} s"
        ));
    }
    let lp = rate_feedback(profile)?
        .build_loop()
        .map_err(|e| e.to_string())?;
    let device = crate::rig::sim_device::SimDevice::new(profile, model);
    let path = std::env::temp_dir().join(format!("flutterlab-loop-bench-{}", std::process::id()));
    let cfg = EmulatorConfig {
        faults,
        ..EmulatorConfig::default()
    };
    let mut emu = Emulator::on_pty(Box::new(device), cfg, Some(path)).map_err(|e| e.to_string())?;
    let port = emu.path().to_string_lossy().into_owned();
    let stop = Arc::new(AtomicBool::new(false));
    let s2 = stop.clone();
    let emulator = std::thread::Builder::new()
        .name("loop-bench emulator".into())
        .spawn(move || emu.run(&s2))
        .map_err(|e| e.to_string())?;
    let r = timed(profile, lp, &port, seconds, faults);
    stop.store(true, Ordering::SeqCst);
    let _ = emulator.join();
    Ok(r)
}

fn timed(
    profile: &Profile,
    lp: crate::control::Loop,
    port: &str,
    seconds: f64,
    faults: Faults,
) -> Result<ArmedLoopBench, LiveBenchError> {
    let setup = LiveBenchError::Setup;
    let not_armed = LiveBenchError::NotArmed;
    let mut src = LinkSource::open_with(LinkConfig::from_profile(port, 921_600, profile), profile)
        .map_err(|e| setup(e.to_string()))?;
    src.wait_for_status(Duration::from_secs(10))
        .ok_or_else(|| setup("the emulated device sent no status within 10 s".into()))?;
    let arming = Arming::new(lp, ArmingLimits::from_profile(profile));
    let mut acq =
        Acquisition::new(Box::new(src)).with_controller(arming, MeasureCal::from_profile(profile));
    let t0 = Instant::now();
    let poll = |acq: &mut Acquisition| {
        std::thread::sleep(POLL);
        acq.poll(t0.elapsed().as_secs_f64(), |_| {});
    };
    // The preconditions holding (the timing known and healthy), as an operator would wait
    // for them, then the arm through the flap check.
    while acq.arm_preconditions().iter().any(|p| !p.ok) {
        if t0.elapsed() > Duration::from_secs(10) {
            let failing: Vec<String> = acq
                .arm_preconditions()
                .into_iter()
                .filter(|p| !p.ok)
                .map(|p| format!("{}: {}", p.name, p.detail))
                .collect();
            return Err(not_armed(format!(
                "the preconditions of arming did not hold within 10 s: {}",
                failing.join("; ")
            )));
        }
        poll(&mut acq);
    }
    acq.request_arm().map_err(|e| not_armed(e.to_string()))?;
    while !matches!(
        acq.arming_status().map(|s| s.phase),
        Some(Phase::Armed { .. })
    ) {
        if t0.elapsed() > Duration::from_secs(20) {
            return Err(not_armed(format!(
                "the loop did not arm: {:?}",
                acq.arming_status().and_then(|s| s.last_disarm)
            )));
        }
        poll(&mut acq);
    }
    let counters = |acq: &Acquisition| {
        let l = acq.link_stats().unwrap_or_default();
        let a = acq
            .with_arming(|a| (a.steps(), a.timing().total_misses))
            .unwrap_or((0, 0));
        (l.samples, l.samples_lost, l.flap_commands_sent, a.0, a.1)
    };
    let before = counters(&acq);
    let start = Instant::now();
    let mut disarmed = None;
    while start.elapsed().as_secs_f64() < seconds {
        poll(&mut acq);
        let st = acq.arming_status();
        if !matches!(st.as_ref().map(|s| &s.phase), Some(Phase::Armed { .. })) {
            disarmed = Some(
                st.and_then(|s| s.last_disarm)
                    .map_or_else(|| "no longer armed".to_string(), |(_, r)| r),
            );
            break;
        }
    }
    let armed_s = start.elapsed().as_secs_f64();
    let after = counters(&acq);
    let timing = acq
        .with_arming(|a| a.timing())
        .ok_or_else(|| setup("the controller went away".into()))?;
    let link = acq.link_stats().unwrap_or_default();
    let (port_to_port, reader_priority) = (link.loop_latency, link.reader_priority);
    acq.disarm();
    acq.finish();
    Ok(ArmedLoopBench {
        name: "armed loop on the link's reader thread, console polling every 10 ms".into(),
        faults,
        seconds: armed_s,
        samples: after.0 - before.0,
        samples_lost: after.1 - before.1,
        commands_sent: after.2 - before.2,
        steps: after.3 - before.3,
        misses: after.4 - before.4,
        port_to_port,
        step_mean_us: timing.mean_s * 1e6,
        step_max_us: timing.max_s * 1e6,
        disarmed,
        reader_priority,
    })
}
