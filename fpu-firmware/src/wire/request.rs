//! Driver → FPU requests (spec §3.2, §4.2).

use heapless::Vec;

use super::{Code, WireError};

/// Direction parameter of the free-collision / free-limit commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Direction {
    /// Wire value 0: increasing step counts.
    AntiClockwise,
    /// Wire value 1: decreasing step counts.
    Clockwise,
}

impl Direction {
    /// The sign of the steps moved in this direction.
    pub const fn sign(self) -> i32 {
        match self {
            Direction::AntiClockwise => 1,
            Direction::Clockwise => -1,
        }
    }
}

/// Flags of a CONFIG_MOTION segment (byte 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct SegmentFlags {
    /// Bit 0: first segment of a waveform; clears the table.
    pub first: bool,
    /// Bit 1: last segment; the waveform becomes ready.
    pub last: bool,
    /// Bit 2: the FPU must reply to this segment.
    pub confirm: bool,
}

impl SegmentFlags {
    fn to_byte(self) -> u8 {
        self.first as u8 | (self.last as u8) << 1 | (self.confirm as u8) << 2
    }
}

/// Largest step magnitude a segment field can hold (14 bits).
pub const MAX_SEGMENT_MAGNITUDE: u16 = 0x3FFF;

/// One arm's entry in a CONFIG_MOTION segment: a 14-bit magnitude, a pause bit and a
/// direction bit. Kept raw so that a pause's filler magnitude survives a round trip.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct SegmentWord {
    /// Step magnitude, at most [`MAX_SEGMENT_MAGNITUDE`]; ignored when `pause` is set.
    pub magnitude: u16,
    /// No steps in this segment.
    pub pause: bool,
    /// Steps are clockwise (negative counts).
    pub clockwise: bool,
}

impl SegmentWord {
    /// Encodes a signed step count the way the driver does: zero becomes a pause whose
    /// magnitude field carries `pause_filler` (the minimum step count, 62 by default).
    /// `None` if |steps| does not fit in 14 bits.
    pub fn from_steps(steps: i32, pause_filler: u16) -> Option<SegmentWord> {
        if steps == 0 {
            return Some(SegmentWord {
                magnitude: pause_filler & MAX_SEGMENT_MAGNITUDE,
                pause: true,
                clockwise: false,
            });
        }
        let magnitude = u16::try_from(steps.unsigned_abs()).ok()?;
        if magnitude > MAX_SEGMENT_MAGNITUDE {
            return None;
        }
        Some(SegmentWord {
            magnitude,
            pause: false,
            clockwise: steps < 0,
        })
    }

    /// The signed step count: 0 for a pause, negative when clockwise.
    pub const fn steps(self) -> i32 {
        if self.pause {
            0
        } else if self.clockwise {
            -(self.magnitude as i32)
        } else {
            self.magnitude as i32
        }
    }

    fn to_bytes(self) -> [u8; 2] {
        [
            self.magnitude as u8,
            ((self.magnitude >> 8) as u8 & 0x3F)
                | (self.pause as u8) << 6
                | (self.clockwise as u8) << 7,
        ]
    }

    fn from_bytes(lo: u8, hi: u8) -> SegmentWord {
        SegmentWord {
            magnitude: lo as u16 | ((hi as u16 & 0x3F) << 8),
            pause: hi & 0x40 != 0,
            clockwise: hi & 0x80 != 0,
        }
    }
}

/// Flags of FIND_DATUM (byte 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct DatumFlags {
    /// Bit 0: do not search the alpha arm.
    pub skip_alpha: bool,
    /// Bit 1: do not search the beta arm.
    pub skip_beta: bool,
    /// Bit 2: choose the beta direction from the step counter (needs a referenced FPU).
    pub auto: bool,
    /// Bit 3: beta searches anti-clockwise (ignored with `auto`).
    pub beta_anticlockwise: bool,
    /// Bit 4: no firmware time-out.
    pub no_timeout: bool,
}

impl DatumFlags {
    fn to_byte(self) -> u8 {
        self.skip_alpha as u8
            | (self.skip_beta as u8) << 1
            | (self.auto as u8) << 2
            | (self.beta_anticlockwise as u8) << 3
            | (self.no_timeout as u8) << 4
    }
}

/// A request's parameters (spec §4.2), already range-checked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[allow(missing_docs)]
pub enum Request {
    /// One waveform segment.
    ConfigMotion {
        flags: SegmentFlags,
        alpha: SegmentWord,
        beta: SegmentWord,
    },
    ExecuteMotion,
    AbortMotion,
    LockUnit,
    UnlockUnit,
    /// Read one byte; `address` = bank << 8 | offset.
    ReadRegister {
        address: u16,
    },
    PingFpu,
    ResetFpu,
    FindDatum(DatumFlags),
    /// New counter values, each a 24-bit two's complement number.
    ResetStepCounter {
        alpha: i32,
        beta: i32,
    },
    RepeatMotion,
    ReverseMotion,
    EnableBetaCollisionProtection,
    FreeBetaCollision(Direction),
    /// Microstepping level 1, 2, 4 or 8.
    SetUstepLevel(u8),
    GetFirmwareVersion,
    CheckIntegrity,
    FreeAlphaLimitBreach(Direction),
    EnableAlphaLimitProtection,
    /// Segment duration in 100 ns ticks, 1001..=8_388_607.
    SetTicksPerSegment(u32),
    /// Step-count bounds per segment, 0 < min ≤ max ≤ 5000.
    SetStepsPerSegment {
        min: u16,
        max: u16,
    },
    EnableMove,
    ReadSerialNumber,
    /// Six bytes of printable ASCII, NUL-padded at the end.
    WriteSerialNumber([u8; 6]),
}

