//! The metrology camera (seed §1.4, §4): what it sees of each FPU and how that becomes
//! arm angles again.
//!
//! * [`wire`] — the line protocol a camera serves on the network (the simulator's, or a
//!   bridge to the real one): shared by the server and the controller's client, so the
//!   two never drift apart.
//! * [`pose`] — inverse kinematics of a sighting: every pose of an FPU that explains it,
//!   and the choice among them by the position last known.
//! * [`uncertainty`] — how far a solved pose may be from the truth (it depends on the
//!   pose: a folded arm's alpha is poorly seen).

pub mod pose;
pub mod uncertainty;
pub mod wire;

use crate::geometry::Point;

/// What the camera sees of one FPU: its fibre and, where visible, the metrology target
/// on its beta arm (without it the elbow side is ambiguous).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sighting {
    /// The fibre's focal-plane position (mm).
    pub fibre: Point,
    /// The beta-arm metrology target's position (mm), if seen.
    pub target: Option<Point>,
}
