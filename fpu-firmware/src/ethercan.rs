//! The EtherCAN gateway link (spec §2): TCP byte stream ↔ raw gateway messages.
//!
//! A raw message is `bus, id_lo, id_hi, payload…` (3..=11 bytes); on the stream it is
//! framed `DLE STX … DLE ETX` with data `DLE` doubled. Bus ids 0..=5 are CAN buses; larger
//! values are the gateway's pseudo-addresses (delay, SYNC, stored SYNC messages, masks,
//! diagnostics). Shared by the simulated gateway and the controller, so both sides frame
//! and read the same way; `no_std` like the rest of the protocol.

use heapless::Vec;

use crate::wire::{CanFrame, Identifier, NodeId, Priority, Request, RequestFrame};

/// Frame start/end control bytes.
pub const STX: u8 = 0x02;
/// End of frame.
pub const ETX: u8 = 0x03;
/// Escape.
pub const DLE: u8 = 0x10;
/// Longest raw message: bus byte, two identifier bytes, eight payload bytes.
pub const MAX_RAW: usize = 11;
/// Longest stuffed frame.
pub const MAX_STUFFED: usize = 4 + 2 * MAX_RAW;

/// Stuffs one raw message into `out` (which is cleared first).
pub fn encode(raw: &[u8], out: &mut Vec<u8, MAX_STUFFED>) -> Result<(), EthercanError> {
    if raw.len() > MAX_RAW {
        return Err(EthercanError::TooLong { len: raw.len() });
    }
    out.clear();
    let mut push = |b| {
        out.push(b)
            .map_err(|_| EthercanError::TooLong { len: raw.len() })
    };
    push(DLE)?;
    push(STX)?;
    for &b in raw {
        if b == DLE {
            push(DLE)?;
        }
        push(b)?;
    }
    push(DLE)?;
    push(ETX)
}

/// Problems with gateway messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EthercanError {
    /// More than 11 raw bytes.
    TooLong {
        /// Length.
        len: usize,
    },
    /// Fewer than the 3 bytes of bus and identifier.
    TooShort {
        /// Length.
        len: usize,
    },
    /// An identifier above 0x7FF on a CAN bus.
    BadIdentifier {
        /// The raw value.
        raw: u16,
    },
    /// A pseudo-address message with the wrong payload length.
    BadPayload {
        /// The bus-id byte.
        address: u8,
        /// Payload bytes received.
        len: usize,
    },
    /// A bus-id byte that is neither a bus nor a known pseudo-address.
    UnknownAddress {
        /// The byte.
        address: u8,
    },
}

impl core::fmt::Display for EthercanError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            EthercanError::TooLong { len } => {
                write!(f, "gateway message of {len} bytes (at most 11)")
            }
            EthercanError::TooShort { len } => {
                write!(f, "gateway message of {len} bytes (at least 3)")
            }
            EthercanError::BadIdentifier { raw } => {
                write!(f, "CAN identifier {raw:#x} above 0x7FF")
            }
            EthercanError::BadPayload { address, len } => {
                write!(f, "pseudo-address {address:#04x} with {len} payload bytes")
            }
            EthercanError::UnknownAddress { address } => write!(f, "unknown bus id {address:#04x}"),
        }
    }
}

impl core::error::Error for EthercanError {}

/// What the stream decoder has seen.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DecoderStats {
    /// Complete frames.
    pub frames: u64,
    /// Frames discarded: a bad escape, an overlong frame, or a new start inside a frame.
    pub discarded: u64,
    /// Bytes outside any frame, ignored.
    pub stray: u64,
}

/// Incremental decoder of the stuffed stream: feed bytes, get raw messages.
#[derive(Debug, Clone, Default)]
pub struct Decoder {
    buf: Vec<u8, MAX_RAW>,
    in_frame: bool,
    escape: bool,
    overlong: bool,
    /// Counters.
    pub stats: DecoderStats,
}

impl Decoder {
    /// A decoder waiting for `DLE STX`.
    pub fn new() -> Decoder {
        Decoder::default()
    }

    /// Consumes one byte; returns a complete raw message when this byte ends one.
    pub fn push(&mut self, b: u8) -> Option<Vec<u8, MAX_RAW>> {
        if self.escape {
            self.escape = false;
            match b {
                STX => {
                    if self.in_frame {
                        self.stats.discarded += 1;
                    }
                    self.start();
                }
                ETX if self.in_frame => {
                    self.in_frame = false;
                    if self.overlong {
                        self.stats.discarded += 1;
                        return None;
                    }
                    self.stats.frames += 1;
                    return Some(core::mem::take(&mut self.buf));
                }
                ETX => self.stats.stray += 1,
                DLE if self.in_frame => self.data(DLE),
                DLE => self.stats.stray += 1,
                _ => {
                    // Escape + anything else: protocol error, resynchronise.
                    if self.in_frame {
                        self.stats.discarded += 1;
                    } else {
                        self.stats.stray += 1;
                    }
                    self.in_frame = false;
                }
            }
            return None;
        }
        if b == DLE {
            self.escape = true;
        } else if self.in_frame {
            self.data(b);
        } else {
            self.stats.stray += 1;
        }
        None
    }

