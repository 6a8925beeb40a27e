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
use planner::model::waveform::Move;

/// A move run to its end by some FPUs: where it started, and its waveforms.
#[derive(Debug, Clone)]
pub struct Executed {
    /// Step counts when it started.
    pub start: Vec<[i32; 2]>,
    /// The move.
    pub mv: Move,
}

impl Controller {
    /// The move a predecessor left running (`moved`: the FPUs start found it had moved,
    /// their waveforms in their records), for [`Controller::retrace`] as if this
    /// controller had started it. Each is taken as run to its end (a move is let finish;
    /// the way back is verified again from where they stand before it runs). `None`
    /// unless every one of them holds a forward waveform of one length.
    pub(super) fn interrupted_move(
        &self,
        moved: &[usize],
    ) -> Result<Option<Executed>, ControlError> {
        if moved.is_empty() {
            return Ok(None);
        }
        let n = self.len();
        let mut waveforms: Vec<Option<Vec<[i32; 2]>>> = vec![None; n];
        for &f in moved {
            match self.db.get(&self.serials[f])?.and_then(|r| r.waveform) {
                Some((w, false)) => waveforms[f] = Some(w),
                _ => return Ok(None),
            }
        }
        let len = waveforms.iter().flatten().map(Vec::len).max().unwrap_or(0);
        if len == 0 || waveforms.iter().flatten().any(|w| w.len() != len) {
            return Ok(None);
        }
        let mv = Move {
            waveforms: waveforms
                .into_iter()
                .map(|w| w.unwrap_or_else(|| vec![[0, 0]; len]))
                .collect(),
        };
        let at = self.positions();
        let net = mv.net();
        let start = (0..n)
            .map(|f| [at[f][0] - net[f][0], at[f][1] - net[f][1]])
            .collect();
        Ok(Some(Executed { start, mv }))
    }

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
                if let Err(e) = self.run_move(&mv, Operation::Recover, "retrace").await {
                    // Nothing moved (the upload failed: damaged or lost frames): the next
                    // round may play it backwards still.
                    if self.positions() == at {
                        self.retraceable = Some(last);
                    }
                    return Err(e);
                }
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
