//! Recorder -> file -> reader: samples bit-exact and in order, events, markers, analysis,
//! profile, time base, chunking; standard MCAP reading of the same file.

mod record_support;

use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Profile};
use flutterlab::record::{
    Axis, Event, RecordOptions, Recorder, Recording, SAMPLES_TOPIC, SampleEncoding, TimedEvent,
};
use flutterlab::sim::{Channel, Sample};
use record_support::Synth;
use serde::Serialize;
use std::path::Path;

#[derive(Serialize)]
struct Report {
    state: &'static str,
    plunge_amplitude_m: f64,
    frequency_hz: Option<f64>,
}

fn all_events() -> Vec<Event> {
    vec![
        Event::SpeedSet { u_m_s: 11.0 },
        Event::Kick {
            axis: Axis::Plunge,
            size: 0.01,
        },
        Event::Lock {
            axis: Axis::Pitch,
            locked: true,
        },
        Event::Lock {
            axis: Axis::Pitch,
            locked: false,
        },
        Event::Marker {
            note: "LCO onset, \"quoted\" note".into(),
        },
        Event::Alarm {
            message: "plunge amplitude over 40 mm".into(),
        },
        Event::ModelChanged {
            model: ModelConfig::nonlinear(AeroModel::new(AeroKind::Peters)),
        },
        Event::Gap {
            lost_samples: 17,
            reason: "CRC errors".into(),
        },
        Event::Note {
            text: "second run".into(),
        },
        Event::LinkLost {
            reason: "port closed".into(),
        },
        Event::Reconnected,
        Event::Gust { gust_rad: 0.02 },
        Event::Command {
            text: "hand hold-plunge 0".into(),
        },
        Event::Marker { note: "end".into() },
    ]
}

/// Writes `n` samples, every event once (spread over the run) and a report per second.
/// A run in the JSON block format of earlier builds (which must keep reading).
fn write_run(path: &Path, n: usize, time_zero: Option<u64>) -> (Vec<Sample>, Vec<TimedEvent>) {
    write_run_as(path, n, time_zero, SampleEncoding::JsonBlocks)
}

fn write_run_as(
    path: &Path,
    n: usize,
    time_zero: Option<u64>,
    sample_encoding: SampleEncoding,
) -> (Vec<Sample>, Vec<TimedEvent>) {
    let profile = Profile::nata2();
    let mut synth = Synth::new(&profile);
    let samples = synth.take(n);
    let options = RecordOptions {
        time_zero_unix_ns: time_zero,
        sample_encoding,
        ..RecordOptions::default()
    };
    let mut rec = Recorder::create_with(path, &profile, "test synth", options).unwrap();
    let events = all_events();
    let every = n / events.len();
    let mut written = Vec::new();
    let mut ev = events.into_iter();
    for (i, s) in samples.iter().enumerate() {
        rec.write_sample(s).unwrap();
        if i % every == 0
            && let Some(e) = ev.next()
        {
            rec.write_event(s.t_s, &e).unwrap();
            written.push(TimedEvent {
                t_s: s.t_s,
                event: e,
            });
        }
        if i % 1000 == 999 {
            let report = Report {
                state: "lco",
                plunge_amplitude_m: 0.012,
                frequency_hz: Some(2.5),
            };
            rec.write_analysis(s.t_s, &report).unwrap();
        }
    }
    assert_eq!(rec.samples_written(), n as u64);
    let span = samples.last().unwrap().t_s - samples[0].t_s;
    assert_eq!(rec.duration_s(), span);
    rec.finish().unwrap();
    (samples, written)
}

