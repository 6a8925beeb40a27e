use embedded_can::{Frame, Id, StandardId};

use super::{Identifier, WireError};

/// An owned classic CAN data frame with an 11-bit identifier.
///
/// Protocol v2 uses only standard data frames of up to 8 bytes, so this is all the
/// firmware and simulator need; any other [`embedded_can::Frame`] converts into it with
/// [`CanFrame::from_frame`].
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct CanFrame {
    id: u16,
    len: u8,
    data: [u8; 8],
}

impl CanFrame {
    /// A frame from a raw 11-bit identifier and up to 8 bytes; `None` otherwise.
    pub fn from_parts(raw_id: u16, data: &[u8]) -> Option<CanFrame> {
        if raw_id > 0x7FF || data.len() > 8 {
            return None;
        }
        let mut buf = [0u8; 8];
        buf[..data.len()].copy_from_slice(data);
        Some(CanFrame {
            id: raw_id,
            len: data.len() as u8,
            data: buf,
        })
    }

    /// A frame for a protocol identifier.
    pub fn new_protocol(id: Identifier, data: &[u8]) -> Option<CanFrame> {
        CanFrame::from_parts(id.raw(), data)
    }

    /// Copies any `embedded_can` frame; extended and remote frames are not protocol
    /// frames.
    pub fn from_frame<F: Frame>(frame: &F) -> Result<CanFrame, WireError> {
        if frame.is_remote_frame() {
            return Err(WireError::NotProtocolFrame);
        }
        match frame.id() {
            Id::Standard(id) => {
                CanFrame::from_parts(id.as_raw(), frame.data()).ok_or(WireError::NotProtocolFrame)
            }
            Id::Extended(_) => Err(WireError::NotProtocolFrame),
        }
    }

    /// The raw 11-bit identifier.
    pub fn raw_id(&self) -> u16 {
        self.id
    }

    /// The protocol identifier (fails for node ids above 76).
    pub fn identifier(&self) -> Result<Identifier, WireError> {
        Identifier::from_raw(self.id)
    }

    /// The payload.
    pub fn payload(&self) -> &[u8] {
        &self.data[..self.len as usize]
    }
}

impl Frame for CanFrame {
    fn new(id: impl Into<Id>, data: &[u8]) -> Option<Self> {
        match id.into() {
            Id::Standard(id) => CanFrame::from_parts(id.as_raw(), data),
            Id::Extended(_) => None,
        }
    }

    fn new_remote(_id: impl Into<Id>, _dlc: usize) -> Option<Self> {
        None
    }

    fn is_extended(&self) -> bool {
        false
    }

    fn is_remote_frame(&self) -> bool {
        false
    }

    fn id(&self) -> Id {
        // `from_parts` guarantees the range.
        Id::Standard(StandardId::new(self.id).unwrap_or(StandardId::MAX))
    }

    fn dlc(&self) -> usize {
        self.len as usize
    }

    fn data(&self) -> &[u8] {
        self.payload()
    }
}

impl core::fmt::Debug for CanFrame {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{:03X} [", self.id)?;
        for (i, b) in self.payload().iter().enumerate() {
            if i > 0 {
                f.write_str(" ")?;
            }
            write!(f, "{b:02X}")?;
        }
        f.write_str("]")
    }
}
