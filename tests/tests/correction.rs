//! The final adjustment (seed §4.1, Figure 12) against the simulator with the MOONS-like
//! positioning error model: the blind move lands tens of µm off, one correction move
//! from a camera measurement brings the true fibres within a few µm, a correction above
//! the bound is refused and reported, and the way home over the corrections ends at the
//! datum.

mod common;

use std::sync::Arc;

use common::Sim;
use controller::control::{Adjustment, Controller, CorrectionLimits};
use controller::db::StatusDb;
use focal_plane::Point;
use focal_plane::metrology::Sighting;
use gateway_sim::GridConfig;
use gateway_sim::mechanics::ErrorModel;
use planner::check::outcomes::Outcome;
use planner::instrument::{Instrument, Planner};

fn instrument(n: usize) -> Arc<Instrument> {
    Arc::new(Instrument::of(focal_plane::grid::moons_like().central(n)).unwrap())
}

fn sightings(seen: &[[Point; 2]]) -> Vec<Option<Sighting>> {
    seen.iter()
        .map(|&[fibre, target]| {
            Some(Sighting {
                fibre,
                target: Some(target),
            })
        })
        .collect()
}

/// The mean of `n` exposures: the camera's noise and turbulence shrink as √n.
fn mean_exposure(sim: &Sim, n: usize) -> Vec<[Point; 2]> {
    let mut sum: Vec<[Point; 2]> = Vec::new();
    for _ in 0..n {
        let e = sim.grid.lock().unwrap().exposure();
        if sum.is_empty() {
            sum = e;
        } else {
            for (s, p) in sum.iter_mut().zip(e) {
                s[0] = s[0] + p[0];
                s[1] = s[1] + p[1];
            }
        }
    }
    sum.iter()
        .map(|p| [p[0] * (1.0 / n as f64), p[1] * (1.0 / n as f64)])
        .collect()
}

/// Root mean square and largest distance (µm) of the true fibres from their targets.
fn true_error(sim: &Sim, targets: &[Option<Point>]) -> (f64, f64, usize) {
    let truth = sim.grid.lock().unwrap().true_fibre_positions();
    let d: Vec<f64> = targets
        .iter()
        .zip(&truth)
        .filter_map(|(t, p)| t.map(|t| (*p - t).norm() * 1000.0))
        .collect();
    let rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt();
    (rms, d.iter().cloned().fold(0.0, f64::max), d.len())
}

async fn on_targets(
    sim: &mut Sim,
    inst: &Arc<Instrument>,
    dir: &std::path::Path,
) -> (Controller, Vec<Option<Point>>, planner::Move) {
    let driver = sim.connect().await;
    let db = StatusDb::open(dir).unwrap();
    let mut c = Controller::start(driver, db, inst.clone()).await.unwrap().0;
    let first = sim.grid.lock().unwrap().exposure();
    c.measure(&first).await.unwrap();
    c.initialise().await.unwrap();
    let set = inst.targets(None, 20.0, 5).unwrap();
    let problem = inst.problem(&set);
    let plan = inst.plan(&problem, Planner::Scrooge, 5).unwrap();
    c.move_to(&plan.mv, "observation").await.unwrap();
    let reached: Vec<Option<Point>> = (0..inst.layout.units.len())
        .map(|f| {
            problem
                .target(f)
                .filter(|_| plan.results[f].outcome == Outcome::Reached)
        })
        .collect();
    (c, reached, plan.mv)
}

