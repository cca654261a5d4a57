// Unit tests of the machine (the module is `#[cfg(test)]` in mod.rs; the attribute below also
// tells tests/session_audit that what follows is not an input path).
#[cfg(test)]
use super::*;
use crate::control::{Controller, Limits, analysis::LinearLaw};

/// A law asking `gain * h + bias` (rad).
struct Gain {
    gain: f64,
    bias: f64,
}

impl Controller for Gain {
    fn demand(&mut self, m: &Measured) -> f64 {
        self.gain * m.h_m + self.bias
    }
    fn applied(&mut self, _flap_rad: f64) {}
    fn reset(&mut self) {}
    fn linear(&self) -> Option<LinearLaw> {
        None
    }
    fn kind(&self) -> &'static str {
        "test-gain"
    }
}

const RATE: f64 = 1000.0;
const LIMITS: Limits = Limits {
    deflection_rad: 0.2,
    rate_rad_s: 5.0,
};

fn machine(gain: f64, bias: f64) -> Arming {
    let lp = Loop::new(Box::new(Gain { gain, bias }), LIMITS, 1.0 / RATE).unwrap();
    Arming::new(lp, ArmingLimits::new(RATE, 0.02, 0.3))
}

/// The machine with a flap that reads the last command (a servo one sample behind), stepped
/// with the timing of a healthy loop (10 us a step).
struct Bench {
    m: Arming,
    k: u64,
    flap: f64,
    stuck: bool,
}

impl Bench {
    fn new(m: Arming) -> Bench {
        Bench {
            m,
            k: 0,
            flap: 0.0,
            stuck: false,
        }
    }

    fn step_with(&mut self, h_m: f64, alpha_rad: f64, up: bool) -> Option<f64> {
        self.k += 1;
        let input = StepInput {
            t_s: self.k as f64 / RATE,
            measured: Measured {
                h_m,
                alpha_rad,
                flap_rad: self.flap,
                ..Measured::default()
            },
            flap_rad: Some(self.flap),
            link: if up {
                LinkHealth::UP
            } else {
                LinkHealth {
                    up: false,
                    detail: "no frame for 0.5 s".into(),
                }
            },
        };
        let c = self.m.step(&input);
        self.m.record_timing(10e-6);
        if let Some(c) = c
            && !self.stuck
        {
            self.flap = c;
        }
        c
    }

    fn step(&mut self) -> Option<f64> {
        self.step_with(0.0, 0.0, true)
    }

    fn warm_up(&mut self) {
        for _ in 0..TIMING_MIN_STEPS {
            assert_eq!(self.step(), None, "disarmed: no command");
        }
    }

    fn arm(&mut self) {
        self.warm_up();
        self.m.request_arm(true, &LinkHealth::UP).expect("arms");
        for _ in 0..50 {
            self.step();
            if matches!(self.m.phase(), Phase::Armed { .. }) {
                return;
            }
        }
        panic!("not armed: {:?}", self.m.phase());
    }

    fn cause(&self) -> String {
        self.m.last_disarm().expect("disarmed").1.code().to_string()
    }
}

fn disarms(records: &[(f64, ControlRecord)]) -> Vec<(String, String)> {
    records
        .iter()
        .filter_map(|(_, r)| match r {
            ControlRecord::Disarm { cause, reason } => Some((cause.clone(), reason.clone())),
            _ => None,
        })
        .collect()
}

