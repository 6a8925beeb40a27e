//! The whole simulated grid, driven by a discrete-event clock in 100 ns ticks.
//!
//! Events: a gateway's frame becomes ready for its bus, a trigger pulse arrives, a frame
//! finishes on a bus (and is delivered), and the world tick at which busy firmware is
//! polled and contacts are looked at. Every random draw (gateway jitter) comes from one
//! seeded generator, so a run is fixed by its seed and its inputs.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use focal_plane::canmap::{BUSES_PER_GATEWAY, CanAddress};
use focal_plane::layout::Layout;
use focal_plane::neighbours::Neighbours;
use focal_plane::voltage;
use focal_plane::zones::ZoneSet;
use fpu_firmware::Ticks;
use fpu_firmware::wire::{CanFrame, NodeId};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub use crate::config::GridConfig;

use crate::bus::{CanBus, Sender};
use crate::capture::stream::StreamTap;
use crate::capture::{Captured, Direction, Fate, FrameSink};
use crate::faults::{Fault, Plant, Scope, Trigger};
use crate::gateway::{Action, Gateway};
use crate::node::{Node, Physical};
use crate::world::World;

#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
enum Event {
    /// A gateway frame becomes ready for its bus.
    Ready { bus: usize, frame: CanFrameKey },
    /// The trigger fires at the master.
    Trigger { slot: u8 },
    /// A frame has been fully received by everyone on the bus.
    Delivered {
        bus: usize,
        frame: CanFrameKey,
        from: SenderKey,
    },
    /// A scheduled fault (index into `scheduled`).
    Fault { index: usize },
}

/// Orderable wrappers so events can sit in the heap.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
struct CanFrameKey(u16, u8, [u8; 8]);

