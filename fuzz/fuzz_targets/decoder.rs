//! Fuzz target: the streaming decoder and the link's frame handling, fed arbitrary bytes in
//! chunks whose sizes come from the input. Run with `cargo +nightly fuzz run decoder` from the
//! repository root.
#![no_main]

use flutterlab::rig::protocol::{MAX_ENCODED_FRAME, encode_to_vec};
use flutterlab::rig::{Decoder, LinkCore};
use flutterlab::sim::channels::Calibration;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if data.is_empty() {
        return;
    }
    // First byte: chunk size (1..=256).
    let chunk = data[0] as usize + 1;
    let body = &data[1..];
    let mut d = Decoder::new();
    let cap = d.buffer_capacity();
    for c in body.chunks(chunk) {
        d.feed(c, |r| {
            if let Ok(f) = r {
                // Anything accepted passed the CRC and re-encodes to a valid frame.
                let wire = encode_to_vec(&f).expect("an accepted frame encodes");
                assert!(wire.len() <= MAX_ENCODED_FRAME + 1);
            }
        });
        assert!(d.buffered() <= MAX_ENCODED_FRAME);
    }
    assert_eq!(d.buffer_capacity(), cap, "the decoder buffer never grows");
    let cal = Calibration {
        scale: [1.0; 8],
        offset: [0.0; 8],
    };
    let mut core = LinkCore::new(cal, Default::default(), 1.225);
    core.feed(body, |_| {});
    assert_eq!(core.stats().bytes, body.len() as u64);
});
