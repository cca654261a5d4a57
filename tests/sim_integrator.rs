//! The Dormand-Prince integrator and the rig's mechanics: order of accuracy, event location,
//! Coulomb stick-slip, energy, locks, hand holds, determinism.

use flutterlab::model::{AeroKind, AeroModel, ModelConfig, PitchStiffness, PlungeDamping, Profile};
use flutterlab::sim::integrator::{Dopri5, MAX_DIM, State, Tolerances, locate_root};
use flutterlab::sim::{Hand, PlungeRegime, RigSim, Truth};

#[path = "common/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

/// Harmonic oscillator x'' = -x: x = cos t, v = -sin t.
fn oscillator(_t: f64, x: &State, dx: &mut State) {
    dx[0] = x[1];
    dx[1] = -x[0];
}

fn start() -> State {
    let mut x = [0.0; MAX_DIM];
    x[0] = 1.0;
    x
}

/// Global error at t = 10 with a fixed step (tolerances so loose that every step is accepted).
fn fixed_step_error(steps: u32) -> f64 {
    let t_end = 10.0;
    let h = t_end / steps as f64;
    let tol = Tolerances {
        rtol: 0.5,
        atol: 1e6,
        max_step_s: h,
    };
    let mut rhs = oscillator;
    let mut s = Dopri5::new(2, 0.0, &start(), tol, &mut rhs);
    while s.t() < t_end {
        s.step(&mut rhs, t_end);
    }
    assert_eq!(s.stats().rejected, 0);
    // The first steps ramp up from the starting estimate (x10 per step) to the fixed step.
    assert!(s.stats().steps <= steps as u64 + 6, "{:?}", s.stats());
    let x = s.x();
    ((x[0] - t_end.cos()).powi(2) + (x[1] + t_end.sin()).powi(2)).sqrt()
}

#[test]
fn global_error_shows_fifth_order() {
    let e: Vec<f64> = [40, 80, 160, 320]
        .iter()
        .map(|&n| fixed_step_error(n))
        .collect();
    for w in e.windows(2) {
        let order = (w[0] / w[1]).log2();
        assert!(
            (4.6..5.6).contains(&order),
            "observed order {order} from {e:?}"
        );
    }
}

#[test]
fn adaptive_error_follows_the_tolerance_and_dense_output_is_accurate() {
    for rtol in [1e-6, 1e-8, 1e-10] {
        let tol = Tolerances {
            rtol,
            atol: rtol,
            max_step_s: 1.0,
        };
        let mut rhs = oscillator;
        let mut s = Dopri5::new(2, 0.0, &start(), tol, &mut rhs);
        let mut worst_dense: f64 = 0.0;
        while s.t() < 10.0 {
            s.step(&mut rhs, 10.0);
            // Dense output inside the step.
            for j in 1..4 {
                let t = s.t_old() + (s.t() - s.t_old()) * j as f64 / 4.0;
                let mut x = [0.0; MAX_DIM];
                s.dense(t, &mut x);
                worst_dense = worst_dense.max((x[0] - t.cos()).abs());
            }
        }
        let err = (s.x()[0] - 10f64.cos()).abs();
        assert!(err < 100.0 * rtol, "rtol {rtol}: global error {err}");
        assert!(
            worst_dense < 100.0 * rtol,
            "rtol {rtol}: dense output error {worst_dense}"
        );
    }
}

#[test]
fn events_are_located_on_the_dense_output() {
    // x = cos t crosses zero downwards at pi/2, 5pi/2, ...; upwards at 3pi/2, ...
    let tol = Tolerances {
        rtol: 1e-10,
        atol: 1e-12,
        max_step_s: 1.0,
    };
    let mut rhs = oscillator;
    let mut s = Dopri5::new(2, 0.0, &start(), tol, &mut rhs);
    let mut downs = Vec::new();
    while s.t() < 10.0 {
        let (t0, g0) = (s.t(), s.x()[0]);
        s.step(&mut rhs, 10.0);
        let g1 = s.x()[0];
        // Direction-aware: only falling crossings.
        if g0 > 0.0 && g1 <= 0.0 {
            let (before, after) = s.locate(|_, x| x[0], t0, g0, s.t(), g1, 1e-13);
            assert!(after - before <= 1e-13 + 1e-15);
            downs.push(after);
        }
    }
    let pi = std::f64::consts::PI;
    assert_eq!(downs.len(), 2, "{downs:?}");
    assert!(
        (downs[0] - pi / 2.0).abs() < 1e-9,
        "{}",
        downs[0] - pi / 2.0
    );
    assert!(
        (downs[1] - 2.5 * pi).abs() < 1e-9,
        "{}",
        downs[1] - 2.5 * pi
    );

    // The scalar root finder on its own: cos(t) - t = 0 at 0.7390851332151607.
    let f = |t: f64| t.cos() - t;
    let (a, b) = locate_root(f, 0.0, f(0.0), 1.0, f(1.0), 1e-14);
    assert!(f(a) > 0.0 && f(b) <= 0.0);
    assert!((b - 0.739_085_133_215_160_7).abs() < 1e-13);
}

