//! Verified moves: the state machine admits, the independent verifier checks the whole
//! motion from the trusted positions, the upload, then the database takes the path's
//! envelope (durably, before anything moves) and the SYNC execute; afterwards the
//! measured counts collapse the envelopes.

use focal_plane::kinematics;
use fpu_firmware::wire::{
    ALPHA_MAX_COUNT, ALPHA_MIN_COUNT, BETA_MAX_COUNT, BETA_MIN_COUNT, FpuState,
};
use serde::Serialize;

use super::envelope::{countable, envelope, widened};
use super::{AdmittedMotion, ControlError, Controller};
use crate::db::Interval;
use crate::driver::{Dispatch, DriverError, UploadOptions, UploadReport};
use crate::fps::Operation;
use planner::model::waveform::Move;

/// What a move took.
#[derive(Debug, Clone, Default, Serialize)]
pub struct MoveReport {
    /// Segments.
    pub segments: usize,
    /// FPUs addressed.
    pub fpus: usize,
    /// Upload driver milliseconds.
    pub upload_ms: u64,
    /// Upload passes after the first, and FPUs re-sent in them.
    pub upload_repeats: (u32, u32),
    /// Driver milliseconds of the motion.
    pub motion_ms: u64,
    /// Whether the verification was overridden.
    pub overridden: bool,
}

impl Controller {
    /// Runs a planned move to the targets (the FPS must be INITIALISED).
    pub async fn move_to(&mut self, mv: &Move, label: &str) -> Result<MoveReport, ControlError> {
        self.run_move(mv, Operation::Move, label).await
    }

    /// Moves every working FPU by the same amounts (all FPUs at the same angles cannot
    /// touch): the calibration move of seed Table 2, CAN CALIBRATE.
    pub async fn calibrate(&mut self, delta: [i32; 2]) -> Result<MoveReport, ControlError> {
        let fixed = self.fixed();
        let start = self.positions();
        let target: Vec<[i32; 2]> = (0..self.len())
            .map(|f| {
                if fixed[f] {
                    start[f]
                } else {
                    [start[f][0] + delta[0], start[f][1] + delta[1]]
                }
            })
            .collect();
        let mv = Move::direct(&start, &target, &self.driver.limits);
        self.run_move(&mv, Operation::Calibrate, "calibration")
            .await
    }

    /// The move checks, the database envelope, upload and SYNC execute.
    pub(super) async fn run_move(
        &mut self,
        mv: &Move,
        op: Operation,
        label: &str,
    ) -> Result<MoveReport, ControlError> {
        self.run_move_tolerating(mv, op, label, &[]).await
    }

