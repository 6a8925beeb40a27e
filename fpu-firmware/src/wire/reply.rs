//! FPU → driver replies and messages (spec §3.3, §4.3).

use heapless::Vec;

use super::{
    Code, ErrorCode, FpuState, MessageCode, StatusWord, WaveformError, WireError, decode_alpha,
    decode_beta, encode_alpha, encode_beta,
};

/// Firmware build date as packed in GET_FIRMWARE_VERSION bytes 6..7.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct FirmwareDate {
    /// Year minus 2000, 0..=127.
    pub year: u8,
    /// Month, 0..=15 on the wire (1..=12 when sane).
    pub month: u8,
    /// Day, 0..=31.
    pub day: u8,
}

impl FirmwareDate {
    /// Packs `year | month << 7 | day << 11`.
    pub const fn to_u16(self) -> u16 {
        (self.year as u16 & 0x7F) | (self.month as u16 & 0xF) << 7 | (self.day as u16 & 0x1F) << 11
    }

    /// Unpacks the 16-bit field.
    pub const fn from_u16(v: u16) -> FirmwareDate {
        FirmwareDate {
            year: (v & 0x7F) as u8,
            month: ((v >> 7) & 0xF) as u8,
            day: (v >> 11) as u8,
        }
    }
}

/// What follows the header of a reply, chosen by its code.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ReplyBody {
    /// State, error and both step counts (most replies and messages).
    Standard {
        /// Reported state.
        state: FpuState,
        /// Error nibble.
        error: ErrorCode,
        /// Alpha count (saturated to the alpha range on the wire).
        alpha: i32,
        /// Beta count (saturated to i16 on the wire).
        beta: i32,
    },
    /// CONFIG_MOTION (DLC 6).
    ConfigMotion {
        /// Reported state.
        state: FpuState,
        /// Error nibble.
        error: ErrorCode,
        /// Segments stored so far.
        segments: u8,
        /// Waveform error detail.
        waveform_error: WaveformError,
    },
    /// READ_REGISTER (DLC 7).
    Register {
        /// Reported state.
        state: FpuState,
        /// Error nibble.
        error: ErrorCode,
        /// Register address echoed.
        address: u16,
        /// Its value.
        value: u8,
    },
    /// CHECK_INTEGRITY.
    Integrity {
        /// Reported state.
        state: FpuState,
        /// Error nibble.
        error: ErrorCode,
        /// CRC32 of the firmware image.
        crc32: u32,
    },
    /// FINISHED_DATUM: residual counts when each datum edge was found.
    Datum {
        /// Reported state.
        state: FpuState,
        /// Error nibble.
        error: ErrorCode,
        /// Alpha residual.
        alpha_deviation: i16,
        /// Beta residual.
        beta_deviation: i16,
    },
    /// GET_FIRMWARE_VERSION: byte 3 carries the major version, so no state or error.
    FirmwareVersion {
        /// Major.
        major: u8,
        /// Minor.
        minor: u8,
        /// Patch.
        patch: u8,
        /// Build date.
        date: FirmwareDate,
    },
    /// READ_SERIAL_NUMBER: bytes 2..7 carry the serial, so only status bits 0..2 survive.
    SerialNumber([u8; 6]),
}

/// A reply or asynchronous message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Reply {
    /// Echoed sequence number (for messages: that of the command that started the
    /// operation).
    pub seq: u8,
    /// Raw 5-bit code: the echoed command code, or a message code 25..30. Replies to
    /// unknown requests echo their code too.
    pub code: u8,
    /// Status word (for [`ReplyBody::SerialNumber`] only bits 0..2 are carried).
    pub status: StatusWord,
    /// The rest.
    pub body: ReplyBody,
}

/// CAN DLC the driver requires for a reply with this code (spec §3.3).
pub const fn reply_len(code: u8) -> usize {
    match code {
        1 => 6,
        6 => 7,
        _ => 8,
    }
}

fn state_of(code: u8, nibble: u8) -> Result<FpuState, WireError> {
    FpuState::from_u8(nibble).ok_or(WireError::BadParameter {
        code,
        field: "state",
    })
}

fn error_of(nibble: u8) -> ErrorCode {
    // All 16 nibble values are defined.
    ErrorCode::from_u8(nibble).unwrap_or(ErrorCode::InvalidCommand)
}

impl Reply {
    /// The message code, if this is an asynchronous message.
    pub fn message(&self) -> Option<MessageCode> {
        MessageCode::from_u8(self.code)
    }

    /// The command code, if this answers a known request.
    pub fn command(&self) -> Option<Code> {
        Code::from_u8(self.code)
    }

