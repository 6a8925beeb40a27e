//! configMotion (spec §6.4): every waveform checked against the motor rules and every
//! FPU's state before anything is sent; then the segments go out round by round (segment
//! k to every FPU, so all 15 buses stay busy), a confirmed round is checked, and the
//! upload restarts or repeats where the FPUs are not where it should have left them.

use fpu_firmware::wire::{FpuState, WaveformError};

use super::core::oversized;
use super::error::DriverError;
use super::link::GridDriver;
use planner::model::rules;

use FpuState as S;

/// Segments the firmware's table holds.
pub const MAX_SEGMENTS: usize = 256;

/// Options of an upload.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct UploadOptions {
    /// Let FPUs that are not referenced (RESTING after ENABLE_MOVE) take waveforms.
    pub allow_uninitialized: bool,
}

/// What an upload took.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct UploadReport {
    /// Passes after the first (each re-sends, from segment 0, only the FPUs that were
    /// not where a confirmed round should have left them, or did not answer).
    pub resends: u32,
    /// FPUs re-sent, summed over the passes.
    pub fpus_resent: u32,
    /// Driver milliseconds from the first frame to the last confirmation.
    pub elapsed_ms: u64,
}

impl GridDriver {
    /// Uploads `table` (driver id, waveform) after checking it; nothing is sent if any
    /// check fails. Locked FPUs are fixed obstacles: they are never addressed and do not
    /// block the call. An FPU found wrong at a confirmed round (a lost frame) or silent
    /// drops out of the pass and starts again from segment 0 in the next one, up to
    /// [`super::UploadPolicy::max_resend`] passes; the others carry on, so one lost frame
    /// costs one FPU's upload, not the grid's.
    pub async fn config_motion(
        &mut self,
        table: &[(usize, Vec<[i32; 2]>)],
        options: UploadOptions,
    ) -> Result<UploadReport, DriverError> {
        if table.is_empty() {
            return Err(DriverError::NoMovableFpus);
        }
        self.check_table(table, options)?;
        let start = self.now_ms();
        let mut report = UploadReport::default();
        let mut todo: Vec<usize> = (0..table.len()).collect();
        loop {
            let (wrong, silent) = self.attempt(table, &todo).await?;
            if wrong.is_empty() && silent.is_empty() {
                report.elapsed_ms = self.now_ms() - start;
                return Ok(report);
            }
            let fpus = |rows: &[usize]| rows.iter().map(|&r| table[r].0).collect::<Vec<_>>();
            if report.resends >= self.upload.max_resend {
                return Err(if wrong.is_empty() {
                    DriverError::Timeout(fpus(&silent))
                } else {
                    DriverError::MaxRetries(fpus(&[wrong, silent].concat()))
                });
            }
            todo = [wrong, silent].concat();
            todo.sort_unstable();
            report.resends += 1;
            report.fpus_resent += todo.len() as u32;
        }
    }

    fn check_table(
        &self,
        table: &[(usize, Vec<[i32; 2]>)],
        options: UploadOptions,
    ) -> Result<(), DriverError> {
        let n = table.first().map_or(0, |(_, w)| w.len());
        for (fpu, w) in table {
            self.select(&[*fpu])?;
            if w.len() != n {
                return Err(DriverError::RaggedWaveforms);
            }
            if w.len() > MAX_SEGMENTS {
                return Err(DriverError::TooManySections {
                    fpu: *fpu,
                    segments: w.len(),
                });
            }
            if w.is_empty() {
                return Err(DriverError::InvalidParameter(format!(
                    "FPU {fpu}: empty waveform"
                )));
            }
            if let Some((segment, steps)) = oversized(w) {
                return Err(DriverError::InvalidParameter(format!(
                    "FPU {fpu}: segment {segment} has {steps} steps, more than the protocol carries"
                )));
            }
            rules::check(w, &self.limits).map_err(|violation| DriverError::InvalidWaveform {
                fpu: *fpu,
                violation,
            })?;
            if self.core.fpus[*fpu].state == S::Locked {
                return Err(DriverError::Locked { fpu: *fpu });
            }
        }
        // Over the whole grid, as the MOONS driver checks (locked FPUs aside).
        for (fpu, m) in self.core.fpus.iter().enumerate() {
            match m.state {
                S::Locked => {}
                S::ObstacleError => return Err(DriverError::UnresolvedCollision { fpu }),
                S::Aborted => return Err(DriverError::InAbortedState { fpu }),
                S::AtDatum | S::Loading | S::ReadyForward | S::ReadyReverse | S::Resting => {
                    if !options.allow_uninitialized && !m.status.referenced() {
                        return Err(DriverError::NotCalibrated { fpu });
                    }
                }
                state => return Err(DriverError::InvalidState { fpu, state }),
            }
        }
        Ok(())
    }

    /// One pass over the segments for the table rows in `todo`: the rows that went
    /// wrong and the rows that fell silent drop out on the way and are returned.
    async fn attempt(
        &mut self,
        table: &[(usize, Vec<[i32; 2]>)],
        todo: &[usize],
    ) -> Result<(Vec<usize>, Vec<usize>), DriverError> {
        let n = table[todo[0]].1.len();
        let mut active = todo.to_vec();
        let (mut wrong, mut silent) = (Vec::new(), Vec::new());
        for k in 0..n {
            for &row in &active {
                let (f, w) = &table[row];
                self.core.segment(*f, w, k);
            }
            if !self.core.confirms(k, n) {
                continue;
            }
            match self.settle().await {
                Ok(()) => {}
                Err(DriverError::Timeout(fpus)) => {
                    active.retain(|&row| {
                        let gone = fpus.contains(&table[row].0);
                        if gone {
                            silent.push(row);
                        }
                        !gone
                    });
                }
                Err(e) => return Err(e),
            }
            let mut still = Vec::new();
            for &row in &active {
                let fpu = table[row].0;
                let m = &self.core.fpus[fpu];
                if m.waveform_status != WaveformError::Ok {
                    return Err(DriverError::WaveformRejected {
                        fpu,
                        status: m.waveform_status,
                    });
                }
                let fine = if k + 1 == n {
                    m.state == S::ReadyForward && stored(m.segments, n)
                } else {
                    m.state == S::Loading && m.segments as usize == k + 1
                };
                if fine {
                    still.push(row);
                } else {
                    wrong.push(row);
                }
            }
            active = still;
            self.report("upload", k as u64 + 1, n as u64);
            tracing::debug!(
                "upload: {} of {n} segments confirmed by {} FPUs",
                k + 1,
                active.len()
            );
            if active.is_empty() {
                break;
            }
        }
        Ok((wrong, silent))
    }
}

/// Whether the reply's segment count says `n` segments are stored. The count is one
/// byte: a full 256-segment table reads 255, so the core also confirms segment 254 of
/// such a table (which must read 255 exactly) and the last one must leave the FPU
/// READY_FORWARD — together they prove all 256 arrived.
fn stored(count: u8, n: usize) -> bool {
    count as usize == n.min(255)
}
