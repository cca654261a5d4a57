//! The identification procedure step by step on the simulator, driven as the operator would:
//! preconditions that hold a step back, refused maneuvers with their reasons, redo and skip,
//! and the messages it leaves for the recording.

use flutterlab::model::{AeroKind, AeroModel, Axis, ModelConfig, Profile};
use flutterlab::session::identify::{self as id, Identification, Input, Phase, Step};
use flutterlab::session::{Acquisition, Control, SimSource};

struct Rig {
    acq: Acquisition,
    id: Identification,
    t: f64,
    messages: Vec<serde_json::Value>,
}

impl Rig {
    fn new() -> Rig {
        let p = Profile::nata2();
        let model = ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62));
        let acq = Acquisition::new(Box::new(SimSource::new(&p, model).with_seed(7)));
        Rig {
            id: Identification::new(&p, 1000.0),
            acq,
            t: 0.0,
            messages: Vec::new(),
        }
    }

    fn run(&mut self, secs: f64) {
        let end = self.t + secs;
        while self.t < end {
            self.t += 0.01;
            let mut v = Vec::new();
            self.acq.poll(self.t, |s| v.push(*s));
            let cond = id::conditions(&self.acq.status());
            for s in &v {
                self.id.push(s, cond);
            }
            self.messages.extend(self.id.take_messages());
        }
    }

    fn apply(&mut self, c: Control) {
        self.acq.apply(c).expect("the simulator takes it");
    }

    fn checks(&self) -> String {
        self.id
            .checks()
            .iter()
            .map(|c| format!("{}{}", if c.ok { "+" } else { "-" }, c.what))
            .collect::<Vec<_>>()
            .join("; ")
    }

    fn refused(&self) -> String {
        match self.id.phase() {
            Phase::Refused { reason } => reason.clone(),
            p => panic!("not refused but {p:?}; progress {:?}", self.id.progress()),
        }
    }

    /// Skips to `step`.
    fn skip_to(&mut self, step: Step) {
        while self.id.step() != step {
            self.id.input(Input::Skip).unwrap();
        }
    }
}

#[test]
fn a_lock_not_engaged_holds_the_step_and_is_named() {
    let mut r = Rig::new();
    r.run(3.0);
    assert_eq!(*r.id.phase(), Phase::Checking);
    let c = r.checks();
    assert!(c.contains("-pitch lock not engaged: lock pitch"), "{c}");
    assert!(
        c.contains("+plunge free") && c.contains("+tunnel off"),
        "{c}"
    );
    r.apply(Control::Lock {
        axis: Axis::Pitch,
        locked: true,
    });
    r.run(0.1);
    assert!(
        matches!(r.id.phase(), Phase::Taring { .. }),
        "{:?}",
        r.id.phase()
    );
    r.run(2.1);
    assert_eq!(*r.id.phase(), Phase::Collecting);
    assert!(r.messages.iter().any(|m| m["kind"] == "tare"));
    // Releasing the lock mid-step refuses the step, named.
    r.apply(Control::Lock {
        axis: Axis::Pitch,
        locked: false,
    });
    r.run(0.1);
    assert!(
        r.refused().contains("pitch lock was released"),
        "{}",
        r.refused()
    );
    // Redo starts the step over from its checks.
    r.id.input(Input::Redo).unwrap();
    assert_eq!(*r.id.phase(), Phase::Checking);
    assert_eq!(r.id.step(), Step::PlungeInertia);
}

#[test]
fn the_tunnel_on_refuses_a_wind_off_maneuver() {
    let mut r = Rig::new();
    r.apply(Control::Lock {
        axis: Axis::Pitch,
        locked: true,
    });
    r.run(3.2);
    assert_eq!(*r.id.phase(), Phase::Collecting);
    r.apply(Control::SetSpeed(8.0));
    r.run(0.2);
    assert!(r.refused().starts_with("tunnel on"), "{}", r.refused());
    let m = r.messages.iter().find(|m| m["kind"] == "refused").unwrap();
    assert_eq!(m["step"], "plunge_inertia");
    // Back at the checks the tunnel is named until it is off.
    r.id.input(Input::Redo).unwrap();
    r.run(0.2);
    assert!(
        r.checks().contains("-tunnel on: pitot reads"),
        "{}",
        r.checks()
    );
}

