//! Loaded waveforms outside a move.
//!
//! SYNC starts every FPU that holds a loaded waveform, not only the movers: an FPU that
//! an upload reached before the connection went, or that was silent when this session
//! started (a predecessor's upload), would start a motion no verification admitted.
//! Before a SYNC, such FPUs outside the move are discarded (ABORT_MOTION: waveform
//! invalid, RESTING). One that may hold a waveform but does not answer cannot be: the
//! movers are then started one by one (EXECUTE_MOTION each, as the grid driver does for
//! a subset), which no other FPU obeys.

use fpu_firmware::wire::FpuState;

use super::{ControlError, Controller};
use crate::driver::Dispatch;

/// Whether a firmware state holds a loaded (or half-loaded) waveform.
fn loaded(state: FpuState) -> bool {
    matches!(
        state,
        FpuState::Loading | FpuState::ReadyForward | FpuState::ReadyReverse
    )
}

impl Controller {
    /// Discards the waveforms of FPUs outside `movers`; returns how the movers may be
    /// started (SYNC, or one by one when a silent FPU may still hold a waveform).
    pub(super) async fn discard_strays(
        &mut self,
        label: &str,
        movers: &[usize],
    ) -> Result<Dispatch, ControlError> {
        let outside: Vec<usize> = (0..self.len())
            .filter(|&f| {
                !movers.contains(&f)
                    && self.knowledge[f].may_hold_waveform
                    && self.driver.core.fpus[f].state != FpuState::Locked
            })
            .collect();
        if outside.is_empty() {
            return Ok(Dispatch::Sync);
        }
        let strays = self.still_loaded(&outside).await;
        if strays.is_empty() {
            return Ok(Dispatch::Sync);
        }
        // Sent to the silent ones too: if it arrives, it discards what they hold.
        let _ = self.driver.abort(Dispatch::Unicast, &strays).await;
        let left = self.still_loaded(&strays).await;
        let discarded = strays.len() - left.len();
        if discarded > 0 {
            self.note(format!(
                "{label}: waveforms of {discarded} FPUs outside the move discarded (first {})",
                self.name(strays[0])
            ));
        }
        if let Some(&f) = left.first() {
            self.note(format!(
                "{label}: {} FPUs outside the move may hold a waveform and do not answer (first {}): the movers are started one by one, not by SYNC",
                left.len(),
                self.name(f)
            ));
            return Ok(Dispatch::Unicast);
        }
        Ok(Dispatch::Sync)
    }

    /// Pings `fpus` and returns those that may still hold a waveform: those whose reply
    /// shows one, and those that did not reply (what the mirror holds of them is old).
    async fn still_loaded(&mut self, fpus: &[usize]) -> Vec<usize> {
        let silent = match self.driver.ping(fpus).await {
            Ok(()) => Vec::new(),
            Err(e) if !e.fpus().is_empty() => e.fpus(),
            Err(_) => fpus.to_vec(),
        };
        for &f in fpus {
            if !silent.contains(&f) && self.answers(f) {
                self.knowledge[f].may_hold_waveform = loaded(self.driver.core.fpus[f].state);
            }
        }
        fpus.iter()
            .copied()
            .filter(|&f| self.knowledge[f].may_hold_waveform)
            .collect()
    }
}
