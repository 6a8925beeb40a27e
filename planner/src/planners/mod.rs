//! The planners of whole-grid moves.
//!
//! * [`engine`] — the common engine: every FPU advances on the segment grid, a policy
//!   proposes moves, only moves the pair test allows are taken.
//! * [`scrooge`] — Scrooge (seed §3.3), planned backwards from the targets.
//! * [`dnf`] — DNF with the tiptoe final phase (seed §3.1–3.2).
//! * [`recovery`] — SPACE, FSPACE, SAFE, RSAFE, DEFAULT (seed §4.2) from any configuration.
//! * [`joint_free`] — free moves on both axes for a collided pair.
//! * [`datum_search`] — the firmware's datum search in the model.

pub mod datum_search;
pub mod dnf;
pub mod engine;
pub mod joint_free;
pub mod recovery;
pub mod scrooge;
