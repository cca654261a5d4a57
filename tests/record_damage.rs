//! Issue 22, recordings: `recover` checks the footer against what the scan finds, recovers
//! the profile when the first chunk is lost (the metadata copy, else the built-in profile,
//! each with a warning) and says what it could not recover; a file concatenated with itself
//! or cut short is never called complete, and every reader treats an incomplete file alike.

mod record_support;

use flutterlab::model::Profile;
use flutterlab::record::{RecordError, Recorder, Recording, recover};
use flutterlab::session::{ReplaySource, Source};
use flutterlab::sim::Sample;
use record_support::Synth;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn flutterlab(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flutterlab"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run flutterlab")
}

fn text(o: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// A finished recording of `seconds` of synthetic samples at 1 kHz, and its samples.
fn recording(dir: &Path, name: &str, seconds: usize) -> (PathBuf, Vec<Sample>) {
    let profile = Profile::nata2();
    let samples = Synth::new(&profile).take(seconds * 1000);
    let path = dir.join(name);
    let mut rec = Recorder::create(&path, &profile, "sim").unwrap();
    for s in &samples {
        rec.write_sample(s).unwrap();
    }
    rec.finish().unwrap();
    (path, samples)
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

/// Offset of the footer's summary start field (magic 8 bytes, footer record 29 bytes).
fn summary_start_field(len: usize) -> usize {
    len - 8 - 29 + 9
}

#[test]
fn recover_checks_the_footers_summary_offset_against_the_data() {
    // Issue 22: with the footer's summary offset overwritten by half the file length,
    // recover "recovered 9,999 samples, dropped 414,542 of 817,993 bytes" from an intact
    // 20,000-sample file.
    let dir = tempfile::tempdir().unwrap();
    let (path, samples) = recording(dir.path(), "whole.mcap", 20);
    let mut bytes = std::fs::read(&path).unwrap();
    let at = summary_start_field(bytes.len());
    let half = (bytes.len() / 2) as u64;
    bytes[at..at + 8].copy_from_slice(&half.to_le_bytes());
    let p = dir.path().join("bad-footer.mcap");
    std::fs::write(&p, &bytes).unwrap();

    let e = Recording::open(&p).err().expect("not complete");
    let msg = e.to_string();
    assert!(matches!(e, RecordError::Incomplete { .. }), "{msg}");
    assert!(msg.contains("summary offset"), "{msg}");
    let partial = Recording::open_partial(&p).unwrap();
    assert_eq!(partial.sample_count(), 20_000);
    assert!(!partial.info().complete);

    let out = dir.path().join("bad-footer.recovered.mcap");
    let report = recover(&p, &out).unwrap();
    assert_eq!(report.samples_recovered, 20_000, "{report:?}");
    assert_eq!((report.chunks_dropped, report.bytes_dropped), (0, 0));
    assert!(!report.input_was_complete);
    let t = report.truncation.as_ref().unwrap();
    assert!(t.reason.contains("summary offset"), "{t}");
    let got = Recording::open(&out).unwrap().read_samples().unwrap();
    assert_eq!(got.len(), samples.len());
    assert!(got.iter().zip(&samples).all(|(a, b)| a.t_s == b.t_s));

    let o = flutterlab(&["info", p.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("INCOMPLETE"), "{}", text(&o));
    assert!(stdout.contains("summary offset"), "{}", text(&o));
    let o = flutterlab(&[
        "recover",
        p.to_str().unwrap(),
        "--out",
        dir.path().join("r2.mcap").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("(20000 samples)"), "{}", text(&o));
    assert!(stdout.contains("dropped 0 bytes"), "{}", text(&o));
}

#[test]
fn a_file_concatenated_with_itself_is_not_complete() {
    let dir = tempfile::tempdir().unwrap();
    let (path, _) = recording(dir.path(), "once.mcap", 2);
    let once = std::fs::read(&path).unwrap();
    let twice = [once.as_slice(), once.as_slice()].concat();
    let p = dir.path().join("twice.mcap");
    std::fs::write(&p, &twice).unwrap();
    let info = Recording::open_partial(&p).unwrap().info();
    assert!(!info.complete, "{info:?}");
    let reason = &info.truncation.as_ref().unwrap().reason;
    assert!(reason.contains("appended"), "{reason}");
    assert!(Recording::open(&p).is_err());
    let o = flutterlab(&["info", p.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(!stdout.contains(", complete)"), "{}", text(&o));
    assert!(stdout.contains("INCOMPLETE"), "{}", text(&o));
    // The file itself still reads as complete.
    let o = flutterlab(&["info", path.to_str().unwrap()]);
    assert!(
        String::from_utf8_lossy(&o.stdout).contains(", complete)"),
        "{}",
        text(&o)
    );
}

/// Sets the byte at `at` to 0x55 (as `printf '\x55' | dd of=f bs=1 seek=AT conv=notrunc`),
/// or to 0xAA where it is 0x55 already.
fn damage(bytes: &mut [u8], at: usize) {
    bytes[at] = if bytes[at] == 0x55 { 0xAA } else { 0x55 };
}

#[test]
fn one_damaged_byte_in_the_first_chunk_keeps_the_profile_and_says_what_is_lost() {
    // Issue 22: recover salvaged 19,001 samples with exit 0, but the output had no profile,
    // and the console refused to replay it ("no profile message").
    let dir = tempfile::tempdir().unwrap();
    let (path, _) = recording(dir.path(), "run.mcap", 20);
    let mut bytes = std::fs::read(&path).unwrap();
    let (a, b) = chunk_offsets(&bytes)[0];
    assert!((a..b).contains(&300), "byte 300 is in the first chunk");
    damage(&mut bytes, 300);
    let p = dir.path().join("hit.mcap");
    std::fs::write(&p, &bytes).unwrap();
    let out = dir.path().join("hit.recovered.mcap");
    let report = recover(&p, &out).unwrap();
    assert_eq!(report.chunks_dropped, 1);
    assert_eq!(report.samples_recovered, 19_000);
    let w = report.warnings.join("\n");
    assert!(
        w.contains("the /profile message was lost; it was rebuilt from the copy"),
        "{w}"
    );
    assert!(
        w.contains(&format!("the chunk at byte {a} could not be read"))
            && w.contains("from t = 0.000 s to 0.999 s"),
        "{w}"
    );
    let rec = Recording::open(&out).unwrap();
    let profile = rec.profile().unwrap();
    assert_eq!(profile.name, Profile::nata2().name);
    assert_eq!(rec.profile_record().unwrap().source, "sim");
    assert_eq!(rec.info().channels.len(), flutterlab::sim::N_CHANNELS);
    let mut replay = ReplaySource::open(&out).unwrap();
    assert!(replay.take_note().is_none(), "a recovered file is complete");
    // The CLI prints the warnings.
    let o = flutterlab(&[
        "recover",
        p.to_str().unwrap(),
        "--out",
        dir.path().join("cli.mcap").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("warning: the /profile message was lost"),
        "{}",
        text(&o)
    );
}

#[test]
fn without_a_profile_copy_the_built_in_profile_is_put_in_with_a_warning() {
    // A file of an earlier build (no metadata copy of /profile) whose first chunk is lost:
    // the built-in profile with the /samples channel's calibration, and a warning saying so.
    let dir = tempfile::tempdir().unwrap();
    let (path, samples) = recording(dir.path(), "old.mcap", 3);
    let mut bytes = std::fs::read(&path).unwrap();
    // Rename the metadata record (same length; top-level records have no CRC).
    let (from, to) = (b"flutterlab.profile", b"flutterlab.renamed");
    let mut renamed = 0;
    for i in 0..bytes.len() - from.len() {
        if &bytes[i..i + from.len()] == from {
            bytes[i..i + from.len()].copy_from_slice(to);
            renamed += 1;
        }
    }
    assert!(renamed >= 1);
    let (a, b) = chunk_offsets(&bytes)[0];
    damage(&mut bytes, (a + b) / 2);
    let p = dir.path().join("old-hit.mcap");
    std::fs::write(&p, &bytes).unwrap();
    let out = dir.path().join("old-hit.recovered.mcap");
    let report = recover(&p, &out).unwrap();
    let w = report.warnings.join("\n");
    assert!(
        w.contains("the profile the run was made with is unknown; the built-in profile")
            && w.contains("with the calibration of the /samples channel"),
        "{w}"
    );
    let rec = Recording::open(&out).unwrap();
    assert!(rec.profile().is_ok());
    assert!(rec.profile_record().unwrap().source.contains("lost"));
    let got = rec.read_samples().unwrap();
    assert_eq!(got.len(), 2000);
    // The samples keep their times and counts; the calibration is the channel's (the one
    // they were written with).
    for (g, s) in got.iter().zip(&samples[1000..]) {
        assert_eq!(g.t_s.to_bits(), s.t_s.to_bits());
        assert_eq!(g.counts, s.counts);
    }
    assert!(ReplaySource::open(&out).is_ok());
}

/// A recording whose writer was killed: the first `keep` bytes of a finished one.
fn cut(dir: &Path) -> PathBuf {
    let (path, _) = recording(dir, "full.mcap", 3);
    let bytes = std::fs::read(&path).unwrap();
    let p = dir.join("cut.mcap");
    std::fs::write(&p, &bytes[..bytes.len() * 2 / 3]).unwrap();
    p
}

#[test]
fn a_cut_file_replays_with_an_incomplete_note() {
    let dir = tempfile::tempdir().unwrap();
    let p = cut(dir.path());
    let mut replay = ReplaySource::open(&p).unwrap();
    assert!(
        replay.status().name.ends_with("(incomplete)"),
        "{}",
        replay.status().name
    );
    let note = replay
        .take_note()
        .expect("a note that the file is incomplete");
    assert!(
        note.contains("incomplete") && note.contains("flutterlab recover"),
        "{note}"
    );
    assert!(replay.take_note().is_none(), "told once");
}

#[test]
fn every_reader_of_an_incomplete_file_says_so_in_the_same_words_and_no_internal_name() {
    let dir = tempfile::tempdir().unwrap();
    let p = cut(dir.path());
    let file = p.to_str().unwrap();
    let e = Recording::open(&p).err().unwrap().to_string();
    assert!(!e.contains("open_partial"), "{e}");
    assert!(e.contains("flutterlab recover"), "{e}");
    for args in [
        vec!["identify", "--from", file],
        vec!["sweep", "--from", file],
        vec!["gust-response", "--from", file],
    ] {
        let o = flutterlab(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!err.contains("open_partial"), "{args:?}: {}", text(&o));
        assert!(
            err.contains("--from: the recording is incomplete"),
            "{args:?}: {}",
            text(&o)
        );
    }
}