fn nata() -> Profile {
    Profile::nata2()
}

fn coulomb() -> ModelConfig {
    ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62))
}

#[test]
fn coulomb_oscillator_loses_four_fd_over_k_per_cycle_and_sticks() {
    // PHYSICS.md Table 3: k_h 2641.8 N/m, F_d 2.0 N; section 4.2 item 6: consecutive peaks of
    // the same sign differ by dy = 4*F_d/k_h. Wind off with the pitch locked, the plunge is a
    // pure mass-spring with dry friction.
    let p = nata();
    let (k, f_d) = (p.stiffness.k_h_n_m, p.damping.coulomb_f_d_n);
    let mut rig = RigSim::new(&p, coulomb());
    rig.lock_pitch(true);
    rig.kick_plunge(0.010).unwrap();
    let mut prev: Option<Truth> = None;
    let mut peaks = Vec::new();
    let mut switches = 0;
    let mut last_sticking = false;
    rig.run(6.0, |t| {
        if let Some(q) = prev {
            // A peak: the velocity changes sign or the carriage sticks.
            if q.hd_m_s != 0.0 && (q.hd_m_s > 0.0) != (t.hd_m_s > 0.0) {
                peaks.push(if q.h_m.abs() > t.h_m.abs() {
                    q.h_m
                } else {
                    t.h_m
                });
            }
        }
        if t.sticking != last_sticking {
            switches += 1;
            last_sticking = t.sticking;
        }
        prev = Some(*t);
    });
    assert!(peaks.len() >= 5, "{peaks:?}");
    let dy = 4.0 * f_d / k; // 3.028 mm
    let signed: Vec<f64> = peaks.iter().map(|h| h.abs()).collect();
    // Peak detection at 1 kHz samples is good to about (omega*dt)^2/2 * A = 1.3 um.
    for w in signed.windows(3).take(2) {
        let drop = w[0] - w[2];
        assert!(
            (drop - dy).abs() < 3e-6,
            "drop per cycle {drop}, expected {dy}"
        );
    }
    // Comes to rest inside |h| <= F_d/k.
    let end = rig.truth();
    assert!(end.sticking, "carriage still moving: {end:?}");
    assert!(end.h_m.abs() <= f_d / k, "rest at {} m", end.h_m);
    assert_eq!(end.hd_m_s, 0.0);
    // One stick at the end, a handful of events (one per half cycle), no chatter.
    assert_eq!(switches, 1);
    let events = rig.stats().events;
    assert!((5..=12).contains(&events), "{events} events");
    // No creeping: h is exactly constant while stuck.
    let h_rest = end.h_m;
    let steps_before = rig.stats().steps;
    rig.run(5.0, |t| {
        assert_eq!(t.h_m, h_rest);
        assert_eq!(t.hd_m_s, 0.0);
        assert!(t.sticking);
    });
    assert_eq!(rig.stats().events, events);
    // And the step size does not collapse while stuck.
    assert!(rig.stats().steps - steps_before < 1000);
    assert_eq!(rig.plunge_regime(), PlungeRegime::Stick);
}

#[test]
fn coulomb_small_kick_sticks_at_once() {
    // |k_h*h0| = 2641.8*0.0005 = 1.32 N < F_d = 2 N: the carriage never moves.
    let mut rig = RigSim::new(&nata(), coulomb());
    rig.lock_pitch(true);
    rig.kick_plunge(0.0005).unwrap();
    rig.run(1.0, |t| {
        assert_eq!(t.h_m, 0.0005);
        assert!(t.sticking);
    });
    assert_eq!(rig.stats().events, 0);
}

