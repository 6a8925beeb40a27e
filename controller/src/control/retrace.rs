//! Retracing the last move after it was cut short: the FPUs that completed it play their
//! paths backwards, those that did not (and any whose way back meets them) stay put.
//!
//! A move the planners made untangles only in the order it was made: four FPUs whose arms
//! interlock at their targets may each block the other's fold to SAFE, and recovery's
//! strategies (each FPU heading for its own goal) can deadlock there. Played backwards,
//! the move is the history of those FPUs in reverse: it parts them. An FPU that stopped
//! part way (powered off, a contact, a timeout) is held where it is; the way back of every
//! other FPU is verified against it, and an FPU whose way back would meet a held one is
//! held too, until what remains verifies.

use super::{ControlError, Controller};
use crate::fps::Operation;
use crate::plan::waveform::Move;

/// A move run to its end by some FPUs: where it started, and its waveforms.
#[derive(Debug, Clone)]
pub struct Executed {
    /// Step counts when it started.
    pub start: Vec<[i32; 2]>,
    /// The move.
    pub mv: Move,
}

impl Controller {
    /// Plays the last forward move backwards for the FPUs that completed it (if any
    /// completed it and the way back verifies for some of them); returns how many moved.
    pub(super) async fn retrace(&mut self) -> Result<usize, ControlError> {
        let Some(last) = self.retraceable.take() else {
            return Ok(0);
        };
        let at = self.positions();
        let fixed = self.fixed();
        let net = last.mv.net();
        let n = self.len();
        if last.start.len() != n || last.mv.waveforms.len() != n {
            return Ok(0);
        }
        let moved = |f: usize| last.mv.waveforms[f].iter().any(|s| *s != [0, 0]);
        let completed = |f: usize| {
            let end = [last.start[f][0] + net[f][0], last.start[f][1] + net[f][1]];
            at[f] == end
        };
        let backwards = |f: usize| -> Vec<[i32; 2]> {
            last.mv.waveforms[f]
                .iter()
                .rev()
                .map(|s| [-s[0], -s[1]])
                .collect()
        };
        // An FPU whose counters restarted at its end (a power cycle after it arrived)
        // may not count the way back: it is held.
        let countable =
            |f: usize| super::envelope::countable(self.knowledge[f].offset, at[f], &backwards(f));
        let mut back: Vec<bool> = (0..n)
            .map(|f| !fixed[f] && moved(f) && completed(f) && countable(f))
            .collect();
        // (Nobody stopped short: the whole move played backwards, as REVERSE would; it
        // is the way home recovery planning may not find from a dense field.)
        if !back.contains(&true) {
            return Ok(0);
        }
        let segments = last.mv.segments();
        for _ in 0..n {
            let mv = Move {
                waveforms: (0..n)
                    .map(|f| {
                        if back[f] {
                            backwards(f)
                        } else {
                            vec![[0, 0]; segments]
                        }
                    })
                    .collect(),
            };
            let report = self.instrument.verifier.verify(&at, &mv);
            if report.ok() {
                let moved = back.iter().filter(|&&b| b).count();
                self.note(format!(
                    "retrace: {moved} FPUs that completed the last move play it backwards, {} held",
                    n - moved
                ));
                self.run_move(&mv, Operation::Recover, "retrace").await?;
                return Ok(moved);
            }
            let before = back.clone();
            for c in &report.collisions {
                back[c.a] = false;
                back[c.b] = false;
            }
            for &(f, _) in &report.rules {
                back[f] = false;
            }
            for &(f, _) in &report.limits {
                back[f] = false;
            }
            if back == before || !back.contains(&true) {
                break;
            }
        }
        self.note("retrace: no FPU's way back verifies; recovery plans from here".into());
        Ok(0)
    }
}
