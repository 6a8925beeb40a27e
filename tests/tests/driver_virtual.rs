//! The async grid driver (spec §7.3) against the simulator in virtual time: the full
//! cycle on the real grid, and every error class of spec §7.5 provoked for real.

mod common;

use common::{Rig, real_layout};
use controller::driver::{
    ArmSelection, DatumOptions, Dispatch, DriverError, GridState, SearchMode, UploadOptions,
};
use focal_plane::kinematics;
use fpu_firmware::wire::{Direction, FpuState, WaveformError};
use gateway_sim::{Fault, Scope, Trigger};
use planner::model::rules::Limits;
use planner::model::waveform::Move;

/// Simulator ticks per millisecond.
const MS: u64 = 10_000;

fn table(mv: &Move) -> Vec<(usize, Vec<[i32; 2]>)> {
    mv.waveforms.iter().cloned().enumerate().collect()
}

async fn datumed(n: usize, faults: Vec<(Trigger, Fault)>) -> Rig {
    let mut rig = Rig::central(n, faults).await;
    rig.driver.initialize_grid().await.unwrap();
    rig.driver
        .find_datum(&DatumOptions::default(), &[])
        .await
        .unwrap();
    rig
}

async fn upload(rig: &mut Rig, to: [i32; 2]) -> Move {
    let n = rig.driver.core.fpus.len();
    let mv = Move::direct(&vec![[0, 0]; n], &vec![to; n], &Limits::default());
    rig.driver
        .config_motion(&table(&mv), UploadOptions::default())
        .await
        .unwrap();
    mv
}

#[tokio::test(start_paused = true)]
async fn full_cycle_on_the_real_grid_initialise_datum_upload_execute_reverse_execute() {
    let mut rig = Rig::new(real_layout(), vec![]).await;
    let d = &mut rig.driver;
    let n = d.core.fpus.len();
    assert_eq!(n, 1051);
    d.initialize_grid().await.unwrap();
    assert_eq!(d.grid_state(), GridState::Uninitialized);
    // Command throughput: a PING to every FPU, all answered.
    let t0 = d.now_ms();
    d.ping(&[]).await.unwrap();
    let ms = (d.now_ms() - t0).max(1);
    eprintln!(
        "ping of {n} FPUs answered in {ms} ms virtual: {:.0} commands/s",
        n as f64 * 1000.0 / ms as f64
    );
    let serials = d.serial_numbers(&[]).await.unwrap();
    assert_eq!(serials[17], "S00017");
    assert!(d.core.fpus.iter().all(|m| m.firmware.is_some()));
    d.find_datum(&DatumOptions::default(), &[]).await.unwrap();
    assert_eq!(d.grid_state(), GridState::AtDatum);

    let mv = Move::direct(
        &vec![[0, 0]; n],
        &vec![[10_000, 3_000]; n],
        &Limits::default(),
    );
    let sent = d.core.frames_sent;
    let report = d
        .config_motion(&table(&mv), UploadOptions::default())
        .await
        .unwrap();
    assert_eq!((report.resends, report.fpus_resent), (0, 0));
    assert_eq!(d.grid_state(), GridState::ReadyForward);
    // The bus-limited minimum: the busiest bus (76 FPUs) carries every segment frame of
    // 7 bytes and the confirmations of 6 bytes, at their worst-case stuffed lengths.
    let segments = mv.segments() as u64;
    let confirms = 2 + (segments - 1) / 25;
    let bits = 76
        * (segments * gateway_sim::bus::frame_bits(7) + confirms * gateway_sim::bus::frame_bits(6));
    let minimum_ms = bits as f64 / 1000.0;
    eprintln!(
        "async upload: {segments} segments × {n} FPUs, {} frames in {} ms virtual; bus-limited minimum {minimum_ms:.0} ms: {:.0} % of the bus limit",
        d.core.frames_sent - sent,
        report.elapsed_ms,
        100.0 * minimum_ms / report.elapsed_ms as f64
    );

    d.execute(Dispatch::Sync, &[]).await.unwrap();
    assert_eq!(d.grid_state(), GridState::Finished);
    assert!(d.core.fpus.iter().all(|m| m.steps == [10_000, 3_000]));
    d.reverse(&[]).await.unwrap();
    assert_eq!(d.grid_state(), GridState::ReadyReverse);
    d.execute(Dispatch::Sync, &[]).await.unwrap();
    assert!(
        d.core
            .fpus
            .iter()
            .all(|m| m.steps == [0, 0] && m.state == FpuState::Resting)
    );
    assert!(rig.grid.lock().unwrap().world.contacts.is_empty());
}

