//! Making way for a collided FPU caught between two neighbours: the one freed first
//! stands just beyond the free clearance, on the other's way out, and the model then
//! stops the other's free commands before they close on it. While it is still in
//! OBSTACLE_ERROR its own free commands can take it further off (spec §5).

use fpu_firmware::wire::{Direction, FpuState};

use super::{ControlError, Controller};
use planner::planners::recovery::{self, FREE_CLEARANCE, FREE_COMMAND_STEPS};

/// Most free commands one making of way sends.
const MAKE_WAY_COMMANDS: u32 = 30;

/// Free steps of the caught FPU (in commands) that must keep [`FREE_CLEARANCE`] from
/// the neighbour once way is made.
const LOOKAHEAD_COMMANDS: i32 = 5;

impl Controller {
    /// Moves neighbour `j` away from collided FPU `f`, whose free commands of `arm` in
    /// direction `sign` would take it onto `j`: free commands of `j`'s beta, each the
    /// model's choice and checked against every other neighbour, until `f`'s next
    /// steps keep the free clearance from `j`. Only a `j` in OBSTACLE_ERROR with its
    /// circuit open moves (free commands are refused otherwise; one still closed is
    /// caught itself). Returns the commands sent.
    pub(super) async fn make_way(
        &mut self,
        f: usize,
        arm: usize,
        sign: i32,
        j: usize,
    ) -> Result<u32, ControlError> {
        let m = &self.driver.core.fpus[j];
        if m.state != FpuState::ObstacleError || m.status.collision() || m.status.alpha_limit() {
            return Ok(0);
        }
        let inst = self.instrument.clone();
        let g = &inst.geometry;
        let step = |at: [i32; 2], k: i32| {
            let mut p = at;
            p[arm] += sign * k * FREE_COMMAND_STEPS;
            p
        };
        let mut sent = [0u32; 2];
        while sent[0] + sent[1] < MAKE_WAY_COMMANDS {
            let at = self.positions();
            let clear = (1..=LOOKAHEAD_COMMANDS)
                .all(|k| recovery::separation(g, f, step(at[f], k), j, at[j]) >= FREE_CLEARANCE);
            if clear {
                break;
            }
            let Some(s) = recovery::make_way_direction(g, &at, j, f, step(at[f], 1)) else {
                break;
            };
            let dir = if s < 0 {
                Direction::Clockwise
            } else {
                Direction::AntiClockwise
            };
            let status = self.free_command(j, 1, dir).await?;
            sent[usize::from(dir == Direction::Clockwise)] += 1;
            if status.collision() {
                break; // it met something the model did not place: no further
            }
        }
        let total = sent[0] + sent[1];
        if total > 0 {
            let serial = self.serials[j].clone();
            self.db.update(&[&serial], (0.0, 0.0), |_, r| {
                r.retries[1][0] += sent[0];
                r.retries[1][1] += sent[1];
            })?;
            self.collapse(&[j], false)?;
            self.note(format!(
                "free: {} beta × {total} to make way for {}",
                self.name(j),
                self.name(f)
            ));
        }
        Ok(total)
    }
}
