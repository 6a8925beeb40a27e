//! Connecting to a grid and holding a controller session on it.

pub mod link; // the driver on the in-process simulator (in memory, optionally paced)
pub mod ops; // `fps status`, `calibrate`, `recover`: short sessions on external gateways
pub mod tap; // the driver on external gateways over TCP, with captures of the streams
pub mod way_out; // for each refusal, the `fps` command that gets out of it
