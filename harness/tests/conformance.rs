//! The §5.2 conformance suite through a gateway of the simulator (virtual time): our
//! firmware passes every cell; and `fps fpu` / `fps conformance` over TCP.

mod common;

use std::sync::{Arc, Mutex};

use common::{Sim, fps};

use fps_app::observe::virtual_runtime;
use gateway_sim::{Grid, GridConfig};
use harness::conformance;

#[test]
fn the_simulated_firmware_passes_every_cell_of_the_table() {
    let cells = virtual_runtime().unwrap().block_on(async {
        let n = 24;
        let grid = Grid::new(
            focal_plane::grid::moons_like().central(n),
            GridConfig::default(),
        )
        .unwrap();
        let grid = Arc::new(Mutex::new(grid));
        let (mut d, _stop) = fps_app::session::link::connect_simulated(&grid)
            .await
            .unwrap();
        let fpus: Vec<usize> = (0..n).collect();
        conformance::run(&mut d, &fpus).await.unwrap()
    });
    assert_eq!(cells.len(), conformance::STATES.len() * 24);
    let failed: Vec<&conformance::Cell> = cells.iter().filter(|c| !c.pass).collect();
    assert!(
        failed.is_empty(),
        "{}\n{failed:#?}",
        conformance::table(&cells)
    );
}

#[test]
fn fps_fpu_and_fps_conformance_over_tcp() {
    let sim = Sim::start("24");
    // The subcommand, the gateways, then its own arguments (a command line ends `fps fpu`).
    let run = |args: &[&str]| {
        fps()
            .arg(args[0])
            .args(["--gateways", &sim.address, "--fpus", "24"])
            .args(&args[1..])
            .output()
            .unwrap()
    };
    let out = run(&["fpu", "--fpu", "3", "datum"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("FPU 3: FindDatum") && text.contains("FinishedDatum (seq 1): state AtDatum"),
        "{text}"
    );
    let out = run(&["fpu", "--broadcast", "0:0", "ping"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        text.lines().filter(|l| l.contains("PingFpu")).count(),
        24,
        "{text}"
    );
    let out = run(&["fpu", "--fpu", "3", "ustep", "3"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("1, 2, 4 or 8"));
    // The suite with its TCP stream captured (issue 16): every frame it sent and heard.
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("conformance.log");
    let out = run(&["conformance", "--candump", log.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("240 cells: all conform"), "{text}");
    let timeline = common::succeed(fps().arg("trace").arg(&log));
    // Rows: a command of the suite and the reply it must have drawn at least once.
    for (sent, answered) in [
        ("TX gw0-can0", "LOCK_UNIT seq"),
        ("RX gw0-can0", "LOCK_UNIT reply"),
        ("RX gw0-can0", "FINISHED_DATUM message"),
        ("RX gw0-can0", "CONFIG_MOTION reply"),
    ] {
        assert!(
            timeline
                .lines()
                .any(|l| l.contains(sent) && l.contains(answered)),
            "{sent} … {answered} not in the capture"
        );
    }
}
