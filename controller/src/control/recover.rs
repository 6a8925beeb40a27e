//! Datum, initialisation and recovery (seed §4.2, Figure 13).
//!
//! After a fault the FPUs in OBSTACLE_ERROR are backed out with the firmware's free
//! commands until the collision circuit (or the limit switch) opens, protection goes back
//! on, aborted FPUs are enabled, and a verified recovery move of the planners brings the
//! grid to SAFE; from SAFE the datum can be found. After a power failure the FPUs whose
//! counters were reset are UNKNOWN until metrology measures them ([`super::measure`]).

use focal_plane::kinematics;
use fpu_firmware::wire::{
    ALPHA_MAX_COUNT, ALPHA_MIN_COUNT, BETA_MAX_COUNT, BETA_MIN_COUNT, Direction, FpuState,
};
use serde::Serialize;

use super::{ControlError, Controller};
use crate::db::Interval;
use crate::driver::{CLOCKWISE_BETA_FLOOR, DatumOptions, Dispatch, DriverError, SearchMode};
use crate::fps::Operation;
use planner::planners::datum_search;
use planner::planners::recovery::{self, Strategy};

/// How far from the datum (alpha, beta steps) a datum search is started directly: well
/// inside the firmware's search limits (500 / 2500 steps).
pub const DATUM_REACH: [i32; 2] = [300, 2_000];

/// Free commands per arm and direction allowed since the last datum (each moves 10
/// steps): beyond this the FPU is left for an engineer.
pub const MAX_FREE_COMMANDS: u32 = 200;

/// What a recovery did.
#[derive(Debug, Clone, Default, Serialize)]
pub struct RecoverReport {
    /// Free commands sent, per FPU.
    pub freed: Vec<(usize, u32)>,
    /// FPUs enabled after an abort.
    pub enabled: Vec<usize>,
    /// Parting moves run (pairs nearer than the free clearance, no circuit closed).
    pub parted: usize,
    /// FPUs that played the last move backwards (those that had completed it).
    pub retraced: usize,
    /// Recovery moves run.
    pub moves: usize,
    /// Whether the FPS is SAFE at the end.
    pub safe: bool,
    /// FPUs a contact stopped in an earlier round (freed in the next one).
    pub contacts_met: Vec<usize>,
}

impl Controller {
    /// Finds the datum of every working FPU (the FPS must be KNOWN and SAFE, and every
    /// FPU within the firmware's search range of the datum: [`Controller::initialise`]
    /// moves there first). The beta direction comes from each FPU's true position.
    pub async fn datum(&mut self) -> Result<(), ControlError> {
        self.datum_from(false).await
    }