impl CanFrameKey {
    fn of(f: &CanFrame) -> CanFrameKey {
        let mut d = [0; 8];
        d[..f.payload().len()].copy_from_slice(f.payload());
        CanFrameKey(f.raw_id(), f.payload().len() as u8, d)
    }
    fn frame(&self) -> CanFrame {
        CanFrame::from_parts(self.0, &self.2[..self.1 as usize]).expect("made from a frame")
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum SenderKey {
    Gateway,
    Node(usize),
}

/// The simulated grid.
pub struct Grid {
    /// Virtual time now.
    pub now: Ticks,
    /// The layout it simulates.
    pub layout: Layout,
    /// Every FPU, by driver id (layout index).
    pub nodes: Vec<Node>,
    /// The logic analyser: per FPU, when the first step pulse of its latest move falls
    /// due (exact, not rounded to the world tick). Clear it to measure the next start.
    pub first_steps: Vec<Option<Ticks>>,
    /// The wall-clock instant the simulator processed each of those starts (in real-time
    /// mode the process's own lag and jitter show here).
    pub first_steps_wall: Vec<Option<std::time::Instant>>,
    /// Buses, gateway-major (`gateway * 5 + bus`).
    pub buses: Vec<CanBus>,
    /// Gateways.
    pub gateways: Vec<Gateway>,
    /// The physical world.
    pub world: World,
    /// Configuration.
    pub config: GridConfig,
    /// Node index by bus and CAN id.
    by_address: Vec<[Option<usize>; 77]>,
    members: Vec<Vec<usize>>,
    events: BinaryHeap<Reverse<(Ticks, u64, Event)>>,
    order: u64,
    next_tick: Ticks,
    rng: ChaCha8Rng,
    /// The metrology camera's own noise stream: measuring never changes what the grid
    /// does next (a replay without the measurements stays identical).
    metrology_rng: ChaCha8Rng,
    /// The error model's per-move draws (repeatability), apart from every other stream.
    moves_rng: ChaCha8Rng,
    /// The camera's stream for [`Grid::exposure`] (centroid noise and turbulence).
    exposure_rng: ChaCha8Rng,
    /// Plate temperature above the layout's reference (K).
    plate_delta_k: f64,
    /// Frames delivered on the buses, in order, with their bus and time (for recording).
    /// Recording is on while this is `Some`: set it before the first input.
    pub frame_log: Option<Vec<(Ticks, usize, CanFrame)>>,
    /// Every input while recording is on ([`Grid::frame_log`] is `Some`): client bytes
    /// and applied faults with their times. Off, nothing is kept: a grid that serves for
    /// hours (`fps sim`, `fps soak`) would otherwise hold every byte it was ever sent.
    pub input_log: Vec<Input>,
    /// Every waveform motion an FPU started, as it executes it (for auditing that only
    /// verified motions ran; `None`: not kept).
    pub motion_log: Option<Vec<MotionStart>>,
    /// When a frame an injected corruption fault altered (undetected: a real bus's CRC
    /// would have caught it) reached which FPU, kept with the motion log.
    pub corrupted_to: Option<Vec<(Ticks, usize)>>,
    scheduled: Vec<Fault>,
    /// Scheduled faults below this index were cancelled ([`Grid::cancel_pending_faults`]).
    cancelled_faults: usize,
    on_reply: Vec<(u8, Ticks, Fault)>,
    frame_loss: Vec<(f64, f64)>,
    /// Every fault applied so far, with when, in order — scheduled, reply-triggered and
    /// from outside alike (a live view lists them; faults are few, so this stays small).
    pub faults_applied: Vec<(Ticks, Fault)>,
    /// Frames dropped or corrupted by injected faults.
    pub frames_lost: u64,
    /// Frames corrupted by injected faults.
    pub frames_corrupted: u64,
    /// Gateways whose client connection a fault dropped (the TCP server closes them).
    pub disconnects: Vec<usize>,
    /// Where every frame on every bus goes as it is received (pcapng, candump), if
    /// anywhere.
    pub capture: Option<Box<dyn FrameSink>>,
    /// The client streams, unstuffed for a capture that wants the TCP messages.
    capture_stream_tap: StreamTap,
}

/// A waveform motion as an FPU started executing it.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionStart {
    /// When.
    pub at: Ticks,
    /// When it stopped, finished or not (`None`: still moving, or power was lost).
    pub end: Option<Ticks>,
    /// Driver FPU id.
    pub fpu: usize,
    /// The firmware's step counts at the start.
    pub counts: [i32; 2],
    /// The segments in the order they execute (a reversed waveform negated and backwards).
    pub segments: Vec<[i32; 2]>,
}

/// An input to the grid from outside, as recorded: everything a replay needs besides the
/// layout and the configuration (which holds the seed).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Input {
    /// Bytes from a client.
    Client {
        /// When.
        at: Ticks,
        /// Gateway.
        gateway: usize,
        /// The bytes.
        bytes: Vec<u8>,
    },
    /// A fault applied from outside.
    Fault {
        /// When.
        at: Ticks,
        /// What.
        fault: Fault,
    },
    /// Every pending fault dropped ([`Grid::cancel_pending_faults`]).
    CancelFaults {
        /// When.
        at: Ticks,
    },
    /// A fault scheduled from outside.
    Schedule {
        /// When it was scheduled.
        at: Ticks,
        /// When it fires.
        trigger: Trigger,
        /// What.
        fault: Fault,
    },
}

/// A run as recorded: its inputs in order and its end.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Recording {
    /// The inputs.
    pub inputs: Vec<Input>,
    /// Virtual time the run reached.
    pub end: Ticks,
}

/// Longest virtual time a recording may reach (ticks): a day. No run lasts that long,
/// and replaying idle time costs wall time (about 10 s for a virtual day), so a time
/// beyond it (2^63 from a damaged or hostile file) is refused instead of run for ever.
pub const MAX_RECORDING_TICKS: Ticks = 24 * 3600 * 1000 * fpu_firmware::board::TICKS_PER_MS;

impl Input {
    /// When it came.
    pub fn at(&self) -> Ticks {
        match self {
            Input::Client { at, .. }
            | Input::Fault { at, .. }
            | Input::CancelFaults { at }
            | Input::Schedule { at, .. } => *at,
        }
    }
}

