//! The host loop's latency: from a sample frame's arrival (the read from the port that
//! completed it) to the departure of the flap command sent in answer (its write to the port
//! returned). [`RigLink`](super::RigLink) records it for every flap command it can match to
//! a sample; [`bench_over_emulator`] measures it over the emulator's pseudo-terminal.

use serde::Serialize;

/// How many of the latest latencies the percentiles are taken over.
pub const LATENCY_WINDOW: usize = 2048;

/// The loop latency, microseconds: over every command (`count`, `mean_us`, `max_us`) and
/// over the latest [`LATENCY_WINDOW`] (`p99_us`, `window_max_us`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct LatencySummary {
    /// Commands measured.
    pub count: u64,
    pub mean_us: f64,
    /// 99th percentile of the window.
    pub p99_us: f64,
    pub max_us: f64,
    /// Largest in the window (the recent worst, which `max_us` keeps for the whole run).
    pub window_max_us: f64,
    /// The latest.
    pub last_us: f64,
}

/// Keeps the count, sum and maximum, and a ring of the latest latencies.
#[derive(Debug, Clone)]
pub struct LatencyRecorder {
    ring: Vec<f64>,
    pos: usize,
    count: u64,
    sum_us: f64,
    max_us: f64,
    last_us: f64,
}

impl Default for LatencyRecorder {
    fn default() -> Self {
        LatencyRecorder {
            ring: Vec::with_capacity(LATENCY_WINDOW),
            pos: 0,
            count: 0,
            sum_us: 0.0,
            max_us: 0.0,
            last_us: 0.0,
        }
    }
}

impl LatencyRecorder {
    pub fn record(&mut self, us: f64) {
        if !us.is_finite() || us < 0.0 {
            return;
        }
        if self.ring.len() < LATENCY_WINDOW {
            self.ring.push(us);
        } else {
            self.ring[self.pos] = us;
        }
        self.pos = (self.pos + 1) % LATENCY_WINDOW;
        self.count += 1;
        self.sum_us += us;
        self.max_us = self.max_us.max(us);
        self.last_us = us;
    }