    /// [`Controller::run_move`], verification tolerating contacts of the pairs in
    /// `tolerated` (`(a, b)`, `a < b`): the caller has checked them otherwise.
    pub(super) async fn run_move_tolerating(
        &mut self,
        mv: &Move,
        op: Operation,
        label: &str,
        tolerated: &[(usize, usize)],
    ) -> Result<MoveReport, ControlError> {
        self.admit(op)?;
        self.relock_fixed().await?;
        let n = self.len();
        if mv.waveforms.len() != n {
            return Err(ControlError::Unverified(format!(
                "the move has {} waveforms for {n} FPUs",
                mv.waveforms.len()
            )));
        }
        let fixed = self.fixed();
        if let Some(f) = (0..n).find(|&f| fixed[f] && mv.waveforms[f].iter().any(|s| *s != [0, 0]))
        {
            return Err(ControlError::FixedWouldMove(f));
        }
        let start = self.positions();
        if let Some(f) = (0..n).find(|&f| {
            !fixed[f] && !countable(self.knowledge[f].offset, start[f], &mv.waveforms[f])
        }) {
            let why = format!(
                "{}'s counters would pass their limit (alpha {ALPHA_MIN_COUNT}..{ALPHA_MAX_COUNT}, beta ±{BETA_MAX_COUNT}) on this path and lose count",
                self.name(f)
            );
            self.note(format!("{label}: refused: {why}"));
            return Err(ControlError::Unverified(why));
        }
        let mut report = MoveReport {
            segments: mv.segments(),
            ..MoveReport::default()
        };
        report.overridden = self.gate(&start, mv, label, tolerated)?;
        let movers: Vec<usize> = (0..n).filter(|&f| !fixed[f]).collect();
        if movers.is_empty() {
            self.note(format!(
                "{label}: every FPU is fixed (locked, broken or silent): nothing can move"
            ));
            return Err(ControlError::Driver(DriverError::NoMovableFpus));
        }
        report.fpus = movers.len();
        // Unreferenced FPUs (restored by metrology after a power failure) and aborted
        // ones are enabled first.
        for &f in &movers {
            if matches!(
                self.driver.core.fpus[f].state,
                FpuState::Uninitialized | FpuState::Aborted
            ) {
                self.driver.enable_move(f).await?;
            }
        }
        let allow_uninitialized = movers
            .iter()
            .any(|&f| !self.driver.core.fpus[f].status.referenced());
        self.note(format!(
            "{label}: uploading {} segments to {} FPUs",
            mv.segments(),
            movers.len()
        ));
        let table: Vec<(usize, Vec<[i32; 2]>)> = movers
            .iter()
            .map(|&f| (f, mv.waveforms[f].clone()))
            .collect();
        // REVERSE plays what the firmware holds: until this upload has reached every
        // mover, what each holds is unknown (an FPU the upload never reached still holds
        // the waveform before), so there is no move to reverse.
        self.last_move = None;
        for &f in &movers {
            self.knowledge[f].may_hold_waveform = true;
        }
        let up: UploadReport = self
            .driver
            .config_motion(
                &table,
                UploadOptions {
                    allow_uninitialized,
                },
            )
            .await?;
        self.last_move = Some(mv.clone());
        self.retraceable = matches!(op, Operation::Move | Operation::Calibrate).then(|| {
            super::retrace::Executed {
                start: start.clone(),
                mv: mv.clone(),
            }
        });
        report.upload_ms = up.elapsed_ms;
        report.upload_repeats = (up.resends, up.fpus_resent);
        // Uploaded; before anything moves, every FPU's tracked interval grows to its path
        // (an upload cut short leaves the database as it was).
        for &f in &movers {
            let e = envelope(start[f], &mv.waveforms[f]);
            let k = &mut self.knowledge[f];
            k.travelled = Some(match k.travelled {
                Some(t) => [0, 1].map(|a| [t[a][0].min(e[a][0]), t[a][1].max(e[a][1])]),
                None => e,
            });
        }
        let serials = self.serial_refs(&movers);
        let knowledge = &self.knowledge;
        self.db.update(&serials, (0.0, 0.0), |k, r| {
            let f = movers[k];
            let e = widened(envelope(start[f], &mv.waveforms[f]), knowledge[f].spread);
            let deg = |arm: usize, v: [i32; 2]| {
                let d = |s| {
                    if arm == 0 {
                        kinematics::alpha_deg(s)
                    } else {
                        kinematics::beta_deg(s)
                    }
                };
                Interval {
                    lo: d(v[0]),
                    hi: d(v[1]),
                }
            };
            r.alpha = r.alpha.union(deg(0, e[0]));
            r.beta = r.beta.union(deg(1, e[1]));
            r.waveform = Some((mv.waveforms[f].clone(), false));
            r.travelled = knowledge[f].travelled;
        })?;
        self.note(format!(
            "{label}: envelopes of {} FPUs written",
            movers.len()
        ));
        self.execute_loaded(label, &movers, &mut report).await?;
        Ok(report)
    }

