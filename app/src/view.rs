//! What the flows show a live view: the grid to draw, the pace virtual time runs at, the
//! controller's events and the goals being planned. The CLI's browser view
//! (`harness::web::Web`) implements it; the flows take it as a `dyn View`.

use std::sync::{Arc, Mutex};

use gateway_sim::Grid;

use crate::pace::Pace;

/// A live view of a run.
pub trait View: Send + Sync + std::fmt::Debug {
    /// Watches this grid from now on, under this title.
    fn attach(&self, grid: &Arc<Mutex<Grid>>, title: &str);
    /// The pace the grid is held to in virtual time, if the view sets one.
    fn pace(&self) -> Option<&Arc<Pace>>;
    /// A watcher of the controller's events, for [`controller::control::Controller::set_watch`].
    fn controller_watch(&self) -> Box<dyn controller::control::Watch>;
    /// The goals of the move being planned.
    fn set_goals(&self, goals: &[planner::Goal]);
}
