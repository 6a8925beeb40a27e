//! What a path's counters pass through: the envelope the database holds while it runs,
//! and whether the firmware's counters can report all of it.

use fpu_firmware::wire::{ALPHA_MAX_COUNT, ALPHA_MIN_COUNT, BETA_MAX_COUNT, BETA_MIN_COUNT};

/// The envelope of a path from `start`: the range each arm passes through (steps).
pub fn envelope(start: [i32; 2], waveform: &[[i32; 2]]) -> [[i32; 2]; 2] {
    let mut at = start;
    let mut env = [[start[0], start[0]], [start[1], start[1]]];
    for s in waveform {
        for k in 0..2 {
            at[k] += s[k];
            env[k] = [env[k][0].min(at[k]), env[k][1].max(at[k])];
        }
    }
    env
}

/// Whether the firmware's counters (position − `offset`) stay strictly inside what the
/// wire can report all along `waveform` from `start`.
pub fn countable(offset: [i32; 2], start: [i32; 2], waveform: &[[i32; 2]]) -> bool {
    let e = envelope(start, waveform);
    let inside = |v: i32, lo: i32, hi: i32| v > lo && v < hi;
    inside(e[0][0] - offset[0], ALPHA_MIN_COUNT, ALPHA_MAX_COUNT)
        && inside(e[0][1] - offset[0], ALPHA_MIN_COUNT, ALPHA_MAX_COUNT)
        && inside(e[1][0] - offset[1], BETA_MIN_COUNT, BETA_MAX_COUNT)
        && inside(e[1][1] - offset[1], BETA_MIN_COUNT, BETA_MAX_COUNT)
}

/// An envelope widened by how far the true position may be from the counted one.
pub fn widened(e: [[i32; 2]; 2], spread: [i32; 2]) -> [[i32; 2]; 2] {
    [0, 1].map(|k| [e[k][0] - spread[k], e[k][1] + spread[k]])
}
