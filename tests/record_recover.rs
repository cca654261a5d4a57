//! Cut recordings (writer killed mid-chunk, disk full) stay readable up to the last closed
//! chunk and are made whole again by `recover`; bad files give clear errors.

mod record_support;

use flutterlab::model::Profile;
use flutterlab::record::{Event, RecordError, RecordOptions, Recorder, Recording, recover};
use flutterlab::sim::Sample;
use record_support::Synth;
use std::io::{self, Write};
use std::path::Path;
use std::sync::{Arc, Mutex};

/// A file the test can look at while the recorder still has it open.
#[derive(Clone, Default)]
struct Shared(Arc<Mutex<Vec<u8>>>);

impl Write for Shared {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

/// A disk that fills up after `room` bytes (the test keeps a handle on its contents).
struct Tiny {
    disk: Shared,
    room: usize,
}

impl Write for Tiny {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let mut got = self.disk.0.lock().unwrap();
        let free = self.room - got.len();
        if free == 0 {
            return Err(io::Error::from_raw_os_error(28)); // ENOSPC
        }
        let n = buf.len().min(free);
        got.extend_from_slice(&buf[..n]);
        Ok(n)
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

fn assert_prefix(recovered: &[Sample], written: &[Sample]) {
    assert!(recovered.len() <= written.len());
    for (i, (a, b)) in recovered.iter().zip(written).enumerate() {
        assert_eq!(a.t_s.to_bits(), b.t_s.to_bits(), "sample {i}");
        assert_eq!(a.counts, b.counts, "sample {i}");
        assert_eq!(
            a.values.map(f64::to_bits),
            b.values.map(f64::to_bits),
            "sample {i}"
        );
    }
}

/// Chunk record offsets (opcode 0x06) of a file, walking the top-level records.
fn chunk_offsets(bytes: &[u8]) -> Vec<(usize, usize)> {
    let mut pos = 8;
    let mut v = Vec::new();
    while pos + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        if pos + 9 + len > bytes.len() {
            break;
        }
        if bytes[pos] == 0x06 {
            v.push((pos, pos + 9 + len));
        }
        pos += 9 + len;
    }
    v
}

#[test]
fn writer_killed_mid_chunk_loses_at_most_the_last_second() {
    let profile = Profile::nata2();
    let mut synth = Synth::new(&profile);
    let samples = synth.take(3600);
    let file = Shared::default();
    let mut rec = Recorder::new(
        file.clone(),
        Path::new("live.mcap"),
        &profile,
        "sim",
        RecordOptions::default(),
    )
    .unwrap();
    for s in &samples {
        rec.write_sample(s).unwrap();
    }
    rec.write_event(
        3.5,
        &Event::Marker {
            note: "kept?".into(),
        },
    )
    .unwrap();
    // The process dies now: what is on disk is what the recorder handed over.
    let snapshot = file.0.lock().unwrap().clone();
    assert_eq!(snapshot.len() as u64, rec.bytes_written());
    let chunks = chunk_offsets(&snapshot);
    assert_eq!(chunks.len(), 3, "chunks for 0-1, 1-2, 2-3 s are closed");
    let dir = tempfile::tempdir().unwrap();

    // As the file stands (no summary, no footer): readable up to its last closed chunk.
    let whole = dir.path().join("whole-chunks.mcap");
    std::fs::write(&whole, &snapshot).unwrap();
    let e = Recording::open(&whole)
        .err()
        .expect("incomplete")
        .to_string();
    assert!(
        e.contains("whole-chunks.mcap") && e.contains("incomplete") && e.contains("recover"),
        "{e}"
    );
    let partial = Recording::open_partial(&whole).unwrap();
    let got = partial.read_samples().unwrap();
    assert_eq!(got.len(), 3000);
    assert_prefix(&got, &samples);
    assert!(!partial.info().complete);

    // Cut in the middle of the third chunk (killed while writing it).
    let (c3, c3_end) = chunks[2];
    let cut_at = (c3 + c3_end) / 2;
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &snapshot[..cut_at]).unwrap();
    let out = dir.path().join("cut.recovered.mcap");
    let report = recover(&cut, &out).unwrap();
    assert!(!report.input_was_complete);
    assert_eq!(report.samples_recovered, 2000);
    assert_eq!(report.chunks_recovered, 2);
    assert_eq!(report.bytes_dropped, (cut_at - c3) as u64);
    assert_eq!(report.last_sample_t_s, Some(samples[1999].t_s));
    assert_eq!(report.messages_per_topic["/profile"], 1);
    let t = report.truncation.as_ref().unwrap();
    assert_eq!(t.at_byte, c3 as u64);
    assert!(
        t.reason.contains("chunk record is cut short"),
        "{}",
        t.reason
    );
    // Killed while writing the third chunk: that happens when the sample at 3.000 s arrives
    // (the chunk spans a second), so what is lost is that chunk, one second, no more.
    // Of the 3000 samples before then, 1000 (one second at 1 kHz) are lost.
    assert_eq!(samples[3000].t_s, 3.0);
    let lost = 3000 - report.samples_recovered;
    assert!(lost <= 1000, "lost {lost} samples");
    // Killed with the file as it stood (three chunks closed, 600 samples in memory): 0.6 s.
    let kept = partial.read_samples().unwrap().last().unwrap().t_s;
    let lost_s = samples.last().unwrap().t_s - kept;
    assert!(lost_s < 1.0, "lost {lost_s} s");
    let fixed = Recording::open(&out).expect("recovered file is whole");
    assert!(fixed.truncation().is_none());
    let got = fixed.read_samples().unwrap();
    assert_eq!(got.len(), 2000);
    assert_prefix(&got, &samples);
    assert_eq!(fixed.profile().unwrap(), profile);
    // And the standard MCAP reader reads it with its summary.
    let bytes = std::fs::read(&out).unwrap();
    assert_eq!(report.output_bytes, bytes.len() as u64);
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert_eq!(
        summary.stats.unwrap().message_count,
        report.messages_recovered
    );
    let mut streamed = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic == "/samples" {
            if m.channel.message_encoding == "cdr" {
                streamed += 1;
            } else {
                let body: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
                streamed += body["t_s"].as_array().unwrap().len();
            }
        }
    }
    assert_eq!(streamed, 2000);

    // The writer goes on and finishes: the whole file has everything.
    rec.finish().unwrap();
    let full = file.0.lock().unwrap().clone();
    let done = dir.path().join("done.mcap");
    std::fs::write(&done, &full).unwrap();
    let r = Recording::open(&done).unwrap();
    assert_eq!(r.sample_count(), 3600);
    assert_eq!(r.markers()[0].note, "kept?");
}

