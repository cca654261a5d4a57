//! Protocol and decoder tests: round trips of every frame type, error counting, and property
//! tests over streams split anywhere with garbage and bit flips.

use flutterlab::model::{Axis, Profile};
use flutterlab::rig::decoder::decode_frame;
use flutterlab::rig::protocol::{
    MAX_CHANNELS, MAX_ENCODED_FRAME, MAX_NAME_LEN, encode_to_vec, raw_frame,
};
use flutterlab::rig::{
    Ack, AckResult, Body, ChannelInfo, Command, DecodeError, Decoder, DeviceInfo, Frame, LinkCore,
    LinkEvent, RawSample, RigStatus,
};
use flutterlab::sim::channels::{Calibration, Channel, N_CHANNELS};
use proptest::prelude::*;

fn info(n: usize) -> DeviceInfo {
    DeviceInfo {
        firmware: [1, 2, 3],
        sample_rate_mhz: 1_000_000,
        channels: (0..n)
            .map(|i| ChannelInfo {
                name: format!("ch{i}"),
                unit: "N m".into(),
                scale: 0.001 * (i + 1) as f64,
                offset: -1.5 * i as f64,
            })
            .collect(),
    }
}

fn all_frames() -> Vec<Frame> {
    let mut bodies = vec![
        Body::Info(info(N_CHANNELS)),
        Body::Info(info(MAX_CHANNELS)),
        Body::Sample(RawSample::new(
            123_456_789,
            &[0, -1, 1, i32::MAX, i32::MIN, 7, 0, 42],
        )),
        Body::Sample(RawSample::new(0, &[5])),
        Body::Status(RigStatus {
            plunge_locked: true,
            pitch_locked: false,
            streaming: true,
            takes_tunnel_speed: false,
            takes_kick: false,
            has_flap: false,
            watchdog: false,
            sensor_faults: 0b1000_0001,
        }),
        Body::Status(RigStatus {
            plunge_locked: false,
            pitch_locked: true,
            streaming: false,
            takes_tunnel_speed: true,
            takes_kick: true,
            has_flap: true,
            watchdog: true,
            sensor_faults: 0,
        }),
        Body::Ack(Ack {
            command_seq: 77,
            command_kind: 0x12,
            result: AckResult::BadArgument,
        }),
    ];
    for c in [
        Command::Start,
        Command::Stop,
        Command::SetRate {
            millihertz: 2_000_000,
        },
        Command::Tare,
        Command::ZeroEncoders,
        Command::RequestInfo,
        Command::PpdsGust { on: true },
        Command::PpdsGust { on: false },
        Command::PpdsFrequency { millihertz: 3160 },
        Command::PpdsAmplitude {
            millidegrees: 20_000,
        },
        Command::TunnelSpeed { mm_per_s: 0 },
        Command::TunnelSpeed { mm_per_s: 60_000 },
        // Out of range on the device (bad argument), but a well-formed frame.
        Command::TunnelSpeed { mm_per_s: u32::MAX },
        Command::Kick {
            axis: Axis::Plunge,
            size: 6000,
        },
        Command::Kick {
            axis: Axis::Pitch,
            size: i32::MIN,
        },
        Command::Kick {
            axis: Axis::Pitch,
            size: 0,
        },
    ] {
        bodies.push(Body::Command(c));
    }
    bodies
        .into_iter()
        .enumerate()
        .map(|(i, body)| Frame {
            seq: (i as u32).wrapping_mul(0x1234_5677),
            body,
        })
        .collect()
}

#[test]
fn every_frame_type_round_trips() {
    for f in all_frames() {
        let wire = encode_to_vec(&f).unwrap();
        assert_eq!(*wire.last().unwrap(), 0);
        assert!(!wire[..wire.len() - 1].contains(&0));
        assert!(wire.len() <= MAX_ENCODED_FRAME + 1);
        assert_eq!(decode_frame(&wire[..wire.len() - 1]), Ok(f.clone()));
        let mut d = Decoder::new();
        let out = d.feed_collect(&wire);
        assert_eq!(out, vec![Ok(f.clone())]);
        // Byte by byte gives the same.
        let mut d = Decoder::new();
        let mut got = Vec::new();
        for b in &wire {
            d.feed(std::slice::from_ref(b), |r| got.push(r));
        }
        assert_eq!(got, vec![Ok(f)]);
    }
}

