//! What every planner and check stands on, from the bottom up.
//!
//! * [`rules`] — motor rules a waveform must obey (the driver checks them too).
//! * [`waveform`] — signed step counts per 125 ms segment for both arms of every FPU.
//! * [`ranges`] — the travel ranges plans stay inside (the driver's safe ranges).
//! * [`geometry`] — arms within their ranges, zones, who can touch whom, the speed ladder.
//! * [`motion`] — one arm's motion on the speed ladder.
//! * [`safety`] — the planners' conservative pair test over committed motions.
//! * [`calibration`] — gearbox calibration tables: arm angle errors by nominal angle.

pub mod calibration;
pub mod geometry;
pub mod motion;
pub mod ranges;
pub mod rules;
pub mod safety;
pub mod waveform;