    /// [`Controller::datum`]; with `far_from_safe`, FPUs beyond the search limits are
    /// searched without them when every FPU is SAFE (what [`Controller::initialise`] does
    /// when counted moves cannot bring an FPU near).
    async fn datum_from(&mut self, far_from_safe: bool) -> Result<(), ControlError> {
        self.admit(Operation::Datum)?;
        self.relock_fixed().await?;
        let at = self.positions();
        let fixed = self.fixed();
        // Beyond the firmware's search limits, a search runs only without them, and only
        // from SAFE (where no alpha turn can touch a neighbour): an FPU whose counters
        // restarted far from the datum cannot be brought nearer by counted moves.
        let far: Vec<usize> = (0..self.len())
            .filter(|&f| !fixed[f] && beyond_reach(at[f]))
            .collect();
        if let Some(&f) = far.first()
            && !(far_from_safe && self.status().movers.safe)
        {
            return Err(ControlError::TooFarForDatum { fpu: f, at: at[f] });
        }
        if !far.is_empty() {
            self.note(format!(
                "datum: {} FPUs beyond the search limits (first {}): searching without the firmware's time-out, from SAFE",
                far.len(),
                self.name(far[0])
            ));
        }
        let movers: Vec<usize> = (0..self.len()).filter(|&f| !fixed[f]).collect();
        // The driver takes an empty selection for the whole grid: with every FPU fixed
        // (locked, or silent when this session started and perhaps powered since, where
        // a move left it), a search must go to none of them.
        if movers.is_empty() {
            self.note("datum: no working FPU (all fixed or silent): nothing sent".into());
            return Err(ControlError::Driver(DriverError::NoMovableFpus));
        }
        if let Some(b) =
            datum_search::first_blocked(&self.instrument.geometry, &at, &movers, &fixed)
        {
            self.note(format!(
                "datum: the search of {} would run into {}, a fixed obstacle: refused",
                self.name(b.fpu),
                self.name(b.obstacle)
            ));
            return Err(ControlError::DatumBlocked(b));
        }
        if !self.leave_alpha_switch(&movers).await?.is_empty() {
            self.admit(Operation::Datum)?;
        }
        let at = self.positions();
        let options = DatumOptions {
            modes: movers
                .iter()
                .map(|&f| {
                    // Clockwise from anywhere above the beta switch band (as the count
                    // protection allows), anti-clockwise from below it.
                    let mode = if at[f][1] >= CLOCKWISE_BETA_FLOOR {
                        SearchMode::Clockwise
                    } else {
                        SearchMode::AntiClockwise
                    };
                    (f, mode)
                })
                .collect(),
            // The counts may carry an offset; the direction was chosen from true positions.
            no_count_protection: true,
            no_firmware_timeout: !far.is_empty(),
            ..DatumOptions::default()
        };
        let serials = self.serial_refs(&movers);
        self.db.update(&serials, (0.0, 0.0), |_, r| {
            r.alpha = r.alpha.union(Interval::at(kinematics::ALPHA_DATUM_DEG));
            r.beta = r.beta.union(Interval::at(0.0));
        })?;
        self.note(format!("datum: {} FPUs", movers.len()));
        self.retraceable = None;
        // A half-loaded waveform (an upload cut short, or a damaged CONFIG_MOTION frame
        // that started one) leaves an FPU LOADING, where FIND_DATUM is refused: an abort
        // returns it to RESTING.
        let loading: Vec<usize> = movers
            .iter()
            .copied()
            .filter(|&f| self.driver.core.fpus[f].state == FpuState::Loading)
            .collect();
        if !loading.is_empty() {
            self.note(format!(
                "datum: {} FPUs hold a half-loaded waveform (first {}): aborted first",
                loading.len(),
                self.name(loading[0])
            ));
            let _ = self.driver.abort(Dispatch::Unicast, &loading).await;
        }
        let mut result = self.driver.find_datum(&options, &movers).await;
        let _ = self.driver.ping(&[]).await;
        let at_datum = |c: &Controller| -> Vec<usize> {
            movers
                .iter()
                .copied()
                .filter(|&f| c.driver.core.fpus[f].state == FpuState::AtDatum)
                .collect()
        };
        // Frames lost on the way in are no reason to give up the datum: an FPU that did
        // not understand its FIND_DATUM (a damaged frame: "invalid command") has not
        // moved, and one whose CAN buffer overflowed (the driver fails the whole call)
        // may have lost any command. Those not at their datum are asked once more; with
        // every one there, the datum stands.
        let lost_frames = match &result {
            Err(DriverError::Rejected { fpu, error })
                if *error == fpu_firmware::wire::ErrorCode::InvalidCommand =>
            {
                Some(format!(
                    "{} did not understand the command (a damaged frame?)",
                    self.name(*fpu)
                ))
            }
            Err(DriverError::CanOverflow(v)) => Some(format!(
                "a CAN buffer overflow on {} FPUs{} lost frames",
                v.len(),
                self.layout_ids(v)
            )),
            _ => None,
        };
        if let Some(why) = lost_frames {
            let done = at_datum(self);
            let again: Vec<usize> = movers
                .iter()
                .copied()
                .filter(|f| !done.contains(f))
                .collect();
            if again.is_empty() {
                self.note(format!(
                    "datum: {why}; every FPU found its datum all the same"
                ));
                result = Ok(());
            } else {
                self.note(format!("datum: {why}: {} FPUs asked again", again.len()));
                result = self.driver.find_datum(&options, &again).await;
                let _ = self.driver.ping(&[]).await;
            }
        }
        let done = at_datum(self);
        // A search that ran out of its travel (the firmware's time-out), or is still
        // running when the driver stopped waiting, went on far longer than the way to the
        // datum from where the FPU was believed: it is not there (a stuck arm counts
        // steps it never makes), and its counts say nothing of where it is.
        let lost: Vec<usize> = match &result {
            Err(DriverError::Timeout(late)) => {
                late.iter().copied().filter(|&f| self.moving(f)).collect()
            }
            Err(DriverError::DatumTimeout(late)) => late.clone(),
            _ => Vec::new(),
        };
        let lost: Vec<usize> = lost
            .into_iter()
            .filter(|&f| movers.contains(&f) && !self.knowledge[f].unknown)
            .collect();
        for &f in &lost {
            self.knowledge[f].unknown = true;
            self.log_health(f, "datum not found where it was believed: unknown")?;
        }
        if let Some(&f) = lost.first() {
            self.note(format!(
                "datum: {} FPUs did not find their datum in time (first {}): UNKNOWN",
                lost.len(),
                self.name(f)
            ));
        }
        for &f in &done {
            self.knowledge[f].offset = [0, 0];
            self.knowledge[f].spread = [0, 0];
            self.knowledge[f].travelled = None;
            self.knowledge[f].unknown = false;
        }
        let serials = self.serial_refs(&done);
        self.db.update(&serials, (0.0, 0.0), |_, r| {
            r.alpha = Interval::at(kinematics::ALPHA_DATUM_DEG);
            r.beta = Interval::at(0.0);
            r.offset = [0, 0];
            r.spread = [0, 0];
            r.retries = [[0; 2]; 2];
            r.referenced = true;
            r.travelled = None;
            r.counters.datums += 1;
        })?;
        for &f in &done {
            self.log_health(f, "datum")?;
        }
        result.map_err(ControlError::from)
    }