#[test]
fn errors_are_named_and_counted() {
    let f = Frame {
        seq: 3,
        body: Body::Status(RigStatus::default()),
    };
    let good = encode_to_vec(&f).unwrap();
    let mut d = Decoder::new();
    // CRC error: flip one bit of a payload byte.
    let mut bad = good.clone();
    bad[3] ^= 0x10;
    assert!(matches!(
        d.feed_collect(&bad)[..],
        [Err(DecodeError::Crc { .. })]
    ));
    // Truncated: too short for header and CRC.
    assert_eq!(
        d.feed_collect(&[0x03, 1, 2, 0]),
        vec![Err(DecodeError::Truncated)]
    );
    // COBS error: a code byte pointing past the end.
    assert_eq!(
        d.feed_collect(&[0x09, 1, 2, 0]),
        vec![Err(DecodeError::Cobs)]
    );
    // Oversize: a long run without a delimiter, then a good frame still decodes.
    let mut long = vec![0x55u8; 5 * MAX_ENCODED_FRAME];
    long.push(0);
    long.extend_from_slice(&good);
    assert_eq!(
        d.feed_collect(&long),
        vec![Err(DecodeError::Oversize), Ok(f.clone())]
    );
    assert!(d.buffered() <= MAX_ENCODED_FRAME);
    // Bad version: a well-formed frame of version 2.
    let mut raw = raw_frame(&f).unwrap();
    raw[0] = 2;
    let n = raw.len();
    let crc = flutterlab::rig::crc::crc32(&raw[..n - 4]);
    raw[n - 4..].copy_from_slice(&crc.to_le_bytes());
    let mut wire = Vec::new();
    flutterlab::rig::cobs::encode(&raw, &mut wire);
    wire.push(0);
    assert_eq!(d.feed_collect(&wire), vec![Err(DecodeError::BadVersion(2))]);
    // Empty frames (idle delimiters) are not errors.
    assert!(d.feed_collect(&[0, 0, 0]).is_empty());
    let s = d.stats();
    assert_eq!(
        (
            s.crc_errors,
            s.truncated,
            s.cobs_errors,
            s.oversize,
            s.bad_version,
            s.frames_good
        ),
        (1, 1, 1, 1, 1, 1)
    );
    assert_eq!(s.frames_bad(), 5);
    let msg = DecodeError::BadVersion(2).to_string();
    assert!(msg.contains("version 2"), "{msg}");
}

/// A frame of `kind` with `payload` and a good CRC, on the wire.
fn wire_with_payload(kind: u8, payload: &[u8]) -> Vec<u8> {
    let mut raw = vec![1, kind, 9, 0, 0, 0];
    raw.extend_from_slice(payload);
    let crc = flutterlab::rig::crc::crc32(&raw);
    raw.extend_from_slice(&crc.to_le_bytes());
    let mut wire = Vec::new();
    flutterlab::rig::cobs::encode(&raw, &mut wire);
    wire.push(0);
    wire
}