#[test]
fn arming_is_refused_naming_each_precondition_that_fails() {
    let mut b = Bench::new(machine(0.0, 0.0));
    // No timing measured yet, and no flap.
    let e =
        b.m.request_arm(false, &LinkHealth::UP)
            .unwrap_err()
            .to_string();
    assert!(e.contains("flap: the source has no flap"), "{e}");
    assert!(e.contains("timing: 0 steps measured (at least 50)"), "{e}");
    b.warm_up();
    // The flap off centre by 1 deg.
    b.flap = 1f64.to_radians();
    b.step();
    let e =
        b.m.request_arm(true, &LinkHealth::UP)
            .unwrap_err()
            .to_string();
    assert!(
        e.contains("centred: reads +1.00 deg (within 0.50 deg)"),
        "{e}"
    );
    assert!(!e.contains("timing"), "{e}");
    assert_eq!(b.m.phase(), &Phase::Disarmed);
    let recs = b.m.take_records(true);
    assert!(recs.iter().any(
        |(_, r)| matches!(r, ControlRecord::ArmRefused { reason } if reason.contains("centred"))
    ));
}

#[test]
fn arm_checks_the_flap_out_and_back_then_drives_it_and_the_operator_disarms_at_the_rate_limit() {
    let mut b = Bench::new(machine(0.0, 0.1));
    b.arm();
    // The check went out to the probe and came back.
    let recs = b.m.take_records(true);
    let sent: Vec<f64> = recs
        .iter()
        .filter_map(|(_, r)| match r {
            ControlRecord::Commands { flap_rad, .. } => Some(flap_rad.clone()),
            _ => None,
        })
        .flatten()
        .collect();
    let peak = sent.iter().copied().fold(0.0, f64::max);
    // Out at the rate limit until the flap read half the probe, never beyond the probe.
    assert!((0.5 * PROBE_RAD..=PROBE_RAD).contains(&peak), "{peak}");
    assert_eq!(*sent.last().unwrap(), 0.0);
    assert!(recs.iter().any(|(_, r)| *r == ControlRecord::Armed));
    // Armed: the law's 0.1 rad, reached at 5 rad/s = 5 mrad a step: 20 steps.
    for _ in 0..30 {
        b.step();
    }
    assert!((b.m.status().command_rad - 0.1).abs() < 1e-12);
    assert!(!b.m.status().saturated);
    // The operator disarms: back to centre at the rate limit, 20 steps, then disarmed.
    assert!(b.m.disarm(DisarmCause::Operator));
    let mut n = 0;
    while b.m.phase().active() {
        let c = b.step().unwrap();
        n += 1;
        assert!((0.0..0.1).contains(&c));
    }
    assert_eq!(n, 20);
    assert_eq!(b.step(), None);
    let recs = b.m.take_records(true);
    assert_eq!(
        disarms(&recs),
        vec![("operator".into(), "disarmed by the operator".into())]
    );
    assert!(matches!(recs.last().unwrap().1, ControlRecord::Centred));
    // Disarming a disarmed loop does nothing, and says so.
    assert!(!b.m.disarm(DisarmCause::Operator));
}

#[test]
fn a_stuck_flap_fails_the_check() {
    let mut b = Bench::new(machine(0.0, 0.0));
    b.warm_up();
    b.stuck = true;
    b.m.request_arm(true, &LinkHealth::UP).unwrap();
    for _ in 0..400 {
        b.step();
    }
    assert_eq!(b.m.phase(), &Phase::Disarmed);
    assert_eq!(b.cause(), "check_failed");
    let reason = b.m.status().last_disarm.unwrap().1;
    assert!(
        reason.contains("the flap reads +0.00 deg 0.25 s after a 1.0 deg command"),
        "{reason}"
    );
    assert_eq!(b.m.status().arms, 0);
}

#[test]
fn saturation_held_longer_than_half_a_second_disarms() {
    // 0.5 rad asked, 0.2 rad allowed.
    let mut b = Bench::new(machine(0.0, 0.5));
    b.arm();
    let t_armed = b.k;
    while matches!(b.m.phase(), Phase::Armed { .. }) {
        b.step();
        assert!(b.k - t_armed < 2000);
    }
    assert_eq!(b.cause(), "saturation");
    // Saturated from the first armed step (the rate limit), disarmed 0.5 s later.
    let held = (b.k - t_armed) as f64 / RATE;
    assert!((held - 0.501).abs() < 2.5e-3, "{held}");
    let reason = b.m.status().last_disarm.unwrap().1;
    assert_eq!(reason, "flap saturated for 0.50 s (limit 0.50 s)");
}

