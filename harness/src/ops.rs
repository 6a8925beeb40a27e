//! Controller commands on external gateways (real hardware or `fps sim`), each a short
//! session: start (recall from the status database), the operation, shutdown. A killed
//! session leaves the database and the grid in a state the next one detects.

use std::net::SocketAddr;
use std::sync::Arc;

use controller::control::{ControlError, Controller, StartReport};
use controller::db::{FpuRecord, StatusDb};
use controller::driver::{DriverConfig, GridDriver};
use controller::fps::FpsStatus;
use serde::Serialize;

use crate::setup::Instrument;

/// What `fps status` prints.
#[derive(Debug, Clone, Serialize)]
pub struct Status {
    /// What start found.
    pub start: StartReport,
    /// The FPS flags.
    pub fps: FpsStatus,
    /// Position (steps from the datum) of every FPU.
    pub positions: Vec<[i32; 2]>,
    /// The last state every FPU reported, by driver id, by its spec name (`UNKNOWN`:
    /// never answered).
    pub states: Vec<String>,
    /// FPUs whose position the controller does not know (UNKNOWN until metrology).
    pub unknown: Vec<usize>,
    /// The database records, by driver id.
    pub records: Vec<Option<FpuRecord>>,
}

/// The status database of a session: its directory and health-log retention.
#[derive(Debug, Clone)]
pub struct Db {
    /// The directory.
    pub dir: std::path::PathBuf,
    /// Health-log entries kept per FPU ([`StatusDb::keep_health`]).
    pub health_keep: usize,
}

/// Opens the database and takes over the grid.
pub async fn open(
    inst: &Arc<Instrument>,
    gateways: &[SocketAddr],
    db: &Db,
    adopt_counts: bool,
) -> Result<(Controller, StartReport), String> {
    // The database first: a second controller is refused before it touches the grid.
    let keep = db.health_keep;
    let mut db = StatusDb::open(&db.dir).map_err(|e| e.to_string())?;
    db.keep_health(keep);
    let n = inst.layout.units.len();
    let driver = GridDriver::connect_tcp(gateways, DriverConfig::new(n))
        .await
        .map_err(|e| e.to_string())?;
    if crate::progress::wanted() {
        crate::progress::show(driver.progress());
    }
    let (mut c, report) = Controller::start(driver, db, inst.clone())
        .await
        .map_err(|e| format!("start: {e}"))?;
    if adopt_counts && !report.new.is_empty() {
        c.adopt_counts(&report.new).map_err(|e| e.to_string())?;
    }
    Ok((c, report))
}

fn with(phase: &'static str) -> impl Fn(ControlError) -> String {
    move |e| format!("{phase}: {e}")
}

/// Start, report, shutdown.
pub async fn status(
    inst: &Arc<Instrument>,
    gateways: &[SocketAddr],
    db: &Db,
) -> Result<Status, String> {
    let (c, start) = open(inst, gateways, db, false).await?;
    let records = c
        .serials
        .iter()
        .map(|s| c.db.get(s).ok().flatten())
        .collect();
    let status = Status {
        start,
        fps: c.status(),
        positions: c.positions(),
        states: c
            .driver
            .core
            .fpus
            .iter()
            .map(|m| crate::words::state(m.state))
            .collect(),
        unknown: (0..c.len())
            .filter(|&f| c.knowledge[f].unknown && !c.knowledge[f].fixed)
            .collect(),
        records,
    };
    c.shutdown().await.map_err(with("shutdown"))?;
    Ok(status)
}

/// Initialise (a verified move near the datum where needed, then the datum), then move
/// every FPU by `delta` steps (the calibration move: all FPUs alike cannot touch).
pub async fn calibrate(
    inst: &Arc<Instrument>,
    gateways: &[SocketAddr],
    db: &Db,
    adopt_counts: bool,
    delta: [i32; 2],
) -> Result<Vec<[i32; 2]>, String> {
    let (mut c, _) = open(inst, gateways, db, adopt_counts).await?;
    c.initialise().await.map_err(with("initialise"))?;
    c.calibrate(delta).await.map_err(with("calibration move"))?;
    let at = c.positions();
    c.shutdown().await.map_err(with("shutdown"))?;
    Ok(at)
}

/// Recovery: free collisions and limit breaches, move near the datum, find it.
pub async fn recover(
    inst: &Arc<Instrument>,
    gateways: &[SocketAddr],
    db: &Db,
) -> Result<FpsStatus, String> {
    let (mut c, _) = open(inst, gateways, db, false).await?;
    c.recover(controller::plan::recovery::Strategy::Safe)
        .await
        .map_err(with("recovery"))?;
    c.initialise().await.map_err(with("initialise"))?;
    let s = c.status();
    c.shutdown().await.map_err(with("shutdown"))?;
    Ok(s)
}