#[test]
fn energy_is_conserved_without_damping_and_wind() {
    // zeta_a = zeta_h = 0, U = 0, viscous (F_d unused): the structure is conservative.
    let mut p = nata();
    p.damping.zeta_a = 0.0;
    p.damping.zeta_h = 0.0;
    for stiffness in [PitchStiffness::Linear, PitchStiffness::Cam] {
        let cfg = ModelConfig {
            aero: AeroModel::new(AeroKind::Section62),
            stiffness,
            damping: PlungeDamping::Viscous,
            gust: flutterlab::model::GustModel::QuasiSteady,
        };
        let mut rig = RigSim::new(&p, cfg);
        rig.set_state(0.01, 0.05, 0.08, -0.3).unwrap();
        let sys = rig.system().clone();
        let e0 = sys.energy(&rig.state()[..4]);
        let mut worst: f64 = 0.0;
        rig.run(20.0, |t| {
            let x = [t.h_m, t.hd_m_s, t.alpha_rad, t.ad_rad_s];
            worst = worst.max((sys.energy(&x) - e0).abs() / e0);
        });
        assert!(worst < 1e-6, "{stiffness}: relative energy drift {worst}");
        assert!(rig.stats().events == 0);
    }
}

#[test]
fn locks_hold_their_axis_exactly() {
    let p = nata();
    let mut rig = RigSim::new(&p, coulomb());
    rig.set_speed(12.0).unwrap();
    rig.set_state(0.008, 0.0, 0.05, 0.0).unwrap();
    rig.run(0.3, |_| {});
    rig.lock_pitch(true);
    let a = rig.truth().alpha_rad;
    rig.run(2.0, |t| {
        assert_eq!(t.alpha_rad, a);
        assert_eq!(t.ad_rad_s, 0.0);
        assert_eq!(t.add_rad_s2, 0.0);
        assert!(t.pitch_locked);
    });
    rig.lock_pitch(false);
    rig.lock_plunge(true);
    let h = rig.truth().h_m;
    rig.run(2.0, |t| {
        assert_eq!(t.h_m, h);
        assert_eq!(t.hd_m_s, 0.0);
        assert_eq!(t.hdd_m_s2, 0.0);
        assert!(t.plunge_locked);
    });
    // Released, it moves again.
    rig.lock_plunge(false);
    rig.kick_plunge(0.01).unwrap();
    let mut moved = false;
    rig.run(0.5, |t| moved |= t.h_m != 0.01);
    assert!(moved);
}

