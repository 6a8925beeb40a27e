//! A minimal driver for tests: frames requests the way the MOONS driver does and reads
//! the gateways' replies.
#![allow(dead_code)]

use focal_plane::canmap::CanAddress;
use fpu_firmware::ethercan::{self, Decoder};
use fpu_firmware::wire::{Code, NodeId, Reply, Request};
use gateway_sim::Grid;

pub const MS: u64 = 10_000;

/// A reply as the client sees it: bus, CAN id, decoded reply.
#[derive(Debug, Clone, PartialEq)]
pub struct Heard {
    pub gateway: usize,
    pub bus: u8,
    pub id: u16,
    pub raw: Vec<u8>,
    pub reply: Reply,
}

impl Heard {
    /// The driver FPU id of the sender.
    pub fn fpu(&self) -> usize {
        CanAddress {
            gateway: self.gateway as u8,
            bus: self.bus,
            can_id: (self.id & 0x7F) as u8,
        }
        .fpu()
        .unwrap()
    }
}

pub struct Client {
    decoders: Vec<Decoder>,
    pub heard: Vec<Heard>,
}

impl Client {
    pub fn new(grid: &Grid) -> Client {
        Client {
            decoders: (0..grid.gateways.len()).map(|_| Decoder::new()).collect(),
            heard: Vec::new(),
        }
    }

    /// Sends one raw gateway message (bus, id lo, id hi, payload…), stuffed.
    pub fn raw(&mut self, grid: &mut Grid, gateway: usize, raw: &[u8]) {
        let mut out = heapless::Vec::new();
        ethercan::encode(raw, &mut out).unwrap();
        grid.client_send(gateway, &out);
    }

    /// Sends a request to one FPU by driver id.
    pub fn request(&mut self, grid: &mut Grid, fpu: usize, seq: u8, request: Request) {
        let a = CanAddress::of(fpu).unwrap();
        let raw = ethercan::raw_request(a.bus, NodeId::new(a.can_id).unwrap(), seq, request);
        self.raw(grid, a.gateway as usize, &raw);
    }

    /// The driver's SYNC configuration (spec §2.5) on every gateway.
    pub fn configure_sync(&mut self, grid: &mut Grid) {
        for g in 0..grid.gateways.len() {
            self.raw(grid, g, &[0x08, 0x00, 0x00, 0x01, 0x03]);
            self.raw(grid, g, &[0x0A, 0x00, 0x00, 0x1F]);
            self.raw(grid, g, &[0x09, 0x00, 0x00, 0x01, 0x02]);
            self.raw(grid, g, &[0x0B, 0x00, 0x00, 0x1F]);
        }
    }

    /// Fires SYNC slot `slot` (0 abort, 1 execute) at gateway 0.
    pub fn sync(&mut self, grid: &mut Grid, slot: u8) {
        self.raw(grid, 0, &[0x07, 0x00, 0x00, slot]);
    }

    /// Collects everything the gateways sent; returns the new replies.
    pub fn collect(&mut self, grid: &mut Grid) -> Vec<Heard> {
        let mut new = Vec::new();
        for g in 0..self.decoders.len() {
            for b in grid.client_take(g) {
                if let Some(raw) = self.decoders[g].push(b) {
                    let payload = &raw[3..];
                    let reply = Reply::parse(payload)
                        .unwrap_or_else(|e| panic!("bad reply {raw:02X?}: {e}"));
                    new.push(Heard {
                        gateway: g,
                        bus: raw[0],
                        id: u16::from_le_bytes([raw[1], raw[2]]),
                        raw: raw.to_vec(),
                        reply,
                    });
                }
            }
        }
        self.heard.extend(new.iter().cloned());
        new
    }

    /// Runs the grid for `dt` and collects.
    pub fn run(&mut self, grid: &mut Grid, dt: u64) -> Vec<Heard> {
        grid.advance(dt);
        self.collect(grid)
    }
}

/// Replies with a given code.
pub fn with_code(heard: &[Heard], code: u8) -> Vec<&Heard> {
    heard.iter().filter(|h| h.reply.code == code).collect()
}

pub fn code(c: Code) -> u8 {
    c.get()
}
