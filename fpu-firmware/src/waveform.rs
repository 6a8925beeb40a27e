//! The waveform table: up to 256 segments of signed step counts per arm.

use crate::wire::WaveformError;

/// Segments the table holds (spec §6.2).
pub const MAX_SEGMENTS: usize = 256;

/// Signed steps of both arms for every segment, with the flags the status word reports.
///
/// 16-bit entries are enough: a segment field carries at most 14 bits of magnitude.
#[derive(Clone)]
pub struct WaveformTable {
    steps: [[i16; 2]; MAX_SEGMENTS],
    len: u16,
    valid: bool,
    ready: bool,
    reversed: bool,
}

impl Default for WaveformTable {
    fn default() -> Self {
        WaveformTable {
            steps: [[0; 2]; MAX_SEGMENTS],
            len: 0,
            valid: false,
            ready: false,
            reversed: false,
        }
    }
}

impl WaveformTable {
    /// Starts a new waveform: empties the table and clears every flag.
    pub fn begin(&mut self) {
        self.len = 0;
        self.valid = false;
        self.ready = false;
        self.reversed = false;
    }

    /// Appends one segment.
    pub fn push(&mut self, alpha: i16, beta: i16) -> Result<(), WaveformError> {
        let slot = self
            .steps
            .get_mut(self.len as usize)
            .ok_or(WaveformError::TooBig)?;
        *slot = [alpha, beta];
        self.len += 1;
        Ok(())
    }

    /// Marks the waveform complete: valid and ready to run forward.
    pub fn finish(&mut self) {
        self.valid = true;
        self.ready = true;
        self.reversed = false;
    }

    /// Forgets the waveform (after an abort, collision or protection reset).
    pub fn invalidate(&mut self) {
        self.valid = false;
        self.ready = false;
    }

    /// Arms the stored waveform to run forward (`false`) or reversed (`true`).
    pub fn arm(&mut self, reversed: bool) {
        self.reversed = reversed;
        self.ready = true;
    }

    /// The waveform ran: it stays valid for REPEAT / REVERSE but is no longer ready.
    pub fn consume(&mut self) {
        self.ready = false;
    }

    /// Segments stored.
    pub fn len(&self) -> usize {
        self.len as usize
    }

    /// Whether no segment is stored.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Status bit 8.
    pub fn valid(&self) -> bool {
        self.valid
    }

    /// Status bit 9.
    pub fn ready(&self) -> bool {
        self.ready
    }

    /// Status bit 10.
    pub fn reversed(&self) -> bool {
        self.reversed
    }

    /// Steps of the `k`-th executed segment: reversed runs play the table backwards with
    /// inverted signs, so a reverse move retraces the forward one exactly.
    pub fn executed_segment(&self, k: usize) -> [i32; 2] {
        let n = self.len();
        if k >= n {
            return [0, 0];
        }
        let (idx, sign) = if self.reversed {
            (n - 1 - k, -1)
        } else {
            (k, 1)
        };
        let [a, b] = self.steps[idx];
        [sign * a as i32, sign * b as i32]
    }

    /// Net steps of the whole waveform as it will execute.
    pub fn net_steps(&self) -> [i32; 2] {
        (0..self.len()).fold([0, 0], |acc, k| {
            let s = self.executed_segment(k);
            [acc[0] + s[0], acc[1] + s[1]]
        })
    }
}
