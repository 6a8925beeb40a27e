//! The async grid driver against the simulator over in-memory pipes, in virtual time
//! (tokio's paused clock jumps whenever every task waits).

#![allow(dead_code)]

use std::sync::{Arc, Mutex};

use controller::driver::GridDriver;
use focal_plane::layout::Layout;
use gateway_sim::{Fault, Grid, GridConfig, Trigger};

/// A simulated grid that drivers can connect to, one after the other (a restarted
/// controller connects anew; the grid's clock goes on).
pub struct Sim {
    /// The grid, shared with the serving tasks.
    pub grid: Arc<Mutex<Grid>>,
    stops: Vec<tokio::sync::oneshot::Sender<()>>,
}

impl Sim {
    /// A grid on `layout` with faults scheduled.
    pub fn new(layout: Layout, faults: Vec<(Trigger, Fault)>) -> Sim {
        let mut grid = Grid::new(layout, GridConfig::default()).unwrap();
        for (t, f) in faults {
            grid.schedule_fault(t, f);
        }
        Sim {
            grid: Arc::new(Mutex::new(grid)),
            stops: Vec::new(),
        }
    }

    /// A grid on `layout` built by `config` (an error model, a seed).
    pub fn with_config(layout: Layout, config: GridConfig) -> Sim {
        Sim {
            grid: Arc::new(Mutex::new(Grid::new(layout, config).unwrap())),
            stops: Vec::new(),
        }
    }

    /// A new driver connected over new pipes.
    pub async fn connect(&mut self) -> GridDriver {
        let (driver, stop) = fps_app::session::link::connect_simulated(&self.grid)
            .await
            .unwrap();
        self.stops.push(stop);
        driver
    }

    /// A new driver after every earlier link is closed (an earlier link still served
    /// would take the replies meant for the new one).
    pub async fn reconnect(&mut self) -> GridDriver {
        self.close_links();
        self.connect().await
    }

    /// Stops serving every link connected so far.
    fn close_links(&mut self) {
        for s in self.stops.drain(..) {
            let _ = s.send(());
        }
    }

    /// Applies a fault now.
    pub fn fault(&self, fault: Fault) {
        self.grid.lock().unwrap().apply(fault);
    }

    /// What the metrology camera sees now (12 µm noise): fibre and beta-arm target.
    pub fn metrology(&self) -> Vec<[focal_plane::Point; 2]> {
        self.grid.lock().unwrap().metrology_targets(0.012)
    }
}

impl Drop for Sim {
    fn drop(&mut self) {
        self.close_links();
    }
}

/// A simulated grid being served, and the driver connected to it.
pub struct Rig {
    /// The driver.
    pub driver: GridDriver,
    /// The grid, shared with the serving task.
    pub grid: Arc<Mutex<Grid>>,
    _sim: Sim,
}

impl Rig {
    /// A rig on `layout` with faults scheduled before the driver connects.
    pub async fn new(layout: Layout, faults: Vec<(Trigger, Fault)>) -> Rig {
        let mut sim = Sim::new(layout, faults);
        let driver = sim.connect().await;
        Rig {
            driver,
            grid: sim.grid.clone(),
            _sim: sim,
        }
    }

    /// A rig on the `n` central FPUs of the generated grid.
    pub async fn central(n: usize, faults: Vec<(Trigger, Fault)>) -> Rig {
        Rig::new(focal_plane::grid::moons_like().central(n), faults).await
    }

    /// Applies a fault now.
    pub fn fault(&self, fault: Fault) {
        self.grid.lock().unwrap().apply(fault);
    }

    /// Simulator ticks (100 ns) now.
    pub fn now(&self) -> u64 {
        self.grid.lock().unwrap().now
    }
}

/// The real MOONS layout.
pub fn real_layout() -> Layout {
    let p = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data/moons/layout/mpmcfgINSfps_2016_07_25.cfg");
    Layout::read(&p).unwrap()
}