/// Request payload length, header included, for a code (spec §4.1).
pub const fn request_len(code: Code) -> usize {
    use Code::*;
    match code {
        ConfigMotion => 7,
        ReadRegister => 4,
        FindDatum | FreeBetaCollision | SetUstepLevel | FreeAlphaLimitBreach => 3,
        ResetStepCounter | WriteSerialNumber => 8,
        SetTicksPerSegment => 5,
        SetStepsPerSegment => 6,
        _ => 2,
    }
}

/// Smallest and largest SET_TICKS_PER_SEGMENT values the driver accepts.
pub const TICKS_PER_SEGMENT_RANGE: (u32, u32) = (1001, 8_388_607);
/// Largest SET_STEPS_PER_SEGMENT maximum the driver accepts.
pub const MAX_STEPS_PER_SEGMENT: u16 = 5000;

fn sign_extend_24(b: [u8; 3]) -> i32 {
    let v = b[0] as i32 | (b[1] as i32) << 8 | (b[2] as i32) << 16;
    (v << 8) >> 8
}

fn valid_serial(s: &[u8; 6]) -> bool {
    let end = s.iter().position(|&b| b == 0).unwrap_or(6);
    s[..end].iter().all(|b| (32..=126).contains(b)) && s[end..].iter().all(|&b| b == 0)
}

impl Request {
    /// The command code.
    pub const fn code(&self) -> Code {
        use Request::*;
        match self {
            ConfigMotion { .. } => Code::ConfigMotion,
            ExecuteMotion => Code::ExecuteMotion,
            AbortMotion => Code::AbortMotion,
            LockUnit => Code::LockUnit,
            UnlockUnit => Code::UnlockUnit,
            ReadRegister { .. } => Code::ReadRegister,
            PingFpu => Code::PingFpu,
            ResetFpu => Code::ResetFpu,
            FindDatum(_) => Code::FindDatum,
            ResetStepCounter { .. } => Code::ResetStepCounter,
            RepeatMotion => Code::RepeatMotion,
            ReverseMotion => Code::ReverseMotion,
            EnableBetaCollisionProtection => Code::EnableBetaCollisionProtection,
            FreeBetaCollision(_) => Code::FreeBetaCollision,
            SetUstepLevel(_) => Code::SetUstepLevel,
            GetFirmwareVersion => Code::GetFirmwareVersion,
            CheckIntegrity => Code::CheckIntegrity,
            FreeAlphaLimitBreach(_) => Code::FreeAlphaLimitBreach,
            EnableAlphaLimitProtection => Code::EnableAlphaLimitProtection,
            SetTicksPerSegment(_) => Code::SetTicksPerSegment,
            SetStepsPerSegment { .. } => Code::SetStepsPerSegment,
            EnableMove => Code::EnableMove,
            ReadSerialNumber => Code::ReadSerialNumber,
            WriteSerialNumber(_) => Code::WriteSerialNumber,
        }
    }

