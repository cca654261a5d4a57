//! Issue 22: no `unwrap`/`expect`/panic on a path that input reaches in `record` and `rig`.
//!
//! Every `unwrap()`, `expect(`, `panic!`, `unreachable!`, `todo!` and `unimplemented!` left
//! in the non-test code of `src/record`, `src/rig` and `src/cli/record.rs` is listed here with
//! why it cannot fail on any input; a new one fails this test until it is removed or listed
//! with its reason. Indexing is covered by `tests/record_fuzz.rs` (random damage to
//! recordings and random bytes to the link's decoders: no panic).

/// (file, code on the line, why it cannot fail).
const ALLOWED: &[(&str, &str, &str)] = &[
    (
        "src/record/scan.rs",
        r#"u64::from_le_bytes(b[..8].try_into().expect("8 bytes"))"#,
        "le_u64: every caller passes a slice it checked holds 8 bytes (record headers after \
         `end - pos >= 9`, chunk headers after `body.len() >= 40`, the footer's fields); \
         [..8] makes the conversion exact",
    ),
    (
        "src/record/scan.rs",
        r#"u32::from_le_bytes(b[..4].try_into().expect("4 bytes"))"#,
        "le_u32: as le_u64, 4 bytes checked by every caller",
    ),
    (
        "src/record/schema.rs",
        r#"let t_ns = i64::from_le_bytes(data[4..12].try_into().expect("8 bytes"));"#,
        "decode_sample_cdr returns an error for a message of any length but SAMPLE_CDR_LEN \
         first; [4..12] is 8 bytes",
    ),
    (
        "src/record/schema.rs",
        r#"data[12 + 4 * k..16 + 4 * k].try_into().expect("4 bytes"),"#,
        "decode_sample_cdr checked the length (SAMPLE_CDR_LEN) first; each slice is 4 bytes",
    ),
    (
        "src/record/writer.rs",
        r#"let data = serde_json::to_vec_pretty(&doc).expect("schema serialises");"#,
        "a serde_json::Value built by the code (the JSON schemas) always serialises",
    ),
    (
        "src/record/writer.rs",
        r#"serde_json::to_string(&calibration.scale).expect("numbers serialise"),"#,
        "an array of f64 always serialises (non-finite numbers become null)",
    ),
    (
        "src/record/writer.rs",
        r#"serde_json::to_string(&calibration.offset).expect("numbers serialise"),"#,
        "an array of f64 always serialises (non-finite numbers become null)",
    ),
    (
        "src/record/writer.rs",
        r#"profile: serde_json::to_value(profile).expect("profile serialises"),"#,
        "Profile is plain structs, numbers, strings and string-keyed maps: no serialiser \
         error is possible",
    ),
    (
        "src/record/writer.rs",
        r#"let mcap = self.mcap.take().expect("the writer is there until finish");"#,
        "an invariant of the type: only finish_into takes it, and it consumes the recorder",
    ),
    (
        "src/record/writer.rs",
        r#".expect("the writer is there until finish")"#,
        "writer(): only finish_into takes the writer, and it consumes the recorder",
    ),
    (
        "src/record/writer.rs",
        r#".expect("a sample block serialises");"#,
        "a block of f64 and i32 columns always serialises",
    ),
    (
        "src/record/writer.rs",
        r#"let doc = serde_json::to_vec_pretty(&schema::sample_schema()).expect("schema serialises");"#,
        "a Value built by the code always serialises",
    ),
    (
        "src/record/writer.rs",
        r#"let mut body = self.pending_profile.take().expect("profile pending");"#,
        "write_profile is only called after checking pending_profile.is_some()",
    ),
    (
        "src/record/writer.rs",
        r#"let data = serde_json::to_vec(&body).expect("profile body serialises");"#,
        "ProfileBody: strings, numbers, a Value: always serialises",
    ),
    (
        "src/rig/decoder.rs",
        r#"let got = u32::from_le_bytes(raw[n - CRC_LEN..].try_into().expect("4 bytes"));"#,
        "n >= HEADER_LEN + CRC_LEN was checked just before; the slice is CRC_LEN = 4 bytes",
    ),
    (
        "src/rig/link.rs",
        r#".expect("the event receiver was taken with take_events")"#,
        "RigLink::events: documented panic on API misuse (after take_events), no input",
    ),
    (
        "src/rig/link.rs",
        r#"encode_frame(&frame, out).expect("commands always encode");"#,
        "command frames are a few bytes, far below the frame bound; encode_frame fails only \
         for bodies past it",
    ),
    (
        "src/rig/link.rs",
        r#"let mut rx = link.take_events().expect("fresh link has its receiver");"#,
        "acquire_on takes a link by value that nothing took the receiver of (no input)",
    ),
    (
        "src/rig/protocol.rs",
        r#"Ok(u64::from_le_bytes(b.try_into().expect("8 bytes")))"#,
        "Reader::u64: take(8) returns exactly 8 bytes or an error",
    ),
    (
        "src/rig/emulator/mod.rs",
        r#"encode_frame(&Frame { seq, body }, &mut self.scratch).expect("device frames encode");"#,
        "the emulator's frames are built by the code within the protocol's bounds",
    ),
    (
        "src/cli/record.rs",
        r#"serde_json::to_string_pretty(v).expect("report serialises")"#,
        "the reports are plain structs (numbers, strings, string-keyed maps)",
    ),
    (
        "src/cli/record.rs",
        r#"let mut v = serde_json::to_value(&info).expect("info serialises");"#,
        "RecordingInfo: plain structs; to_value turns non-finite numbers into null",
    ),
];

