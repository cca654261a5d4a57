//! The operator's hand holding the plunge (PHYSICS.md section 4.2 item 3, "displace and hold",
//! on the default profile profiles/nata2.toml: k_h 2641.8 N/m, F_d 2.0 N). Wind off, pitch
//! locked. With Coulomb damping the hand pushes the carriage through the bearing friction and
//! keeps pushing as it stops, so a hold keeps the friction of the last motion: the balance reads
//! `F_y = k_h*h + F_d` for a hold reached moving down (+h), `k_h*h - F_d` for one reached moving
//! up. With viscous damping there is no friction at rest and a hold reads `k_h*h`.

use flutterlab::model::{AeroKind, AeroModel, ModelConfig, PitchStiffness, PlungeDamping, Profile};
use flutterlab::sim::{Hand, RigSim, Truth};

fn model(damping: PlungeDamping) -> ModelConfig {
    ModelConfig {
        aero: AeroModel::new(AeroKind::Section62),
        stiffness: PitchStiffness::Cam,
        damping,
        gust: flutterlab::model::GustModel::QuasiSteady,
    }
}

/// The rig wind off with the pitch locked.
fn rig(damping: PlungeDamping) -> RigSim {
    let mut rig = RigSim::new(&Profile::nata2(), model(damping));
    rig.lock_pitch(true);
    rig
}

/// k_h, N/m, and F_d, N, of the default profile.
fn k_and_fd() -> (f64, f64) {
    let p = Profile::nata2();
    (p.stiffness.k_h_n_m, p.damping.coulomb_f_d_n)
}

/// Holds the plunge at `target_m` and runs 1 s (the move takes 0.5 s); every sample from the
/// arrival on must read `F_y = k_h*h + friction_n` with the hand supplying it all (wind off, pitch
/// locked, static: the hand's load is the balance load). Returns the last sample.
fn hold(rig: &mut RigSim, target_m: f64, friction_n: f64) -> Truth {
    let k = k_and_fd().0;
    let expect = k * target_m + friction_n;
    rig.set_hand(Hand::HoldPlunge { target_m }).unwrap();
    let t0 = rig.truth().t_s;
    let mut held = 0;
    rig.run(1.0, |t| {
        if t.t_s - t0 >= 0.5 - 1e-9 {
            held += 1;
            assert_eq!(t.h_m, target_m, "{t:?}");
            assert_eq!(t.hd_m_s, 0.0, "{t:?}");
            assert!(
                (t.fy_n - expect).abs() < 1e-6,
                "hold at {target_m} m: F_y {} N, expected {expect} N",
                t.fy_n
            );
            assert!(
                (t.hand_force_n - expect).abs() < 1e-6,
                "hold at {target_m} m: hand {} N, expected {expect} N",
                t.hand_force_n
            );
            assert!(!t.sticking);
        }
    });
    assert!(held >= 500, "{held} samples held");
    rig.truth()
}

#[test]
fn coulomb_plunge_hold_keeps_the_friction_of_the_last_motion() {
    let (k, f_d) = k_and_fd();
    assert_eq!((k, f_d), (2641.8, 2.0));
    let mut rig = rig(PlungeDamping::Coulomb);
    // +5 mm reached from 0, moving down: F_y = 13.209 + 2 N.
    let t = hold(&mut rig, 0.005, f_d);
    assert!((t.fy_n - (2641.8 * 0.005 + 2.0)).abs() < 1e-6, "{t:?}");
    // +3 mm from +5 mm, moving up: F_y = 7.9254 - 2 N.
    let t = hold(&mut rig, 0.003, -f_d);
    assert!((t.fy_n - (2641.8 * 0.003 - 2.0)).abs() < 1e-6, "{t:?}");
    // The same target again: the wing does not move, the friction stays, also while the
    // (empty) move runs.
    let before = rig.truth().fy_n;
    rig.set_hand(Hand::HoldPlunge { target_m: 0.003 }).unwrap();
    rig.run(1.0, |t| {
        assert_eq!(t.h_m, 0.003);
        assert!((t.fy_n - before).abs() < 1e-6, "{t:?}");
    });
    hold(&mut rig, 0.003, -f_d);
    // -4 mm from +3 mm, moving up, across zero: F_y = -10.5672 - 2 N.
    hold(&mut rig, -0.004, -f_d);
    // -1 mm from -4 mm, moving down: the friction's sign follows the motion, not the side.
    hold(&mut rig, -0.001, f_d);
}

#[test]
fn viscous_plunge_hold_reads_the_spring_alone() {
    let mut rig = rig(PlungeDamping::Viscous);
    for target in [0.005, 0.003, 0.003, -0.004, -0.001] {
        hold(&mut rig, target, 0.0);
    }
}

