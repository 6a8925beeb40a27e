//! What the simulator hands a capture: each frame with its bus, time, sender and fate,
//! each gateway message of a TCP stream, and the sink that takes them.

use focal_plane::canmap::BUSES_PER_GATEWAY;
use fpu_firmware::Ticks;
use fpu_firmware::wire::CanFrame;

/// Who put a frame on the bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// The gateway (a command, a broadcast or a SYNC message for the FPUs).
    FromGateway,
    /// An FPU (a reply or a message).
    FromFpu,
}

/// What became of a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fate {
    /// Received by everyone on the bus.
    Delivered,
    /// Vanished on the bus (a frame-loss fault): nobody received it.
    Lost,
    /// Received with one payload bit flipped (a corruption fault); `sent` is what was
    /// transmitted, the captured frame what was received.
    Corrupted {
        /// The frame as sent.
        sent: CanFrame,
        /// The flipped bit (byte × 8 + bit).
        bit: usize,
    },
}

/// One frame on one bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Captured {
    /// When its last bit was received (simulation clock, 100 ns ticks).
    pub at: Ticks,
    /// Global bus index (gateway × 5 + bus).
    pub bus: usize,
    /// The frame as received (as sent, for a lost one).
    pub frame: CanFrame,
    /// Who sent it.
    pub from: Direction,
    /// What became of it.
    pub fate: Fate,
}

/// One message on a gateway's TCP stream, unstuffed (spec §2.3: bus id, CAN id low and
/// high byte, payload; bus ids ≥ 6 are the gateway's pseudo-addresses: DELY, SYNC, …).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GatewayMessage {
    /// When the gateway read it from, or handed it to, its client (100 ns ticks).
    pub at: Ticks,
    /// The gateway.
    pub gateway: usize,
    /// From the client to the gateway (`true`) or back.
    pub to_gateway: bool,
    /// The raw message.
    pub raw: Vec<u8>,
}

/// Where captured frames go.
pub trait FrameSink: Send {
    /// One frame, in the order the buses carried them.
    fn frame(&mut self, f: &Captured);
    /// One message on a gateway's TCP stream (only sinks asked for them get them).
    fn gateway_message(&mut self, _m: &GatewayMessage) {}
    /// Whether this sink wants the TCP streams' messages.
    fn wants_gateway_messages(&self) -> bool {
        false
    }
    /// Writes out whatever is buffered; the first write error since the start.
    fn finish(&mut self) -> std::io::Result<()>;
}

/// Several sinks fed the same frames.
pub struct Tee(pub Vec<Box<dyn FrameSink>>);

impl FrameSink for Tee {
    fn frame(&mut self, f: &Captured) {
        for s in &mut self.0 {
            s.frame(f);
        }
    }
    fn gateway_message(&mut self, m: &GatewayMessage) {
        for s in &mut self.0 {
            s.gateway_message(m);
        }
    }
    fn wants_gateway_messages(&self) -> bool {
        self.0.iter().any(|s| s.wants_gateway_messages())
    }
    fn finish(&mut self) -> std::io::Result<()> {
        let mut first = Ok(());
        for s in &mut self.0 {
            let r = s.finish();
            if first.is_ok() {
                first = r;
            }
        }
        first
    }
}

/// The interface name of global bus `bus`, as captures name it: `gw0-can3`.
pub fn bus_name(bus: usize) -> String {
    format!(
        "gw{}-can{}",
        bus / BUSES_PER_GATEWAY,
        bus % BUSES_PER_GATEWAY
    )
}

/// The global bus of an interface name (`gw0-can3` → 3), if it is one.
pub fn parse_bus_name(name: &str) -> Option<usize> {
    let (g, b) = name.strip_prefix("gw")?.split_once("-can")?;
    let (g, b): (usize, usize) = (g.parse().ok()?, b.parse().ok()?);
    (b < BUSES_PER_GATEWAY && g < focal_plane::canmap::MAX_GATEWAYS)
        .then_some(g * BUSES_PER_GATEWAY + b)
}

/// Nanoseconds since the Unix epoch now (0 if the clock is before it).
pub fn wall_epoch_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}
