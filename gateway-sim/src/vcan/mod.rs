//! The SocketCAN backend: every bus is a real Linux CAN interface (`vcanN` in tests), the
//! gateway and every FPU node each on a socket of their own. Time is the wall clock; the
//! kernel carries the frames (so there is no bus-timing model here), while the firmware,
//! the gateway logic and the physical world are the same as in the in-process grid.
//!
//! Captures (`--capture`, `--candump`) record each frame when the backend has written it
//! to its interface, stamped with the wall clock, and name the bus `gwG-canB` as the
//! in-process backend does, whatever the interface is called: our trace readers and the
//! Wireshark dissector key on those names, while the interface is an accident of the
//! machine (its name is `interfaces[bus]`, which is how a real `candump` of the same run
//! is mapped back to buses, see [`crate::capture::compare`]).

use std::time::{Duration, Instant};

use embedded_can::{Frame as _, StandardId};
use focal_plane::canmap::{BUSES_PER_GATEWAY, FPUS_PER_BUS, MAX_FPUS};
use focal_plane::layout::Layout;
use fpu_firmware::Ticks;
use fpu_firmware::wire::CanFrame;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use socketcan::{CanFilter, CanSocket, Socket, SocketOptions};

use crate::backend::Backend;
use crate::capture::stream::StreamTap;
use crate::capture::{Captured, Direction, Fate, FrameSink};
use crate::faults::{Fault, Plant, Trigger};
use crate::gateway::{Action, Gateway};
use crate::grid::{GridConfig, Parts};
use crate::node::Node;
use crate::world::World;

mod error;
pub use error::VcanError;
use error::on_interface;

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
    /// The interface of each wired bus (for errors).
    interfaces: Vec<String>,
    node_sockets: Vec<CanSocket>,
    pending: Vec<(Ticks, usize, CanFrame)>,
    start: Instant,
    last_world: Ticks,
    rng: ChaCha8Rng,
    buf: Vec<CanFrame>,
    scheduled: Vec<(Trigger, Fault)>,
    disconnects: Vec<usize>,
    /// Frames written to the interfaces so far (gateways' and FPUs').
    pub frames: u64,
    capture: Option<Box<dyn FrameSink>>,
    stream_tap: StreamTap,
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

/// The interfaces wired to buses: one for each of the `buses` with FPUs at least, at
/// most five per gateway, no two buses on one interface.
fn wiring(interfaces: &[String], buses: usize, gateways: usize) -> Result<&[String], VcanError> {
    if interfaces.len() < buses {
        return Err(VcanError::Interfaces {
            needed: buses,
            given: interfaces.len(),
        });
    }
    let wired = &interfaces[..interfaces.len().min(gateways * BUSES_PER_GATEWAY)];
    for (b, name) in wired.iter().enumerate() {
        if let Some(first) = wired[..b].iter().position(|n| n == name) {
            return Err(VcanError::Shared {
                interface: name.clone(),
                buses: (first, b),
            });
        }
    }
    Ok(wired)
}

impl VcanGrid {
    /// Opens one socket per bus for the gateways and one per FPU; `interfaces[b]` is the
    /// interface of global bus `b` (gateway × 5 + bus). Every bus with FPUs needs one;
    /// more (up to five per gateway) wire the empty buses too, which then carry what the
    /// gateways send there (SYNC broadcasts), as on the instrument.
    pub fn new(
        layout: &Layout,
        config: GridConfig,
        interfaces: &[String],
    ) -> Result<VcanGrid, VcanError> {
        let n = layout.units.len();
        // FPUs take the buses in order, 76 each (`CanAddress::of`): the interfaces are
        // checked before a thousand firmwares are built. (A layout too big for the
        // address space is the grid's error, below.)
        let gateways = crate::grid::gateway_count(n, &config);
        let wired = if n <= MAX_FPUS {
            wiring(interfaces, n.div_ceil(FPUS_PER_BUS), gateways)?
        } else {
            interfaces
        };
        let Parts {
            nodes,
            world,
            gateways,
        } = Parts::build(layout, &config).map_err(VcanError::Grid)?;
        let gateway_sockets = wired.iter().map(|i| open(i)).collect::<Result<_, _>>()?;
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
            interfaces: wired.to_vec(),
            node_sockets,
            pending: Vec::new(),
            start: Instant::now(),
            last_world: 0,
            buf: Vec::new(),
            scheduled: Vec::new(),
            disconnects: Vec::new(),
            frames: 0,
            capture: None,
            stream_tap: StreamTap::default(),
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
        if let Some(sink) = self.capture.as_mut() {
            self.stream_tap.feed(sink.as_mut(), now, g, bytes, true);
        }
        let rng = &mut self.rng;
        let actions = self.gateways[g].from_client(now, bytes, |m| {
            if m == 0 { 0 } else { rng.random_range(0..m) }
        });
        self.act(g, actions);
    }

