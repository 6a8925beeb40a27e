//! The FPU state machine: commands in, replies and messages out, motion in between.

mod activity;
mod commands;
mod registers;

use heapless::Deque;

use crate::board::{Arm, Board, Switches, Ticks};
use crate::config::FirmwareConfig;
use crate::datum::DatumRun;
use crate::motion::{MotionRun, Timing};
use crate::waveform::WaveformTable;
use crate::wire::{
    CanFrame, ErrorCode, FpuState, Identifier, MessageCode, NodeId, Priority, Reply, ReplyBody,
    StatusWord, WaveformError,
};

/// Frames the receive buffer holds between polls; one more is a CAN overflow (0xF).
pub const RX_DEPTH: usize = 8;
/// Frames waiting for the bus; the firmware never has more than a few replies in flight.
pub const TX_DEPTH: usize = 8;

/// What the motors are doing.
#[derive(Debug, Clone)]
enum Activity {
    Idle,
    Moving(MotionRun),
    Datum(DatumRun),
    /// A FREE_BETA_COLLISION / FREE_ALPHA_LIMIT_BREACH move.
    Freeing(activity::FreeMove),
    /// RESET_FPU accepted; the reply goes out when the reset completes.
    Resetting {
        seq: u8,
        until: Ticks,
    },
}

/// One FPU's firmware: all of its RAM state.
///
/// Drive it with [`Firmware::receive`] (from the CAN interrupt), [`Firmware::poll`]
/// (from the main loop, or whenever a simulator advances time) and
/// [`Firmware::transmit`] (to feed the CAN controller). Power loss is dropping the value:
/// nothing but the board's non-volatile serial number survives.
#[derive(Clone)]
pub struct Firmware {
    config: FirmwareConfig,
    can_id: NodeId,
    state: FpuState,
    counts: [i32; 2],
    last_clockwise: [bool; 2],
    referenced: bool,
    collided: bool,
    limit_breach: bool,
    collision_protection: bool,
    limit_protection: bool,
    waveform: WaveformTable,
    waveform_error: WaveformError,
    ustep_level: u8,
    ticks_per_segment: u32,
    min_steps: u16,
    max_steps: u16,
    serial: [u8; 6],
    activity: Activity,
    switches: Switches,
    collision_input: bool,
    rx: Deque<CanFrame, RX_DEPTH>,
    tx: Deque<CanFrame, TX_DEPTH>,
    overflow: Option<ErrorCode>,
    /// An abort stopped this operation; its FINISHED message follows the ABORT reply.
    aborted: Option<(u8, MessageCode)>,
    overflow_count: u8,
    malformed_count: u8,
    tx_dropped: u16,
}

impl Firmware {
    /// Power-on: RAM state from scratch, serial number from the board's storage.
    pub fn boot<B: Board>(can_id: NodeId, config: FirmwareConfig, board: &mut B) -> Firmware {
        board.set_motor_power(true);
        Firmware {
            config,
            can_id,
            state: FpuState::Uninitialized,
            counts: [0, 0],
            last_clockwise: [false, false],
            referenced: false,
            collided: false,
            limit_breach: false,
            collision_protection: true,
            limit_protection: true,
            waveform: WaveformTable::default(),
            waveform_error: WaveformError::Undefined,
            ustep_level: 1,
            ticks_per_segment: config.ticks_per_segment,
            min_steps: config.min_steps_per_segment,
            max_steps: config.max_steps_per_segment,
            serial: board.load_serial(),
            activity: Activity::Idle,
            switches: board.switches(),
            collision_input: board.collision_sense(),
            rx: Deque::new(),
            tx: Deque::new(),
            overflow: None,
            aborted: None,
            overflow_count: 0,
            malformed_count: 0,
            tx_dropped: 0,
        }
    }

    /// Queues a received frame (the CAN receive interrupt). A full queue is a firmware
    /// CAN buffer overflow, reported by the next poll.
    pub fn receive<F: embedded_can::Frame>(&mut self, frame: &F) {
        let Ok(frame) = CanFrame::from_frame(frame) else {
            self.malformed_count = self.malformed_count.saturating_add(1);
            return;
        };
        if self.rx.push_back(frame).is_err() {
            self.note_overflow(ErrorCode::CanOverflowSw);
        }
    }

    /// Records an overflow of the CAN controller's own buffer (code 0xE).
    pub fn note_hardware_overflow(&mut self) {
        self.note_overflow(ErrorCode::CanOverflowHw);
    }

    fn note_overflow(&mut self, code: ErrorCode) {
        self.overflow_count = self.overflow_count.saturating_add(1);
        self.overflow.get_or_insert(code);
    }

    /// Next frame for the bus.
    pub fn transmit(&mut self) -> Option<CanFrame> {
        self.tx.pop_front()
    }