    /// Initialisation at the start of the night: datum if SAFE and within the firmware's
    /// search range of the datum; otherwise a verified recovery move first (to SAFE, then
    /// to the datum position: the DEFAULT strategy). Needs every working FPU KNOWN
    /// (measure first).
    pub async fn initialise(&mut self) -> Result<RecoverReport, ControlError> {
        self.admit(Operation::Recover)?;
        let mut report = RecoverReport::default();
        let at = self.positions();
        let fixed = self.fixed();
        let far = (0..self.len()).any(|f| !fixed[f] && beyond_reach(at[f]));
        if !self.status().movers.safe || far {
            match self.recover(Strategy::Default).await {
                Ok(r) => report = r,
                // From SAFE no alpha turn can touch a neighbour, so the datum search may
                // go the whole way (slower than a move, but needing no counts).
                Err(ControlError::Unverified(why))
                    if self.status().movers.safe && self.status().movers.known =>
                {
                    self.note(format!(
                        "initialise: the move near the datum was refused ({why}); the datum search goes the whole way from SAFE"
                    ));
                }
                Err(e) => return Err(e),
            }
        }
        self.datum_from(true).await?;
        report.safe = self.status().movers.safe;
        Ok(report)
    }

    /// Recovery after a fault: free, protect, enable, then a verified move of `strategy`.
    /// A contact on the way (a model the camera placed slightly wrong) stops the move
    /// with a closed circuit, which the free commands of the next round clear: up to
    /// three rounds.
    pub async fn recover(&mut self, strategy: Strategy) -> Result<RecoverReport, ControlError> {
        let mut round = 1;
        let mut met: Vec<usize> = Vec::new();
        self.blocked_partings.clear();
        loop {
            match self.recover_once(strategy).await {
                // The same FPUs collide again in a move verified from the model, freed
                // and planned anew: the model is wrong there (steps lost since the camera
                // last looked), and a third round would plan from the same counts. They
                // are UNKNOWN until measured; recovery is refused until then.
                Err(ControlError::Driver(DriverError::Collision(fpus)))
                    if fpus.iter().any(|f| met.contains(f)) =>
                {
                    let again: Vec<usize> =
                        fpus.iter().copied().filter(|f| met.contains(f)).collect();
                    for &f in &again {
                        self.knowledge[f].unknown = true;
                        self.log_health(f, "collided again in a verified recovery move: unknown")?;
                    }
                    self.note(format!(
                        "recovery round {round}: {} FPUs collided again{} in a move verified from their counts: the counts are wrong there (lost steps?); UNKNOWN until measured",
                        again.len(),
                        self.layout_ids(&again)
                    ));
                    self.admit(Operation::Recover)?;
                    return Err(ControlError::Driver(DriverError::Collision(fpus)));
                }
                // A CAN overflow in an FPU lost frames of the round's commands (the
                // FPU warned of it), and an abort recovery never sent came from a
                // damaged frame: the next round starts again from where all stand (it
                // enables aborted FPUs first).
                Err(ControlError::Driver(
                    e @ (DriverError::Collision(_)
                    | DriverError::LimitBreach(_)
                    | DriverError::CanOverflow(_)
                    | DriverError::Aborted(_)),
                )) if round < 3 => {
                    if let DriverError::Collision(fpus) = &e {
                        met.extend_from_slice(fpus);
                    }
                    let next = if matches!(e, DriverError::CanOverflow(_) | DriverError::Aborted(_))
                    {
                        "again from where every FPU stands"
                    } else {
                        "freeing and again"
                    };
                    self.note(format!("recovery round {round}: {e}: {next}"));
                    round += 1;
                }
                Ok(mut report) => {
                    report.contacts_met = met;
                    return Ok(report);
                }
                other => return other,
            }
        }
    }

