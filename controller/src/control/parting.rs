//! Parting FPUs the model sees nearly touching while no collision circuit is closed: a
//! move cut short (an FPU powered off mid-move while its neighbour went on) can leave two
//! FPUs 0.02 mm apart. The planners' conservative engine cannot start that close, and the
//! firmware's free commands work only after a contact, so each such pair is parted by the
//! smallest single-arm move that clears it, run as an ordinary verified move (the exact
//! swept test of verification admits any path that never touches).

use super::{ControlError, Controller};
use crate::driver::DriverError;
use crate::fps::Operation;
use planner::model::geometry::Geometry;
use planner::model::waveform::Move;
use planner::planners::recovery;

impl Controller {
    /// Parts every pair nearer than the free clearance (after the free commands, which
    /// leave no circuit closed): one verified move per pair. A pair the model sees
    /// overlapping is parted only by a move that takes it steadily apart, with neither
    /// circuit closed; otherwise [`ControlError::TouchingInModel`].
    pub(super) async fn part_near_contacts(&mut self) -> Result<usize, ControlError> {
        let inst = self.instrument.clone();
        let g = &inst.geometry;
        let mut at = self.positions();
        let fixed = self.fixed();
        let partings = recovery::free_moves_avoiding(g, &mut at, &fixed, &self.blocked_partings)
            .map_err(ControlError::Recovery)?;
        let mut done = 0;
        for (who, d) in partings {
            let start = self.positions();
            // Overlapping in the model with no circuit closed: the two are apart (the
            // circuit says so) but the model, with the camera's uncertainty, places them
            // into each other, and verification refuses any path from there. A move that
            // takes them steadily apart is what a free command would do: verified against
            // every other neighbour, this pair by the steady parting alone.
            let overlapping: Vec<usize> = g.reach[who]
                .iter()
                .copied()
                .filter(|&j| {
                    recovery::separation(g, who, start[who], j, start[j]) < recovery::TOUCHING
                })
                .collect();
            let closed = |f: usize| self.driver.core.fpus[f].status.collision();
            if closed(who)
                || overlapping
                    .iter()
                    .any(|&j| closed(j) || !recovery::parts_steadily(g, &start, who, d, j))
            {
                return Err(ControlError::TouchingInModel(who));
            }
            let mut tolerated: Vec<(usize, usize)> = overlapping
                .iter()
                .map(|&j| (who.min(j), who.max(j)))
                .collect();
            // Two others overlapping in the model stand still in this move, so it cannot
            // change their contact: their own parting comes in its turn.
            tolerated.extend(standing_overlaps(g, &start, who));
            let mut target = start.clone();
            target[who] = [start[who][0] + d[0], start[who][1] + d[1]];
            let mv = Move::direct(&start, &target, &self.driver.limits);
            let label = format!("parting move {}", done + 1);
            self.note(format!(
                "{label}: {} is {:.3} mm from a neighbour: alpha {:+}, beta {:+} steps",
                self.name(who),
                recovery::clearance_of(g, &start, who),
                d[0],
                d[1]
            ));
            let result = self
                .run_move_tolerating(&mv, Operation::Recover, &label, &tolerated)
                .await;
            if let Err(ControlError::Driver(DriverError::Collision(_))) = &result {
                // The grid has a neighbour that way the model has not: the next round
                // (after the free commands) parts the pair another way.
                self.blocked_partings.push((who, d.map(i32::signum)));
            }
            result?;
            done += 1;
        }
        Ok(done)
    }
}

/// Pairs `(a, b)`, `a < b`, neither of them `mover`, that overlap in the model at `at`.
fn standing_overlaps(g: &Geometry, at: &[[i32; 2]], mover: usize) -> Vec<(usize, usize)> {
    (0..g.reach.len())
        .filter(|&a| a != mover)
        .flat_map(|a| {
            g.reach[a]
                .iter()
                .copied()
                .filter(move |&b| b > a && b != mover)
                .map(move |b| (a, b))
        })
        .filter(|&(a, b)| recovery::separation(g, a, at[a], b, at[b]) < recovery::TOUCHING)
        .collect()
}
