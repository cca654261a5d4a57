//! Demonstration 4 of issue 24 (safety): each auto-disarm cause triggered on the simulator
//! (section-6.2 with the cam and Coulomb friction, the NATA II profile with its flap), with its
//! reason recorded on the recording's `/control` topic, and the flap back at centre.

use flutterlab::control::file::ControllerFile;
use flutterlab::model::Axis;
use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Profile};
use flutterlab::record::control::{self, CONTROL_TOPIC, ControlRecord};
use flutterlab::record::{Recorder, Recording};
use flutterlab::session::SimSource;
use flutterlab::session::acquisition::{Acquisition, MeasureCal, Notice};
use flutterlab::session::arming::{Arming, ArmingLimits, Phase};
use flutterlab::session::source::{
    Control, ControlError, Health, Source, SourceMarker, SourceStatus,
};
use flutterlab::sim::Sample;
mod emulated_support;
use emulated_support::Emulated;
use std::cell::Cell;
use std::rc::Rc;

/// A rate feedback on the plunge rate (rad of flap per m/s), within +-`deflection_rad`.
fn rate_feedback(k_h_dot: f64, deflection_rad: f64) -> String {
    format!(
        "kind = \"rate-feedback\"\nsample_rate_hz = 1000.0\ndesign_speed_m_s = 12.0\n\
         [limits]\ndeflection_rad = {deflection_rad}\nrate_rad_s = 6.0\n\
         [rate_feedback]\nk_alpha_dot_s = 0.0\nk_h_dot_rad_s_per_m = {k_h_dot}\ncutoff_hz = 25.0\n"
    )
}