    /// One round of [`Controller::recover`].
    async fn recover_once(&mut self, strategy: Strategy) -> Result<RecoverReport, ControlError> {
        let _ = self.driver.ping(&[]).await;
        self.settle_motions().await?;
        self.admit(Operation::Recover)?;
        self.relock_fixed().await?;
        let mut report = RecoverReport::default();
        let obstacles: Vec<usize> = (0..self.len())
            .filter(|&f| self.driver.core.fpus[f].state == FpuState::ObstacleError)
            .collect();
        // A contact the free commands of one FPU cannot open may be its neighbour's to
        // open (its arm, not this one's, is caught): every collided FPU is freed before
        // one still closed fails the round, and that one is tried once more after.
        let mut stuck = Vec::new();
        let mut opened = Vec::new();
        for &f in &obstacles {
            if self.partners_opened(f, &opened) {
                continue;
            }
            match self.free(f).await {
                Ok(sent) => {
                    report.freed.push((f, sent));
                    opened.push(f);
                }
                Err(ControlError::StillColliding(_)) => {
                    stuck.push(f);
                    // Its circuit still closed after its free commands, it may have
                    // closed on a neighbour freed before it: that one's open circuit
                    // says nothing of now.
                    let g = &self.instrument.geometry;
                    let touching = recovery::touching_neighbours(g, &self.positions(), f);
                    opened.retain(|j| !touching.contains(j));
                }
                Err(e) => return Err(e),
            }
        }
        // Once others opened, a stuck one is freed again alone; one caught with a collided
        // neighbour so that neither alone gets out turns with it.
        let others_opened = stuck.len() < obstacles.len();
        if others_opened && !stuck.is_empty() {
            let _ = self.driver.ping(&stuck).await;
        }
        for &f in &stuck {
            if opened.contains(&f) || self.partners_opened(f, &opened) {
                continue;
            }
            let alone = if others_opened {
                self.free(f).await
            } else {
                Err(ControlError::StillColliding(f))
            };
            match alone {
                Ok(sent) => {
                    report.freed.push((f, sent));
                    opened.push(f);
                }
                Err(ControlError::StillColliding(_)) => {
                    let Some(pair) = self.free_jointly(f, &obstacles).await? else {
                        return Err(ControlError::StillColliding(f));
                    };
                    for (g, sent) in pair {
                        report.freed.push((g, sent));
                        opened.push(g);
                    }
                }
                Err(e) => return Err(e),
            }
        }
        if !obstacles.is_empty() {
            self.driver.enable_beta_collision_protection().await?;
            self.driver.enable_alpha_limit_protection().await?;
        }
        for f in 0..self.len() {
            if self.driver.core.fpus[f].state == FpuState::Aborted && !self.knowledge[f].fixed {
                self.driver.enable_move(f).await?;
                report.enabled.push(f);
            }
        }
        let known = self.known_answering();
        let known = self.confirmed(&known).await?;
        self.collapse(&known, false)?;
        report.retraced = self.retrace().await?;
        report.parted = self.part_near_contacts().await?;
        let inst = self.instrument.clone();
        let windows = self.count_windows();
        let rec = recovery::recover_within(
            &inst.geometry,
            &inst.verifier,
            &self.positions(),
            &self.fixed(),
            strategy,
            Some(&windows),
        )
        .map_err(ControlError::Recovery)?;
        if let Some(&(f, _)) = rec.free.first() {
            // Touching in the model, yet no collision reported: the model and the grid
            // disagree; nothing the free commands may do.
            return Err(ControlError::TouchingInModel(f));
        }
        for (k, plan) in rec.moves.iter().enumerate() {
            let label = format!("recovery move {}", k + 1);
            match self.run_move(&plan.mv, Operation::Recover, &label).await {
                Ok(_) => report.moves += 1,
                // A later move refused (its path leaves what the counters can report)
                // once every FPU is SAFE: SAFE is what recovery is for.
                Err(ControlError::Unverified(why))
                    if strategy == Strategy::Safe && self.status().movers.safe =>
                {
                    self.note(format!("{label}: not needed, every FPU is SAFE ({why})"));
                    break;
                }
                Err(e) => return Err(e),
            }
        }
        report.safe = self.status().movers.safe;
        let short: Vec<String> = rec
            .moves
            .last()
            .map(|p| {
                p.results
                    .iter()
                    .enumerate()
                    .filter(|(_, r)| r.outcome == planner::check::pathfile::Outcome::Stopped)
                    .map(|(f, _)| self.name(f))
                    .collect()
            })
            .unwrap_or_default();
        if !short.is_empty() {
            self.note(format!(
                "recovery {strategy:?}: stopped short of the goal: {}",
                short.join(", ")
            ));
        }
        self.note(format!(
            "recovery {strategy:?}: {} FPUs freed, {} enabled, {} parted, {} moves, SAFE: {}",
            report.freed.len(),
            report.enabled.len(),
            report.parted,
            report.moves,
            report.safe
        ));
        Ok(report)
    }

