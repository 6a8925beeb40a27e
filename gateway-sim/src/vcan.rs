//! The SocketCAN backend: every bus is a real Linux CAN interface (`vcanN` in tests), the
//! gateway and every FPU node each on a socket of their own. Time is the wall clock; the
//! kernel carries the frames (so there is no bus-timing model here), while the firmware,
//! the gateway logic and the physical world are the same as in the in-process grid.

use std::time::{Duration, Instant};

use embedded_can::{Frame as _, StandardId};
use focal_plane::canmap::BUSES_PER_GATEWAY;
use focal_plane::layout::Layout;
use fpu_firmware::Ticks;
use fpu_firmware::wire::CanFrame;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use socketcan::{CanFilter, CanSocket, Socket, SocketOptions};

use crate::backend::Backend;
use crate::faults::{Fault, Plant, Trigger};
use crate::gateway::{Action, Gateway};
use crate::grid::{GridConfig, Parts};
use crate::node::Node;
use crate::world::World;

/// Why the backend could not start.
#[derive(Debug)]
pub enum VcanError {
    /// The grid itself.
    Grid(crate::grid::GridError),
    /// An interface could not be opened.
    Open {
        /// Interface name.
        interface: String,
        /// The error.
        error: std::io::Error,
    },
    /// Fewer interfaces than buses.
    Interfaces {
        /// Needed.
        needed: usize,
        /// Given.
        given: usize,
    },
}

impl std::fmt::Display for VcanError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            VcanError::Grid(e) => write!(f, "{e}"),
            VcanError::Open { interface, error } => {
                write!(f, "cannot open CAN interface {interface}: {error}")
            }
            VcanError::Interfaces { needed, given } => write!(
                f,
                "{needed} buses need {needed} CAN interfaces, {given} given"
            ),
        }
    }
}

impl std::error::Error for VcanError {}

/// The grid on SocketCAN interfaces.
pub struct VcanGrid {
    /// Every FPU.
    pub nodes: Vec<Node>,
    /// The physical world.
    pub world: World,
    /// Gateways.
    pub gateways: Vec<Gateway>,
    config: GridConfig,
    gateway_sockets: Vec<CanSocket>,
    node_sockets: Vec<CanSocket>,
    pending: Vec<(Ticks, usize, CanFrame)>,
    start: Instant,
    last_world: Ticks,
    rng: ChaCha8Rng,
    buf: Vec<CanFrame>,
    scheduled: Vec<(Trigger, Fault)>,
    disconnects: Vec<usize>,
}

fn open(interface: &str) -> Result<CanSocket, VcanError> {
    let s = CanSocket::open(interface).map_err(|error| VcanError::Open {
        interface: interface.to_string(),
        error,
    })?;
    s.set_nonblocking(true).map_err(|error| VcanError::Open {
        interface: interface.to_string(),
        error,
    })?;
    Ok(s)
}

fn to_socketcan(f: &CanFrame) -> socketcan::CanFrame {
    let id = StandardId::new(f.raw_id()).expect("protocol frames have 11-bit ids");
    socketcan::CanFrame::new(id, f.payload()).expect("at most 8 bytes")
}

impl VcanGrid {
    /// Opens one socket per bus for the gateways and one per FPU; `interfaces[b]` is the
    /// interface of global bus `b` (gateway × 5 + bus).
    pub fn new(
        layout: &Layout,
        config: GridConfig,
        interfaces: &[String],
    ) -> Result<VcanGrid, VcanError> {
        let Parts {
            nodes,
            world,
            gateways,
        } = Parts::build(layout, &config).map_err(VcanError::Grid)?;
        let buses = nodes
            .iter()
            .map(|n| n.gateway * BUSES_PER_GATEWAY + n.bus + 1)
            .max()
            .unwrap_or(0);
        if interfaces.len() < buses {
            return Err(VcanError::Interfaces {
                needed: buses,
                given: interfaces.len(),
            });
        }
        let gateway_sockets = interfaces[..buses]
            .iter()
            .map(|i| open(i))
            .collect::<Result<_, _>>()?;
        let node_sockets = nodes
            .iter()
            .map(|n| {
                let interface = &interfaces[n.gateway * BUSES_PER_GATEWAY + n.bus];
                let s = open(interface)?;
                // The CAN controller's acceptance filter: frames for this node id, and
                // broadcasts (identifier 0). Without it every reply of the other 75 FPUs
                // would land in the firmware's receive buffer.
                s.set_filters(&[
                    CanFilter::new(n.can_id.get() as u32, 0x7F),
                    CanFilter::new(0, 0x7FF),
                ])
                .map_err(|error| VcanError::Open {
                    interface: interface.clone(),
                    error,
                })?;
                Ok(s)
            })
            .collect::<Result<_, _>>()?;
        Ok(VcanGrid {
            nodes,
            world,
            gateways: (0..gateways)
                .map(|g| Gateway::new(g, config.timing))
                .collect(),
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            config,
            gateway_sockets,
            node_sockets,
            pending: Vec::new(),
            start: Instant::now(),
            last_world: 0,
            buf: Vec::new(),
            scheduled: Vec::new(),
            disconnects: Vec::new(),
        })
    }

    /// Wall-clock time since start, in ticks.
    pub fn now(&self) -> Ticks {
        (self.start.elapsed().as_nanos() / 100) as Ticks
    }