/// The simulator, or a source wrapped around it that goes silent or reports its link down
/// when told (`cut`).
struct Cuttable {
    inner: SimSource,
    cut: Rc<Cell<Option<Cut>>>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Cut {
    /// Samples stop coming (a cable pulled: the link goes stale).
    Silent,
    /// The link says it is down (samples still drain).
    Down,
}

impl Source for Cuttable {
    fn sample_rate_hz(&self) -> f64 {
        self.inner.sample_rate_hz()
    }
    fn poll(&mut self, now_s: f64, out: &mut Vec<Sample>) {
        if self.cut.get() != Some(Cut::Silent) {
            self.inner.poll(now_s, out);
        }
    }
    fn control(&mut self, c: &Control) -> Result<(), ControlError> {
        self.inner.control(c)
    }
    fn status(&self) -> SourceStatus {
        let mut s = self.inner.status();
        if self.cut.get() == Some(Cut::Down) {
            s.health = Health::Link {
                up: false,
                samples: 0,
                lost: 0,
                crc_errors: 0,
                reconnects: 0,
            };
        }
        s
    }
    fn markers(&self) -> Vec<SourceMarker> {
        Vec::new()
    }
    fn has_flap(&self) -> bool {
        self.inner.has_flap()
    }
}

/// A run: the acquisition with the controller, recording to a file; console ticks of 10 ms;
/// the loop timer moved by `step_s` a call (the loop's measured latency per step).
struct Run {
    acq: Acquisition,
    now_s: f64,
    cut: Rc<Cell<Option<Cut>>>,
    step_s: Rc<Cell<f64>>,
    path: std::path::PathBuf,
    _dir: tempfile::TempDir,
    alarms: Vec<String>,
}

impl Run {
    fn new(profile: &Profile, controller: &str) -> Run {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("arming.mcap");
        let cut = Rc::new(Cell::new(None));
        let src = Cuttable {
            inner: SimSource::new(
                profile,
                ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62)),
            ),
            cut: cut.clone(),
        };
        let file = ControllerFile::parse(controller).expect("controller file");
        let arming = Arming::new(
            file.build_loop().unwrap(),
            ArmingLimits::from_profile(profile),
        )
        .loaded("test.toml");
        let step_s = Rc::new(Cell::new(20e-6));
        let (clock, step) = (Rc::new(Cell::new(0.0)), step_s.clone());
        let p = profile.clone();
        let rec_path = path.clone();
        let acq = Acquisition::new(Box::new(src))
            .with_loop_timer(Box::new(move || {
                clock.set(clock.get() + step.get());
                clock.get()
            }))
            .with_controller(arming, MeasureCal::from_profile(profile))
            .with_recorder(
                Box::new(move |source: &str| {
                    Recorder::create(&rec_path, &p, source)
                        .map(|r| Box::new(r) as Box<dyn flutterlab::session::RecordSink>)
                }),
                true,
            );
        Run {
            acq,
            now_s: 0.0,
            cut,
            step_s,
            path,
            _dir: dir,
            alarms: Vec::new(),
        }
    }

    fn run_for(&mut self, secs: f64) {
        let end = self.now_s + secs;
        while self.now_s < end - 1e-9 {
            self.now_s += 0.01;
            self.acq.poll(self.now_s, |_| {});
            for n in self.acq.take_notices() {
                if let Notice::Alarm { message, .. } = n {
                    self.alarms.push(message);
                }
            }
        }
    }

    /// Runs until `done` or `secs` pass; the time it took.
    fn run_until(&mut self, secs: f64, done: impl Fn(&Acquisition) -> bool) -> Option<f64> {
        let start = self.now_s;
        while self.now_s < start + secs {
            self.run_for(0.01);
            if done(&self.acq) {
                return Some(self.now_s - start);
            }
        }
        None
    }

    fn phase(&self) -> Phase {
        self.acq.arming_status().unwrap().phase
    }

    /// Wind on at `u`, the wing kicked, until `settle_s`; then armed through the flap check.
    fn arm_at(&mut self, u: f64, kick_m: f64, settle_s: f64) {
        self.acq.apply(Control::SetSpeed(u)).unwrap();
        if kick_m != 0.0 {
            self.acq
                .apply(Control::Kick {
                    axis: Axis::Plunge,
                    size: kick_m,
                })
                .unwrap();
        }
        self.run_for(settle_s);
        self.acq.request_arm().expect("the preconditions hold");
        let t = self.run_until(1.0, |a| {
            matches!(a.arming_status().unwrap().phase, Phase::Armed { .. })
        });
        assert!(t.is_some(), "not armed: {:?}", self.phase());
    }

    /// Until disarmed and centred; then the recording's `/control` records.
    fn until_centred(&mut self, secs: f64) -> Vec<control::TimedControl> {
        let t = self.run_until(secs, |a| {
            a.arming_status().unwrap().phase == Phase::Disarmed
        });
        assert!(t.is_some(), "still {:?}", self.phase());
        // The flap reads centred within a count of the encoder.
        self.run_for(0.3);
        let st = self.acq.arming_status().unwrap();
        assert_eq!(st.command_rad, 0.0);
        assert!(st.flap_rad.unwrap().abs() < 2e-3, "{:?}", st.flap_rad);
        self.acq.finish();
        let rec = Recording::open(&self.path).unwrap();
        control::read(rec.procedure(CONTROL_TOPIC)).unwrap()
    }
}

/// The one disarm of a run: its cause and its reason.
fn disarm(records: &[control::TimedControl], min_commands: usize) -> (String, String) {
    let d: Vec<_> = records
        .iter()
        .filter_map(|r| match &r.record {
            ControlRecord::Disarm { cause, reason } => Some((cause.clone(), reason.clone())),
            _ => None,
        })
        .collect();
    assert_eq!(d.len(), 1, "{d:?}");
    // Armed once, centred after the disarm, and the commands recorded.
    assert!(records.iter().any(|r| r.record == ControlRecord::Armed));
    assert!(matches!(
        records.last().unwrap().record,
        ControlRecord::Centred
    ));
    let commands: usize = records
        .iter()
        .map(|r| match &r.record {
            ControlRecord::Commands { sample_t_s, .. } => sample_t_s.len(),
            _ => 0,
        })
        .sum();
    assert!(commands >= min_commands, "{commands}");
    d[0].clone()
}