impl Recording {
    /// Whether this recording can be replayed on `grid`: inputs in time order, none after
    /// the end, the end within [`MAX_RECORDING_TICKS`], every gateway a client input names
    /// one the grid has, every fault one that can happen on it. The error names the input
    /// (0-based, in `inputs`) and what is wrong.
    pub fn check(&self, grid: &crate::ScriptGrid) -> Result<(), String> {
        if self.end > MAX_RECORDING_TICKS {
            return Err(format!(
                "`end` {} ticks is beyond a day of virtual time ({MAX_RECORDING_TICKS} ticks of 100 ns)",
                self.end
            ));
        }
        let mut last = 0;
        for (k, input) in self.inputs.iter().enumerate() {
            let bad = |why: String| Err(format!("input {k}: {why}"));
            let at = input.at();
            if at < last {
                return bad(format!(
                    "`at` {at} is before the input ahead of it ({last}): inputs are in time order"
                ));
            }
            if at > self.end {
                return bad(format!(
                    "`at` {at} is after the recording's `end` {}",
                    self.end
                ));
            }
            last = at;
            match input {
                Input::Client { gateway, .. } if *gateway >= grid.gateways => {
                    return bad(format!(
                        "gateway {gateway} does not exist (the grid has gateways 0..{})",
                        grid.gateways
                    ));
                }
                Input::Fault { fault, .. } | Input::Schedule { fault, .. } => {
                    if let Err(e) = grid.check(fault) {
                        return bad(format!("fault {fault:?}: {e}"));
                    }
                }
                _ => {}
            }
        }
        Ok(())
    }
}

/// The parts every backend shares: powered FPU nodes at their CAN addresses, and the
/// physical world.
pub struct Parts {
    /// Every FPU by driver id.
    pub nodes: Vec<Node>,
    /// The physical world.
    pub world: World,
    /// Gateways needed.
    pub gateways: usize,
}

impl Parts {
    /// Builds and powers up the nodes of `layout`.
    pub fn build(layout: &Layout, config: &GridConfig) -> Result<Parts, GridError> {
        let n = layout.units.len();
        if CanAddress::of(n.saturating_sub(1)).is_none() {
            return Err(GridError::TooManyFpus(n));
        }
        // The world judges contact on zone (i)'s exact union, not the planners' merged zone.
        let zones = ZoneSet::from_params(&layout.params)
            .map_err(|e| GridError::Zones(e.to_string()))?
            .exact();
        let neighbours = Neighbours::of(layout);
        let voltages = voltage::assign(layout, &neighbours)
            .map_err(|e| GridError::Voltages(format!("{e:?}")))?;
        let nodes = (0..n)
            .map(|i| {
                let addr = CanAddress::of(i).expect("checked above");
                let mut node = Node {
                    index: i,
                    layout_id: layout.units[i].id,
                    gateway: addr.gateway as usize,
                    bus: addr.bus as usize,
                    can_id: NodeId::new(addr.can_id).expect("1..=76"),
                    firmware: None,
                    config: config.firmware,
                    physical: Physical::at(config.start, &config.switches)
                        .with_errors(config.errors.fpu(config.seed, i)),
                    serial: serial_for(i),
                };
                node.power_on(0, &config.switches);
                node
            })
            .collect();
        Ok(Parts {
            nodes,
            world: World::new(layout, zones, voltages),
            gateways: gateway_count(n, config),
        })
    }
}

/// Gateways a grid of `fpus` FPUs has: the configured count, or more if its FPUs need
/// them (never more than the driver can address).
pub fn gateway_count(fpus: usize, config: &GridConfig) -> usize {
    CanAddress::gateways_for(fpus)
        .max(config.gateways)
        .min(focal_plane::canmap::MAX_GATEWAYS)
}

/// Why a grid could not be built.
#[derive(Debug, Clone, PartialEq)]
pub enum GridError {
    /// More FPUs than 3 gateways × 5 buses × 76 can address.
    TooManyFpus(usize),
    /// The layout's zone parameters are incomplete.
    Zones(String),
    /// No valid 7-voltage assignment.
    Voltages(String),
    /// A recording that cannot be replayed on this grid (see [`Recording::check`]).
    BadRecording(String),
}

impl std::fmt::Display for GridError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            GridError::TooManyFpus(n) => write!(f, "{n} FPUs: at most 1140 fit on 3 gateways"),
            GridError::Zones(e) => write!(f, "avoidance zones: {e}"),
            GridError::Voltages(e) => write!(f, "collision voltages: {e}"),
            GridError::BadRecording(e) => write!(f, "recording: {e}"),
        }
    }
}

impl std::error::Error for GridError {}