    /// FPUs still moving (a move or datum search of an earlier session, found after a
    /// restart) are let finish — it was verified — for as long as the longest waveform
    /// runs; then whatever still moves is aborted. Nothing is planned around a moving FPU.
    async fn settle_motions(&mut self) -> Result<(), ControlError> {
        const LONGEST_MS: u64 = 256 * 250 + 5_000;
        const POLL_MS: u64 = 500;
        let busy =
            |c: &Controller| -> Vec<usize> { (0..c.len()).filter(|&f| c.moving(f)).collect() };
        let waited_for = busy(self);
        if waited_for.is_empty() {
            return Ok(());
        }
        self.note(format!(
            "recovery: {} FPUs still moving (first {}): letting them finish",
            busy(self).len(),
            self.name(busy(self)[0])
        ));
        // Asked now and then: one whose end-of-motion message was lost answers at rest.
        const ASK_EVERY_MS: u64 = 5_000;
        let mut waited = 0;
        while !busy(self).is_empty() && waited < LONGEST_MS {
            self.driver.run_for(POLL_MS).await?;
            waited += POLL_MS;
            if waited % ASK_EVERY_MS == 0 {
                let still = busy(self);
                let _ = self.driver.ping_busy(&still).await;
            }
        }
        let still = busy(self);
        if !still.is_empty() {
            self.note(format!(
                "recovery: {} FPUs still moving after {} s: aborting",
                still.len(),
                waited / 1000
            ));
            self.driver.abort(Dispatch::Unicast, &still).await?;
        }
        let _ = self.driver.ping(&[]).await;
        // Now at rest (or stopped), they are judged as after any motion: one rebooted on
        // the way (its end never came) is UNKNOWN, not placed by counts that restarted.
        let mut fine = Vec::new();
        for f in waited_for {
            let k = &self.knowledge[f];
            if k.unknown || k.fixed || self.moving(f) || !self.answers(f) {
                continue;
            }
            let referenced = self.db.get(&self.serials[f])?.is_some_and(|r| r.referenced);
            if self.judge_at_rest("recovery", f, referenced)? {
                fine.push(f);
            }
        }
        self.collapse(&fine, true)?;
        Ok(())
    }

