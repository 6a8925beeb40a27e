//! Issue 34: every pose of every FPU — the start, the end of every segment, the end — is
//! checked against the travel ranges in force, without integer overflow, and a refusal
//! names the FPU, the pose, the arm, the value (degrees and steps) and the limit. The
//! path-file reader refuses hostile values, naming what and where.

use focal_plane::kinematics;
use planner::check::pathfile::{FpuPath, Outcome, PathFile};
use planner::check::verify::{Breach, BreachKind, Pose, RangeFindings, Report};
use planner::instrument::Instrument;
use planner::model::ranges::Ranges;
use planner::model::rules::Limits;
use planner::model::waveform::Move;

/// The 7 central FPUs of the generated grid, within the driver's default safe ranges.
fn driver() -> Instrument {
    Instrument::with_ranges(focal_plane::grid::moons_like().central(7), Ranges::Driver).unwrap()
}

/// The FPU (layout index) the cases move or misplace.
const F: usize = 3;

fn steps(alpha: f64, beta: f64) -> [i32; 2] {
    [kinematics::alpha_steps(alpha), kinematics::beta_steps(beta)]
}

/// Every FPU at the datum but FPU `F` at `at`, all standing still for `segments`.
fn still(n: usize, at: [i32; 2], segments: usize) -> (Vec<[i32; 2]>, Move) {
    let mut start = vec![[0, 0]; n];
    start[F] = at;
    let mv = Move {
        waveforms: vec![vec![[0, 0]; segments]; n],
    };
    (start, mv)
}

/// The limit (degrees, as reports print it) of `arm` on the side `below` in force for
/// FPU `i`.
fn limit(inst: &Instrument, i: usize, arm: usize, below: bool) -> String {
    let a = &inst.verifier.arms()[i];
    let (lo, hi) = if arm == 0 {
        a.alpha_limits
    } else {
        a.beta_limits
    };
    format!("{:.1}°", if below { lo } else { hi })
}

/// The verification of `mv` from `start`, and what it found about the ranges.
fn check(inst: &Instrument, start: &[[i32; 2]], mv: &Move) -> (Report, RangeFindings) {
    (
        inst.verifier.verify(start, mv),
        inst.verifier.range_findings(start, mv),
    )
}

fn words(inst: &Instrument, b: &Breach) -> String {
    b.describe(inst.layout.units[b.fpu].id, inst.ranges.name())
}

/// The start poses, each standing still: refused at the start, naming the FPU,
/// the arm, the value in degrees and steps, and the limit it is beyond.
#[test]
fn starts_outside_the_ranges_are_refused_at_the_start() {
    let inst = driver();
    let n = inst.layout.units.len();
    let id = inst.layout.units[F].id;
    // (start, [(arm, below its lower limit)] that breach)
    type Case<'a> = ([i32; 2], &'a [(usize, bool)]);
    let cases: [Case; 4] = [
        ([i32::MIN, i32::MIN], &[(0, true), (1, true)]),
        ([99_999, 0], &[(0, false)]),
        ([0, -99_999], &[(1, true)]),
        ([-5000, 0], &[(0, true)]),
    ];
    for (at, arms) in cases {
        for segments in [0, 1, 12] {
            let (start, mv) = still(n, at, segments);
            let (r, g) = check(&inst, &start, &mv);
            assert!(!r.ok(), "{at:?} over {segments} segments passes: {r:?}");
            assert_eq!(r.limits, vec![(F, 0)], "{at:?}");
            assert_eq!(g.breaches.len(), arms.len(), "{at:?}: {:?}", g.breaches);
            assert!(g.returning.is_empty(), "{r:?}");
            for (b, &(arm, below)) in g.breaches.iter().zip(arms) {
                assert_eq!((b.fpu, b.arm, b.pose), (F, arm, Pose::Start), "{b:?}");
                assert_eq!(b.kind, BreachKind::NotBack, "{b:?}");
                assert_eq!(b.steps, i64::from(at[arm]));
                let text = words(&inst, b);
                let arm_name = ["alpha", "beta"][arm];
                let side = if below { "below" } else { "above" };
                for w in [
                    format!("FPU {id} "),
                    "at the start".into(),
                    format!("{arm_name} {:.1}°", b.degrees),
                    format!("({} steps)", at[arm]),
                    format!("{side} the {} limit", if below { "lower" } else { "upper" }),
                    limit(&inst, F, arm, below),
                    "the driver's default safe ranges".into(),
                ] {
                    assert!(text.contains(&w), "{at:?}: `{w}` not in {text:?}");
                }
            }
        }
    }
}

