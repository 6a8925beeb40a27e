//! Moves of the whole grid: waveforms, their rules, and their verification.

pub mod pathfile;
pub mod rules;
pub mod verify;
pub mod waveform;

pub use waveform::{Move, Waveform};
