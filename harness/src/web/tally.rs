//! The view's ear on the buses: a capture sink (the simulator hands every frame to its
//! sink anyway) that adds up bus time per bus, counts commands by code and keeps the
//! replies that carry an error, until the sampler takes them for the next frame.
//!
//! Each frame costs a lock, a few additions and, for replies, a one-byte check: the run
//! is not slowed in any way a person notices (the report measures it).

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

use focal_plane::canmap::CanAddress;
use fpu_firmware::wire::{ErrorCode, Reply};
use gateway_sim::capture::{Captured, Direction, Fate, FrameSink};

/// What the buses carried since the sampler last looked.
#[derive(Debug, Default)]
pub struct Counts {
    /// Per global bus, ticks (100 ns) its frames held it.
    pub busy: Vec<u64>,
    /// Commands from the gateways by code: (code, broadcast) → frames.
    pub commands: BTreeMap<(u8, bool), u64>,
    /// Replies with an error: (code, error) → driver ids of the FPUs that sent them.
    pub errors: BTreeMap<(u8, u8), Vec<usize>>,
    /// Frames a fault lost or corrupted.
    pub damaged: u64,
}

/// The sink given to the simulator; the sampler holds the other end.
pub struct TallySink(pub Arc<Mutex<Counts>>);

impl FrameSink for TallySink {
    fn frame(&mut self, f: &Captured) {
        let mut c = self.0.lock().expect("tally lock");
        if c.busy.len() <= f.bus {
            c.busy.resize(f.bus + 1, 0);
        }
        c.busy[f.bus] += gateway_sim::bus::frame_ticks(&f.frame);
        if f.fate != Fate::Delivered {
            c.damaged += 1;
        }
        let payload = f.frame.payload();
        let Some(code) = payload.get(1).map(|b| b & 0x1F) else {
            return;
        };
        match f.from {
            Direction::FromGateway => {
                let broadcast = f.frame.raw_id() & 0x7F == 0;
                *c.commands.entry((code, broadcast)).or_default() += 1;
            }
            Direction::FromFpu => {
                let error = match Reply::parse(payload).map(|r| r.state_and_error()) {
                    Ok(Some((_, e))) if e != ErrorCode::Ok => e,
                    _ => return,
                };
                let address = CanAddress {
                    gateway: (f.bus / focal_plane::canmap::BUSES_PER_GATEWAY) as u8,
                    bus: (f.bus % focal_plane::canmap::BUSES_PER_GATEWAY) as u8,
                    can_id: (f.frame.raw_id() & 0x7F) as u8,
                };
                if let Some(fpu) = address.fpu() {
                    c.errors.entry((code, error.get())).or_default().push(fpu);
                }
            }
        }
    }

    fn finish(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fpu_firmware::wire::CanFrame;

    #[test]
    fn commands_are_counted_and_error_replies_kept_by_fpu() {
        let counts = Arc::new(Mutex::new(Counts::default()));
        let mut sink = TallySink(counts.clone());
        // PING (code 7) to CAN id 1 on bus 0 of gateway 0.
        let ping = CanFrame::from_parts(1, &[1, 7]).unwrap();
        sink.frame(&Captured {
            at: 0,
            bus: 0,
            frame: ping,
            from: Direction::FromGateway,
            fate: Fate::Delivered,
        });
        // FINISHED_MOTION (25) from CAN id 2 on bus 1: state OBSTACLE_ERROR (11), error
        // COLLISION (1), counts 0 / 0.
        let reply = CanFrame::from_parts(2 | 0x100, &[0, 25, 0, 0x1B, 0, 0, 0, 0]).unwrap();
        sink.frame(&Captured {
            at: 0,
            bus: 1,
            frame: reply,
            from: Direction::FromFpu,
            fate: Fate::Delivered,
        });
        let c = counts.lock().unwrap();
        assert_eq!(c.commands.get(&(7, false)), Some(&1));
        let fpu = CanAddress {
            gateway: 0,
            bus: 1,
            can_id: 2,
        }
        .fpu()
        .unwrap();
        assert_eq!(c.errors.get(&(25, 1)), Some(&vec![fpu]));
        assert!(c.busy[0] > 0 && c.busy[1] > c.busy[0]);
    }
}