impl Grid {
    /// Builds and powers up a grid for `layout`.
    pub fn new(layout: Layout, config: GridConfig) -> Result<Grid, GridError> {
        let Parts {
            nodes,
            world,
            gateways,
        } = Parts::build(&layout, &config)?;
        let mut by_address = vec![[None; 77]; gateways * BUSES_PER_GATEWAY];
        let mut members = vec![Vec::new(); gateways * BUSES_PER_GATEWAY];
        for (i, node) in nodes.iter().enumerate() {
            let global_bus = node.gateway * BUSES_PER_GATEWAY + node.bus;
            by_address[global_bus][node.can_id.get() as usize] = Some(i);
            members[global_bus].push(i);
        }
        let plate_delta_k = config.errors.thermal.delta_k;
        let mut grid = Grid {
            now: 0,
            first_steps: vec![None; nodes.len()],
            first_steps_wall: vec![None; nodes.len()],
            nodes,
            buses: vec![CanBus::default(); gateways * BUSES_PER_GATEWAY],
            gateways: (0..gateways)
                .map(|g| Gateway::new(g, config.timing))
                .collect(),
            world,
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            metrology_rng: ChaCha8Rng::seed_from_u64(config.seed ^ 0x6d65_7472_6f6c_6f67),
            moves_rng: ChaCha8Rng::seed_from_u64(config.seed ^ crate::mechanics::MOVES_SALT),
            exposure_rng: ChaCha8Rng::seed_from_u64(config.seed ^ crate::mechanics::EXPOSURE_SALT),
            plate_delta_k,
            config,
            layout,
            by_address,
            members,
            events: BinaryHeap::new(),
            order: 0,
            next_tick: 0,
            frame_log: None,
            motion_log: None,
            corrupted_to: None,
            input_log: Vec::new(),
            scheduled: Vec::new(),
            cancelled_faults: 0,
            on_reply: Vec::new(),
            frame_loss: vec![(0.0, 0.0); gateways * BUSES_PER_GATEWAY],
            faults_applied: Vec::new(),
            frames_lost: 0,
            frames_corrupted: 0,
            disconnects: Vec::new(),
            capture: None,
            capture_stream_tap: StreamTap::default(),
        };
        if plate_delta_k != 0.0 {
            grid.set_plate_temperature(plate_delta_k);
        }
        Ok(grid)
    }

    fn schedule(&mut self, at: Ticks, e: Event) {
        self.order += 1;
        self.events.push(Reverse((at, self.order, e)));
    }

    fn act(&mut self, gateway: usize, actions: Vec<Action>) {
        for a in actions {
            match a {
                Action::Transmit { at, bus, frame } => self.schedule(
                    at,
                    Event::Ready {
                        bus: gateway * BUSES_PER_GATEWAY + bus,
                        frame: CanFrameKey::of(&frame),
                    },
                ),
                Action::Trigger { at, slot } => self.schedule(at, Event::Trigger { slot }),
            }
        }
    }

    /// Bytes from the client of gateway `g` (its TCP stream), arriving now.
    pub fn client_send(&mut self, g: usize, bytes: &[u8]) {
        if self.recording_on() {
            self.input_log.push(Input::Client {
                at: self.now,
                gateway: g,
                bytes: bytes.to_vec(),
            });
        }
        self.capture_stream(g, bytes, true);
        let rng = &mut self.rng;
        let actions = self.gateways[g].from_client(self.now, bytes, |max| jitter(rng, max));
        self.act(g, actions);
    }

    /// Bytes gateway `g` has sent to its client so far and not yet taken.
    pub fn client_take(&mut self, g: usize) -> Vec<u8> {
        let bytes = self.gateways[g].take_client_bytes();
        self.capture_stream(g, &bytes, false);
        bytes
    }

    /// Hands the messages of gateway `g`'s client stream to a capture that wants them.
    fn capture_stream(&mut self, g: usize, bytes: &[u8], to_gateway: bool) {
        if let Some(sink) = self.capture.as_mut() {
            self.capture_stream_tap
                .feed(sink.as_mut(), self.now, g, bytes, to_gateway);
        }
    }

