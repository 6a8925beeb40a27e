//! The sans-IO driver core joined to the simulated grid byte for byte, the clock
//! advanced by the simulation: for measurements that need the simulator's own instruments
//! between frames (the sync-timing logic analyser) and for driver-core tests.

use controller::driver::Driver;
use gateway_sim::Grid;

/// Simulator ticks per millisecond (100 ns ticks).
const MS: u64 = 10_000;

/// Joins a driver and a grid in virtual time: bytes move both ways in 1 ms steps until
/// the driver has nothing pending (or `limit_ms` passed); returns the virtual
/// milliseconds spent.
pub fn run_until_idle(d: &mut Driver, g: &mut Grid, limit_ms: u64) -> u64 {
    let start = g.now;
    loop {
        for gw in 0..d.gateways() {
            let out = d.take_outgoing(gw);
            if !out.is_empty() {
                g.client_send(gw, &out);
            }
        }
        g.advance(MS);
        for gw in 0..d.gateways() {
            let bytes = g.client_take(gw);
            d.receive(gw, &bytes);
        }
        d.set_time(g.now / MS);
        d.expire();
        if d.idle() || (g.now - start) / MS >= limit_ms {
            return (g.now - start) / MS;
        }
    }
}

/// The async driver connected to a simulated grid over fresh in-memory pipes (the grid is
/// served by a new task; a grid served again goes on from its own clock). Dropping — or
/// firing — the returned sender stops that task.
pub async fn connect_simulated(
    grid: &std::sync::Arc<std::sync::Mutex<Grid>>,
) -> Result<
    (
        controller::driver::GridDriver,
        tokio::sync::oneshot::Sender<()>,
    ),
    controller::driver::DriverError,
> {
    connect_paced(grid, None).await
}

/// [`connect_simulated`], the grid held to the live view's pace when one is given.
pub async fn connect_paced(
    grid: &std::sync::Arc<std::sync::Mutex<Grid>>,
    pace: Option<&std::sync::Arc<crate::pace::Pace>>,
) -> Result<
    (
        controller::driver::GridDriver,
        tokio::sync::oneshot::Sender<()>,
    ),
    controller::driver::DriverError,
> {
    let n = grid.lock().expect("grid lock").nodes.len();
    let (stop, rx) = tokio::sync::oneshot::channel();
    let pipes = match pace {
        Some(pace) => {
            let paced = crate::pace::Paced {
                inner: grid.clone(),
                pace: pace.clone(),
            };
            gateway_sim::server::in_memory(paced, rx).0
        }
        None => gateway_sim::server::in_memory(grid.clone(), rx).0,
    };
    let driver =
        controller::driver::GridDriver::over(pipes, controller::driver::DriverConfig::new(n))
            .await?;
    Ok((driver, stop))
}
