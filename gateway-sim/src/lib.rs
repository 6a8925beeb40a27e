//! Simulated hardware of a MOONS-like fibre positioner system, in virtual time.
//!
//! * [`bus`] — CAN buses with frame timing and arbitration by identifier.
//! * [`capture`] — every frame on every bus to a sink: pcapng (Wireshark) and candump
//!   logs.
//! * [`node`] — an FPU: the real `fpu-firmware` behind a simulated board.
//! * [`mechanics`] — the error model: gearbox, repeatability, backlash, camera, heat.
//! * [`world`] — the physical focal plane: arm angles from motor steps, switches, exact
//!   contact from the instrument model, the collision-protection circuit.
//! * [`gateway`] — EtherCAN gateways: framing, pseudo-addresses, SYNC and trigger lines.
//! * [`faults`] — injectable faults, at a time or on an event; [`script_check`] refuses
//!   scripts naming faults that cannot happen on a grid.
//! * [`grid`] — all of it together, driven by a discrete-event clock, with metrology.
//! * `vcan` — the SocketCAN backend (Linux): buses on real CAN interfaces.
//! * [`camera`] — the metrology camera on TCP, next to the gateways.
//! * [`server`] — real-time mode: the gateways on TCP, virtual time following the wall
//!   clock.
//!
//! The simulator shares only the protocol (`fpu-firmware`) and the instrument model
//! (`focal-plane`) with the controller.

pub mod backend;
pub mod bus;
pub mod camera;
pub mod capture;
#[cfg(feature = "cli")]
pub mod cli;
pub mod config;
pub mod faults;
pub mod gateway;
pub mod grid;
pub mod mechanics;
pub mod node;
pub mod script_check;
pub mod server;
#[cfg(target_os = "linux")]
pub mod vcan;
pub mod world;

pub use backend::Backend;
pub use faults::{Fault, Scope, ScriptError, Trigger, parse_script};
pub use grid::{Grid, GridConfig, Input, MotionStart, Recording};
pub use mechanics::ErrorModel;
pub use script_check::{ScriptGrid, parse_script_for};