#[test]
fn every_sample_reads_back_bit_exact_and_in_order() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("logs").join("run.mcap");
    let (samples, events) = write_run(&path, 5000, None);
    let rec = Recording::open(&path).unwrap();
    assert!(rec.truncation().is_none());
    let back = rec.read_samples().unwrap();
    assert_eq!(back.len(), samples.len());
    for (i, (a, b)) in samples.iter().zip(&back).enumerate() {
        assert_eq!(a.t_s.to_bits(), b.t_s.to_bits(), "t of sample {i}");
        assert_eq!(a.counts, b.counts, "counts of sample {i}");
        for ch in 0..8 {
            assert_eq!(
                a.values[ch].to_bits(),
                b.values[ch].to_bits(),
                "value {ch} of sample {i}: {} vs {}",
                a.values[ch],
                b.values[ch]
            );
        }
    }
    // Events and markers come back equal, with their times.
    assert_eq!(rec.events(), events.as_slice());
    let markers = rec.markers();
    assert_eq!(markers.len(), 2);
    assert_eq!(markers[0].note, "LCO onset, \"quoted\" note");
    assert_eq!(
        markers[0].t_s,
        events
            .iter()
            .find(|e| matches!(e.event, Event::Marker { .. }))
            .unwrap()
            .t_s
    );
    assert_eq!(markers[1].note, "end");
    // Analysis reports, the profile, counts per topic.
    assert_eq!(rec.analysis().len(), 5);
    assert_eq!(rec.analysis()[0].t_s, samples[999].t_s);
    assert_eq!(rec.analysis()[0].report["state"], "lco");
    assert_eq!(rec.analysis()[0].report["frequency_hz"], 2.5);
    assert_eq!(rec.profile().unwrap(), Profile::nata2());
    let pr = rec.profile_record().unwrap();
    assert_eq!(pr.source, "test synth");
    assert_eq!(pr.name, "NATA II (Table 3)");
    assert_eq!(pr.profile["rig"]["sample_rate_hz"], 1000.0);
    assert_eq!(
        rec.calibration().unwrap(),
        flutterlab::sim::Calibration::from_profile(&Profile::nata2())
    );
    // Samples travel in blocks of at most 50, cut short before each event and report.
    let counts = rec.topic_counts();
    let blocks = counts["/samples"];
    let cuts = (events.len() + 5) as u64;
    assert!(
        (5000 / 50..=5000 / 50 + cuts).contains(&blocks),
        "{blocks} sample messages"
    );
    assert_eq!(counts["/events"], events.len() as u64);
    assert_eq!(counts["/analysis"], 5);
    assert_eq!(counts["/profile"], 1);
    let names: Vec<String> = Channel::ALL.iter().map(|c| c.name().to_string()).collect();
    assert_eq!(rec.channel_names(), names);
    // Info.
    let info = rec.info();
    assert!(info.complete);
    assert_eq!(info.samples, 5000);
    assert_eq!(info.first_t_s, Some(0.0));
    assert_eq!(info.last_t_s, Some(samples[4999].t_s));
    assert!((info.duration_s - 4.999).abs() < 1e-12);
    assert!((info.sample_rate_hz.unwrap() - 1000.0).abs() < 1e-9);
    assert_eq!(info.nominal_sample_rate_hz, Some(1000.0));
    assert_eq!(info.profile_name.as_deref(), Some("NATA II (Table 3)"));
    assert_eq!(info.channels.len(), 9, "eight channels and the flap");
    assert_eq!(info.channels[0].name, "plunge");
    assert_eq!(info.channels[0].unit, "m");
    assert_eq!(info.channels[0].scale, 5.0e-6);
    assert_eq!(info.markers.len(), 2);
    assert_eq!(info.events, events.len() as u64);
    // Chunks close every second of sample time: 5 s of samples give at least 5 chunks.
    assert!(info.chunks >= 5, "{} chunks", info.chunks);
}