#[test]
fn hand_hold_reads_the_spring_loads() {
    // PHYSICS.md section 4.2 items 3 and 4: displace and hold, k_h*h = F_y (k_h 2641.8 N/m),
    // here with Coulomb friction, which the hold keeps from the last motion (F_d 2 N against
    // it; tests/sim_hand_hold.rs); twist and hold, T_z = F_ka(alpha) with the cam polynomial
    // k1..k4 = 18.7, 10.6, 933.5, 2302.1.
    let p = nata();
    let mut rig = RigSim::new(&p, coulomb());
    rig.lock_pitch(true);
    rig.set_hand(Hand::HoldPlunge { target_m: 0.012 }).unwrap();
    rig.run(1.0, |_| {});
    let t = rig.truth();
    assert_eq!(t.h_m, 0.012);
    assert_eq!(t.hd_m_s, 0.0);
    // Reached moving down.
    let expect = 2641.8 * 0.012 + 2.0;
    assert!((t.fy_n - expect).abs() < 1e-9, "F_y {} vs {expect}", t.fy_n);
    assert!((t.hand_force_n - expect).abs() < 1e-9);
    // While moving, the hand pulls through the balance and the carriage tracks the path.
    let mut rig = RigSim::new(&p, coulomb());
    rig.lock_pitch(true);
    rig.set_hand(Hand::HoldPlunge { target_m: -0.01 }).unwrap();
    let mut last = 0.0;
    rig.run(0.6, |t| {
        assert!(t.h_m <= last + 1e-15, "monotone path");
        last = t.h_m;
    });
    assert_eq!(rig.truth().h_m, -0.01);
    // Reached moving up.
    assert!((rig.truth().fy_n + 2641.8 * 0.01 + 2.0).abs() < 1e-9);
    // Released, it springs back and eventually sticks.
    rig.set_hand(Hand::Free).unwrap();
    rig.run(8.0, |_| {});
    assert!(rig.truth().sticking);
    assert!(rig.truth().h_m.abs() <= 2.0 / 2641.8);

    let mut rig = RigSim::new(&p, coulomb());
    rig.lock_plunge(true);
    rig.set_hand(Hand::HoldPitch { target_rad: 0.1 }).unwrap();
    rig.run(1.0, |_| {});
    let t = rig.truth();
    assert_eq!(t.alpha_rad, 0.1);
    let a: f64 = 0.1;
    let fka = 18.7 * a + 10.6 * a * a + 933.5 * a.powi(3) + 2302.1 * a.powi(4);
    assert!((t.tz_nm - fka).abs() < 1e-9, "T_z {} vs {fka}", t.tz_nm);

    // A constant load: static deflection F/k_h (viscous, so no friction offset).
    let mut rig = RigSim::new(&p, ModelConfig::linear(AeroModel::new(AeroKind::Section62)));
    rig.lock_pitch(true);
    rig.set_hand(Hand::Load {
        force_n: 5.0,
        moment_nm: 0.0,
    })
    .unwrap();
    rig.run(20.0, |_| {});
    let t = rig.truth();
    assert!((t.h_m - 5.0 / 2641.8).abs() < 1e-6, "{}", t.h_m);
    assert_eq!(t.hand_force_n, 5.0);
}

fn scripted_run() -> Vec<Truth> {
    let mut rig = RigSim::new(&nata(), coulomb());
    let mut out = Vec::new();
    rig.set_speed(13.0).unwrap();
    rig.kick_plunge(0.006).unwrap();
    rig.run(2.0, |t| out.push(*t));
    rig.set_gust(0.01).unwrap();
    rig.run(0.5, |t| out.push(*t));
    rig.set_hand(Hand::HoldPitch { target_rad: 0.02 }).unwrap();
    rig.run(1.0, |t| out.push(*t));
    rig.set_hand(Hand::Free).unwrap();
    rig.run(1.0, |t| out.push(*t));
    out
}

#[test]
fn runs_are_bit_identical() {
    let a = scripted_run();
    let b = scripted_run();
    assert_eq!(a.len(), 4500);
    assert!(a == b);
    // And samples land on exact multiples of the sample period.
    for (i, t) in a.iter().enumerate().take(2000) {
        assert_eq!(t.t_s, (i + 1) as f64 / 1000.0);
    }
}

#[test]
fn controller_power_is_close_to_powf() {
    use flutterlab::sim::integrator::pow_approx;
    for &x in &[1e-12, 1e-4, 0.37, 1.0, 2.5, 1e3, 1e9] {
        for &p in &[0.17, 0.04, 0.2, 0.02, -0.085] {
            let (a, b) = (pow_approx(x, p), f64::powf(x, p));
            assert!((a - b).abs() < 1e-4 * b, "{x}^{p}: {a} vs {b}");
        }
    }
    assert_eq!(pow_approx(0.0, 0.17), 0.0);
}

#[test]
fn simulator_pairs_truth_with_sensor_samples() {
    use flutterlab::sim::{Channel, Simulator};
    let p = nata();
    let mut a = Simulator::new(&p, coulomb());
    let mut b = Simulator::new(&p, coulomb());
    for s in [&mut a, &mut b] {
        s.rig.set_speed(12.0).unwrap();
        s.rig.kick_plunge(0.01).unwrap();
    }
    for i in 1..=2000u32 {
        let (ta, sa) = a.next();
        let (tb, sb) = b.next();
        assert_eq!(ta, tb);
        assert_eq!(sa, sb, "same seed, same samples");
        assert_eq!(sa.t_s, ta.t_s);
        assert_eq!(ta.t_s, f64::from(i) / 1000.0);
        // The plunge encoder (5 um per count, PHYSICS.md rig) reads the true h to a count.
        assert!((sa.get(Channel::Plunge) - ta.h_m).abs() <= 5e-6);
    }
}