    /// Runs the simulation until `t` (inclusive).
    pub fn run_until(&mut self, t: Ticks) {
        let mut outgoing = Vec::new();
        loop {
            let t_event = self.events.peek().map(|Reverse((at, _, _))| *at);
            let t_bus = self.buses.iter().filter_map(CanBus::next_event).min();
            let next = [t_event, t_bus, Some(self.next_tick)]
                .into_iter()
                .flatten()
                .min()
                .expect("tick");
            if next > t {
                break;
            }
            self.now = next;
            if t_event == Some(next) {
                let Reverse((_, _, e)) = self.events.pop().expect("peeked");
                self.handle(e, &mut outgoing);
                continue;
            }
            if t_bus == Some(next) {
                for b in 0..self.buses.len() {
                    if let Some((done, frame, from)) = self.buses[b].start(next) {
                        let from = match from {
                            Sender::Gateway => SenderKey::Gateway,
                            Sender::Node(i) => SenderKey::Node(i),
                        };
                        self.schedule(
                            done,
                            Event::Delivered {
                                bus: b,
                                frame: CanFrameKey::of(&frame),
                                from,
                            },
                        );
                    }
                }
                continue;
            }
            self.tick(&mut outgoing);
        }
        self.now = t;
    }

    /// Runs for `dt` more ticks.
    pub fn advance(&mut self, dt: Ticks) {
        self.run_until(self.now + dt);
    }

    fn handle(&mut self, e: Event, outgoing: &mut Vec<CanFrame>) {
        match e {
            Event::Ready { bus, frame } => {
                self.buses[bus].enqueue(self.now, frame.frame(), Sender::Gateway)
            }
            Event::Trigger { slot } => {
                for g in 0..self.gateways.len() {
                    if g > 0 && self.config.broken_line[g] {
                        continue;
                    }
                    let delay = if g == 0 {
                        0
                    } else {
                        self.config.timing.line_delay + self.config.extra_line_delay[g]
                    };
                    let rng = &mut self.rng;
                    let actions =
                        self.gateways[g].on_trigger(self.now + delay, slot, |max| jitter(rng, max));
                    self.act(g, actions);
                }
            }
            Event::Fault { index } => {
                if index >= self.cancelled_faults {
                    let fault = self.scheduled[index].clone();
                    self.apply_now(fault);
                }
            }
            Event::Delivered { bus, frame, from } => {
                let mut frame = frame.frame();
                let (loss, corruption) = self.frame_loss[bus];
                let direction = match from {
                    SenderKey::Gateway => Direction::FromGateway,
                    SenderKey::Node(_) => Direction::FromFpu,
                };
                let mut fate = Fate::Delivered;
                if loss > 0.0 && self.rng.random::<f64>() < loss {
                    self.frames_lost += 1;
                    fate = Fate::Lost;
                } else if corruption > 0.0
                    && self.rng.random::<f64>() < corruption
                    && !frame.payload().is_empty()
                {
                    let mut data = frame.payload().to_vec();
                    let bit = self.rng.random_range(0..data.len() * 8);
                    data[bit / 8] ^= 1 << (bit % 8);
                    fate = Fate::Corrupted { sent: frame, bit };
                    frame = CanFrame::from_parts(frame.raw_id(), &data).expect("same length");
                    self.frames_corrupted += 1;
                }
                if let Some(sink) = self.capture.as_mut() {
                    sink.frame(&Captured {
                        at: self.now,
                        bus,
                        frame,
                        from: direction,
                        fate,
                    });
                }
                if fate == Fate::Lost {
                    return;
                }
                if let SenderKey::Node(_) = from {
                    let code = frame.payload().get(1).map(|c| c & 0x1F);
                    if let Some(k) = self.on_reply.iter().position(|(c, _, _)| Some(*c) == code) {
                        let (_, delay, fault) = self.on_reply.remove(k);
                        if delay == 0 {
                            self.apply_now(fault);
                        } else {
                            self.scheduled.push(fault);
                            let index = self.scheduled.len() - 1;
                            self.schedule(self.now + delay, Event::Fault { index });
                        }
                    }
                }
                if let Some(log) = self.frame_log.as_mut() {
                    log.push((self.now, bus, frame));
                }
                match from {
                    SenderKey::Node(_) => {
                        let g = bus / BUSES_PER_GATEWAY;
                        self.gateways[g].from_bus(bus % BUSES_PER_GATEWAY, &frame);
                    }
                    SenderKey::Gateway => {
                        let node_id = (frame.raw_id() & 0x7F) as usize;
                        let targets: Vec<usize> = if node_id == 0 {
                            self.members[bus].clone()
                        } else {
                            self.by_address[bus]
                                .get(node_id)
                                .copied()
                                .flatten()
                                .into_iter()
                                .collect()
                        };
                        for i in targets {
                            if let (Fate::Corrupted { .. }, Some(log)) =
                                (fate, self.corrupted_to.as_mut())
                            {
                                log.push((self.now, i));
                            }
                            let was_moving = self.nodes[i].moving();
                            self.nodes[i].receive(&frame);
                            self.poll_node(i, outgoing);
                            if !was_moving && self.nodes[i].moving() {
                                self.first_steps[i] = self.nodes[i].next_step();
                                self.first_steps_wall[i] = Some(std::time::Instant::now());
                            }
                        }
                    }
                }
            }
        }
    }