#[test]
fn remote_commands_with_bad_payloads_are_malformed() {
    use flutterlab::rig::protocol::kind;
    let mut d = Decoder::new();
    for (k, payload, why) in [
        (kind::TUNNEL_SPEED, &[0xc8, 0x32, 0x00][..], "missing speed"),
        (
            kind::TUNNEL_SPEED,
            &[0xc8, 0x32, 0, 0, 0][..],
            "bytes after the end of the payload",
        ),
        (kind::KICK, &[][..], "missing axis"),
        (kind::KICK, &[0, 0x70, 0x17][..], "missing kick size"),
        (
            kind::KICK,
            &[2, 0x70, 0x17, 0, 0][..],
            "axis other than 0 (plunge) or 1 (pitch)",
        ),
        (
            kind::KICK,
            &[1, 0, 0, 0, 0, 0][..],
            "bytes after the end of the payload",
        ),
    ] {
        let got = d.feed_collect(&wire_with_payload(k, payload));
        assert_eq!(got.len(), 1, "{payload:?}");
        let msg = match &got[0] {
            Err(e @ DecodeError::Malformed { .. }) => e.to_string(),
            other => panic!("{payload:?}: {other:?}"),
        };
        assert!(msg.contains(why), "{msg}");
    }
    assert_eq!(d.stats().malformed, 6);
    // The good ones decode.
    let got = d.feed_collect(&wire_with_payload(kind::KICK, &[1, 0xa5, 0x77, 0xff, 0xff]));
    assert_eq!(
        got,
        vec![Ok(Frame {
            seq: 9,
            body: Body::Command(Command::Kick {
                axis: Axis::Pitch,
                size: -34_907,
            }),
        })]
    );
}

#[test]
fn encoder_refuses_unbounded_content() {
    let mut i = info(MAX_CHANNELS + 1);
    assert!(
        encode_to_vec(&Frame {
            seq: 0,
            body: Body::Info(i.clone())
        })
        .is_err()
    );
    i.channels.truncate(2);
    i.channels[0].name = "x".repeat(MAX_NAME_LEN + 1);
    let e = encode_to_vec(&Frame {
        seq: 0,
        body: Body::Info(i),
    })
    .unwrap_err();
    assert!(e.to_string().contains("channel 0: name"), "{e}");
    assert!(Command::set_rate_hz(2500.0).is_none());
    assert_eq!(
        Command::set_rate_hz(1000.0),
        Some(Command::SetRate {
            millihertz: 1_000_000
        })
    );
}

#[test]
fn link_core_converts_counts_and_counts_gaps_and_repeats() {
    let p = Profile::nata2();
    let cal = Calibration::from_profile(&p);
    let mut core = LinkCore::new(cal, Default::default(), p.air.rho_kg_m3);
    let mut wire = Vec::new();
    let pitot_counts = cal.counts(Channel::Pitot as usize, 0.5 * 1.225 * 12.0 * 12.0);
    for seq in [0u32, 1, 2, 2, 5, 6] {
        let mut c = [0i32; N_CHANNELS];
        c[Channel::Plunge as usize] = 1000;
        c[Channel::Pitot as usize] = pitot_counts;
        let f = Frame {
            seq,
            body: Body::Sample(RawSample::new(seq as u64 * 1000, &c)),
        };
        flutterlab::rig::protocol::encode_frame(&f, &mut wire).unwrap();
    }
    let mut events = Vec::new();
    core.feed(&wire, |e| events.push(e));
    let st = core.stats();
    assert_eq!(
        (st.samples, st.samples_lost, st.repeats, st.gaps),
        (5, 2, 1, 1)
    );
    assert!(matches!(events[3], LinkEvent::Gap { lost: 2 }));
    let LinkEvent::Sample(s) = &events[4] else {
        panic!("{:?}", events[4])
    };
    assert!((s.t_s - 0.005).abs() < 1e-12);
    assert!((s.get(Channel::Plunge) - 1000.0 * 5e-6).abs() < 1e-15);
    assert!((st.speed_m_s - 12.0).abs() < 0.01);
}

