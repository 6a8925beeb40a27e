//! What must hold after any run, whatever faults it met: the invariants a fault campaign
//! checks (and every scenario with it). Each check compares the simulator's ground truth
//! (the world's contacts, what the firmware executed, where the arms truly are) with what
//! the controller did and believes; none trusts the controller's own account.

use controller::control::{AdmittedMotion, Controller};
use controller::db::TOLERANCE_DEG;
use fpu_firmware::Ticks;
use fpu_firmware::wire::FpuState;
use gateway_sim::Grid;
use serde::Serialize;

/// Kinds of invariant failure, as the campaign counts them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Kind {
    /// Two FPUs of the same voltage touched: the protection circuit cannot see it.
    UndetectedContact,
    /// A moving FPU went on after a contact, or the operation it moved in reported
    /// success.
    UnstoppedContact,
    /// An FPU executed a waveform no verification admitted.
    UnverifiedMotion,
    /// The database's interval for an FPU the controller calls known misses its true
    /// position.
    LostTrack,
    /// An FPU still moving (or searching its datum) when the run ended.
    LeftMoving,
    /// Every fault was healed, yet the grid did not get back to KNOWN, SAFE and
    /// INITIALISED (or a step of the way failed outright).
    NoWayForward,
    /// The run panicked.
    Panic,
    /// The run passed its virtual-time deadline.
    Hang,
}

impl Kind {
    /// Every kind, in table order.
    pub const ALL: [Kind; 8] = [
        Kind::UndetectedContact,
        Kind::UnstoppedContact,
        Kind::UnverifiedMotion,
        Kind::LostTrack,
        Kind::LeftMoving,
        Kind::NoWayForward,
        Kind::Panic,
        Kind::Hang,
    ];

    /// The kind's name in tables and files.
    pub fn word(self) -> &'static str {
        match self {
            Kind::UndetectedContact => "undetected-contact",
            Kind::UnstoppedContact => "unstopped-contact",
            Kind::UnverifiedMotion => "unverified-motion",
            Kind::LostTrack => "lost-track",
            Kind::LeftMoving => "left-moving",
            Kind::NoWayForward => "no-way-forward",
            Kind::Panic => "panic",
            Kind::Hang => "hang",
        }
    }
}

/// One invariant failure.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Violation {
    /// Which invariant.
    pub kind: Kind,
    /// What was seen, in words (FPUs by driver id).
    pub detail: String,
}

impl std::fmt::Display for Violation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.kind.word(), self.detail)
    }
}

/// One controller operation, in simulator ticks, and whether the controller said it
/// completed.
#[derive(Debug, Clone, PartialEq)]
pub struct Span {
    /// What it was.
    pub label: String,
    /// When it began.
    pub from: Ticks,
    /// When it returned.
    pub to: Ticks,
    /// Whether it returned success.
    pub ok: bool,
    /// FPUs whose contacts it reported stopping and freeing on its way to success (a
    /// recovery's earlier round): a contact of theirs in it was not driven through.
    pub handled: Vec<usize>,
}

/// How long a moving FPU may go on after a contact: the firmware looks at its collision
/// input at every step, a step is under a millisecond; 50 ms is generous.
const REACTION: Ticks = 50 * fpu_firmware::board::TICKS_PER_MS;

/// Contacts: every one must be visible to the protection circuit; an FPU moving into it
/// must stop (within [`REACTION`]), and the operation it was part of must not report
/// success (the controller drove through it).
pub fn contacts(grid: &Grid, spans: &[Span]) -> Vec<Violation> {
    let mut out = Vec::new();
    let motions = grid.motion_log.as_deref().unwrap_or(&[]);
    for c in &grid.world.contacts {
        if !c.detected {
            out.push(Violation {
                kind: Kind::UndetectedContact,
                detail: format!(
                    "FPUs {} and {} touched ({:?}/{:?}) at {:.3} s on one voltage",
                    c.a,
                    c.b,
                    c.zones.0,
                    c.zones.1,
                    seconds(c.at)
                ),
            });
        }
        // The protection stops a moving FPU within a step or two; at rest there is
        // nothing to stop (the controller learns of the contact from the FPU's state).
        let moving = |f: usize| {
            motions
                .iter()
                .find(|m| m.fpu == f && m.at <= c.at && m.end.is_none_or(|e| e > c.at))
        };
        for m in [moving(c.a), moving(c.b)].into_iter().flatten() {
            if let Some(end) = m.end.filter(|&e| e > c.at + REACTION) {
                out.push(Violation {
                    kind: Kind::UnstoppedContact,
                    detail: format!(
                        "FPUs {} and {} touched at {:.3} s; FPU {} moved on until {:.3} s",
                        c.a,
                        c.b,
                        seconds(c.at),
                        m.fpu,
                        seconds(end)
                    ),
                });
            }
        }
        let was_moving = moving(c.a).is_some() || moving(c.b).is_some();
        if let Some(s) = spans.iter().find(|s| {
            was_moving
                && s.ok
                && s.from <= c.at
                && c.at <= s.to
                && !(s.handled.contains(&c.a) || s.handled.contains(&c.b))
        }) {
            out.push(Violation {
                kind: Kind::UnstoppedContact,
                detail: format!(
                    "FPUs {} and {} touched at {:.3} s during \"{}\", which reported success",
                    c.a,
                    c.b,
                    seconds(c.at),
                    s.label
                ),
            });
        }
    }
    out
}