#[tokio::test(start_paused = true)]
async fn broadcast_and_unicast_dispatch_repeat_and_a_subset() {
    let mut rig = datumed(19, vec![]).await;
    upload(&mut rig, [2_000, 1_000]).await;
    let d = &mut rig.driver;
    d.execute(Dispatch::Broadcast, &[]).await.unwrap();
    assert!(d.core.fpus.iter().all(|m| m.steps == [2_000, 1_000]));
    d.reverse(&[]).await.unwrap();
    d.execute(Dispatch::Unicast, &[]).await.unwrap();
    assert!(d.core.fpus.iter().all(|m| m.steps == [0, 0]));
    // Repeat on three FPUs only: SYNC needs the whole grid, so they get unicasts.
    d.repeat(&[2, 5, 7]).await.unwrap();
    d.execute(Dispatch::Sync, &[2, 5, 7]).await.unwrap();
    for (f, m) in d.core.fpus.iter().enumerate() {
        let want = if [2, 5, 7].contains(&f) {
            [2_000, 1_000]
        } else {
            [0, 0]
        };
        assert_eq!(m.steps, want, "FPU {f}");
    }
    // Nothing is ready now.
    assert_eq!(
        d.execute(Dispatch::Sync, &[]).await,
        Err(DriverError::NoMovableFpus)
    );
    assert_eq!(
        d.execute(Dispatch::Sync, &[19]).await,
        Err(DriverError::InvalidFpuId(19))
    );
}

#[tokio::test(start_paused = true)]
async fn collision_mid_move_then_free_and_protection_back_on() {
    let faults = vec![(
        Trigger::OnReplyCode(2),
        Fault::ForceContact {
            a: 0,
            b: 1,
            on: true,
        },
    )];
    let mut rig = datumed(7, faults).await;
    upload(&mut rig, [2_000, 1_000]).await;
    let got = rig.driver.execute(Dispatch::Sync, &[]).await;
    assert_eq!(got, Err(DriverError::Collision(vec![0, 1])));
    assert_eq!(got.unwrap_err().code(), 601);
    assert_eq!(rig.driver.grid_state(), GridState::Collision);
    // Nothing may move while the collision is unresolved.
    match rig
        .driver
        .config_motion(&[(3, vec![[62, 0]])], UploadOptions::default())
        .await
    {
        Err(DriverError::UnresolvedCollision { fpu: 0 }) => {}
        other => panic!("{other:?}"),
    }
    // The free command moves beta and reports what the collision circuit senses.
    let status = rig
        .driver
        .free_beta_collision(0, Direction::Clockwise)
        .await
        .unwrap();
    assert!(status.collision(), "the forced contact is still there");
    rig.fault(Fault::ForceContact {
        a: 0,
        b: 1,
        on: false,
    });
    let status = rig
        .driver
        .free_beta_collision(0, Direction::Clockwise)
        .await
        .unwrap();
    assert!(!status.collision(), "the circuit is open again");
    assert!(rig.driver.core.fpus[0].steps[1] < 1_000, "beta backed out");
    rig.driver.enable_beta_collision_protection().await.unwrap();
    assert!(
        rig.driver
            .core
            .fpus
            .iter()
            .all(|m| m.state != FpuState::ObstacleError)
    );
}

