//! p-method speed: a 300-speed V-g table with flutter location, Peters N = 6, NATA II.

use criterion::{Criterion, criterion_group, criterion_main};
use flutterlab::model::flutter::{PMethod, SpeedRange, VgTable};
use flutterlab::model::{AeroKind, AeroModel, Profile};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let profile = Profile::nata2();
    // 300 speeds: 0.1, 0.2, ..., 30.0 m/s.
    let range = SpeedRange::new(0.1, 30.0, 0.1).unwrap();
    assert_eq!(range.len(), 300);
    let mut pm = PMethod::new(&profile, AeroModel::new(AeroKind::Peters)).unwrap();
    let mut table = VgTable::default();
    c.bench_function("pmethod_peters6_300_speeds", |b| {
        b.iter(|| {
            let r = pm.analyze_into(black_box(&range), &mut table).unwrap();
            black_box(r)
        })
    });
    c.bench_function("pmethod_peters6_300_speeds_fresh", |b| {
        b.iter(|| {
            let mut pm = PMethod::new(&profile, AeroModel::new(AeroKind::Peters)).unwrap();
            black_box(pm.analyze(black_box(&range)).unwrap())
        })
    });
    let mut pm6 = PMethod::new(&profile, AeroModel::new(AeroKind::Peters)).unwrap();
    c.bench_function("eigenvalues_peters6_one_speed", |b| {
        b.iter(|| black_box(pm6.eigenvalues(black_box(12.0)).unwrap()[0]))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
