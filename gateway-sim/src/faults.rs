//! Faults that can be injected into a running grid, at a time or on an event.

use fpu_firmware::Ticks;

/// One fault.
#[derive(Debug, Clone, PartialEq)]
pub enum Fault {
    /// Conductive parts of two neighbouring FPUs touch (or stop touching).
    ForceContact {
        /// Driver FPU ids.
        a: usize,
        /// Second FPU.
        b: usize,
        /// Touch (`true`) or part.
        on: bool,
    },
    /// Power lost: firmware RAM gone, the arms stay where they are.
    PowerOff(Scope),
    /// Power restored: firmware boots with counters at zero.
    PowerOn(Scope),
    /// A motor stops turning (steps are lost).
    StuckMotor {
        /// FPU.
        fpu: usize,
        /// 0 alpha, 1 beta.
        arm: usize,
        /// Stuck or freed.
        on: bool,
    },
    /// Every n-th step of an arm is lost (0 stops the loss).
    StepLoss {
        /// FPU.
        fpu: usize,
        /// 0 alpha, 1 beta.
        arm: usize,
        /// Period.
        every: u32,
    },
    /// Frames vanish on a bus with this probability.
    FrameLoss {
        /// Global bus index (gateway × 5 + bus).
        bus: usize,
        /// Probability 0..=1.
        probability: f64,
    },
    /// A payload bit flips (undetected) on a bus with this probability.
    FrameCorruption {
        /// Global bus index.
        bus: usize,
        /// Probability 0..=1.
        probability: f64,
    },
    /// The trigger line to a gateway breaks (or is mended).
    BrokenTriggerLine {
        /// Gateway 1 or 2.
        gateway: usize,
        /// Broken.
        on: bool,
    },
    /// Extra delay on the trigger line to a gateway.
    TriggerDelay {
        /// Gateway.
        gateway: usize,
        /// Extra ticks.
        ticks: Ticks,
    },
    /// An FPU's CAN controller overflows.
    CanOverflow {
        /// FPU.
        fpu: usize,
    },
}

/// Which FPUs a power fault hits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scope {
    /// One FPU.
    Fpu(usize),
    /// Every FPU of one bus (gateway, bus).
    Bus(usize, usize),
    /// A gateway and its FPUs (its stored SYNC configuration is lost too).
    Gateway(usize),
    /// Everything.
    Grid,
}

/// When a scheduled fault fires.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Trigger {
    /// At this virtual time.
    At(Ticks),
    /// When the first frame from an FPU with this code (e.g. 25 FINISHED_MOTION, or 2 the
    /// EXECUTE reply) is delivered on any bus.
    OnReplyCode(u8),
}
