//! `fps trace`: the real grid driver's TX/RX trace logs (formats in
//! `../shared/docs/driver-trace-logs.md`) and our own captures (pcapng, candump) as one
//! decoded timeline, filtered by FPU, command and time, and driver logs converted to
//! pcapng for Wireshark.
//!
//! * [`entry`] is one message of a timeline, [`filter`] picks and prints them;
//! * [`driver_log`] reads the driver's lines, [`sources`] tells the formats apart and
//!   reads our captures, [`gateways`] decides the gateway of TX lines (which name none),
//!   [`describe`] decodes a frame as text, [`to_pcapng`] writes a capture.
//!
//! Bad input never panics: a line of another format, a truncated capture or a frame that
//! does not decode is an error naming the file and the line (or the pcapng block).

pub mod describe;
pub mod driver_log;
pub mod entry;
pub mod filter;
pub mod gateways;
pub mod sources;
pub mod to_pcapng;

pub use entry::{Entry, GatewayOf};
pub use filter::{Filter, parse_command, timeline};
