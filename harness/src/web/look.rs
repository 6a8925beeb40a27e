//! What colour an FPU is drawn in: one state per FPU, from the simulator's truth and,
//! where the controller runs, what it believes.

use fpu_firmware::wire::FpuState;

/// How an FPU looks on the page (the byte sent for it; the page's legend names them).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Look {
    /// Powered, not moving, none of the others.
    Resting = 0,
    /// Executing a waveform that has steps for it, or searching for its datum. (An FPU
    /// given a waveform of zeros — no target, nothing in its way — stands still while the
    /// grid's move runs: the firmware says MOVING, a person sees it rest.)
    Moving = 1,
    /// At its datum.
    AtDatum = 2,
    /// Its fibre within the layout's tolerance of its target.
    OnTarget = 3,
    /// Touching a neighbour, or stopped by its collision or limit protection.
    Collided = 4,
    /// Locked (or a fixed obstacle to the controller).
    Locked = 5,
    /// The controller does not know where it is.
    Unknown = 6,
    /// Unpowered: no firmware running.
    Off = 7,
}

/// Both arms within this many motor steps of the datum count as at the datum (the
/// counters read 0 there; the true position differs by the datum deviation).
const AT_DATUM_STEPS: i64 = 10;

/// What the look is decided from, for one FPU.
#[derive(Debug, Clone, Copy)]
pub struct Facts {
    /// The firmware's state (`None`: unpowered).
    pub state: Option<FpuState>,
    /// The world has it touching a neighbour, or its collision input is high.
    pub touching: bool,
    /// True arm positions in steps from the datum.
    pub steps: [i64; 2],
    /// Its waveform has a segment with steps (false: empty, or all zeros).
    pub stepping: bool,
    /// Its fibre's distance to its target (mm), if it has one.
    pub target_distance_mm: Option<f64>,
    /// The on-target tolerance (mm).
    pub tolerance_mm: f64,
    /// The controller runs and does not know its position.
    pub unknown: bool,
    /// The controller treats it as a fixed obstacle.
    pub fixed: bool,
}

impl Look {
    /// The look of an FPU, most urgent first: unpowered, collided, locked, unknown, on
    /// target (also while the rest of the grid's waveform still runs: the firmware says
    /// MOVING until its last segment, but a person wants to see it arrive), moving (its
    /// datum search, or a waveform with steps: one of zeros is not a move), at datum,
    /// resting.
    pub fn of(f: &Facts) -> Look {
        let Some(state) = f.state else {
            return Look::Off;
        };
        if f.touching || state == FpuState::ObstacleError {
            Look::Collided
        } else if state == FpuState::Locked || f.fixed {
            Look::Locked
        } else if f.unknown {
            Look::Unknown
        } else if f.target_distance_mm.is_some_and(|d| d <= f.tolerance_mm) {
            Look::OnTarget
        } else if state == FpuState::DatumSearch || (state == FpuState::Moving && f.stepping) {
            Look::Moving
        } else if state == FpuState::AtDatum || f.steps.iter().all(|s| s.abs() <= AT_DATUM_STEPS) {
            Look::AtDatum
        } else {
            Look::Resting
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn facts(state: FpuState) -> Facts {
        Facts {
            state: Some(state),
            touching: false,
            steps: [5000, 3000],
            stepping: true,
            target_distance_mm: None,
            tolerance_mm: 0.05,
            unknown: false,
            fixed: false,
        }
    }

    #[test]
    fn the_most_urgent_state_wins() {
        let mut f = facts(FpuState::Moving);
        assert_eq!(Look::of(&f), Look::Moving);
        f.target_distance_mm = Some(0.04);
        assert_eq!(
            Look::of(&f),
            Look::OnTarget,
            "arrived, the waveform still running"
        );
        f.unknown = true;
        assert_eq!(Look::of(&f), Look::Unknown);
        f.touching = true;
        assert_eq!(Look::of(&f), Look::Collided);
        f.state = None;
        assert_eq!(Look::of(&f), Look::Off);
    }

    #[test]
    fn resting_fpus_are_on_target_at_datum_or_resting() {
        let mut f = facts(FpuState::Resting);
        assert_eq!(Look::of(&f), Look::Resting);
        f.target_distance_mm = Some(0.01);
        assert_eq!(Look::of(&f), Look::OnTarget);
        f.target_distance_mm = Some(0.2);
        assert_eq!(Look::of(&f), Look::Resting);
        f.steps = [3, -4];
        assert_eq!(Look::of(&f), Look::AtDatum);
        assert_eq!(Look::of(&facts(FpuState::AtDatum)), Look::AtDatum);
        assert_eq!(Look::of(&facts(FpuState::Locked)), Look::Locked);
        assert_eq!(Look::of(&facts(FpuState::ObstacleError)), Look::Collided);
    }

    #[test]
    fn a_waveform_of_zeros_is_not_a_move() {
        let mut f = facts(FpuState::Moving);
        f.stepping = false;
        assert_eq!(Look::of(&f), Look::Resting, "no target, nothing to do");
        f.steps = [0, 0];
        assert_eq!(Look::of(&f), Look::AtDatum);
        let mut d = facts(FpuState::DatumSearch);
        d.stepping = false;
        assert_eq!(
            Look::of(&d),
            Look::Moving,
            "a datum search moves without a waveform"
        );
    }
}