    /// Runs the firmware up to the board's current time: handles received frames, emits
    /// due steps, watches the protection inputs and sends messages.
    pub fn poll<B: Board>(&mut self, board: &mut B) {
        self.switches = board.switches();
        if let Activity::Resetting { seq, until } = self.activity {
            // The processor is restarting: nothing is received or acted on.
            self.rx.clear();
            if board.now() < until {
                return;
            }
            self.finish_reset(board, seq);
        }
        while let Some(frame) = self.rx.pop_front() {
            self.dispatch(board, &frame);
            if matches!(self.activity, Activity::Resetting { .. }) {
                self.rx.clear();
                return;
            }
        }
        if let Some(code) = self.overflow.take() {
            self.report_overflow(code);
        }
        self.advance_activity(board);
        self.watch_inputs_at_rest(board);
    }

    /// When [`Firmware::poll`] next has something to do, for a discrete-event scheduler;
    /// `None` while idle (only a frame or an input change can wake it then).
    pub fn next_wakeup(&self) -> Option<Ticks> {
        let timing = self.timing();
        match &self.activity {
            _ if !self.rx.is_empty() || self.overflow.is_some() => Some(0),
            Activity::Idle => None,
            Activity::Moving(run) => Some(run.next_event(&self.waveform, &timing)),
            Activity::Datum(run) => Some(run.next_event()),
            Activity::Freeing(free) => Some(free.next_step),
            Activity::Resetting { until, .. } => Some(*until),
        }
    }

    /// The state this FPU reports.
    pub fn state(&self) -> FpuState {
        self.state
    }

    /// The step counters (alpha, beta), unsaturated.
    pub fn counts(&self) -> [i32; 2] {
        self.counts
    }

    /// The status word this FPU reports.
    pub fn status(&self) -> StatusWord {
        let mut s = StatusWord::default();
        s.set_alpha_switch(self.switches.alpha);
        s.set_beta_switch(self.switches.beta);
        s.set_collision(self.collided);
        s.set_alpha_limit(self.limit_breach);
        s.set_locked(self.state == FpuState::Locked);
        s.set_alpha_clockwise(self.last_clockwise[0]);
        s.set_beta_clockwise(self.last_clockwise[1]);
        s.set_referenced(self.referenced);
        s.set_waveform_valid(self.waveform.valid());
        s.set_waveform_ready(self.waveform.ready());
        s.set_waveform_reversed(self.waveform.reversed());
        s
    }

    /// The CAN id this FPU answers to.
    pub fn can_id(&self) -> NodeId {
        self.can_id
    }

    /// The serial number in RAM.
    pub fn serial(&self) -> [u8; 6] {
        self.serial
    }

    /// The waveform table.
    pub fn waveform(&self) -> &WaveformTable {
        &self.waveform
    }

    /// Frames lost because nobody drained [`Firmware::transmit`].
    pub fn tx_dropped(&self) -> u16 {
        self.tx_dropped
    }

    /// Whether the motors are being driven (motion, datum search or free move).
    pub fn is_busy(&self) -> bool {
        !matches!(self.activity, Activity::Idle)
    }

    fn timing(&self) -> Timing {
        Timing {
            ticks_per_segment: self.ticks_per_segment,
            min_steps: self.min_steps,
            ustep_level: self.ustep_level,
            max_pulse_rate_hz: self.config.max_pulse_rate_hz,
        }
    }

    fn step<B: Board>(&mut self, board: &mut B, arm: Arm, steps: i32) {
        if steps == 0 {
            return;
        }
        board.step(arm, steps);
        let i = arm.index();
        self.counts[i] = self.counts[i].saturating_add(steps);
        self.last_clockwise[i] = steps < 0;
    }

    fn send(&mut self, priority: Priority, reply: Reply) {
        let id = Identifier {
            priority,
            node: self.can_id,
        };
        let frame = CanFrame::new_protocol(id, &reply.emit());
        match frame {
            Some(f) if self.tx.push_back(f).is_ok() => {}
            _ => self.tx_dropped = self.tx_dropped.saturating_add(1),
        }
    }

    fn standard_body(&self, error: ErrorCode) -> ReplyBody {
        ReplyBody::Standard {
            state: self.state,
            error,
            alpha: self.counts[0],
            beta: self.counts[1],
        }
    }

    /// A reply with the standard body (state, error, counts).
    fn reply(&mut self, seq: u8, code: u8, error: ErrorCode) {
        self.reply_body(seq, code, self.standard_body(error));
    }

    /// A reply with a code-specific body.
    fn reply_body(&mut self, seq: u8, code: u8, body: ReplyBody) {
        let reply = Reply {
            seq,
            code,
            status: self.status(),
            body,
        };
        self.send(Priority::RESPONSE, reply);
    }

    /// An asynchronous message with the standard body.
    fn message(&mut self, seq: u8, code: MessageCode, error: ErrorCode) {
        let reply = Reply {
            seq,
            code: code.get(),
            status: self.status(),
            body: self.standard_body(error),
        };
        self.send(
            Priority::new(code.priority()).unwrap_or(Priority::RESPONSE),
            reply,
        );
    }

    fn report_overflow(&mut self, code: ErrorCode) {
        // A segment may have been lost: the table can no longer be trusted.
        if self.state == FpuState::Loading {
            self.waveform.invalidate();
            self.waveform_error = WaveformError::Undefined;
            self.state = FpuState::Resting;
        }
        self.message(0, MessageCode::WarnCanOverflow, code);
    }
}
