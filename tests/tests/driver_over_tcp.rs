//! The controller's TCP driver against the simulator's TCP server, in real time.

use controller::driver::{
    DatumOptions, Dispatch, DriverConfig, DriverError, GridDriver, UploadOptions,
};
use fpu_firmware::wire::FpuState;
use gateway_sim::{Fault, Grid, GridConfig, Trigger, server};
use planner::model::rules::Limits;
use planner::model::waveform::Move;

async fn start(
    n: usize,
    faults: Vec<(Trigger, Fault)>,
) -> (Vec<std::net::SocketAddr>, tokio::sync::oneshot::Sender<()>) {
    let mut grid = Grid::new(
        focal_plane::grid::moons_like().central(n),
        GridConfig::default(),
    )
    .unwrap();
    for (t, f) in faults {
        grid.schedule_fault(t, f);
    }
    let listeners = server::bind(&grid, "127.0.0.1".parse().unwrap(), 0)
        .await
        .unwrap();
    let addrs = listeners.iter().map(|l| l.local_addr().unwrap()).collect();
    let (stop, rx) = tokio::sync::oneshot::channel();
    tokio::spawn(server::serve(grid, listeners, rx));
    (addrs, stop)
}

#[tokio::test]
async fn ping_datum_upload_and_move_over_tcp() {
    let (addrs, stop) = start(19, vec![]).await;
    let mut d = GridDriver::connect_tcp(&addrs, DriverConfig::new(19))
        .await
        .unwrap();
    d.ping(&[]).await.unwrap();
    assert!(
        d.core
            .fpus
            .iter()
            .all(|m| m.state == FpuState::Uninitialized)
    );
    d.find_datum(&DatumOptions::default(), &[]).await.unwrap();
    let mv = Move::direct(&[[0, 0]; 19], &[[3_000, 1_500]; 19], &Limits::default());
    // A waveform breaking the rules is refused before anything is sent.
    let mut bad = mv.waveforms.clone();
    bad[4][0] = [125, 0];
    let bad: Vec<(usize, Vec<[i32; 2]>)> = bad.into_iter().enumerate().collect();
    match d.config_motion(&bad, UploadOptions::default()).await {
        Err(DriverError::InvalidWaveform { fpu: 4, violation }) => assert_eq!(violation.segment, 0),
        other => panic!("{other:?}"),
    }
    assert!(
        d.core.fpus.iter().all(|m| m.state == FpuState::AtDatum),
        "nothing was sent"
    );
    let table: Vec<(usize, Vec<[i32; 2]>)> = mv.waveforms.iter().cloned().enumerate().collect();
    d.config_motion(&table, UploadOptions::default())
        .await
        .unwrap();
    d.execute(Dispatch::Sync, &[]).await.unwrap();
    assert!(d.core.fpus.iter().all(|m| m.steps == [3_000, 1_500]));
    // The same move again is refused: the FPUs are RESTING, not ready.
    assert_eq!(
        d.execute(Dispatch::Sync, &[]).await,
        Err(DriverError::NoMovableFpus)
    );
    stop.send(()).unwrap();
}

#[tokio::test]
async fn a_collision_mid_move_is_reported_as_such() {
    let faults = vec![(
        Trigger::OnReplyCode(2),
        Fault::ForceContact {
            a: 0,
            b: 1,
            on: true,
        },
    )];
    let (addrs, stop) = start(7, faults).await;
    let mut d = GridDriver::connect_tcp(&addrs, DriverConfig::new(7))
        .await
        .unwrap();
    d.find_datum(&DatumOptions::default(), &[]).await.unwrap();
    let mv = Move::direct(&[[0, 0]; 7], &[[2_000, 1_000]; 7], &Limits::default());
    let table: Vec<(usize, Vec<[i32; 2]>)> = mv.waveforms.iter().cloned().enumerate().collect();
    d.config_motion(&table, UploadOptions::default())
        .await
        .unwrap();
    match d.execute(Dispatch::Sync, &[]).await {
        Err(DriverError::Collision(fpus)) => assert_eq!(fpus, [0, 1]),
        other => panic!("{other:?}"),
    }
    stop.send(()).unwrap();
}

#[tokio::test]
async fn an_unreachable_gateway_is_a_clear_error() {
    let addr: std::net::SocketAddr = "127.0.0.1:9".parse().unwrap();
    match GridDriver::connect_tcp(&[addr], DriverConfig::new(3)).await {
        Err(DriverError::NoConnection { gateway: 0, .. }) => {}
        other => panic!("{:?}", other.map(|_| ())),
    }
    match GridDriver::connect_tcp(&[addr], DriverConfig::new(400)).await {
        Err(DriverError::InsufficientGateways { need: 2, given: 1 }) => {}
        other => panic!("{:?}", other.map(|_| ())),
    }
}

/// Issue 16, fix 1: a 10-FPU `fps sim` listens on three ports, like the instrument, so a
/// driver given the three default addresses connects (the real driver opens all three
/// and configures SYNC on each; ours needs only gateway 0 here and leaves the others).
#[tokio::test]
async fn a_ten_fpu_grid_takes_a_connect_to_three_addresses() {
    let (addrs, stop) = start(10, vec![]).await;
    assert_eq!(addrs.len(), 3);
    let mut d = GridDriver::connect_tcp(&addrs, DriverConfig::new(10))
        .await
        .unwrap();
    d.ping(&[]).await.unwrap();
    assert!(
        d.core
            .fpus
            .iter()
            .all(|f| f.state == FpuState::Uninitialized)
    );
    // The other two gateways accept a client of their own as well.
    for a in &addrs[1..] {
        let s = tokio::net::TcpStream::connect(a).await.unwrap();
        drop(s);
    }
    stop.send(()).unwrap();
}