#[test]
fn recovering_cuts_at_every_kind_of_place() {
    let profile = Profile::nata2();
    let samples = Synth::new(&profile).take(2500);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut rec = Recorder::create(&path, &profile, "sim").unwrap();
    for s in &samples {
        rec.write_sample(s).unwrap();
    }
    rec.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let chunks = chunk_offsets(&bytes);
    assert_eq!(chunks.len(), 3);
    // Cut lengths: inside the header, after each chunk, inside every chunk, and the whole file.
    let mut cuts = vec![12, chunks[0].0, bytes.len() - 3, bytes.len()];
    for &(a, b) in &chunks {
        cuts.extend([a + 5, a + 40, (a + b) / 2, b - 1, b]);
    }
    for cut in cuts {
        let input = dir.path().join(format!("cut-{cut}.mcap"));
        std::fs::write(&input, &bytes[..cut]).unwrap();
        let out = dir.path().join(format!("cut-{cut}.recovered.mcap"));
        let whole_chunks = chunks.iter().filter(|c| c.1 <= cut).count();
        let expect = (whole_chunks * 1000).min(2500);
        if whole_chunks == 0 {
            // Nothing before the first whole chunk: an error, and no output file.
            let e = recover(&input, &out).unwrap_err();
            assert!(matches!(e, RecordError::NothingRecovered { .. }), "{e:?}");
            assert!(!out.exists(), "cut at {cut}");
            continue;
        }
        let report = recover(&input, &out).unwrap();
        assert_eq!(report.samples_recovered as usize, expect, "cut at {cut}");
        let fixed = Recording::open(&out).unwrap();
        let got = fixed.read_samples().unwrap();
        assert_eq!(got.len(), expect, "cut at {cut}");
        assert_prefix(&got, &samples);
        assert_eq!(report.input_was_complete, cut == bytes.len());
        if cut == bytes.len() || cut == bytes.len() - 3 {
            assert_eq!(
                report.bytes_dropped, 0,
                "cut at {cut}: only the summary is lost"
            );
        }
    }
}

