//! The grid driver. Its core works without I/O (like smoltcp's interfaces): it turns
//! commands into the gateways' framed bytes, reads their replies into a mirror of every
//! FPU and tracks what is pending against the spec's time-outs. [`GridDriver`] moves the
//! bytes over any byte stream with tokio (TCP to real gateways, in-memory pipes to the
//! simulator in virtual time) and offers the high-level operations of spec §7.3 with the
//! typed errors of §7.5.

mod classify;
mod core;
mod delay;
mod error;
mod link;
mod mirror;
mod ops;
mod timeouts;
mod upload;

pub use core::{Driver, DriverConfig, Event, oversized};
pub use delay::RepeatDelays;
pub use error::DriverError;
pub use link::{GridDriver, Progress, UploadPolicy};
pub use mirror::{FpuMirror, GridState, Pending};
pub use ops::{ArmSelection, CLOCKWISE_BETA_FLOOR, DatumOptions, Dispatch, SearchMode};
pub use timeouts::timeout_ms;
pub use upload::{MAX_SEGMENTS, UploadOptions, UploadReport};
