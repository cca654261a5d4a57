//! Damaged and random bytes fed to every reader of `record` and `rig`: opening, `info`,
//! iterating the samples, replaying and `recover` on a recording with random damage (flipped
//! bytes, overwritten stretches, cuts, a random footer), and the frame decoder, the COBS
//! decoder, the frame parser and the link on random bytes. None may panic; whatever reads,
//! reads as whole records, and what `recover` writes opens as a complete recording.

mod record_support;

use flutterlab::model::Profile;
use flutterlab::record::{Event, Recorder, Recording, recover_to};
use flutterlab::rig::{Decoder, LinkCore, cobs, protocol};
use flutterlab::sim::Calibration;
use proptest::prelude::*;
use record_support::Synth;
use std::path::Path;
use std::sync::OnceLock;

/// 3 s at 1 kHz with events and reports, as JSON blocks and as CDR samples.
fn base(json: bool) -> &'static [u8] {
    static CDR: OnceLock<Vec<u8>> = OnceLock::new();
    static JSON: OnceLock<Vec<u8>> = OnceLock::new();
    let cell = if json { &JSON } else { &CDR };
    cell.get_or_init(|| {
        let profile = Profile::nata2();
        let options = flutterlab::record::RecordOptions {
            sample_encoding: if json {
                flutterlab::record::SampleEncoding::JsonBlocks
            } else {
                flutterlab::record::SampleEncoding::Cdr
            },
            time_zero_unix_ns: Some(1_700_000_000_000_000_000),
            ..Default::default()
        };
        let mut rec =
            Recorder::new(Vec::new(), Path::new("base.mcap"), &profile, "sim", options).unwrap();
        for (k, s) in Synth::new(&profile).take(3000).iter().enumerate() {
            rec.write_sample(s).unwrap();
            if k % 700 == 0 {
                rec.write_event(
                    s.t_s,
                    &Event::Marker {
                        note: format!("m{k}"),
                    },
                )
                .unwrap();
            }
        }
        rec.finish_into().unwrap()
    })
}

#[derive(Debug, Clone)]
enum Damage {
    Flip { at: usize, bit: u8 },
    Overwrite { at: usize, bytes: Vec<u8> },
    Cut { at: usize },
    Splice { at: usize, len: usize },
}

fn arb_damage() -> impl Strategy<Value = Damage> {
    prop_oneof![
        (any::<usize>(), 0u8..8).prop_map(|(at, bit)| Damage::Flip { at, bit }),
        (any::<usize>(), prop::collection::vec(any::<u8>(), 1..64))
            .prop_map(|(at, bytes)| Damage::Overwrite { at, bytes }),
        any::<usize>().prop_map(|at| Damage::Cut { at }),
        (any::<usize>(), 1usize..4096).prop_map(|(at, len)| Damage::Splice { at, len }),
    ]
}

fn apply(bytes: &mut Vec<u8>, d: &Damage) {
    if bytes.is_empty() {
        return;
    }
    let n = bytes.len();
    match d {
        Damage::Flip { at, bit } => bytes[at % n] ^= 1 << bit,
        Damage::Overwrite { at, bytes: b } => {
            for (i, x) in b.iter().enumerate() {
                let j = (at % n + i) % n;
                bytes[j] = *x;
            }
        }
        Damage::Cut { at } => bytes.truncate(at % n),
        Damage::Splice { at, len } => {
            let from = at % n;
            let to = (from + len).min(n);
            bytes.drain(from..to);
        }
    }
}

