//! Counters brought back over the FPU's travel.
//!
//! An FPU whose firmware restarted counts from zero wherever its arms stood. Metrology
//! restores it with an offset, but the counters report only alpha −10000..55535 and beta
//! ±32767 (spec §3.3): restarted far from the datum, the counts of the way back would
//! pass that limit, and every path home is refused. RESET_STEPCOUNTER sets the counters
//! to the measured position instead, so the offset becomes zero and every position of
//! the travel range can be counted again. The FPU loses its reference, which it did not
//! have anyway (a restarted FPU is UNINITIALISED), and is enabled before it moves as any
//! restored FPU is.

use fpu_firmware::wire::{ALPHA_MAX_COUNT, ALPHA_MIN_COUNT, BETA_MAX_COUNT, BETA_MIN_COUNT};

use super::{ControlError, Controller};

/// Steps kept clear of the counters' limits at either end of the travel.
const MARGIN: i32 = 1_000;

impl Controller {
    /// Whether FPU `f`'s counters, with its offset, can report every position between
    /// its travel limits and where it stands.
    pub(super) fn counts_cover_travel(&self, f: usize) -> bool {
        let at = self.positions()[f];
        let travel = self.instrument.geometry.travel[f];
        let offset = self.knowledge[f].offset;
        let limits = [
            [ALPHA_MIN_COUNT, ALPHA_MAX_COUNT],
            [BETA_MIN_COUNT, BETA_MAX_COUNT],
        ];
        (0..2).all(|arm| {
            let lo = travel[arm][0].min(at[arm]) - offset[arm];
            let hi = travel[arm][1].max(at[arm]) - offset[arm];
            lo > limits[arm][0] + MARGIN && hi < limits[arm][1] - MARGIN
        })
    }

    /// Sets the counters of the known, resting FPUs in `fpus` whose counts cannot cover
    /// their travel to their positions (offset zero), and writes that to the database.
    /// Returns those rebased; an FPU the command does not reach keeps its offset (its
    /// moves are then refused as before, naming the counters).
    pub(super) async fn rebase_counters(
        &mut self,
        fpus: &[usize],
        label: &str,
    ) -> Result<Vec<usize>, ControlError> {
        let wanted: Vec<usize> = fpus
            .iter()
            .copied()
            .filter(|&f| {
                let k = &self.knowledge[f];
                !k.unknown
                    && !k.fixed
                    && !self.moving(f)
                    && self.answers(f)
                    && !self.counts_cover_travel(f)
            })
            .collect();
        let mut done = Vec::new();
        for f in wanted {
            let at = self.positions()[f];
            let before = self.driver.core.fpus[f].steps;
            let sent = self.driver.reset_step_counters(at[0], at[1], &[f]).await;
            // Read back either way: a lost reply may hide a command that was carried out.
            let _ = self.driver.ping(&[f]).await;
            let now = self.driver.core.fpus[f].steps;
            if now == at && self.answers(f) {
                self.knowledge[f].offset = [0, 0];
                self.log_health(f, "counters set to the measured position")?;
                done.push(f);
            } else if now != before || !self.answers(f) {
                self.knowledge[f].unknown = true;
                self.log_health(f, "counters set, but read back otherwise: unknown")?;
            } else if let Err(e) = sent {
                self.note(format!(
                    "{label}: the counters of {} were not set ({e}): its offset stays",
                    self.name(f)
                ));
            }
        }
        self.collapse(&done, false)?;
        if let Some(&f) = done.first() {
            self.note(format!(
                "{label}: counters of {} FPUs (first {}) set to their measured positions: they cover the travel again",
                done.len(),
                self.name(f)
            ));
        }
        Ok(done)
    }
}
