//! Why a controller operation did not happen or did not finish.

use crate::db::DbError;
use crate::driver::DriverError;
use crate::fps::Refusal;
use planner::planners::datum_search::Blocked;
use planner::planners::recovery::RecoveryError;
use planner::problem::Rejected;

pub use super::order::GatewayOrder;

/// A controller failure.
#[derive(Debug)]
pub enum ControlError {
    /// The FPS state machine does not allow the operation now.
    Refused(Refusal),
    /// The grid driver failed (the error class names the FPUs).
    Driver(DriverError),
    /// The status database failed.
    Db(DbError),
    /// The motion failed the independent verification and no override was given.
    Unverified(String),
    /// A fixed FPU (locked or broken) would have to move.
    FixedWouldMove(usize),
    /// Serial numbers the database cannot key by.
    Serials(String),
    /// Per-FPU travel ranges of the database that cannot be used.
    Ranges(String),
    /// The metrology camera gave no measurement.
    Camera(crate::metrology::CameraError),
    /// The FPUs answering do not sit where the database last saw them: the gateways
    /// are given in another order (or re-cabled, or another layout).
    GatewayOrder(GatewayOrder),
    /// Recovery cannot separate the FPUs.
    Recovery(RecoveryError),
    /// A planner found no verified plan.
    Planning(Rejected),
    /// The collision circuit of an FPU stays closed however far it is freed.
    StillColliding(usize),
    /// The model sees an FPU touching a neighbour although no collision circuit is
    /// closed: no verified move can start from there.
    TouchingInModel(usize),
    /// An FPU is too far from the datum for the firmware's search (move there first).
    TooFarForDatum {
        /// FPU.
        fpu: usize,
        /// Its position (steps from the datum).
        at: [i32; 2],
    },
    /// An FPU's datum search would pass a fixed obstacle (a locked or silent neighbour
    /// standing out of SAFE): nothing was sent.
    DatumBlocked(Blocked),
}

impl std::fmt::Display for ControlError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ControlError::Refused(r) => r.fmt(f),
            ControlError::Driver(e) => write!(f, "grid driver: {e}"),
            ControlError::Db(e) => e.fmt(f),
            ControlError::Unverified(why) => write!(
                f,
                "the motion failed the independent verification, nothing was sent: {why}"
            ),
            ControlError::FixedWouldMove(fpu) => {
                write!(
                    f,
                    "FPU {fpu} is fixed (locked, broken, silent, or held beside a silent FPU whose place is not known) but the motion moves it"
                )
            }
            ControlError::Serials(why) => write!(f, "serial numbers: {why}"),
            ControlError::Ranges(why) => write!(f, "travel ranges in the status database: {why}"),
            ControlError::Recovery(e) => write!(f, "recovery: {e}"),
            ControlError::Camera(e) => e.fmt(f),
            ControlError::GatewayOrder(g) => g.fmt(f),
            ControlError::Planning(e) => write!(f, "planning: {e}"),
            ControlError::TooFarForDatum { fpu, at } => write!(
                f,
                "FPU {fpu} is at alpha {} beta {} steps from the datum, beyond the firmware's search: initialise moves it there first",
                at[0], at[1]
            ),
            ControlError::DatumBlocked(b) => write!(
                f,
                "the datum search of FPU {} would run into FPU {}, a fixed obstacle (locked or not answering) standing where the search passes: no datum search was sent",
                b.fpu, b.obstacle
            ),
            ControlError::StillColliding(fpu) => write!(
                f,
                "FPU {fpu}: the collision circuit stays closed after the largest free move"
            ),
            ControlError::TouchingInModel(fpu) => write!(
                f,
                "FPU {fpu} touches a neighbour in the model although no collision circuit is closed: measure the grid again (`fps recover --metrology …`)"
            ),
        }
    }
}

impl std::error::Error for ControlError {}

impl From<DriverError> for ControlError {
    fn from(e: DriverError) -> Self {
        ControlError::Driver(e)
    }
}

impl From<DbError> for ControlError {
    fn from(e: DbError) -> Self {
        ControlError::Db(e)
    }
}

#[cfg(test)]
mod tests {
    use super::ControlError;

    #[test]
    fn a_position_reads_as_alpha_and_beta_steps() {
        let e = ControlError::TooFarForDatum {
            fpu: 3,
            at: [3417, 1686],
        };
        let s = e.to_string();
        assert!(s.contains("at alpha 3417 beta 1686 steps"), "{s}");
        assert!(!s.contains('['), "{s}");
    }
}