    /// Bytes for the client of gateway `g`.
    pub fn client_take(&mut self, g: usize) -> Vec<u8> {
        let bytes = self.gateways[g].take_client_bytes();
        let now = self.now();
        if let Some(sink) = self.capture.as_mut() {
            self.stream_tap.feed(sink.as_mut(), now, g, &bytes, false);
        }
        bytes
    }

    /// Sends every frame written from now on to `sink` (see the module doc for what a
    /// capture of this backend holds).
    pub fn set_capture(&mut self, sink: Box<dyn FrameSink>) {
        self.capture = Some(sink);
    }

    /// Takes the capture sink back (to finish its file).
    pub fn take_capture(&mut self) -> Option<Box<dyn FrameSink>> {
        self.capture.take()
    }

    /// One pass: due gateway frames out, frames in to the nodes, firmware polled, replies
    /// out, replies in to the gateways, the world looked at. An error names the interface
    /// (and, for one that is down, how to bring it up).
    pub fn step(&mut self) -> std::io::Result<()> {
        let now = self.now();
        // Due frames leave in the order the gateways queued them (a whole upload round
        // is a thousand frames: one pass, not one removal each).
        if self.pending.iter().any(|p| p.0 <= now) {
            let (due, later) = std::mem::take(&mut self.pending)
                .into_iter()
                .partition(|p| p.0 <= now);
            self.pending = later;
            for (_, bus, frame) in due {
                // Buses without FPUs have no interface: the frame goes nowhere, as on an
                // empty bus.
                if let Some(s) = self.gateway_sockets.get(bus) {
                    s.write_frame(&to_socketcan(&frame))
                        .map_err(|e| on_interface(&self.interfaces[bus], e))?;
                    self.carried(now, bus, frame, Direction::FromGateway);
                }
            }
        }
        for i in 0..self.nodes.len() {
            let bus = self.nodes[i].gateway * BUSES_PER_GATEWAY + self.nodes[i].bus;
            while let Some(f) =
                read(&self.node_sockets[i]).map_err(|e| on_interface(&self.interfaces[bus], e))?
            {
                self.nodes[i].receive(&f);
            }
            self.buf.clear();
            self.nodes[i].poll(now, &self.config.switches, &mut self.buf);
            for k in 0..self.buf.len() {
                let f = self.buf[k];
                self.node_sockets[i]
                    .write_frame(&to_socketcan(&f))
                    .map_err(|e| on_interface(&self.interfaces[bus], e))?;
                self.carried(now, bus, f, Direction::FromFpu);
            }
        }
        let mut codes = Vec::new();
        for (b, s) in self.gateway_sockets.iter().enumerate() {
            while let Some(f) = read(s).map_err(|e| on_interface(&self.interfaces[b], e))? {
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

    /// Counts a frame the kernel took for global bus `bus` and hands it to the capture.
    fn carried(&mut self, at: Ticks, bus: usize, frame: CanFrame, from: Direction) {
        self.frames += 1;
        if let Some(sink) = self.capture.as_mut() {
            sink.frame(&Captured {
                at,
                bus,
                frame,
                from,
                fate: Fate::Delivered,
            });
        }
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
    fn now(&self) -> Ticks {
        VcanGrid::now(self)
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
    fn set_capture(&mut self, sink: Box<dyn FrameSink>) -> Result<(), String> {
        VcanGrid::set_capture(self, sink);
        Ok(())
    }
    fn take_capture(&mut self) -> Option<Box<dyn FrameSink>> {
        VcanGrid::take_capture(self)
    }
}

fn read(s: &CanSocket) -> std::io::Result<Option<CanFrame>> {
    match s.read_frame() {
        Ok(f) => Ok(CanFrame::from_frame(&f).ok()),
        Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => Ok(None),
        Err(e) => Err(e),
    }
}
