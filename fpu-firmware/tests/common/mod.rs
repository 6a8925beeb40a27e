//! A host "virtual board" and a rig that drives the firmware through it.
#![allow(dead_code)]

use fpu_firmware::wire::{
    CanFrame, Code, ErrorCode, FpuState, Identifier, NodeId, Priority, Reply, Request,
    RequestFrame, SegmentFlags, SegmentWord,
};
use fpu_firmware::{Arm, Board, Firmware, FirmwareConfig, Switches, Ticks};

pub const MS: Ticks = 10_000;

/// A datum switch with hysteresis, in physical steps relative to its datum edge: it turns
/// on below `on_below` and off again at `off_at`, and keeps its state in between. The
/// alpha switch is also the limit switch at the top of the travel (`limit_from`).
#[derive(Clone, Copy, Debug)]
pub struct SwitchModel {
    /// The switch cannot be active below this (the end of its actuator band).
    pub band_from: i64,
    pub on_below: i64,
    pub off_at: i64,
    pub limit_from: Option<i64>,
}

impl SwitchModel {
    fn update(&self, latch: &mut bool, pos: i64) {
        if pos < self.band_from || pos >= self.off_at {
            *latch = false;
        } else if pos < self.on_below {
            *latch = true;
        }
    }

    fn active(&self, latch: bool, pos: i64) -> bool {
        latch || self.limit_from.is_some_and(|l| pos >= l)
    }
}

/// Physical arm positions in steps relative to each datum edge, the switches and the
/// collision input. The firmware's counters start at zero wherever the arms are, so an
/// initial position is a hidden offset.
pub struct VirtualBoard {
    pub now: Ticks,
    pub position: [i64; 2],
    pub powered: bool,
    pub switch_model: [SwitchModel; 2],
    latch: [bool; 2],
    pub collision: bool,
    pub serial: [u8; 6],
    pub image: Vec<u8>,
    /// Steps lost because motor power was off.
    pub lost_steps: i64,
    /// Every step call: (time, arm, steps).
    pub step_log: Vec<(Ticks, Arm, i32)>,
}

impl VirtualBoard {
    /// A board with the arms at `position` (switch latches settled for that position).
    pub fn at(position: [i64; 2]) -> VirtualBoard {
        let mut b = VirtualBoard {
            now: 0,
            position,
            powered: false,
            switch_model: [
                SwitchModel {
                    band_from: -250,
                    on_below: -10,
                    off_at: 0,
                    limit_from: Some(39_300),
                },
                SwitchModel {
                    band_from: -500,
                    on_below: -10,
                    off_at: 0,
                    limit_from: None,
                },
            ],
            latch: [false; 2],
            collision: false,
            serial: *b"S00000",
            image: b"virtual board firmware image".to_vec(),
            lost_steps: 0,
            step_log: Vec::new(),
        };
        for ((model, latch), pos) in b.switch_model.iter().zip(&mut b.latch).zip(position) {
            model.update(latch, pos);
        }
        b
    }
}

impl Default for VirtualBoard {
    fn default() -> Self {
        VirtualBoard::at([0, 0])
    }
}

impl Board for VirtualBoard {
    fn now(&self) -> Ticks {
        self.now
    }
    fn step(&mut self, arm: Arm, steps: i32) {
        self.step_log.push((self.now, arm, steps));
        if !self.powered {
            self.lost_steps += steps.unsigned_abs() as i64;
            return;
        }
        let i = arm.index();
        self.position[i] += steps as i64;
        self.switch_model[i].update(&mut self.latch[i], self.position[i]);
    }
    fn set_motor_power(&mut self, on: bool) {
        self.powered = on;
    }
    fn switches(&self) -> Switches {
        let on = |i: usize| self.switch_model[i].active(self.latch[i], self.position[i]);
        Switches {
            alpha: on(0),
            beta: on(1),
        }
    }
    fn collision_sense(&self) -> bool {
        self.collision
    }
    fn load_serial(&self) -> [u8; 6] {
        self.serial
    }
    fn store_serial(&mut self, serial: [u8; 6]) {
        self.serial = serial;
    }
    fn program_image(&self) -> &[u8] {
        &self.image
    }
}

/// A frame as the driver would send it to CAN id 1.
pub fn request_frame(seq: u8, request: Request) -> CanFrame {
    let code = request.code();
    let id = Identifier {
        priority: Priority::new(code.priority()).unwrap(),
        node: NodeId::new(1).unwrap(),
    };
    CanFrame::new_protocol(id, &RequestFrame { seq, request }.emit()).unwrap()
}

/// One segment of a waveform as the driver encodes it.
pub fn segment(first: bool, last: bool, confirm: bool, alpha: i32, beta: i32) -> Request {
    Request::ConfigMotion {
        flags: SegmentFlags {
            first,
            last,
            confirm,
        },
        alpha: SegmentWord::from_steps(alpha, 62).unwrap(),
        beta: SegmentWord::from_steps(beta, 62).unwrap(),
    }
}

