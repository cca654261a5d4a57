//! `flutterlab predict --no-bisect` on its default grid: 61 speeds x 12 plunge starts x 60 s
//! (section-6.2, cam, stick-slip Coulomb, NATA II), on every core (rayon). Target: under 1 s on
//! this machine's two cores.
//!
//! `predict_61x12x60s_no_bisect` is what the command does (a run stops once its motion repeats,
//! `PredictPlan::stop_on_repeat`); `predict_61x12x60s_no_bisect_full_runs` runs every run for
//! the whole 60 s, for comparison.

use criterion::{Criterion, criterion_group, criterion_main};
use flutterlab::analysis::predict::{PredictPlan, predict};
use flutterlab::cli::predict::{DEFAULT_SPEEDS, DEFAULT_STARTS, parse_grid};
use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Profile};
use std::hint::black_box;
use std::time::Duration;

fn plan() -> PredictPlan {
    let speeds = parse_grid("--speeds", DEFAULT_SPEEDS, "m/s").unwrap();
    let starts = parse_grid("--starts", DEFAULT_STARTS, "m").unwrap();
    assert_eq!((speeds.len(), starts.len()), (61, 12));
    PredictPlan {
        bisect_tol_m: None,
        ..PredictPlan::new(
            ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62)),
            speeds,
            starts,
        )
    }
}

fn bench(c: &mut Criterion) {
    let profile = Profile::nata2();
    let mut g = c.benchmark_group("predict");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    let p = plan();
    g.bench_function("predict_61x12x60s_no_bisect", |b| {
        b.iter(|| black_box(predict(&profile, black_box(&p)).unwrap()))
    });
    let full = PredictPlan {
        stop_on_repeat: false,
        ..plan()
    };
    g.bench_function("predict_61x12x60s_no_bisect_full_runs", |b| {
        b.iter(|| black_box(predict(&profile, black_box(&full)).unwrap()))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
