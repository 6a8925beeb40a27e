//! Running a night: one session (one grid, one controller, one status database) for every
//! block. The preparation plans the blocks marked `ahead` before the first one runs; each
//! block then arrives (unless it keeps the targets of the block before: no reverse, seed
//! §4.1), and before each of its exposures the plate drifts and the fibres are measured
//! and adjusted. A block that fails is recovered and the night goes on; after the last
//! block the FPUs go home.

use std::sync::Arc;
use std::time::Instant;

use focal_plane::Point;
use focal_plane::targets::TargetSet;
use planner::check::pathfile::PathFile;
use planner::problem::DATUM;

use super::file::{Block, Goal, Night};
use super::report::{BlockReport, ExposureReport, NightReport};
use crate::observe::{Arrival, ObserveError, ObserveOptions, Session, secs};
use crate::setup::Instrument;

/// What a block arrives with.
enum Prepared {
    Targets(TargetSet),
    Planned(PathFile),
}

impl Prepared {
    fn arrival(&self) -> Arrival<'_> {
        match self {
            Prepared::Targets(set) => Arrival::Targets(set),
            Prepared::Planned(file) => Arrival::Planned(file),
        }
    }
}

/// The night's state between blocks.
#[derive(Default)]
struct Tonight {
    /// The plate's temperature offset (K).
    plate_k: f64,
    /// The targets the FPUs are on, as the block gave them (before any drift).
    on: Option<Vec<Option<Point>>>,
}

/// Runs `night` on the session `options` open (inside a tokio runtime).
pub async fn run(
    inst: &Arc<Instrument>,
    night: &Night,
    options: &ObserveOptions,
) -> Result<NightReport, ObserveError> {
    let wall = Instant::now();
    let mut session = Session::open(inst, options).await?;
    let prepared = prepare(&session, night, options)?;
    let mut report = NightReport {
        preparation_s: wall.elapsed().as_secs_f64(),
        tables: session.tables.clone(),
        ..NightReport::default()
    };
    let mut tonight = Tonight::default();
    for (k, block) in night.blocks.iter().enumerate() {
        let stays = k > 0 && night.blocks[k - 1].goal == block.goal && tonight.on.is_some();
        let seed = options.seed.wrapping_add(k as u64);
        let r = run_block(
            &mut session,
            &mut tonight,
            block,
            &prepared[k],
            stays,
            options,
            seed,
        )
        .await;
        report.blocks.push(r);
        if report
            .blocks
            .last()
            .is_some_and(|b| b.failed.is_some() && !b.recovered)
        {
            break;
        }
    }
    let t = session.c.driver.now_ms();
    let home = session.go_home().await;
    report.home_s = secs(session.c.driver.now_ms() - t);
    report.back_at_datum = session
        .c
        .positions()
        .iter()
        .filter(|p| **p == DATUM)
        .count();
    report.fpus = session.c.positions().len();
    report.contacts = session.contacts();
    report.virtual_s = secs(session.c.driver.now_ms());
    let (journal, _) = session.close(options).await?;
    report.journal.extend(journal);
    home?;
    report.wall_s = wall.elapsed().as_secs_f64();
    Ok(report)
}

/// The night's preparation: every block's targets read or generated, path files read,
/// and the blocks marked `ahead` planned from the datum with the controller's instrument.
fn prepare(
    session: &Session,
    night: &Night,
    options: &ObserveOptions,
) -> Result<Vec<Prepared>, ObserveError> {
    let inst = &session.c.instrument;
    let fixed = session.c.fixed();
    let mut out = Vec::new();
    for (k, block) in night.blocks.iter().enumerate() {
        let what = |e: String| ObserveError::new(format!("block {} ({}): {e}", k + 1, block.name));
        let p = match &block.goal {
            Goal::File(path) => Prepared::Targets(inst.targets(Some(path), 0.0, 0).map_err(what)?),
            Goal::Generated(d, seed) => {
                Prepared::Targets(inst.targets(None, *d, *seed).map_err(what)?)
            }
            Goal::Paths(path) => {
                let text = std::fs::read_to_string(path)
                    .map_err(|e| what(format!("{}: {e}", path.display())))?;
                Prepared::Planned(
                    PathFile::from_json(&text)
                        .map_err(|e| what(format!("{}: {e}", path.display())))?,
                )
            }
        };
        out.push(match p {
            Prepared::Targets(set) if block.ahead => {
                let start = vec![DATUM; inst.layout.units.len()];
                let problem = inst.problem_at(&set, &start, &fixed);
                let seed = options.seed.wrapping_add(k as u64);
                let plan = inst
                    .plan(&problem, options.planner, seed)
                    .map_err(|e| what(format!("planning ahead: {e}")))?;
                Prepared::Planned(plan.to_path_file(&inst.layout, &problem, &inst.layout.source))
            }
            other => other,
        });
    }
    Ok(out)
}