#[test]
fn disk_full_returns_an_error_and_what_was_written_stays_readable() {
    let profile = Profile::nata2();
    let samples = Synth::new(&profile).take(6000);
    // Room for three chunks and 2000 bytes of the fourth.
    let probe = Shared::default();
    let mut rec = Recorder::new(
        probe.clone(),
        Path::new("p"),
        &profile,
        "sim",
        RecordOptions::default(),
    )
    .unwrap();
    for s in &samples[..3001] {
        rec.write_sample(s).unwrap();
    }
    let room = probe.0.lock().unwrap().len() + 2000;
    drop(rec);

    let disk = Shared::default();
    let tiny = Tiny {
        disk: disk.clone(),
        room,
    };
    let mut rec = Recorder::new(
        tiny,
        Path::new("/mnt/tiny/run.mcap"),
        &profile,
        "sim",
        RecordOptions::default(),
    )
    .unwrap();
    let mut failed_at = None;
    for (i, s) in samples.iter().enumerate() {
        if let Err(e) = rec.write_sample(s) {
            let msg = e.to_string();
            assert!(matches!(e, RecordError::Write { .. }), "{e:?}");
            assert!(msg.contains("/mnt/tiny/run.mcap"), "{msg}");
            assert!(msg.to_lowercase().contains("no space left"), "{msg}");
            failed_at = Some(i);
            break;
        }
    }
    assert_eq!(
        failed_at,
        Some(4000),
        "closing the fourth chunk fills the disk"
    );
    assert!(rec.has_failed());
    // Later writes say the recording stopped; finishing fails too.
    let e = rec.write_sample(&samples[4001]).unwrap_err();
    assert!(matches!(e, RecordError::Stopped { .. }), "{e:?}");
    assert!(
        e.to_string()
            .contains("stopped after an earlier write error"),
        "{e}"
    );
    assert!(
        rec.write_event(
            5.0,
            &Event::Alarm {
                message: "x".into()
            }
        )
        .is_err()
    );
    assert!(matches!(rec.finish(), Err(RecordError::Stopped { .. })));

    // What reached the disk: three whole chunks and a cut fourth one.
    let bytes = disk.0.lock().unwrap().clone();
    assert_eq!(bytes.len(), room);
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("full.mcap");
    std::fs::write(&p, &bytes).unwrap();
    let partial = Recording::open_partial(&p).unwrap();
    let got = partial.read_samples().unwrap();
    assert_eq!(got.len(), 3000);
    assert_prefix(&got, &samples);
    let out = dir.path().join("full.recovered.mcap");
    let report = recover(&p, &out).unwrap();
    assert_eq!(report.samples_recovered, 3000);
    assert_eq!(Recording::open(&out).unwrap().sample_count(), 3000);
}

