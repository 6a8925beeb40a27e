//! The FPS state machine (seed §2.4, Table 2): what the whole positioner system may do.
//!
//! The system must be initialised (datums found) before it may move, but moved somewhere
//! safe before it may be initialised; these flags, derived from the driver's mirrors and
//! the status database, decide which operation is allowed when.

use fpu_firmware::wire::FpuState;

use crate::driver::FpuMirror;

/// Beta within this of zero: inside the local patrol area, safe to datum (seed §2.4).
pub const SAFE_BETA_DEG: f64 = 20.0;
/// All FPUs within this of each other's angles: identical moves cannot collide.
pub const CALIBRATE_TOLERANCE_DEG: f64 = 0.1;

/// The five flags of Table 2 over one set of FPUs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct Flags {
    /// Every FPU of the set datumed since its last reset.
    pub initialised: bool,
    /// The software reliably knows every FPU's position.
    pub known: bool,
    /// Every FPU inside its local patrol area.
    pub safe: bool,
    /// Every FPU at the same motor angles.
    pub can_calibrate: bool,
    /// A waveform was loaded and executed, and can be played backwards.
    pub can_reverse: bool,
}

/// The FPS state: Table 2's flags twice, over two sets of FPUs.
///
/// The top-level flags are the grid's, and every FPU counts, silent, fixed and held ones
/// too: they are what an operator (or a planner) is told, so they never read safer than
/// the grid is. A grid with one FPU silent is not KNOWN, however well the others are
/// known. [`FpsStatus::movers`] are the same flags over the FPUs the controller may move
/// (answering, neither fixed nor held), the others being obstacles: operations are
/// admitted by those (an empty set of movers reads as it always did, vacuously; the
/// operations then find nothing to move and say so). With nothing movable the grid cannot
/// calibrate or reverse.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct FpsStatus {
    /// Every FPU of the grid datumed since its last reset.
    pub initialised: bool,
    /// The software reliably knows every FPU's position.
    pub known: bool,
    /// Every FPU inside its local patrol area.
    pub safe: bool,
    /// Every FPU at the same motor angles, and some can move.
    pub can_calibrate: bool,
    /// A waveform was loaded and executed on every mover, and can be played backwards.
    pub can_reverse: bool,
    /// FPUs in the grid.
    pub fpus: usize,
    /// FPUs the controller may move: answering, neither fixed nor held.
    pub movable: usize,
    /// The flags over the movable FPUs only, which admit operations.
    pub movers: Flags,
}

/// What the controller knows of one FPU beyond its mirror.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FpuKnowledge {
    /// Locked or broken: a fixed obstacle, left out of the flags.
    pub fixed: bool,
    /// The database disagreed with the firmware (power failure, moved while offline):
    /// unknown until metrology restores it.
    pub unknown: bool,
    /// Counts to add to the firmware's counters for the true position (non-zero after
    /// metrology restored an FPU whose counters were reset; zero after a datum).
    pub offset: [i32; 2],
    /// How far (steps) the true position may lie from counts + offset: zero after a
    /// datum, the metrology's uncertainty after it placed the FPU.
    pub spread: [i32; 2],
    /// Where its last motion since the datum took it (true steps, `[[alpha lo, hi],
    /// [beta lo, hi]]`): an arm that lost steps or stuck lies in there, which decides
    /// between poses the camera cannot tell apart (the two ends of a full alpha turn).
    pub travelled: Option<[[i32; 2]; 2]>,
    /// Silent when this session started: a fixed obstacle to it without being locked
    /// (when it answers again, a new session takes it in; locking it would keep it out
    /// of every session after).
    pub silent_at_start: bool,
    /// Where the database last saw an FPU silent at the start at rest (true steps), by
    /// the driver id it last answered at: its counts say nothing (a new driver never
    /// heard them, a power cycle restarted them), and plans go round it there.
    pub last_seen: Option<[i32; 2]>,
    /// For an FPU silent at the start, the interval (true steps, `[[alpha lo, hi], [beta
    /// lo, hi]]`) of the record that last answered at its driver id: at rest a point, or
    /// the envelope of the path its power was cut in. Metrology looks for it there.
    pub last_record: Option<[[i32; 2]; 2]>,
    /// Held still: a reach neighbour of an FPU silent at the start that has no place
    /// ([`FpuKnowledge::last_seen`] unknown: it may stand anywhere on the path its power
    /// was cut in), so nothing moves that could touch it until metrology places it. An
    /// obstacle to plans and left out of the flags, like a fixed FPU, but never locked.
    pub held: bool,
    /// May hold a loaded waveform that a SYNC would start: sent an upload (or silent
    /// since this session started, so a predecessor may have sent one) and not seen in
    /// a state without one since.
    pub may_hold_waveform: bool,
}