#[test]
fn a_pitch_decay_released_too_far_is_refused_with_the_reason() {
    let mut r = Rig::new();
    r.skip_to(Step::PitchDecay);
    r.apply(Control::Lock {
        axis: Axis::Plunge,
        locked: true,
    });
    r.run(3.2);
    assert_eq!(*r.id.phase(), Phase::Collecting, "{}", r.checks());
    r.apply(Control::Hold {
        axis: Axis::Pitch,
        target: 0.1,
    });
    r.run(2.0);
    r.apply(Control::Release);
    r.run(25.0);
    let why = r.refused();
    assert!(
        why.starts_with("too large") && why.contains("0.100 rad"),
        "{why}"
    );
    // One range everywhere: the instructions, this refusal and the CLI's (analysis::identify).
    assert!(
        why.contains(", beyond the 0.09 rad this step takes; twist it to 0.03-0.05 rad"),
        "{why}"
    );
    let rr = Step::PitchDecay.release_range().unwrap();
    assert_eq!(
        (rr.asked, rr.max),
        (
            flutterlab::analysis::identify::PITCH_DECAY_RELEASE_RAD,
            flutterlab::analysis::identify::PITCH_DECAY_RELEASE_MAX_RAD
        )
    );
    assert!(
        Step::PitchDecay
            .instructions()
            .iter()
            .any(|l| l.contains(&format!("Twist to {} ", rr.describe(Axis::Pitch)))),
        "{:?}",
        Step::PitchDecay.instructions()
    );
    // Without a static pitch step the decay would use the profile's cam: skipped steps warn.
    assert!(
        r.id.warnings()
            .iter()
            .any(|w| w.contains("pitch_static skipped"))
    );
}

#[test]
fn holds_from_one_side_only_are_not_enough_and_fit_now_says_why() {
    let mut r = Rig::new();
    r.skip_to(Step::PlungeStatic);
    r.apply(Control::Lock {
        axis: Axis::Pitch,
        locked: true,
    });
    r.run(3.2);
    for mm in [3.0, 6.0, 9.0] {
        r.apply(Control::Hold {
            axis: Axis::Plunge,
            target: mm * 1e-3,
        });
        r.run(2.0);
    }
    r.run(0.6);
    let progress = r.id.progress().join(" | ");
    assert!(
        progress.contains("holds captured: 3 (3 reached moving down, 0 moving up)"),
        "{progress}"
    );
    assert!(progress.contains("still too short"), "{progress}");
    let holds = r.messages.iter().filter(|m| m["kind"] == "hold").count();
    assert_eq!(holds, 3);
    r.id.input(Input::FitNow).unwrap();
    assert!(r.refused().contains("6 needed"), "{}", r.refused());
}

#[test]
fn inputs_that_do_not_apply_say_so() {
    let mut r = Rig::new();
    assert!(
        r.id.input(Input::Accept)
            .unwrap_err()
            .to_string()
            .contains("no result")
    );
    assert!(r.id.input(Input::FitNow).is_err());
    r.skip_to(Step::PlungeMass);
    assert_eq!(*r.id.phase(), Phase::Typing);
    let e =
        r.id.input(Input::Mass {
            kg: 2.0,
            uncertainty_kg: 0.01,
        })
        .unwrap_err();
    assert!(e.to_string().contains("includes the wing"), "{e}");
    let e =
        r.id.input(Input::Mass {
            kg: f64::NAN,
            uncertainty_kg: 0.01,
        })
        .unwrap_err();
    assert!(e.to_string().contains("positive"), "{e}");
    r.id.input(Input::Mass {
        kg: 10.3,
        uncertainty_kg: 0.01,
    })
    .unwrap();
    assert_eq!(*r.id.phase(), Phase::Result);
    r.id.input(Input::Accept).unwrap();
    assert_eq!(*r.id.phase(), Phase::Summary);
    let v = r.id.identified();
    assert_eq!(v.len(), 1);
    assert_eq!(v[0].key, "inertia.m_h_kg");
    assert!(r.messages.iter().chain(r.id.take_messages().iter()).count() > 0);
}

