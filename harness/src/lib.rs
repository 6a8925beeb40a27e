//! The `fps` command line's library: loading layouts and targets, planning, and the
//! observation cycle on the simulated grid, with its report.

pub mod observe;
pub mod report;
pub mod setup;
pub mod sync;
