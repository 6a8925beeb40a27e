//! Layouts, targets and planners as the command line names them (the controller's
//! instrument model).

pub use planner::instrument::{DEFAULT_PLATE_SCALE, Instrument, Planner};
