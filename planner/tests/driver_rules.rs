//! Plans the real MOONS grid driver accepts: at most 255 segments (spec §6.2), inside the
//! driver's default safe ranges unless the layout's limits are asked for (spec §6.1), and
//! outcome labels that match where every FPU really ends.

use std::path::PathBuf;

use focal_plane::kinematics::{self, ArmAngles, Parity};
use focal_plane::layout::Layout;
use focal_plane::targets::{Target, TargetSet};
use planner::Goal;
use planner::check::outcomes::Claim;
use planner::check::pathfile::Outcome;
use planner::instrument::{Instrument, Planner};
use planner::model::ranges::{DRIVER_ALPHA, DRIVER_BETA, Ranges};
use planner::model::rules::Limits;
use planner::model::waveform::{MAX_SEGMENTS, Move};
use planner::problem::Why;

fn small(ranges: Ranges) -> Instrument {
    Instrument::with_ranges(focal_plane::grid::moons_like().central(7), ranges).unwrap()
}

fn data() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/moons")
}

fn steps(alpha: f64, beta: f64) -> [i32; 2] {
    [kinematics::alpha_steps(alpha), kinematics::beta_steps(beta)]
}

#[test]
fn a_256_segment_move_is_refused_255_pass() {
    let inst = small(Ranges::Driver);
    let n = inst.layout.units.len();
    let start = vec![[0, 0]; n];
    for (len, ok) in [(MAX_SEGMENTS, true), (MAX_SEGMENTS + 1, false)] {
        let mut mv = Move::direct(&start, &vec![steps(-150.0, 20.0); n], &Limits::default());
        let pad = len - mv.segments();
        for w in &mut mv.waveforms {
            w.splice(0..0, std::iter::repeat_n([0, 0], pad));
        }
        let report = inst.verifier.verify(&start, &mv);
        assert_eq!(report.ok(), ok, "{len}: {report:?}");
        if !ok {
            assert!(report.shape.unwrap().contains("255"));
        }
    }
}

fn one_target(inst: &Instrument, point: focal_plane::Point, parity: Parity) -> TargetSet {
    TargetSet {
        targets: vec![Target {
            fpu: inst.layout.units[0].id,
            x_mm: point.x,
            y_mm: point.y,
            parity: Some(parity),
            priority: 1,
            pair: None,
        }],
        format: focal_plane::targets::FORMAT.into(),
        version: focal_plane::targets::VERSION,
        layout: inst.layout.source.clone(),
    }
}

/// A target whose given parity needs beta beyond the driver's 141° is taken with the other
/// parity where that reaches it; one neither parity reaches inside the driver's ranges is
/// out of reach by default, and reachable within the layout's mechanical limits (150°) on
/// explicit request.
#[test]
fn targets_beyond_the_driver_ranges_flip_parity_or_are_out_of_reach() {
    let (driver, mechanical) = (small(Ranges::Driver), small(Ranges::Mechanical));
    let [d, m] = [&driver, &mechanical].map(|i| i.verifier.arms()[0]);
    let right = |alpha: f64| d.fibre(ArmAngles { alpha, beta: 145.0 });
    // Flipped: the other parity reaches it inside the ranges.
    let flips = (0..340).map(|a| -180.0 + a as f64).find(|&a| {
        d.inverse(right(a), Parity::Left).is_some()
            && driver
                .problem(&one_target(&driver, right(a), Parity::Right))
                .goals[0]
                != Goal::Stay
    });
    let a = flips.expect("a target the left-armed FPU reaches");
    let problem = driver.problem(&one_target(&driver, right(a), Parity::Right));
    match problem.goals[0] {
        Goal::Target { steps, .. } => assert!(kinematics::beta_deg(steps[1]) < 0.0),
        other => panic!("{other:?}"),
    }
    // Out of reach of both parities inside the driver's ranges, reachable mechanically.
    let gap = (0..360).map(|a| -180.0 + a as f64).find(|&a| {
        let p = right(a);
        d.inverse(p, Parity::Left).is_none()
            && d.inverse(p, Parity::Right).is_none()
            && m.inverse(p, Parity::Right).is_some()
            && mechanical
                .problem(&one_target(&mechanical, p, Parity::Right))
                .rejected[0]
                .is_none()
    });
    let a = gap.expect("a target only the mechanical limits reach");
    for (inst, reachable) in [(&driver, false), (&mechanical, true)] {
        let problem = inst.problem(&one_target(inst, right(a), Parity::Right));
        match (reachable, problem.goals[0], problem.rejected[0]) {
            (true, Goal::Target { .. }, None) | (false, Goal::Stay, Some(Why::OutOfReach)) => {}
            other => panic!("{:?}: {other:?}", inst.ranges),
        }
        let plan = inst.plan(&problem, Planner::Scrooge, 1).unwrap();
        assert_eq!(plan.reached(), usize::from(reachable));
    }
}