fn profile() -> Profile {
    Profile::nata2_flap()
}

#[test]
fn arming_is_refused_without_a_flap_and_the_refusal_is_recorded() {
    let mut run = Run::new(&Profile::nata2(), &rate_feedback(0.0, 0.26));
    run.run_for(0.2);
    let e = run.acq.request_arm().unwrap_err().to_string();
    assert!(e.contains("flap: the source has no flap"), "{e}");
    run.acq.finish();
    let rec = Recording::open(&run.path).unwrap();
    let records = control::read(rec.procedure(CONTROL_TOPIC)).unwrap();
    assert!(records.iter().any(
        |r| matches!(&r.record, ControlRecord::ArmRefused { reason } if reason.contains("no flap"))
    ));
    assert!(matches!(records[0].record, ControlRecord::Loaded { .. }));
}

#[test]
fn the_link_going_silent_while_armed_disarms_as_stale() {
    let mut run = Run::new(&profile(), &rate_feedback(0.0, 0.26));
    run.arm_at(8.0, 0.0, 0.3);
    run.run_for(0.2);
    run.cut.set(Some(Cut::Silent));
    run.run_for(0.3);
    assert!(!run.phase().active(), "{:?}", run.phase());
    run.cut.set(None);
    let records = run.until_centred(1.0);
    let (cause, reason) = disarm(&records, 100);
    assert_eq!(cause, "link_stale");
    assert!(
        reason.starts_with("link stale: no sample for 1"),
        "{reason}"
    );
    assert!(
        run.alarms.iter().any(|a| a.contains("link stale")),
        "{:?}",
        run.alarms
    );
}

#[test]
fn the_link_reported_down_while_armed_disarms_as_lost() {
    let mut run = Run::new(&profile(), &rate_feedback(0.0, 0.26));
    run.arm_at(8.0, 0.0, 0.3);
    run.run_for(0.2);
    run.cut.set(Some(Cut::Down));
    run.run_for(0.05);
    run.cut.set(None);
    let records = run.until_centred(1.0);
    let (cause, reason) = disarm(&records, 100);
    assert_eq!(cause, "link_lost");
    assert_eq!(reason, "link lost: the rig link is down");
}

#[test]
fn saturation_held_half_a_second_disarms() {
    // A gain far too high for a 0.5 deg flap, in the 16 mm LCO at 13 m/s.
    let mut run = Run::new(&profile(), &rate_feedback(5.0, 0.5f64.to_radians()));
    run.arm_at(13.0, 0.016, 8.0);
    let t = run.run_until(3.0, |a| !a.arming_status().unwrap().phase.active());
    assert!(t.is_some(), "{:?}", run.phase());
    let records = run.until_centred(1.0);
    let (cause, reason) = disarm(&records, 100);
    assert_eq!(cause, "saturation");
    assert!(reason.starts_with("flap saturated for 0.5"), "{reason}");
}

#[test]
fn motion_beyond_the_alarm_limit_disarms() {
    // The profile's plunge alarm at 10 mm, the LCO at 13 m/s 16 mm; the law does nothing.
    let mut p = profile();
    p.limits.plunge_alarm_m = 0.010;
    let mut run = Run::new(&p, &rate_feedback(0.0, 0.26));
    run.arm_at(13.0, 0.016, 8.0);
    let records = run.until_centred(2.0);
    let (cause, reason) = disarm(&records, 10);
    assert_eq!(cause, "motion");
    assert!(
        reason.starts_with("motion beyond the alarm limits: plunge")
            && reason.ends_with("beyond the 10.0 mm limit"),
        "{reason}"
    );
}

