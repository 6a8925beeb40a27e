//! Moves of the whole grid: the planners, their waveforms and rules, and the independent
//! verification every move must pass before it may run.

pub mod datum_search;
pub mod dnf;
pub mod engine;
pub mod geometry;
pub mod instrument;
pub mod joint_free;
pub mod motion;
pub mod outcomes;
pub mod pathfile;
pub mod problem;
pub mod ranges;
pub mod recovery;
pub mod rescue;
pub mod routes;
pub mod rules;
pub mod safety;
pub mod scrooge;
mod timed;
pub mod verify;
pub mod waveform;

pub use problem::{Goal, Plan, Problem};
pub use waveform::{Move, Waveform};