#[test]
fn standard_mcap_reader_sees_json_with_jsonschema_and_the_time_base() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let zero = 1_797_125_400_000_000_000u64;
    let (samples, _) = write_run(&path, 2500, Some(zero));
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("summary present");
    let stats = summary.stats.as_ref().unwrap();
    assert!(stats.chunk_count >= 3);
    let mut topics: Vec<&str> = summary
        .channels
        .values()
        .map(|c| c.topic.as_str())
        .collect();
    topics.sort();
    assert_eq!(topics, ["/analysis", "/events", "/profile", "/samples"]);
    for c in summary.channels.values() {
        assert_eq!(c.message_encoding, "json");
        let s = c.schema.as_ref().unwrap();
        assert_eq!(s.encoding, "jsonschema");
        let doc: serde_json::Value = serde_json::from_slice(&s.data).unwrap();
        assert_eq!(doc["$schema"], "http://json-schema.org/draft-07/schema#");
        assert_eq!(doc["type"], "object");
    }
    let cal = flutterlab::sim::Calibration::from_profile(&Profile::nata2());
    let mut n = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let body: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        let t = match &body["t_s"] {
            serde_json::Value::Array(ts) => ts[0].as_f64().unwrap(),
            other => other.as_f64().unwrap(),
        };
        assert_eq!(m.log_time, zero + (t * 1e9).round() as u64);
        assert_eq!(m.publish_time, m.log_time);
        if m.channel.topic == SAMPLES_TOPIC {
            // Columns by channel name: counts exact, values within 1/200 of a count.
            let ts = body["t_s"].as_array().unwrap();
            assert!(!ts.is_empty() && ts.len() <= 50, "{} samples", ts.len());
            for (k, t) in ts.iter().enumerate() {
                let s = &samples[n + k];
                assert_eq!(t.as_f64().unwrap().to_bits(), s.t_s.to_bits());
                for (i, ch) in Channel::ALL.iter().enumerate() {
                    let c = body["counts"][ch.name()][k].as_i64().unwrap();
                    assert_eq!(c, i64::from(s.counts[i]), "{} count", ch.name());
                    let v = body["values"][ch.name()][k].as_f64().unwrap();
                    assert!(
                        (v - s.values[i]).abs() <= cal.scale[i] / 200.0,
                        "{} value {v} for {}",
                        ch.name(),
                        s.values[i]
                    );
                }
            }
            n += ts.len();
        }
        if m.channel.topic == "/profile" {
            assert_eq!(body["time_zero_unix_ns"], zero);
            assert!(body["toml"].as_str().unwrap().contains("sample_rate_hz"));
        }
    }
    assert_eq!(n, samples.len());
    let rec = Recording::open(&path).unwrap();
    assert_eq!(rec.info().time_zero_unix_ns, Some(zero));
}

#[test]
fn time_zero_defaults_to_the_wall_clock_of_sample_time_zero() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let before = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64;
    let profile = Profile::nata2();
    let mut synth = Synth::new(&profile);
    let mut rec = Recorder::create(&path, &profile, "sim").unwrap();
    // Acquisition started 100 s before the recording.
    for mut s in synth.take(10) {
        s.t_s += 100.0;
        rec.write_sample(&s).unwrap();
    }
    rec.finish().unwrap();
    let after = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64;
    let info = Recording::open(&path).unwrap().info();
    let zero = info.time_zero_unix_ns.unwrap();
    let first_log = zero + 100_000_000_000;
    assert!(
        first_log >= before && first_log <= after,
        "{before} {first_log} {after}"
    );
    assert_eq!(info.first_t_s, Some(100.0));
}

#[test]
fn non_finite_input_is_refused_with_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let profile = Profile::nata2();
    let mut rec = Recorder::create(&path, &profile, "sim").unwrap();
    let mut s = Synth::new(&profile).next_sample();
    s.values[Channel::Pitot as usize] = f64::NAN;
    let e = rec.write_sample(&s).unwrap_err().to_string();
    assert!(
        e.contains("run.mcap") && e.contains("pitot") && e.contains("not finite"),
        "{e}"
    );
    let e = rec
        .write_event(f64::INFINITY, &Event::Reconnected)
        .unwrap_err()
        .to_string();
    assert!(e.contains("non-finite time"), "{e}");
    // The recorder goes on after refusing bad input.
    s.values[Channel::Pitot as usize] = 1.0;
    rec.write_sample(&s).unwrap();
    rec.finish().unwrap();
    assert_eq!(Recording::open(&path).unwrap().sample_count(), 1);
}

