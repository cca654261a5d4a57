//! Sensor model: quantisation, calibration round trip, seeded noise with the profile's
//! standard deviations, pitot and gust sniffer.

use flutterlab::model::Profile;
use flutterlab::sim::channels::{Truth, speed_from_pitot};
use flutterlab::sim::sensors::{SNIFFER_KNEE_RAD, SNIFFER_LINEAR_RAD, sniffer_angle_rad};
use flutterlab::sim::{Calibration, Channel, N_CHANNELS, NoiseGen, Sample, SensorModel};

#[path = "common/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

fn truth() -> Truth {
    Truth {
        t_s: 1.25,
        h_m: 0.003_141,
        hd_m_s: 0.02,
        alpha_rad: -0.041_3,
        ad_rad_s: 0.1,
        hdd_m_s2: 1.7,
        add_rad_s2: -12.3,
        fy_n: -6.85,
        tz_nm: 0.33,
        speed_m_s: 12.0,
        gust_rad: 0.02,
        ..Truth::default()
    }
}

fn mean_sd(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let v = x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1.0);
    (m, v.sqrt())
}

#[test]
fn encoders_quantise_without_noise() {
    let p = Profile::nata2();
    let mut s = SensorModel::new(&p);
    let tr = truth();
    let q_h = p.sensors.plunge_encoder_m_per_count;
    let q_a = p.sensors.pitch_encoder_rad_per_count;
    for _ in 0..100 {
        let smp = s.measure(&tr);
        assert_eq!(
            smp.counts[Channel::Plunge as usize],
            (tr.h_m / q_h).round() as i32
        );
        assert_eq!(
            smp.counts[Channel::Pitch as usize],
            (tr.alpha_rad / q_a).round() as i32
        );
        assert!((smp.get(Channel::Plunge) - tr.h_m).abs() <= 0.5 * q_h + 1e-15);
        assert!((smp.get(Channel::Pitch) - tr.alpha_rad).abs() <= 0.5 * q_a + 1e-15);
        assert_eq!(smp.t_s, tr.t_s);
    }
    // 5 um per count: 3.141 mm is 628 counts
    assert_eq!(s.measure(&tr).counts[0], 628);
}

#[test]
fn values_are_exactly_what_the_counts_give() {
    let p = Profile::nata2();
    let mut s = SensorModel::new(&p);
    let cal = s.calibration();
    assert_eq!(cal, Calibration::from_profile(&p));
    for i in 0..1000 {
        let mut tr = truth();
        tr.h_m = 1e-5 * i as f64;
        tr.gust_rad = -0.1 + 2e-4 * i as f64;
        let smp = s.measure(&tr);
        // what the rig link rebuilds from counts alone
        let rebuilt = Sample::from_counts(smp.t_s, smp.counts, &cal);
        assert_eq!(rebuilt, smp);
        for ch in 0..N_CHANNELS {
            assert_eq!(
                smp.values[ch].to_bits(),
                cal.value(ch, smp.counts[ch]).to_bits()
            );
            // and the counts of a value are the counts back
            assert_eq!(cal.counts(ch, smp.values[ch]), smp.counts[ch]);
        }
    }
}

