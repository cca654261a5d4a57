//! Per-sample cost of the sensor model and the streaming LCO analysis (the console runs both
//! at 1-2 kHz), and of a whole `simulate` run (13 m/s LCO, 30 s of simulated time).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use flutterlab::analysis::LcoAnalyzer;
use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Profile};
use flutterlab::sim::channels::Truth;
use flutterlab::sim::{Channel, NoiseGen, RigSim, SensorModel};
use std::f64::consts::TAU;
use std::hint::black_box;

const N: usize = 10_000;

fn signals() -> Vec<(f64, f64, f64)> {
    let p = Profile::nata2();
    let (qh, qa) = (
        p.sensors.plunge_encoder_m_per_count,
        p.sensors.pitch_encoder_rad_per_count,
    );
    let mut g = NoiseGen::new(5);
    (0..N)
        .map(|i| {
            let t = i as f64 * 1e-3;
            let h = 0.01 * (TAU * 2.9 * t).sin();
            let a = 0.1 * (TAU * 2.9 * t + 0.4).sin();
            (
                t,
                (h / qh + g.gauss(1.0)).round() * qh,
                (a / qa + g.gauss(1.0)).round() * qa,
            )
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let p = Profile::nata2();
    let sig = signals();
    let mut group = c.benchmark_group("per_sample");
    group.throughput(Throughput::Elements(N as u64));
    group.bench_function("lco_analyzer_push_10k", |b| {
        let mut an = LcoAnalyzer::new(&p, 1000.0);
        b.iter(|| {
            an.reset();
            for &(t, h, a) in &sig {
                an.push(t, h, a);
            }
            black_box(an.report())
        })
    });
    group.bench_function("sensor_measure_10k", |b| {
        let mut s = SensorModel::new(&p);
        let truths: Vec<Truth> = sig
            .iter()
            .map(|&(t, h, a)| Truth {
                t_s: t,
                h_m: h,
                alpha_rad: a,
                fy_n: 3.0 * h,
                tz_nm: a,
                hdd_m_s2: -300.0 * h,
                add_rad_s2: -300.0 * a,
                speed_m_s: 13.0,
                gust_rad: 0.01,
                ..Truth::default()
            })
            .collect();
        b.iter(|| {
            let mut acc = 0i64;
            for tr in &truths {
                acc += s.measure(tr).counts[Channel::BalanceFy as usize] as i64;
            }
            black_box(acc)
        })
    });
    group.finish();

    let mut whole = c.benchmark_group("simulate");
    whole.sample_size(10);
    whole.bench_function("lco_13ms_30s_rig_sensors_analysis", |b| {
        b.iter(|| {
            let model = ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62));
            let mut rig = RigSim::new(&p, model);
            rig.set_speed(13.0).unwrap();
            rig.kick_plunge(0.005).unwrap();
            let mut s = SensorModel::new(&p);
            let mut an = LcoAnalyzer::new(&p, p.rig.sample_rate_hz);
            for _ in 0..30_000 {
                let tr = rig.advance();
                let smp = s.measure(&tr);
                an.push(smp.t_s, smp.get(Channel::Plunge), smp.get(Channel::Pitch));
            }
            black_box(an.report())
        })
    });
    whole.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
