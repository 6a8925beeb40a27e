//! The gateways' TCP streams for a capture: the client's bytes both ways, unstuffed into
//! gateway messages. Shared by both backends, so a capture of the SocketCAN grid holds the
//! same `gwG-tcp` messages as one of the in-process grid.

use fpu_firmware::Ticks;
use fpu_firmware::ethercan::Decoder;

use super::sink::{FrameSink, GatewayMessage};

/// Per gateway, one decoder each way (the gateways' own decoders stay untouched).
#[derive(Default)]
pub struct StreamTap {
    decoders: Vec<[Decoder; 2]>,
}

impl StreamTap {
    /// Hands the messages in `bytes` of gateway `g`'s stream (`to_gateway`: from the
    /// client) to `sink`, if it wants them.
    pub fn feed(
        &mut self,
        sink: &mut dyn FrameSink,
        at: Ticks,
        g: usize,
        bytes: &[u8],
        to_gateway: bool,
    ) {
        if bytes.is_empty() || !sink.wants_gateway_messages() {
            return;
        }
        if self.decoders.len() <= g {
            self.decoders.resize_with(g + 1, Default::default);
        }
        let decoder = &mut self.decoders[g][usize::from(!to_gateway)];
        for &b in bytes {
            if let Some(raw) = decoder.push(b) {
                sink.gateway_message(&GatewayMessage {
                    at,
                    gateway: g,
                    to_gateway,
                    raw: raw.to_vec(),
                });
            }
        }
    }
}