    fn start(&mut self) {
        self.buf.clear();
        self.in_frame = true;
        self.overlong = false;
    }

    fn data(&mut self, b: u8) {
        if self.buf.push(b).is_err() {
            self.overlong = true;
        }
    }
}

/// Gateway pseudo-addresses (bus-id byte values above the buses, spec §2.4).
pub mod address {
    /// Delay the next message by the payload's milliseconds.
    pub const DELY: u8 = 0x06;
    /// Fire stored SYNC slot (payload 0 or 1); gateway 0 only.
    pub const SYNC: u8 = 0x07;
    /// Store the SYNC slot 0 message.
    pub const COB0: u8 = 0x08;
    /// Store the SYNC slot 1 message.
    pub const COB1: u8 = 0x09;
    /// Bus mask of slot 0.
    pub const MSK0: u8 = 0x0A;
    /// Bus mask of slot 1.
    pub const MSK1: u8 = 0x0B;
    /// Highest CAN bus id.
    pub const MAX_BUS: u8 = 5;
}

/// A message from the driver to a gateway, decoded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ClientMessage {
    /// Put this frame on a bus.
    Can {
        /// Bus 0..=5.
        bus: u8,
        /// The frame.
        frame: CanFrame,
    },
    /// Pause before forwarding the next message.
    Delay {
        /// Milliseconds.
        ms: u8,
    },
    /// Fire a stored SYNC slot.
    Sync {
        /// Slot 0 (abort) or 1 (execute) by convention.
        slot: u8,
    },
    /// Store a SYNC slot's message.
    StoreSync {
        /// Slot.
        slot: u8,
        /// The message to emit.
        frame: CanFrame,
    },
    /// Set a SYNC slot's bus mask.
    Mask {
        /// Slot.
        slot: u8,
        /// Bit i = bus i.
        mask: u8,
    },
    /// A diagnostic query 0xC0..=0xFF.
    Diagnostic {
        /// The address byte.
        address: u8,
        /// Its payload.
        payload: Vec<u8, 8>,
    },
}

impl ClientMessage {
    /// Decodes a raw message.
    pub fn parse(raw: &[u8]) -> Result<ClientMessage, EthercanError> {
        if raw.len() < 3 {
            return Err(EthercanError::TooShort { len: raw.len() });
        }
        let (address, id, payload) = (raw[0], u16::from_le_bytes([raw[1], raw[2]]), &raw[3..]);
        let one = |f: fn(u8) -> ClientMessage| match payload {
            [b] => Ok(f(*b)),
            _ => Err(EthercanError::BadPayload {
                address,
                len: payload.len(),
            }),
        };
        let frame =
            || CanFrame::from_parts(id, payload).ok_or(EthercanError::BadIdentifier { raw: id });
        match address {
            0..=address::MAX_BUS => Ok(ClientMessage::Can {
                bus: address,
                frame: frame()?,
            }),
            address::DELY => one(|ms| ClientMessage::Delay { ms }),
            address::SYNC => one(|slot| ClientMessage::Sync { slot }),
            address::COB0 | address::COB1 => Ok(ClientMessage::StoreSync {
                slot: address - address::COB0,
                frame: frame()?,
            }),
            address::MSK0 | address::MSK1 => {
                let slot = address - address::MSK0;
                match payload {
                    [mask] => Ok(ClientMessage::Mask { slot, mask: *mask }),
                    _ => Err(EthercanError::BadPayload {
                        address,
                        len: payload.len(),
                    }),
                }
            }
            0xC0..=0xFF => Ok(ClientMessage::Diagnostic {
                address,
                payload: Vec::from_slice(payload).unwrap_or_default(),
            }),
            _ => Err(EthercanError::UnknownAddress { address }),
        }
    }
}

/// The raw message for a CAN frame received on `bus` (gateway → driver).
pub fn raw_from_bus(bus: u8, frame: &CanFrame) -> Vec<u8, MAX_RAW> {
    let mut raw = Vec::new();
    let _ = raw.push(bus);
    let _ = raw.extend_from_slice(&frame.raw_id().to_le_bytes());
    let _ = raw.extend_from_slice(frame.payload());
    raw
}

/// The raw gateway message the driver sends for `request` to the FPU with `can_id` on
/// `bus`, at the command's priority (spec §3.1).
pub fn raw_request(bus: u8, can_id: NodeId, seq: u8, request: Request) -> Vec<u8, MAX_RAW> {
    let id = Identifier {
        priority: Priority::new(request.code().priority()).unwrap_or(Priority::RESPONSE),
        node: can_id,
    };
    let mut raw = Vec::new();
    let _ = raw.push(bus);
    let _ = raw.extend_from_slice(&id.raw().to_le_bytes());
    let _ = raw.extend_from_slice(&RequestFrame { seq, request }.emit());
    raw
}
