//! One FPU's way around its neighbours, for the planners' hard cases.
//!
//! The route search is one type, `timed::RouteSearch`: the ground every search of a
//! rescue shares (the geometry, the starts, the segment limit), asked with only what
//! changes between searches. The layers point one way, from the top down:
//!
//! * [`rescue`] — the last pass over the FPUs a planner left short of their targets, and
//!   the detours of the neighbours in their way.
//! * [`timed`] — the route search: one FPU's timed route against everyone else's fixed
//!   motion, phase by phase.
//! * [`clear`] — whether a route started at a given boundary keeps clear of the
//!   neighbours' tracks, each pair of placements measured once.
//! * [`search`] — a shortest-time search in one FPU's configuration space around
//!   neighbours that stand still.

pub(crate) mod clear;
pub mod rescue;
pub mod search;
pub(crate) mod timed;
