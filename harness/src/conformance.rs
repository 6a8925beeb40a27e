//! The command × state conformance suite of spec §5.2, run through any gateway: each
//! FPU under test is brought into a state by the commands an operator would send, then
//! receives one command; its reply's error code and state are compared with the table.
//! The expectations are written here from the spec, independently of our firmware.
//!
//! Every FPU of the selection takes a different command in the same round (all moves are
//! the same small alpha turn from the datum, so FPUs at the same angles cannot touch), so a
//! full table takes one round per state. OBSTACLE_ERROR is not provoked: reaching it
//! needs a collision or a limit breach.

use std::collections::BTreeMap;

use controller::driver::{Event, GridDriver};
use fpu_firmware::wire::{
    Code, DatumFlags, Direction, ErrorCode, FpuState, Reply, ReplyBody, Request, SegmentFlags,
    SegmentWord,
};
use serde::Serialize;

use ErrorCode as E;
use FpuState::*;

/// The states a round can set up.
pub const STATES: [FpuState; 10] = [
    Uninitialized,
    Locked,
    DatumSearch,
    AtDatum,
    Loading,
    ReadyForward,
    ReadyReverse,
    Moving,
    Resting,
    Aborted,
];

/// One cell of the table.
#[derive(Debug, Clone, Serialize)]
pub struct Cell {
    /// The state the FPU was in.
    pub state: String,
    /// The command.
    pub command: String,
    /// The FPU that took it.
    pub fpu: usize,
    /// What the table allows: error codes and states after.
    pub expected: String,
    /// What came back.
    pub got: String,
    /// Whether it matched.
    pub pass: bool,
}

/// Every command with parameters valid in at least one state.
fn commands(serial: [u8; 6]) -> Vec<Request> {
    let word = |v| SegmentWord::from_steps(v, 62).expect("fits");
    vec![
        Request::PingFpu,
        Request::ConfigMotion {
            flags: SegmentFlags {
                first: true,
                last: false,
                confirm: true,
            },
            alpha: word(62),
            beta: word(0),
        },
        Request::ExecuteMotion,
        Request::AbortMotion,
        Request::LockUnit,
        Request::UnlockUnit,
        Request::ReadRegister { address: 0 },
        Request::ResetFpu,
        Request::FindDatum(DatumFlags::default()),
        Request::ResetStepCounter { alpha: 0, beta: 0 },
        Request::RepeatMotion,
        Request::ReverseMotion,
        Request::EnableBetaCollisionProtection,
        Request::FreeBetaCollision(Direction::AntiClockwise),
        Request::SetUstepLevel(1),
        Request::GetFirmwareVersion,
        Request::CheckIntegrity,
        Request::FreeAlphaLimitBreach(Direction::AntiClockwise),
        Request::EnableAlphaLimitProtection,
        Request::SetTicksPerSegment(1_250_000),
        Request::SetStepsPerSegment { min: 62, max: 251 },
        Request::EnableMove,
        Request::ReadSerialNumber,
        Request::WriteSerialNumber(serial),
    ]
}