    fn poll_node(&mut self, i: usize, outgoing: &mut Vec<CanFrame>) {
        outgoing.clear();
        let node = &mut self.nodes[i];
        let was_moving = node.moving();
        let jumps = node.physical.jumps;
        node.poll(self.now, &self.config.switches, outgoing);
        if node.physical.unsettled() && node.next_step().is_none() {
            // The motion ended: the arms come to rest with their random error.
            node.physical.settle(&mut self.moves_rng);
        }
        if node.physical.jumps != jumps {
            // Moved beyond what the speed bound covers: the world looks again.
            self.world.invalidate(i);
        }
        let node = &mut self.nodes[i];
        if let Some(log) = self.motion_log.as_mut()
            && was_moving != node.moving()
        {
            match node.firmware.as_ref().filter(|_| !was_moving) {
                Some(fw) => {
                    let table = fw.waveform();
                    log.push(MotionStart {
                        at: self.now,
                        end: None,
                        fpu: i,
                        counts: fw.counts(),
                        segments: (0..table.len())
                            .map(|k| table.executed_segment(k))
                            .collect(),
                    });
                }
                None => {
                    if let Some(m) = log.iter_mut().rev().find(|m| m.fpu == i) {
                        m.end = Some(self.now);
                    }
                }
            }
        }
        let bus = node.gateway * BUSES_PER_GATEWAY + node.bus;
        for f in outgoing.drain(..) {
            self.buses[bus].enqueue(self.now, f, Sender::Node(i));
        }
    }

    fn tick(&mut self, outgoing: &mut Vec<CanFrame>) {
        for i in 0..self.nodes.len() {
            if self.nodes[i].busy() {
                self.poll_node(i, outgoing);
            }
        }
        self.world.update(self.now, &mut self.nodes);
        // A collision input that just rose reaches the firmware now, not a tick later.
        for i in 0..self.nodes.len() {
            if self.nodes[i].physical.collision_input {
                self.poll_node(i, outgoing);
            }
        }
        self.next_tick = self.now + self.config.world_tick;
    }

    /// Cuts power to FPU `i` (RAM lost, arms stay).
    pub fn power_off(&mut self, i: usize) {
        self.apply(Fault::PowerOff(Scope::Fpu(i)));
    }

    /// Restores power to FPU `i`.
    pub fn power_on(&mut self, i: usize) {
        self.apply(Fault::PowerOn(Scope::Fpu(i)));
    }

    /// Drops every fault scheduled and not yet applied, timed or waiting for a reply:
    /// the end of a fault script (a test's last phase runs without new faults).
    pub fn cancel_pending_faults(&mut self) {
        self.input_log.push(Input::CancelFaults { at: self.now });
        self.on_reply.clear();
        self.cancelled_faults = self.scheduled.len();
    }

    /// Schedules a fault.
    pub fn schedule_fault(&mut self, trigger: Trigger, fault: Fault) {
        if self.recording_on() {
            self.input_log.push(Input::Schedule {
                at: self.now,
                trigger,
                fault: fault.clone(),
            });
        }
        match trigger {
            Trigger::At(t) => {
                self.scheduled.push(fault);
                let index = self.scheduled.len() - 1;
                self.schedule(t.max(self.now), Event::Fault { index });
            }
            Trigger::OnReplyCode(code) => self.on_reply.push((code, 0, fault)),
            Trigger::AfterReplyCode { code, delay } => self.on_reply.push((code, delay, fault)),
        }
    }