#[test]
fn a_hold_reached_by_overshooting_keeps_the_friction_of_the_way_back() {
    // Redirected halfway through a move down from 0 to 10 mm (at 5 mm, moving down at
    // 37.5 mm/s), the hand carries on past the new target of 8 mm and comes back up to it: the
    // last motion is up, so the hold keeps the friction of a move up.
    let f_d = k_and_fd().1;
    let mut rig = rig(PlungeDamping::Coulomb);
    rig.set_hand(Hand::HoldPlunge { target_m: 0.010 }).unwrap();
    rig.run(0.25, |_| {});
    let t = rig.truth();
    assert!((t.h_m - 0.005).abs() < 1e-12 && t.hd_m_s > 0.03, "{t:?}");
    rig.set_hand(Hand::HoldPlunge { target_m: 0.008 }).unwrap();
    let mut path = Vec::new();
    rig.run(0.5, |t| path.push(t.h_m));
    let top = path.iter().cloned().fold(f64::MIN, f64::max);
    assert!(top > 0.0085, "no overshoot: top {top} m");
    assert!(
        path[path.len() - 3] > path[path.len() - 2],
        "not coming back up"
    );
    assert_eq!(*path.last().unwrap(), 0.008);
    hold(&mut rig, 0.008, -f_d);
}

#[test]
fn released_from_a_hold_the_plunge_decays_as_with_coulomb_friction() {
    // PHYSICS.md section 4.2 item 6: peaks of the same sign one cycle apart drop by
    // dy = 4*F_d/k_h (3.028 mm), whatever friction the hold kept.
    let (k, f_d) = k_and_fd();
    let dy = 4.0 * f_d / k;
    for via in [0.0, 0.015] {
        let mut rig = rig(PlungeDamping::Coulomb);
        if via != 0.0 {
            // Reached moving up this time.
            rig.set_hand(Hand::HoldPlunge { target_m: via }).unwrap();
            rig.run(1.0, |_| {});
        }
        let friction = if via == 0.0 { f_d } else { -f_d };
        hold(&mut rig, 0.010, friction);
        rig.set_hand(Hand::Free).unwrap();
        let mut h = vec![rig.truth().h_m];
        rig.run(8.0, |t| h.push(t.h_m));
        // The start (at rest, held) and every later positive maximum.
        let mut peaks = vec![h[0]];
        for w in h.windows(3) {
            if w[1] > 0.0 && w[0] < w[1] && w[1] >= w[2] {
                peaks.push(w[1]);
            }
        }
        assert_eq!(peaks.len(), 4, "peaks {peaks:?}");
        for p in peaks.windows(2) {
            let drop = p[0] - p[1];
            assert!(
                (drop - dy).abs() < 0.02 * dy,
                "drop {drop} m vs 4*F_d/k_h = {dy} m; peaks {peaks:?}"
            );
        }
        // It ends stuck within F_d/k_h of zero, and stuck the balance reads nothing (no hand).
        let end = rig.truth();
        assert!(end.sticking && end.h_m.abs() <= f_d / k, "{end:?}");
        assert!(end.fy_n.abs() < 1e-9, "{end:?}");
    }
}

#[test]
fn released_from_a_small_hold_the_carriage_sticks_where_it_is() {
    // |k_h*h| = 2641.8*0.0005 = 1.32 N < F_d: let go, the bearings hold it, and the balance
    // reads nothing.
    let f_d = k_and_fd().1;
    let mut rig = rig(PlungeDamping::Coulomb);
    hold(&mut rig, 0.0005, f_d);
    rig.set_hand(Hand::Free).unwrap();
    rig.run(1.0, |t| {
        assert_eq!(t.h_m, 0.0005);
        assert!(t.sticking);
        assert!(t.fy_n.abs() < 1e-9, "{t:?}");
        assert_eq!(t.hand_force_n, 0.0);
    });
}

#[test]
fn a_hand_move_from_a_moving_start_is_smooth_and_consistent() {
    // The quintic Hermite move from (p0, v0) to (p1, 0): its ends are as stated, and the
    // velocity and the acceleration are the derivatives of the position (checked by central
    // differences), here with a starting velocity against the move.
    use flutterlab::sim::rig::Move;
    let m = Move {
        t0: 1.0,
        dur: 0.4,
        p0: 0.002,
        v0: -0.05,
        p1: 0.012,
    };
    assert_eq!(m.end(), 1.0 + 0.4);
    let (p, v, a) = m.at(1.0);
    assert!((p - 0.002).abs() < 1e-15 && (v + 0.05).abs() < 1e-12 && a.abs() < 1e-9);
    let (p, v, a) = m.at(1.4);
    assert!((p - 0.012).abs() < 1e-15 && v.abs() < 1e-12 && a.abs() < 1e-9);
    let h = 1e-6;
    for i in 1..40 {
        let t = 1.0 + 0.01 * i as f64;
        let (_, v, a) = m.at(t);
        let (pm, vm, _) = m.at(t - h);
        let (pp, vp, _) = m.at(t + h);
        assert!((v - (pp - pm) / (2.0 * h)).abs() < 1e-6, "v at {t}");
        assert!((a - (vp - vm) / (2.0 * h)).abs() < 1e-4, "a at {t}");
    }
}