/// A path that leaves a range part way and comes back is refused at the first pose
/// outside (its start and end are inside); one that stays inside passes; cut short at
/// that pose, it is refused at its end.
#[test]
fn a_path_leaving_the_range_mid_way_is_refused_there() {
    let inst = driver();
    let n = inst.layout.units.len();
    let id = inst.layout.units[F].id;
    let l = Limits::default();
    let there_and_back = |from: [i32; 2], to: [i32; 2]| {
        // Every FPU alike: identical moves cannot touch (seed §2.1).
        let start = vec![from; n];
        let end = vec![to; n];
        let out = Move::direct(&start, &end, &l);
        let back = Move::direct(&end, &start, &l);
        let mut mv = out.clone();
        for (w, b) in mv.waveforms.iter_mut().zip(&back.waveforms) {
            w.push([0, 0]);
            w.extend_from_slice(b);
        }
        (start, mv)
    };
    // (from, via, refused arm (None: passes), below its lower limit)
    let cases = [
        ((150.0, 0.0), (158.5, 0.0), None, false),
        ((150.0, 0.0), (162.0, 0.0), Some(0), false),
        ((-170.0, 0.0), (-179.5, 0.0), None, true),
        ((-170.0, 0.0), (-180.5, 0.0), Some(0), true),
        ((-170.0, 130.0), (-170.0, 140.5), None, false),
        ((-170.0, 130.0), (-170.0, 145.0), Some(1), false),
        ((-170.0, -170.0), (-170.0, -179.0), None, true),
        ((-170.0, -170.0), (-170.0, -179.9), Some(1), true),
    ];
    for ((a0, b0), (alpha, beta), arm, below) in cases {
        let (start, mv) = there_and_back(steps(a0, b0), steps(alpha, beta));
        let (r, g) = check(&inst, &start, &mv);
        assert!(r.rules.is_empty() && r.collisions.is_empty(), "{r:?}");
        let Some(arm) = arm else {
            assert!(r.ok(), "to {alpha}°, {beta}°: {r:?}");
            continue;
        };
        assert_eq!(g.breaches.len(), n, "to {alpha}°, {beta}°: {r:?}");
        let b = &g.breaches[F];
        let Pose::After(k) = b.pose else {
            panic!("{b:?}")
        };
        assert!(!b.end && k + 1 < mv.segments(), "{b:?}");
        assert_eq!((b.fpu, b.arm, b.kind), (F, arm, BreachKind::Outside));
        assert_eq!(r.limits, (0..n).map(|i| (i, k)).collect::<Vec<_>>());
        // The pose named is the first outside: the one before it is inside.
        let before: i64 = i64::from(start[F][arm])
            + mv.waveforms[F][..k]
                .iter()
                .map(|s| i64::from(s[arm]))
                .sum::<i64>();
        let after = before + i64::from(mv.waveforms[F][k][arm]);
        assert_eq!(b.steps, after);
        let text = words(&inst, b);
        for w in [
            format!("FPU {id} after segment {k}:"),
            format!("({after} steps)"),
            limit(&inst, F, arm, below),
        ] {
            assert!(text.contains(&w), "`{w}` not in {text:?}");
        }
        // Cut at the pose outside, the path ends outside: refused at the end.
        let cut = Move {
            waveforms: mv.waveforms.iter().map(|w| w[..=k].to_vec()).collect(),
        };
        let b = inst.verifier.range_findings(&start, &cut).breaches;
        assert_eq!(b.len(), n, "{b:?}");
        assert!(b[F].end && b[F].pose == Pose::After(k), "{b:?}");
        assert!(words(&inst, &b[F]).contains(&format!("at the end (after segment {k})")));
    }
}

/// From beyond a range the way back is open, and only the way back: a move that stays
/// outside, or goes further out, is refused.
#[test]
fn from_beyond_a_range_only_the_way_back_passes() {
    let inst = driver();
    let n = inst.layout.units.len();
    let l = Limits::default();
    let from = steps(170.0, 0.0);
    // (to, passes, kind of refusal, pose is the start)
    let cases = [
        (steps(120.0, 0.0), true, None),
        (steps(165.0, 0.0), false, Some(BreachKind::NotBack)),
        (
            steps(175.0, 0.0),
            false,
            Some(BreachKind::FurtherOut {
                start_deg: kinematics::alpha_deg(from[0]),
            }),
        ),
        (from, false, Some(BreachKind::NotBack)),
    ];
    for (to, ok, kind) in cases {
        let mut start = vec![[0, 0]; n];
        start[F] = from;
        let mut end = start.clone();
        end[F] = to;
        let mv = Move::direct(&start, &end, &l);
        let (r, g) = check(&inst, &start, &mv);
        assert_eq!(r.ok(), ok, "to {to:?}: {r:?}");
        if ok {
            assert_eq!(g.returning, vec![(F, 0)]);
            continue;
        }
        let b = &g.breaches[0];
        assert_eq!((b.fpu, b.arm, Some(b.kind)), (F, 0, kind), "{b:?}");
        assert_eq!(b.pose == Pose::Start, kind == Some(BreachKind::NotBack));
    }
}