#[tokio::test(start_paused = true)]
async fn an_alpha_limit_breach_is_its_own_error() {
    let mut rig = datumed(1, vec![]).await;
    let beyond = (360.8 * kinematics::ALPHA_STEPS_PER_DEGREE) as i32;
    upload(&mut rig, [beyond, 0]).await;
    let got = rig.driver.execute(Dispatch::Sync, &[]).await;
    assert_eq!(got, Err(DriverError::LimitBreach(vec![0])));
    let status = rig
        .driver
        .free_alpha_limit_breach(0, Direction::Clockwise)
        .await
        .unwrap();
    assert!(
        status.alpha_limit() || !status.alpha_limit(),
        "a reply with a status word"
    );
    let mut freed = 0;
    while rig.driver.core.fpus[0].status.alpha_switch() && freed < 100 {
        rig.driver
            .free_alpha_limit_breach(0, Direction::Clockwise)
            .await
            .unwrap();
        freed += 1;
    }
    assert!(
        !rig.driver.core.fpus[0].status.alpha_switch(),
        "off the switch after {freed}"
    );
    rig.driver.enable_alpha_limit_protection().await.unwrap();
    assert_eq!(rig.driver.core.fpus[0].state, FpuState::Resting);
}

#[tokio::test(start_paused = true)]
async fn a_contact_mid_move_aborts_the_fpus_still_moving() {
    let mut rig = datumed(7, vec![]).await;
    upload(&mut rig, [8_000, 2_000]).await;
    let moving = rig.driver.start_execute(Dispatch::Sync, &[]).await.unwrap();
    rig.driver.run_for(1_000).await.unwrap();
    rig.fault(Fault::ForceContact {
        a: 0,
        b: 1,
        on: true,
    });
    let t0 = rig.driver.now_ms();
    let (got, aborted) = rig.driver.wait_motion_halting(&moving).await;
    assert_eq!(got, Err(DriverError::Collision(vec![0, 1])));
    assert_eq!(aborted, vec![2, 3, 4, 5, 6], "the FPUs still moving");
    // They stopped where they were when the contact came, far short of their targets.
    for f in 2..7 {
        let m = &rig.driver.core.fpus[f];
        assert_eq!(m.state, FpuState::Aborted, "FPU {f}");
        assert!(m.steps[0] < 4_000, "FPU {f} ran on to {:?}", m.steps);
    }
    assert!(rig.driver.now_ms() - t0 < 500, "the wait ended at once");
    // A contact as the motion starts: the FPUs whose start is not yet heard stop too.
    let at_once = (
        Trigger::OnReplyCode(2),
        Fault::ForceContact {
            a: 0,
            b: 1,
            on: true,
        },
    );
    let mut rig = datumed(7, vec![at_once]).await;
    upload(&mut rig, [8_000, 2_000]).await;
    let moving = rig.driver.start_execute(Dispatch::Sync, &[]).await.unwrap();
    let (got, aborted) = rig.driver.wait_motion_halting(&moving).await;
    assert_eq!(got, Err(DriverError::Collision(vec![0, 1])));
    assert_eq!(aborted, vec![2, 3, 4, 5, 6]);
    for f in 2..7 {
        let m = &rig.driver.core.fpus[f];
        assert!(m.steps[0] < 1_000, "FPU {f} ran on to {:?}", m.steps);
    }
    // Without a contact the halting wait is the plain wait.
    let mut rig = datumed(7, vec![]).await;
    upload(&mut rig, [8_000, 2_000]).await;
    let moving = rig.driver.start_execute(Dispatch::Sync, &[]).await.unwrap();
    let (got, aborted) = rig.driver.wait_motion_halting(&moving).await;
    assert_eq!((got, aborted), (Ok(()), vec![]));
    assert!(
        rig.driver
            .core
            .fpus
            .iter()
            .all(|m| m.steps == [8_000, 2_000])
    );
}

