//! Recorder throughput (samples/s) and file size (a 60 s recording at 1 kHz, extrapolated to
//! an hour: of synthetic samples, and of the simulator in LCO at 13 m/s); reader throughput.

#[path = "../tests/record_support/mod.rs"]
mod record_support;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Profile};
use flutterlab::record::{Event, RecordOptions, Recorder, Recording, SampleEncoding};
use flutterlab::sim::{Sample, Simulator};
use record_support::Synth;
use std::hint::black_box;
use std::path::Path;

/// Records `samples` (with a report per second and a few events) into memory.
fn record(samples: &[Sample], profile: &Profile) -> Vec<u8> {
    record_with(samples, profile, RecordOptions::default())
}

fn record_with(samples: &[Sample], profile: &Profile, options: RecordOptions) -> Vec<u8> {
    let mut rec = Recorder::new(
        Vec::with_capacity(8 << 20),
        Path::new("bench.mcap"),
        profile,
        "bench",
        options,
    )
    .unwrap();
    rec.write_event(0.0, &Event::SpeedSet { u_m_s: 11.0 })
        .unwrap();
    for (i, s) in samples.iter().enumerate() {
        rec.write_sample(s).unwrap();
        if i % 1000 == 999 {
            let report = serde_json::json!({ "state": "lco", "plunge_amplitude_m": 0.012,
                "pitch_amplitude_rad": 0.09, "frequency_hz": 2.5, "damping_ratio": null });
            rec.write_analysis(s.t_s, &report).unwrap();
        }
        if i % 10_000 == 5000 {
            rec.write_event(
                s.t_s,
                &Event::Marker {
                    note: format!("marker {i}"),
                },
            )
            .unwrap();
        }
    }
    rec.finish_into().unwrap()
}

fn bench(c: &mut Criterion) {
    let profile = Profile::nata2();
    let samples = Synth::new(&profile).take(60_000);

    // File size: 60 s at 1 kHz, extrapolated to an hour.
    let bytes = record(&samples, &profile);
    let per_hour = bytes.len() as f64 * 60.0;
    println!(
        "size: 60 s at 1 kHz = {} bytes ({:.1} bytes/sample); one hour = {:.1} MB (target < 150 MB)",
        bytes.len(),
        bytes.len() as f64 / samples.len() as f64,
        per_hour / 1e6
    );
    // The simulator in LCO at 13 m/s after a 5 mm kick (the busiest signals), 60 s once
    // settled: the figure the target is about.
    let mut sim = Simulator::new(
        &profile,
        ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62)),
    );
    sim.rig.set_speed(13.0).expect("in range");
    sim.rig.kick_plunge(0.005).expect("within the stops");
    for _ in 0..60_000 {
        sim.next();
    }
    let lco: Vec<Sample> = (0..60_000).map(|_| sim.next().1).collect();
    for (label, enc, per) in [
        (
            "CDR, one message a sample (default)",
            SampleEncoding::Cdr,
            1usize,
        ),
        ("JSON blocks of 50", SampleEncoding::JsonBlocks, 50),
        ("JSON, one message a sample", SampleEncoding::JsonBlocks, 1),
    ] {
        let t = std::time::Instant::now();
        let options = RecordOptions {
            samples_per_message: per,
            sample_encoding: enc,
            ..RecordOptions::default()
        };
        let n = record_with(&lco, &profile, options).len();
        println!(
            "simulator LCO at 13 m/s, {label}: {:.1} bytes/sample, {:.1} MB an hour at 1 kHz (target < 150 MB); {:.0} samples/s",
            n as f64 / lco.len() as f64,
            n as f64 * 60.0 / 1e6,
            lco.len() as f64 / t.elapsed().as_secs_f64()
        );
    }
    for level in [1, 3, 6, 9, 12, 15, 19] {
        let t = std::time::Instant::now();
        let options = RecordOptions {
            zstd_level: level,
            ..RecordOptions::default()
        };
        let n = record_with(&samples, &profile, options).len();
        println!(
            "size at zstd level {level:2}: {:.1} bytes/sample, {:.1} MB an hour at 1 kHz; {:.0} samples/s",
            n as f64 / samples.len() as f64,
            n as f64 * 60.0 / 1e6,
            samples.len() as f64 / t.elapsed().as_secs_f64()
        );
    }
    let dir = std::env::temp_dir().join(format!("flutterlab-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bench.mcap");
    std::fs::write(&path, &bytes).unwrap();

    let mut g = c.benchmark_group("record");
    g.sample_size(10);
    g.throughput(Throughput::Elements(samples.len() as u64));
    g.bench_function("write 60k samples (1 kHz, 60 s)", |b| {
        b.iter(|| black_box(record(black_box(&samples), &profile).len()))
    });
    g.bench_function("read 60k samples", |b| {
        b.iter(|| {
            let rec = Recording::open(&path).unwrap();
            let sum: f64 = rec.samples().map(|s| s.unwrap().values[0]).sum();
            black_box(sum)
        })
    });
    g.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, bench);
criterion_main!(benches);
