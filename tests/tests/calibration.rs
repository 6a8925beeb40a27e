//! Gearbox calibration tables measured by `Controller::calibrate_tables` on an in-process
//! simulated grid with the MOONS error model, and refused away from the datum.

use std::sync::{Arc, Mutex};

use controller::control::Controller;
use controller::control::tables::TablePlan;
use controller::db::StatusDb;
use controller::driver::{DriverConfig, GridDriver};
use controller::metrology::Exposures;
use focal_plane::kinematics;
use focal_plane::metrology::Sighting;
use gateway_sim::{ErrorModel, Grid, GridConfig};
use planner::instrument::{Instrument, Planner};
use planner::problem::{Goal, Problem};

/// A simulated grid served in process, its driver, and a controller started on a fresh
/// database, measured and initialised (at the datum).
async fn controller_on(
    grid: &Arc<Mutex<Grid>>,
    inst: &Arc<Instrument>,
    dir: &std::path::Path,
) -> (Controller, tokio::sync::oneshot::Sender<()>) {
    let n = grid.lock().unwrap().nodes.len();
    let (stop, rx) = tokio::sync::oneshot::channel();
    let pipes = gateway_sim::server::in_memory(grid.clone(), rx).0;
    let driver = GridDriver::over(pipes, DriverConfig::new(n)).await.unwrap();
    let db = StatusDb::open(dir).unwrap();
    let (mut c, _) = Controller::start(driver, db, inst.clone()).await.unwrap();
    let seen = grid.lock().unwrap().exposure();
    c.measure(&seen).await.unwrap();
    c.initialise().await.unwrap();
    (c, stop)
}

fn camera(grid: &Arc<Mutex<Grid>>) -> Exposures<impl FnMut() -> Vec<Option<Sighting>>> {
    let grid = grid.clone();
    Exposures(move || {
        grid.lock()
            .unwrap()
            .exposure()
            .into_iter()
            .map(|[fibre, target]| {
                Some(Sighting {
                    fibre,
                    target: Some(target),
                })
            })
            .collect()
    })
}

/// Fibre errors (µm) of a move to `problem`'s targets: rms and max over the FPUs that
/// ended on their goal steps, true positions from the grid.
async fn blind_move(
    c: &mut Controller,
    grid: &Arc<Mutex<Grid>>,
    problem: &Problem,
) -> (f64, f64, usize) {
    // The controller's instrument: with the tables once it holds them.
    let inst = c.instrument.clone();
    let plan = inst.plan(problem, Planner::Scrooge, 3).unwrap();
    c.move_to(&plan.mv, "observation").await.unwrap();
    let truth = grid.lock().unwrap().true_fibre_positions();
    let at = c.positions();
    let errors: Vec<f64> = (0..c.len())
        .filter_map(|f| match problem.goals[f] {
            Goal::Target { steps, point } if at[f] == steps => {
                Some(truth[f].distance(point) * 1000.0)
            }
            _ => None,
        })
        .collect();
    c.reverse().await.unwrap();
    let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
    (
        rms,
        errors.iter().copied().fold(0.0, f64::max),
        errors.len(),
    )
}

