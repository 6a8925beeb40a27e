//! The control software of a MOONS-like fibre positioner system.
//!
//! * [`db`] — the LMDB status database: tracked position intervals, waveforms, counters,
//!   health log; consistency with the firmware on start; one controller at a time.
//! * [`driver`] — the grid driver's core without I/O: commands to framed bytes, replies
//!   into a mirror of every FPU, pending commands and time-outs, the grid summary.
//! * [`fps`] — the FPS state machine (seed Table 2): which operation is allowed when.
//! * [`plan`] — what a move is made of: motor rules and waveforms, independent
//!   verification of a whole move, and the path-file format. (The planners themselves,
//!   the grid driver, the status database and the FPS state machine come next.)
//!
//! The controller shares only the protocol (`fpu-firmware`) and the instrument model
//! (`focal-plane`) with the simulator.

pub mod control;
pub mod db;
pub mod driver;
pub mod fps;
pub mod plan;
