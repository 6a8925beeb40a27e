//! What the whole-grid test does to every FPU, each step checking that every FPU
//! answered, once, with the right state: ping, datum, a 255-segment waveform upload and a
//! SYNC-triggered move. Generic over the backend, so the in-process grid runs the very
//! same steps for the comparison.

use std::time::{Duration, Instant};

use fpu_firmware::wire::{
    Code, ErrorCode, FpuState, MessageCode, ReplyBody, Request, SegmentFlags, SegmentWord,
};

use super::driver::{Carrier, Driver, Heard};

/// Wall time a step may take at most under emulation (TCG) before it counts as failed.
const LIMIT: Duration = Duration::from_secs(120);

/// Panics unless `heard` holds exactly one reply from each of the `n` FPUs.
fn once_each(step: &str, n: usize, heard: &[Heard]) {
    let mut count = vec![0usize; n];
    for h in heard {
        assert!(h.fpu < n, "{step}: a reply from FPU {} of {n}", h.fpu);
        count[h.fpu] += 1;
    }
    let silent: Vec<usize> = (0..n).filter(|&f| count[f] == 0).collect();
    let twice: Vec<usize> = (0..n).filter(|&f| count[f] > 1).collect();
    assert!(
        silent.is_empty() && twice.is_empty(),
        "{step}: {} replies from {n} FPUs; silent: {silent:?}; more than once: {twice:?}",
        heard.len()
    );
}

/// Every FPU answers a ping.
pub fn ping<C: Carrier>(d: &mut Driver<C>, n: usize) {
    for f in 0..n {
        d.request(f, 1, Request::PingFpu);
    }
    let pings = d.wait_for(Code::PingFpu.get(), n, LIMIT);
    once_each("ping", n, &pings);
    for p in &pings {
        assert_eq!(
            p.reply.state_and_error().map(|s| s.1),
            Some(ErrorCode::Ok),
            "ping of FPU {}",
            p.fpu
        );
    }
}

/// Every FPU finds its datum.
pub fn datum<C: Carrier>(d: &mut Driver<C>, n: usize) {
    for f in 0..n {
        d.request(f, 2, Request::FindDatum(Default::default()));
    }
    let done = d.wait_for(MessageCode::FinishedDatum.get(), n, LIMIT);
    once_each("datum", n, &done);
    for r in &done {
        assert_eq!(
            r.reply.state_and_error(),
            Some((FpuState::AtDatum, ErrorCode::Ok)),
            "datum of FPU {}",
            r.fpu
        );
    }
    // The acknowledgements of FIND_DATUM came first; they are not needed any more.
    d.heard.clear();
}

/// The waveform every FPU gets: 255 segments of (alpha, beta) steps. Alpha turns one
/// way all along (255 × 62 steps, 139°); beta goes out 128 segments and back 127, so it
/// ends 62 steps (0.7°) out and never nears its limits. All FPUs move alike, so no two
/// arms meet.
pub fn waveform() -> Vec<(i32, i32)> {
    (0..255)
        .map(|k| (62, if k < 128 { 62 } else { -62 }))
        .collect()
}

/// Where an FPU stands after the waveform, in steps from its datum.
pub fn end_of(wf: &[(i32, i32)]) -> (i32, i32) {
    wf.iter().fold((0, 0), |s, w| (s.0 + w.0, s.1 + w.1))
}

/// What an upload took.
pub struct Upload {
    /// Frames the buses carried.
    pub frames: u64,
    /// Wall time.
    pub wall: Duration,
}

/// Uploads `wf` to every FPU, one round (one segment to every FPU) at a time, each
/// round carried in full (its frames, and the replies of the confirmed first and last
/// segments) before the next; every FPU ends READY_FORWARD with all segments stored.
pub fn upload<C: Carrier>(d: &mut Driver<C>, n: usize, wf: &[(i32, i32)]) -> Upload {
    let start_frames = d.grid.frames();
    let start = Instant::now();
    for (k, &(a, b)) in wf.iter().enumerate() {
        let flags = SegmentFlags {
            first: k == 0,
            last: k + 1 == wf.len(),
            confirm: k == 0 || k + 1 == wf.len(),
        };
        let before = d.grid.frames();
        for f in 0..n {
            d.request(
                f,
                3,
                Request::ConfigMotion {
                    flags,
                    alpha: SegmentWord::from_steps(a, 62).unwrap(),
                    beta: SegmentWord::from_steps(b, 62).unwrap(),
                },
            );
        }
        let want = before + n as u64 * if flags.confirm { 2 } else { 1 };
        let got = d.until_frames(want, LIMIT);
        assert!(
            got >= want,
            "upload round {k}: {} of {} frames carried",
            got - before,
            want - before
        );
        d.collect();
    }
    let up = Upload {
        frames: d.grid.frames() - start_frames,
        wall: start.elapsed(),
    };
    let replies = d.wait_for(Code::ConfigMotion.get(), 2 * n, LIMIT);
    assert_eq!(
        replies.len(),
        2 * n,
        "upload: confirmations of 2 segments × {n} FPUs"
    );
    let last: Vec<Heard> = {
        let mut seen = vec![false; n];
        // Each FPU's second confirmation (the last segment).
        replies
            .iter()
            .filter(|h| std::mem::replace(&mut seen[h.fpu], true))
            .cloned()
            .collect()
    };
    once_each("upload (last segment)", n, &last);
    for h in &last {
        let ReplyBody::ConfigMotion {
            state,
            error,
            segments,
            ..
        } = h.reply.body
        else {
            panic!("upload: FPU {} answered {:?}", h.fpu, h.reply.body)
        };
        assert_eq!(
            (state, error, segments as usize),
            (FpuState::ReadyForward, ErrorCode::Ok, wf.len()),
            "upload: FPU {}",
            h.fpu
        );
    }
    up
}

/// The driver's SYNC set-up on every gateway (slot 1: EXECUTE_MOTION on all five
/// buses), then the trigger at the master: every FPU moves and ends at `end`.
pub fn sync_move<C: Carrier>(d: &mut Driver<C>, n: usize, end: (i32, i32)) -> Duration {
    for g in 0..d.grid.gateways() {
        d.raw(g, &[0x09, 0x00, 0x00, 0x01, 0x02]);
        d.raw(g, &[0x0B, 0x00, 0x00, 0x1F]);
    }
    let start = Instant::now();
    d.raw(0, &[0x07, 0x00, 0x00, 0x01]);
    let finished = d.wait_for(MessageCode::FinishedMotion.get(), n, LIMIT);
    let took = start.elapsed();
    once_each("move", n, &finished);
    for r in &finished {
        let ReplyBody::Standard {
            state,
            error,
            alpha,
            beta,
        } = r.reply.body
        else {
            panic!("move: FPU {} finished with {:?}", r.fpu, r.reply.body)
        };
        assert_eq!(
            (state, error, (alpha, beta)),
            (FpuState::Resting, ErrorCode::Ok, end),
            "move: FPU {}",
            r.fpu
        );
    }
    took
}
