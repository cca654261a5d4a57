//! A link that sends garbage: every class of frame error is counted, `record --rig` reports
//! the counters and fails when no valid frame arrived, and a forged sequence jump the device
//! clock does not bear out is a resynchronisation, not billions of lost samples.

use flutterlab::model::Profile;
use flutterlab::rig::protocol::{
    Body, Frame, MAX_ENCODED_FRAME, RawSample, encode_frame, raw_frame,
};
use flutterlab::rig::{LinkCore, LinkEvent, cobs, crc};
use flutterlab::sim::{Calibration, N_CHANNELS};
use std::io::{Read, Write};
use std::process::{Command, Stdio};

fn core() -> LinkCore {
    let p = Profile::nata2();
    LinkCore::new(
        Calibration::from_profile(&p),
        Default::default(),
        p.air.rho_kg_m3,
    )
}

fn sample(seq: u32, t_us: u64) -> Frame {
    Frame {
        seq,
        body: Body::Sample(RawSample::new(t_us, &[7i32; N_CHANNELS])),
    }
}

/// Bytes of every error class: bad COBS, a bad CRC, a run with no delimiter longer than a
/// frame may be, and a frame whose CRC checks but whose payload does not fit its type.
fn garbage() -> Vec<u8> {
    let mut w = Vec::new();
    // COBS: a code byte pointing past the end of the frame.
    w.extend_from_slice(&[0x09, 0x01, 0x02, 0x00]);
    // CRC: a good frame with one byte changed.
    let mut f = Vec::new();
    encode_frame(&sample(0, 0), &mut f).unwrap();
    f[5] ^= if f[5] == 0x10 { 0x20 } else { 0x10 };
    w.extend_from_slice(&f);
    // Oversize.
    w.extend(std::iter::repeat_n(0x01, MAX_ENCODED_FRAME + 10));
    w.push(0);
    // Malformed: a sample frame two payload bytes short, with a CRC that matches.
    let raw = raw_frame(&sample(1, 1000)).unwrap();
    let mut short = raw[..raw.len() - 4 - 2].to_vec();
    let c = crc::crc32(&short);
    short.extend_from_slice(&c.to_le_bytes());
    cobs::encode(&short, &mut w);
    w.push(0);
    w
}

#[test]
fn every_class_of_frame_error_is_counted() {
    let mut core = core();
    let mut events = Vec::new();
    for _ in 0..3 {
        core.feed(&garbage(), |e| events.push(e));
    }
    let st = core.stats();
    assert_eq!(st.frames_good, 0);
    assert_eq!(st.samples, 0);
    assert_eq!(
        (st.cobs_errors, st.crc_errors, st.oversize, st.malformed),
        (3, 3, 3, 3),
        "{st:?}"
    );
    assert_eq!(st.frames_bad, 12, "{st:?}");
    assert!(events.iter().all(|e| !matches!(e, LinkEvent::Sample(_))));
}

#[test]
fn a_forged_sequence_jump_is_a_resync_not_a_loss() {
    let mut core = core();
    let mut wire = Vec::new();
    // 1 kHz samples whose counter jumps by 2^27 + 1 every frame (never through 0, which
    // would read as a device restart) while the clock moves 1 ms.
    for k in 1..=2000u32 {
        encode_frame(
            &sample(k.wrapping_mul((1 << 27) + 1), k as u64 * 1000),
            &mut wire,
        )
        .unwrap();
    }
    let mut events = Vec::new();
    core.feed(&wire, |e| events.push(e));
    let st = core.stats().clone();
    assert_eq!(st.samples, 2000);
    assert_eq!(st.samples_lost, 0, "{st:?}");
    assert_eq!(st.gaps, 0);
    assert_eq!((st.resyncs, st.restarts), (1999, 0), "{st:?}");
    // Said a few times (1, 10, 100, 1000), not once a frame.
    let warnings = events
        .iter()
        .filter(|e| matches!(e, LinkEvent::Warning { .. }))
        .count();
    assert!((1..=5).contains(&warnings), "{warnings} warnings");
    // Times follow the device clock.
    let last = events
        .iter()
        .rev()
        .find_map(|e| match e {
            LinkEvent::Sample(s) => Some(s.t_s),
            _ => None,
        })
        .unwrap();
    assert!((last - 1.999).abs() < 1e-9, "{last}");
    let lost: u64 = events
        .iter()
        .filter_map(|e| match e {
            LinkEvent::Gap { lost } => Some(*lost),
            _ => None,
        })
        .sum();
    assert_eq!(lost, 0);

    // A real gap (the clock moved on as far as the counter) is still a loss.
    let mut core = self::core();
    let mut wire = Vec::new();
    for (seq, t) in [(0u32, 0u64), (1, 1000), (7, 7000), (8, 8000)] {
        encode_frame(&sample(seq, t), &mut wire).unwrap();
    }
    core.feed(&wire, |_| {});
    let st = core.stats();
    assert_eq!((st.samples_lost, st.gaps, st.resyncs), (5, 1, 0), "{st:?}");
}