#[test]
fn an_empty_recording_is_valid() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("empty.mcap");
    Recorder::create(&path, &Profile::hodges(), "sim")
        .unwrap()
        .finish()
        .unwrap();
    let rec = Recording::open(&path).unwrap();
    let info = rec.info();
    assert_eq!(info.samples, 0);
    assert_eq!(info.duration_s, 0.0);
    assert_eq!(info.sample_rate_hz, None);
    assert_eq!(rec.profile().unwrap(), Profile::hodges());
}

#[test]
fn compact_samples_leave_out_derived_values_and_still_read_back_bit_exact() {
    let dir = tempfile::tempdir().unwrap();
    let profile = Profile::nata2();
    let mut samples = Synth::new(&profile).take(3000);
    // One sample whose values are not the calibration's (e.g. a device calibration).
    samples[1234].values[Channel::Pitot as usize] += 1e-3;
    let mut sizes = Vec::new();
    for compact in [false, true] {
        let path = dir.path().join(format!("compact-{compact}.mcap"));
        let options = RecordOptions {
            omit_derived_values: compact,
            sample_encoding: SampleEncoding::JsonBlocks,
            ..RecordOptions::default()
        };
        let mut rec = Recorder::create_with(&path, &profile, "sim", options).unwrap();
        for s in &samples {
            rec.write_sample(s).unwrap();
        }
        rec.finish().unwrap();
        let back = Recording::open(&path).unwrap().read_samples().unwrap();
        assert_eq!(back.len(), samples.len());
        for (a, b) in samples.iter().zip(&back) {
            assert_eq!(a.counts, b.counts);
            assert_eq!(
                a.values.map(f64::to_bits),
                b.values.map(f64::to_bits),
                "t {}",
                a.t_s
            );
        }
        sizes.push(std::fs::metadata(&path).unwrap().len());
    }
    eprintln!(
        "3000 samples: {} bytes with values, {} compact",
        sizes[0], sizes[1]
    );
    assert!(sizes[1] < sizes[0]);
}

#[test]
fn written_values_are_short_decimals_and_blocks_of_one_also_read_back() {
    let dir = tempfile::tempdir().unwrap();
    let profile = Profile::nata2();
    let samples = Synth::new(&profile).take(1200);
    let mut sizes = Vec::new();
    for per in [1usize, 50] {
        let path = dir.path().join(format!("per-{per}.mcap"));
        let options = RecordOptions {
            samples_per_message: per,
            sample_encoding: SampleEncoding::JsonBlocks,
            ..RecordOptions::default()
        };
        let mut rec = Recorder::create_with(&path, &profile, "sim", options).unwrap();
        for s in &samples {
            rec.write_sample(s).unwrap();
        }
        rec.finish().unwrap();
        let r = Recording::open(&path).unwrap();
        assert_eq!(r.topic_counts()["/samples"], 1200usize.div_ceil(per) as u64);
        let back = r.read_samples().unwrap();
        assert_eq!(back.len(), samples.len());
        for (a, b) in samples.iter().zip(&back) {
            assert_eq!(a.t_s.to_bits(), b.t_s.to_bits());
            assert_eq!(a.counts, b.counts);
            assert_eq!(a.values.map(f64::to_bits), b.values.map(f64::to_bits));
        }
        sizes.push(std::fs::metadata(&path).unwrap().len());
        // The JSON carries no float noise such as 0.006730000000000001: every value has at
        // most the decimals of a hundredth of its channel's count.
        let bytes = std::fs::read(&path).unwrap();
        let m = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(Result::unwrap)
            .find(|m| m.channel.topic == SAMPLES_TOPIC)
            .unwrap();
        let body: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        let text = |v: &serde_json::Value| v.to_string();
        let pitch = text(&body["values"]["pitch"][0]);
        let decimals = pitch.split('.').nth(1).map_or(0, str::len);
        assert!(decimals <= 7, "pitch value {pitch}");
    }
    eprintln!(
        "1200 samples: {} bytes one a message, {} in blocks of 50",
        sizes[0], sizes[1]
    );
    assert!(sizes[1] * 4 < sizes[0] * 3, "{sizes:?}");
    // Out-of-range block sizes are refused, naming the file.
    for per in [0usize, 100_001] {
        let path = dir.path().join("bad.mcap");
        let options = RecordOptions {
            samples_per_message: per,
            ..RecordOptions::default()
        };
        let e = Recorder::create_with(&path, &profile, "sim", options)
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("bad.mcap") && e.contains("samples a message"),
            "{e}"
        );
    }
}