/// Step counts that would leave an i32 are refused, named, never wrapped (in a debug
/// build the old `+` panicked, in a release build it wrapped).
#[test]
fn step_counts_that_would_wrap_are_refused() {
    let inst = driver();
    let n = inst.layout.units.len();
    let id = inst.layout.units[F].id;
    // (start, the segment, the arm, the count it would reach)
    let cases = [
        ([i32::MIN, 0], [-1, 0], 0, i64::from(i32::MIN) - 1),
        ([i32::MAX, 0], [1, 0], 0, i64::from(i32::MAX) + 1),
        ([0, i32::MIN], [0, -1], 1, i64::from(i32::MIN) - 1),
        ([0, i32::MAX], [0, i32::MAX], 1, 2 * i64::from(i32::MAX)),
    ];
    for (at, seg, arm, reached) in cases {
        let (start, mut mv) = still(n, at, 3);
        mv.waveforms[F][1] = seg;
        let r = inst.verifier.verify_claims(
            &start,
            &mv,
            &vec![
                planner::check::outcomes::Claim {
                    outcome: Outcome::NotAssigned,
                    target: None,
                };
                n
            ],
        );
        assert!(!r.ok());
        assert_eq!(r.limits, vec![(F, 1)]);
        let g = inst.verifier.range_findings(&start, &mv);
        let b = g
            .breaches
            .iter()
            .find(|b| b.kind == BreachKind::Wraps)
            .unwrap_or_else(|| panic!("{at:?} + {seg:?}: {g:?}"));
        assert_eq!(
            (b.fpu, b.arm, b.pose, b.steps),
            (F, arm, Pose::After(1), reached)
        );
        let text = words(&inst, b);
        for w in [
            format!("FPU {id} after segment 1"),
            format!("({reached} steps)"),
            "wrap".into(),
        ] {
            assert!(text.contains(&w), "`{w}` not in {text:?}");
        }
    }
}

/// An in-range move of the whole grid still verifies, with nothing returning.
#[test]
fn an_in_range_path_is_still_accepted() {
    let inst = driver();
    let n = inst.layout.units.len();
    let start = vec![[0, 0]; n];
    // The same turn for all: no contact (seed §2.1).
    let mv = Move::direct(&start, &vec![steps(-150.0, 20.0); n], &Limits::default());
    let (r, g) = check(&inst, &start, &mv);
    assert!(r.ok(), "{r:?}");
    assert!(g.returning.is_empty() && g.breaches.is_empty());
    // Near both ends of both ranges, every FPU alike (no contact), standing still: passes.
    for at in [steps(158.9, 140.9), steps(-179.9, -179.2)] {
        let start = vec![at; n];
        let mv = Move {
            waveforms: vec![vec![[0, 0]; 2]; n],
        };
        let (r, g) = check(&inst, &start, &mv);
        assert!(r.ok() && g.breaches.is_empty(), "{at:?}: {r:?}");
    }
}