#[test]
fn bad_files_give_errors_naming_the_file_and_the_place() {
    let dir = tempfile::tempdir().unwrap();
    // Not an MCAP file.
    let p = dir.path().join("notes.txt");
    std::fs::write(&p, "hello, this is not a recording").unwrap();
    let e = Recording::open(&p).err().unwrap().to_string();
    assert!(
        e.contains("notes.txt") && e.contains("not an MCAP file"),
        "{e}"
    );
    let e = recover(&p, &dir.path().join("x.mcap"))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("not an MCAP file"), "{e}");
    // Missing file.
    let e = Recording::open(&dir.path().join("nope.mcap"))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("nope.mcap") && e.contains("cannot read"), "{e}");

    // A flipped byte inside a chunk: the chunk CRC catches it, naming the chunk.
    let profile = Profile::nata2();
    let samples = Synth::new(&profile).take(2500);
    let good = dir.path().join("good.mcap");
    let mut rec = Recorder::create(&good, &profile, "sim").unwrap();
    for s in &samples {
        rec.write_sample(s).unwrap();
    }
    rec.finish().unwrap();
    let mut bytes = std::fs::read(&good).unwrap();
    let chunks = chunk_offsets(&bytes);
    let (a, b) = chunks[1];
    bytes[(a + b) / 2] ^= 0x5a;
    let p = dir.path().join("flipped.mcap");
    std::fs::write(&p, &bytes).unwrap();
    let e = match Recording::open(&p) {
        Err(e) => e.to_string(),
        Ok(r) => r
            .read_samples()
            .expect_err("corruption is reported")
            .to_string(),
    };
    assert!(
        e.contains("flipped.mcap") && e.contains(&format!("chunk at byte {a}")),
        "{e}"
    );
    // Recovery drops that chunk and keeps the others.
    let out = dir.path().join("flipped.recovered.mcap");
    let report = recover(&p, &out).unwrap();
    assert_eq!(report.chunks_dropped, 1);
    assert_eq!(report.samples_recovered, 1500);
    assert_eq!(report.bytes_dropped, (b - a) as u64);

    // A sample that is not what the schema says: the message index and topic are named.
    let p = dir.path().join("badjson.mcap");
    let one = br#"{"t_s":0.0,"counts":[1,2,3,4,5,6,7,8],"values":[1,2,3,4,5,6,7,8]}"#;
    let bad = br#"{"t_s":0.001,"counts":[1,2,3],"values":[1,2,3,4,5,6,7,8]}"#;
    file_with_samples(&p, "flutterlab.Sample", &[one, one, bad, one]);
    // The file opens (its times read); the bad message is reported as the samples are read.
    let r = Recording::open(&p).unwrap();
    assert_eq!(r.sample_count(), 4);
    let e = r.read_samples().err().unwrap().to_string();
    assert!(
        e.contains("badjson.mcap")
            && e.contains("message #2 on /samples")
            && e.contains("bad sample JSON"),
        "{e}"
    );
    // Recovering over the input is refused.
    let e = recover(&good, &good).err().unwrap().to_string();
    assert!(e.contains("over its input"), "{e}");
}