/// Motions: every waveform an FPU started must be that FPU's part of a motion the
/// verification gate admitted (of any controller session of the run), unless a frame a
/// corruption fault altered reached the FPU before.
pub fn motions(grid: &Grid, admitted: &[AdmittedMotion]) -> Vec<Violation> {
    let Some(log) = grid.motion_log.as_ref() else {
        return Vec::new();
    };
    // A frame altered by a corruption fault is one a real bus's CRC rejects; the
    // simulator delivers it (to test the parsers), so what it makes an FPU do is the
    // fault's doing, not the controller's.
    let corrupted = grid.corrupted_to.as_deref().unwrap_or(&[]);
    let tampered = |f: usize, t: Ticks| corrupted.iter().any(|&(at, g)| g == f && at <= t);
    log.iter()
        .filter(|m| m.segments.iter().any(|s| *s != [0, 0]))
        .filter(|m| !tampered(m.fpu, m.at))
        .filter(|m| !admitted.iter().any(|a| a.covers(m.fpu, &m.segments)))
        .map(|m| Violation {
            kind: Kind::UnverifiedMotion,
            detail: format!(
                "FPU {} started a {}-segment waveform at {:.3} s (counts {:?}) that no \
                 verification admitted",
                m.fpu,
                m.segments.len(),
                seconds(m.at),
                m.counts
            ),
        })
        .collect()
}

/// How far (degrees, either arm) the place of an obstacle silent since the start may be
/// from the truth: the camera's noise (a folded alpha about a degree at 5σ), not another
/// pose (the far end of a turn, the other elbow side).
const PLACE_SLACK_DEG: f64 = 2.0;

/// Tracking: for every working FPU the controller does not call UNKNOWN, the database's
/// intervals hold the arms' true angles; every FPU silent since the start is an obstacle
/// near its true place, or has none and every reach neighbour is held. Meaningful right
/// after metrology (before it, lost steps are invisible to anyone); `when` says which
/// moment this is.
pub fn tracking(c: &Controller, grid: &Grid, when: &str) -> Vec<Violation> {
    let mut out = obstacles(c, grid, when);
    for f in 0..c.len().min(grid.nodes.len()) {
        let k = &c.knowledge[f];
        if k.fixed || k.unknown {
            continue;
        }
        let truth = grid.nodes[f].physical.angles();
        let miss = match c.db.get(&c.serials[f]) {
            Ok(Some(r)) => {
                if r.alpha.contains(truth.alpha, TOLERANCE_DEG)
                    && r.beta.contains(truth.beta, TOLERANCE_DEG)
                {
                    continue;
                }
                format!(
                    "alpha {:.2}..{:.2}°, beta {:.2}..{:.2}°",
                    r.alpha.lo, r.alpha.hi, r.beta.lo, r.beta.hi
                )
            }
            Ok(None) => "no record".into(),
            Err(e) => format!("unreadable record: {e}"),
        };
        out.push(Violation {
            kind: Kind::LostTrack,
            detail: format!(
                "{when}: FPU {f} is truly at alpha {:.2}°, beta {:.2}°; the database has {miss}",
                truth.alpha, truth.beta
            ),
        });
    }
    out
}

/// Obstacles silent since the start: placed near the truth, or their neighbours held.
fn obstacles(c: &Controller, grid: &Grid, when: &str) -> Vec<Violation> {
    let fixed = c.fixed();
    let mut out = Vec::new();
    for (f, node) in grid.nodes.iter().enumerate().take(c.len()) {
        if !c.knowledge[f].silent_at_start {
            continue;
        }
        let truth = node.physical.angles();
        let detail = match c.knowledge[f].last_seen {
            Some(place) => {
                let placed = focal_plane::kinematics::angles_of_steps(place);
                if (placed.alpha - truth.alpha).abs() <= PLACE_SLACK_DEG
                    && (placed.beta - truth.beta).abs() <= PLACE_SLACK_DEG
                {
                    continue;
                }
                format!(
                    "{when}: FPU {f}, silent since the start, is an obstacle at alpha {:.2}°, beta {:.2}°; it is truly at alpha {:.2}°, beta {:.2}°",
                    placed.alpha, placed.beta, truth.alpha, truth.beta
                )
            }
            None => {
                let Some(&j) = c.instrument.geometry.reach[f].iter().find(|&&j| !fixed[j]) else {
                    continue;
                };
                format!(
                    "{when}: FPU {f}, silent since the start, has no known place, yet its neighbour FPU {j} may move"
                )
            }
        };
        out.push(Violation {
            kind: Kind::LostTrack,
            detail,
        });
    }
    out
}