    /// SYNC execute of what is loaded, then the database. A SYNC starts every FPU that
    /// holds a loaded waveform, so one outside the move (an upload cut short, a
    /// predecessor's) is discarded first; one that may hold a waveform but does not
    /// answer cannot be, and the movers are then started one by one instead.
    async fn execute_loaded(
        &mut self,
        label: &str,
        movers: &[usize],
        report: &mut MoveReport,
    ) -> Result<(), ControlError> {
        // A gateway that lost power forgot its SYNC configuration: refresh it.
        self.driver.configure_sync().await?;
        let dispatch = self.discard_strays(label, movers).await?;
        self.note(format!("{label}: executing"));
        let referenced: Vec<bool> = self
            .driver
            .core
            .fpus
            .iter()
            .map(|m| m.status.referenced())
            .collect();
        let t0 = self.driver.now_ms();
        let started = match dispatch {
            Dispatch::Sync => self.driver.start_execute(Dispatch::Sync, &[]).await,
            _ => self.driver.start_execute(Dispatch::Unicast, movers).await,
        };
        let result = match started {
            Ok(moving) if !self.halt_on_contact => self.driver.wait_motion(&moving).await,
            Ok(moving) => {
                let (result, aborted) = self.driver.wait_motion_halting(&moving).await;
                if !aborted.is_empty() {
                    self.note(format!(
                        "{label}: a contact stopped an FPU: the {} FPUs still moving aborted",
                        aborted.len()
                    ));
                    self.enable_aborted(label, &aborted).await;
                }
                result
            }
            Err(e) => Err(e),
        };
        report.motion_ms = self.driver.now_ms() - t0;
        self.after_motion(label, &result, &referenced).await?;
        result.map_err(ControlError::from)
    }

    /// The FPUs this controller aborted itself (a contact elsewhere halted the move)
    /// are enabled at once: their abort is no fault of theirs. One that does not take
    /// it stays ABORTED for recovery.
    async fn enable_aborted(&mut self, label: &str, aborted: &[usize]) {
        for &f in aborted {
            if self.driver.core.fpus[f].state != FpuState::Aborted {
                continue;
            }
            if let Err(e) = self.driver.enable_move(f).await {
                self.note(format!("{label}: {} not enabled again: {e}", self.name(f)));
            }
        }
    }

    /// After a motion, whatever its outcome: fresh counts; known FPUs that answer have
    /// their intervals collapsed; FPUs whose counts left their envelope (power failure)
    /// become UNKNOWN.
    async fn after_motion(
        &mut self,
        label: &str,
        result: &Result<(), DriverError>,
        referenced: &[bool],
    ) -> Result<(), ControlError> {
        // (An FPU silent to this ping keeps the counts it last reported, which say
        // nothing of where it stopped.)
        let silent = match self.driver.ping(&[]).await {
            Err(DriverError::Timeout(fpus)) => fpus,
            _ => Vec::new(),
        };
        // Those still moving here once the motion is over (their end-of-motion message
        // lost) are asked too: at rest, their counts are of the end.
        let moving: Vec<usize> = (0..self.len()).filter(|&f| self.moving(f)).collect();
        if !moving.is_empty() {
            let _ = self.driver.ping_busy(&moving).await;
        }
        let mut fine = Vec::new();
        for (f, &was_referenced) in referenced.iter().enumerate() {
            if self.knowledge[f].unknown || self.knowledge[f].fixed {
                continue;
            }
            if silent.contains(&f) || !self.answers(f) {
                self.knowledge[f].unknown = true;
                self.note(format!(
                    "{label}: {} does not answer: UNKNOWN, its envelope kept",
                    self.name(f)
                ));
                continue;
            }
            // The end of its motion not heard (the message lost): its counts are of before
            // it, and the driver pings no FPU it has moving; recovery stops and counts it.
            if self.moving(f) {
                self.note(format!(
                    "{label}: {} still moving for the driver (the end of its motion not heard): its envelope kept",
                    self.name(f)
                ));
                continue;
            }
            if self.judge_at_rest(label, f, was_referenced)? {
                fine.push(f);
            }
        }
        self.collapse(&fine, true)?;
        if let Err(e) = result {
            let serials = self.serial_refs(&e.fpus());
            let collided = matches!(e, DriverError::Collision(_) | DriverError::LimitBreach(_));
            let timed_out = matches!(e, DriverError::Timeout(_));
            self.db.update(&serials, (0.0, 0.0), |_, r| {
                r.counters.collisions += u64::from(collided);
                r.counters.timeouts += u64::from(timed_out);
            })?;
            for f in e.fpus() {
                self.log_health(f, &format!("{label}: {e}"))?;
            }
            self.note(format!("{label}: {e}{}", self.layout_ids(&e.fpus())));
        }
        Ok(())
    }

