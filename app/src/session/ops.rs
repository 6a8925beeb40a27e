//! Controller commands on external gateways (real hardware or `fps sim`), each a short
//! session: start (recall from the status database), the operation, shutdown. A killed
//! session leaves the database and the grid in a state the next one detects.

use std::net::SocketAddr;
use std::sync::Arc;

use controller::control::{ControlError, Controller, MeasureReport, StartReport};
use controller::db::{FpuRecord, StatusDb};
use controller::driver::{DriverConfig, GridDriver};
use controller::fps::FpsStatus;
use controller::metrology::{Camera, TcpCamera};
use serde::Serialize;

use crate::progress::{Progress, Silent};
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
    /// FPUs held still beside a silent FPU with no known place (until metrology places
    /// it).
    pub held: Vec<usize>,
    /// The database records, by driver id.
    pub records: Vec<Option<FpuRecord>>,
    /// Each FPU's newest gearbox calibration table, by driver id (`None`: none).
    pub tables: Vec<Option<TableAge>>,
    /// When the status was taken (seconds since the Unix epoch).
    pub now_unix_s: u64,
    /// Gateway addresses that sent bytes but no FPU reply: not a gateway ("gateway 0
    /// (127.0.0.1:80): 120 bytes and no FPU reply, beginning `HTTP/1.0 400`").
    pub not_gateways: Vec<String>,
}

/// An FPU's newest calibration table, as `fps status` tells it.
#[derive(Debug, Clone, Serialize)]
pub struct TableAge {
    /// Its version (1 for the first of the serial number).
    pub version: u64,
    /// When it was stored (seconds since the Unix epoch).
    pub stored_unix_s: u64,
    /// The fit's rms residual per arm (deg).
    pub residual_rms_deg: [f64; 2],
}

/// The status database of a session: its directory and health-log retention.
#[derive(Debug, Clone)]
pub struct Db {
    /// The directory.
    pub dir: std::path::PathBuf,
    /// Health-log entries kept per FPU ([`StatusDb::keep_health`]).
    pub health_keep: usize,
}

/// Opens the database and takes over the grid, the driver's progress shown on
/// `progress`.
pub async fn open(
    inst: &Arc<Instrument>,
    gateways: &[SocketAddr],
    db: &Db,
    adopt_counts: bool,
    progress: &dyn Progress,
) -> Result<(Controller, StartReport), String> {
    // The database first: a second controller is refused before it touches the grid.
    let keep = db.health_keep;
    let mut db = StatusDb::open(&db.dir).map_err(|e| e.to_string())?;
    db.keep_health(keep);
    let n = inst.layout.units.len();
    let driver = GridDriver::connect_tcp(gateways, DriverConfig::new(n))
        .await
        .map_err(|e| e.to_string())?;
    progress.follow(driver.progress());
    let (mut c, report) =
        Controller::start(driver, db, inst.clone())
            .await
            .map_err(|e| match &e {
                ControlError::GatewayOrder(order) => match order.reordered(gateways) {
                    Some(right) => format!(
                        "start: {e}; given --gateways {}, the database's order is --gateways {}",
                        list(gateways),
                        list(&right)
                    ),
                    None => format!("start: {e}; given --gateways {}", list(gateways)),
                },
                _ => crate::session::way_out::explain("start", &e),
            })?;
    if adopt_counts && !report.new.is_empty() {
        c.adopt_counts(&report.new).map_err(|e| e.to_string())?;
    }
    Ok((c, report))
}

fn list(gateways: &[SocketAddr]) -> String {
    let v: Vec<String> = gateways.iter().map(|g| g.to_string()).collect();
    v.join(",")
}

fn with(phase: &'static str) -> impl Fn(ControlError) -> String {
    move |e| crate::session::way_out::explain(phase, &e)
}

/// Working FPUs (not fixed) whose position the controller does not know.
fn unknown(c: &Controller) -> Vec<usize> {
    (0..c.len())
        .filter(|&f| c.knowledge[f].unknown && !c.knowledge[f].fixed)
        .collect()
}

/// A metrology exposure through the camera at `address`; UNKNOWN FPUs it cannot
/// restore are named, with why.
async fn measure(c: &mut Controller, address: SocketAddr) -> Result<MeasureReport, String> {
    let mut camera = camera(address).await?;
    measured(c, &mut camera).await
}

/// Connects to the metrology camera at `address`.
pub(crate) async fn camera(address: SocketAddr) -> Result<TcpCamera, String> {
    TcpCamera::connect(address)
        .await
        .map_err(|e| crate::session::way_out::explain("metrology", &ControlError::Camera(e)))
}

