//! configMotion (spec §6.4): every waveform checked against the motor rules and every
//! FPU's state before anything is sent; then the segments go out round by round (segment
//! k to every FPU, so all 15 buses stay busy), a confirmed round is checked, and the
//! upload restarts or repeats where the FPUs are not where it should have left them.

use fpu_firmware::wire::{FpuState, WaveformError};

use super::core::oversized;
use super::error::DriverError;
use super::link::GridDriver;
use crate::plan::rules;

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
    /// Restarts from segment 0.
    pub resends: u32,
    /// Whole-call repeats.
    pub retries: u32,
    /// Driver milliseconds from the first frame to the last confirmation.
    pub elapsed_ms: u64,
}

/// Why one upload attempt stopped.
enum Attempt {
    /// FPUs that are not where a confirmed round should have left them.
    Resend(Vec<usize>),
    /// Time-outs or a lost connection.
    Failed(DriverError),
}

impl GridDriver {
    /// Uploads `table` (driver id, waveform) after checking it; nothing is sent if any
    /// check fails. Locked FPUs are fixed obstacles: they are never addressed and do not
    /// block the call.
    pub async fn config_motion(
        &mut self,
        table: &[(usize, Vec<[i32; 2]>)],
        options: UploadOptions,
    ) -> Result<UploadReport, DriverError> {
        self.check_table(table, options)?;
        let start = self.now_ms();
        let mut report = UploadReport::default();
        let mut todo: Vec<usize> = (0..table.len()).collect();
        loop {
            let mut resends = 0;
            let err = loop {
                match self.attempt(table, &todo).await {
                    Ok(()) => {
                        report.elapsed_ms = self.now_ms() - start;
                        return Ok(report);
                    }
                    Err(Attempt::Resend(_)) if resends < self.upload.max_resend => {
                        resends += 1;
                        report.resends += 1;
                    }
                    Err(Attempt::Resend(fpus)) => break DriverError::MaxRetries(fpus),
                    Err(Attempt::Failed(e @ DriverError::WaveformRejected { .. })) => {
                        return Err(e);
                    }
                    Err(Attempt::Failed(e)) => break e,
                }
            };
            let retryable = matches!(err, DriverError::Timeout(_) | DriverError::MaxRetries(_));
            if !retryable || report.retries >= self.upload.max_retry {
                return Err(err);
            }
            report.retries += 1;
            // Re-ping so the mirrors are fresh, then repeat for the FPUs not yet ready.
            self.ping(&todo.iter().map(|&k| table[k].0).collect::<Vec<_>>())
                .await
                .ok();
            todo.retain(|&k| {
                let (f, w) = &table[k];
                let m = &self.core.fpus[*f];
                !(m.state == S::ReadyForward && m.segments as usize == w.len())
            });
            if todo.is_empty() {
                report.elapsed_ms = self.now_ms() - start;
                return Ok(report);
            }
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

    /// One pass over the segments for the table rows in `todo`.
    async fn attempt(
        &mut self,
        table: &[(usize, Vec<[i32; 2]>)],
        todo: &[usize],
    ) -> Result<(), Attempt> {
        let n = table[todo[0]].1.len();
        for k in 0..n {
            for &row in todo {
                let (f, w) = &table[row];
                self.core.segment(*f, w, k);
            }
            if !self.core.confirms(k, n) {
                continue;
            }
            self.settle().await.map_err(Attempt::Failed)?;
            self.report("upload", k as u64 + 1, n as u64);
            let mut wrong = Vec::new();
            for &row in todo {
                let fpu = table[row].0;
                let m = &self.core.fpus[fpu];
                if m.waveform_status != WaveformError::Ok {
                    return Err(Attempt::Failed(DriverError::WaveformRejected {
                        fpu,
                        status: m.waveform_status,
                    }));
                }
                let fine = if k + 1 == n {
                    m.state == S::ReadyForward && m.segments as usize == n
                } else {
                    m.state == S::Loading
                };
                if !fine {
                    wrong.push(fpu);
                }
            }
            if !wrong.is_empty() {
                return Err(Attempt::Resend(wrong));
            }
        }
        Ok(())
    }
}