    /// Whether inputs are being recorded ([`Grid::frame_log`] is on).
    fn recording_on(&self) -> bool {
        self.frame_log.is_some()
    }

    /// What this run received from outside since recording was turned on (with
    /// [`Grid::frame_log`]; nothing if it never was).
    pub fn recording(&self) -> Recording {
        Recording {
            inputs: self.input_log.clone(),
            end: self.now,
        }
    }

    /// Re-runs a recording on a fresh grid with frame logging on; with the same layout and
    /// configuration (seed included) it delivers exactly the same frames at the same times.
    pub fn replay(
        layout: Layout,
        config: GridConfig,
        recording: &Recording,
    ) -> Result<Grid, GridError> {
        let script = crate::ScriptGrid::of(&layout, gateway_count(layout.units.len(), &config));
        recording.check(&script).map_err(GridError::BadRecording)?;
        let mut g = Grid::new(layout, config)?;
        g.frame_log = Some(Vec::new());
        for input in &recording.inputs {
            match input {
                Input::Client { at, gateway, bytes } => {
                    g.run_until(*at);
                    g.client_send(*gateway, bytes);
                }
                Input::Fault { at, fault } => {
                    g.run_until(*at);
                    g.apply(fault.clone());
                }
                Input::Schedule { at, trigger, fault } => {
                    g.run_until(*at);
                    g.schedule_fault(*trigger, fault.clone());
                }
                Input::CancelFaults { at } => {
                    g.run_until(*at);
                    g.cancel_pending_faults();
                }
            }
        }
        g.run_until(recording.end);
        Ok(g)
    }

    /// Applies a fault now (from outside: it is recorded).
    pub fn apply(&mut self, fault: Fault) {
        if self.recording_on() {
            self.input_log.push(Input::Fault {
                at: self.now,
                fault: fault.clone(),
            });
        }
        self.apply_now(fault);
    }

    fn apply_now(&mut self, fault: Fault) {
        self.faults_applied.push((self.now, fault.clone()));
        match fault {
            Fault::FrameLoss { bus, probability } | Fault::FrameCorruption { bus, probability }
                if bus >= self.frame_loss.len() =>
            {
                let _ = probability;
                tracing::warn!(bus, "fault names a bus this grid does not have; ignored");
            }
            Fault::FrameLoss { bus, probability } => self.frame_loss[bus].0 = probability,
            Fault::FrameCorruption { bus, probability } => self.frame_loss[bus].1 = probability,
            other => {
                let plant = Plant {
                    now: self.now,
                    nodes: &mut self.nodes,
                    world: &mut self.world,
                    gateways: &mut self.gateways,
                    config: &mut self.config,
                    disconnects: &mut self.disconnects,
                };
                plant.apply(other);
                // Arms a power cut stopped come to rest there.
                for (i, n) in self.nodes.iter_mut().enumerate() {
                    if n.firmware.is_none() && n.physical.unsettled() {
                        n.physical.settle(&mut self.moves_rng);
                        self.world.invalidate(i);
                    }
                }
                // A motion a fault ended (a power cut) ends in the log too.
                if let Some(log) = self.motion_log.as_mut() {
                    for m in log.iter_mut().filter(|m| m.end.is_none()) {
                        if !self.nodes[m.fpu].moving() {
                            m.end = Some(self.now);
                        }
                    }
                }
            }
        }
    }

    /// What the metrology camera measures: every fibre's focal-plane position, with
    /// seeded Gaussian noise of `sigma_mm` (the MOONS repeatability is ~0.012 mm).
    pub fn metrology(&mut self, sigma_mm: f64) -> Vec<focal_plane::Point> {
        self.metrology_targets(sigma_mm)
            .into_iter()
            .map(|m| m[0])
            .collect()
    }