/// One exposure of `camera`, every FPU measured; UNKNOWN FPUs it cannot restore are
/// named, with why, and stop what was to follow (nothing is moved).
pub(crate) async fn measured(
    c: &mut Controller,
    camera: &mut impl Camera,
) -> Result<MeasureReport, String> {
    let m = c.measure_with(camera).await.map_err(with("metrology"))?;
    let left = unknown(c);
    if left.is_empty() {
        return Ok(m);
    }
    let named = |why: &str, fpus: &[usize]| {
        let ours: Vec<usize> = fpus.iter().copied().filter(|f| left.contains(f)).collect();
        (!ours.is_empty()).then(|| format!("{} {why}{}", ours.len(), c.layout_ids(&ours)))
    };
    let parts: Vec<String> = [
        named("fit several poses the last known position does not decide between (the journal lists them)", &m.ambiguous),
        named("are out of reach of where the camera saw them", &m.unexplained),
        named("were not seen", &m.unseen),
    ]
    .into_iter()
    .flatten()
    .collect();
    Err(format!(
        "metrology: {} FPUs stay UNKNOWN{}: {}; nothing was moved — an engineer must look at them; to go on without them, lock each (`fps fpu --gateways … --fpu {} lock`, driver id: a fixed obstacle every plan avoids) and run `fps recover --metrology …` again",
        left.len(),
        c.layout_ids(&left),
        parts.join("; "),
        left[0]
    ))
}

/// Without a camera, UNKNOWN FPUs stop an operation that moves: say which and how to
/// measure them.
fn need_known(c: &Controller) -> Result<(), String> {
    let left = unknown(c);
    if left.is_empty() {
        return Ok(());
    }
    Err(format!(
        "{} FPUs are UNKNOWN{} (new to the database, or their counts contradict it: `fps status` says which); {}",
        left.len(),
        c.layout_ids(&left),
        crate::session::way_out::MEASURE
    ))
}

/// Start, report, shutdown (nothing moves: no progress to show).
pub async fn status(
    inst: &Arc<Instrument>,
    gateways: &[SocketAddr],
    db: &Db,
) -> Result<Status, String> {
    let (c, start) = open(inst, gateways, db, false, &Silent).await?;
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
            .map(|m| crate::report::words::state(m.state))
            .collect(),
        unknown: (0..c.len())
            .filter(|&f| c.knowledge[f].unknown && !c.knowledge[f].fixed)
            .collect(),
        held: (0..c.len()).filter(|&f| c.knowledge[f].held).collect(),
        records,
        tables: c
            .serials
            .iter()
            .map(|s| {
                c.db.get_calibration(s).ok().flatten().map(|r| TableAge {
                    version: r.version,
                    stored_unix_s: r.stored_unix_s,
                    residual_rms_deg: r.residual_rms_deg,
                })
            })
            .collect(),
        now_unix_s: std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs()),
        not_gateways: gateways
            .iter()
            .enumerate()
            .filter_map(|(g, a)| {
                let heard = c.driver.core.not_a_gateway(g)?;
                Some(format!("gateway {g} ({a}): {heard}"))
            })
            .collect(),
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
    metrology: Option<SocketAddr>,
    progress: &dyn Progress,
) -> Result<Vec<[i32; 2]>, String> {
    let (mut c, _) = open(inst, gateways, db, adopt_counts, progress).await?;
    match metrology {
        Some(address) => drop(measure(&mut c, address).await?),
        None => need_known(&c)?,
    }
    c.initialise().await.map_err(with("initialise"))?;
    c.calibrate(delta).await.map_err(with("calibration move"))?;
    let at = c.positions();
    c.shutdown().await.map_err(with("shutdown"))?;
    Ok(at)
}

/// What `fps recover` did.
#[derive(Debug, Clone, Serialize)]
pub struct Recovered {
    /// What start found.
    pub start: StartReport,
    /// What metrology restored and corrected (with a camera).
    pub measured: Option<MeasureReport>,
    /// Every FPU's position (steps from the datum) once measured, before anything moved:
    /// where the camera found them (empty without a camera).
    pub measured_at: Vec<[i32; 2]>,
    /// The FPS flags at the end.
    pub fps: FpsStatus,
}

/// Recovery from any state: measure the UNKNOWN FPUs with the metrology camera (all of
/// them, with `metrology`; without one UNKNOWN FPUs stop it, naming the way out), free
/// collisions and limit breaches, enable aborted FPUs, move to SAFE and near the datum
/// with verified moves, find the datum.
pub async fn recover(
    inst: &Arc<Instrument>,
    gateways: &[SocketAddr],
    db: &Db,
    metrology: Option<SocketAddr>,
    progress: &dyn Progress,
) -> Result<Recovered, String> {
    let (mut c, start) = open(inst, gateways, db, false, progress).await?;
    let (measured, measured_at) = match metrology {
        Some(address) => (Some(measure(&mut c, address).await?), c.positions()),
        None => {
            need_known(&c)?;
            (None, Vec::new())
        }
    };
    c.recover(planner::planners::recovery::Strategy::Safe)
        .await
        .map_err(with("recovery"))?;
    c.initialise().await.map_err(with("initialise"))?;
    let fps = c.status();
    c.shutdown().await.map_err(with("shutdown"))?;
    Ok(Recovered {
        start,
        measured,
        measured_at,
        fps,
    })
}
