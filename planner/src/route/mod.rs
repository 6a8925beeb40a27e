//! One FPU's way around its neighbours, for the planners' hard cases.
//!
//! * [`search`] — a shortest-time search in one FPU's configuration space around
//!   neighbours that stand still.
//! * [`timed`] — timed routes against everyone else's fixed motion.
//! * [`rescue`] — the last pass over the FPUs a planner left short of their targets.

pub mod rescue;
pub mod search;
pub(crate) mod timed;