    /// Parses the parameters `p` (payload bytes 2..) of a request with `code`.
    pub fn parse(code: Code, p: &[u8]) -> Result<Request, WireError> {
        let raw = code.get();
        let expected = request_len(code);
        if p.len() + 2 != expected {
            return Err(WireError::BadLength {
                code: raw,
                expected,
                len: p.len() + 2,
            });
        }
        let bad = |field| WireError::BadParameter { code: raw, field };
        let direction = |b: u8| match b {
            0 => Ok(Direction::AntiClockwise),
            1 => Ok(Direction::Clockwise),
            _ => Err(bad("direction")),
        };
        use Request::*;
        Ok(match code {
            Code::ConfigMotion => {
                if p[0] & !0x07 != 0 {
                    return Err(bad("segment flags"));
                }
                ConfigMotion {
                    flags: SegmentFlags {
                        first: p[0] & 1 != 0,
                        last: p[0] & 2 != 0,
                        confirm: p[0] & 4 != 0,
                    },
                    alpha: SegmentWord::from_bytes(p[1], p[2]),
                    beta: SegmentWord::from_bytes(p[3], p[4]),
                }
            }
            Code::ExecuteMotion => ExecuteMotion,
            Code::AbortMotion => AbortMotion,
            Code::LockUnit => LockUnit,
            Code::UnlockUnit => UnlockUnit,
            Code::ReadRegister => ReadRegister {
                address: u16::from_be_bytes([p[0], p[1]]),
            },
            Code::PingFpu => PingFpu,
            Code::ResetFpu => ResetFpu,
            Code::FindDatum => {
                if p[0] & !0x1F != 0 {
                    return Err(bad("datum flags"));
                }
                FindDatum(DatumFlags {
                    skip_alpha: p[0] & 1 != 0,
                    skip_beta: p[0] & 2 != 0,
                    auto: p[0] & 4 != 0,
                    beta_anticlockwise: p[0] & 8 != 0,
                    no_timeout: p[0] & 16 != 0,
                })
            }
            Code::ResetStepCounter => ResetStepCounter {
                alpha: sign_extend_24([p[0], p[1], p[2]]),
                beta: sign_extend_24([p[3], p[4], p[5]]),
            },
            Code::RepeatMotion => RepeatMotion,
            Code::ReverseMotion => ReverseMotion,
            Code::EnableBetaCollisionProtection => EnableBetaCollisionProtection,
            Code::FreeBetaCollision => FreeBetaCollision(direction(p[0])?),
            Code::SetUstepLevel => match p[0] {
                1 | 2 | 4 | 8 => SetUstepLevel(p[0]),
                _ => return Err(bad("microstep level")),
            },
            Code::GetFirmwareVersion => GetFirmwareVersion,
            Code::CheckIntegrity => CheckIntegrity,
            Code::FreeAlphaLimitBreach => FreeAlphaLimitBreach(direction(p[0])?),
            Code::EnableAlphaLimitProtection => EnableAlphaLimitProtection,
            Code::SetTicksPerSegment => {
                let t = u32::from_le_bytes([p[0], p[1], p[2], 0]);
                if !(TICKS_PER_SEGMENT_RANGE.0..=TICKS_PER_SEGMENT_RANGE.1).contains(&t) {
                    return Err(bad("ticks per segment"));
                }
                SetTicksPerSegment(t)
            }
            Code::SetStepsPerSegment => {
                let min = u16::from_le_bytes([p[0], p[1]]);
                let max = u16::from_le_bytes([p[2], p[3]]);
                if min == 0 || min > max || max > MAX_STEPS_PER_SEGMENT {
                    return Err(bad("steps per segment"));
                }
                SetStepsPerSegment { min, max }
            }
            Code::EnableMove => EnableMove,
            Code::ReadSerialNumber => ReadSerialNumber,
            Code::WriteSerialNumber => {
                let s = [p[0], p[1], p[2], p[3], p[4], p[5]];
                if !valid_serial(&s) {
                    return Err(bad("serial number"));
                }
                WriteSerialNumber(s)
            }
        })
    }

    /// Appends the parameters to `out` (which already holds the header).
    fn emit_params(&self, out: &mut Vec<u8, 8>) {
        let mut put = |bytes: &[u8]| {
            // Lengths are fixed per code and never exceed 8 bytes in all.
            let _ = out.extend_from_slice(bytes);
        };
        use Request::*;
        match *self {
            ConfigMotion { flags, alpha, beta } => {
                put(&[flags.to_byte()]);
                put(&alpha.to_bytes());
                put(&beta.to_bytes());
            }
            ReadRegister { address } => put(&address.to_be_bytes()),
            FindDatum(flags) => put(&[flags.to_byte()]),
            ResetStepCounter { alpha, beta } => {
                put(&alpha.to_le_bytes()[..3]);
                put(&beta.to_le_bytes()[..3]);
            }
            FreeBetaCollision(d) | FreeAlphaLimitBreach(d) => {
                put(&[matches!(d, Direction::Clockwise) as u8])
            }
            SetUstepLevel(level) => put(&[level]),
            SetTicksPerSegment(t) => put(&t.to_le_bytes()[..3]),
            SetStepsPerSegment { min, max } => {
                put(&min.to_le_bytes());
                put(&max.to_le_bytes());
            }
            WriteSerialNumber(s) => put(&s),
            _ => {}
        }
    }
}

/// A complete request: sequence number plus parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct RequestFrame {
    /// Sequence number echoed by the FPU (0 = unchecked).
    pub seq: u8,
    /// The command.
    pub request: Request,
}

impl RequestFrame {
    /// Splits a payload into sequence number and raw 5-bit code without looking further;
    /// the firmware needs these to answer even a malformed request.
    pub fn header(payload: &[u8]) -> Result<(u8, u8), WireError> {
        match payload {
            [seq, code, ..] => Ok((*seq, code & 0x1F)),
            _ => Err(WireError::TooShort { len: payload.len() }),
        }
    }

    /// Parses a whole CAN payload.
    pub fn parse(payload: &[u8]) -> Result<RequestFrame, WireError> {
        let (seq, raw) = RequestFrame::header(payload)?;
        let code = Code::from_u8(raw).ok_or(WireError::UnknownCode { code: raw })?;
        Ok(RequestFrame {
            seq,
            request: Request::parse(code, &payload[2..])?,
        })
    }

    /// The CAN payload.
    pub fn emit(&self) -> Vec<u8, 8> {
        let mut out = Vec::new();
        let _ = out.extend_from_slice(&[self.seq, self.request.code().get()]);
        self.request.emit_params(&mut out);
        out
    }
}
