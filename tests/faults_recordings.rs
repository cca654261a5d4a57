//! Damaged recordings: every length read from a file is bounded (no allocation of whatever a
//! damaged length field says), damage is reported with its byte offset and a pointer to
//! `flutterlab recover`, and `recover` goes on past a damaged chunk, saying what it skipped.
//!
//! The allocator of this test binary refuses any single allocation over 1 GiB (the process
//! then aborts, failing the tests) and remembers the largest one asked for.

mod record_support;

use flutterlab::model::Profile;
use flutterlab::record::{RecordError, RecordOptions, Recorder, Recording, recover};
use flutterlab::sim::Sample;
use record_support::Synth;
use std::alloc::{GlobalAlloc, Layout, System};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Largest single allocation allowed in this binary.
const CAP: usize = 1 << 30;
/// What the readers may allocate at most for one request: a chunk's bound (128 MiB) and the
/// slack a decoder buffers.
const SANE: usize = 160 << 20;

struct Capped;
static LARGEST: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Capped {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        if layout.size() > CAP {
            return std::ptr::null_mut();
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        if layout.size() > CAP {
            return std::ptr::null_mut();
        }
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LARGEST.fetch_max(new_size, Ordering::Relaxed);
        if new_size > CAP {
            return std::ptr::null_mut();
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Capped = Capped;

fn assert_sane_allocations() {
    let largest = LARGEST.load(Ordering::Relaxed);
    println!("largest single allocation so far: {largest} bytes");
    assert!(
        largest <= SANE,
        "largest single allocation {largest} bytes, more than {SANE}"
    );
}

/// A finished recording of `seconds` of synthetic samples at 1 kHz, and its samples.
fn recording(dir: &Path, name: &str, seconds: usize) -> (std::path::PathBuf, Vec<Sample>) {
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

/// A recording whose writer was killed (no summary, no footer): `seconds` whole chunks.
fn cut_recording(seconds: usize) -> (Vec<u8>, Vec<Sample>) {
    let profile = Profile::nata2();
    let samples = Synth::new(&profile).take(seconds * 1000);
    let mut rec = Recorder::new(
        Vec::new(),
        Path::new("cut.mcap"),
        &profile,
        "sim",
        RecordOptions::default(),
    )
    .unwrap();
    for s in &samples {
        rec.write_sample(s).unwrap();
    }
    rec.flush().unwrap();
    let bytes = rec.finish_into().unwrap();
    // Keep what is before the data end record: the writer "died" before writing it.
    let chunks = chunk_offsets(&bytes);
    let end = chunks.last().unwrap().1;
    (bytes[..end].to_vec(), samples)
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

/// Every recovered sample is one of the originals, in order, bit for bit.
fn assert_subsequence(got: &[Sample], all: &[Sample]) {
    let mut it = all.iter();
    for (i, g) in got.iter().enumerate() {
        let found = it.find(|s| s.t_s.to_bits() == g.t_s.to_bits());
        let s =
            found.unwrap_or_else(|| panic!("recovered sample {i} (t = {}) is no original", g.t_s));
        assert_eq!(s.counts, g.counts, "sample {i}");
        assert_eq!(
            s.values.map(f64::to_bits),
            g.values.map(f64::to_bits),
            "sample {i}"
        );
    }
}

fn open_error(path: &Path) -> RecordError {
    match Recording::open(path) {
        Err(e) => e,
        Ok(r) => r.read_samples().expect_err("the damage is reported"),
    }
}

#[test]
fn ten_flipped_bytes_in_a_chunk_give_an_error_with_the_offset_not_an_allocation() {
    let dir = tempfile::tempdir().unwrap();
    let (path, samples) = recording(dir.path(), "flip.mcap", 5);
    let mut bytes = std::fs::read(&path).unwrap();
    let chunks = chunk_offsets(&bytes);
    assert_eq!(chunks.len(), 5);
    // Ten bytes in the compressed data of each chunk but the first, at several depths.
    for (k, &(a, b)) in chunks.iter().enumerate().skip(1) {
        let at = a + 60 + (b - a - 80) * k / 6;
        for byte in &mut bytes[at..at + 10] {
            *byte ^= 0xA5;
        }
    }
    let p = dir.path().join("flipped.mcap");
    std::fs::write(&p, &bytes).unwrap();
    let e = open_error(&p);
    let RecordError::Damaged { at_byte, .. } = &e else {
        panic!("{e:?}")
    };
    assert_eq!(*at_byte, chunks[1].0 as u64, "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("flipped.mcap")
            && msg.contains(&format!("damaged at byte {}", chunks[1].0))
            && msg.contains("flutterlab recover"),
        "{msg}"
    );
    // Recovery keeps the intact chunk and drops the four damaged ones, naming each.
    let out = dir.path().join("flipped.recovered.mcap");
    let report = recover(&p, &out).unwrap();
    assert_eq!(report.chunks_recovered, 1);
    assert_eq!(report.chunks_dropped, 4);
    assert_eq!(report.samples_recovered, 1000);
    let dropped: Vec<u64> = report.skipped.iter().map(|s| s.from_byte).collect();
    let want: Vec<u64> = chunks[1..].iter().map(|c| c.0 as u64).collect();
    assert_eq!(dropped, want);
    let got = Recording::open(&out).unwrap().read_samples().unwrap();
    assert_subsequence(&got, &samples);
    assert_sane_allocations();
}

/// A zstd frame holding `content` as one raw (stored) block: what a compressor writes for
/// incompressible data, built by hand (`content` at most 255 bytes).
fn zstd_raw_frame(content: &[u8]) -> Vec<u8> {
    assert!(content.len() <= 255);
    let mut f = vec![0x28, 0xB5, 0x2F, 0xFD]; // magic
    f.push(0x20); // single segment, one-byte content size, no checksum, no dictionary
    f.push(content.len() as u8);
    let block = ((content.len() as u32) << 3) | 1; // raw block, the last one
    f.extend_from_slice(&block.to_le_bytes()[..3]);
    f.extend_from_slice(content);
    f
}

/// A zstd chunk holding one message record whose length field claims `claim` bytes; the
/// chunk says it holds `uncompressed` bytes and carries the records' CRC (or 0, none).
fn crafted_chunk(uncompressed: u64, claim: u64, with_crc: bool) -> Vec<u8> {
    let mut records = vec![0x05u8];
    records.extend_from_slice(&claim.to_le_bytes());
    records.extend_from_slice(&[0u8; 22]);
    let crc = if with_crc {
        flutterlab::rig::crc::crc32(&records)
    } else {
        0
    };
    let compressed = zstd_raw_frame(&records);
    let mut body = Vec::new();
    body.extend_from_slice(&0u64.to_le_bytes()); // message start time
    body.extend_from_slice(&1u64.to_le_bytes()); // message end time
    body.extend_from_slice(&uncompressed.to_le_bytes());
    body.extend_from_slice(&crc.to_le_bytes());
    body.extend_from_slice(&4u32.to_le_bytes());
    body.extend_from_slice(b"zstd");
    body.extend_from_slice(&(compressed.len() as u64).to_le_bytes());
    body.extend_from_slice(&compressed);
    let mut rec = vec![0x06u8];
    rec.extend_from_slice(&(body.len() as u64).to_le_bytes());
    rec.extend_from_slice(&body);
    rec
}

#[test]
fn a_crafted_8_gib_record_is_refused_without_allocating_it() {
    const GIB8: u64 = 8 << 30;
    let dir = tempfile::tempdir().unwrap();
    let (bytes, samples) = cut_recording(4);
    let chunks = chunk_offsets(&bytes);
    assert_eq!(chunks.len(), 4);
    // A chunk that says it holds 8 GiB (skipped as damage), and chunks that say 31 bytes
    // and hold a record claiming 8 GiB, with and without a CRC (dropped as unreadable).
    for (name, uncompressed, crc, dropped) in [
        ("claims-8gib", GIB8, true, 0),
        ("record-8gib", 31, true, 1),
        ("record-8gib-no-crc", 31, false, 1),
    ] {
        // The crafted chunk between the second and the third.
        let mut file = bytes[..chunks[1].1].to_vec();
        let crafted_at = file.len();
        file.extend_from_slice(&crafted_chunk(uncompressed, GIB8, crc));
        file.extend_from_slice(&bytes[chunks[1].1..]);
        let p = dir.path().join(format!("{name}.mcap"));
        std::fs::write(&p, &file).unwrap();

        let e = match Recording::open_partial(&p) {
            Err(e) => e,
            Ok(r) => r.read_samples().expect_err("the crafted chunk is reported"),
        };
        let RecordError::Damaged { at_byte, .. } = &e else {
            panic!("{name}: {e:?}")
        };
        assert_eq!(*at_byte, crafted_at as u64, "{name}: {e}");
        assert!(e.to_string().contains("flutterlab recover"), "{e}");

        let out = dir.path().join(format!("{name}.recovered.mcap"));
        let report = recover(&p, &out).unwrap();
        assert_eq!(report.chunks_dropped, dropped, "{name}");
        assert_eq!(report.skipped.len(), 1, "{name}");
        assert_eq!(report.skipped[0].from_byte, crafted_at as u64, "{name}");
        assert_eq!(report.samples_recovered, 4000, "{name}");
        let got = Recording::open(&out).unwrap().read_samples().unwrap();
        assert_eq!(got.len(), 4000);
        assert_subsequence(&got, &samples);
    }
    // A top-level record claiming 8 GiB at the end of a cut file is a cut, not an allocation.
    let mut file = bytes.clone();
    file.push(0x06);
    file.extend_from_slice(&GIB8.to_le_bytes());
    file.extend_from_slice(&[0u8; 100]);
    let p = dir.path().join("tail-8gib.mcap");
    std::fs::write(&p, &file).unwrap();
    let r = Recording::open_partial(&p).unwrap();
    let t = r.truncation().unwrap();
    assert_eq!(t.at_byte, bytes.len() as u64);
    assert!(t.reason.contains(&GIB8.to_string()), "{}", t.reason);
    assert_eq!(r.read_samples().unwrap().len(), 4000);
    assert_sane_allocations();
}

#[test]
fn recover_goes_on_past_a_zeroed_64_kib_region() {
    let dir = tempfile::tempdir().unwrap();
    let (path, samples) = recording(dir.path(), "twenty.mcap", 20);
    let mut bytes = std::fs::read(&path).unwrap();
    let chunks = chunk_offsets(&bytes);
    assert_eq!(chunks.len(), 20);
    let from = bytes.len() / 2 - (32 << 10);
    let to = from + (64 << 10);
    bytes[from..to].fill(0);
    let p = dir.path().join("zeroed.mcap");
    std::fs::write(&p, &bytes).unwrap();

    // info and replay refuse it, naming the place and suggesting recover.
    let e = open_error(&p);
    let msg = e.to_string();
    assert!(matches!(e, RecordError::Damaged { .. }), "{e:?}");
    assert!(
        msg.contains("zeroed.mcap") && msg.contains("flutterlab recover"),
        "{msg}"
    );

    let out = dir.path().join("zeroed.recovered.mcap");
    let report = recover(&p, &out).unwrap();
    // Only the chunks the region touches are lost.
    let touched = chunks.iter().filter(|c| c.0 < to && c.1 > from).count();
    assert!(touched <= 3, "{touched} chunks touched");
    assert_eq!(
        report.samples_recovered as usize,
        20_000 - 1000 * touched,
        "{report:?}"
    );
    assert!(report.samples_recovered >= 17_000);
    // What was skipped is said, and covers the region.
    assert!(!report.skipped.is_empty());
    let first = report.skipped.first().unwrap();
    let last = report.skipped.last().unwrap();
    assert!(
        first.from_byte <= from as u64 && last.to_byte >= to as u64,
        "{report:?}"
    );
    let fixed = Recording::open(&out).unwrap();
    let got = fixed.read_samples().unwrap();
    assert_eq!(got.len() as u64, report.samples_recovered);
    assert_subsequence(&got, &samples);
    assert_eq!(*got.last().unwrap(), *samples.last().unwrap());
    println!(
        "zeroed 64 KiB at bytes {from}..{to} of {}: recovered {} of 20000 samples, skipped {:?}",
        bytes.len(),
        report.samples_recovered,
        report.skipped
    );
    assert_sane_allocations();
}

#[test]
fn recover_places_messages_with_the_summary_when_the_first_chunk_is_lost() {
    // The first chunk holds the schema and channel definitions (and the profile); the summary
    // repeats them, so the later chunks' samples are still recovered.
    let dir = tempfile::tempdir().unwrap();
    let (path, samples) = recording(dir.path(), "first.mcap", 3);
    let mut bytes = std::fs::read(&path).unwrap();
    let chunks = chunk_offsets(&bytes);
    let (a, b) = chunks[0];
    bytes[(a + b) / 2] ^= 0xFF;
    let p = dir.path().join("first-bad.mcap");
    std::fs::write(&p, &bytes).unwrap();
    let out = dir.path().join("first-bad.recovered.mcap");
    let report = recover(&p, &out).unwrap();
    assert_eq!(report.chunks_dropped, 1);
    assert_eq!(report.samples_recovered, 2000);
    let r = Recording::open(&out).unwrap();
    let got = r.read_samples().unwrap();
    assert_eq!(got.len(), 2000);
    // The profile (with the calibration) was in the lost chunk: times and counts are exact,
    // values as written (to a hundredth of a count).
    let scale = Synth::new(&Profile::nata2()).cal.scale;
    for (g, s) in got.iter().zip(&samples[1000..]) {
        assert_eq!(g.t_s.to_bits(), s.t_s.to_bits());
        assert_eq!(g.counts, s.counts);
        for ((a, b), q) in g.values.iter().zip(&s.values).zip(&scale) {
            assert!((a - b).abs() <= 0.01 * q.abs(), "{a} vs {b}");
        }
    }
}