/// Everything a reader does with a file: open, info, every sample, the profile, replay.
fn read_all(dir: &Path, bytes: &[u8]) {
    let p = dir.join("damaged.mcap");
    std::fs::write(&p, bytes).unwrap();
    if let Ok(rec) = Recording::from_bytes(&p, bytes.to_vec()) {
        let info = rec.info();
        let json = serde_json::to_string(&info).unwrap();
        assert!(!json.contains("NaN"), "{json}");
        let mut n = 0u64;
        for s in rec.samples() {
            match s {
                Ok(_) => n += 1,
                Err(e) => {
                    assert!(!e.to_string().is_empty());
                    break;
                }
            }
        }
        assert!(n <= rec.sample_count());
        let _ = rec.profile();
        let _ = rec.markers();
    }
    let _ = flutterlab::session::ReplaySource::open(&p);
    let out = dir.join("damaged.recovered.mcap");
    if let Ok(report) = recover_to(&p, &out, true) {
        let rec = Recording::open(&out).expect("what recover writes is complete");
        assert_eq!(rec.sample_count(), report.samples_recovered);
        rec.read_samples().expect("and reads");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Random damage, one to four places, to a CDR and a JSON-block recording.
    #[test]
    fn damaged_recordings_never_panic_a_reader(
        json in any::<bool>(),
        damage in prop::collection::vec(arb_damage(), 1..5),
    ) {
        let dir = tempfile::tempdir().unwrap();
        let mut bytes = base(json).to_vec();
        for d in &damage {
            apply(&mut bytes, d);
        }
        read_all(dir.path(), &bytes);
    }

    /// A random footer (summary offsets anywhere) on an intact data section.
    #[test]
    fn a_random_footer_never_panics_a_reader(start in any::<u64>(), offsets in any::<u64>()) {
        let dir = tempfile::tempdir().unwrap();
        let mut bytes = base(false).to_vec();
        let at = bytes.len() - 8 - 29 + 9;
        bytes[at..at + 8].copy_from_slice(&start.to_le_bytes());
        bytes[at + 8..at + 16].copy_from_slice(&offsets.to_le_bytes());
        read_all(dir.path(), &bytes);
    }

    /// Random bytes behind the MCAP magic.
    #[test]
    fn random_bytes_never_panic_a_reader(tail in prop::collection::vec(any::<u8>(), 0..2048)) {
        let dir = tempfile::tempdir().unwrap();
        let mut bytes = b"\x89MCAP0\r\n".to_vec();
        bytes.extend_from_slice(&tail);
        read_all(dir.path(), &bytes);
    }

    /// Random bytes to the frame decoder (in random pieces), the COBS decoder, the frame
    /// parser and the link: errors are counted, nothing panics, the buffer stays bounded.
    #[test]
    fn random_bytes_never_panic_the_link(
        bytes in prop::collection::vec(any::<u8>(), 0..6000),
        cuts in prop::collection::vec(1usize..700, 1..20),
    ) {
        let mut d = Decoder::new();
        let mut pos = 0;
        let mut results = 0u64;
        for c in cuts.iter().cycle() {
            if pos >= bytes.len() {
                break;
            }
            let end = (pos + c).min(bytes.len());
            d.feed(&bytes[pos..end], |_| results += 1);
            pos = end;
            prop_assert!(d.buffered() <= protocol::MAX_ENCODED_FRAME);
        }
        let s = *d.stats();
        prop_assert_eq!(s.frames_good + s.frames_bad(), results);
        let mut out = [0u8; protocol::MAX_RAW_FRAME];
        for seg in bytes.split(|&b| b == 0) {
            let _ = cobs::decode(seg, &mut out);
            let _ = protocol::parse_checked(seg);
            let _ = flutterlab::rig::decoder::decode_frame(seg);
        }
        let p = Profile::nata2();
        let mut core = LinkCore::new(Calibration::from_profile(&p), Default::default(), 1.2);
        core.feed(&bytes, |_| {});
        core.link_lost();
    }
}

/// The case proptest found (CI, 2026-12-22): a splice that cut into the profile's metadata
/// copy left a record whose JSON does not decode; `recover` copied it and its output did not
/// open ("bad profile metadata JSON"). Now the damaged copy is dropped, with the reason.
#[test]
fn a_spliced_profile_metadata_copy_is_dropped_by_recover_not_copied() {
    let dir = tempfile::tempdir().unwrap();
    let mut bytes = base(true).to_vec();
    // The damage falls inside the last copy of the profile's metadata record: its JSON's
    // opening brace overwritten, so the record still parses and its JSON does not decode
    // (what the splice found by proptest did, at an offset of the 8-channel layout: found in
    // the file here, so a change of the recording's layout keeps the case). A Metadata
    // record: opcode 0x0C, its length (u64), its name's length (u32), the name (the summary's
    // metadata index names it too: not that one).
    let name = b"flutterlab.profile";
    let start = (13..bytes.len() - name.len())
        .rev()
        .find(|&i| &bytes[i..i + name.len()] == name && bytes[i - 13] == 0x0C)
        .expect("the profile's metadata record in the recording");
    let brace = start
        + bytes[start..]
            .iter()
            .position(|&b| b == b'{')
            .expect("the profile's JSON");
    apply(
        &mut bytes,
        &Damage::Overwrite {
            at: brace,
            bytes: b"#".to_vec(),
        },
    );
    read_all(dir.path(), &bytes);
    let p = dir.path().join("damaged.mcap");
    let out = dir.path().join("again.mcap");
    let report = recover_to(&p, &out, true).expect("recovers");
    assert!(
        report
            .skipped
            .iter()
            .any(|s| s.reason.contains("damaged profile metadata")),
        "{:?}",
        report.skipped
    );
    Recording::open(&out).expect("the output opens");
}