/// What spec §5.2 allows: error codes, and states the reply may report (empty: any).
fn expected(state: FpuState, code: Code) -> (Vec<ErrorCode>, Vec<FpuState>) {
    let same = vec![state];
    let busy = matches!(state, Moving | DatumSearch);
    let ok_or = |ok: bool, ok_state: Vec<FpuState>, err: ErrorCode| {
        if ok {
            (vec![E::Ok], ok_state)
        } else {
            (vec![err], vec![state])
        }
    };
    match code {
        Code::PingFpu | Code::ReadRegister => (vec![E::Ok], same),
        Code::ConfigMotion => match state {
            Locked => (vec![E::Ignored], same),
            AtDatum | Loading | ReadyForward | ReadyReverse | Resting => {
                (vec![E::Ok], vec![Loading])
            }
            _ => (vec![E::InvalidCommand], same),
        },
        Code::ExecuteMotion => match state {
            Locked => (vec![E::Ignored], same),
            ReadyForward | ReadyReverse => (vec![E::Ok], vec![Moving]),
            // "not ready: err 5; running or other state: err 3".
            Moving | DatumSearch => (vec![E::InvalidCommand], same),
            _ => (vec![E::WaveformNotReady, E::InvalidCommand], same),
        },
        Code::AbortMotion => match state {
            Moving | DatumSearch => (vec![E::Ok], vec![Aborted, state]),
            Loading | ReadyForward | ReadyReverse | Resting => (vec![E::Ok], vec![Resting]),
            _ => (vec![E::Ignored], same),
        },
        Code::LockUnit => match state {
            Locked => (vec![E::Ignored], same),
            Moving | DatumSearch => (vec![E::InvalidCommand], same),
            _ => (vec![E::Ok], vec![Locked]),
        },
        Code::UnlockUnit => match state {
            Locked => (
                vec![E::Ok],
                vec![Uninitialized, AtDatum, Resting, ReadyForward, ReadyReverse],
            ),
            _ => (vec![E::Ignored], same),
        },
        Code::ResetFpu => (vec![E::Ok], vec![Uninitialized]),
        Code::FindDatum => match state {
            Locked => (vec![E::Ignored], same),
            Uninitialized | AtDatum | ReadyForward | ReadyReverse | Resting => {
                (vec![E::Ok], vec![DatumSearch])
            }
            _ => (vec![E::InvalidCommand], same),
        },
        Code::ResetStepCounter => match state {
            Locked => (vec![E::Ignored], same),
            Moving | DatumSearch => (vec![E::InvalidCommand], same),
            _ => (vec![E::Ok], vec![]),
        },
        Code::RepeatMotion => match state {
            ReadyReverse | Resting => (vec![E::Ok], vec![ReadyForward]),
            ReadyForward | Locked => (vec![E::Ignored], same),
            // An aborted waveform is invalid: "no valid waveform: err 5".
            _ => (vec![E::InvalidCommand, E::WaveformNotReady], same),
        },
        Code::ReverseMotion => match state {
            ReadyForward | Resting => (vec![E::Ok], vec![ReadyReverse]),
            ReadyReverse | Locked => (vec![E::Ignored], same),
            _ => (vec![E::InvalidCommand, E::WaveformNotReady], same),
        },
        // "any (sim) → RESTING"; a real firmware would sensibly act only in OBSTACLE_ERROR.
        Code::EnableBetaCollisionProtection | Code::EnableAlphaLimitProtection => {
            (vec![E::Ok, E::Ignored, E::InvalidCommand], vec![])
        }
        Code::FreeBetaCollision | Code::FreeAlphaLimitBreach => match state {
            Locked => (vec![E::Ignored], same),
            _ => (vec![E::InvalidCommand], same),
        },
        Code::SetUstepLevel | Code::SetTicksPerSegment | Code::SetStepsPerSegment => {
            ok_or(state == Uninitialized, same.clone(), E::Ignored)
        }
        Code::CheckIntegrity => ok_or(
            !busy && !matches!(state, ReadyForward | ReadyReverse),
            same.clone(),
            E::InvalidCommand,
        ),
        Code::EnableMove => match state {
            Aborted | Uninitialized | Resting | ReadyForward | ReadyReverse => {
                (vec![E::Ok], vec![Resting])
            }
            Moving | DatumSearch => (vec![E::InvalidCommand], same),
            _ => (vec![E::Ignored], same),
        },
        // Replies without state or error: a reply is all the table asks.
        Code::GetFirmwareVersion | Code::ReadSerialNumber => (vec![], vec![]),
        Code::WriteSerialNumber => (vec![E::Ok], vec![]),
    }
}

/// The small move every FPU of a round makes: 4 segments of 62 alpha steps (0.5 s, well
/// inside the datum search's 500 steps, so the next round's datum finds home).
fn waveform() -> Vec<[i32; 2]> {
    vec![[62, 0]; 4]
}

