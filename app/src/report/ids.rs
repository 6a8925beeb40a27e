//! One FPU numbering for people: the layout id (what the layout file and MOONS engineers
//! use, 1..=1062 on the generated grid). The driver numbers FPUs 0..N in layout order;
//! files a person reads name the layout id, and give the driver id beside it where the
//! file is also read against driver-side logs.

use controller::control::StartReport;
use focal_plane::layout::Layout;
use serde::Serialize;

/// An FPU by both its numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct FpuRef {
    /// Layout id (the one to read).
    pub fpu: u32,
    /// Driver id (0-based, layout order).
    pub driver: usize,
}

/// The FPU with driver id `driver`, by both numbers (a driver id past the layout keeps
/// `fpu` 0, which no layout uses, rather than panicking on outside data).
pub fn of(layout: &Layout, driver: usize) -> FpuRef {
    FpuRef {
        fpu: layout.units.get(driver).map_or(0, |u| u.id),
        driver,
    }
}

/// Every driver id of `list`, by both numbers.
pub fn all(layout: &Layout, list: &[usize]) -> Vec<FpuRef> {
    list.iter().map(|&d| of(layout, d)).collect()
}

/// The layout id of driver id `driver`, for messages ("FPU 213").
pub fn layout_id(layout: &Layout, driver: usize) -> u32 {
    of(layout, driver).fpu
}

/// What the controller found at start ([`StartReport`]), every FPU by both numbers.
#[derive(Debug, Clone, Default, Serialize)]
pub struct StartIds {
    /// FPUs in the grid.
    pub fpus: usize,
    /// FPUs that did not answer.
    pub silent: Vec<FpuRef>,
    /// FPUs the database does not know yet.
    pub new: Vec<FpuRef>,
    /// FPUs whose counts contradict the database.
    pub mismatched: Vec<FpuRef>,
    /// FPUs still moving when the controller started.
    pub were_moving: Vec<FpuRef>,
    /// FPUs whose interrupted move ended inside its envelope.
    pub interrupted_moves: Vec<FpuRef>,
    /// FPUs whose interrupted upload was discarded.
    pub interrupted_uploads: Vec<FpuRef>,
    /// Locked or broken FPUs (fixed obstacles).
    pub fixed: Vec<FpuRef>,
}

impl StartIds {
    /// The report by both numbers.
    pub fn of(layout: &Layout, r: &StartReport) -> StartIds {
        StartIds {
            fpus: r.fpus,
            silent: all(layout, &r.silent),
            new: all(layout, &r.new),
            mismatched: all(layout, &r.mismatched),
            were_moving: all(layout, &r.were_moving),
            interrupted_moves: all(layout, &r.interrupted_moves),
            interrupted_uploads: all(layout, &r.interrupted_uploads),
            fixed: all(layout, &r.fixed),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn driver_ids_map_to_the_layout_ids_of_the_same_unit() {
        let l = focal_plane::grid::moons_like();
        let r = of(&l, 0);
        assert_eq!(
            r,
            FpuRef {
                fpu: l.units[0].id,
                driver: 0
            }
        );
        assert_ne!(r.fpu as usize, r.driver, "the two numberings differ");
        assert_eq!(of(&l, usize::MAX).fpu, 0);
    }
}