#[tokio::test(start_paused = true)]
async fn one_correction_brings_the_true_fibres_within_microns_and_the_way_home_ends_at_the_datum() {
    let inst = instrument(37);
    let config = GridConfig {
        seed: 11,
        errors: ErrorModel::moons(),
        ..GridConfig::default()
    };
    let mut sim = Sim::with_config(inst.layout.clone(), config);
    let dir = tempfile::tempdir().unwrap();
    let (mut c, targets, blind) = on_targets(&mut sim, &inst, dir.path()).await;
    let (blind_rms, blind_max, n) = true_error(&sim, &targets);
    assert!(n > 20, "{n} FPUs on target");
    assert!(
        blind_rms > 15.0,
        "the blind move is tens of µm off: {blind_rms:.1} µm rms"
    );

    let seen = mean_exposure(&sim, 4);
    let report = c
        .correct(
            &targets,
            &sightings(&seen),
            CorrectionLimits::default(),
            &[],
        )
        .await
        .unwrap();
    assert!(report.corrected().len() > n / 2, "{:?}", report.adjustments);
    assert!(report.too_large().is_empty(), "{:?}", report.too_large());
    let (rms, max, _) = true_error(&sim, &targets);
    let seen = mean_exposure(&sim, 4);
    let again = c
        .correct(
            &targets,
            &sightings(&seen),
            CorrectionLimits::default(),
            &[],
        )
        .await
        .unwrap();
    let (rms2, max2, _) = true_error(&sim, &targets);
    assert!(again.too_large().is_empty());
    assert!(
        rms2 < rms && max2 < max,
        "a second correction: {rms2:.1} µm rms, {max2:.1} max"
    );
    assert!(
        rms < blind_rms / 3.0 && rms < 15.0 && max < blind_max / 2.0,
        "after one correction: {rms:.1} µm rms, {max:.1} max (blind {blind_rms:.1} rms, {blind_max:.1} max)"
    );

    // The way home: the last correction played backwards, the first and the blind move
    // uploaded reversed; each verified; every FPU back at its datum counts.
    let executed = [blind, report.motion.unwrap().0, again.motion.unwrap().0];
    let moves = c.return_over(&executed).await.unwrap();
    assert_eq!(moves.len(), 3);
    assert!(
        c.positions().iter().all(|p| *p == [0, 0]),
        "{:?}",
        c.positions()
    );
    c.shutdown().await.unwrap();
}

#[tokio::test(start_paused = true)]
async fn a_correction_above_the_bound_is_refused_and_reported() {
    let inst = instrument(19);
    let mut sim = Sim::new(inst.layout.clone(), vec![]);
    let dir = tempfile::tempdir().unwrap();
    let (mut c, targets, _) = on_targets(&mut sim, &inst, dir.path()).await;
    let before = c.positions();
    // Every FPU seen 0.4 mm off its target (as a wrong pose or lost steps would look).
    let mut seen = sim.grid.lock().unwrap().metrology_targets(0.0);
    for p in &mut seen {
        p[0].x += 0.4;
        p[1].x += 0.4;
    }
    let limits = CorrectionLimits::default();
    let report = c
        .correct(&targets, &sightings(&seen), limits, &[])
        .await
        .unwrap();
    let with_target = targets.iter().filter(|t| t.is_some()).count();
    assert_eq!(
        report.too_large().len(),
        with_target,
        "{:?}",
        report.adjustments
    );
    assert!(report.too_large().iter().all(|&(_, d)| d > limits.bound_mm));
    assert!(report.motion.is_none(), "nothing moves");
    assert_eq!(c.positions(), before);
    assert!(
        c.journal.iter().any(|l| l.contains("too far to correct")),
        "{:?}",
        c.journal
    );
    // Within the threshold: left alone.
    let seen = sim.grid.lock().unwrap().metrology_targets(0.0);
    let exact: Vec<Option<Sighting>> = targets
        .iter()
        .zip(sightings(&seen))
        .map(|(t, s)| match (t, s) {
            (Some(t), Some(s)) => Some(Sighting { fibre: *t, ..s }),
            (_, s) => s,
        })
        .collect();
    let report = c.correct(&targets, &exact, limits, &[]).await.unwrap();
    assert!(
        report
            .adjustments
            .iter()
            .all(|(_, _, a)| *a == Adjustment::Within)
    );
    c.shutdown().await.unwrap();
}