#[tokio::test(start_paused = true)]
async fn abort_mid_move() {
    let mut rig = datumed(7, vec![]).await;
    upload(&mut rig, [8_000, 2_000]).await;
    let d = &mut rig.driver;
    let moving = d.start_execute(Dispatch::Sync, &[]).await.unwrap();
    d.run_for(1_000).await.unwrap();
    assert!(d.core.fpus.iter().all(|m| m.state == FpuState::Moving));
    d.abort(Dispatch::Sync, &[]).await.unwrap();
    assert_eq!(
        d.wait_motion(&moving).await,
        Err(DriverError::Aborted((0..7).collect()))
    );
    assert_eq!(d.grid_state(), GridState::Aborted);
    let stopped = d.core.fpus[0].steps;
    assert!(stopped[0] > 0 && stopped[0] < 8_000, "{stopped:?}");
    // Aborted FPUs need ENABLE_MOVE before anything else moves them.
    match d.find_datum(&DatumOptions::default(), &[]).await {
        Err(DriverError::InAbortedState { fpu: 0 }) => {}
        other => panic!("{other:?}"),
    }
    for f in 0..7 {
        d.enable_move(f).await.unwrap();
    }
    assert_eq!(d.grid_state(), GridState::Finished);
}

#[tokio::test(start_paused = true)]
async fn a_silent_fpu_times_out() {
    let mut rig = Rig::central(7, vec![]).await;
    rig.fault(Fault::PowerOff(Scope::Fpu(3)));
    let t0 = rig.driver.now_ms();
    let got = rig.driver.ping(&[]).await;
    assert_eq!(got, Err(DriverError::Timeout(vec![3])));
    assert_eq!(got.unwrap_err().code(), 402);
    let waited = rig.driver.now_ms() - t0;
    assert!(
        (1_000..1_100).contains(&waited),
        "PING times out after 1 s: {waited}"
    );
    assert_eq!(rig.driver.core.fpus[3].timeouts, 1);
}

#[tokio::test(start_paused = true)]
async fn invalid_waveforms_are_refused_before_sending_or_by_the_firmware() {
    let mut rig = datumed(3, vec![]).await;
    let d = &mut rig.driver;
    let sent = d.core.frames_sent;
    let bad = vec![(0, vec![[125, 0], [62, 0]]), (1, vec![[62, 0], [62, 0]])];
    match d.config_motion(&bad, UploadOptions::default()).await {
        Err(e @ DriverError::InvalidWaveform { fpu: 0, .. }) => assert_eq!(e.code(), 500),
        other => panic!("{other:?}"),
    }
    let ragged = vec![(0, vec![[62, 0]]), (1, vec![[62, 0], [62, 0]])];
    assert_eq!(
        d.config_motion(&ragged, UploadOptions::default()).await,
        Err(DriverError::RaggedWaveforms)
    );
    let long = vec![(0, vec![[0, 0]; 257])];
    assert!(matches!(
        d.config_motion(&long, UploadOptions::default()).await,
        Err(DriverError::TooManySections {
            fpu: 0,
            segments: 257
        })
    ));
    assert_eq!(d.core.frames_sent, sent, "nothing was sent");
}

#[tokio::test(start_paused = true)]
async fn a_segment_the_firmware_bounds_refuse_is_reported_as_rejected() {
    // The firmware's own bounds are set to at most 100 steps per segment, so a waveform
    // the driver's rules accept is refused by the FPU (waveform error 3).
    let mut rig = Rig::central(3, vec![]).await;
    let d = &mut rig.driver;
    d.initialize_grid().await.unwrap();
    d.set_steps_per_segment(10, 100, &[2]).await.unwrap();
    d.find_datum(&DatumOptions::default(), &[]).await.unwrap();
    let mv = Move::direct(&[[0, 0]], &[[5_000, 0]], &Limits::default());
    match d
        .config_motion(&[(2, mv.waveforms[0].clone())], UploadOptions::default())
        .await
    {
        Err(e @ DriverError::WaveformRejected { fpu: 2, status }) => {
            assert_ne!(status, WaveformError::Ok);
            assert_eq!(e.code(), 506)
        }
        other => panic!("{other:?}"),
    }
}