#[test]
fn motion_beyond_the_alarm_limits_disarms() {
    let mut b = Bench::new(machine(1.0, 0.0));
    b.arm();
    b.step_with(0.019, 0.0, true);
    assert!(matches!(b.m.phase(), Phase::Armed { .. }));
    b.step_with(0.021, 0.0, true);
    assert!(!matches!(b.m.phase(), Phase::Armed { .. }));
    assert_eq!(b.cause(), "motion");
    assert_eq!(
        b.m.status().last_disarm.unwrap().1,
        "motion beyond the alarm limits: plunge 21.0 mm beyond the 20.0 mm limit"
    );
}

#[test]
fn a_growing_oscillation_disarms_and_a_decaying_one_does_not() {
    let w = std::f64::consts::TAU * 5.0;
    for (growth_per_s, disarmed) in [(0.5, true), (-0.5, false)] {
        let mut b = Bench::new(machine(0.0, 0.0));
        b.arm();
        let k0 = b.k;
        for _ in 0..3000 {
            let t = (b.k - k0) as f64 / RATE;
            let h = 2e-3 * (growth_per_s * t).exp() * (w * t).sin();
            b.step_with(h, 0.0, true);
            if !b.m.phase().active() {
                break;
            }
        }
        assert_eq!(b.m.last_disarm().is_some(), disarmed, "{growth_per_s}");
        if disarmed {
            assert_eq!(b.cause(), "growing_oscillation");
            let r = b.m.status().last_disarm.unwrap().1;
            assert!(
                r.starts_with("growing plunge oscillation: 4 cycles growing from"),
                "{r}"
            );
        }
    }
}

#[test]
fn repeated_missed_deadlines_disarm_and_a_single_one_does_not() {
    let mut b = Bench::new(machine(0.0, 0.0));
    b.arm();
    for k in 0..MISS_LIMIT {
        b.step();
        // One step late: 3 ms against the 1 ms deadline.
        b.m.record_timing(3e-3);
        b.step();
        let armed = matches!(b.m.phase(), Phase::Armed { .. });
        assert_eq!(armed, k + 1 < MISS_LIMIT, "after {} misses", k + 1);
    }
    assert_eq!(b.cause(), "deadline_misses");
    assert_eq!(
        b.m.status().last_disarm.unwrap().1,
        "5 missed deadlines within 1.0 s (limit 5)"
    );
    assert_eq!(b.m.status().timing.total_misses, 5);
}

#[test]
fn the_link_lost_or_stale_disarms() {
    let mut b = Bench::new(machine(0.0, 0.1));
    b.arm();
    for _ in 0..30 {
        b.step();
    }
    b.step_with(0.0, 0.0, false);
    assert_eq!(b.cause(), "link_lost");
    assert_eq!(
        b.m.status().last_disarm.unwrap().1,
        "link lost: no frame for 0.5 s"
    );

    let mut b = Bench::new(machine(0.0, 0.1));
    b.arm();
    for _ in 0..30 {
        b.step();
    }
    // 50 ms without a sample: not yet.
    assert_eq!(b.m.idle(0.05, 0.05), None);
    assert!(matches!(b.m.phase(), Phase::Armed { .. }));
    // 120 ms: stale; the flap ramps to centre on console time (5 rad/s for 10 ms: 0.05 rad).
    let c = b.m.idle(0.12, 0.01).unwrap();
    assert!((c - 0.05).abs() < 1e-12, "{c}");
    assert_eq!(b.cause(), "link_stale");
    assert_eq!(b.m.idle(0.13, 0.01), Some(0.0));
    assert_eq!(b.m.phase(), &Phase::Disarmed);
    assert_eq!(
        b.m.status().last_disarm.unwrap().1,
        "link stale: no sample for 120 ms (limit 100 ms)"
    );
}
