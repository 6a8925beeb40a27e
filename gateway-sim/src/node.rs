//! An FPU node: the real firmware on a simulated board, plus the physical state of its
//! motors and switches.

use focal_plane::kinematics::{self, ArmAngles};
use fpu_firmware::wire::{CanFrame, NodeId};
use fpu_firmware::{Arm, Board, Firmware, FirmwareConfig, Switches, Ticks};

use crate::mechanics::FpuMechanics;

/// Where the switches sit, in physical steps from each arm's datum edge.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwitchGeometry {
    /// The alpha datum switch is active between this and 0 (the band below the datum).
    pub alpha_band: i64,
    /// The beta datum switch band below 0.
    pub beta_band: i64,
    /// Hysteresis: a switch turns on this many steps inside its band, off at its edge.
    pub hysteresis: i64,
    /// The alpha limit switch is active from here up (steps from the datum).
    pub alpha_limit_from: i64,
    /// The collision circuit also fires with beta outside this range (steps).
    pub beta_range: (i64, i64),
}

impl Default for SwitchGeometry {
    fn default() -> Self {
        SwitchGeometry {
            // 2° of alpha switch below −180°, 5° of beta switch below 0°.
            alpha_band: (2.0 * kinematics::ALPHA_STEPS_PER_DEGREE) as i64,
            beta_band: (5.0 * kinematics::BETA_STEPS_PER_DEGREE) as i64,
            hysteresis: 10,
            // Just beyond +180.5° (360.5° of travel from the datum).
            alpha_limit_from: (360.5 * kinematics::ALPHA_STEPS_PER_DEGREE) as i64,
            // Beta limits −180 … +150° with 0.5° of margin.
            beta_range: (
                kinematics::beta_steps(-180.5) as i64,
                kinematics::beta_steps(150.5) as i64,
            ),
        }
    }
}

/// The physical state of one FPU's mechanics.
#[derive(Debug, Clone, PartialEq)]
pub struct Physical {
    /// Arm positions in motor steps from the datum edges (the truth, not the counters).
    pub steps: [i64; 2],
    /// Motor drivers powered (by the firmware).
    pub motor_power: bool,
    /// The collision-protection input, driven by the world.
    pub collision_input: bool,
    /// Switch latches (hysteresis state).
    latch: [bool; 2],
    /// A stuck motor ignores its steps.
    pub stuck: [bool; 2],
    /// Lose every n-th step of an arm (0 = none).
    pub lose_every: [u32; 2],
    step_count: [u64; 2],
    /// Steps lost so far (stuck, step loss, or no power).
    pub lost: [u64; 2],
    /// Relative gearbox error per arm: the true angle per step is (1 + e) × nominal.
    pub gear_error: [f64; 2],
    /// The error model's mechanics of this FPU (`None`: exact, the default).
    pub errors: Option<Box<FpuMechanics>>,
    /// Each arm's random error of its latest move (output deg; see [`crate::mechanics`]).
    pub move_error: [f64; 2],
    /// Sign of each arm's latest motion (0: not moved yet), for the backlash.
    pub last_direction: [i8; 2],
    /// Steps each arm moved since its latest move error was drawn.
    pub travel: [u64; 2],
    /// Counts the jumps of the true position not made by steps (a move error drawn, a
    /// backlash taken up), so the world can look again.
    pub jumps: u64,
}

impl Physical {
    /// Arms at the given physical angles.
    pub fn at(angles: ArmAngles, geometry: &SwitchGeometry) -> Physical {
        let steps = [
            kinematics::alpha_steps(angles.alpha) as i64,
            kinematics::beta_steps(angles.beta) as i64,
        ];
        let mut p = Physical {
            steps,
            motor_power: false,
            collision_input: false,
            latch: [false; 2],
            stuck: [false; 2],
            lose_every: [0; 2],
            step_count: [0; 2],
            lost: [0; 2],
            gear_error: [0.0; 2],
            errors: None,
            move_error: [0.0; 2],
            last_direction: [0; 2],
            travel: [0; 2],
            jumps: 0,
        };
        for i in 0..2 {
            p.update_latch(i, geometry);
        }
        p
    }

    /// The same arms with the error model's mechanics (`None`: exact).
    pub fn with_errors(mut self, errors: Option<FpuMechanics>) -> Physical {
        self.errors = errors.map(Box::new);
        self
    }