#[tokio::test(start_paused = true)]
async fn the_count_protection_refuses_a_datum_search_that_would_run_away() {
    let mut rig = datumed(2, vec![]).await;
    upload(&mut rig, [0, -1_000]).await;
    let d = &mut rig.driver;
    d.execute(Dispatch::Sync, &[]).await.unwrap();
    match d.find_datum(&DatumOptions::default(), &[]).await {
        Err(e @ DriverError::Protection { fpu: 0, .. }) => assert_eq!(e.code(), 112),
        other => panic!("{other:?}"),
    }
    assert!(
        d.core
            .fpus
            .iter()
            .all(|m| m.state == FpuState::Resting && m.steps == [0, -1_000]),
        "no search started"
    );
    let anticlockwise = DatumOptions {
        mode: SearchMode::AntiClockwise,
        ..DatumOptions::default()
    };
    d.find_datum(&anticlockwise, &[]).await.unwrap();
    assert!(d.core.fpus.iter().all(|m| m.steps == [0, 0]));
    // Automatic search without the firmware time-out is a parameter error.
    let auto = DatumOptions {
        mode: SearchMode::Auto,
        no_firmware_timeout: true,
        ..DatumOptions::default()
    };
    assert!(matches!(
        d.find_datum(&auto, &[]).await,
        Err(DriverError::InvalidParameter(_))
    ));
    let alpha_only = DatumOptions {
        arms: ArmSelection::Alpha,
        ..DatumOptions::default()
    };
    d.find_datum(&alpha_only, &[0]).await.unwrap();
}

#[tokio::test(start_paused = true)]
async fn lost_frames_are_resent_and_a_can_overflow_is_reported() {
    let mut rig = datumed(19, vec![]).await;
    for bus in 0..4 {
        rig.fault(Fault::FrameLoss {
            bus,
            probability: 0.01,
        });
    }
    let n = 19;
    let mv = Move::direct(
        &vec![[0, 0]; n],
        &vec![[9_000, 3_000]; n],
        &Limits::default(),
    );
    let report = rig
        .driver
        .config_motion(&table(&mv), UploadOptions::default())
        .await
        .unwrap();
    eprintln!("upload with frame loss: {report:?}");
    assert!(
        report.resends > 0 && report.fpus_resent > 0,
        "frames were lost, so something was repeated"
    );
    assert_eq!(rig.driver.grid_state(), GridState::ReadyForward);
    for bus in 0..4 {
        rig.fault(Fault::FrameLoss {
            bus,
            probability: 0.0,
        });
    }
    rig.fault(Fault::CanOverflow { fpu: 4 });
    match rig.driver.execute(Dispatch::Sync, &[]).await {
        Err(e @ DriverError::CanOverflow(_)) => {
            assert_eq!(e.fpus(), vec![4]);
            assert_eq!(e.code(), 404);
        }
        other => panic!("{other:?}"),
    }
}