#[test]
fn cdr_samples_are_one_message_each_at_their_time_and_read_back_bit_exact() {
    // The default encoding: one ROS 2 CDR message a sample (a float32 field per channel in
    // engineering units), log time the sample's time; counts and values come back exact.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cdr.mcap");
    let zero = 1_797_125_400_000_000_000u64;
    let (samples, events) = write_run_as(&path, 3000, Some(zero), SampleEncoding::Cdr);
    let rec = Recording::open(&path).unwrap();
    let back = rec.read_samples().unwrap();
    assert_eq!(back.len(), samples.len());
    for (a, b) in samples.iter().zip(&back) {
        assert!((a.t_s - b.t_s).abs() < 1e-9, "{} vs {}", a.t_s, b.t_s);
        assert_eq!(a.counts, b.counts);
        assert_eq!(a.values.map(f64::to_bits), b.values.map(f64::to_bits));
    }
    assert_eq!(rec.events(), &events[..]);
    assert_eq!(rec.topic_counts()["/samples"], 3000);
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let ch = summary
        .channels
        .values()
        .find(|c| c.topic == "/samples")
        .unwrap();
    assert_eq!(ch.message_encoding, "cdr");
    let schema = ch.schema.as_ref().unwrap();
    assert_eq!(schema.encoding, "ros2msg");
    assert_eq!(schema.name, "flutterlab_msgs/msg/Sample");
    let def = String::from_utf8(schema.data.to_vec()).unwrap();
    assert!(
        def.contains("float32 plunge_m")
            && def.contains("float32 flap_rad")
            && def.contains("int64 t_ns"),
        "{def}"
    );
    let mut k = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic == "/samples" {
            // header 4, time 8, 9 channels of 4 (the flap's the ninth)
            assert_eq!(m.data.len(), 48);
            assert_eq!(m.log_time, zero + (samples[k].t_s * 1e9).round() as u64);
            k += 1;
        }
    }
    assert_eq!(k, 3000);
}

#[test]
fn a_sample_cdr_cannot_hold_exactly_goes_in_a_json_block_beside_it() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mixed.mcap");
    let profile = Profile::nata2();
    let mut samples = Synth::new(&profile).take(100);
    samples[40].values[2] += 1e-7; // not its count's value
    let mut rec = Recorder::create(&path, &profile, "sim").unwrap();
    for s in &samples {
        rec.write_sample(s).unwrap();
    }
    rec.finish().unwrap();
    let back = Recording::open(&path).unwrap().read_samples().unwrap();
    assert_eq!(back.len(), 100);
    assert_eq!(
        back[40].values[2].to_bits(),
        samples[40].values[2].to_bits()
    );
    for (a, b) in samples.iter().zip(&back) {
        assert_eq!(a.t_s.to_bits(), b.t_s.to_bits());
        assert_eq!(a.counts, b.counts);
    }
}
