//! Property tests of the wire codecs: every request and reply round-trips, and arbitrary
//! bytes never panic a parser or the firmware.

mod common;

use fpu_firmware::wire::*;
use proptest::prelude::*;

fn segment_word() -> impl Strategy<Value = SegmentWord> {
    (0u16..=0x3FFF, any::<bool>(), any::<bool>()).prop_map(|(magnitude, pause, clockwise)| {
        SegmentWord {
            magnitude,
            pause,
            clockwise,
        }
    })
}

fn direction() -> impl Strategy<Value = Direction> {
    prop_oneof![Just(Direction::AntiClockwise), Just(Direction::Clockwise)]
}

fn serial() -> impl Strategy<Value = [u8; 6]> {
    (0usize..=6, prop::array::uniform6(32u8..=126)).prop_map(|(n, mut s)| {
        for b in &mut s[n..] {
            *b = 0;
        }
        s
    })
}

fn request() -> impl Strategy<Value = Request> {
    use Request as R;
    let simple = prop::sample::select(vec![
        R::ExecuteMotion,
        R::AbortMotion,
        R::LockUnit,
        R::UnlockUnit,
        R::PingFpu,
        R::ResetFpu,
        R::RepeatMotion,
        R::ReverseMotion,
        R::EnableBetaCollisionProtection,
        R::GetFirmwareVersion,
        R::CheckIntegrity,
        R::EnableAlphaLimitProtection,
        R::EnableMove,
        R::ReadSerialNumber,
    ]);
    let i24 = -(1i32 << 23)..(1i32 << 23);
    prop_oneof![
        simple,
        (any::<[bool; 3]>(), segment_word(), segment_word()).prop_map(|(f, alpha, beta)| {
            R::ConfigMotion {
                flags: SegmentFlags {
                    first: f[0],
                    last: f[1],
                    confirm: f[2],
                },
                alpha,
                beta,
            }
        }),
        any::<u16>().prop_map(|address| R::ReadRegister { address }),
        any::<[bool; 5]>().prop_map(|f| R::FindDatum(DatumFlags {
            skip_alpha: f[0],
            skip_beta: f[1],
            auto: f[2],
            beta_anticlockwise: f[3],
            no_timeout: f[4],
        })),
        (i24.clone(), i24).prop_map(|(alpha, beta)| R::ResetStepCounter { alpha, beta }),
        direction().prop_map(R::FreeBetaCollision),
        direction().prop_map(R::FreeAlphaLimitBreach),
        prop::sample::select(vec![1u8, 2, 4, 8]).prop_map(R::SetUstepLevel),
        (1001u32..=8_388_607).prop_map(R::SetTicksPerSegment),
        (1u16..=5000)
            .prop_flat_map(|min| (Just(min), min..=5000))
            .prop_map(|(min, max)| R::SetStepsPerSegment { min, max }),
        serial().prop_map(R::WriteSerialNumber),
    ]
}

fn state() -> impl Strategy<Value = FpuState> {
    prop::sample::select(FpuState::ALL.to_vec())
}

fn error() -> impl Strategy<Value = ErrorCode> {
    prop::sample::select(ErrorCode::ALL.to_vec())
}

