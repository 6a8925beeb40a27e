//! One message of a timeline, whatever file it came from, and where its gateway came from.

use focal_plane::canmap::CanAddress;
use gateway_sim::capture::Direction;

/// Where a frame's gateway came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum GatewayOf {
    /// Named by the source (RX lines, our captures).
    Named(usize),
    /// Derived for a TX line (by the FPU mapping, or from the reply that answered it).
    Derived {
        /// The gateway.
        gateway: usize,
        /// How.
        how: &'static str,
    },
    /// A TX line that could have gone to any of these.
    Ambiguous(Vec<usize>),
}

impl GatewayOf {
    /// The gateway, when known.
    pub fn gateway(&self) -> Option<usize> {
        match self {
            GatewayOf::Named(g) | GatewayOf::Derived { gateway: g, .. } => Some(*g),
            GatewayOf::Ambiguous(_) => None,
        }
    }
}

/// One message of a timeline: a CAN frame on a bus, or a message for the gateway itself
/// (bus ids ≥ 6: DELY, SYNC, COBn, MSKn; only in TX logs).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Entry {
    /// Nanoseconds since the Unix epoch.
    pub ns: u64,
    /// Which of the files read (index into the list given).
    pub file: usize,
    /// 1-based line (driver logs, candump) or packet number (pcapng) in its file.
    pub line: usize,
    /// The gateway.
    pub gateway: GatewayOf,
    /// Bus id byte (0..5 a CAN bus, above: a pseudo-address).
    pub bus: u8,
    /// The 11-bit CAN identifier (or the pseudo-address's id field).
    pub id: u16,
    /// The payload.
    pub payload: Vec<u8>,
    /// From the gateway to the FPUs (TX), or from an FPU (RX).
    pub from: Direction,
    /// What the source said about the frame (pcapng comments).
    pub notes: Vec<String>,
    /// The capture interface, when it is not named `gwG-canB` (`can3`, `vcan7`): its
    /// gateway and bus are unknown, and `bus` means nothing.
    pub interface: Option<String>,
}

impl Entry {
    /// The FPU CAN id (0: broadcast), for CAN frames.
    pub fn node(&self) -> Option<u8> {
        (self.bus < 6).then_some((self.id & 0x7F) as u8)
    }

    /// The driver's FPU id (spec §1), when the gateway is known.
    pub fn fpu(&self) -> Option<usize> {
        if self.interface.is_some() {
            return None;
        }
        let node = self.node().filter(|&n| n > 0)?;
        CanAddress {
            gateway: self.gateway.gateway()? as u8,
            bus: self.bus,
            can_id: node,
        }
        .fpu()
    }

    /// The 5-bit command or message code, for CAN frames.
    pub fn code(&self) -> Option<u8> {
        (self.bus < 6)
            .then(|| self.payload.get(1).map(|c| c & 0x1F))
            .flatten()
    }
}
