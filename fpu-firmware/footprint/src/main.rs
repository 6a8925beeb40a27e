//! One FPU's firmware on a bare Cortex-M: a board over fake registers and a main loop.
//! Nothing here runs; it exists so that `llvm-size` can report what the firmware costs.
#![no_std]
#![no_main]

use core::ptr::{addr_of_mut, read_volatile, write_volatile};

use fpu_firmware::wire::{CanFrame, NodeId};
use fpu_firmware::{Arm, Board, Firmware, FirmwareConfig, Switches, Ticks};

/// Memory-mapped peripherals stand-ins: volatile accesses keep the code from folding away.
struct Mmio;

const GPIO: *mut u32 = 0x4002_0000 as *mut u32;
const TIMER: *const u32 = 0x4000_0024 as *const u32;
const CAN_RX: *const u32 = 0x4000_6400 as *const u32;

impl Board for Mmio {
    fn now(&self) -> Ticks {
        unsafe { read_volatile(TIMER) as Ticks }
    }
    fn step(&mut self, arm: Arm, steps: i32) {
        unsafe { write_volatile(GPIO.add(arm.index()), steps as u32) }
    }
    fn set_motor_power(&mut self, on: bool) {
        unsafe { write_volatile(GPIO.add(2), on as u32) }
    }
    fn switches(&self) -> Switches {
        let v = unsafe { read_volatile(GPIO.add(3)) };
        Switches { alpha: v & 1 != 0, beta: v & 2 != 0 }
    }
    fn collision_sense(&self) -> bool {
        unsafe { read_volatile(GPIO.add(4)) != 0 }
    }
    fn load_serial(&self) -> [u8; 6] {
        *b"S00001"
    }
    fn store_serial(&mut self, serial: [u8; 6]) {
        unsafe { write_volatile(GPIO.add(5), u32::from_le_bytes([serial[0], serial[1], serial[2], serial[3]])) }
    }
    fn program_image(&self) -> &[u8] {
        unsafe { core::slice::from_raw_parts(0x0800_0000 as *const u8, 64 * 1024) }
    }
}

static mut FIRMWARE: Option<Firmware> = None;

#[unsafe(no_mangle)]
pub extern "C" fn Reset() -> ! {
    let mut board = Mmio;
    let fw = unsafe { &mut *addr_of_mut!(FIRMWARE) };
    let fw = fw.insert(Firmware::boot(NodeId::new(1).unwrap(), FirmwareConfig::default(), &mut board));
    loop {
        let word = unsafe { read_volatile(CAN_RX) };
        if word != 0 {
            let b = word.to_le_bytes();
            if let Some(frame) = CanFrame::from_parts((word >> 21) as u16, &b[..(b[0] & 7) as usize]) {
                fw.receive(&frame);
            }
        }
        fw.poll(&mut board);
        while let Some(f) = fw.transmit() {
            unsafe { write_volatile(GPIO.add(6), f.raw_id() as u32) }
        }
    }
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {}
}
