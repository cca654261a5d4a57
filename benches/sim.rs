//! Simulator speed: simulated seconds per wall second for the chapter 8 case (section-6.2, cam,
//! stick-slip Coulomb, in LCO at 13 m/s, rtol 1e-8, 1 kHz output) and Peters N = 6.
//! Each iteration simulates one second (1000 samples); real-time factor = 1 s / time per iter.

use criterion::{Criterion, criterion_group, criterion_main};
use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Profile};
use flutterlab::sim::{RigSim, Tolerances};
use std::hint::black_box;

fn settled(model: ModelConfig, u: f64, h0: f64) -> RigSim {
    let mut rig = RigSim::new(&Profile::nata2(), model).with_tolerances(Tolerances::default());
    rig.set_speed(u);
    rig.kick_plunge(h0);
    rig.run(20.0, |_| {});
    let s0 = rig.stats();
    let t = rig.truth();
    rig.run(10.0, |_| {});
    let s1 = rig.stats();
    eprintln!(
        "{} at {u} m/s: h = {:.2} mm at 20 s; per simulated second: {:.0} steps, {:.1} rejected, {:.0} rhs, {:.1} events",
        model.aero.label(),
        t.h_m * 1e3,
        (s1.steps - s0.steps) as f64 / 10.0,
        (s1.rejected - s0.rejected) as f64 / 10.0,
        (s1.rhs_evals - s0.rhs_evals) as f64 / 10.0,
        (s1.events - s0.events) as f64 / 10.0,
    );
    rig
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("sim_1s");
    let mut rig = settled(
        ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62)),
        13.0,
        0.01,
    );
    g.bench_function("section62_cam_coulomb_lco_13ms", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            rig.run(1.0, |t| acc += t.h_m);
            black_box(acc)
        })
    });
    let mut rig = settled(
        ModelConfig::nonlinear(AeroModel::new(AeroKind::Peters)),
        13.0,
        0.01,
    );
    g.bench_function("peters6_cam_coulomb_13ms", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            rig.run(1.0, |t| acc += t.h_m);
            black_box(acc)
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
