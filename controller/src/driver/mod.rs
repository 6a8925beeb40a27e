//! The grid driver's core, without I/O (like smoltcp's interfaces): it turns commands into
//! the gateways' framed bytes, reads their replies into a mirror of every FPU, tracks what
//! is pending against the spec's time-outs, and summarises the grid. An async layer (or a
//! test driving the simulator in virtual time) moves the bytes and the clock.

mod core;
mod mirror;
mod timeouts;

pub use core::{Driver, DriverConfig, Event};
pub use mirror::{FpuMirror, GridState, Pending};
pub use timeouts::timeout_ms;
