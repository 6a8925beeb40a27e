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

/// One bus.
#[derive(Debug, Clone, Default)]
pub struct CanBus {
    queue: Vec<Pending>,
    busy_until: Ticks,
    order: u64,
    /// Counters.
    pub stats: BusStats,
}

impl CanBus {
    /// Queues a frame that is ready to send at `ready_at`.
    pub fn enqueue(&mut self, ready_at: Ticks, frame: CanFrame, from: Sender) {
        self.order += 1;
        self.queue.push(Pending {
            ready_at,
            order: self.order,
            frame,
            from,
        });
        self.stats.max_queue = self.stats.max_queue.max(self.queue.len());
    }

    /// When the bus next has something to do, if anything.
    pub fn next_event(&self) -> Option<Ticks> {
        self.queue
            .iter()
            .map(|p| p.ready_at.max(self.busy_until))
            .min()
    }

    /// If a frame can start at `now`, arbitrates and returns it with the time its last bit
    /// has been received by everyone.
    pub fn start(&mut self, now: Ticks) -> Option<(Ticks, CanFrame, Sender)> {
        if now < self.busy_until {
            return None;
        }
        let winner = self
            .queue
            .iter()
            .enumerate()
            .filter(|(_, p)| p.ready_at <= now)
            .min_by_key(|(_, p)| (p.frame.raw_id(), p.order))
            .map(|(i, _)| i)?;
        let p = self.queue.swap_remove(winner);
        let done = now + frame_ticks(&p.frame);
        self.busy_until = done;
        self.stats.frames += 1;
        self.stats.busy_ticks += done - now;
        Some((done, p.frame, p.from))
    }

    /// Frames waiting.
    pub fn queued(&self) -> usize {
        self.queue.len()
    }
}
