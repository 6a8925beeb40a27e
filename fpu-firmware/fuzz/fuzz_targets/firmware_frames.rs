//! The firmware fed arbitrary CAN frames with arbitrary time between them: it must never
//! panic and every frame it sends must parse.
#![no_main]

use fpu_firmware::wire::{CanFrame, NodeId, Reply};
use fpu_firmware::{Arm, Board, Firmware, FirmwareConfig, Switches, Ticks};
use libfuzzer_sys::fuzz_target;

#[derive(Default)]
struct Fake {
    now: Ticks,
    pos: [i64; 2],
    collision: bool,
    serial: [u8; 6],
}

impl Board for Fake {
    fn now(&self) -> Ticks {
        self.now
    }
    fn step(&mut self, arm: Arm, steps: i32) {
        self.pos[arm.index()] += steps as i64;
    }
    fn set_motor_power(&mut self, _on: bool) {}
    fn switches(&self) -> Switches {
        Switches { alpha: (-200..0).contains(&self.pos[0]), beta: (-400..0).contains(&self.pos[1]) }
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
        b"fuzz"
    }
}

fuzz_target!(|data: &[u8]| {
    let mut board = Fake { pos: [100, 100], ..Fake::default() };
    let mut fw = Firmware::boot(NodeId::new(1).unwrap(), FirmwareConfig::default(), &mut board);
    // Records: [gap ms, id hi, id lo, len, payload…]
    let mut rest = data;
    while rest.len() >= 4 {
        let (head, tail) = rest.split_at(4);
        let len = (head[3] & 0x0F).min(8) as usize;
        let len = len.min(tail.len());
        let id = u16::from_be_bytes([head[1] & 0x07, head[2]]);
        board.now += head[0] as Ticks * 10_000;
        board.collision = head[3] & 0x80 != 0;
        if let Some(frame) = CanFrame::from_parts(id, &tail[..len]) {
            fw.receive(&frame);
        }
        fw.poll(&mut board);
        while let Some(f) = fw.transmit() {
            Reply::parse(f.payload()).expect("firmware sent an unparsable frame");
        }
        rest = &tail[len..];
    }
});
