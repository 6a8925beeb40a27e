//! A CAN bus at 1 Mbit/s: frames wait in a queue, the lowest identifier wins arbitration
//! when the bus falls idle, and a frame occupies the bus for its worst-case length.

use fpu_firmware::Ticks;
use fpu_firmware::wire::CanFrame;

/// Ticks (100 ns) per bit at 1 Mbit/s.
pub const TICKS_PER_BIT: Ticks = 10;

/// Bits of a standard data frame with `dlc` bytes, worst-case bit stuffing, plus the
/// 3-bit interframe space: 47 + 8·dlc + ⌊(34 + 8·dlc − 1) / 4⌋ (a 2-byte frame: 76 bits,
/// an 8-byte one: 135).
pub const fn frame_bits(dlc: usize) -> u64 {
    let n = 8 * dlc as u64;
    47 + n + (34 + n - 1) / 4
}

/// How long a frame holds the bus.
pub fn frame_ticks(frame: &CanFrame) -> Ticks {
    frame_bits(frame.payload().len()) * TICKS_PER_BIT
}

/// Who put a frame on the bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Sender {
    /// The gateway.
    Gateway,
    /// The node with this global index.
    Node(usize),
}

#[derive(Debug, Clone)]
struct Pending {
    ready_at: Ticks,
    order: u64,
    frame: CanFrame,
    from: Sender,
}

/// Frames not yet ready, earliest first (then in queueing order).
#[derive(Debug, Clone)]
struct ByReady(Pending);

impl PartialEq for ByReady {
    fn eq(&self, o: &Self) -> bool {
        (self.0.ready_at, self.0.order) == (o.0.ready_at, o.0.order)
    }
}
impl Eq for ByReady {}
impl PartialOrd for ByReady {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for ByReady {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        // Reversed: BinaryHeap is a max-heap.
        (o.0.ready_at, o.0.order).cmp(&(self.0.ready_at, self.0.order))
    }
}

/// Ready frames in arbitration order: lowest identifier first, then queueing order.
#[derive(Debug, Clone)]
struct ByPriority(Pending);

impl PartialEq for ByPriority {
    fn eq(&self, o: &Self) -> bool {
        (self.0.frame.raw_id(), self.0.order) == (o.0.frame.raw_id(), o.0.order)
    }
}
impl Eq for ByPriority {}
impl PartialOrd for ByPriority {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for ByPriority {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        (o.0.frame.raw_id(), o.0.order).cmp(&(self.0.frame.raw_id(), self.0.order))
    }
}

/// Counters of one bus.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BusStats {
    /// Frames transmitted.
    pub frames: u64,
    /// Ticks the bus was busy.
    pub busy_ticks: Ticks,
    /// Largest queue length seen.
    pub max_queue: usize,
}

/// One bus. Frames wait in two heaps — not yet ready by time, ready by arbitration
/// priority — so that a full upload (tens of thousands of queued frames per bus) costs
/// O(log n) per frame.
#[derive(Debug, Clone, Default)]
pub struct CanBus {
    waiting: std::collections::BinaryHeap<ByReady>,
    ready: std::collections::BinaryHeap<ByPriority>,
    busy_until: Ticks,
    order: u64,
    /// Counters.
    pub stats: BusStats,
}

impl CanBus {
    /// Queues a frame that is ready to send at `ready_at`.
    pub fn enqueue(&mut self, ready_at: Ticks, frame: CanFrame, from: Sender) {
        self.order += 1;
        self.waiting.push(ByReady(Pending {
            ready_at,
            order: self.order,
            frame,
            from,
        }));
        self.stats.max_queue = self.stats.max_queue.max(self.queued());
    }

    /// When the bus next has something to do, if anything: the earliest time a queued
    /// frame is ready and the bus is idle.
    pub fn next_event(&self) -> Option<Ticks> {
        if !self.ready.is_empty() {
            // Ready frames became ready no later than the start of the frame on the bus.
            return Some(self.busy_until);
        }
        self.waiting
            .peek()
            .map(|p| p.0.ready_at.max(self.busy_until))
    }

    /// If a frame can start at `now`, arbitrates and returns it with the time its last bit
    /// has been received by everyone.
    pub fn start(&mut self, now: Ticks) -> Option<(Ticks, CanFrame, Sender)> {
        if now < self.busy_until {
            return None;
        }
        while self.waiting.peek().is_some_and(|p| p.0.ready_at <= now) {
            let p = self.waiting.pop().expect("peeked").0;
            self.ready.push(ByPriority(p));
        }
        let p = self.ready.pop()?.0;
        let done = now + frame_ticks(&p.frame);
        self.busy_until = done;
        self.stats.frames += 1;
        self.stats.busy_ticks += done - now;
        Some((done, p.frame, p.from))
    }

    /// Frames waiting.
    pub fn queued(&self) -> usize {
        self.waiting.len() + self.ready.len()
    }
}