#[test]
fn random_operator_commands_keep_the_rig_consistent() {
    // A console session: speeds, kicks, locks, hands, gusts and model switches in a
    // pseudo-random order; the state stays finite, locks stay exact, time stays on the grid.
    let p = nata();
    let mut rig = RigSim::new(&p, coulomb());
    let mut seed: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut next = || {
        seed = seed
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let models = [
        coulomb(),
        ModelConfig::linear(AeroModel::new(AeroKind::Section62)),
        ModelConfig::nonlinear(AeroModel::new(AeroKind::Peters)),
        ModelConfig::nonlinear(AeroModel::new(AeroKind::Unsteady)),
    ];
    let mut k: u64 = 0;
    for _ in 0..200 {
        let r = next();
        // Every input here is within range: a refusal is a failure.
        let ok: Result<(), flutterlab::sim::SimError> = match (r * 9.0) as u32 {
            0 => rig.set_speed(next() * 14.0),
            1 => rig.kick_plunge((next() - 0.5) * 0.02),
            2 => rig.kick_pitch((next() - 0.5) * 0.1),
            3 => {
                rig.lock_plunge(next() < 0.5);
                Ok(())
            }
            4 => {
                rig.lock_pitch(next() < 0.5);
                Ok(())
            }
            5 => rig.set_hand(Hand::HoldPlunge {
                target_m: (next() - 0.5) * 0.02,
            }),
            6 => rig.set_hand(if next() < 0.5 {
                Hand::Free
            } else {
                Hand::HoldPitch {
                    target_rad: (next() - 0.5) * 0.1,
                }
            }),
            7 => rig.set_gust((next() - 0.5) * 0.02),
            _ => {
                rig.set_model(models[(next() * 4.0) as usize % 4]);
                Ok(())
            }
        };
        ok.expect("an input within range is taken");
        let steps = 1 + (next() * 300.0) as u64;
        let before = rig.truth();
        for _ in 0..steps {
            let t = rig.advance();
            k += 1;
            assert_eq!(t.t_s, k as f64 / 1000.0);
            for v in [t.h_m, t.hd_m_s, t.alpha_rad, t.ad_rad_s, t.fy_n, t.tz_nm] {
                assert!(v.is_finite(), "{t:?}");
            }
            if t.plunge_locked {
                assert_eq!(t.hd_m_s, 0.0);
                if before.plunge_locked {
                    assert_eq!(t.h_m, before.h_m);
                }
            }
            if t.pitch_locked {
                assert_eq!(t.ad_rad_s, 0.0);
                if before.pitch_locked {
                    assert_eq!(t.alpha_rad, before.alpha_rad);
                }
            }
            if t.sticking {
                assert_eq!(t.hd_m_s, 0.0);
            }
        }
    }
}

/// Each sample's accelerations and balance loads (taken from the dense output while both axes
/// are free) agree with a direct evaluation of the model at the sampled state.
#[test]
fn sampled_accelerations_and_balance_match_the_model() {
    use flutterlab::model::{Constraints, Inputs, System};
    let profile = nata();
    let cfg = ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62));
    let sys = System::new(&profile, cfg);
    let mut sim = RigSim::new(&profile, cfg);
    sim.set_speed(13.0).unwrap();
    sim.kick_plunge(0.005).unwrap();
    let (mut worst_acc, mut worst_load, mut checked) = (0.0f64, 0.0f64, 0);
    for _ in 0..10_000 {
        let t = sim.advance();
        if t.sticking || t.hd_m_s.abs() < 1e-6 {
            continue;
        }
        let x = [t.h_m, t.hd_m_s, t.alpha_rad, t.ad_rad_s];
        let inp = Inputs {
            speed: 13.0,
            ..Inputs::default()
        };
        let mode = Constraints {
            plunge_friction_n: 2.0 * t.hd_m_s.signum(),
            ..Constraints::default()
        };
        let acc = sys.accelerations(&x, &inp, &mode);
        let (fy, tz) = sys.balance(&x, &inp, acc.hdd, acc.add);
        worst_acc = worst_acc
            .max((acc.hdd - t.hdd_m_s2).abs() / 10.0)
            .max((acc.add - t.add_rad_s2).abs() / 100.0);
        worst_load = worst_load
            .max((fy - t.fy_n).abs())
            .max((tz - t.tz_nm).abs());
        checked += 1;
    }
    eprintln!(
        "checked {checked} samples: acceleration error {worst_acc:e}, balance error {worst_load:e}"
    );
    assert!(checked > 8_000, "{checked}");
    // Accelerations in the LCO reach about 10 m/s^2 and 100 rad/s^2; the balance resolves
    // 0.01 N and 0.001 N m per count.
    assert!(worst_acc < 1e-5, "relative acceleration error {worst_acc}");
    assert!(worst_load < 1e-4, "balance error {worst_load}");
}

