//! The gateway link framing (spec §2.2–2.4).

use fpu_firmware::ethercan::{self, ClientMessage, DLE, Decoder, ETX, EthercanError, STX};
use fpu_firmware::wire::CanFrame;
use heapless::Vec;
use proptest::prelude::*;
use proptest::test_runner::RngSeed;

fn stuffed(raw: &[u8]) -> std::vec::Vec<u8> {
    let mut out = Vec::new();
    ethercan::encode(raw, &mut out).unwrap();
    out.to_vec()
}

fn decode_all(d: &mut Decoder, bytes: &[u8]) -> std::vec::Vec<std::vec::Vec<u8>> {
    bytes
        .iter()
        .filter_map(|&b| d.push(b))
        .map(|m| m.to_vec())
        .collect()
}

#[test]
fn dle_is_doubled_and_stx_etx_are_not_escaped() {
    assert_eq!(
        stuffed(&[0x00, 0x10, 0x02, 0x03]),
        [DLE, STX, 0x00, DLE, DLE, 0x02, 0x03, DLE, ETX]
    );
    assert_eq!(stuffed(&[]), [DLE, STX, DLE, ETX]);
    let mut out = Vec::new();
    assert_eq!(
        ethercan::encode(&[0; 12], &mut out),
        Err(EthercanError::TooLong { len: 12 })
    );
}

#[test]
fn the_sync_configuration_of_appendix_a_decodes() {
    let cases: [(&[u8], ClientMessage); 5] = [
        (
            &[0x08, 0x00, 0x00, 0x01, 0x03],
            ClientMessage::StoreSync {
                slot: 0,
                frame: CanFrame::from_parts(0, &[1, 3]).unwrap(),
            },
        ),
        (
            &[0x0A, 0x00, 0x00, 0x1F],
            ClientMessage::Mask {
                slot: 0,
                mask: 0x1F,
            },
        ),
        (
            &[0x09, 0x00, 0x00, 0x01, 0x02],
            ClientMessage::StoreSync {
                slot: 1,
                frame: CanFrame::from_parts(0, &[1, 2]).unwrap(),
            },
        ),
        (&[0x06, 0x77, 0x07, 0x01], ClientMessage::Delay { ms: 1 }),
        (&[0x07, 0x00, 0x00, 0x01], ClientMessage::Sync { slot: 1 }),
    ];
    for (raw, want) in cases {
        assert_eq!(ClientMessage::parse(raw), Ok(want), "{raw:02X?}");
    }
    assert_eq!(
        ClientMessage::parse(&[0x00, 0x01, 0x03, 0x01, 0x07]),
        Ok(ClientMessage::Can {
            bus: 0,
            frame: CanFrame::from_parts(0x301, &[1, 7]).unwrap()
        })
    );
    assert_eq!(
        ClientMessage::parse(&[0x00, 0x01]),
        Err(EthercanError::TooShort { len: 2 })
    );
    assert_eq!(
        ClientMessage::parse(&[0x07, 0, 0]),
        Err(EthercanError::BadPayload { address: 7, len: 0 })
    );
    assert_eq!(
        ClientMessage::parse(&[0x00, 0xFF, 0xFF]),
        Err(EthercanError::BadIdentifier { raw: 0xFFFF })
    );
    assert_eq!(
        ClientMessage::parse(&[0x20, 0, 0]),
        Err(EthercanError::UnknownAddress { address: 0x20 })
    );
    assert!(matches!(
        ClientMessage::parse(&[0xC0, 0, 0]),
        Ok(ClientMessage::Diagnostic { address: 0xC0, .. })
    ));
}

#[test]
fn garbage_is_counted_and_the_stream_resynchronises() {
    let mut d = Decoder::new();
    let mut bytes = vec![0x55, 0x66];
    bytes.extend([DLE, STX, 1, 2, DLE, 0x44]); // bad escape inside a frame
    bytes.extend(stuffed(&[0x00, 0x01, 0x03, 0x01, 0x07]));
    bytes.extend([DLE, STX, 1, 2, 3]); // frame cut short by a new start
    bytes.extend(stuffed(&[0x07, 0x00, 0x00, 0x01]));
    bytes.extend([DLE, STX]);
    bytes.extend([0xAA; 12]); // too long
    bytes.extend([DLE, ETX]);
    let got = decode_all(&mut d, &bytes);
    assert_eq!(
        got,
        [
            vec![0x00, 0x01, 0x03, 0x01, 0x07],
            vec![0x07, 0x00, 0x00, 0x01]
        ]
    );
    assert_eq!(d.stats.frames, 2);
    assert_eq!(d.stats.discarded, 3);
    assert_eq!(d.stats.stray, 2);
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 2000,
        rng_seed: RngSeed::Fixed(0x5EED_0004),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn framing_round_trips_any_message_sequence(msgs in prop::collection::vec(prop::collection::vec(any::<u8>(), 0..=11), 0..20)) {
        let mut bytes = std::vec::Vec::new();
        for m in &msgs {
            bytes.extend(stuffed(m));
        }
        let mut d = Decoder::new();
        prop_assert_eq!(decode_all(&mut d, &bytes), msgs);
    }

    #[test]
    fn arbitrary_streams_never_panic_and_resynchronise(noise in prop::collection::vec(any::<u8>(), 0..200), msg in prop::collection::vec(any::<u8>(), 0..=11)) {
        let mut d = Decoder::new();
        decode_all(&mut d, &noise);
        // After any noise, two clean frames: at least the second arrives intact.
        let mut tail = stuffed(&msg);
        tail.extend(stuffed(&msg));
        let got = decode_all(&mut d, &tail);
        prop_assert!(got.last() == Some(&msg));
        let _ = ClientMessage::parse(&msg);
    }
}