    /// State and error, for bodies that carry them.
    pub fn state_and_error(&self) -> Option<(FpuState, ErrorCode)> {
        match self.body {
            ReplyBody::Standard { state, error, .. }
            | ReplyBody::ConfigMotion { state, error, .. }
            | ReplyBody::Register { state, error, .. }
            | ReplyBody::Integrity { state, error, .. }
            | ReplyBody::Datum { state, error, .. } => Some((state, error)),
            ReplyBody::FirmwareVersion { .. } | ReplyBody::SerialNumber(_) => None,
        }
    }

    /// Parses a reply payload; the body shape follows the code.
    pub fn parse(d: &[u8]) -> Result<Reply, WireError> {
        if d.len() < 2 {
            return Err(WireError::TooShort { len: d.len() });
        }
        let code = d[1] & 0x1F;
        let expected = reply_len(code);
        if d.len() != expected {
            return Err(WireError::BadLength {
                code,
                expected,
                len: d.len(),
            });
        }
        if code == Code::ReadSerialNumber.get() {
            return Ok(Reply {
                seq: d[0],
                code,
                status: StatusWord::from_header(d[1], 0),
                body: ReplyBody::SerialNumber([d[2], d[3], d[4], d[5], d[6], d[7]]),
            });
        }
        let status = StatusWord::from_header(d[1], d[2]);
        let u16_at = |i: usize| u16::from_le_bytes([d[i], d[i + 1]]);
        let body = if code == Code::GetFirmwareVersion.get() {
            ReplyBody::FirmwareVersion {
                major: d[3],
                minor: d[4],
                patch: d[5],
                date: FirmwareDate::from_u16(u16_at(6)),
            }
        } else {
            let state = state_of(code, d[3] & 0xF)?;
            let error = error_of(d[3] >> 4);
            match code {
                1 => ReplyBody::ConfigMotion {
                    state,
                    error,
                    segments: d[4],
                    waveform_error: WaveformError::from_u8(d[5]).ok_or(
                        WireError::BadParameter {
                            code,
                            field: "waveform error",
                        },
                    )?,
                },
                6 => ReplyBody::Register {
                    state,
                    error,
                    address: u16::from_be_bytes([d[4], d[5]]),
                    value: d[6],
                },
                17 => ReplyBody::Integrity {
                    state,
                    error,
                    crc32: u32::from_le_bytes([d[4], d[5], d[6], d[7]]),
                },
                26 => ReplyBody::Datum {
                    state,
                    error,
                    alpha_deviation: u16_at(4) as i16,
                    beta_deviation: u16_at(6) as i16,
                },
                _ => ReplyBody::Standard {
                    state,
                    error,
                    alpha: decode_alpha(u16_at(4)),
                    beta: decode_beta(u16_at(6)),
                },
            }
        };
        Ok(Reply {
            seq: d[0],
            code,
            status,
            body,
        })
    }

    /// The CAN payload (6, 7 or 8 bytes).
    pub fn emit(&self) -> Vec<u8, 8> {
        let (hi3, d2) = self.status.to_header();
        let d1 = (self.code & 0x1F) | hi3;
        let sd = |s: FpuState, e: ErrorCode| s.get() | e.get() << 4;
        let mut out: Vec<u8, 8> = Vec::new();
        let mut put = |bytes: &[u8]| {
            let _ = out.extend_from_slice(bytes);
        };
        match self.body {
            ReplyBody::SerialNumber(s) => {
                put(&[self.seq, d1]);
                put(&s);
            }
            ReplyBody::FirmwareVersion {
                major,
                minor,
                patch,
                date,
            } => {
                put(&[self.seq, d1, d2, major, minor, patch]);
                put(&date.to_u16().to_le_bytes());
            }
            ReplyBody::Standard {
                state,
                error,
                alpha,
                beta,
            } => {
                put(&[self.seq, d1, d2, sd(state, error)]);
                put(&encode_alpha(alpha).to_le_bytes());
                put(&encode_beta(beta).to_le_bytes());
            }
            ReplyBody::ConfigMotion {
                state,
                error,
                segments,
                waveform_error,
            } => put(&[
                self.seq,
                d1,
                d2,
                sd(state, error),
                segments,
                waveform_error.get(),
            ]),
            ReplyBody::Register {
                state,
                error,
                address,
                value,
            } => {
                put(&[self.seq, d1, d2, sd(state, error)]);
                put(&address.to_be_bytes());
                put(&[value]);
            }
            ReplyBody::Integrity {
                state,
                error,
                crc32,
            } => {
                put(&[self.seq, d1, d2, sd(state, error)]);
                put(&crc32.to_le_bytes());
            }
            ReplyBody::Datum {
                state,
                error,
                alpha_deviation,
                beta_deviation,
            } => {
                put(&[self.seq, d1, d2, sd(state, error)]);
                put(&alpha_deviation.to_le_bytes());
                put(&beta_deviation.to_le_bytes());
            }
        }
        out
    }
}
