//! Firmware of a MOONS-like fibre positioner unit (FPU).
//!
//! The crate is `no_std` and allocation-free so that the same code runs on a Cortex-M
//! microcontroller and inside every simulated FPU of `gateway-sim`.
//!
//! * [`wire`] — the CAN protocol v2 of the MOONS grid driver: identifiers, request and reply
//!   packets, with typed representations that parse and emit (kept apart from behaviour).
//! * [`ethercan`] — the gateway's TCP framing and pseudo-addresses, shared by the
//!   simulated gateway and the controller.
//! * [`Firmware`] — the state machine, waveform table, motion, datum search and protection
//!   logic, driven through the small [`Board`] trait (motor steps, switches, collision input,
//!   a monotonic clock, non-volatile serial number storage).
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod board;
pub mod config;
mod datum;
pub mod ethercan;
mod firmware;
mod motion;
pub mod waveform;
pub mod wire;

pub use board::{Arm, Board, Switches, Ticks};
pub use config::{FirmwareConfig, FirmwareVersion};
pub use firmware::Firmware;

/// Frames the firmware buffers between polls before it reports a CAN overflow.
pub const fn firmware_rx_depth() -> usize {
    firmware::RX_DEPTH
}