const PATTERNS: &[&str] = &[
    ".unwrap()",
    ".expect(",
    "panic!",
    "unreachable!",
    "todo!",
    "unimplemented!",
];

fn sources() -> Vec<String> {
    let root = env!("CARGO_MANIFEST_DIR");
    let mut files = vec!["src/cli/record.rs".to_string()];
    for dir in ["src/record", "src/rig", "src/rig/emulator"] {
        for e in std::fs::read_dir(format!("{root}/{dir}")).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "rs") {
                files.push(format!(
                    "{dir}/{}",
                    p.file_name().unwrap().to_string_lossy()
                ));
            }
        }
    }
    files.sort();
    files
}

#[test]
fn every_unwrap_and_expect_left_in_record_and_rig_is_listed_with_why_it_cannot_fail() {
    let root = env!("CARGO_MANIFEST_DIR");
    let mut found: Vec<(String, String)> = Vec::new();
    for file in sources() {
        let text = std::fs::read_to_string(format!("{root}/{file}")).unwrap();
        for line in text.lines() {
            // The unit tests at the end of a file are not input paths.
            if line.trim_start().starts_with("#[cfg(test)]") {
                break;
            }
            let code = line.trim();
            if code.starts_with("//") {
                continue;
            }
            if PATTERNS.iter().any(|p| code.contains(p)) {
                found.push((file.clone(), code.to_string()));
            }
        }
    }
    let unlisted: Vec<String> = found
        .iter()
        .filter(|(f, c)| !ALLOWED.iter().any(|(af, ac, _)| af == f && ac == c))
        .map(|(f, c)| format!("{f}: {c}"))
        .collect();
    assert!(
        unlisted.is_empty(),
        "unwrap/expect/panic not listed in tests/record_audit.rs (remove it, or list it with \
         why no input reaches it):\n{}",
        unlisted.join("\n")
    );
    // The list holds nothing that is gone (it stays the audit of the code as it is).
    let stale: Vec<String> = ALLOWED
        .iter()
        .filter(|(af, ac, _)| !found.iter().any(|(f, c)| f == af && c == ac))
        .map(|(f, c, _)| format!("{f}: {c}"))
        .collect();
    assert!(
        stale.is_empty(),
        "listed but no longer in the code:\n{}",
        stale.join("\n")
    );
    assert!(ALLOWED.iter().all(|(_, _, why)| why.len() > 10));
}