impl Rig {
    /// Locks `locked`, frees the other axis and waits until the step records.
    fn start(&mut self, locked: Axis) {
        let free = match locked {
            Axis::Plunge => Axis::Pitch,
            Axis::Pitch => Axis::Plunge,
        };
        self.apply(Control::Lock {
            axis: free,
            locked: false,
        });
        self.apply(Control::Lock {
            axis: locked,
            locked: true,
        });
        self.run(3.2);
        assert_eq!(*self.id.phase(), Phase::Collecting, "{}", self.checks());
    }

    /// Holds `axis` at `x` for `hold_s`, lets go and lets it ring for `ring_s`.
    fn release(&mut self, axis: Axis, x: f64, hold_s: f64, ring_s: f64) {
        self.apply(Control::Hold { axis, target: x });
        self.run(hold_s);
        self.apply(Control::Release);
        self.run(ring_s);
    }

    /// The alarms of the source (a trip) go to the procedure, as the console does.
    fn run_with_alarms(&mut self, secs: f64) {
        let end = self.t + secs;
        while self.t < end {
            self.run(0.01);
            for n in self.acq.take_notices() {
                if let flutterlab::session::acquisition::Notice::Alarm { message, .. } = n {
                    self.id.alarm(&message);
                }
            }
        }
    }

    fn progress(&self) -> String {
        self.id.progress().join(" | ")
    }

    /// Runs until the step has its result (at most `max_s`).
    fn until_result(&mut self, max_s: f64) {
        let end = self.t + max_s;
        while *self.id.phase() == Phase::Collecting && self.t < end {
            self.run(0.1);
        }
        assert_eq!(
            *self.id.phase(),
            Phase::Result,
            "progress {}",
            self.progress()
        );
    }
}

/// Every "value +- uncertainty" of a line: the uncertainty with two significant digits, the
/// value to the same decimal place.
fn assert_digits_follow_the_uncertainty(line: &str) {
    let Some((left, right)) = line.split_once(" +- ") else {
        return;
    };
    let value = left.rsplit(' ').next().unwrap();
    let sd = right.split(' ').next().unwrap();
    if value.contains('e') || sd.contains('e') {
        return;
    }
    let digits: String = sd.chars().filter(|c| c.is_ascii_digit()).collect();
    let significant = digits.trim_start_matches('0');
    assert!(
        significant.len() == 2
            || (!sd.contains('.') && significant.trim_end_matches('0').len() <= 2),
        "{line}: {sd} has not two significant digits"
    );
    let decimals = |s: &str| s.split_once('.').map_or(0, |(_, d)| d.len());
    assert_eq!(decimals(value), decimals(sd), "{line}");
}

#[test]
fn a_static_pitch_series_out_to_0_2_rad_is_taken() {
    // Issue 21: holds to 0.2 rad, read 0.19997 through the encoder, were refused by a
    // requirement of 0.2 rad exactly.
    let mut r = Rig::new();
    r.skip_to(Step::PitchStatic);
    r.start(Axis::Plunge);
    for sign in [1.0, -1.0] {
        for a in [0.01, 0.02, 0.03, 0.04, 0.05, 0.1, 0.15, 0.2] {
            r.apply(Control::Hold {
                axis: Axis::Pitch,
                target: sign * a,
            });
            r.run(2.0);
        }
    }
    r.apply(Control::Release);
    r.until_result(30.0);
    let Some(id::StepResult::PitchStatic(f)) = r.id.result(Step::PitchStatic) else {
        panic!("no static pitch result")
    };
    let reach = f.holds.iter().map(|h| h.x).fold(0.0, f64::max);
    assert!(reach < 0.2 && reach > 0.199, "furthest hold {reach}");
    assert_eq!(f.holds.len(), 16);
}

