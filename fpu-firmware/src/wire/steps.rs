//! Step counts in reply headers (spec §3.3).
//!
//! Alpha uses an asymmetric range −10000..=55535 so that the whole 0..~40000 travel from
//! the datum fits in 16 bits; beta is plain two's complement. The extreme values mean
//! "counter underflow / overflow" to the driver, so counts saturate at them.

/// Smallest alpha count a reply can carry (underflow marker).
pub const ALPHA_MIN_COUNT: i32 = -10_000;
/// Largest alpha count a reply can carry (overflow marker).
pub const ALPHA_MAX_COUNT: i32 = 55_535;
/// Smallest beta count a reply can carry (underflow marker).
pub const BETA_MIN_COUNT: i32 = i16::MIN as i32;
/// Largest beta count a reply can carry (overflow marker).
pub const BETA_MAX_COUNT: i32 = i16::MAX as i32;

/// Encodes an alpha count, saturating at the markers.
pub fn encode_alpha(count: i32) -> u16 {
    let c = count.clamp(ALPHA_MIN_COUNT, ALPHA_MAX_COUNT);
    if c < 0 { (c + 65_536) as u16 } else { c as u16 }
}

/// Decodes an alpha count the way the driver does.
pub fn decode_alpha(raw: u16) -> i32 {
    let v = raw as i32;
    if v > ALPHA_MAX_COUNT { v - 65_536 } else { v }
}

/// Encodes a beta count, saturating at the markers.
pub fn encode_beta(count: i32) -> u16 {
    count.clamp(BETA_MIN_COUNT, BETA_MAX_COUNT) as i16 as u16
}

/// Decodes a beta count.
pub fn decode_beta(raw: u16) -> i32 {
    raw as i16 as i32
}