#[test]
fn record_rig_on_a_link_of_garbage_reports_the_counters_and_fails() {
    let (mut master, slave) = serialport::TTYPort::pair().expect("a pseudo-terminal");
    let slave_name = serialport::SerialPort::name(&slave).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("garbage.mcap");
    let child = Command::new(env!("CARGO_BIN_EXE_flutterlab"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "record",
            "--rig",
            &slave_name,
            "--duration",
            "1.5",
            "--json",
            "--out",
        ])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Garbage until the recorder is done (it closes the port; writes then fail or pile up).
    let writer = std::thread::spawn(move || {
        let g = garbage();
        for _ in 0..60 {
            if master.write_all(&g).is_err() {
                break;
            }
            let mut sink = [0u8; 256];
            let _ = master.read(&mut sink);
            std::thread::sleep(std::time::Duration::from_millis(25));
        }
    });
    let o = child.wait_with_output().unwrap();
    drop(slave);
    let _ = writer.join();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("no valid frame arrived"), "{err}");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["written"], false, "{v}");
    let link = &v["link"];
    assert_eq!(link["frames_good"], 0, "{v}");
    for class in ["cobs_errors", "crc_errors", "oversize", "malformed"] {
        assert!(link[class].as_u64().unwrap() > 0, "{class}: {v}");
    }
    assert!(!out.exists(), "nothing recorded, no file");
}

#[test]
fn a_run_of_noise_without_any_delimiter_counts_as_oversize_when_it_grows_past_the_bound() {
    // Issue 22: 5.6 MB with no 0x00 byte reported 0 rejected, 0 oversize (the run was only
    // counted at a delimiter that never came).
    use flutterlab::rig::{DecodeError, Decoder};
    let mut d = Decoder::new();
    let noise = vec![0x55u8; 4096];
    let mut got = Vec::new();
    for _ in 0..(5_600_000 / noise.len()) {
        d.feed(&noise, |r| got.push(r));
    }
    assert_eq!(got, vec![Err(DecodeError::Oversize)]);
    assert_eq!((d.stats().oversize, d.stats().frames_bad()), (1, 1));
    assert!(d.buffered() <= MAX_ENCODED_FRAME);
    // The link drops the run (a loss): counted once, as oversize, not again as truncated.
    d.reset();
    assert_eq!((d.stats().oversize, d.stats().truncated), (1, 0));
    // The same run ended by a delimiter is still one oversize, and a frame after it decodes.
    let mut d = Decoder::new();
    let mut wire = vec![0x55u8; 3 * MAX_ENCODED_FRAME];
    wire.push(0);
    encode_frame(&sample(0, 0), &mut wire).unwrap();
    let r = d.feed_collect(&wire[..2 * MAX_ENCODED_FRAME]);
    assert_eq!(r, vec![Err(DecodeError::Oversize)]);
    let r = d.feed_collect(&wire[2 * MAX_ENCODED_FRAME..]);
    assert_eq!(r.len(), 1);
    assert!(r[0].is_ok(), "{r:?}");
    assert_eq!((d.stats().oversize, d.stats().frames_good), (1, 1));
}

/// `record --rig` on the slave side of a pseudo-terminal pair for `seconds` of wall time,
/// while `feed` writes to the master; its output and the recording's path.
fn record_on_pty(
    dir: &std::path::Path,
    seconds: &str,
    feed: impl FnOnce(serialport::TTYPort) + Send + 'static,
) -> (std::process::Output, std::path::PathBuf) {
    let (master, slave) = serialport::TTYPort::pair().expect("a pseudo-terminal");
    let slave_name = serialport::SerialPort::name(&slave).unwrap();
    let out = dir.join("run.mcap");
    let child = Command::new(env!("CARGO_BIN_EXE_flutterlab"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "record",
            "--rig",
            &slave_name,
            "--duration",
            seconds,
            "--json",
        ])
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Give the recorder time to open the port before this process lets go of its end.
    std::thread::sleep(std::time::Duration::from_millis(300));
    drop(slave);
    let writer = std::thread::spawn(move || feed(master));
    let o = child.wait_with_output().unwrap();
    let _ = writer.join();
    (o, out)
}

