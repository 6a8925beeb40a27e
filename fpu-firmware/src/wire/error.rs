use core::fmt;

/// Why a CAN payload is not a valid protocol message.
///
/// Each variant names the offending part so that a log line is enough to find the fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WireError {
    /// Fewer than the two header bytes (sequence number, code).
    TooShort {
        /// Bytes received.
        len: usize,
    },
    /// The code (5 bits) is not a request/message of protocol v2 in this direction.
    UnknownCode {
        /// The raw code.
        code: u8,
    },
    /// The payload length does not match what the code requires.
    BadLength {
        /// The raw code.
        code: u8,
        /// Bytes expected.
        expected: usize,
        /// Bytes received.
        len: usize,
    },
    /// A parameter is outside its documented range.
    BadParameter {
        /// The raw code.
        code: u8,
        /// Which parameter.
        field: &'static str,
    },
    /// An identifier above 0x7FF or a CAN id above 76.
    BadIdentifier {
        /// The raw value.
        raw: u16,
    },
    /// An extended-identifier or remote frame, which protocol v2 never uses.
    NotProtocolFrame,
}

impl fmt::Display for WireError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            WireError::TooShort { len } => write!(f, "CAN payload of {len} bytes has no header"),
            WireError::UnknownCode { code } => write!(f, "unknown command code {code}"),
            WireError::BadLength {
                code,
                expected,
                len,
            } => write!(f, "code {code} needs {expected} payload bytes, got {len}"),
            WireError::BadParameter { code, field } => {
                write!(f, "code {code}: parameter `{field}` out of range")
            }
            WireError::BadIdentifier { raw } => write!(f, "CAN identifier {raw:#x} out of range"),
            WireError::NotProtocolFrame => write!(f, "extended or remote frame"),
        }
    }
}

impl core::error::Error for WireError {}