    /// Both metrology points of every FPU — the fibre and the target on its beta arm —
    /// each with seeded Gaussian noise of `sigma_mm`: enough for both arm angles.
    pub fn metrology_targets(&mut self, sigma_mm: f64) -> Vec<[focal_plane::Point; 2]> {
        let mut out = Vec::with_capacity(self.nodes.len());
        for (i, n) in self.nodes.iter().enumerate() {
            let arms = self.world.arms()[i];
            let a = n.physical.angles();
            let mut noisy = |p: focal_plane::Point| {
                // Box–Muller from two uniform draws.
                let (u1, u2): (f64, f64) = (
                    self.metrology_rng.random::<f64>().max(f64::MIN_POSITIVE),
                    self.metrology_rng.random(),
                );
                let r = sigma_mm * (-2.0 * u1.ln()).sqrt();
                let t = std::f64::consts::TAU * u2;
                focal_plane::Point::new(p.x + r * t.cos(), p.y + r * t.sin())
            };
            out.push([noisy(arms.fibre(a)), noisy(arms.metrology_target(a))]);
        }
        out
    }
}

impl Grid {
    /// Sets the focal plate's temperature, in kelvin above the layout's reference: the
    /// true FPU centres (the world's contact geometry and what the camera sees) scale
    /// about the plate centre by `1 + α·ΔT`, α the error model's
    /// [`crate::mechanics::Thermal::expansion_per_k`] (0 by default: nothing moves).
    pub fn set_plate_temperature(&mut self, delta_k: f64) {
        self.plate_delta_k = delta_k;
        let arms = self.true_arms();
        self.world.set_arms(arms);
    }

    /// The plate temperature above the reference (K).
    pub fn plate_temperature(&self) -> f64 {
        self.plate_delta_k
    }

    /// The FPUs' geometry as the plate truly holds it now (thermal expansion applied).
    fn true_arms(&self) -> Vec<focal_plane::kinematics::Arms> {
        self.layout
            .units
            .iter()
            .map(|u| {
                let centre = self
                    .config
                    .errors
                    .thermal_position(u.centre, self.plate_delta_k);
                focal_plane::kinematics::Arms::new(&self.layout.params, centre, u.orientation)
            })
            .collect()
    }

    /// Every FPU's true centre now (thermal expansion applied).
    pub fn true_centres(&self) -> Vec<focal_plane::Point> {
        self.world.arms().iter().map(|a| a.centre).collect()
    }

    /// Every fibre where it truly is (no camera error): what accuracy is measured against.
    pub fn true_fibre_positions(&self) -> Vec<focal_plane::Point> {
        self.true_targets().into_iter().map(|m| m[0]).collect()
    }

    /// Every FPU's fibre and beta-arm metrology target where they truly are.
    pub fn true_targets(&self) -> Vec<[focal_plane::Point; 2]> {
        self.nodes
            .iter()
            .zip(self.world.arms())
            .map(|(n, arms)| {
                let a = n.physical.angles();
                [arms.fibre(a), arms.metrology_target(a)]
            })
            .collect()
    }

    /// One exposure of the error model's camera: both metrology points of every FPU, each
    /// displaced by this exposure's turbulence field and its own centroid noise (from the
    /// camera's exposure stream: measuring changes nothing the grid does). With the
    /// default model it is the truth.
    pub fn exposure(&mut self) -> Vec<[focal_plane::Point; 2]> {
        let camera = &self.config.errors.camera;
        let truth = self.true_targets();
        let turbulence = (camera.turbulence_mm != 0.0)
            .then(|| crate::mechanics::Turbulence::draw(camera, &mut self.exposure_rng));
        let sigma = camera.centroid_sigma_mm;
        let rng = &mut self.exposure_rng;
        let mut seen = |p: focal_plane::Point| {
            let mut q = p;
            if let Some(t) = &turbulence {
                let d = t.at(p);
                q = focal_plane::Point::new(q.x + d.x, q.y + d.y);
            }
            if sigma != 0.0 {
                q = focal_plane::Point::new(
                    q.x + sigma * crate::mechanics::gauss(rng),
                    q.y + sigma * crate::mechanics::gauss(rng),
                );
            }
            q
        };
        truth.into_iter().map(|[f, t]| [seen(f), seen(t)]).collect()
    }
}

fn jitter(rng: &mut ChaCha8Rng, max: Ticks) -> Ticks {
    if max == 0 {
        0
    } else {
        rng.random_range(0..max)
    }
}

/// Serial numbers of ≤ 6 characters, unique per FPU: "S" and the driver id.
pub fn serial_for(i: usize) -> [u8; 6] {
    let text = format!("S{i:05}");
    let mut s = [0u8; 6];
    s.copy_from_slice(&text.as_bytes()[..6]);
    s
}