/// The path-file reader refuses what no move can be, naming what and where, and never
/// panics.
#[test]
fn hostile_path_files_are_refused_naming_what_and_where() {
    let path = |fpu: u32, segments: Vec<[i32; 2]>| FpuPath {
        fpu,
        start_steps: [0, 0],
        target: None,
        outcome: Outcome::NotAssigned,
        why: None,
        segments,
    };
    let file = PathFile {
        format: "moons-fps-paths".into(),
        version: 1,
        layout: "generated:moons-like".into(),
        segment_ms: 125.0,
        fpus: vec![path(14, vec![[0, 0]; 3]), path(15, vec![[0, 0]; 3])],
    };
    let text = file.to_json();
    assert!(PathFile::from_json(&text).is_ok());
    let edit = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        f(&mut v);
        v.to_string()
    };
    let raw = |from: &str, to: &str| {
        assert!(text.contains(from), "{from}");
        text.replacen(from, to, 1)
    };
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        (
            "a segment beyond what a segment word carries",
            edit(&|v| v["fpus"][1]["segments"][2] = serde_json::json!([0, -99_999])),
            vec!["FPU 15", "segment 2", "beta", "-99999", "16383"],
        ),
        (
            "more segments than the firmware holds",
            edit(&|v| {
                for f in 0..2 {
                    v["fpus"][f]["segments"] = serde_json::json!(vec![[0, 0]; 100_000]);
                }
            }),
            vec!["FPU 14", "100000 segments", "256"],
        ),
        (
            "waveforms of unequal length",
            edit(&|v| v["fpus"][1]["segments"] = serde_json::json!([[0, 0]])),
            vec!["FPU 15", "1 segments", "FPU 14 3"],
        ),
        (
            "a start past i32",
            edit(&|v| v["fpus"][0]["start_steps"] = serde_json::json!([2_147_483_648u64, 0])),
            vec!["2147483648", "i32", "line 1"],
        ),
        (
            "a start below i32",
            edit(&|v| v["fpus"][0]["start_steps"] = serde_json::json!([0, -2_147_483_649i64])),
            vec!["-2147483649", "i32", "line 1"],
        ),
        (
            "a step count past i32",
            edit(&|v| v["fpus"][0]["segments"][0] = serde_json::json!([4_294_967_296u64, 0])),
            vec!["4294967296", "i32"],
        ),
        (
            "an FPU id that would wrap",
            edit(&|v| v["fpus"][0]["fpu"] = serde_json::json!(4_294_967_310u64)),
            vec!["4294967310", "u32"],
        ),
        (
            "a fractional step count",
            edit(&|v| v["fpus"][0]["segments"][0] = serde_json::json!([0.5, 0])),
            vec!["0.5", "i32"],
        ),
        (
            "NaN as a bare word",
            raw(
                "\"start_steps\": [\n        0,",
                "\"start_steps\": [\n        NaN,",
            ),
            vec!["line 10", "column"],
        ),
        (
            "NaN as text",
            edit(&|v| v["fpus"][0]["start_steps"] = serde_json::json!(["NaN", 0])),
            vec!["NaN", "i32"],
        ),
        (
            "a segment duration that overflows",
            raw("\"segment_ms\": 125.0", "\"segment_ms\": 1e999"),
            vec!["line 5", "out of range"],
        ),
        (
            "a negative segment duration",
            edit(&|v| v["segment_ms"] = serde_json::json!(-125.0)),
            vec!["segment_ms", "-125"],
        ),
        (
            "a negative version",
            edit(&|v| v["version"] = serde_json::json!(-1)),
            vec!["-1", "u32"],
        ),
    ];
    for (what, text, named) in cases {
        let e = match std::panic::catch_unwind(|| PathFile::from_json(&text)) {
            Ok(Err(e)) => e.0,
            Ok(Ok(_)) => panic!("{what}: read"),
            Err(_) => panic!("{what}: panicked"),
        };
        for w in named {
            assert!(e.contains(w), "{what}: `{w}` not in {e:?}");
        }
    }
    // A file built in code, not read, with waveforms of unequal length: an error (it was
    // a debug assertion), not a panic.
    let layout = focal_plane::grid::moons_like();
    let mut all = PathFile {
        fpus: layout
            .units
            .iter()
            .map(|u| path(u.id, vec![[0, 0]; 2]))
            .collect(),
        ..file
    };
    all.fpus[13].segments.pop();
    let e = all.to_move(&layout).unwrap_err().0;
    assert!(
        e.contains(&format!("FPU {}", all.fpus[13].fpu)) && e.contains("equally long"),
        "{e}"
    );
}

/// A target whose alpha is on the upper limit (inside it as an angle) rounds to the step
/// count just beyond the last one inside: the problem's counts are brought inside by the
/// verifier's rule, so the plan verifies and ends within the ranges (found with a
/// generated field on 951 FPUs; the library keeps that case as a scenario).
#[test]
fn a_target_on_a_travel_limit_is_planned_inside_it() {
    let inst = driver();
    let arms = &inst.geometry.arms[F];
    let top = arms.alpha_limits.1;
    // The highest angle inside whose nominal rounding lies beyond the last count inside.
    let last_inside = inst.geometry.travel[F][0][1];
    let alpha = (top - 1e-9)
        .min(kinematics::alpha_deg(last_inside) + 0.75 / kinematics::ALPHA_STEPS_PER_DEGREE);
    assert!(alpha <= top);
    assert_eq!(
        kinematics::alpha_steps(alpha),
        last_inside + 1,
        "the case rounds out"
    );
    let at = arms.fibre(kinematics::ArmAngles { alpha, beta: 60.0 });
    let set = focal_plane::targets::TargetSet {
        format: focal_plane::targets::FORMAT.into(),
        version: focal_plane::targets::VERSION,
        layout: inst.layout.source.clone(),
        targets: vec![focal_plane::targets::Target {
            fpu: inst.layout.units[F].id,
            x_mm: at.x,
            y_mm: at.y,
            parity: None,
            priority: 1,
            pair: None,
        }],
    };
    let problem = inst.problem(&set);
    let plan = inst
        .plan(&problem, planner::instrument::Planner::Scrooge, 1)
        .unwrap_or_else(|e| panic!("{e}"));
    let end = problem.end()[F];
    assert!(end[0] <= last_inside, "{end:?}");
    assert!(plan.report.ok());
}
