//! A minimal MOONS-driver-like client of either backend: requests framed into the
//! gateways' client streams, replies decoded from them, and a pump that lets the grid
//! run. The same steps thus drive the SocketCAN grid and the in-process one, which is
//! what makes their figures comparable.

use std::time::{Duration, Instant};

use focal_plane::canmap::CanAddress;
use fpu_firmware::ethercan::{self, Decoder};
use fpu_firmware::wire::{NodeId, Reply, Request};
use gateway_sim::Grid;
use gateway_sim::vcan::VcanGrid;

/// What the driver needs of a backend beyond the client streams.
pub trait Carrier {
    /// Gateways.
    fn gateways(&self) -> usize;
    /// Bytes into gateway `g`'s client stream.
    fn send(&mut self, g: usize, bytes: &[u8]);
    /// Bytes out of it.
    fn take(&mut self, g: usize) -> Vec<u8>;
    /// Lets the grid run a little: a millisecond of virtual time in process, one pass
    /// of the loop (whatever wall time it takes) on SocketCAN.
    fn pump(&mut self);
    /// Frames carried on all buses so far.
    fn frames(&self) -> u64;
}

const MS: u64 = 10_000;

impl Carrier for Grid {
    fn gateways(&self) -> usize {
        self.gateways.len()
    }
    fn send(&mut self, g: usize, bytes: &[u8]) {
        self.client_send(g, bytes)
    }
    fn take(&mut self, g: usize) -> Vec<u8> {
        self.client_take(g)
    }
    fn pump(&mut self) {
        self.advance(MS)
    }
    fn frames(&self) -> u64 {
        self.buses.iter().map(|b| b.stats.frames).sum()
    }
}

impl Carrier for VcanGrid {
    fn gateways(&self) -> usize {
        self.gateways.len()
    }
    fn send(&mut self, g: usize, bytes: &[u8]) {
        self.client_send(g, bytes)
    }
    fn take(&mut self, g: usize) -> Vec<u8> {
        self.client_take(g)
    }
    fn pump(&mut self) {
        self.step()
            .unwrap_or_else(|e| panic!("CAN interface error: {e}"))
    }
    fn frames(&self) -> u64 {
        self.frames
    }
}

/// A reply and the FPU (driver id) that sent it.
#[derive(Debug, Clone)]
pub struct Heard {
    pub fpu: usize,
    pub reply: Reply,
}

/// The client.
pub struct Driver<C> {
    pub grid: C,
    decoders: Vec<Decoder>,
    /// Replies heard and not yet taken by [`Driver::wait_for`].
    pub heard: Vec<Heard>,
}

impl<C: Carrier> Driver<C> {
    pub fn new(grid: C) -> Driver<C> {
        Driver {
            decoders: (0..grid.gateways()).map(|_| Decoder::new()).collect(),
            grid,
            heard: Vec::new(),
        }
    }

    /// One raw gateway message (bus, CAN id low, high, payload), stuffed.
    pub fn raw(&mut self, g: usize, raw: &[u8]) {
        let mut out = heapless::Vec::new();
        ethercan::encode(raw, &mut out).expect("a gateway message fits");
        self.grid.send(g, &out);
    }

    /// A request to one FPU by driver id.
    pub fn request(&mut self, fpu: usize, seq: u8, request: Request) {
        let a = CanAddress::of(fpu).expect("a driver id of the grid");
        let raw = ethercan::raw_request(a.bus, NodeId::new(a.can_id).unwrap(), seq, request);
        self.raw(a.gateway as usize, &raw);
    }

    /// Takes what the gateways sent and decodes it.
    pub fn collect(&mut self) {
        for g in 0..self.decoders.len() {
            for b in self.grid.take(g) {
                let Some(raw) = self.decoders[g].push(b) else {
                    continue;
                };
                let reply =
                    Reply::parse(&raw[3..]).unwrap_or_else(|e| panic!("bad reply {raw:02X?}: {e}"));
                let id = u16::from_le_bytes([raw[1], raw[2]]);
                let fpu = CanAddress {
                    gateway: g as u8,
                    bus: raw[0],
                    can_id: (id & 0x7F) as u8,
                }
                .fpu()
                .unwrap_or_else(|| panic!("a reply from no FPU: {raw:02X?}"));
                self.heard.push(Heard { fpu, reply });
            }
        }
    }

    /// Pumps until `n` replies with `code` have been heard or `limit` of wall time has
    /// passed; takes and returns those replies (the caller checks the count).
    pub fn wait_for(&mut self, code: u8, n: usize, limit: Duration) -> Vec<Heard> {
        let deadline = Instant::now() + limit;
        loop {
            self.grid.pump();
            self.collect();
            let got = self.heard.iter().filter(|h| h.reply.code == code).count();
            if got >= n || Instant::now() > deadline {
                let (taken, kept) = std::mem::take(&mut self.heard)
                    .into_iter()
                    .partition(|h| h.reply.code == code);
                self.heard = kept;
                return taken;
            }
        }
    }

    /// Pumps until the buses have carried `frames` frames in all, or `limit` has passed;
    /// the frames carried.
    pub fn until_frames(&mut self, frames: u64, limit: Duration) -> u64 {
        let deadline = Instant::now() + limit;
        while self.grid.frames() < frames && Instant::now() < deadline {
            self.grid.pump();
        }
        self.grid.frames()
    }
}