#[test]
fn the_cam_restores_out_to_its_roots_and_the_stops_sit_inside() {
    // PHYSICS.md's cam: F = k1 a + k2 a^2 + k3 a^3 + k4 a^4 restores only between its roots.
    let p = nata();
    let rig = RigSim::new(&p, coulomb());
    let (lo, hi) = rig.system().pitch_spring_range();
    let f = |a: f64| rig.system().pitch_spring(a);
    assert!(lo < -0.3 && hi > 0.3, "{lo} {hi}");
    for a in [lo * 0.999, lo * 0.5, hi.min(3.0) * 0.5] {
        assert!(f(a) * a > 0.0, "restores at {a}");
    }
    assert!(
        f(lo - 2e-3) * (lo - 2e-3) <= 0.0,
        "does not restore just past {lo}"
    );
    let stops = rig.stops();
    assert_eq!(stops.plunge_m, 2.0 * p.limits.plunge_alarm_m);
    assert!(
        stops.pitch_rad.0 >= 0.95 * lo - 1e-12 && stops.pitch_rad.0 < -p.limits.pitch_alarm_rad
    );
    assert_eq!(stops.pitch_rad.1, 2.0 * p.limits.pitch_alarm_rad);
    // The linear spring restores everywhere.
    let linear = RigSim::new(&p, ModelConfig::linear(AeroModel::new(AeroKind::Section62)));
    assert_eq!(
        linear.system().pitch_spring_range(),
        (f64::NEG_INFINITY, f64::INFINITY)
    );
}

#[test]
fn beyond_the_flutter_range_the_rig_trips_at_its_stops_and_shuts_the_tunnel() {
    // 50 m/s, far past flutter: the wing runs away; the interlock stops it at a stop, sets the
    // speed to 0 and the wing then decays wind off. Every sample comes back, finite, inside.
    let p = nata();
    for model in [
        coulomb(),
        ModelConfig::linear(AeroModel::new(AeroKind::Peters)),
    ] {
        let mut rig = RigSim::new(&p, model);
        rig.set_speed(50.0).unwrap();
        rig.kick_plunge(0.005).unwrap();
        let stops = rig.stops();
        let mut first_trip = None;
        for _ in 0..20_000 {
            let t = rig.advance();
            assert!(t.h_m.abs() <= stops.plunge_m, "{t:?}");
            assert!(
                (stops.pitch_rad.0..=stops.pitch_rad.1).contains(&t.alpha_rad),
                "{t:?}"
            );
            if first_trip.is_none() && rig.trips() > 0 {
                first_trip = Some(t.t_s);
            }
        }
        let t_trip = first_trip.expect("the rig trips");
        assert!(t_trip < 2.0, "tripped at {t_trip} s");
        assert_eq!(rig.speed(), 0.0);
        let trip = rig.trip().unwrap();
        assert!(
            trip.reason.contains("stop") && trip.reason.contains("tunnel shut down"),
            "{}",
            trip.reason
        );
        assert_eq!(
            rig.trips(),
            1,
            "once tripped, the wind-off wing stays inside"
        );
    }
}

/// The rig at 12 m/s after a 10 mm kick, integrated with steps of at most one sample period
/// over `steps_per_sample`.
fn rig_with_steps_per_sample(steps_per_sample: f64) -> RigSim {
    let p = nata();
    let dt = 1.0 / p.rig.sample_rate_hz;
    let mut rig = RigSim::new(&p, coulomb()).with_tolerances(Tolerances {
        max_step_s: dt / steps_per_sample,
        ..Tolerances::default()
    });
    rig.set_speed(12.0).unwrap();
    rig.kick_plunge(0.010).unwrap();
    rig
}