#[test]
fn noise_is_seeded_and_deterministic() {
    let p = Profile::nata2();
    let tr = truth();
    let a: Vec<Sample> = {
        let mut s = SensorModel::new(&p);
        (0..500).map(|_| s.measure(&tr)).collect()
    };
    let b: Vec<Sample> = {
        let mut s = SensorModel::new(&p);
        (0..500).map(|_| s.measure(&tr)).collect()
    };
    assert_eq!(a, b, "same seed, same samples");
    let c: Vec<Sample> = {
        let mut s = SensorModel::new(&p).with_seed(p.sensors.noise_seed + 1);
        (0..500).map(|_| s.measure(&tr)).collect()
    };
    assert_ne!(a, c, "another seed, other noise");
    let mut s = SensorModel::new(&p).with_seed(7);
    assert_eq!(s.seed(), 7);
    let first = s.measure(&tr);
    assert_eq!(SensorModel::new(&p).with_seed(7).measure(&tr), first);

    // the generator itself: a fixed sequence for a fixed seed on every platform
    let mut g = NoiseGen::new(1);
    let seq: Vec<u64> = (0..3).map(|_| g.next_u64()).collect();
    let mut h = NoiseGen::new(1);
    assert_eq!(seq, (0..3).map(|_| h.next_u64()).collect::<Vec<_>>());
    let mut z = NoiseGen::new(42);
    let n: Vec<f64> = (0..4).map(|_| z.normal()).collect();
    let mut z2 = NoiseGen::new(42);
    let n2: Vec<f64> = (0..4).map(|_| z2.normal()).collect();
    assert_eq!(
        n.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        n2.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
}

#[test]
fn noise_has_the_profile_standard_deviation() {
    let p = Profile::nata2();
    let se = &p.sensors;
    let mut s = SensorModel::new(&p);
    let tr = truth();
    let n = 40_000;
    let mut cols: Vec<Vec<f64>> = (0..N_CHANNELS).map(|_| Vec::with_capacity(n)).collect();
    for _ in 0..n {
        let smp = s.measure(&tr);
        for (col, v) in cols.iter_mut().zip(smp.values) {
            col.push(v);
        }
    }
    let q = 0.5 * p.air.rho_kg_m3 * tr.speed_m_s * tr.speed_m_s;
    let v_sniff = se.sniffer_offset_v + se.sniffer_v_per_rad * tr.gust_rad;
    let cases = [
        (
            Channel::BalanceFy,
            tr.fy_n,
            se.balance_fy_noise_n,
            se.balance_fy_n_per_count,
        ),
        (
            Channel::BalanceTz,
            tr.tz_nm,
            se.balance_tz_noise_nm,
            se.balance_tz_nm_per_count,
        ),
        (
            Channel::AccelH,
            tr.hdd_m_s2,
            se.accel_h_noise_m_s2,
            se.accel_h_m_s2_per_count,
        ),
        (
            Channel::AccelA,
            tr.add_rad_s2,
            se.accel_a_noise_rad_s2,
            se.accel_a_rad_s2_per_count,
        ),
        (Channel::Pitot, q, se.pitot_noise_pa, se.pitot_pa_per_count),
        (
            Channel::Sniffer,
            v_sniff,
            se.sniffer_noise_v,
            se.sniffer_v_per_count,
        ),
    ];
    for (ch, truth_v, sigma, lsb) in cases {
        let (m, sd) = mean_sd(&cols[ch as usize]);
        assert_eq!(s.noise_sigma(ch), sigma);
        // quantisation adds lsb^2/12 to the variance
        let expect = (sigma * sigma + lsb * lsb / 12.0).sqrt();
        assert!(
            (sd / expect - 1.0).abs() < 0.02,
            "{}: sd {sd} vs {expect}",
            ch.name()
        );
        assert!(
            (m - truth_v).abs() < 4.0 * expect / (n as f64).sqrt() + lsb,
            "{}: mean {m} vs {truth_v}",
            ch.name()
        );
    }
    // encoders carry no noise
    for ch in [Channel::Plunge, Channel::Pitch] {
        let c = &cols[ch as usize];
        assert!(c.iter().all(|v| *v == c[0]), "{} is noiseless", ch.name());
        assert_eq!(s.noise_sigma(ch), 0.0);
    }
}

#[test]
fn standard_normal_moments() {
    let mut g = NoiseGen::new(2026);
    let n = 200_000;
    let x: Vec<f64> = (0..n).map(|_| g.normal()).collect();
    let (m, sd) = mean_sd(&x);
    assert!(m.abs() < 0.01, "{m}");
    assert!((sd - 1.0).abs() < 0.01, "{sd}");
    let within1 = x.iter().filter(|v| v.abs() < 1.0).count() as f64 / n as f64;
    assert!((within1 - 0.6827).abs() < 0.005, "{within1}");
    let u: Vec<f64> = (0..n).map(|_| g.uniform()).collect();
    assert!(u.iter().all(|v| (0.0..1.0).contains(v)));
    assert!((mean_sd(&u).0 - 0.5).abs() < 0.005);
}

#[test]
fn pitot_gives_back_the_speed() {
    let p = Profile::nata2();
    let rho = p.air.rho_kg_m3;
    let mut s = SensorModel::new(&p);
    for u in [5.0, 9.73, 10.0, 12.57, 13.0, 16.5, 30.0] {
        let mut tr = truth();
        tr.speed_m_s = u;
        let n = 2000;
        let mean_q = (0..n)
            .map(|_| s.measure(&tr).get(Channel::Pitot))
            .sum::<f64>()
            / n as f64;
        let u_back = speed_from_pitot(mean_q, rho);
        assert!((u_back - u).abs() < 0.005 * u, "{u} -> {u_back}");
        // and a single noisy sample is within a few percent at tunnel speeds
        let one = speed_from_pitot(s.measure(&tr).get(Channel::Pitot), rho);
        assert!((one - u).abs() < 0.05 * u + 0.2, "{u} -> {one}");
    }
    // wind off: q is noise about zero
    let mut tr = truth();
    tr.speed_m_s = 0.0;
    let q: Vec<f64> = (0..5000)
        .map(|_| s.measure(&tr).get(Channel::Pitot))
        .collect();
    assert!(mean_sd(&q).0.abs() < 0.05);
}

#[test]
fn sniffer_is_linear_within_five_degrees_and_saturates_beyond() {
    let p = Profile::nata2();
    let se = &p.sensors;
    let deg = std::f64::consts::PI / 180.0;
    // PHYSICS.md: about 22.5..24.5 V over -5..5 deg
    let mut s = SensorModel::new(&p);
    let ideal = |g: f64| {
        let tr = Truth {
            gust_rad: g,
            ..truth()
        };
        s.ideal(&tr)[Channel::Sniffer as usize]
    };
    assert!((ideal(-5.0 * deg) - 22.5).abs() < 1e-9);
    assert!((ideal(5.0 * deg) - 24.5).abs() < 1e-9);
    assert!((ideal(0.0) - se.sniffer_offset_v).abs() < 1e-12);
    for i in -50..=50 {
        let g = 0.1 * i as f64 * deg;
        assert_eq!(sniffer_angle_rad(g), g);
    }
    // beyond: monotone, continuous, bounded by 7 deg
    let top = SNIFFER_LINEAR_RAD + SNIFFER_KNEE_RAD;
    let mut prev = sniffer_angle_rad(SNIFFER_LINEAR_RAD);
    for i in 1..400 {
        let g = SNIFFER_LINEAR_RAD + 0.05 * i as f64 * deg;
        let a = sniffer_angle_rad(g);
        assert!(a > prev && a < top, "{g}: {a}");
        assert!(a - prev <= 0.05 * deg + 1e-12);
        assert_eq!(sniffer_angle_rad(-g), -a);
        prev = a;
    }
    assert!((sniffer_angle_rad(1.0) - top).abs() < 1e-6);
    // measured: within noise of the ideal
    let mut tr = truth();
    tr.gust_rad = 2.0 * deg;
    let n = 4000;
    let m = (0..n)
        .map(|_| s.measure(&tr).get(Channel::Sniffer))
        .sum::<f64>()
        / n as f64;
    assert!((m - (23.5 + 0.4)).abs() < 0.002, "{m}");
}

/// The speed-dependent sniffer (a fault, for the calibration's independence check): its slope
/// is the profile's at 9 m/s and changes by the fraction given per m/s from there.
#[test]
fn a_speed_dependent_sniffer_has_the_profiles_slope_at_9_m_s() {
    let p = Profile::nata2();
    let deg = std::f64::consts::PI / 180.0;
    let s = SensorModel::new(&p).with_speed_dependent_sniffer(0.02);
    let volts = |u: f64, g: f64| {
        let tr = Truth {
            speed_m_s: u,
            gust_rad: g,
            ..truth()
        };
        s.ideal(&tr)[Channel::Sniffer as usize]
    };
    for (u, factor) in [(9.0, 1.0), (10.0, 1.02), (7.6, 1.0 - 0.028), (10.8, 1.036)] {
        let slope = volts(u, 2.0 * deg) - volts(u, deg);
        assert!((slope - 0.2 * factor).abs() < 1e-9, "U {u}: {slope} V/deg");
        assert!((volts(u, 0.0) - 23.5).abs() < 1e-12);
    }
}

#[test]
fn measure_does_not_allocate() {
    let p = Profile::nata2();
    let mut s = SensorModel::new(&p);
    let mut tr = truth();
    let before = allocations();
    let mut acc = 0i64;
    for i in 0..10_000 {
        tr.t_s = i as f64 * 1e-3;
        tr.h_m = 0.01 * (tr.t_s * 17.0).sin();
        let smp = s.measure(&tr);
        acc += smp.counts[0] as i64;
    }
    std::hint::black_box(acc);
    assert_eq!(allocations(), before);
}

#[test]
fn encoders_alone_read_what_the_full_measurement_reads() {
    let p = Profile::nata2();
    let mut full = SensorModel::new(&p);
    let fast = SensorModel::new(&p);
    // sweep plunge and pitch over the rig's range, including values on count boundaries
    let cal = full.calibration();
    for k in -2000..2000 {
        let mut t = truth();
        t.h_m = k as f64 * 7.3e-6;
        t.alpha_rad = k as f64 * 1.9e-4;
        if k % 7 == 0 {
            // exactly half way between two counts
            let h = Channel::Plunge as usize;
            t.h_m = 0.5 * (cal.value(h, k) + cal.value(h, k + 1));
        }
        let s = full.measure(&t);
        let (h, a) = fast.measure_encoders(&t);
        assert_eq!(h, s.get(Channel::Plunge), "plunge at k = {k}");
        assert_eq!(a, s.get(Channel::Pitch), "pitch at k = {k}");
    }
}

mod rounding {
    use flutterlab::sim::channels::round_half_away;
    use proptest::prelude::*;

    #[test]
    fn half_way_and_edges_round_as_the_library_does() {
        for x in [
            0.5,
            -0.5,
            1.5,
            -1.5,
            2.5,
            0.499_999_999_999_999_94,
            -0.499_999_999_999_999_94,
            4_503_599_627_370_495.5,
            -4_503_599_627_370_495.5,
            4_503_599_627_370_496.0,
            1e300,
            -1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            0.0,
            -0.0,
        ] {
            assert_eq!(round_half_away(x), x.round(), "x = {x:e}");
        }
        assert!(round_half_away(f64::NAN).is_nan());
    }

    proptest! {
        #[test]
        fn rounds_as_the_library_does(x in -1e7f64..1e7, scale in prop::sample::select(vec![1.0, 1e-3, 1e3, 1e9])) {
            let v = x * scale;
            prop_assert_eq!(round_half_away(v), v.round());
        }

        #[test]
        fn rounds_any_bit_pattern_as_the_library_does(bits in any::<u64>()) {
            let v = f64::from_bits(bits);
            if v.is_nan() {
                prop_assert!(round_half_away(v).is_nan());
            } else {
                prop_assert_eq!(round_half_away(v), v.round());
            }
        }
    }
}
