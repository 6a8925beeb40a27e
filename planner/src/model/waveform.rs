//! Waveforms: signed step counts per 125 ms segment for both arms of every FPU.

use serde::{Deserialize, Serialize};

use crate::model::rules::{Limits, SEED_CHANGE, SEED_START};

/// Most segments of a planned move: the firmware holds 256, but the real MOONS grid driver
/// cannot upload a 256th (it compares the reply's one-byte segment count with the number
/// of segments, spec §6.2), so plans stop at 255.
pub const MAX_SEGMENTS: usize = 255;

/// One FPU's waveform: `[alpha, beta]` steps per segment.
pub type Waveform = Vec<[i32; 2]>;

/// A move of the whole grid: every FPU's waveform, all of the same length.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Move {
    /// Per FPU (layout index), the waveform.
    pub waveforms: Vec<Waveform>,
}

impl Move {
    /// Segments of the move.
    pub fn segments(&self) -> usize {
        self.waveforms.first().map_or(0, Vec::len)
    }

    /// Direct moves of every FPU from `start` to `target` steps, each arm on its own
    /// rule-abiding speed profile, padded with leading pauses so that every FPU finishes
    /// at the same time (as the MOONS driver's own generator does).
    pub fn direct(start: &[[i32; 2]], target: &[[i32; 2]], limits: &Limits) -> Move {
        let profiles: Vec<[Vec<i32>; 2]> = start
            .iter()
            .zip(target)
            .map(|(s, t)| [profile(t[0] - s[0], limits), profile(t[1] - s[1], limits)])
            .collect();
        let n = profiles
            .iter()
            .flat_map(|p| [p[0].len(), p[1].len()])
            .max()
            .unwrap_or(0);
        let pad = |p: &[i32]| {
            let mut v = vec![0; n - p.len()];
            v.extend_from_slice(p);
            v
        };
        Move {
            waveforms: profiles
                .iter()
                .map(|[a, b]| {
                    pad(a)
                        .into_iter()
                        .zip(pad(b))
                        .map(|(x, y)| [x, y])
                        .collect()
                })
                .collect(),
        }
    }

    /// Net steps of each FPU.
    pub fn net(&self) -> Vec<[i32; 2]> {
        self.waveforms
            .iter()
            .map(|w| {
                w.iter()
                    .fold([0, 0], |acc, s| [acc[0] + s[0], acc[1] + s[1]])
            })
            .collect()
    }

    /// This move, one segment at rest, then `next` (a pause between them, so that an arm
    /// turning back never reverses inside a segment pair).
    pub fn then(&self, next: &Move) -> Move {
        Move {
            waveforms: self
                .waveforms
                .iter()
                .zip(&next.waveforms)
                .map(|(a, b)| {
                    let mut w = a.clone();
                    w.push([0, 0]);
                    w.extend_from_slice(b);
                    w
                })
                .collect(),
        }
    }

    /// The sign of each arm's last step (0 for an arm this move does not turn): the
    /// direction its gears were last driven in, which is where their backlash sits.
    pub fn last_directions(&self) -> Vec<[i8; 2]> {
        self.waveforms
            .iter()
            .map(|w| {
                [0, 1].map(|arm| {
                    w.iter()
                        .rev()
                        .find(|s| s[arm] != 0)
                        .map_or(0, |s| s[arm].signum() as i8)
                })
            })
            .collect()
    }

    /// The move played backwards (as REVERSE_MOTION does): segments in reverse order with
    /// inverted signs.
    pub fn reversed(&self) -> Move {
        Move {
            waveforms: self
                .waveforms
                .iter()
                .map(|w| w.iter().rev().map(|s| [-s[0], -s[1]]).collect())
                .collect(),
        }
    }
}

/// A speed profile covering `distance` steps that obeys both rule sets: up from a
/// start element ≤ 68 steps in rises of ≤ 50 to at most 250 steps per segment, cruise,
/// and down again; the remainder sits in the ramp where it keeps the changes legal, or as
/// a short last element.
pub fn profile(distance: i32, l: &Limits) -> Vec<i32> {
    let sign = distance.signum();
    let d = distance.unsigned_abs();
    if d == 0 {
        return Vec::new();
    }
    if d <= SEED_START {
        return vec![distance];
    }
    // Ramps 62, 112, 162, 212, 250 (each ≤ 50 above the last).
    let ramp = |peak: u32| -> Vec<u32> {
        let mut v = vec![l.min];
        while *v.last().expect("non-empty") < peak {
            let next = (v.last().expect("non-empty") + SEED_CHANGE).min(peak);
            v.push(next);
        }
        v
    };
    let peaks: Vec<u32> = ramp(l.max);
    // The highest peak whose up-and-down ramp fits.
    let shape = |peak: u32| {
        let up = ramp(peak);
        let mut s = up.clone();
        s.extend(up.iter().rev().skip(1));
        s
    };
    let peak = peaks
        .iter()
        .copied()
        .rev()
        .find(|&p| shape(p).iter().sum::<u32>() <= d)
        .unwrap_or(l.min);
    let mut segs = shape(peak);
    let base: u32 = segs.iter().sum();
    if base > d {
        // Only reached for d < 2 × 62: one minimum element and a short tail.
        segs = vec![l.min];
    }
    let used: u32 = segs.iter().sum();
    let mut rest = d - used;
    let cruise = rest / peak;
    rest -= cruise * peak;
    let top = segs.iter().position(|&s| s == peak).expect("peak in shape");
    for _ in 0..cruise {
        segs.insert(top, peak);
    }
    if rest > 0 {
        if rest <= SEED_START {
            segs.push(rest);
        } else {
            // In the down ramp after the last element ≥ rest: neighbours stay ≤ 50 apart.
            let pos = segs.iter().rposition(|&s| s >= rest).expect("peak ≥ rest") + 1;
            segs.insert(pos, rest);
        }
    }
    segs.into_iter().map(|s| sign * s as i32).collect()
}
