use super::WireError;

/// Highest CAN id an FPU can have on one bus (spec §1).
pub const MAX_CAN_ID: u8 = 76;

/// The node id that addresses every FPU on a bus.
pub const BROADCAST: NodeId = NodeId(0);

/// The low 7 bits of an identifier: an FPU's CAN id 1..=76, or 0 for broadcast.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct NodeId(u8);

impl NodeId {
    /// A node id, `None` above [`MAX_CAN_ID`].
    pub const fn new(id: u8) -> Option<NodeId> {
        if id <= MAX_CAN_ID {
            Some(NodeId(id))
        } else {
            None
        }
    }

    /// The raw id.
    pub const fn get(self) -> u8 {
        self.0
    }

    /// Whether this is the broadcast address 0.
    pub const fn is_broadcast(self) -> bool {
        self.0 == 0
    }
}

/// The 4-bit priority field; lower values win arbitration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Priority(u8);

impl Priority {
    /// Warnings from an FPU (messages 27–30).
    pub const WARNING: Priority = Priority(1);
    /// Ordinary replies and FINISHED messages from an FPU.
    pub const RESPONSE: Priority = Priority(2);

    /// A priority, `None` above 15.
    pub const fn new(p: u8) -> Option<Priority> {
        if p <= 15 { Some(Priority(p)) } else { None }
    }

    /// The raw value.
    pub const fn get(self) -> u8 {
        self.0
    }
}

/// An 11-bit CAN identifier as protocol v2 lays it out: `priority << 7 | node`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Identifier {
    /// Arbitration priority.
    pub priority: Priority,
    /// Addressed or sending node.
    pub node: NodeId,
}

impl Identifier {
    /// The all-zero identifier the driver uses for every broadcast.
    pub const BROADCAST: Identifier = Identifier {
        priority: Priority(0),
        node: BROADCAST,
    };

    /// Splits a raw identifier. Node ids 77..127 are valid on the wire but address no FPU,
    /// so they are an error here.
    pub fn from_raw(raw: u16) -> Result<Identifier, WireError> {
        if raw > 0x7FF {
            return Err(WireError::BadIdentifier { raw });
        }
        let node = NodeId::new((raw & 0x7F) as u8).ok_or(WireError::BadIdentifier { raw })?;
        Ok(Identifier {
            priority: Priority((raw >> 7) as u8),
            node,
        })
    }

    /// The raw 11-bit value.
    pub const fn raw(self) -> u16 {
        ((self.priority.0 as u16) << 7) | self.node.0 as u16
    }
}
