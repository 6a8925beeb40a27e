//! A night of observation blocks (seed §4.1, Figure 12): paths planned ahead or live,
//! blind moves, measurement and correction before every exposure while the plate drifts
//! (tracking), repeated targets kept without reversing, failed blocks recovered, and the
//! way home at the end — on one controller session and one status database.
//!
//! [`file`] reads the night file, [`run`] runs it, [`report`] says what it did.

pub mod file;
pub mod report;
pub mod run;

pub use file::{Night, read};
pub use report::{BlockReport, ExposureReport, NightReport};
pub use run::run;
