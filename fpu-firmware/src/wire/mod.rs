//! CAN protocol v2 of the MOONS grid driver, as typed packets.
//!
//! Modelled on smoltcp's `wire` module: plain data types with `parse` / `emit`, no
//! behaviour. Both the firmware and the controller use this module, so a mismatch in
//! encoding shows up on one side's tests.
//!
//! * [`Identifier`] — the 11-bit CAN identifier (priority and node id).
//! * [`CanFrame`] — an owned classic CAN frame implementing [`embedded_can::Frame`].
//! * [`Request`] / [`RequestFrame`] — driver → FPU commands (codes 1–24).
//! * [`Reply`] — FPU → driver replies and asynchronous messages (codes 1–30).

mod code;
mod error;
mod frame;
mod ident;
mod reply;
mod request;
mod status;
mod steps;

pub use code::{Code, MessageCode};
pub use error::WireError;
pub use frame::CanFrame;
pub use ident::{BROADCAST, Identifier, MAX_CAN_ID, NodeId, Priority};
pub use reply::{FirmwareDate, Reply, ReplyBody, reply_len};
pub use request::{
    DatumFlags, Direction, MAX_STEPS_PER_SEGMENT, Request, RequestFrame, SegmentFlags, SegmentWord,
    TICKS_PER_SEGMENT_RANGE, request_len,
};
pub use status::{ErrorCode, FpuState, StatusWord, WaveformError};
pub use steps::{
    ALPHA_MAX_COUNT, ALPHA_MIN_COUNT, BETA_MAX_COUNT, BETA_MIN_COUNT, decode_alpha, decode_beta,
    encode_alpha, encode_beta,
};
