//! An EtherCAN gateway: the TCP side (framing, pseudo-addresses) and its five buses.
//!
//! The gateway forwards client messages to its buses after a short firmware latency,
//! honours DELY pauses, keeps its own two SYNC slots (message with its CAN id, and bus
//! mask), and returns every frame heard on its buses to the client. The SYNC master
//! (gateway 0) fires its trigger line; every gateway then emits its stored message on its
//! masked buses after its own latency, so the spread of motion starts is emergent.

use fpu_firmware::Ticks;
use fpu_firmware::ethercan::{self, ClientMessage, Decoder, MAX_STUFFED};
use fpu_firmware::wire::CanFrame;

/// Buses per gateway that carry FPUs.
pub const BUSES: usize = 5;

/// Timing of a gateway, in ticks (100 ns).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GatewayTiming {
    /// From receiving a client message to offering its frame to the bus.
    pub forward_latency: Ticks,
    /// Extra uniform jitter on top.
    pub forward_jitter: Ticks,
    /// From a trigger to emitting the SYNC message (the master's own buses).
    pub sync_latency: Ticks,
    /// Jitter of the SYNC emission per bus (firmware loop granularity).
    pub sync_jitter: Ticks,
    /// Trigger-line propagation to each slave gateway.
    pub line_delay: Ticks,
}

impl Default for GatewayTiming {
    fn default() -> Self {
        GatewayTiming {
            forward_latency: 200,
            forward_jitter: 100,
            sync_latency: 500,
            sync_jitter: 2_000,
            line_delay: 10,
        }
    }
}

/// What a gateway asks the grid to do.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    /// Put a frame on one of this gateway's buses, ready at the given time.
    Transmit {
        /// Ready time.
        at: Ticks,
        /// Bus 0..5.
        bus: usize,
        /// The frame.
        frame: CanFrame,
    },
    /// The master fired a SYNC slot: the grid pulses the trigger lines.
    Trigger {
        /// When.
        at: Ticks,
        /// Slot.
        slot: u8,
    },
}

/// Counters of a gateway.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GatewayStats {
    /// Client messages accepted.
    pub messages: u64,
    /// Client messages refused (unknown address, bad payload, bus 5 unused, …).
    pub refused: u64,
    /// Frames sent to the client.
    pub replies: u64,
}

/// One gateway.
pub struct Gateway {
    /// Index (position in the driver's address list).
    pub index: usize,
    decoder: Decoder,
    /// Stored SYNC messages.
    pub sync: [Option<CanFrame>; 2],
    /// SYNC bus masks.
    pub masks: [u8; 2],
    hold_until: Ticks,
    /// When the last forwarded message left: the forward path is a FIFO, so jitter may
    /// delay a message but never let it overtake the one before.
    last_forward: Ticks,
    to_client: Vec<u8>,
    /// Counters.
    pub stats: GatewayStats,
    /// Timing.
    pub timing: GatewayTiming,
}

impl Gateway {
    /// A gateway with nothing stored.
    pub fn new(index: usize, timing: GatewayTiming) -> Gateway {
        Gateway {
            index,
            decoder: Decoder::new(),
            sync: [None, None],
            masks: [0, 0],
            hold_until: 0,
            last_forward: 0,
            to_client: Vec::new(),
            stats: GatewayStats::default(),
            timing,
        }
    }