/// One block; a failure is recovered (the FPUs are then home).
async fn run_block(
    session: &mut Session,
    tonight: &mut Tonight,
    block: &Block,
    prepared: &Prepared,
    stays: bool,
    options: &ObserveOptions,
    seed: u64,
) -> BlockReport {
    let wall = Instant::now();
    let t = session.c.driver.now_ms();
    let contacts = session.contacts();
    let mut r = BlockReport {
        name: block.name.clone(),
        kind: match (prepared, block.ahead) {
            (Prepared::Targets(_), _) => "targets",
            (Prepared::Planned(_), true) => "planned ahead",
            (Prepared::Planned(_), false) => "path file",
        },
        stayed: stays,
        ..BlockReport::default()
    };
    if let Err(e) = observe_block(session, tonight, block, prepared, &mut r, options, seed).await {
        r.failed = Some(e.message);
        tonight.on = None;
        match session.recover().await {
            Ok(()) => r.recovered = true,
            Err(e) => {
                r.failed = Some(format!(
                    "{}; recovery: {}",
                    r.failed.take().unwrap_or_default(),
                    e.message
                ))
            }
        }
    }
    r.virtual_s = secs(session.c.driver.now_ms() - t);
    r.wall_s = wall.elapsed().as_secs_f64();
    r.contacts = match (session.contacts(), contacts) {
        (Some(now), Some(before)) => Some(now - before),
        _ => None,
    };
    r.plate_k = tonight.plate_k;
    r.journal = std::mem::take(&mut session.c.journal);
    r
}

/// Arrives (unless the block stays on the targets it has), then drifts, measures and
/// adjusts before each exposure.
async fn observe_block(
    session: &mut Session,
    tonight: &mut Tonight,
    block: &Block,
    prepared: &Prepared,
    r: &mut BlockReport,
    options: &ObserveOptions,
    seed: u64,
) -> Result<(), ObserveError> {
    session.schedule_faults(&block.faults)?;
    if !r.stayed {
        let arrived = session.arrive(prepared.arrival(), options, seed).await?;
        r.planned = arrived.problem.assigned();
        r.reached = arrived.plan.reached();
        r.segments = arrived.plan.mv.segments();
        tonight.on = session.targets().map(<[_]>::to_vec);
    } else {
        r.planned = tonight.on.iter().flatten().flatten().count();
        r.reached = r.planned;
    }
    let base = tonight.on.clone().unwrap_or_default();
    let n = block.exposures.max(1);
    for e in 0..n {
        tonight.plate_k += block.drift_k / f64::from(n);
        session.set_plate_temperature(tonight.plate_k);
        let scale = 1.0 + block.scale_ppm * 1e-6 * f64::from(e);
        let drifted: Vec<Option<Point>> = base.iter().map(|p| p.map(|p| p * scale)).collect();
        let adjusted = session.adjust(options, Some(&drifted)).await?;
        r.exposures.push(ExposureReport {
            plate_k: tonight.plate_k,
            seen: adjusted.metrology,
            corrected: adjusted.corrected.last().map(|c| c.metrology.clone()),
            too_large: adjusted.corrected.iter().map(|c| c.too_large.len()).sum(),
            not_corrected: adjusted
                .corrected
                .iter()
                .map(|c| c.uncorrectable.len())
                .sum(),
        });
    }
    Ok(())
}
