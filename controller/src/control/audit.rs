//! The verifier's ledger: every motion the gate let through, as it was checked, so that
//! a test harness can hold what the FPUs executed against what was verified (a motion
//! run from stale waveforms, or uploaded past the gate, shows up as missing here).

/// One motion the gate admitted.
#[derive(Debug, Clone, PartialEq)]
pub struct AdmittedMotion {
    /// What the controller called it ("scenario move", "reverse", "calibration", …).
    pub label: String,
    /// The positions it was verified from (steps, by driver id).
    pub start: Vec<[i32; 2]>,
    /// Per FPU, the segments as they execute.
    pub waveforms: Vec<Vec<[i32; 2]>>,
    /// Whether the engineering override let it through unverified.
    pub overridden: bool,
}

impl AdmittedMotion {
    /// Whether FPU `fpu` executing `segments` is this motion's part for it (an FPU
    /// whose waveform is all zeros does not move, so it has no part).
    pub fn covers(&self, fpu: usize, segments: &[[i32; 2]]) -> bool {
        self.waveforms
            .get(fpu)
            .is_some_and(|w| trimmed(w) == trimmed(segments))
    }
}

/// A waveform without its trailing zero segments (they do not move anything).
fn trimmed(w: &[[i32; 2]]) -> &[[i32; 2]] {
    let end = w.iter().rposition(|s| *s != [0, 0]).map_or(0, |k| k + 1);
    &w[..end]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn motion() -> AdmittedMotion {
        AdmittedMotion {
            label: "m".into(),
            start: vec![[0, 0]; 2],
            waveforms: vec![vec![[10, 5], [3, 0], [0, 0]], vec![[0, 0]]],
            overridden: false,
        }
    }

    #[test]
    fn covers_its_own_waveforms_and_nothing_else() {
        let m = motion();
        assert!(m.covers(0, &[[10, 5], [3, 0]]));
        assert!(m.covers(0, &[[10, 5], [3, 0], [0, 0], [0, 0]]));
        assert!(!m.covers(0, &[[10, 5]]));
        assert!(
            !m.covers(0, &[[-3, 0], [-10, -5]]),
            "the reverse is another motion"
        );
        assert!(!m.covers(1, &[[1, 0]]));
        assert!(!m.covers(2, &[[10, 5], [3, 0]]), "no such FPU");
    }
}
