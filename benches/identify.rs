//! The identification's fits over a whole rehearsed session (about two and a half minutes of
//! 1 kHz data, every step): the target is under 100 ms.

use criterion::{Criterion, criterion_group, criterion_main};
use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Profile};
use flutterlab::record::{Recorder, Recording};
use flutterlab::session::identify::{self as id, StepRecords};
use flutterlab::session::{Acquisition, RecordSink, SimSource};
use std::hint::black_box;

fn session() -> (
    StepRecords,
    Option<flutterlab::analysis::identify::Estimate>,
) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.mcap");
    let p = Profile::nata2();
    let model = ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62));
    let (prof, file) = (p.clone(), path.clone());
    let factory: flutterlab::session::RecorderFactory = Box::new(move |src| {
        Ok(Box::new(Recorder::create(&file, &prof, src)?) as Box<dyn RecordSink>)
    });
    let mut acq =
        Acquisition::new(Box::new(SimSource::new(&p, model))).with_recorder(factory, true);
    id::rehearse(&mut acq, &p, p.inertia.m_h_kg, 900.0).unwrap();
    acq.finish();
    id::recorded_session(&Recording::open(&path).unwrap()).unwrap()
}

fn bench(c: &mut Criterion) {
    let p = Profile::nata2();
    let (records, mass) = session();
    let samples: usize = records.iter().map(|(_, r)| r.len()).sum();
    eprintln!(
        "identification fits: {} steps, {samples} samples",
        records.len()
    );
    c.bench_function("identify_fit_whole_session", |b| {
        b.iter(|| black_box(id::fit_offline(records.clone(), mass, &p)))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