#[test]
fn a_growing_oscillation_disarms() {
    // Above the open loop's 10.84 m/s flutter speed a law that does nothing leaves the
    // oscillation growing from a 5 mm kick (2.8 mm after its first cycles) towards the 16 mm LCO: caught growing, before the
    // 40 mm alarm limit.
    let mut run = Run::new(&profile(), &rate_feedback(0.0, 0.26));
    run.arm_at(13.0, 0.005, 0.3);
    let records = run.until_centred(8.0);
    let (cause, reason) = disarm(&records, 10);
    assert_eq!(cause, "growing_oscillation");
    // The pitch is caught first (0.66 to 1.77 deg over 4 cycles), the plunge would be next.
    assert!(
        reason.starts_with("growing pitch oscillation: 4 cycles growing from")
            || reason.starts_with("growing plunge oscillation: 4 cycles growing from"),
        "{reason}"
    );
}

#[test]
fn repeated_missed_deadlines_disarm() {
    let mut run = Run::new(&profile(), &rate_feedback(0.0, 0.26));
    run.arm_at(8.0, 0.0, 0.3);
    run.run_for(0.5);
    assert!(matches!(run.phase(), Phase::Armed { .. }));
    // Each step 3 ms late against the 1 ms deadline.
    run.step_s.set(3e-3);
    run.run_for(0.02);
    run.step_s.set(20e-6);
    let records = run.until_centred(1.0);
    let (cause, reason) = disarm(&records, 100);
    assert_eq!(cause, "deadline_misses");
    assert_eq!(reason, "5 missed deadlines within 1.0 s (limit 5)");
    assert!(run.acq.arming_status().unwrap().timing.total_misses >= 5);
}

#[test]
fn the_operator_disarms_and_the_flap_returns_at_the_rate_limit() {
    // A constant-ish demand: the plunge rate in the LCO, the flap well off centre.
    let mut run = Run::new(&profile(), &rate_feedback(0.0, 0.26));
    run.arm_at(8.0, 0.0, 0.3);
    run.run_for(0.3);
    assert!(run.acq.disarm());
    assert!(!run.acq.disarm(), "a second disarm has nothing to do");
    let records = run.until_centred(1.0);
    assert_eq!(disarm(&records, 100).0, "operator");
}