/// A reply whose body shape matches its code, as the firmware builds them.
fn reply() -> impl Strategy<Value = Reply> {
    let status = (0u16..0x800).prop_map(StatusWord::from_bits);
    let standard_code = prop::sample::select(vec![
        2u8, 3, 4, 5, 7, 8, 9, 10, 11, 12, 13, 14, 15, 18, 19, 20, 21, 22, 24, 25, 27, 28, 29, 30,
        0, 31,
    ]);
    let body = prop_oneof![
        (
            standard_code,
            state(),
            error(),
            ALPHA_MIN_COUNT..=ALPHA_MAX_COUNT,
            BETA_MIN_COUNT..=BETA_MAX_COUNT
        )
            .prop_map(|(c, state, error, alpha, beta)| (
                c,
                ReplyBody::Standard {
                    state,
                    error,
                    alpha,
                    beta
                }
            )),
        (
            state(),
            error(),
            any::<u8>(),
            prop::sample::select(WaveformError::ALL.to_vec())
        )
            .prop_map(|(state, error, segments, waveform_error)| (
                1,
                ReplyBody::ConfigMotion {
                    state,
                    error,
                    segments,
                    waveform_error
                }
            )),
        (state(), error(), any::<u16>(), any::<u8>()).prop_map(|(state, error, address, value)| (
            6,
            ReplyBody::Register {
                state,
                error,
                address,
                value
            }
        )),
        (state(), error(), any::<u32>()).prop_map(|(state, error, crc32)| (
            17,
            ReplyBody::Integrity {
                state,
                error,
                crc32
            }
        )),
        (state(), error(), any::<i16>(), any::<i16>()).prop_map(|(state, error, a, b)| (
            26,
            ReplyBody::Datum {
                state,
                error,
                alpha_deviation: a,
                beta_deviation: b
            }
        )),
        (any::<[u8; 3]>(), 0u8..128, 0u8..16, 0u8..32).prop_map(|(v, year, month, day)| (
            16,
            ReplyBody::FirmwareVersion {
                major: v[0],
                minor: v[1],
                patch: v[2],
                date: FirmwareDate { year, month, day }
            }
        )),
        any::<[u8; 6]>().prop_map(|s| (23, ReplyBody::SerialNumber(s))),
    ];
    (any::<u8>(), status, body).prop_map(|(seq, status, (code, body))| {
        // A serial-number reply has room for status bits 0..2 only.
        let status = if code == 23 {
            StatusWord::from_bits(status.bits() & 0x7)
        } else {
            status
        };
        Reply {
            seq,
            code,
            status,
            body,
        }
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn requests_round_trip(seq in any::<u8>(), request in request()) {
        let frame = RequestFrame { seq, request };
        let bytes = frame.emit();
        prop_assert_eq!(bytes.len(), request_len(request.code()));
        prop_assert_eq!(RequestFrame::parse(&bytes), Ok(frame));
    }

    #[test]
    fn replies_round_trip(reply in reply()) {
        let bytes = reply.emit();
        prop_assert_eq!(bytes.len(), reply_len(reply.code));
        prop_assert_eq!(Reply::parse(&bytes), Ok(reply));
    }

    #[test]
    fn step_counts_saturate_at_the_markers(count in any::<i32>()) {
        let a = decode_alpha(encode_alpha(count));
        prop_assert_eq!(a, count.clamp(ALPHA_MIN_COUNT, ALPHA_MAX_COUNT));
        let b = decode_beta(encode_beta(count));
        prop_assert_eq!(b, count.clamp(BETA_MIN_COUNT, BETA_MAX_COUNT));
    }

    #[test]
    fn parsers_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..12)) {
        let _ = RequestFrame::parse(&bytes);
        let _ = Reply::parse(&bytes);
        // Whatever a request parser accepts re-emits to the same bytes.
        if let Ok(frame) = RequestFrame::parse(&bytes) {
            let mut canonical = bytes.clone();
            canonical[1] &= 0x1F;
            let emitted = frame.emit();
            prop_assert_eq!(emitted.as_slice(), canonical.as_slice());
        }
    }

    /// Any frame at all, in any order, to an FPU in any reachable state: the firmware
    /// never panics, and every reply it sends is well formed.
    #[test]
    fn firmware_survives_arbitrary_frames(
        frames in prop::collection::vec((0u16..0x800, prop::collection::vec(any::<u8>(), 0..9)), 1..40),
        gaps in prop::collection::vec(0u64..200_000, 40),
    ) {
        let mut rig = common::Rig::with(common::board_near_datum(), Default::default());
        for ((id, data), gap) in frames.iter().zip(&gaps) {
            let frame = CanFrame::from_parts(*id, data).unwrap();
            rig.fw.receive(&frame);
            for r in rig.advance(*gap) {
                prop_assert_eq!(r.emit().len(), reply_len(r.code));
            }
        }
    }
}

#[test]
fn malformed_requests_are_typed_errors() {
    assert_eq!(
        RequestFrame::parse(&[]),
        Err(WireError::TooShort { len: 0 })
    );
    assert_eq!(
        RequestFrame::parse(&[1]),
        Err(WireError::TooShort { len: 1 })
    );
    assert_eq!(
        RequestFrame::parse(&[1, 7, 0]),
        Err(WireError::BadLength {
            code: 7,
            expected: 2,
            len: 3
        })
    );
    assert_eq!(
        RequestFrame::parse(&[1, 15, 3]),
        Err(WireError::BadParameter {
            code: 15,
            field: "microstep level"
        })
    );
    assert_eq!(
        RequestFrame::parse(&[1, 14, 2]),
        Err(WireError::BadParameter {
            code: 14,
            field: "direction"
        })
    );
    assert!(
        RequestFrame::parse(&[1, 20, 0xE8, 0x03, 0x00]).is_err(),
        "1000 ticks"
    );
    assert!(
        RequestFrame::parse(&[1, 21, 10, 0, 5, 0, 0, 0]).is_err(),
        "min > max"
    );
    assert!(
        RequestFrame::parse(&[1, 24, b'A', 0, b'B', 0, 0, 0]).is_err(),
        "NUL inside"
    );
    assert_eq!(
        Identifier::from_raw(0x800),
        Err(WireError::BadIdentifier { raw: 0x800 })
    );
    assert_eq!(
        Identifier::from_raw(77),
        Err(WireError::BadIdentifier { raw: 77 })
    );
    // Replies with the wrong DLC are rejected, as the driver drops them.
    assert!(Reply::parse(&[1, 1, 0, 5, 1, 0, 0, 0]).is_err());
    assert!(Reply::parse(&[1, 7, 0, 5, 1, 0]).is_err());
}
