//! Watching the controller from outside (a live view): after every journal line the
//! controller hands a [`Watch`] what it believes — the FPS flags and each FPU's tracked
//! position interval from the status database — so a viewer can show the controller's
//! picture next to the simulator's truth without either crate knowing the other.
//!
//! Nothing is built when no watch is set: the controller pays for a snapshot only when
//! someone looks.

use crate::db::Interval;
use crate::fps::FpsStatus;

/// What the controller believes of one FPU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tracked {
    /// The alpha interval of the status database (degrees), if it holds the FPU.
    pub alpha: Option<Interval>,
    /// The beta interval (degrees).
    pub beta: Option<Interval>,
    /// The position is not known (until metrology restores it).
    pub unknown: bool,
    /// Locked or broken: a fixed obstacle.
    pub fixed: bool,
}

/// One look at the controller, taken after a journal line.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// The journal line just written.
    pub line: String,
    /// The FPS flags (seed Table 2).
    pub status: FpsStatus,
    /// Every FPU by driver id.
    pub fpus: Vec<Tracked>,
}

/// Something that wants to know what the controller believes.
pub trait Watch: Send {
    /// Called after every journal line (and once when the watch is set, with an empty
    /// line).
    fn changed(&mut self, snapshot: &Snapshot);
}

impl super::Controller {
    /// Hands every later journal line, with what the controller then believes, to
    /// `watch`; it gets the present state at once.
    pub fn set_watch(&mut self, watch: Box<dyn Watch>) {
        self.watch = Some(watch);
        self.publish(String::new());
    }

    /// Builds a snapshot for the watch, if there is one.
    pub(super) fn publish(&mut self, line: String) {
        if self.watch.is_none() {
            return;
        }
        let fpus = (0..self.len())
            .map(|f| {
                // A record that cannot be read shows as no interval: the view is
                // informative only, and the controller reports database errors itself.
                let record = self.db.get(&self.serials[f]).ok().flatten();
                Tracked {
                    alpha: record.as_ref().map(|r| r.alpha),
                    beta: record.as_ref().map(|r| r.beta),
                    unknown: self.knowledge[f].unknown,
                    // (One held beside an unplaced silent FPU is an obstacle too.)
                    fixed: self.knowledge[f].fixed || self.knowledge[f].held,
                }
            })
            .collect();
        let snapshot = Snapshot {
            line,
            status: self.status(),
            fpus,
        };
        if let Some(w) = self.watch.as_mut() {
            w.changed(&snapshot);
        }
    }
}