pub struct Rig {
    pub fw: Firmware,
    pub board: VirtualBoard,
    /// Every frame the firmware sent, in order.
    pub sent: Vec<CanFrame>,
    seq: u8,
}

impl Rig {
    pub fn new() -> Rig {
        Rig::with(VirtualBoard::default(), FirmwareConfig::default())
    }

    pub fn with(mut board: VirtualBoard, config: FirmwareConfig) -> Rig {
        let fw = Firmware::boot(NodeId::new(1).unwrap(), config, &mut board);
        Rig {
            fw,
            board,
            sent: Vec::new(),
            seq: 0,
        }
    }

    fn next_seq(&mut self) -> u8 {
        self.seq = if self.seq == 255 { 1 } else { self.seq + 1 };
        self.seq
    }

    /// Delivers a raw frame, polls once, returns what the firmware sent.
    pub fn deliver(&mut self, frame: &CanFrame) -> Vec<Reply> {
        self.fw.receive(frame);
        self.poll()
    }

    pub fn poll(&mut self) -> Vec<Reply> {
        self.fw.poll(&mut self.board);
        let mut out = Vec::new();
        while let Some(f) = self.fw.transmit() {
            self.sent.push(f);
            out.push(Reply::parse(f.payload()).expect("firmware sent an unparsable frame"));
        }
        out
    }

    /// Sends a request with the next sequence number and polls once.
    pub fn send(&mut self, request: Request) -> Vec<Reply> {
        let seq = self.next_seq();
        self.deliver(&request_frame(seq, request))
    }

    /// Sends a request and returns its reply, advancing time (1 ms polls, up to 2 s) for
    /// commands that answer when they complete. Other frames are returned as well.
    pub fn command(&mut self, request: Request) -> (Reply, Vec<Reply>) {
        let code = request.code().get();
        let mut all = self.send(request);
        for _ in 0..2000 {
            if let Some(i) = all.iter().position(|r| r.code == code) {
                let r = all.remove(i);
                return (r, all);
            }
            all.extend(self.advance(MS));
        }
        panic!("no reply to {request:?}; got {all:?}");
    }

    /// Advances time by `dt` in one step and polls.
    pub fn advance(&mut self, dt: Ticks) -> Vec<Reply> {
        self.board.now += dt;
        self.poll()
    }

    /// Advances time in `step` increments for `total`, collecting everything sent.
    pub fn run_for(&mut self, total: Ticks, step: Ticks) -> Vec<Reply> {
        let mut out = Vec::new();
        let end = self.board.now + total;
        while self.board.now < end {
            out.extend(self.advance(step.min(end - self.board.now)));
        }
        out
    }

    /// Runs until the firmware is idle (at most `limit`), collecting everything sent.
    pub fn run_until_idle(&mut self, limit: Ticks) -> Vec<Reply> {
        let mut out = Vec::new();
        let end = self.board.now + limit;
        while self.fw.is_busy() && self.board.now < end {
            out.extend(self.advance(MS));
        }
        assert!(!self.fw.is_busy(), "still busy after {limit} ticks");
        out
    }

    /// Datum both arms from wherever they are; panics unless AT_DATUM.
    pub fn datum(&mut self) -> Reply {
        let (r, _) = self.command(Request::FindDatum(Default::default()));
        assert_eq!(r.state_and_error().unwrap().1, ErrorCode::Ok, "{r:?}");
        let finished = self.run_until_idle(60_000 * MS);
        let done = *finished.last().expect("no FINISHED_DATUM");
        assert_eq!(
            done.state_and_error(),
            Some((FpuState::AtDatum, ErrorCode::Ok))
        );
        done
    }

    /// Uploads a waveform, confirming first and last segments; returns the last reply.
    pub fn upload(&mut self, segments: &[(i32, i32)]) -> Reply {
        let n = segments.len();
        let mut last = None;
        for (i, &(a, b)) in segments.iter().enumerate() {
            let first = i == 0;
            let is_last = i + 1 == n;
            let replies = self.send(segment(first, is_last, first || is_last, a, b));
            if let Some(r) = replies
                .into_iter()
                .find(|r| r.code == Code::ConfigMotion.get())
            {
                last = Some(r);
            }
        }
        last.expect("no CONFIG_MOTION reply")
    }

    pub fn state(&self) -> FpuState {
        self.fw.state()
    }
}

/// The error nibble and state of a reply that carries them.
pub fn outcome(r: &Reply) -> (ErrorCode, FpuState) {
    let (s, e) = r
        .state_and_error()
        .unwrap_or_else(|| panic!("reply without state: {r:?}"));
    (e, s)
}

/// A board whose arms sit a few degrees from their datum edges, as after a move to the
/// datum position; a datum search then finds both quickly.
pub fn board_near_datum() -> VirtualBoard {
    VirtualBoard::at([120, 100])
}