    /// Bytes from the client's TCP stream at `now`; `jitter` draws a uniform delay below
    /// its argument (seeded by the grid).
    pub fn from_client(
        &mut self,
        now: Ticks,
        bytes: &[u8],
        mut jitter: impl FnMut(Ticks) -> Ticks,
    ) -> Vec<Action> {
        let mut actions = Vec::new();
        for &b in bytes {
            let Some(raw) = self.decoder.push(b) else {
                continue;
            };
            match ClientMessage::parse(&raw) {
                Ok(msg) => {
                    self.stats.messages += 1;
                    let at = (now.max(self.hold_until)
                        + self.timing.forward_latency
                        + jitter(self.timing.forward_jitter))
                    .max(self.last_forward);
                    self.last_forward = at;
                    match msg {
                        ClientMessage::Can { bus, frame } if (bus as usize) < BUSES => actions
                            .push(Action::Transmit {
                                at,
                                bus: bus as usize,
                                frame,
                            }),
                        ClientMessage::Can { .. } => self.stats.refused += 1,
                        ClientMessage::Delay { ms } => {
                            self.hold_until = now.max(self.hold_until) + ms as Ticks * 10_000;
                        }
                        ClientMessage::Sync { slot } if slot < 2 && self.index == 0 => {
                            actions.push(Action::Trigger { at, slot })
                        }
                        ClientMessage::Sync { .. } => self.stats.refused += 1,
                        ClientMessage::StoreSync { slot, frame } => {
                            self.sync[slot as usize] = Some(frame)
                        }
                        ClientMessage::Mask { slot, mask } => self.masks[slot as usize] = mask,
                        ClientMessage::Diagnostic { address, payload } => {
                            self.diagnostic(address, &payload)
                        }
                    }
                }
                Err(_) => self.stats.refused += 1,
            }
        }
        actions
    }

    /// Answers a diagnostic query (spec §2.4) with this gateway's own figures.
    fn diagnostic(&mut self, address: u8, payload: &[u8]) {
        let mut reply = vec![address, 0, 0];
        let u32le = |v: u64| (v.min(u32::MAX as u64) as u32).to_le_bytes();
        match address {
            0xC0 => reply.extend([1, 1]), // FVER: gateway firmware 1.1 (minor, major)
            0xC1 => reply.extend([0x02, 0x00, 0x00, 0x00, 0x00, self.index as u8]), // MACA
            0xC2 => reply.extend([0u8; 8]), // EBUF: nothing buffered in the model
            0xC3 => reply.extend([0u8; 8]), // RXTX
            0xC4 => {
                reply.extend(u32le(self.stats.messages));
                reply.extend(u32le(self.decoder.stats.frames));
            }
            0xFF => {
                let errors = (self.decoder.stats.discarded > 0) as u16 * (1 << 6);
                reply.extend(errors.to_le_bytes());
                if payload.first() == Some(&1) {
                    self.decoder.stats.discarded = 0;
                }
            }
            // GRUP, CRXn, CTXn and the rest: counters the model does not keep per bus.
            _ => reply.extend([0u8; 8]),
        }
        reply.truncate(11);
        self.send_raw(&reply);
    }

    /// The SYNC emissions of this gateway for a trigger seen at `at`.
    pub fn on_trigger(
        &self,
        at: Ticks,
        slot: u8,
        mut jitter: impl FnMut(Ticks) -> Ticks,
    ) -> Vec<Action> {
        let Some(frame) = self.sync[slot as usize & 1] else {
            return Vec::new();
        };
        let mask = self.masks[slot as usize & 1];
        (0..BUSES)
            .filter(|b| mask & (1 << b) != 0)
            .map(|bus| Action::Transmit {
                at: at + self.timing.sync_latency + jitter(self.timing.sync_jitter),
                bus,
                frame,
            })
            .collect()
    }

    /// A frame heard on one of the buses goes back to the client.
    pub fn from_bus(&mut self, bus: usize, frame: &CanFrame) {
        self.stats.replies += 1;
        let raw = ethercan::raw_from_bus(bus as u8, frame);
        self.send_raw(&raw);
    }

    fn send_raw(&mut self, raw: &[u8]) {
        let mut out: heapless::Vec<u8, MAX_STUFFED> = heapless::Vec::new();
        if ethercan::encode(raw, &mut out).is_ok() {
            self.to_client.extend_from_slice(&out);
        }
    }

    /// Takes the bytes waiting for the client.
    pub fn take_client_bytes(&mut self) -> Vec<u8> {
        std::mem::take(&mut self.to_client)
    }

    /// Framing counters of the client stream.
    pub fn decoder_stats(&self) -> fpu_firmware::ethercan::DecoderStats {
        self.decoder.stats
    }
}
