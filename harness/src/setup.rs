//! Layouts, targets and planners as the command line names them (the controller's
//! instrument model).

pub use controller::plan::instrument::{DEFAULT_PLATE_SCALE, Instrument, Planner};