/// Over the emulator (a pseudo-terminal, the simulator's servo behind it): the link cut while
/// armed disarms the loop, and the device's watchdog (no flap command for 50 ms) centres the
/// flap: the first samples after the reconnection read it centred. The loop steps on the
/// link's reader thread (the host's real latency is the link's `loop_latency`, printed).
#[test]
fn over_the_emulator_a_cut_link_while_armed_leaves_the_flap_centred_by_the_device_watchdog() {
    use flutterlab::rig::emulator::EmulatorConfig;
    use std::time::Duration;

    const RES: f64 = 1.5339807878856412e-3;
    let p = profile();
    let cfg = EmulatorConfig {
        disconnect_after: Some(Duration::from_millis(4000)),
        disconnect_for: Duration::from_millis(500),
        ..EmulatorConfig::default()
    };
    let file = ControllerFile::parse(&rate_feedback(0.2, 10f64.to_radians())).unwrap();
    let mut run = Emulated::start(&p, cfg, file.build_loop().unwrap(), "arming");
    // The wind on and a kick: the LCO; then armed.
    run.acq
        .apply(Control::SetSpeed(13.0))
        .expect("the device sets the speed");
    run.acq
        .apply(Control::Kick {
            axis: Axis::Plunge,
            size: 0.012,
        })
        .expect("the device kicks");
    run.poll_until(Duration::from_millis(2500));
    run.acq
        .request_arm()
        .expect("the preconditions hold over the link");
    let mut max_cmd: f64 = 0.0;
    let mut cut_at = None;
    while run.elapsed() < Duration::from_secs(30) {
        run.poll();
        let st = run.acq.arming_status().unwrap();
        if matches!(st.phase, Phase::Armed { .. }) {
            max_cmd = max_cmd.max(st.command_rad.abs());
        }
        if cut_at.is_none() && st.last_disarm.is_some() {
            cut_at = Some(run.samples.len());
        }
        let reconnected = run.acq.link_stats().is_some_and(|l| l.reconnects > 0);
        if cut_at.is_some() && reconnected && run.samples.len() > cut_at.unwrap() + 200 {
            break;
        }
    }
    let st = run.acq.arming_status().unwrap();
    let (_, reason) = st.last_disarm.clone().expect("disarmed by the cut");
    let cause = run
        .acq
        .with_arming(|a| a.last_disarm().unwrap().1.code())
        .unwrap();
    assert!(
        cause == "link_lost" || cause == "link_stale",
        "{cause}: {reason}"
    );
    assert!(
        max_cmd > 1f64.to_radians(),
        "the flap was driven: {max_cmd} rad"
    );
    assert_eq!(st.phase, Phase::Disarmed);
    // After the reconnection: the flap read centred (the device's watchdog).
    let after = &run.samples[cut_at.unwrap()..];
    let tail = &after[after.len() - 100..];
    assert!(
        tail.iter()
            .all(|s| s.get(flutterlab::sim::Channel::Flap).abs() < 2.0 * RES),
        "the flap is not centred after the cut"
    );
    let latency = run.acq.link_stats().unwrap().loop_latency;
    eprintln!(
        "host loop latency over the emulator's pty (frame arrival to command written): mean \
         {:.0} us, p99 {:.0} us, max {:.0} us over {} commands; disarmed: {reason}",
        latency.mean_us, latency.p99_us, latency.max_us, latency.count
    );
    let report = run.finish();
    assert!(report.watchdog_trips >= 1, "{report:?}");
}

/// `control design`'s rehearsal (session::control_rehearsal) says what the armed loop will do:
/// the default LQR design at 12 m/s (r = 100), armed in the LCO a 10 mm kick leads to, holds
/// the flap at its limit beyond the 0.5 s hold, and the console's loop disarms on saturation;
/// the r = 1000 design `control design` suggests instead stays armed and stills the wing.
#[test]
fn the_design_rehearsal_agrees_with_the_armed_loop_on_saturation() {
    use flutterlab::session::control_analysis::{self as ca, DesignSpec, Method};
    use flutterlab::session::control_rehearsal::rehearse;
    let p = profile();
    for (r, disarms) in [(ca::DEFAULT_R, true), (1000.0, false)] {
        let design = ca::design(
            &p,
            &DesignSpec {
                speed_m_s: 12.0,
                aero: AeroModel::new(AeroKind::Section62),
                method: Method::Lqr {
                    q: ca::DEFAULT_Q,
                    r,
                },
                gust_feedforward: false,
                loop_delay_s: ca::DEFAULT_LOOP_DELAY_S,
                sniffer_lead_s: 0.0,
                provenance: Default::default(),
            },
        )
        .unwrap();
        let h = rehearse(&p, &design.file, 12.0).unwrap();
        println!("r = {r}: {}", h.describe());
        assert_eq!(h.disarms(), disarms, "r = {r}: {h:?}");
        let mut run = Run::new(&p, &design.file.to_toml().unwrap());
        run.arm_at(12.0, 0.01, 8.0);
        run.run_for(6.0);
        let st = run.acq.arming_status().unwrap();
        if disarms {
            let (_, reason) = st.last_disarm.expect("disarmed");
            assert!(reason.starts_with("flap saturated for 0.5"), "{reason}");
        } else {
            assert!(
                matches!(st.phase, Phase::Armed { .. }),
                "r = {r}: {:?}",
                st.last_disarm
            );
            assert!(h.plunge_after_m < 0.5e-3, "{h:?}");
        }
    }
}