/// A path past the driver's ranges is refused; from beyond a range (after a fault, say)
/// a move back inwards is allowed, a move further out is not.
#[test]
fn paths_past_the_ranges_are_refused_and_the_way_back_is_open() {
    let driver = small(Ranges::Driver);
    let mechanical = small(Ranges::Mechanical);
    let n = driver.layout.units.len();
    let mut to = vec![[0, 0]; n];
    to[0] = steps(170.0, 0.0);
    let start = vec![[0, 0]; n];
    let mv = Move::direct(&start, &to, &Limits::default());
    let report = driver.verifier.verify(&start, &mv);
    assert_eq!(report.limits.first().map(|l| l.0), Some(0), "{report:?}");
    assert!(mechanical.verifier.verify(&start, &mv).ok());
    // Back from 170° towards the range: fine; further out: refused.
    let mut from = vec![[0, 0]; n];
    from[0] = steps(170.0, 0.0);
    for (alpha, ok) in [(120.0, true), (175.0, false)] {
        let mut to = from.clone();
        to[0] = steps(alpha, 0.0);
        let mv = Move::direct(&from, &to, &Limits::default());
        assert_eq!(driver.verifier.verify(&from, &mv).ok(), ok, "to {alpha}°");
    }
}

/// Per-FPU ranges narrow each FPU's arms within the layout's limits and are checked.
#[test]
fn per_fpu_ranges_narrow_and_bad_ones_are_named() {
    let layout = focal_plane::grid::moons_like().central(7);
    let mut per = vec![[DRIVER_ALPHA, DRIVER_BETA]; 7];
    per[4] = [(-180.2, 0.0), (-10.0, 90.0)];
    let inst = Instrument::with_ranges(layout.clone(), Ranges::PerFpu(per.clone())).unwrap();
    let a = &inst.verifier.arms()[4];
    assert_eq!(
        (a.alpha_limits, a.beta_limits),
        ((-180.0, 0.0), (-10.0, 90.0))
    );
    assert_eq!(inst.geometry.arms[4].alpha_limits, (-180.0, 0.0));
    per[5] = [(10.0, -10.0), DRIVER_BETA];
    let e = Instrument::with_ranges(layout.clone(), Ranges::PerFpu(per))
        .err()
        .unwrap();
    assert!(e.contains(&format!("FPU {}", layout.units[5].id)), "{e}");
    let e = Instrument::with_ranges(layout, Ranges::PerFpu(vec![]))
        .err()
        .unwrap();
    assert!(e.contains("0 FPUs"), "{e}");
}

/// On a real field every FPU stays inside the driver's ranges, and the plan fits the
/// driver's 255 segments.
#[test]
fn a_real_field_is_planned_inside_the_driver_ranges() {
    let layout = Layout::read(&data().join("layout/mpmcfgINSfps_2016_07_25.cfg")).unwrap();
    let inst = Instrument::of(layout).unwrap();
    let set = TargetSet::read(&data().join("fields/field_1.txt"), &inst.layout).unwrap();
    let problem = inst.problem(&set);
    let out_of_reach = problem
        .rejected
        .iter()
        .filter(|r| **r == Some(Why::OutOfReach))
        .count();
    eprintln!("field 1: {out_of_reach} targets outside the driver's ranges");
    let plan = inst.plan(&problem, Planner::Scrooge, 1).unwrap();
    assert!(plan.mv.segments() <= MAX_SEGMENTS);
    for (i, w) in plan.mv.waveforms.iter().enumerate() {
        let mut p = problem.start[i];
        for s in w {
            p = [p[0] + s[0], p[1] + s[1]];
            let (a, b) = (kinematics::alpha_deg(p[0]), kinematics::beta_deg(p[1]));
            assert!(
                (DRIVER_ALPHA.0..=DRIVER_ALPHA.1).contains(&a)
                    && (DRIVER_BETA.0..=DRIVER_BETA.1).contains(&b),
                "FPU {} at alpha {a:.2}°, beta {b:.2}°",
                inst.layout.units[i].id
            );
        }
    }
}

/// Every outcome label is checked against the end of the move.
#[test]
fn false_outcome_labels_are_found() {
    let inst = small(Ranges::Driver);
    let n = inst.layout.units.len();
    let arms = inst.verifier.arms()[1];
    let start = vec![[0, 0]; n];
    let mut to = vec![[0, 0]; n];
    to[1] = steps(-100.0, 30.0);
    let mv = Move::direct(&start, &to, &Limits::default());
    let on = arms.fibre(planner::check::verify::angles_of(to[1]));
    let off = focal_plane::Point::new(on.x + 0.034, on.y);
    let none = Claim {
        outcome: Outcome::NotAssigned,
        target: None,
    };
    let check = |claim: Claim, fpu: usize| {
        let mut claims = vec![none; n];
        claims[fpu] = claim;
        inst.verifier.verify_claims(&start, &mv, &claims).outcomes
    };
    let reached = |t| Claim {
        outcome: Outcome::Reached,
        target: Some(t),
    };
    assert!(check(reached(on), 1).is_empty());
    let bad = check(reached(off), 1);
    assert!(bad[0].1.contains("34.0 µm"), "{bad:?}");
    for (claim, what) in [
        (
            Claim {
                outcome: Outcome::Stopped,
                target: Some(on),
            },
            "ends on its target",
        ),
        (
            Claim {
                outcome: Outcome::Fixed,
                target: None,
            },
            "moves",
        ),
        (
            Claim {
                outcome: Outcome::Unreachable,
                target: Some(on),
            },
            "within reach",
        ),
        (
            Claim {
                outcome: Outcome::NotAssigned,
                target: Some(on),
            },
            "has a target",
        ),
    ] {
        let bad = check(claim, 1);
        assert!(
            bad.len() == 1 && bad[0].1.contains(what),
            "{claim:?}: {bad:?}"
        );
    }
    assert!(check(none, 1).is_empty());
}