    /// Per FPU, the positions its counters can report (see [`recovery::CountWindows`]),
    /// with a margin of a few segments so that no move ends on a marker.
    fn count_windows(&self) -> Vec<[[i32; 2]; 2]> {
        const MARGIN: i32 = 1_000;
        self.knowledge
            .iter()
            .map(|k| {
                [
                    [
                        ALPHA_MIN_COUNT + MARGIN + k.offset[0],
                        ALPHA_MAX_COUNT - MARGIN + k.offset[0],
                    ],
                    [
                        BETA_MIN_COUNT + MARGIN + k.offset[1],
                        BETA_MAX_COUNT - MARGIN + k.offset[1],
                    ],
                ]
            })
            .collect()
    }

    /// Whether every neighbour collided FPU `f` touches in the model was freed in this
    /// round with its circuit open: an open circuit touches nothing, so `f` does not touch
    /// them, and a free command of `f` (protection off) towards where the model, wrong
    /// by as much as the two overlap, places them could close on them again. Its latch is
    /// cleared with the protection; a contact it still has elsewhere stops the next move
    /// at once.
    fn partners_opened(&mut self, f: usize, opened: &[usize]) -> bool {
        let status = self.driver.core.fpus[f].status;
        if !status.collision() || status.alpha_limit() {
            return false;
        }
        let partners =
            recovery::touching_neighbours(&self.instrument.geometry, &self.positions(), f);
        if partners.is_empty() || !partners.iter().all(|j| opened.contains(j)) {
            return false;
        }
        self.note(format!(
            "free: {} not freed: the neighbours it touches in the model{} were freed and touch nothing now",
            self.name(f),
            self.layout_ids(&partners)
        ));
        true
    }

