//! The instrument model of a MOONS-like focal plane: the single source of truth about
//! geometry shared by the simulated world and the planners.
//!
//! * [`paf`] — the ESO PAF "Configuration" file format (keyword = value).
//! * [`layout`] — positioner parameters and units read from a PAF file.
//! * [`sizes`] — the bounds a layout's sizes are checked against when read.
//! * [`grid`] — the built-in MOONS-like grid used when no layout file is given.
//! * [`neighbours`] — which FPUs can touch, and the six nearest of each.
//! * [`voltage`] — the 7-voltage collision-protection assignment.
//! * [`canmap`] — FPU index → gateway, bus and CAN id (spec §1).
//! * [`kinematics`] — forward / inverse kinematics and steps ↔ degrees.
//! * [`metrology`] — the metrology camera: its network protocol and the poses a sighting
//!   fits.
//! * [`zones`] — avoidance zones from the layout parameters, with their levels.
//! * [`contact`] — exact (parry2d) and fast contact tests, and a swept test.
//! * [`targets`] — target files (MOONS formats and our JSON).
//! * [`text`] — what every reader of outside files does first (a byte-order mark).
//! * [`generate`] — seeded STARE and XSWITCH target generators.
//! * [`conflict`] — conflict check of a target set and the choice of free parities.

pub mod canmap;
pub mod conflict;
pub mod contact;
pub mod convex;
pub mod generate;
pub mod geometry;
pub mod grid;
pub mod kinematics;
pub mod layout;
pub mod metrology;
pub mod neighbours;
pub mod paf;
pub mod params;
pub mod sizes;
pub mod svg;
pub mod targets;
pub mod text;
pub mod voltage;
pub mod zones;

pub use geometry::Point;
pub use layout::{Layout, PositionerParams, Unit};