#[test]
fn the_rig_integrates_with_the_tolerances_it_was_given() {
    // The defaults first, then those set; and the integration takes steps no longer than the
    // largest set (one sample period over 50: at least 50 steps a sample).
    let rig = RigSim::new(&nata(), coulomb());
    assert_eq!(rig.tolerances(), Tolerances::default());
    let mut rig = rig_with_steps_per_sample(50.0);
    let tol = rig.tolerances();
    assert_eq!(tol.max_step_s, 1e-3 / 50.0);
    assert_eq!((tol.rtol, tol.atol), (1e-8, 1e-10));
    rig.advance();
    let before = rig.stats().steps;
    rig.advance();
    assert!(rig.stats().steps - before >= 50, "{:?}", rig.stats());
}

#[test]
fn the_interlock_trips_when_a_sample_needs_more_than_its_step_budget() {
    // MAX_STEPS_PER_SAMPLE (20,000) integration steps for one sample period, then the
    // interlock trips (a runaway integration must not hang the console): bracketed from both
    // sides, 19,000 steps a sample run on, 21,000 trip at the first sample.
    use flutterlab::sim::MAX_STEPS_PER_SAMPLE;
    assert_eq!(MAX_STEPS_PER_SAMPLE, 20_000);
    let mut under = rig_with_steps_per_sample(19_000.0);
    for _ in 0..3 {
        let t = under.advance();
        assert!(t.h_m.is_finite());
    }
    assert_eq!(under.trips(), 0, "{:?}", under.trip());
    assert_eq!(under.speed(), 12.0);
    assert!(under.stats().steps >= 3 * 19_000, "{:?}", under.stats());

    let mut over = rig_with_steps_per_sample(21_000.0);
    let t = over.advance();
    assert_eq!(over.trips(), 1);
    let trip = over.trip().expect("tripped").clone();
    assert_eq!(trip.t_s, t.t_s);
    assert!(
        trip.reason
            .contains("the integration took more than 20000 steps for one sample")
            && trip.reason.contains("tunnel shut down"),
        "{}",
        trip.reason
    );
    // The tunnel is off and the wing released at rest where it was, inside its stops.
    assert_eq!(over.speed(), 0.0);
    assert_eq!((t.hd_m_s, t.ad_rad_s), (0.0, 0.0));
    assert!(t.h_m.abs() <= 0.010 + 1e-9, "{t:?}");
}

#[test]
fn stepping_allocates_nothing() {
    // In LCO with stick-slip events (section-6.2) and with Peters' six lag states: 20 s of
    // samples after a warm-up, not one allocation.
    let p = nata();
    for (model, speed) in [
        (coulomb(), 13.0),
        (
            ModelConfig::nonlinear(AeroModel::new(AeroKind::Peters)),
            14.0,
        ),
    ] {
        let mut rig = RigSim::new(&p, model);
        rig.set_speed(speed).unwrap();
        rig.kick_plunge(0.01).unwrap();
        for _ in 0..1000 {
            rig.advance();
        }
        let events = rig.stats().events;
        let before = allocations();
        let mut sum = 0.0;
        for _ in 0..20_000 {
            sum += rig.advance().h_m;
        }
        assert_eq!(allocations() - before, 0, "{model:?}");
        assert!(sum.is_finite());
        assert!(rig.stats().events > events, "stick-slip events happened");
    }
}

#[test]
fn the_step_controllers_power_is_good_to_its_stated_1e_4() {
    // `pow_approx` stands in for `powf` in the step-size controller, "good to about 1e-4
    // relative": held to that over the range the controller uses (errors 1e-8..1e8, the
    // exponents of the PI controller) and beyond.
    use flutterlab::sim::integrator::pow_approx;
    for &p in &[-0.2, -0.1, 0.04, 0.1, 0.5, 1.0, 2.0] {
        for i in 0..=160 {
            let x = 10f64.powf(-8.0 + 0.1 * i as f64);
            let (got, want) = (pow_approx(x, p), x.powf(p));
            assert!(
                ((got - want) / want).abs() < 1e-4,
                "{x}^{p}: {got} vs {want}"
            );
        }
    }
    assert_eq!(pow_approx(0.0, 0.5), 0.0);
    assert_eq!(pow_approx(f64::NAN, 0.5), 0.0);
}