    /// Whether a known FPU at rest after a motion is where its counts say: a reboot
    /// (reference lost, UNINITIALIZED), a saturated counter or counts outside the path's
    /// envelope (a power failure) make it UNKNOWN instead (logged).
    pub(super) fn judge_at_rest(
        &mut self,
        label: &str,
        f: usize,
        was_referenced: bool,
    ) -> Result<bool, ControlError> {
        // A collision or an abort clears the reference too, but leaves the FPU in its
        // own state; a reboot leaves it UNINITIALIZED.
        let m = &self.driver.core.fpus[f];
        if was_referenced && !m.status.referenced() && m.state == FpuState::Uninitialized {
            self.knowledge[f].unknown = true;
            self.note(format!(
                "{label}: {} lost its reference (power cycle): UNKNOWN",
                self.name(f)
            ));
            self.log_health(f, "power cycled during a move: unknown")?;
            return Ok(false);
        }
        // A counter at the wire's underflow/overflow marker has lost count.
        let c = m.steps;
        if c[0] <= ALPHA_MIN_COUNT
            || c[0] >= ALPHA_MAX_COUNT
            || c[1] <= BETA_MIN_COUNT
            || c[1] >= BETA_MAX_COUNT
        {
            self.knowledge[f].unknown = true;
            self.note(format!(
                "{label}: {} counts alpha {} beta {} steps sit at the counter's limit: UNKNOWN",
                self.name(f),
                c[0],
                c[1]
            ));
            self.log_health(f, "counter saturated: unknown")?;
            return Ok(false);
        }
        let Some(r) = self.db.get(&self.serials[f])? else {
            return Ok(false);
        };
        let p = self.positions()[f];
        let (a, b) = (kinematics::alpha_deg(p[0]), kinematics::beta_deg(p[1]));
        if r.alpha.contains(a, crate::db::TOLERANCE_DEG)
            && r.beta.contains(b, crate::db::TOLERANCE_DEG)
        {
            return Ok(true);
        }
        self.knowledge[f].unknown = true;
        self.note(format!(
            "{label}: {} counts alpha {} beta {} steps left the path's envelope (power failure?): UNKNOWN",
            self.name(f),
            c[0],
            c[1]
        ));
        self.log_health(f, "counts outside the path envelope after a move: unknown")?;
        Ok(false)
    }

    /// The verification gate: `Ok(false)` if the motion verifies from `start`, `Ok(true)`
    /// if it does not but the engineering override lets it run (logged), else refused.
    fn gate(
        &mut self,
        start: &[[i32; 2]],
        mv: &Move,
        label: &str,
        tolerated: &[(usize, usize)],
    ) -> Result<bool, ControlError> {
        let mut verdict = self.instrument.verifier.verify(start, mv);
        verdict
            .collisions
            .retain(|c| !tolerated.contains(&(c.a.min(c.b), c.a.max(c.b))));
        let admit = |overridden: bool| AdmittedMotion {
            label: label.to_string(),
            start: start.to_vec(),
            waveforms: mv.waveforms.clone(),
            overridden,
        };
        if verdict.ok() {
            if let Some(ledger) = self.admitted.as_mut() {
                ledger.push(admit(false));
            }
            return Ok(false);
        }
        let why = describe(&verdict, &self.instrument.layout);
        if !self.engineering_override {
            self.note(format!("{label}: refused, verification failed: {why}"));
            return Err(ControlError::Unverified(why));
        }
        if let Some(ledger) = self.admitted.as_mut() {
            ledger.push(admit(true));
        }
        tracing::warn!("{label}: ENGINEERING OVERRIDE: running an unverified motion: {why}");
        self.journal.push(format!(
            "{label}: engineering override: unverified motion run: {why}"
        ));
        Ok(true)
    }