#[test]
fn a_pitch_decay_without_its_static_step_says_so_in_its_result() {
    let mut r = Rig::new();
    r.skip_to(Step::PitchDecay);
    r.start(Axis::Plunge);
    r.release(Axis::Pitch, 0.05, 2.0, 12.0);
    r.release(Axis::Pitch, -0.045, 2.0, 1.0);
    r.until_result(20.0);
    let lines = r.id.result_lines(Step::PitchDecay);
    assert!(
        lines[0].starts_with("NOTE: no static pitch result (step 4)")
            && lines[0].contains("the profile's cam"),
        "{lines:?}"
    );
    // What each I_a is.
    assert!(
        lines
            .iter()
            .any(|l| l.starts_with("I_a [kg m^2] = ") && l.contains("(taken: ")),
        "{lines:?}"
    );
    assert!(
        lines
            .iter()
            .any(|l| l.starts_with("cross-check, not taken:")),
        "{lines:?}"
    );
    let m = r.messages.iter().rfind(|m| m["kind"] == "result").unwrap();
    assert!(m["note"].as_str().unwrap().contains("profile's cam"), "{m}");
    for l in &lines {
        assert_digits_follow_the_uncertainty(l);
    }
}

#[test]
fn a_pitch_inertia_release_beyond_its_range_is_refused() {
    // Issue 21: held at 0.30 rad (the guide asks 0.1-0.15) and let go, step 2 offered I_w.
    let mut r = Rig::new();
    r.skip_to(Step::PitchInertia);
    r.start(Axis::Plunge);
    r.release(Axis::Pitch, 0.30, 2.0, 8.0);
    let why = r.refused();
    // Released from 0.30 rad, the wing swings to its stop (-0.42 rad): either is named.
    assert!(
        why.starts_with("too large: ")
            && (why.contains("released from 0.300 rad") || why.contains("swung to -0.4"))
            && why.contains(", beyond the 0.2 rad this step takes; twist it to 0.1-0.15 rad"),
        "{why}"
    );
    assert!(r.id.result(Step::PitchInertia).is_none());
}

#[test]
fn a_trip_during_a_step_refuses_it() {
    // Issue 21: held at 0.30 rad and let go, the simulated rig tripped at its stop.
    let mut r = Rig::new();
    r.skip_to(Step::PitchInertia);
    r.start(Axis::Plunge);
    r.apply(Control::Hold {
        axis: Axis::Pitch,
        target: 0.30,
    });
    r.run(2.0);
    r.apply(Control::Release);
    r.run_with_alarms(3.0);
    let why = r.refused();
    assert!(
        why.starts_with("the rig tripped during the step: simulated rig tripped")
            && why.contains("this step asks 0.1-0.15 rad"),
        "{why}"
    );
}

#[test]
fn twice_one_nose_down_takes_both_releases_and_says_what_it_waits_for() {
    // Issue 21: the step ended by itself after the first release had rung down.
    let mut r = Rig::new();
    r.skip_to(Step::PitchInertia);
    r.start(Axis::Plunge);
    r.release(Axis::Pitch, 0.12, 2.0, 1.0);
    let ringing = r.progress();
    assert!(
        ringing.contains("let the wing ring down and come to rest, then a release nose down"),
        "{ringing}"
    );
    r.run(14.0);
    assert_eq!(*r.id.phase(), Phase::Collecting, "{}", r.progress());
    let p = r.progress();
    assert!(
        p.contains("still to do: a release nose down (0.1-0.15 rad)"),
        "{p}"
    );
    r.release(Axis::Pitch, -0.1, 2.0, 1.0);
    r.until_result(20.0);
    let Some(id::StepResult::PitchInertia(f)) = r.id.result(Step::PitchInertia) else {
        panic!("no result")
    };
    assert_eq!(f.motions, 2, "both releases in the fit");
    for l in r.id.result_lines(Step::PitchInertia) {
        assert_digits_follow_the_uncertainty(&l);
    }
}

