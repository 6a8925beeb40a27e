//! READ_REGISTER address map (spec §5.5).
//!
//! | address | value |
//! | --- | --- |
//! | 0x001E | microstep level |
//! | 0x001F | protection flags: bit0 collision protection, bit1 limit protection, bit2 collided, bit3 limit breach, bit4 referenced |
//! | 0x0020, 0x0021 | waveform segments stored, low / high byte |
//! | 0x0022 | CAN receive overflows (saturating) |
//! | 0x0023 | malformed frames (saturating) |
//! | 0x0060 | switches: bit0 alpha, bit1 beta |
//! | 0x0061..0x0066 | firmware major, minor, patch, year − 2000, month, day |
//! | other | 0xFF |

use super::Firmware;

impl Firmware {
    pub(super) fn register(&self, address: u16) -> u8 {
        let v = self.config.version;
        let len = self.waveform.len() as u16;
        match address {
            0x1E => self.ustep_level,
            0x1F => {
                self.collision_protection as u8
                    | (self.limit_protection as u8) << 1
                    | (self.collided as u8) << 2
                    | (self.limit_breach as u8) << 3
                    | (self.referenced as u8) << 4
            }
            0x20 => len as u8,
            0x21 => (len >> 8) as u8,
            0x22 => self.overflow_count,
            0x23 => self.malformed_count,
            0x60 => self.switches.alpha as u8 | (self.switches.beta as u8) << 1,
            0x61 => v.major,
            0x62 => v.minor,
            0x63 => v.patch,
            0x64 => v.date.year,
            0x65 => v.date.month,
            0x66 => v.date.day,
            _ => 0xFF,
        }
    }
}