/// Reset and datum: every FPU of `fpus` home at AT_DATUM. An FPU that a command under
/// test stopped on its alpha switch (a reset mid-search) refuses the datum (0xD): a small
/// move breaches the switch (it doubles as the limit switch), the free command backs it
/// off, protection goes back on, and the datum follows.
async fn home(d: &mut GridDriver, fpus: &[usize]) -> Result<(), String> {
    all(d, fpus, Request::ResetFpu).await?;
    all(d, fpus, Request::FindDatum(DatumFlags::default())).await?;
    let stuck: Vec<usize> = fpus
        .iter()
        .copied()
        .filter(|&f| d.core.fpus[f].state != AtDatum)
        .collect();
    if stuck.is_empty() {
        return Ok(());
    }
    all(d, &stuck, Request::EnableMove).await?;
    let off = vec![[62, 0]; 2];
    let table: Vec<(usize, &[[i32; 2]])> = stuck.iter().map(|&f| (f, off.as_slice())).collect();
    d.core
        .upload(&table)
        .map_err(fps_app::report::words::oversized_step)?;
    d.settle().await.map_err(|e| e.to_string())?;
    all(d, &stuck, Request::ExecuteMotion).await?;
    for _ in 0..50 {
        let on: Vec<usize> = stuck
            .iter()
            .copied()
            .filter(|&f| {
                d.core.fpus[f].state == ObstacleError && d.core.fpus[f].status.alpha_switch()
            })
            .collect();
        if on.is_empty() {
            break;
        }
        all(
            d,
            &on,
            Request::FreeAlphaLimitBreach(Direction::AntiClockwise),
        )
        .await?;
    }
    all(d, &stuck, Request::EnableAlphaLimitProtection).await?;
    all(d, &stuck, Request::FindDatum(DatumFlags::default())).await?;
    match stuck.iter().find(|&&f| d.core.fpus[f].state != AtDatum) {
        Some(&f) => Err(format!(
            "FPU {f} does not find its datum ({:?}, error {:?}): the suite cannot set it up",
            d.core.fpus[f].state, d.core.fpus[f].last_error
        )),
        None => Ok(()),
    }
}

/// Sends `request` to every FPU of `fpus` and waits for the replies.
async fn all(d: &mut GridDriver, fpus: &[usize], request: Request) -> Result<(), String> {
    for &f in fpus {
        d.core.send(f, request);
    }
    d.settle().await.map_err(|e| format!("setting up: {e}"))
}

/// Brings `fpus` into `state`; the command under test follows at once (Moving and
/// DatumSearch are caught early in their motion).
async fn set_up(d: &mut GridDriver, fpus: &[usize], state: FpuState) -> Result<(), String> {
    home(d, fpus).await?;
    if state == Uninitialized {
        return all(d, fpus, Request::ResetFpu).await;
    }
    let upload = |d: &mut GridDriver| {
        let w = waveform();
        let table: Vec<(usize, &[[i32; 2]])> = fpus.iter().map(|&f| (f, w.as_slice())).collect();
        d.core
            .upload(&table)
            .map_err(fps_app::report::words::oversized_step)
    };
    match state {
        Locked => all(d, fpus, Request::LockUnit).await?,
        DatumSearch => {
            // From the end of the small move the search travels ~250 steps (~0.5 s).
            upload(d)?;
            d.settle().await.map_err(|e| e.to_string())?;
            all(d, fpus, Request::ExecuteMotion).await?;
            for &f in fpus {
                d.core.send(f, Request::FindDatum(DatumFlags::default()));
            }
            d.run_for(20).await.map_err(|e| e.to_string())?;
        }
        AtDatum => {}
        Loading => {
            let w = waveform();
            for &f in fpus {
                d.core.segment(f, &w, 0);
            }
            d.settle().await.map_err(|e| e.to_string())?;
        }
        ReadyForward | ReadyReverse | Moving | Resting | Aborted => {
            upload(d)?;
            d.settle().await.map_err(|e| e.to_string())?;
            if state != ReadyForward {
                for &f in fpus {
                    d.core.send(f, Request::ExecuteMotion);
                }
                // Caught early in its 0.5 s of motion.
                d.run_for(100).await.map_err(|e| e.to_string())?;
                match state {
                    Moving => {}
                    Aborted => all(d, fpus, Request::AbortMotion).await?,
                    _ => {
                        d.settle().await.map_err(|e| e.to_string())?;
                        if state == ReadyReverse {
                            all(d, fpus, Request::ReverseMotion).await?;
                        }
                    }
                }
            }
        }
        _ => return Err(format!("state {state:?} is not set up by the suite")),
    }
    Ok(())
}

fn reply_to(events: &[Event], fpu: usize, code: Code) -> Option<Reply> {
    events.iter().find_map(|e| match e {
        Event::Reply { fpu: f, reply } if *f == fpu && reply.command() == Some(code) => {
            Some(*reply)
        }
        _ => None,
    })
}

