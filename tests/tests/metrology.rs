//! Metrology through the controller: the network camera client against the simulator's
//! camera (real time, real TCP), and a sighting several poses fit leaving an UNKNOWN FPU
//! UNKNOWN with a journal line that says why (virtual time).

mod common;

use std::sync::{Arc, Mutex};

use common::Sim;
use controller::control::Controller;
use controller::db::{Interval, StatusDb};
use controller::metrology::{Camera, Exposures, TcpCamera};
use gateway_sim::{Grid, GridConfig, camera};
use planner::instrument::Instrument;

#[tokio::test]
async fn the_tcp_camera_reads_every_fpu_of_the_simulators_camera() {
    let n = 9;
    let layout = focal_plane::grid::moons_like().central(n);
    let grid = Arc::new(Mutex::new(
        Grid::new(layout, GridConfig::default()).unwrap(),
    ));
    let listener = camera::bind("127.0.0.1".parse().unwrap(), 0).await.unwrap();
    let address = listener.local_addr().unwrap();
    tokio::spawn(camera::serve(grid.clone(), n, listener, camera::SIGMA_MM));
    let mut cam = TcpCamera::connect(address).await.unwrap();
    assert_eq!(cam.fpus, n);
    for _ in 0..2 {
        let seen = cam.measure().await.unwrap();
        assert_eq!(seen.len(), n);
        assert!(seen.iter().all(|s| s.is_some_and(|s| s.target.is_some())));
    }
    // A port that is no camera: refused by its greeting, naming the address.
    let other = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let at = other.local_addr().unwrap();
    tokio::spawn(async move {
        use tokio::io::AsyncWriteExt;
        let (mut s, _) = other.accept().await.unwrap();
        let _ = s.write_all(b"HTTP/1.0 200 OK\r\n").await;
    });
    let e = TcpCamera::connect(at).await.err().unwrap().to_string();
    assert!(
        e.contains(&at.to_string()) && e.contains("camera's port"),
        "{e}"
    );
}

/// A controller started on a fresh database and the central `n` FPUs of a simulated grid.
async fn started(n: usize) -> (Controller, Sim, tempfile::TempDir, Arc<Instrument>) {
    let inst = Arc::new(Instrument::of(focal_plane::grid::moons_like().central(n)).unwrap());
    let mut sim = Sim::new(inst.layout.clone(), vec![]);
    let dir = tempfile::tempdir().unwrap();
    let db = StatusDb::open(dir.path()).unwrap();
    let (c, report) = Controller::start(sim.connect().await, db, inst.clone())
        .await
        .unwrap();
    assert_eq!(report.new.len(), n);
    (c, sim, dir, inst)
}

#[tokio::test(start_paused = true)]
async fn a_sighting_the_last_known_interval_cannot_place_leaves_the_fpu_unknown() {
    let n = 7;
    let (mut c, sim, _dir, _) = started(n).await;
    // FPU 3 was last known anywhere on a full alpha turn: at the datum (alpha −180°) the
    // camera cannot tell −180° from +180°, and the database does not decide.
    let serial = c.serials[3].clone();
    c.db.update(&[&serial], (0.0, 0.0), |_, r| {
        r.alpha = Interval {
            lo: -180.0,
            hi: 180.0,
        };
        r.beta = Interval { lo: 0.0, hi: 10.0 };
    })
    .unwrap();
    // A camera of another grid is refused, naming both counts.
    let mut wrong = Exposures(|| vec![None; 5]);
    let e = c.measure_with(&mut wrong).await.err().unwrap().to_string();
    assert!(e.contains("sees 5 FPUs, the grid has 7"), "{e}");
    let grid = sim.grid.clone();
    let mut camera = Exposures(move || {
        grid.lock()
            .unwrap()
            .metrology_targets(gateway_sim::camera::SIGMA_MM)
            .into_iter()
            .map(|[fibre, target]| {
                Some(focal_plane::metrology::Sighting {
                    fibre,
                    target: Some(target),
                })
            })
            .collect()
    });
    let m = c.measure_with(&mut camera).await.unwrap();
    assert_eq!(m.ambiguous, vec![3], "{m:?}");
    assert_eq!(m.restored.len(), n - 1);
    assert!(c.knowledge[3].unknown && !c.status().known);
    let line = c
        .journal
        .iter()
        .find(|l| l.contains("does not decide"))
        .expect("the journal says why");
    assert!(
        line.contains(" or ") && line.contains("still UNKNOWN"),
        "{line}"
    );
    // With the interval narrowed to where it was (the low end), it is restored.
    c.db.update(&[&serial], (0.0, 0.0), |_, r| {
        r.alpha = Interval {
            lo: -180.0,
            hi: -170.0,
        };
    })
    .unwrap();
    let m = c.measure(&sim.metrology()).await.unwrap();
    assert_eq!(m.restored, vec![3], "{m:?}");
    assert!(c.status().known);
    assert!(c.positions()[3][0].abs() < 200, "{:?}", c.positions()[3]);
}

#[tokio::test(start_paused = true)]
async fn one_exposure_off_the_counts_is_looked_at_again_before_anything_is_corrected() {
    let (mut c, sim, _dir, inst) = started(7).await;
    let exact = |grid: &Arc<Mutex<Grid>>| {
        grid.lock()
            .unwrap()
            .metrology_targets(0.0)
            .into_iter()
            .map(|[fibre, target]| {
                Some(focal_plane::metrology::Sighting {
                    fibre,
                    target: Some(target),
                })
            })
            .collect::<Vec<_>>()
    };
    let grid = sim.grid.clone();
    c.measure_with(&mut Exposures(move || exact(&grid)))
        .await
        .unwrap();
    assert!(c.status().known);
    // FPU 2's fibre seen 80 µm off in the first exposure only (what the camera's noise
    // does about once in 270 000 sightings): a second look, the mean 40 µm off, agrees.
    let (grid, mut k) = (sim.grid.clone(), 0);
    let mut camera = Exposures(move || {
        let mut seen = exact(&grid);
        if k == 0 {
            let s = seen[2].as_mut().unwrap();
            s.fibre = s.fibre + focal_plane::Point::new(0.08, 0.0);
        }
        k += 1;
        seen
    });
    let before = c.positions();
    let m = c.measure_with(&mut camera).await.unwrap();
    assert!(m.corrected.is_empty(), "{m:?}");
    assert_eq!(c.positions(), before);
    assert!(
        c.journal
            .iter()
            .any(|l| l.contains("a second exposure taken")),
        "{:?}",
        c.journal
    );
    // Seen half a degree of alpha away in every exposure (lost steps): corrected.
    let arms = focal_plane::kinematics::Arms::of_layout(&inst.layout)[2];
    let mut lost = planner::check::verify::angles_of(c.positions()[2]);
    lost.alpha += 0.5;
    let grid = sim.grid.clone();
    let mut camera = Exposures(move || {
        let mut seen = exact(&grid);
        seen[2] = Some(focal_plane::metrology::Sighting {
            fibre: arms.fibre(lost),
            target: Some(arms.metrology_target(lost)),
        });
        seen
    });
    let m = c.measure_with(&mut camera).await.unwrap();
    assert_eq!(
        m.corrected.iter().map(|c| c.0).collect::<Vec<_>>(),
        [2],
        "{m:?}"
    );
}