/// `n` good sample frames from `seq`, 1 ms apart.
fn samples_wire(from: u32, n: u32) -> Vec<u8> {
    let mut w = Vec::new();
    for k in from..from + n {
        encode_frame(&sample(k, k as u64 * 1000), &mut w).unwrap();
    }
    w
}

#[test]
fn a_noise_only_link_names_its_oversize_run_in_the_failure() {
    let dir = tempfile::tempdir().unwrap();
    let (o, out) = record_on_pty(dir.path(), "1.5", |mut master| {
        let noise = [0x55u8; 4096];
        for _ in 0..40 {
            if master.write_all(&noise).is_err() {
                break;
            }
            let mut sink = [0u8; 256];
            let _ = master.read(&mut sink);
            std::thread::sleep(std::time::Duration::from_millis(25));
        }
    });
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["link"]["frames_good"], 0, "{v}");
    assert!(v["link"]["oversize"].as_u64().unwrap() >= 1, "{v}");
    assert!(v["link"]["frames_bad"].as_u64().unwrap() >= 1, "{v}");
    assert!(!err.contains(" 0 rejected"), "{err}");
    assert!(!out.exists());
}

#[test]
fn record_rig_exits_3_when_almost_every_frame_is_rejected() {
    // Issue 22: 99.4 % of the frames rejected and one sample recorded gave exit status 0.
    let dir = tempfile::tempdir().unwrap();
    let (o, out) = record_on_pty(dir.path(), "1.5", |mut master| {
        let _ = master.write_all(&samples_wire(0, 1));
        let g = garbage();
        for _ in 0..50 {
            if master.write_all(&g).is_err() {
                break;
            }
            let mut sink = [0u8; 256];
            let _ = master.read(&mut sink);
            std::thread::sleep(std::time::Duration::from_millis(25));
        }
    });
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["samples"], 1, "{v}");
    let why = v["degraded"].as_array().unwrap();
    assert!(
        why.iter().any(|w| w.as_str().unwrap().contains("frames")
            && w.as_str().unwrap().contains("were rejected")),
        "{v}"
    );
    assert_eq!(
        flutterlab::record::Recording::open(&out)
            .unwrap()
            .sample_count(),
        1
    );
}

#[test]
fn degraded_reasons_follow_the_documented_thresholds() {
    use flutterlab::cli::record::{DEGRADED_STATUS, degraded_reasons};
    use flutterlab::rig::LinkStats;
    assert_eq!(DEGRADED_STATUS, 3);
    let clean = LinkStats {
        connected: true,
        samples: 1000,
        frames_good: 1000,
        ..LinkStats::default()
    };
    assert!(degraded_reasons(&clean).is_empty());
    // 10 % rejected is still clean; just over is not.
    let bad = degraded_reasons(&LinkStats {
        frames_bad: 112,
        ..clean.clone()
    });
    assert!(
        bad.iter()
            .any(|w| w.contains("112 of 1112 frames (10.1 %)")),
        "{bad:?}"
    );
    assert!(
        degraded_reasons(&LinkStats {
            frames_bad: 111,
            ..clean.clone()
        })
        .is_empty()
    );
    assert!(
        degraded_reasons(&LinkStats {
            frames_bad: 100,
            frames_good: 900,
            ..clean.clone()
        })
        .is_empty()
    );
    // A quarter of the samples lost is still clean; more is not.
    assert!(
        degraded_reasons(&LinkStats {
            samples_lost: 333,
            ..clean.clone()
        })
        .is_empty()
    );
    let lost = degraded_reasons(&LinkStats {
        samples_lost: 334,
        ..clean.clone()
    });
    assert!(
        lost.iter().any(|w| w.contains("334 of 1334 samples")),
        "{lost:?}"
    );
    // A link lost and not back.
    let down = degraded_reasons(&LinkStats {
        connected: false,
        link_losses: 1,
        last_error: Some("read failed: EIO".into()),
        ..clean
    });
    assert_eq!(down.len(), 1);
    assert!(
        down[0].contains("lost and not back") && down[0].contains("EIO"),
        "{down:?}"
    );
}