    /// Backs one FPU out of its collision or limit breach with free commands until the
    /// collision circuit (or the limit switch) opens, plus one more for margin, and for a
    /// collision on while the model sees it within the free clearance of a neighbour
    /// and each command parts them further.
    pub(super) async fn free(&mut self, f: usize) -> Result<u32, ControlError> {
        let status = self.driver.core.fpus[f].status;
        let at = self.positions()[f];
        let limit = status.alpha_limit() && !status.collision();
        // The rule: beta folds towards zero (away from the neighbours), alpha turns back
        // inside. For a collision the model may overrule it (the neighbour's arm may be
        // where folding goes).
        let arm = if limit { 0 } else { 1 };
        let rule = {
            let mid = if limit {
                let travel = self.instrument.geometry.travel[f][0];
                (travel[0] + travel[1]) / 2
            } else {
                0
            };
            if at[arm] > mid { -1 } else { 1 }
        };
        let sign = if limit {
            rule
        } else {
            recovery::free_direction(&self.instrument.geometry, &self.positions(), f, arm, rule)
        };
        let dir = if sign < 0 {
            Direction::Clockwise
        } else {
            Direction::AntiClockwise
        };
        let d = usize::from(dir == Direction::Clockwise);
        let used = self
            .db
            .get(&self.serials[f])?
            .map_or(0, |r| r.retries[arm][d]);
        let mut sent = 0;
        let mut clear_after = None;
        let mut closed_at_end = true;
        let mut last_clearance: Option<f64> = None;
        let touching_before =
            recovery::touching_neighbours(&self.instrument.geometry, &self.positions(), f);
        let mut drove_into = None;
        let mut ways = 0;
        // Beyond the budget, one command still probes (and one more gives the margin): a
        // contact that has gone since the budget was spent needs no more than that.
        while used + sent < MAX_FREE_COMMANDS || sent < 2 {
            // The protection is off: no command that would take the arm onto another
            // neighbour in the model (a switch stuck closed, or a neighbour the arm was
            // freed from moving back) is sent.
            drove_into = recovery::free_would_reach(
                &self.instrument.geometry,
                &self.positions(),
                f,
                arm,
                sign,
                &touching_before,
            );
            if let Some(j) = drove_into {
                // A neighbour freed before it may stand just beyond the clearance on its
                // way out: that one makes way, a few times at most.
                if ways < 3 && self.make_way(f, arm, sign, j).await? > 0 {
                    ways += 1;
                    continue;
                }
                self.note(format!(
                    "free: {} stopped: the next command would take it onto {}",
                    self.name(f),
                    self.name(j)
                ));
                break;
            }
            if recovery::free_would_leave_travel(
                &self.instrument.geometry,
                &self.positions(),
                f,
                arm,
                sign,
            ) {
                self.note(format!(
                    "free: {} stopped: the next command would take it beyond its travel",
                    self.name(f)
                ));
                break;
            }
            let s = self.free_command(f, arm, dir).await?;
            sent += 1;
            let closed = if arm == 1 {
                s.collision()
            } else {
                s.alpha_switch() || s.alpha_limit()
            };
            closed_at_end = closed;
            if !closed && clear_after.is_none() {
                clear_after = Some(sent);
            }
            // One more for margin, and on while the model sees the arm nearer than the
            // free clearance and each command takes it further off (the circuit opens at
            // contact; the model, with the camera's uncertainty, may still see the two
            // touching, and it is the model that plans the next move).
            let clearance = recovery::clearance_of(&self.instrument.geometry, &self.positions(), f);
            let model_clear = limit
                || clearance >= recovery::FREE_CLEARANCE
                || last_clearance.is_some_and(|c| clearance <= c);
            last_clearance = Some(clearance);
            if clear_after.is_some_and(|c| sent > c) && model_clear {
                break;
            }
        }
        let serial = self.serials[f].clone();
        self.db
            .update(&[&serial], (0.0, 0.0), |_, r| r.retries[arm][d] += sent)?;
        // At rest again where the counts say.
        self.collapse(&[f], false)?;
        self.note(format!(
            "free: {} {} arm {dir:?} × {sent}",
            self.name(f),
            if arm == 0 { "alpha" } else { "beta" }
        ));
        // A collision circuit that opened and closed again: the arm met another
        // neighbour on the way out (squeezed between two), which the next free frees.
        if clear_after.is_none() || (closed_at_end && !limit) {
            let why = match (clear_after, drove_into) {
                (Some(_), _) => {
                    "free commands met another neighbour: collision circuit closed again"
                }
                (None, Some(_)) => {
                    "free commands stopped before reaching another neighbour: collision circuit still closed"
                }
                (None, None) => "free commands exhausted: collision circuit still closed",
            };
            self.log_health(f, why)?;
            return Err(ControlError::StillColliding(f));
        }
        Ok(sent)
    }
}

/// Whether a position is beyond the datum search's reach.
fn beyond_reach(p: [i32; 2]) -> bool {
    p[0].abs() > DATUM_REACH[0] || p[1].abs() > DATUM_REACH[1]
}
