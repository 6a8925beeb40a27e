//! The grid driver's core, without I/O (like smoltcp's interfaces): it turns commands into
//! the gateways' framed bytes, reads their replies into a mirror of every FPU, tracks what
//! is pending against the spec's time-outs, and summarises the grid. [`NetDriver`] moves
//! the bytes over TCP with tokio; a test can drive the simulator in virtual time instead.

mod core;
mod mirror;
mod net;
mod timeouts;

pub use core::{Driver, DriverConfig, Event};
pub use mirror::{FpuMirror, GridState, Pending};
pub use net::{DriverError, NetDriver};
pub use timeouts::timeout_ms;
