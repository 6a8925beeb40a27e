//! Thirty FPUs on one vcan interface: ping, datum, a five-segment upload and a SYNC move
//! (the small test that shows the backend works before the whole grid tries).

use gateway_sim::GridConfig;
use gateway_sim::vcan::VcanGrid;

use super::driver::Driver;
use super::interfaces::Vcans;
use super::steps;

#[test]
#[ignore = "needs Linux CAN: run inside the VM by .ci/vm/vm-test.sh"]
fn gateway_and_thirty_fpus_on_vcan_ping_datum_and_move() {
    let vcans = Vcans::make("simcan", 1);
    let layout = focal_plane::grid::moons_like().central(30);
    let grid = VcanGrid::new(&layout, GridConfig::default(), &vcans.names).unwrap();
    let mut d = Driver::new(grid);
    steps::ping(&mut d, 30);
    steps::datum(&mut d, 30);
    let wf = [(62, 62), (150, 120), (250, 200), (150, 120), (62, 62)];
    steps::upload(&mut d, 30, &wf);
    let end = steps::end_of(&wf);
    steps::sync_move(&mut d, 30, end);
    println!("vcan: 30 FPUs pinged, datumed and moved to {end:?} over SocketCAN");
}