    pub fn summary(&self) -> LatencySummary {
        if self.count == 0 {
            return LatencySummary::default();
        }
        let mut w = self.ring.clone();
        w.sort_by(f64::total_cmp);
        // The nearest-rank 99th percentile.
        let rank = ((0.99 * w.len() as f64).ceil() as usize).clamp(1, w.len());
        LatencySummary {
            count: self.count,
            mean_us: self.sum_us / self.count as f64,
            p99_us: w[rank - 1],
            max_us: self.max_us,
            window_max_us: w[w.len() - 1],
            last_us: self.last_us,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summary_of_known_latencies() {
        let mut r = LatencyRecorder::default();
        assert_eq!(r.summary(), LatencySummary::default());
        for i in 1..=100 {
            r.record(i as f64);
        }
        r.record(f64::NAN);
        let s = r.summary();
        assert_eq!(s.count, 100);
        assert_eq!(s.mean_us, 50.5);
        assert_eq!(s.p99_us, 99.0);
        assert_eq!(s.max_us, 100.0);
        assert_eq!(s.last_us, 100.0);
        // The window forgets, the maximum does not.
        for _ in 0..LATENCY_WINDOW {
            r.record(1.0);
        }
        let s = r.summary();
        assert_eq!((s.p99_us, s.window_max_us, s.max_us), (1.0, 1.0, 100.0));
    }
}

/// What [`bench_over_emulator`] measured.
#[derive(Debug, Clone, Serialize)]
pub struct LatencyBench {
    pub name: String,
    /// Wall time the loop ran, s.
    pub seconds: f64,
    pub sample_rate_hz: f64,
    /// Samples the host took from the link, and flap commands it sent in answer.
    pub samples: u64,
    pub commands_sent: u64,
    pub commands_dropped: u64,
    /// Flap commands the emulated device carried out, and its watchdog's trips.
    pub device_flap_commands: u64,
    pub watchdog_trips: u64,
    /// From a sample frame's arrival (read from the pty) to its flap command's departure
    /// (written to the pty), us.
    pub latency: LatencySummary,
}

/// Measures the host loop's latency over the emulator's pseudo-terminal for `seconds`: the
/// emulator (the simulator of `profile`, which must have a `[flap]` table) runs on its own
/// thread, the link reads it, and for every sample this loop sends a flap command (a small
/// 2 Hz sine) answering it; the link times each from the sample's arrival to the command's
/// departure.
pub fn bench_over_emulator(
    profile: &crate::model::Profile,
    model: crate::model::ModelConfig,
    seconds: f64,
) -> Result<LatencyBench, String> {
    use super::emulator::{Emulator, EmulatorConfig};
    use super::{LinkConfig, LinkEvent, RigLink};
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::time::{Duration, Instant};
    if !(seconds.is_finite() && seconds > 0.0) {
        return Err(format!(
            "the latency bench needs a positive time, got {seconds} s"
        ));
    }
    if profile.flap.is_none() {
        return Err(format!(
            "profile `{}` has no [flap] table: the latency bench sends flap commands",
            profile.name
        ));
    }
    let device = super::sim_device::SimDevice::new(profile, model);
    let link_path =
        std::env::temp_dir().join(format!("flutterlab-latency-bench-{}", std::process::id()));
    let mut emu = Emulator::on_pty(Box::new(device), EmulatorConfig::default(), Some(link_path))
        .map_err(|e| e.to_string())?;
    let path = emu.path().to_string_lossy().into_owned();
    let stop = Arc::new(AtomicBool::new(false));
    let s2 = stop.clone();
    let emulator = std::thread::Builder::new()
        .name("latency-bench emulator".into())
        .spawn(move || emu.run(&s2))
        .map_err(|e| e.to_string())?;
    let finish = |stop: &AtomicBool| stop.store(true, Ordering::SeqCst);
    let mut link = match RigLink::open_with(LinkConfig::from_profile(&path, 921_600, profile)) {
        Ok(l) => l,
        Err(e) => {
            finish(&stop);
            let _ = emulator.join();
            return Err(e.to_string());
        }
    };
    let ready = Instant::now();
    while !link.has_flap() && ready.elapsed() < Duration::from_secs(10) {
        while link.events().try_recv().is_ok() {}
        std::thread::sleep(Duration::from_millis(5));
    }
    if !link.has_flap() {
        finish(&stop);
        let _ = emulator.join();
        return Err("the emulated device did not report its flap within 10 s".into());
    }
    while link.events().try_recv().is_ok() {}
    let start = Instant::now();
    let mut samples = 0u64;
    let mut refused = None;
    while start.elapsed().as_secs_f64() < seconds {
        match link.events().blocking_recv() {
            Some(LinkEvent::Sample(s)) => {
                samples += 1;
                let cmd = 0.02 * (std::f64::consts::TAU * 2.0 * s.t_s).sin();
                if let Err(e) = link.send_flap(cmd, Some(s.t_s)) {
                    refused.get_or_insert(e.to_string());
                }
            }
            Some(_) => {}
            None => break,
        }
    }
    let stats = link.close();
    finish(&stop);
    let report = emulator
        .join()
        .map_err(|_| "the emulator thread panicked".to_string())?
        .map_err(|e| e.to_string())?;
    if let Some(e) = refused
        && stats.flap_commands_sent == 0
    {
        return Err(format!("no flap command went out: {e}"));
    }
    Ok(LatencyBench {
        name: "flap command after its sample, over the emulator's pty".into(),
        seconds: start.elapsed().as_secs_f64(),
        sample_rate_hz: profile.rig.sample_rate_hz,
        samples,
        commands_sent: stats.flap_commands_sent,
        commands_dropped: stats.commands_dropped,
        device_flap_commands: report.flap_commands,
        watchdog_trips: report.watchdog_trips,
        latency: stats.loop_latency,
    })
}