    /// Plays the last move backwards (CAN REVERSE), after verifying the reversed motion
    /// from where the FPUs truly are (metrology may have corrected a position since).
    pub async fn reverse(&mut self) -> Result<MoveReport, ControlError> {
        self.admit(Operation::Reverse)?;
        let start = self.positions();
        let Some(forward) = self.last_move.clone() else {
            return Err(ControlError::Unverified(
                "no move of this controller session to reverse".into(),
            ));
        };
        let backward = Move {
            waveforms: forward
                .waveforms
                .iter()
                .map(|w| w.iter().rev().map(|s| [-s[0], -s[1]]).collect())
                .collect(),
        };
        let overridden = self.gate(&start, &backward, "reverse", &[])?;
        let fixed = self.fixed();
        let movers: Vec<usize> = (0..self.len()).filter(|&f| !fixed[f]).collect();
        let serials = self.serial_refs(&movers);
        let knowledge = &self.knowledge;
        self.db.update(&serials, (0.0, 0.0), |k, r| {
            let f = movers[k];
            if let Some((w, reversed)) = &mut r.waveform {
                let back: Vec<[i32; 2]> = w.iter().rev().map(|s| [-s[0], -s[1]]).collect();
                let e = widened(envelope(start[f], &back), knowledge[f].spread);
                r.alpha = r.alpha.union(Interval {
                    lo: kinematics::alpha_deg(e[0][0]),
                    hi: kinematics::alpha_deg(e[0][1]),
                });
                r.beta = r.beta.union(Interval {
                    lo: kinematics::beta_deg(e[1][0]),
                    hi: kinematics::beta_deg(e[1][1]),
                });
                *reversed = !*reversed;
            }
        })?;
        self.retraceable = None;
        self.driver.reverse(&movers).await?;
        let mut report = MoveReport {
            fpus: movers.len(),
            segments: backward.segments(),
            overridden,
            ..MoveReport::default()
        };
        self.execute_loaded("reverse", &movers, &mut report).await?;
        Ok(report)
    }
}

/// One line naming what a failed verification found, FPUs by layout id.
fn describe(r: &planner::check::verify::Report, layout: &focal_plane::layout::Layout) -> String {
    let id = |f: usize| layout.units.get(f).map_or(0, |u| u.id);
    if let Some(c) = r.collisions.first() {
        return format!(
            "{} collision(s), first FPUs {} and {} in segment {} at {:.2}",
            r.collisions.len(),
            id(c.a),
            id(c.b),
            c.segment,
            c.at
        );
    }
    if let Some((f, s)) = r.limits.first() {
        return format!("FPU {} leaves its travel limits at segment {s}", id(*f));
    }
    if let Some((f, v)) = r.rules.first() {
        return format!(
            "FPU {}: waveform breaks motor rule {:?} in segment {} ({} arm)",
            id(*f),
            v.rule,
            v.segment,
            if v.arm == 0 { "alpha" } else { "beta" }
        );
    }
    if let Some((f, why)) = r.outcomes.first() {
        return format!("FPU {} {why}", id(*f));
    }
    r.shape.clone().unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::describe;
    use planner::check::verify::{Collision, Report};
    use planner::model::rules::{Rule, Violation};

    #[test]
    fn a_refused_move_is_described_by_layout_id_in_words() {
        let layout = focal_plane::grid::moons_like();
        let (a, b) = (layout.units[3].id, layout.units[4].id);
        let r = Report {
            collisions: vec![Collision {
                a: 3,
                b: 4,
                segment: 12,
                at: 0.5,
            }],
            ..Report::default()
        };
        assert_eq!(
            describe(&r, &layout),
            format!("1 collision(s), first FPUs {a} and {b} in segment 12 at 0.50")
        );
        let r = Report {
            rules: vec![(
                3,
                Violation {
                    segment: 2,
                    arm: 1,
                    rule: Rule::Tail,
                },
            )],
            ..Report::default()
        };
        let s = describe(&r, &layout);
        assert_eq!(
            s,
            format!("FPU {a}: waveform breaks motor rule Tail in segment 2 (beta arm)")
        );
    }
}