/// Writes a file whose `/samples` channel has schema `schema_name` and these message bodies.
fn file_with_samples(p: &std::path::Path, schema_name: &str, bodies: &[&[u8]]) {
    let mut w =
        mcap::Writer::new(std::io::BufWriter::new(std::fs::File::create(p).unwrap())).unwrap();
    let sid = w.add_schema(schema_name, "jsonschema", b"{}").unwrap();
    let cid = w
        .add_channel(sid, "/samples", "json", &Default::default())
        .unwrap();
    for (i, d) in bodies.iter().enumerate() {
        let h = mcap::records::MessageHeader {
            channel_id: cid,
            sequence: i as u32,
            log_time: i as u64,
            publish_time: i as u64,
        };
        w.write_to_known_channel(&h, d).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn bad_sample_blocks_are_reported_with_their_place() {
    let dir = tempfile::tempdir().unwrap();
    let cols = |n: usize| {
        let c = vec!["1"; n].join(",");
        format!(
            r#"{{"plunge":[{c}],"pitch":[{c}],"balance_fy":[{c}],"balance_tz":[{c}],"accel_h":[{c}],"accel_a":[{c}],"pitot":[{c}],"sniffer":[{c}]}}"#
        )
    };
    let good = format!(
        r#"{{"t_s":[0.0,0.001],"counts":{},"values":{}}}"#,
        cols(2),
        cols(2)
    );
    let short = format!(
        r#"{{"t_s":[0.002,0.003],"counts":{},"values":{}}}"#,
        cols(2),
        cols(1)
    );
    let empty = format!(r#"{{"t_s":[],"counts":{}}}"#, cols(0));
    let unknown = format!(r#"{{"t_s":[0.002],"counts":{},"volts":[]}}"#, cols(1));
    let p = dir.path().join("blocks.mcap");
    file_with_samples(
        &p,
        "flutterlab.SampleBlock",
        &[good.as_bytes(), short.as_bytes(), good.as_bytes()],
    );
    let r = Recording::open(&p).unwrap();
    assert_eq!(r.sample_count(), 6);
    let mut it = r.samples();
    assert_eq!(it.next().unwrap().unwrap().values[0], 1.0);
    assert_eq!(it.next().unwrap().unwrap().t_s, 0.001);
    let e = it.next().unwrap().unwrap_err().to_string();
    assert!(
        e.contains("blocks.mcap")
            && e.contains("message #1 on /samples")
            && e.contains("2 times but 1 plunge values"),
        "{e}"
    );
    assert!(it.next().is_none(), "iteration stops at the error");

    for (name, body, want) in [
        ("empty", &empty, "holds no samples"),
        ("unknown", &unknown, "unknown field `volts`"),
    ] {
        let p = dir.path().join(format!("{name}.mcap"));
        file_with_samples(&p, "flutterlab.SampleBlock", &[body.as_bytes()]);
        let e = Recording::open(&p).err().unwrap().to_string();
        assert!(
            e.contains(&format!("{name}.mcap"))
                && e.contains("message #0 on /samples")
                && e.contains(want),
            "{e}"
        );
    }
    let p = dir.path().join("other.mcap");
    file_with_samples(&p, "acme.Telemetry", &[good.as_bytes()]);
    let e = Recording::open(&p).err().unwrap().to_string();
    assert!(
        e.contains("other.mcap")
            && e.contains("schema `acme.Telemetry`")
            && e.contains("flutterlab.SampleBlock"),
        "{e}"
    );
    // Recovery counts the samples of the blocks it can read.
    let out = dir.path().join("blocks.recovered.mcap");
    let report = recover(&dir.path().join("blocks.mcap"), &out).unwrap();
    assert_eq!(report.samples_recovered, 6);
    assert_eq!(report.last_sample_t_s, Some(0.001));
}

#[test]
fn a_quiet_source_still_gets_its_chunk_to_disk_on_the_timer() {
    // Ten samples and a marker, then nothing (a silent link): the open chunk reaches the
    // output once it has been open a chunk period, without another write. The timer's clock
    // is given (`flush_if_due_at`), so nothing here depends on how fast the test runs: with
    // an hour's chunk period the chunk is not due now, and is due an hour from now.
    use std::time::{Duration, Instant};
    const PERIOD_S: f64 = 3600.0;
    let profile = Profile::nata2();
    let samples = Synth::new(&profile).take(10);
    let file = Shared::default();
    let options = RecordOptions {
        chunk_period_s: PERIOD_S,
        ..RecordOptions::default()
    };
    let mut rec = Recorder::new(
        file.clone(),
        Path::new("quiet.mcap"),
        &profile,
        "rig",
        options,
    )
    .unwrap();
    for s in &samples {
        rec.write_sample(s).unwrap();
    }
    rec.write_event(
        0.009,
        &Event::Marker {
            note: "quiet".into(),
        },
    )
    .unwrap();
    let now = Instant::now();
    assert!(!rec.flush_if_due().unwrap(), "not yet due");
    assert!(!rec.flush_if_due_at(now).unwrap(), "not yet due");
    let before = rec.bytes_written();
    let later = now + Duration::from_secs_f64(PERIOD_S);
    assert!(rec.flush_if_due_at(later).unwrap(), "due");
    assert!(rec.bytes_written() > before);
    assert!(!rec.flush_if_due_at(later).unwrap(), "nothing open");
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("quiet.mcap");
    std::fs::write(&p, file.0.lock().unwrap().as_slice()).unwrap();
    let r = Recording::open_partial(&p).unwrap();
    assert_eq!(r.read_samples().unwrap().len(), 10);
    assert_eq!(r.markers()[0].note, "quiet");
}
