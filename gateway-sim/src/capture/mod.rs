//! Every CAN frame on every bus, as engineers look at CAN: pcapng files for Wireshark and
//! `candump -l` logs for SocketCAN's tools.
//!
//! The simulator core knows only [`FrameSink`]: the grid hands each frame it carries to
//! the sink at the moment its last bit is received, with what became of it (delivered,
//! lost or corrupted by an injected fault); the SocketCAN backend when the kernel has
//! taken it from the socket, and [`stream`] taps the gateways' client streams for both.
//! The file formats live beside it ([`pcapng`], [`candump`]) and never reach into the
//! grid; [`compare`] holds two candump logs of one run against each other (ours and the
//! real tool's).

pub mod args;
pub mod candump;
pub mod compare;
pub mod pcapng;
pub mod sink;
pub mod stream;

pub use args::CaptureArgs;
pub use sink::{
    Captured, Direction, Fate, FrameSink, GatewayMessage, Tee, bus_name, parse_bus_name,
    wall_epoch_ns,
};
