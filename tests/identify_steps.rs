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
