//! What a move is checked against before it may run, and how it is kept.
//!
//! * [`verify`] — the independent verification: final waveforms replayed with the exact
//!   contact test, every rule and limit named by FPU and segment.
//! * [`outcomes`] — outcome labels checked against where every FPU really ends.
//! * [`pathfile`] — path files: a versioned JSON record of a planned move.

pub mod outcomes;
pub mod pathfile;
pub mod verify;