#[test]
fn a_wing_held_before_its_release_is_said_where_it_is() {
    // Issue 21: "largest extremum 0.00 mm" while the wing was held at 12 mm.
    let mut r = Rig::new();
    r.start(Axis::Pitch);
    r.apply(Control::Hold {
        axis: Axis::Plunge,
        target: 12e-3,
    });
    r.run(2.0);
    let p = r.progress();
    assert!(
        p.contains("no release yet; the wing is at 12.0 mm") && !p.contains("0.00 mm"),
        "{p}"
    );
    assert!(p.contains("a release down (10-15 mm)"), "{p}");
}

#[test]
fn the_plunge_mass_is_cross_checked_with_the_plunge_decay() {
    // Issue 21: `9,9` was taken as 99 kg though step 6 had just printed m_h = 10.21 kg.
    let mut r = Rig::new();
    r.skip_to(Step::PlungeDecay);
    r.start(Axis::Pitch);
    r.release(Axis::Plunge, 18e-3, 2.0, 10.0);
    r.release(Axis::Plunge, -15e-3, 2.0, 1.0);
    r.until_result(20.0);
    let Some(id::StepResult::PlungeDecay(f)) = r.id.result(Step::PlungeDecay) else {
        panic!("no result")
    };
    let m_f = f.m_h_from_frequency;
    r.id.input(Input::Accept).unwrap();
    assert_eq!(*r.id.phase(), Phase::Typing);
    let e =
        r.id.input(Input::Mass {
            kg: 99.0,
            uncertainty_kg: 0.005,
        })
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("plunge mass 99 kg refused: step 6 gave m_h = ")
            && e.contains(&format!("{m_f:.2} kg"))
            && e.contains("more than the 20 %"),
        "{e}"
    );
    assert_eq!(*r.id.phase(), Phase::Typing);
    // 10 % off: taken, with a warning in the result.
    r.id.input(Input::Mass {
        kg: m_f * 1.1,
        uncertainty_kg: 0.005,
    })
    .unwrap();
    let lines = r.id.result_lines(Step::PlungeMass);
    assert!(lines[0].starts_with("NOTE: step 6 gave m_h"), "{lines:?}");
    assert!(
        r.id.warnings()
            .iter()
            .any(|w| w.starts_with("plunge mass:"))
    );
    // Within 5 %: taken, nothing said.
    r.id.input(Input::Redo).unwrap();
    r.id.input(Input::Mass {
        kg: m_f * 1.02,
        uncertainty_kg: 0.005,
    })
    .unwrap();
    assert!(r.id.note(Step::PlungeMass).is_none());
}

#[test]
fn a_wing_moved_by_hand_before_it_came_to_rest_is_not_fitted_as_free_motion() {
    // Issue 21: the second release started while the first still rang down got "noisy: the
    // load follows the acceleration poorly (residual 91 %)" though only pitch had moved: the
    // hand-driven stretch went into the fit.
    let mut r = Rig::new();
    r.skip_to(Step::PitchInertia);
    r.start(Axis::Plunge);
    r.release(Axis::Pitch, 0.12, 2.0, 1.0);
    // Still ringing: the hand takes the wing to -0.1 rad, holds it and lets go.
    r.release(Axis::Pitch, -0.1, 2.0, 1.0);
    let end = r.t + 25.0;
    while *r.id.phase() == Phase::Collecting && r.t < end {
        r.run(0.1);
    }
    // The hand-driven stretch is left out and both free ring-downs are fitted.
    assert_eq!(*r.id.phase(), Phase::Result, "progress {}", r.progress());
    let Some(id::StepResult::PitchInertia(f)) = r.id.result(Step::PitchInertia) else {
        panic!("no result")
    };
    assert_eq!(f.motions, 2, "both free ring-downs in the fit");
    assert!(f.resid_frac < 0.2, "{}", f.resid_frac);
    let i_w = f.inertia.value;
    let truth = Profile::nata2().inertia.i_w_kg_m2;
    assert!(
        (i_w - truth).abs() < 0.02 * truth,
        "I_w {i_w} against the simulator's {truth}"
    );
}