    fn act(&mut self, gateway: usize, actions: Vec<Action>) {
        for a in actions {
            match a {
                Action::Transmit { at, bus, frame } => {
                    self.pending
                        .push((at, gateway * BUSES_PER_GATEWAY + bus, frame))
                }
                Action::Trigger { at, slot } => {
                    for g in 0..self.gateways.len() {
                        if g > 0 && self.config.broken_line[g] {
                            continue;
                        }
                        let delay = if g == 0 {
                            0
                        } else {
                            self.config.timing.line_delay
                        };
                        let rng = &mut self.rng;
                        let more = self.gateways[g].on_trigger(at + delay, slot, |m| {
                            if m == 0 { 0 } else { rng.random_range(0..m) }
                        });
                        self.act(g, more);
                    }
                }
            }
        }
    }

    /// Bytes from the client of gateway `g`.
    pub fn client_send(&mut self, g: usize, bytes: &[u8]) {
        let now = self.now();
        let rng = &mut self.rng;
        let actions = self.gateways[g].from_client(now, bytes, |m| {
            if m == 0 { 0 } else { rng.random_range(0..m) }
        });
        self.act(g, actions);
    }

    /// Bytes for the client of gateway `g`.
    pub fn client_take(&mut self, g: usize) -> Vec<u8> {
        self.gateways[g].take_client_bytes()
    }

    /// One pass: due gateway frames out, frames in to the nodes, firmware polled, replies
    /// out, replies in to the gateways, the world looked at.
    pub fn step(&mut self) -> std::io::Result<()> {
        let now = self.now();
        let mut k = 0;
        while k < self.pending.len() {
            if self.pending[k].0 <= now {
                let (_, bus, frame) = self.pending.remove(k);
                // Buses without FPUs have no interface: the frame goes nowhere, as on an
                // empty bus.
                if let Some(s) = self.gateway_sockets.get(bus) {
                    s.write_frame(&to_socketcan(&frame))?;
                }
            } else {
                k += 1;
            }
        }
        for i in 0..self.nodes.len() {
            while let Some(f) = read(&self.node_sockets[i])? {
                self.nodes[i].receive(&f);
            }
            self.buf.clear();
            self.nodes[i].poll(now, &self.config.switches, &mut self.buf);
            for f in &self.buf {
                self.node_sockets[i].write_frame(&to_socketcan(f))?;
            }
        }
        let mut codes = Vec::new();
        for (b, s) in self.gateway_sockets.iter().enumerate() {
            while let Some(f) = read(s)? {
                // Only node replies come back (a socket does not hear its own frames).
                self.gateways[b / BUSES_PER_GATEWAY].from_bus(b % BUSES_PER_GATEWAY, &f);
                codes.extend(f.payload().get(1).map(|c| c & 0x1F));
            }
        }
        self.fire_faults(now, &codes);
        if now >= self.last_world + self.config.world_tick {
            self.world.update(now, &mut self.nodes);
            self.last_world = now;
        }
        Ok(())
    }

    /// Steps for `d` of wall time.
    pub fn run_for(&mut self, d: Duration) -> std::io::Result<()> {
        let end = Instant::now() + d;
        while Instant::now() < end {
            self.step()?;
            std::thread::sleep(Duration::from_micros(200));
        }
        Ok(())
    }
}

impl VcanGrid {
    /// Schedules a fault (frame loss and corruption are the kernel's business here and are
    /// refused with a warning).
    pub fn schedule_fault(&mut self, trigger: Trigger, fault: Fault) {
        self.scheduled.push((trigger, fault));
    }

    fn fire_faults(&mut self, now: Ticks, reply_codes: &[u8]) {
        let mut k = 0;
        while k < self.scheduled.len() {
            let due = match self.scheduled[k].0 {
                Trigger::At(t) => t <= now,
                Trigger::OnReplyCode(c) => reply_codes.contains(&c),
                Trigger::AfterReplyCode { code, delay } => {
                    if reply_codes.contains(&code) {
                        // Due `delay` after the reply: becomes a timed fault.
                        self.scheduled[k].0 = Trigger::At(now + delay);
                    }
                    false
                }
            };
            if !due {
                k += 1;
                continue;
            }
            let (_, fault) = self.scheduled.remove(k);
            let plant = Plant {
                now,
                nodes: &mut self.nodes,
                world: &mut self.world,
                gateways: &mut self.gateways,
                config: &mut self.config,
                disconnects: &mut self.disconnects,
            };
            if let Some(f) = plant.apply(fault) {
                tracing::warn!(?f, "not available on the SocketCAN backend");
            }
        }
    }
}

impl Backend for VcanGrid {
    fn gateways(&self) -> usize {
        self.gateways.len()
    }
    fn catch_up(&mut self, _elapsed: Ticks) {
        if let Err(e) = self.step() {
            tracing::error!(%e, "CAN interface error");
        }
    }
    fn client_send(&mut self, g: usize, bytes: &[u8]) {
        VcanGrid::client_send(self, g, bytes)
    }
    fn client_take(&mut self, g: usize) -> Vec<u8> {
        VcanGrid::client_take(self, g)
    }
    fn schedule_fault(&mut self, trigger: Trigger, fault: Fault) {
        VcanGrid::schedule_fault(self, trigger, fault)
    }
    fn take_disconnects(&mut self) -> Vec<usize> {
        std::mem::take(&mut self.disconnects)
    }
}

fn read(s: &CanSocket) -> std::io::Result<Option<CanFrame>> {
    match s.read_frame() {
        Ok(f) => Ok(CanFrame::from_frame(&f).ok()),
        Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => Ok(None),
        Err(e) => Err(e),
    }
}