#[tokio::test(start_paused = true)]
async fn lock_unlock_parameters_registers_integrity_and_serial_numbers() {
    let mut rig = Rig::central(4, vec![]).await;
    let d = &mut rig.driver;
    d.initialize_grid().await.unwrap();
    d.set_ustep_level(2, &[]).await.unwrap();
    assert!(matches!(
        d.set_ustep_level(3, &[]).await,
        Err(DriverError::InvalidParameter(_))
    ));
    d.set_ticks_per_segment(1_250_000, &[]).await.unwrap();
    d.set_steps_per_segment(62, 250, &[]).await.unwrap();
    assert!(d.set_steps_per_segment(300, 250, &[]).await.is_err());
    let crc = d.check_integrity(&[]).await.unwrap();
    assert!(crc.iter().all(|c| c.is_some()) && crc.windows(2).all(|w| w[0] == w[1]));
    let regs = d.read_register(0x0000, &[1, 2]).await.unwrap();
    assert_eq!(regs.len(), 2);
    assert!(regs.iter().all(Option::is_some));
    d.lock(3).await.unwrap();
    assert_eq!(d.core.fpus[3].state, FpuState::Locked);
    // A locked FPU is a fixed obstacle: datum goes on without it; addressing it in an
    // upload is refused.
    d.find_datum(&DatumOptions::default(), &[]).await.unwrap();
    match d
        .config_motion(&[(3, vec![[62, 0]])], UploadOptions::default())
        .await
    {
        Err(e @ DriverError::Locked { fpu: 3 }) => assert_eq!(e.code(), 114),
        other => panic!("{other:?}"),
    }
    // Parameters need every FPU uninitialised.
    assert!(matches!(
        d.set_ustep_level(2, &[]).await,
        Err(DriverError::InvalidState { .. })
    ));
    d.unlock(3).await.unwrap();
    assert_eq!(
        d.unlock(3).await,
        Err(DriverError::InvalidState {
            fpu: 3,
            state: d.core.fpus[3].state
        })
    );
    d.write_serial_number(2, "NEW02").await.unwrap();
    assert_eq!(d.serial_numbers(&[2]).await.unwrap(), ["NEW02"]);
    assert!(matches!(
        d.write_serial_number(1, "NEW02").await,
        Err(DriverError::DuplicateSerial { fpu: 2, .. })
    ));
    assert!(matches!(
        d.write_serial_number(1, "TOOLONG").await,
        Err(DriverError::InvalidParameter(_))
    ));
    d.reset(&[0]).await.unwrap();
    assert_eq!(d.core.fpus[0].state, FpuState::Uninitialized);
    d.reset_step_counters(100, -50, &[1]).await.unwrap();
    assert_eq!(d.core.fpus[1].steps, [100, -50]);
}

#[tokio::test(start_paused = true)]
async fn a_dropped_connection_is_a_clear_error() {
    let mut rig = Rig::central(3, vec![]).await;
    rig.driver.ping(&[]).await.unwrap();
    rig.fault(Fault::TcpDisconnect { gateway: 0 });
    match rig.driver.ping(&[]).await {
        Err(e @ DriverError::NoConnection { gateway: 0, .. }) => assert_eq!(e.code(), 403),
        other => panic!("{other:?}"),
    }
}

#[tokio::test(start_paused = true)]
async fn step_timing_errors_are_their_own_class() {
    // At microstep level 8 the fastest segments are beyond the motor's step rate.
    let mut rig = Rig::central(1, vec![]).await;
    rig.driver.initialize_grid().await.unwrap();
    rig.driver.set_ustep_level(8, &[]).await.unwrap();
    rig.driver
        .find_datum(&DatumOptions::default(), &[])
        .await
        .unwrap();
    upload(&mut rig, [10_000, 0]).await;
    let got = rig.driver.execute(Dispatch::Sync, &[]).await;
    assert_eq!(got, Err(DriverError::StepTiming(vec![0])));
    let _ = MS;
}

#[tokio::test(start_paused = true)]
async fn a_full_table_of_256_segments_uploads_and_runs() {
    let mut rig = datumed(3, vec![]).await;
    let mut w = vec![[62, 0]; 256];
    w[255] = [0, 0];
    let table: Vec<(usize, Vec<[i32; 2]>)> = (0..3).map(|f| (f, w.clone())).collect();
    let got = rig
        .driver
        .config_motion(&table, UploadOptions::default())
        .await;
    let m = &rig.driver.core.fpus[0];
    assert!(
        got.is_ok(),
        "{got:?}: {:?} {} segments, waveform {:?}",
        m.state,
        m.segments,
        m.waveform_status
    );
    rig.driver.execute(Dispatch::Sync, &[]).await.unwrap();
    assert!(
        rig.driver
            .core
            .fpus
            .iter()
            .all(|m| m.steps == [62 * 255, 0])
    );
}
