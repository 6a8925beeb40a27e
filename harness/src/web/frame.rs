//! The compact binary messages the page draws from (little-endian; `view.js` reads them
//! with a `DataView`). Positions are sent, not angles, so the page needs no kinematics:
//! the instrument model stays the one place that knows how arms turn.
//!
//! * Frame (kind 1): `u8 1, u8 gateways, u16 fpus, u32 contacts so far, f64 virtual
//!   seconds`, per gateway `u16` bus load in ‰, `u16` touching pairs and per pair two
//!   `u16` driver ids, then per FPU `i16` elbow x, y, fibre x, y and `u8` look — 9 bytes
//!   an FPU, 9.6 KB for the whole grid.
//! * Tracked (kind 2, when the controller's beliefs change): `u8 2, u8 0, u16 fpus`, per
//!   FPU `u8` flags (bit 0 the database holds it, bit 1 UNKNOWN, bit 2 fixed) and the
//!   elbow and fibre at both ends of its tracked interval (8 × `i16`).
//!
//! Coordinates are in units of 0.02 mm, clamped to ±655 mm (the grid is within ±450).

use focal_plane::Point;

use super::look::Look;

/// Position units per millimetre.
pub const UNITS_PER_MM: f64 = 50.0;

/// The frame message's kind byte.
pub const FRAME: u8 = 1;
/// The tracked-interval message's kind byte.
pub const TRACKED: u8 = 2;

/// One FPU as drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drawn {
    /// The elbow (end of the alpha arm).
    pub elbow: Point,
    /// The fibre (end of the beta arm).
    pub fibre: Point,
    /// Its colour.
    pub look: Look,
}

/// Everything in one frame.
#[derive(Debug, Clone, Default)]
pub struct Frame {
    /// Virtual (simulation) seconds.
    pub time_s: f64,
    /// Contacts the world has seen since the start.
    pub contacts: u32,
    /// Per gateway, bus load as a fraction of the 1 Mbit/s its buses carry.
    pub bus_load: Vec<f64>,
    /// Pairs touching now (driver ids).
    pub touching: Vec<(usize, usize)>,
    /// Every FPU by driver id.
    pub fpus: Vec<Drawn>,
}

/// One FPU's tracked interval, at both ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackedEnds {
    /// The database holds a position interval for it.
    pub held: bool,
    /// UNKNOWN to the controller.
    pub unknown: bool,
    /// A fixed obstacle to the controller.
    pub fixed: bool,
    /// Elbow and fibre at the low ends of both intervals.
    pub lo: [Point; 2],
    /// Elbow and fibre at the high ends.
    pub hi: [Point; 2],
}

fn unit(v: f64) -> i16 {
    (v * UNITS_PER_MM)
        .round()
        .clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
}

fn push_point(out: &mut Vec<u8>, p: Point) {
    out.extend_from_slice(&unit(p.x).to_le_bytes());
    out.extend_from_slice(&unit(p.y).to_le_bytes());
}

fn u16_of(v: usize) -> [u8; 2] {
    (v.min(usize::from(u16::MAX)) as u16).to_le_bytes()
}

impl Frame {
    /// The binary message.
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(
            20 + 2 * self.bus_load.len() + 4 * self.touching.len() + 9 * self.fpus.len(),
        );
        out.push(FRAME);
        out.push(self.bus_load.len().min(255) as u8);
        out.extend_from_slice(&u16_of(self.fpus.len()));
        out.extend_from_slice(&self.contacts.to_le_bytes());
        out.extend_from_slice(&self.time_s.to_le_bytes());
        for l in self.bus_load.iter().take(255) {
            out.extend_from_slice(&((l * 1000.0).round().clamp(0.0, 65535.0) as u16).to_le_bytes());
        }
        out.extend_from_slice(&u16_of(self.touching.len()));
        for &(a, b) in self.touching.iter().take(usize::from(u16::MAX)) {
            out.extend_from_slice(&u16_of(a));
            out.extend_from_slice(&u16_of(b));
        }
        for d in self.fpus.iter().take(usize::from(u16::MAX)) {
            push_point(&mut out, d.elbow);
            push_point(&mut out, d.fibre);
            out.push(d.look as u8);
        }
        out
    }
}

/// The binary tracked-interval message.
pub fn encode_tracked(fpus: &[TrackedEnds]) -> Vec<u8> {
    let mut out = Vec::with_capacity(4 + 17 * fpus.len());
    out.extend_from_slice(&[TRACKED, 0]);
    out.extend_from_slice(&u16_of(fpus.len()));
    for t in fpus.iter().take(usize::from(u16::MAX)) {
        out.push(u8::from(t.held) | u8::from(t.unknown) << 1 | u8::from(t.fixed) << 2);
        for p in t.lo.iter().chain(&t.hi) {
            push_point(&mut out, *p);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_is_nine_bytes_an_fpu_after_its_header() {
        let d = Drawn {
            elbow: Point::new(1.0, -2.0),
            fibre: Point::new(700.0, 0.5),
            look: Look::Collided,
        };
        let f = Frame {
            time_s: 1.5,
            contacts: 3,
            bus_load: vec![0.25, 1.0, 0.0],
            touching: vec![(0, 1)],
            fpus: vec![d; 4],
        };
        let b = f.encode();
        assert_eq!(b.len(), 16 + 6 + 2 + 4 + 4 * 9);
        assert_eq!((b[0], b[1]), (FRAME, 3));
        assert_eq!(u16::from_le_bytes([b[2], b[3]]), 4);
        assert_eq!(u32::from_le_bytes([b[4], b[5], b[6], b[7]]), 3);
        assert_eq!(f64::from_le_bytes(b[8..16].try_into().unwrap()), 1.5);
        assert_eq!(u16::from_le_bytes([b[16], b[17]]), 250);
        assert_eq!(u16::from_le_bytes([b[18], b[19]]), 1000);
        let fpu = &b[28..37];
        assert_eq!(i16::from_le_bytes([fpu[0], fpu[1]]), 50);
        assert_eq!(i16::from_le_bytes([fpu[2], fpu[3]]), -100);
        // 700 mm is beyond the range: clamped, not wrapped.
        assert_eq!(i16::from_le_bytes([fpu[4], fpu[5]]), i16::MAX);
        assert_eq!(fpu[8], Look::Collided as u8);
    }

    #[test]
    fn tracked_flags_and_ends() {
        let p = Point::new(0.02, 0.04);
        let t = TrackedEnds {
            held: true,
            unknown: true,
            fixed: false,
            lo: [p; 2],
            hi: [p; 2],
        };
        let b = encode_tracked(&[t]);
        assert_eq!(b.len(), 4 + 17);
        assert_eq!(b[4], 0b011);
        assert_eq!(i16::from_le_bytes([b[5], b[6]]), 1);
        assert_eq!(i16::from_le_bytes([b[7], b[8]]), 2);
    }
}