/// Runs the table on `fpus` (at least one) and brings them back to their datum; returns
/// every cell.
pub async fn run(d: &mut GridDriver, fpus: &[usize]) -> Result<Vec<Cell>, String> {
    if fpus.is_empty() {
        return Err("conformance needs at least one FPU".into());
    }
    d.ping(fpus).await.map_err(|e| e.to_string())?;
    let serials = d.serial_numbers(fpus).await.map_err(|e| e.to_string())?;
    let serial_of: BTreeMap<usize, [u8; 6]> = fpus
        .iter()
        .zip(&serials)
        .map(|(&f, s)| {
            let mut b = [0u8; 6];
            b[..s.len().min(6)].copy_from_slice(&s.as_bytes()[..s.len().min(6)]);
            (f, b)
        })
        .collect();
    let mut cells = Vec::new();
    for state in STATES {
        let list = commands([0; 6]);
        for batch in list.chunks(fpus.len()) {
            let used = &fpus[..batch.len()];
            set_up(d, used, state).await?;
            d.core.events.clear();
            for (&f, request) in used.iter().zip(batch) {
                let request = match request {
                    Request::WriteSerialNumber(_) => Request::WriteSerialNumber(serial_of[&f]),
                    r => *r,
                };
                d.core.send(f, request);
            }
            // Time-outs are outcomes here, not failures of the suite.
            let _ = d.settle_events().await;
            for (&f, request) in used.iter().zip(batch) {
                let code = request.code();
                let (errors, states) = expected(state, code);
                let got = reply_to(&d.core.events, f, code);
                let (pass, text) = match got {
                    None => (false, "no reply".to_string()),
                    Some(r) => match (r.state_and_error(), &r.body) {
                        (_, ReplyBody::FirmwareVersion { .. } | ReplyBody::SerialNumber(_)) => {
                            (true, "reply".to_string())
                        }
                        (Some((s, e)), _) => (
                            errors.contains(&e) && (states.is_empty() || states.contains(&s)),
                            format!("error {e:?}, state {s:?}"),
                        ),
                        (None, _) => (false, "reply without state".to_string()),
                    },
                };
                cells.push(Cell {
                    state: format!("{state:?}"),
                    command: format!("{code:?}"),
                    fpu: f,
                    expected: format!(
                        "error {errors:?}, state {}",
                        if states.is_empty() {
                            "any".to_string()
                        } else {
                            format!("{states:?}")
                        }
                    ),
                    got: text,
                    pass,
                });
            }
            // Let motions end and unlock before the next round resets everyone.
            let _ = d.settle_events().await;
            for &f in used {
                if d.core.fpus[f].state == Locked {
                    d.core.send(f, Request::UnlockUnit);
                }
            }
            let _ = d.settle_events().await;
        }
    }
    // Leave every FPU used at its datum (AT_DATUM, referenced, counts 0), not ABORTED
    // or UNINITIALIZED half-way through a round: the grid is usable at once.
    let _ = d.settle_events().await;
    home(d, fpus)
        .await
        .map_err(|e| format!("the table ran, but the FPUs could not be brought home: {e}"))?;
    Ok(cells)
}

/// The table as text: one line per command, one column per state, `ok` or `FAIL`.
pub fn table(cells: &[Cell]) -> String {
    let mut out = format!("{:<32}", "command \\ state");
    for s in STATES {
        out += &format!("{:>8}", short(s));
    }
    out.push('\n');
    let mut commands: Vec<&str> = Vec::new();
    for c in cells {
        if !commands.contains(&c.command.as_str()) {
            commands.push(&c.command);
        }
    }
    for cmd in commands {
        out += &format!("{cmd:<32}");
        for s in STATES {
            let mark = cells
                .iter()
                .find(|c| c.command == cmd && c.state == format!("{s:?}"))
                .map_or("-", |c| if c.pass { "ok" } else { "FAIL" });
            out += &format!("{mark:>8}");
        }
        out.push('\n');
    }
    out
}

fn short(s: FpuState) -> &'static str {
    match s {
        Uninitialized => "UNINIT",
        Locked => "LOCKED",
        DatumSearch => "DATUMS",
        AtDatum => "ATDATUM",
        Loading => "LOADING",
        ReadyForward => "READY_F",
        ReadyReverse => "READY_R",
        Moving => "MOVING",
        Resting => "RESTING",
        Aborted => "ABORTED",
        _ => "?",
    }
}