    /// Physical arm angles: the constant `gear_error`, and with an error model the
    /// gearbox curve, the backlash and the latest move's random error.
    pub fn angles(&self) -> ArmAngles {
        let g = self.gear_error;
        let mut a = ArmAngles {
            alpha: self.steps[0] as f64 * (1.0 + g[0]) / kinematics::ALPHA_STEPS_PER_DEGREE
                + kinematics::ALPHA_DATUM_DEG,
            beta: self.steps[1] as f64 * (1.0 + g[1]) / kinematics::BETA_STEPS_PER_DEGREE
                + kinematics::BETA_DATUM_DEG,
        };
        if let Some(m) = self.errors.as_deref() {
            a.alpha += self.error_deg(m, 0);
            a.beta += self.error_deg(m, 1);
        }
        a
    }

    /// Arm `i`'s output error (deg) from the error model.
    fn error_deg(&self, m: &FpuMechanics, i: usize) -> f64 {
        m.gearbox_deg(i, self.steps[i])
            + m.backlash_offset_deg(i, self.last_direction[i])
            + self.move_error[i]
    }

    /// The arms come to rest: each arm that moved since the last draw gets its new random
    /// move error from `rng` (nothing is drawn without an error model, or if no arm
    /// moved). Returns whether anything was drawn.
    pub fn settle<R: rand::Rng>(&mut self, rng: &mut R) -> bool {
        let Some(m) = self.errors.as_deref() else {
            return false;
        };
        let mut drew = false;
        for i in 0..2 {
            if self.travel[i] > 0 {
                let travel = std::mem::take(&mut self.travel[i]);
                if m.scatters(i) {
                    let xi = crate::mechanics::gauss(rng);
                    self.move_error[i] = m.move_error_deg(i, travel, self.move_error[i], xi);
                    drew = true;
                }
            }
        }
        if drew {
            self.jumps += 1;
        }
        drew
    }

    /// Whether some arm moved since its move error was last drawn.
    pub fn unsettled(&self) -> bool {
        self.errors.is_some() && self.travel != [0, 0]
    }

    fn band(i: usize, g: &SwitchGeometry) -> i64 {
        if i == 0 { g.alpha_band } else { g.beta_band }
    }

    fn update_latch(&mut self, i: usize, g: &SwitchGeometry) {
        let p = self.steps[i];
        if p < -Self::band(i, g) || p >= 0 {
            self.latch[i] = false;
        } else if p < -g.hysteresis {
            self.latch[i] = true;
        }
    }

    /// Switch inputs.
    pub fn switches(&self, g: &SwitchGeometry) -> Switches {
        Switches {
            alpha: self.latch[0] || self.steps[0] >= g.alpha_limit_from,
            beta: self.latch[1],
        }
    }

    /// Whether beta is beyond its range (which the collision circuit also reports).
    pub fn beta_out_of_range(&self, g: &SwitchGeometry) -> bool {
        self.steps[1] < g.beta_range.0 || self.steps[1] > g.beta_range.1
    }

    /// Steps arm `arm` by `steps` as the motor driver does (nothing moves unpowered or
    /// stuck; step loss applies).
    pub fn apply_steps(&mut self, arm: Arm, steps: i32, g: &SwitchGeometry) {
        let i = arm.index();
        let n = steps.unsigned_abs() as u64;
        if !self.motor_power || self.stuck[i] {
            self.lost[i] += n;
            return;
        }
        let mut moved = n;
        if self.lose_every[i] > 0 {
            let every = self.lose_every[i] as u64;
            let before = self.step_count[i] / every;
            let after = (self.step_count[i] + n) / every;
            moved -= after - before;
            self.lost[i] += after - before;
        }
        self.step_count[i] += n;
        self.steps[i] += steps.signum() as i64 * moved as i64;
        if moved > 0 && self.errors.is_some() {
            self.travel[i] += moved;
            let direction = steps.signum() as i8;
            if direction != self.last_direction[i] {
                self.last_direction[i] = direction;
                self.jumps += 1;
            }
        }
        self.update_latch(i, g);
    }
}

