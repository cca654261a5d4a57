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