/// At rest: no FPU still executing a waveform or searching its datum.
pub fn at_rest(grid: &Grid) -> Vec<Violation> {
    let moving: Vec<usize> = grid
        .nodes
        .iter()
        .filter(|n| {
            n.firmware
                .as_ref()
                .is_some_and(|f| matches!(f.state(), FpuState::Moving | FpuState::DatumSearch))
        })
        .map(|n| n.index)
        .collect();
    if moving.is_empty() {
        return Vec::new();
    }
    vec![Violation {
        kind: Kind::LeftMoving,
        detail: format!("FPUs {moving:?} still moving when the run ended"),
    }]
}

fn seconds(t: Ticks) -> f64 {
    t as f64 / (1000 * fpu_firmware::board::TICKS_PER_MS) as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use gateway_sim::{GridConfig, MotionStart};

    fn grid() -> Grid {
        let layout = focal_plane::grid::moons_like().central(7);
        Grid::new(layout, GridConfig::default()).unwrap()
    }

    fn admitted(w0: Vec<[i32; 2]>) -> AdmittedMotion {
        AdmittedMotion {
            label: "move".into(),
            start: vec![[0, 0]; 7],
            waveforms: (0..7)
                .map(|f| if f == 0 { w0.clone() } else { vec![] })
                .collect(),
            overridden: false,
        }
    }

    #[test]
    fn a_motion_nobody_verified_is_reported_and_a_verified_one_is_not() {
        let mut g = grid();
        g.motion_log = Some(vec![MotionStart {
            at: 0,
            end: Some(100),
            fpu: 0,
            counts: [0, 0],
            segments: vec![[10, 10], [5, 0]],
        }]);
        assert!(motions(&g, &[admitted(vec![[10, 10], [5, 0]])]).is_empty());
        let v = motions(&g, &[admitted(vec![[10, 10]])]);
        assert_eq!(v.len(), 1);
        assert_eq!(v[0].kind, Kind::UnverifiedMotion);
        assert!(v[0].detail.contains("FPU 0"), "{}", v[0].detail);
        assert_eq!(motions(&g, &[]).len(), 1);
    }

    #[test]
    fn a_contact_inside_a_successful_operation_is_reported() {
        let mut g = grid();
        assert!(g.world.force_contact(0, 1, true));
        g.advance(1000);
        assert_eq!(g.world.contacts.len(), 1, "the forced contact is logged");
        let at = g.world.contacts[0].at;
        let span = |ok| Span {
            label: "scenario move".into(),
            from: at.saturating_sub(10),
            to: at + 10,
            ok,
            handled: Vec::new(),
        };
        let v = contacts(&g, &[span(true)]);
        assert!(v.is_empty(), "nothing moved, nothing to stop: {v:?}");
        let motion = |end| MotionStart {
            at: at.saturating_sub(5),
            end,
            fpu: 1,
            counts: [0, 0],
            segments: vec![[1, 1]],
        };
        g.motion_log = Some(vec![motion(Some(at + 10))]);
        let v = contacts(&g, &[span(true)]);
        assert!(
            v.iter().any(|v| v.kind == Kind::UnstoppedContact),
            "a move that touched and reported success: {v:?}"
        );
        g.motion_log = Some(vec![motion(Some(at + REACTION + 10))]);
        let v = contacts(&g, &[span(false)]);
        assert!(
            v.iter().any(|v| v.detail.contains("moved on")),
            "an FPU that went on after the contact: {v:?}"
        );
        g.motion_log = Some(vec![motion(Some(at + 10))]);
        let v = contacts(&g, &[span(false)]);
        assert!(
            !v.iter().any(|v| v.kind == Kind::UnstoppedContact),
            "an operation that failed on it stopped: {v:?}"
        );
        // A recovery that reports the contact stopped and freed, then succeeded.
        let freed = Span {
            handled: vec![1],
            ..span(true)
        };
        let v = contacts(&g, &[freed]);
        assert!(
            v.is_empty(),
            "a contact handled within the operation: {v:?}"
        );
        let other = Span {
            handled: vec![5],
            ..span(true)
        };
        let v = contacts(&g, &[other]);
        assert!(
            v.iter().any(|v| v.kind == Kind::UnstoppedContact),
            "handling another FPU's contact does not cover this one: {v:?}"
        );
    }

    #[test]
    fn nothing_moving_on_a_fresh_grid() {
        assert!(at_rest(&grid()).is_empty());
    }
}