fn arb_frame() -> impl Strategy<Value = Frame> {
    let sample = (
        any::<u64>(),
        prop::collection::vec(any::<i32>(), 1..=MAX_CHANNELS),
    )
        .prop_map(|(t, c)| Body::Sample(RawSample::new(t, &c)));
    let status = (any::<[bool; 7]>(), any::<u16>()).prop_map(|(b, f)| {
        Body::Status(RigStatus {
            plunge_locked: b[0],
            pitch_locked: b[1],
            streaming: b[2],
            takes_tunnel_speed: b[3],
            takes_kick: b[4],
            has_flap: b[5],
            watchdog: b[6],
            sensor_faults: f,
        })
    });
    let remote = prop_oneof![
        any::<u32>().prop_map(|mm_per_s| Command::TunnelSpeed { mm_per_s }),
        (any::<bool>(), any::<i32>()).prop_map(|(pitch, size)| Command::Kick {
            axis: if pitch { Axis::Pitch } else { Axis::Plunge },
            size,
        }),
        (-523_599i32..=523_599).prop_map(|microradians| Command::Flap { microradians }),
    ]
    .prop_map(Body::Command);
    let ack = (any::<u32>(), any::<u8>(), 0u8..4).prop_map(|(s, k, r)| {
        Body::Ack(Ack {
            command_seq: s,
            command_kind: k,
            result: AckResult::from_code(r).unwrap(),
        })
    });
    let inf = (1usize..=MAX_CHANNELS).prop_map(|n| Body::Info(info(n)));
    (
        any::<u32>(),
        prop_oneof![4 => sample, 1 => status, 1 => ack, 1 => inf, 1 => remote],
    )
        .prop_map(|(seq, body)| Frame { seq, body })
}

#[derive(Debug, Clone)]
enum Fault {
    None,
    /// Flip bit `bit` of byte `at` (modulo the frame's length without its delimiter).
    Flip {
        at: usize,
        bit: u8,
    },
    /// Garbage before the frame.
    Garbage(Vec<u8>),
}

fn arb_fault() -> impl Strategy<Value = Fault> {
    prop_oneof![
        6 => Just(Fault::None),
        2 => (any::<usize>(), 0u8..8).prop_map(|(at, bit)| Fault::Flip { at, bit }),
        2 => prop::collection::vec(any::<u8>(), 1..80).prop_map(Fault::Garbage),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Every frame no fault touched is recovered, in order; nothing else is accepted.
    #[test]
    fn faulty_stream_split_anywhere(
        items in prop::collection::vec((arb_frame(), arb_fault()), 1..40),
        cuts in prop::collection::vec(1usize..300, 1..50),
    ) {
        let mut stream = Vec::new();
        let mut expected = Vec::new();
        for (frame, fault) in &items {
            let mut wire = encode_to_vec(frame).unwrap();
            let touched = match fault {
                Fault::None => false,
                Fault::Flip { at, bit } => {
                    let i = at % (wire.len() - 1);
                    wire[i] ^= 1 << bit;
                    true
                }
                Fault::Garbage(g) => {
                    stream.extend_from_slice(g);
                    *g.last().unwrap() != 0
                }
            };
            stream.extend_from_slice(&wire);
            if !touched {
                expected.push(frame.clone());
            }
        }
        let mut d = Decoder::new();
        let cap = d.buffer_capacity();
        let mut got = Vec::new();
        let mut rest = &stream[..];
        let mut k = 0;
        while !rest.is_empty() {
            let n = cuts[k % cuts.len()].min(rest.len());
            d.feed(&rest[..n], |r| if let Ok(f) = r { got.push(f) });
            prop_assert!(d.buffered() <= MAX_ENCODED_FRAME);
            rest = &rest[n..];
            k += 1;
        }
        prop_assert_eq!(got, expected);
        prop_assert_eq!(d.buffer_capacity(), cap);
    }

    /// Random bytes: no panic, bounded buffer, nothing accepted that is not a valid frame.
    #[test]
    fn random_bytes_never_panic(
        data in prop::collection::vec(any::<u8>(), 0..20_000),
        chunk in 1usize..5000,
    ) {
        let mut d = Decoder::new();
        let cap = d.buffer_capacity();
        for c in data.chunks(chunk) {
            d.feed(c, |r| if let Ok(f) = r {
                // Anything accepted re-encodes to valid bytes (it passed the CRC).
                assert!(encode_to_vec(&f).is_ok());
            });
            prop_assert!(d.buffered() <= MAX_ENCODED_FRAME);
        }
        prop_assert_eq!(d.buffer_capacity(), cap);
        prop_assert_eq!(d.stats().bytes, data.len() as u64);
    }
}