#[tokio::test(start_paused = true)]
#[allow(clippy::needless_range_loop)]
async fn measured_tables_predict_the_gearbox_and_make_blind_moves_land_closer() {
    let n = 37;
    let layout = focal_plane::grid::moons_like().central(n);
    let inst = Arc::new(Instrument::of(layout.clone()).unwrap());
    let config = GridConfig {
        errors: ErrorModel::moons(),
        ..GridConfig::default()
    };
    let grid = Arc::new(Mutex::new(Grid::new(layout, config).unwrap()));
    let dir = tempfile::tempdir().unwrap();
    let (mut c, _stop) = controller_on(&grid, &inst, dir.path()).await;
    assert!(c.calibration_tables().unwrap().iter().all(Option::is_none));

    // Blind, without tables. Targets for FPUs none of whose reach neighbours has one
    // (the others stay at the datum): the blind moves' own gearbox errors must not turn
    // a close pass into a contact, which is not what this test is about.
    let mut set = inst.targets(None, 20.0, 3).unwrap();
    let mut chosen: Vec<usize> = Vec::new();
    set.targets.retain(|t| {
        let i = inst.layout.index_of(t.fpu).unwrap();
        let free = !chosen.iter().any(|&j| inst.geometry.reach[i].contains(&j));
        if free {
            chosen.push(i);
        }
        free
    });
    let problem = inst.problem(&set);
    let (rms_without, max_without, on) = blind_move(&mut c, &grid, &problem).await;
    assert!(on >= 5, "{on} FPUs on their goal steps");

    // Measure the tables.
    let plan = TablePlan::default();
    let report = c.calibrate_tables(&mut camera(&grid), &plan).await.unwrap();
    assert_eq!(report.tables.len(), n, "{report:?}");
    assert!(
        c.positions().iter().all(|p| *p == [0, 0]),
        "back at the datum"
    );
    let worst = |arm: usize| {
        report
            .tables
            .iter()
            .map(|t| t.residual_rms_deg[arm])
            .fold(0.0, f64::max)
    };
    // The residual is the repeatability, backlash and camera noise (not fitted): a few
    // hundredths of a degree (alpha's more: it is swept with beta folded, the fibre 9 mm
    // from the centre, where 4 µm of camera noise is 0.025° of alpha).
    assert!(worst(0) < 0.06 && worst(1) < 0.06, "{report:?}");
    // The tables predict each FPU's true gearbox error at the stops.
    let tables = c.calibration_tables().unwrap();
    let mut worst_gap = 0.0f64;
    let mut gap_arm = [0.0f64; 2];
    let mut squares = [(0.0f64, 0usize); 2];
    {
        let g = grid.lock().unwrap();
        for (f, t) in tables.iter().enumerate() {
            let t = t.as_ref().expect("a table for every FPU");
            let m = g.nodes[f]
                .physical
                .errors
                .as_deref()
                .expect("error model on");
            for arm in 0..2 {
                let (lo, hi) = report.swept_deg[arm];
                for k in 0..plan.stops {
                    let x = lo + (hi - lo) * k as f64 / (plan.stops - 1) as f64;
                    let steps = if arm == 0 {
                        kinematics::alpha_steps(x)
                    } else {
                        kinematics::beta_steps(x)
                    };
                    let truth = m.gearbox_deg(arm, steps as i64);
                    let gap = (t.arms[arm].error(x) - truth).abs();
                    worst_gap = worst_gap.max(gap);
                    squares[arm].0 += gap * gap;
                    squares[arm].1 += 1;
                    gap_arm[arm] = gap_arm[arm].max(gap);
                }
            }
        }
    }
    let rms_gap = squares.map(|(s, k)| (s / k as f64).sqrt());
    println!(
        "table vs true gearbox error at the stops: rms alpha {:.4}°, beta {:.4}°; worst {worst_gap:.4}° (alpha {:.4}°, beta {:.4}°)",
        rms_gap[0], rms_gap[1], gap_arm[0], gap_arm[1]
    );
    // What remains is the moves' own random error (it persists over the short moves
    // between stops and bends the table by it: two sweeps average it down), the
    // backlash and the camera: a few hundredths of a degree, against a gearbox error of
    // up to ~0.25°.
    assert!(
        rms_gap.iter().all(|&g| g < 0.03) && worst_gap < 0.1,
        "table vs truth: rms {rms_gap:?}, worst {worst_gap}"
    );

    // Blind, with tables: the controller's instrument took them (the planner's targets
    // are the counts that truly put the fibres there; the verifier judges with them).
    assert_eq!(c.instrument.calibrated(), n);
    let calibrated = c.instrument.problem_at(&set, &c.positions(), &c.fixed());
    assert_ne!(calibrated.goals, problem.goals);
    let (rms_with, max_with, on_with) = blind_move(&mut c, &grid, &calibrated).await;
    println!(
        "{n} FPUs: residual worst alpha {:.4}°, beta {:.4}°; blind without tables rms {rms_without:.1} µm max {max_without:.1} µm ({on} FPUs), with tables rms {rms_with:.1} µm max {max_with:.1} µm ({on_with} FPUs)",
        worst(0),
        worst(1)
    );
    assert_eq!(on_with, on, "the same FPUs on target");
    assert!(
        rms_with < 0.6 * rms_without,
        "tables: {rms_with:.1} µm rms, without {rms_without:.1} µm"
    );
    // The journal says what was done; a second calibration stores version 2.
    assert!(c.journal.iter().any(|l| l.contains("calibration tables:")));
    let again = c.calibrate_tables(&mut camera(&grid), &plan).await.unwrap();
    assert!(again.tables.iter().all(|t| t.version == 2), "{again:?}");
}

#[tokio::test(start_paused = true)]
async fn tables_are_refused_away_from_the_datum() {
    let layout = focal_plane::grid::moons_like().central(7);
    let inst = Arc::new(Instrument::of(layout.clone()).unwrap());
    let grid = Arc::new(Mutex::new(
        Grid::new(layout, GridConfig::default()).unwrap(),
    ));
    let dir = tempfile::tempdir().unwrap();
    let (mut c, _stop) = controller_on(&grid, &inst, dir.path()).await;
    c.calibrate([0, 2000]).await.unwrap();
    let e = c
        .calibrate_tables(&mut camera(&grid), &TablePlan::default())
        .await
        .unwrap_err()
        .to_string();
    assert!(e.contains("start at the datum"), "{e}");
    assert!(c.db.calibrations().unwrap().is_empty());
}
