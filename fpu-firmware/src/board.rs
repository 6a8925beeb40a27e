//! The hardware the firmware needs, as one small trait.
//!
//! A real board implements it over GPIO, timers and flash; `gateway-sim` implements it
//! over the simulated world, and the tests over a small virtual board.

/// Monotonic time in 100 ns ticks, the unit of SET_TICKS_PER_SEGMENT.
pub type Ticks = u64;

/// Ticks per millisecond.
pub const TICKS_PER_MS: Ticks = 10_000;

/// One of the two motors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Arm {
    /// The alpha arm (rotates about the FPU centre).
    Alpha,
    /// The beta arm (carries the fibre).
    Beta,
}

impl Arm {
    /// Both arms, alpha first.
    pub const BOTH: [Arm; 2] = [Arm::Alpha, Arm::Beta];

    /// 0 for alpha, 1 for beta.
    pub const fn index(self) -> usize {
        match self {
            Arm::Alpha => 0,
            Arm::Beta => 1,
        }
    }
}

/// Switch inputs as the firmware samples them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Switches {
    /// The alpha datum / limit switch (one switch at each end of the alpha travel).
    pub alpha: bool,
    /// The beta datum switch.
    pub beta: bool,
}

/// Hardware behind the firmware.
pub trait Board {
    /// The monotonic clock.
    fn now(&self) -> Ticks;

    /// Drives `steps` full motor steps on `arm`; positive is anti-clockwise (increasing
    /// counts). Called with small batches as time passes, so a simulator sees the
    /// position inside a segment. Steps while motor power is off are lost by the motor,
    /// not by the call.
    fn step(&mut self, arm: Arm, steps: i32);

    /// Switches the motor drivers of both arms on or off.
    fn set_motor_power(&mut self, on: bool);

    /// Current switch inputs.
    fn switches(&self) -> Switches;

    /// The collision-sense input of the 7-voltage protection circuit (also raised by a
    /// beta arm beyond its limits).
    fn collision_sense(&self) -> bool;

    /// Reads the serial number from non-volatile storage.
    fn load_serial(&self) -> [u8; 6];

    /// Writes the serial number to non-volatile storage.
    fn store_serial(&mut self, serial: [u8; 6]);

    /// The program image covered by CHECK_INTEGRITY.
    fn program_image(&self) -> &[u8];
}