/// Conventional angles of a mirror's counts, corrected by the known offset.
fn angles(m: &FpuMirror, k: &FpuKnowledge) -> (f64, f64) {
    (
        focal_plane::kinematics::alpha_deg(m.steps[0] + k.offset[0]),
        focal_plane::kinematics::beta_deg(m.steps[1] + k.offset[1]),
    )
}

/// Whether an FPU's position is reliably known: it answered, and neither the database
/// nor the firmware contradicts what the controller holds.
fn is_known(m: &FpuMirror, k: &FpuKnowledge) -> bool {
    !k.unknown && m.state != FpuState::Unknown
}

/// Whether the controller may move an FPU.
fn is_movable(m: &FpuMirror, k: &FpuKnowledge) -> bool {
    !k.fixed && !k.held && !k.silent_at_start && m.state != FpuState::Locked
}

/// Table 2's flags over `set`; `others_known` says whether the FPUs outside it are known
/// (the movers' KNOWN also needs the obstacles known: plans go round them where they are).
fn flags(set: &[(&FpuMirror, &FpuKnowledge)], others_known: bool) -> Flags {
    let known = others_known && set.iter().all(|(m, k)| is_known(m, k));
    let initialised = set.iter().all(|(m, _)| m.status.referenced());
    let safe = known
        && set
            .iter()
            .all(|(m, k)| angles(m, k).1.abs() <= SAFE_BETA_DEG);
    let can_calibrate = known
        && set.windows(2).all(|w| {
            let (a, b) = (angles(w[0].0, w[0].1), angles(w[1].0, w[1].1));
            (a.0 - b.0).abs() <= CALIBRATE_TOLERANCE_DEG
                && (a.1 - b.1).abs() <= CALIBRATE_TOLERANCE_DEG
        });
    let can_reverse = known
        && !set.is_empty()
        && set.iter().all(|(m, _)| {
            m.status.waveform_valid()
                && matches!(m.state, FpuState::Resting | FpuState::ReadyReverse)
        });
    Flags {
        initialised,
        known,
        safe,
        can_calibrate,
        can_reverse,
    }
}

/// Derives the flags: the grid's over every FPU, the movers' over those that may move.
pub fn status(fpus: &[FpuMirror], knowledge: &[FpuKnowledge]) -> FpsStatus {
    let none = FpuKnowledge::default();
    let all: Vec<(&FpuMirror, &FpuKnowledge)> = fpus
        .iter()
        .zip(knowledge.iter().chain(std::iter::repeat(&none)))
        .collect();
    let (movers, obstacles): (Vec<_>, Vec<_>) = all.iter().partition(|(m, k)| is_movable(m, k));
    // Obstacles count as known to the movers where the controller placed them (fixed or
    // held on purpose, or silent with a place): the movers' plans go round them there.
    let obstacles_placed = obstacles
        .iter()
        .all(|(m, k)| k.fixed || k.held || k.silent_at_start || is_known(m, k));
    let movers_flags = flags(&movers, obstacles_placed);
    let grid = flags(&all, true);
    FpsStatus {
        initialised: grid.initialised,
        known: grid.known,
        safe: grid.safe,
        can_calibrate: grid.can_calibrate && movers_flags.can_calibrate && !movers.is_empty(),
        can_reverse: grid.known && movers_flags.can_reverse,
        fpus: all.len(),
        movable: movers.len(),
        movers: movers_flags,
    }
}

/// The system-level operations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Operation {
    /// Find the datums (initialise).
    Datum,
    /// Configure and execute a planned move.
    Move,
    /// Play the last move backwards.
    Reverse,
    /// Identical moves of all FPUs (calibration).
    Calibrate,
    /// Bring FPUs back to SAFE after a fault (recovery strategies).
    Recover,
    /// Measure with the metrology camera.
    Measure,
}

/// Why an operation is refused: what it needs that is missing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Refusal {
    /// The operation.
    pub operation: Operation,
    /// The flag it needs.
    pub needs: &'static str,
}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{:?} refused: the system is not {}",
            self.operation, self.needs
        )
    }
}

impl std::error::Error for Refusal {}

/// Whether `operation` is allowed now.
pub fn admit(operation: Operation, s: FpsStatus) -> Result<(), Refusal> {
    let s = s.movers;
    let need = |ok: bool, needs| {
        if ok {
            Ok(())
        } else {
            Err(Refusal { operation, needs })
        }
    };
    match operation {
        Operation::Measure => Ok(()),
        Operation::Datum => need(s.known, "KNOWN").and(need(s.safe, "SAFE")),
        Operation::Move => need(s.known, "KNOWN").and(need(s.initialised, "INITIALISED")),
        Operation::Reverse => need(s.known, "KNOWN").and(need(s.can_reverse, "CAN REVERSE")),
        Operation::Calibrate => need(s.known, "KNOWN").and(need(s.can_calibrate, "CAN CALIBRATE")),
        Operation::Recover => need(s.known, "KNOWN"),
    }
}
