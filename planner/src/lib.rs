//! Moves of the whole grid of a MOONS-like fibre positioner system: the instrument model
//! for planning, the planners, their waveforms and motor rules, and the independent
//! verification every move must pass before it may run.
//!
//! The layers point one way, from the bottom up:
//!
//! * [`model`] — what every planner and check stands on: the motor rules and waveforms
//!   (which the grid driver also checks before an upload), travel ranges, geometry,
//!   one arm's motion on the speed ladder, the conservative pair test.
//! * [`problem`] — the planners' common frame: start, goals and fixed FPUs in; the move,
//!   every FPU's outcome and the verification's report out.
//! * [`route`] — one FPU's way around neighbours: the configuration-space search, timed
//!   routes against everyone else's motion, and the last rescue pass.
//! * [`planners`] — the grid planners (Scrooge, DNF with tiptoe, the common engine), the
//!   recovery strategies of seed §4.2, free moves on two axes and the datum search in
//!   the model.
//! * [`check`] — the independent exact verification, outcome labels checked against
//!   where FPUs really end, and path files.
//! * [`instrument`] — the façade: a layout with everything planning and verification
//!   need, built once, and the planners by name.
//!
//! The planners use no driver, database or I/O: the controller, the command line and the
//! Python package call them alike.

pub mod check;
pub mod instrument;
pub mod model;
pub mod planners;
pub mod problem;
pub mod route;

pub use model::waveform::{Move, Waveform};
pub use problem::{Goal, Plan, Problem};
