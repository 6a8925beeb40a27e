//! Counts confirmed before they are written: a damaged reply (a corrupted frame) can carry
//! any count, and one written at rest moves the database where the FPU never went.

use focal_plane::kinematics;

use super::{ControlError, Controller};
use crate::db::TOLERANCE_DEG;

/// Readings after the first that an FPU gets to repeat a count.
const REREADS: usize = 2;

impl Controller {
    /// Of `fpus` (known, at rest), those whose counts may be written. One whose counts
    /// leave the point its record holds is asked again, and its counts stand only once two
    /// readings agree (an FPU that really moved, by free commands, has its record follow
    /// each command, so at rest counts and record agree); one whose readings never agree
    /// keeps its record.
    pub(super) async fn confirmed(&mut self, fpus: &[usize]) -> Result<Vec<usize>, ControlError> {
        let at = self.positions();
        let mut doubtful = Vec::new();
        for &f in fpus {
            let Some(r) = self.db.get(&self.serials[f])? else {
                continue;
            };
            let (a, b) = (
                kinematics::alpha_deg(at[f][0]),
                kinematics::beta_deg(at[f][1]),
            );
            if r.at_rest()
                && !(r.alpha.contains(a, TOLERANCE_DEG) && r.beta.contains(b, TOLERANCE_DEG))
            {
                doubtful.push(f);
            }
        }
        if doubtful.is_empty() {
            return Ok(fpus.to_vec());
        }
        let mut last: Vec<[i32; 2]> = doubtful
            .iter()
            .map(|&f| self.driver.core.fpus[f].steps)
            .collect();
        let mut open = doubtful.clone();
        for _ in 0..REREADS {
            if open.is_empty() {
                break;
            }
            let _ = self.driver.ping(&open).await;
            let mut still = Vec::new();
            for &f in &open {
                let k = doubtful.iter().position(|&d| d == f).expect("doubtful");
                let now = self.driver.core.fpus[f].steps;
                if now != last[k] || !self.answers(f) {
                    still.push(f);
                }
                last[k] = now;
            }
            open = still;
        }
        for &f in &open {
            self.note(format!(
                "{}: its counts differ from reading to reading: its record kept",
                self.name(f)
            ));
        }
        Ok(fpus.iter().copied().filter(|f| !open.contains(f)).collect())
    }
}
