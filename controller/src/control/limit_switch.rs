//! FPUs standing on their alpha limit switch before a datum search.
//!
//! The alpha switch is active in a band just beyond each end of the travel (spec §6.1).
//! A datum search passes into the band at the datum end and backs out of it; power cut
//! on the way leaves the arm in the band. FIND_DATUM is refused there (error 0xD), and a
//! motion stops at once as a limit breach (the firmware checks the switch as it runs,
//! spec §5.3). The way out is the grid driver's for a breach: FREE_ALPHA_LIMIT_BREACH,
//! which needs the FPU in OBSTACLE_ERROR. So a verified move off the switch is
//! started; the firmware stops it as a breach before it steps, and the breach is then
//! freed as recovery frees any.

use fpu_firmware::wire::FpuState;

use super::{ControlError, Controller};
use crate::driver::DriverError;
use crate::fps::Operation;
use planner::model::waveform::Move;

/// Steps of the move off the switch: more than the switch band (2°).
const OFF_SWITCH_STEPS: i32 = 300;

impl Controller {
    /// Frees the FPUs among `fpus` whose alpha switch is active, so that their datum
    /// search is not refused. Returns those freed.
    pub(super) async fn leave_alpha_switch(
        &mut self,
        fpus: &[usize],
    ) -> Result<Vec<usize>, ControlError> {
        // The status of the last reply: a search refused for a switch not seen yet is
        // refused as it always was.
        let on: Vec<usize> = fpus
            .iter()
            .copied()
            .filter(|&f| {
                let m = &self.driver.core.fpus[f];
                !self.knowledge[f].unknown
                    && self.answers(f)
                    && m.status.alpha_switch()
                    && m.state != FpuState::ObstacleError
            })
            .collect();
        let Some(&first) = on.first() else {
            return Ok(Vec::new());
        };
        self.note(format!(
            "datum: {} FPUs stand on the alpha limit switch (first {}): the search is refused there; freed first",
            on.len(),
            self.name(first)
        ));
        let start = self.positions();
        let target: Vec<[i32; 2]> = (0..self.len())
            .map(|f| {
                if !on.contains(&f) {
                    return start[f];
                }
                let travel = self.instrument.geometry.travel[f][0];
                let inward = if start[f][0] > (travel[0] + travel[1]) / 2 {
                    -OFF_SWITCH_STEPS
                } else {
                    OFF_SWITCH_STEPS
                };
                [start[f][0] + inward, start[f][1]]
            })
            .collect();
        let mv = Move::direct(&start, &target, &self.driver.limits);
        match self
            .run_move(&mv, Operation::Recover, "off the alpha switch")
            .await
        {
            Ok(_) | Err(ControlError::Driver(DriverError::LimitBreach(_))) => {}
            Err(e) => return Err(e),
        }
        let _ = self.driver.ping(&on).await;
        let mut freed = Vec::new();
        for &f in &on {
            let status = self.driver.core.fpus[f].status;
            if self.driver.core.fpus[f].state == FpuState::ObstacleError && status.alpha_limit() {
                self.free(f).await?;
                freed.push(f);
            }
        }
        if !freed.is_empty() {
            self.driver.enable_alpha_limit_protection().await?;
        }
        Ok(freed)
    }
}
