//! Free commands: one at a time, the database following each, and on two axes at once
//! for a collided FPU one arm's free commands cannot part (see [`joint_free`]; spec §5:
//! a free command moves its arm 10 steps with the protection off, in OBSTACLE_ERROR only,
//! whatever put the FPU there).

use focal_plane::kinematics;
use fpu_firmware::wire::{Direction, FpuState, StatusWord};

use super::{ControlError, Controller};
use crate::db::Interval;
use planner::planners::joint_free::{joint_free, schedule};
use planner::planners::recovery::{self, FREE_COMMAND_STEPS};

impl Controller {
    /// One free command (FREE_BETA_COLLISION for `arm` 1, FREE_ALPHA_LIMIT_BREACH for 0);
    /// the status word it answered with. Each moves the arm: the database follows it (the
    /// interval grows to the new counts) so that a crash in a series loses nothing.
    pub(super) async fn free_command(
        &mut self,
        f: usize,
        arm: usize,
        dir: Direction,
    ) -> Result<StatusWord, ControlError> {
        let s = if arm == 1 {
            self.driver.free_beta_collision(f, dir).await?
        } else {
            self.driver.free_alpha_limit_breach(f, dir).await?
        };
        let now = self.positions()[f];
        let serial = self.serials[f].clone();
        let travelled = self.knowledge[f]
            .travelled
            .map(|t| [0, 1].map(|a| [t[a][0].min(now[a]), t[a][1].max(now[a])]));
        self.knowledge[f].travelled = travelled;
        self.db.update(&[&serial], (0.0, 0.0), |_, r| {
            r.alpha = r.alpha.union(Interval::at(kinematics::alpha_deg(now[0])));
            r.beta = r.beta.union(Interval::at(kinematics::beta_deg(now[1])));
            r.travelled = travelled;
        })?;
        Ok(s)
    }

    /// Frees collided FPU `f` on two axes at once: its beta with the beta of a collided
    /// neighbour it touches in the model (one of `collided`, still in OBSTACLE_ERROR),
    /// or else its own alpha with its beta; one free command of each axis in turn, in
    /// proportion, to where the model shows both FPUs clear. The free commands sent per
    /// FPU; `None` if no such turns part it in the model.
    pub(super) async fn free_jointly(
        &mut self,
        f: usize,
        collided: &[usize],
    ) -> Result<Option<Vec<(usize, u32)>>, ControlError> {
        let at = self.positions();
        let g = &self.instrument.geometry;
        let found = recovery::touching_neighbours(g, &at, f)
            .into_iter()
            .filter(|j| {
                collided.contains(j) && self.driver.core.fpus[*j].state == FpuState::ObstacleError
            })
            .map(|j| [(f, 1), (j, 1)])
            .chain([[(f, 0), (f, 1)]])
            .find_map(|axes| joint_free(g, &at, axes).map(|found| (axes, found)));
        let Some((axes, (turn, order))) = found else {
            self.note(format!(
                "free: {} parts in the model neither with a collided neighbour it touches nor by its alpha with its beta",
                self.name(f)
            ));
            return Ok(None);
        };
        let commands = turn.map(|d| d.unsigned_abs() / FREE_COMMAND_STEPS as u32);
        let dirs = turn.map(|d| {
            if d < 0 {
                Direction::Clockwise
            } else {
                Direction::AntiClockwise
            }
        });
        let mut sent = [0u32; 2];
        for i in schedule(commands, order) {
            self.free_command(axes[i].0, axes[i].1, dirs[i]).await?;
            sent[i] += 1;
        }
        for i in 0..2 {
            let (p, arm) = axes[i];
            let serial = self.serials[p].clone();
            let d = usize::from(dirs[i] == Direction::Clockwise);
            self.db
                .update(&[&serial], (0.0, 0.0), |_, r| r.retries[arm][d] += sent[i])?;
        }
        let mut fpus = vec![axes[0].0, axes[1].0];
        fpus.dedup();
        self.collapse(&fpus, false)?;
        let arm = |a: usize| if a == 0 { "alpha" } else { "beta" };
        self.note(format!(
            "free: {} {} {:?} × {} with {} {} {:?} × {}",
            self.name(axes[0].0),
            arm(axes[0].1),
            dirs[0],
            sent[0],
            self.name(axes[1].0),
            arm(axes[1].1),
            dirs[1],
            sent[1]
        ));
        // The collision circuit, as the last beta free command of each FPU left it (the
        // firmware reads it then, not on an alpha free: an FPU only its alpha turned
        // is taken as the model has it, and a contact it still has stops the next move).
        let _ = self.driver.ping(&fpus).await;
        let beta_sent = |p: usize| (0..2).any(|i| axes[i] == (p, 1) && sent[i] > 0);
        if let Some(&p) = fpus
            .iter()
            .find(|&&p| beta_sent(p) && self.driver.core.fpus[p].status.collision())
        {
            self.log_health(p, "freed on two axes: collision circuit still closed")?;
            return Err(ControlError::StillColliding(p));
        }
        Ok(Some(
            fpus.iter()
                .map(|&p| {
                    let n = (0..2).filter(|&i| axes[i].0 == p).map(|i| sent[i]).sum();
                    (p, n)
                })
                .collect(),
        ))
    }
}
