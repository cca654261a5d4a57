//! An armed loop over the emulator: the simulator of a profile (section-6.2, cam and Coulomb
//! friction) behind a pseudo-terminal, the host's acquisition stepping a controller on every
//! sample it receives, on the link's reader thread as each sample arrives. The loop's deadline
//! is widened to 50 ms here (the loop's timing is the machine's: these tests check the control
//! through the link, and a loaded test machine must not disarm it); the link's real latency is
//! in its stats, and the timing's own tests are tests/live_loop.rs and the arming unit tests.
#![allow(dead_code)]

use flutterlab::control::Loop;
use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Profile};
use flutterlab::rig::emulator::Emulator;
use flutterlab::rig::emulator::{EmulatorConfig, EmulatorReport};
use flutterlab::rig::sim_device::SimDevice;
use flutterlab::session::LinkSource;
use flutterlab::session::acquisition::{Acquisition, MeasureCal};
use flutterlab::session::arming::{Arming, ArmingLimits};
use flutterlab::sim::Sample;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

pub struct Emulated {
    pub acq: Acquisition,
    /// Every sample received, in order.
    pub samples: Vec<Sample>,
    t0: Instant,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<EmulatorReport>>,
}

impl Emulated {
    /// The emulator (`cfg`) of `p`'s simulator, the link open and a status read, `lp` loaded.
    pub fn start(p: &Profile, cfg: EmulatorConfig, lp: Loop, name: &str) -> Emulated {
        let dev = Box::new(SimDevice::new(
            p,
            ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62)),
        ));
        let path = std::env::temp_dir().join(format!("flutterlab-{name}-{}", std::process::id()));
        let mut emu = Emulator::on_pty(dev, cfg, Some(path)).expect("pty");
        let port = emu.path().to_str().unwrap().to_string();
        let stop = Arc::new(AtomicBool::new(false));
        let s2 = stop.clone();
        let thread = std::thread::spawn(move || emu.run(&s2).expect("emulator runs"));
        let mut lc = flutterlab::rig::LinkConfig::from_profile(&port, 921_600, p);
        lc.retry_interval = Duration::from_millis(50);
        let mut src = LinkSource::open_with(lc, p).expect("link opens");
        src.wait_for_status(Duration::from_secs(5))
            .expect("a status frame");
        let mut limits = ArmingLimits::from_profile(p);
        limits.deadline_s = 0.05;
        let arming = Arming::new(lp, limits);
        let acq =
            Acquisition::new(Box::new(src)).with_controller(arming, MeasureCal::from_profile(p));
        Emulated {
            acq,
            samples: Vec::new(),
            t0: Instant::now(),
            stop,
            thread: Some(thread),
        }
    }

    /// Real time since the start.
    pub fn elapsed(&self) -> Duration {
        self.t0.elapsed()
    }

    /// One poll of the acquisition at the real time, then 2 ms of sleep.
    pub fn poll(&mut self) {
        let now = self.t0.elapsed().as_secs_f64();
        let samples = &mut self.samples;
        self.acq.poll(now, |s| samples.push(*s));
        std::thread::sleep(Duration::from_millis(2));
    }

    /// Polls until `d` of real time has passed since the start.
    pub fn poll_until(&mut self, d: Duration) {
        while self.t0.elapsed() < d {
            self.poll();
        }
    }

    /// Closes the link and stops the emulator: its report.
    pub fn finish(mut self) -> EmulatorReport {
        let thread = self.thread.take().expect("running");
        drop(self.acq);
        self.stop.store(true, Ordering::SeqCst);
        thread.join().expect("emulator thread")
    }
}