/// The board the firmware sees: the clock, the physical state and non-volatile memory.
pub struct SimBoard<'a> {
    /// Current virtual time.
    pub now: Ticks,
    /// The mechanics.
    pub physical: &'a mut Physical,
    /// Switch positions.
    pub geometry: &'a SwitchGeometry,
    /// The serial number flash.
    pub serial: &'a mut [u8; 6],
    /// The program image for CHECK_INTEGRITY.
    pub image: &'a [u8],
}

impl<'a> SimBoard<'a> {
    fn of(
        now: Ticks,
        physical: &'a mut Physical,
        geometry: &'a SwitchGeometry,
        serial: &'a mut [u8; 6],
    ) -> SimBoard<'a> {
        SimBoard {
            now,
            physical,
            geometry,
            serial,
            image: IMAGE,
        }
    }
}

impl Board for SimBoard<'_> {
    fn now(&self) -> Ticks {
        self.now
    }
    fn step(&mut self, arm: Arm, steps: i32) {
        self.physical.apply_steps(arm, steps, self.geometry);
    }
    fn set_motor_power(&mut self, on: bool) {
        self.physical.motor_power = on;
    }
    fn switches(&self) -> Switches {
        self.physical.switches(self.geometry)
    }
    fn collision_sense(&self) -> bool {
        self.physical.collision_input || self.physical.beta_out_of_range(self.geometry)
    }
    fn load_serial(&self) -> [u8; 6] {
        *self.serial
    }
    fn store_serial(&mut self, serial: [u8; 6]) {
        *self.serial = serial;
    }
    fn program_image(&self) -> &[u8] {
        self.image
    }
}

/// The program image every simulated FPU carries (its CRC32 is what CHECK_INTEGRITY
/// reports).
pub const IMAGE: &[u8] = b"moons fpu-firmware simulated image";

/// One FPU.
#[derive(Clone)]
pub struct Node {
    /// Index in the layout (the driver's FPU id).
    pub index: usize,
    /// Layout unit id.
    pub layout_id: u32,
    /// Gateway, bus and CAN id.
    pub gateway: usize,
    /// Bus of the gateway.
    pub bus: usize,
    /// CAN id.
    pub can_id: NodeId,
    /// The firmware, `None` while unpowered.
    pub firmware: Option<Firmware>,
    /// Firmware build parameters.
    pub config: FirmwareConfig,
    /// The mechanics.
    pub physical: Physical,
    /// Non-volatile serial number.
    pub serial: [u8; 6],
}

impl Node {
    /// Runs the firmware up to `now` and returns the frames it wants to send.
    pub fn poll(&mut self, now: Ticks, geometry: &SwitchGeometry, out: &mut Vec<CanFrame>) {
        let Some(fw) = self.firmware.as_mut() else {
            return;
        };
        let mut board = SimBoard {
            now,
            physical: &mut self.physical,
            geometry,
            serial: &mut self.serial,
            image: IMAGE,
        };
        fw.poll(&mut board);
        while let Some(f) = fw.transmit() {
            out.push(f);
        }
    }

    /// Delivers a received frame (before the next poll).
    pub fn receive(&mut self, frame: &CanFrame) {
        if let Some(fw) = self.firmware.as_mut() {
            fw.receive(frame);
        }
    }

    /// Cuts power: the firmware's RAM is lost, the arms stay where they are.
    pub fn power_off(&mut self) {
        self.firmware = None;
        self.physical.motor_power = false;
    }

    /// Restores power: the firmware boots afresh (counters zero wherever the arms are).
    pub fn power_on(&mut self, now: Ticks, geometry: &SwitchGeometry) {
        let mut board = SimBoard::of(now, &mut self.physical, geometry, &mut self.serial);
        self.firmware = Some(Firmware::boot(self.can_id, self.config, &mut board));
    }

    /// Whether the firmware is executing a move.
    pub fn moving(&self) -> bool {
        self.firmware
            .as_ref()
            .is_some_and(|f| f.state() == fpu_firmware::wire::FpuState::Moving)
    }

    /// When the firmware's next step pulse falls due.
    pub fn next_step(&self) -> Option<Ticks> {
        self.firmware.as_ref().and_then(|f| f.next_wakeup())
    }

    /// Whether the firmware drives its motors or has work queued.
    pub fn busy(&self) -> bool {
        self.firmware
            .as_ref()
            .is_some_and(|f| f.is_busy() || f.next_wakeup().is_some())
    }
}
