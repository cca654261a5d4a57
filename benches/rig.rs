//! Rig link benchmarks: decoder throughput (target: at least 50 MB/s on one core), the link's
//! decode-and-convert throughput, and the latency from a write on the pty master to the
//! sample event at 2 kHz (target: under 5 ms).

use criterion::{Criterion, Throughput};
use flutterlab::model::Profile;
use flutterlab::rig::protocol::encode_frame;
use flutterlab::rig::{Body, Decoder, Frame, LinkConfig, LinkCore, LinkEvent, RawSample, RigLink};
use flutterlab::sim::channels::{Calibration, N_CHANNELS};
use std::hint::black_box;
use std::io::Write;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

fn stream(n: usize) -> Vec<u8> {
    let mut v = Vec::new();
    for i in 0..n {
        let counts: [i32; N_CHANNELS] =
            std::array::from_fn(|c| ((i * 7919 + c * 104_729) % 200_001) as i32 - 100_000);
        let f = Frame {
            seq: i as u32,
            body: Body::Sample(RawSample::new(i as u64 * 500, &counts)),
        };
        encode_frame(&f, &mut v).unwrap();
    }
    v
}

fn bench_decoder(c: &mut Criterion) {
    let data = stream(20_000);
    let mut g = c.benchmark_group("rig");
    g.throughput(Throughput::Bytes(data.len() as u64));
    g.bench_function("decoder_4k_chunks", |b| {
        b.iter(|| {
            let mut d = Decoder::new();
            let mut n = 0u64;
            for chunk in data.chunks(4096) {
                d.feed(chunk, |r| n += r.is_ok() as u64);
            }
            black_box(n)
        })
    });
    let p = Profile::nata2();
    let cal = Calibration::from_profile(&p);
    g.bench_function("link_core_decode_convert", |b| {
        b.iter(|| {
            let mut core = LinkCore::new(cal, Default::default(), 1.225);
            let mut n = 0u64;
            for chunk in data.chunks(4096) {
                core.feed(chunk, |e| n += matches!(e, LinkEvent::Sample(_)) as u64);
            }
            black_box(n)
        })
    });
    g.finish();
}

/// Streams 2 kHz sample frames into a pty master for `secs` and measures, for every sample,
/// the time from its write to the arrival of its event out of the RigLink channel.
fn latency_at_2khz(secs: f64) {
    let (mut master, slave) = serialport::TTYPort::pair().expect("pty pair");
    let path = serialport::SerialPort::name(&slave).expect("slave name");
    let p = Profile::nata2();
    let mut cfg = LinkConfig::from_profile(&path, 921_600, &p);
    cfg.auto_start = false;
    let mut link = RigLink::open_with(cfg).expect("open slave");
    let n = (secs * 2000.0) as usize;
    let written: Arc<Mutex<Vec<Option<Instant>>>> = Arc::new(Mutex::new(vec![None; n]));
    let w2 = written.clone();
    let writer = std::thread::spawn(move || {
        let start = Instant::now();
        let mut buf = Vec::with_capacity(64);
        for i in 0..n {
            let due = start + Duration::from_micros(500 * i as u64);
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            }
            buf.clear();
            let f = Frame {
                seq: i as u32,
                body: Body::Sample(RawSample::new(500 * i as u64, &[1; N_CHANNELS])),
            };
            encode_frame(&f, &mut buf).unwrap();
            w2.lock().unwrap()[i] = Some(Instant::now());
            master.write_all(&buf).unwrap();
        }
        master
    });
    let mut lat = Vec::with_capacity(n);
    // Blocking receive: a spinning consumer would take a core from the reader thread.
    let mut rx = link.take_events().unwrap();
    let mut seen = 0u64;
    while (seen as usize) < n {
        match rx.blocking_recv() {
            Some(LinkEvent::Gap { lost }) => seen += lost,
            Some(LinkEvent::Sample(s)) => {
                seen += 1;
                let now = Instant::now();
                let i = (s.t_s / 5e-4).round() as usize;
                if let Some(Some(t)) = written.lock().unwrap().get(i) {
                    lat.push(now.duration_since(*t).as_secs_f64() * 1e3);
                }
            }
            Some(_) => {}
            None => break,
        }
    }
    let _master = writer.join().unwrap();
    let stats = link.close();
    lat.sort_by(f64::total_cmp);
    let q = |f: f64| lat[((lat.len() - 1) as f64 * f) as usize];
    println!(
        "rig/latency_2khz: {} samples over {secs} s, lost {}: p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
        lat.len(),
        stats.samples_lost,
        q(0.5),
        q(0.99),
        lat[lat.len() - 1]
    );
}

fn main() {
    let mut c = Criterion::default().configure_from_args();
    bench_decoder(&mut c);
    c.final_summary();
    latency_at_2khz(5.0);
}
