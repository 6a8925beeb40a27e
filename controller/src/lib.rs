//! The control software of a MOONS-like fibre positioner system.
//!
//! * [`driver`] — the grid driver: a sans-IO core (commands to framed bytes, replies into
//!   a mirror of every FPU, pending commands and time-outs, the grid summary) and
//!   [`driver::GridDriver`], the spec §7.3 operations over any tokio byte stream.
//! * [`db`] — the LMDB status database: tracked position intervals, waveforms, counters,
//!   health log; one controller at a time.
//! * [`dbfile`] — the check of an LMDB data file against its meta pages before it is
//!   mapped (a truncated file would otherwise be a SIGBUS).
//! * [`dbwalk`] — the structural check of the file's trees, page by page, that
//!   [`dbfile`] makes before LMDB maps it (a damaged page would otherwise crash it).
//! * [`fps`] — the FPS state machine (seed Table 2): which operation is allowed when.
//! * [`control`] — the FPS controller: driver, database and instrument model together;
//!   start-up recall, verified moves, metrology, datum, initialisation, recovery.
//! * [`metrology`] — the metrology camera behind a small trait, and its network client.
//!
//! Moves are planned and verified by the `planner` crate, below this one: the driver
//! checks uploads against its motor rules, the controller plans recovery moves with it.
//! The controller shares only the protocol (`fpu-firmware`) and the instrument model
//! (`focal-plane`) with the simulator.

pub mod control;
pub mod db;
pub mod dbfile;
pub mod dbwalk;
pub mod driver;
pub mod fps;
pub mod metrology;
