//! Motor rules, waveform generation, independent verification and path files.

use focal_plane::grid;
use focal_plane::kinematics::{self, Arms, Parity};
use focal_plane::zones::ZoneSet;
use planner::check::pathfile::{FpuPath, Outcome, PathFile, TargetPoint};
use planner::check::verify::Verifier;
use planner::model::rules::{self, Limits, Rule};
use planner::model::waveform::{self, Move};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;

const L: Limits = Limits {
    min: 62,
    max: 250,
    start: 69,
    max_change: 100,
    small_step: 120,
};

#[test]
fn rule_set_5_follows_the_driver() {
    let r5 = |s: &[i32]| rules::ruleset5(s, &L);
    // The repository's own test waveforms start at 125: rejected (spec §10).
    assert_eq!(r5(&[125, 125, 125]), Err((0, Rule::Change)));
    // A start of up to 120 is legal under the "≤ 120" clause; 251 is tolerated, 252 not.
    assert!(r5(&[120, 200, 250, 251, 200, 100, 60]).is_ok());
    assert_eq!(r5(&[62, 150, 250, 252]), Err((3, Rule::StepCountTooLarge)));
    // Changes of ≤ 100 once both are ≥ 62; 101 is too much.
    assert!(r5(&[62, 162, 62, 30]).is_ok());
    assert_eq!(r5(&[62, 163]), Err((1, Rule::Change)));
    // The end must be ≤ START (69).
    assert_eq!(r5(&[62, 100]), Err((1, Rule::Tail)));
    // Reversals at low speed are fine, at speed not.
    assert!(r5(&[62, 100, -100, -62]).is_ok());
    assert_eq!(r5(&[62, 162, -162, -62]), Err((2, Rule::Change)));
    // Pauses, isolated short pulses.
    assert!(r5(&[0, 0, 30, 0, 0, -40]).is_ok());
    // The Appendix A waveform (alpha): legal for the driver…
    assert!(r5(&[62, 100, 130, 130, 62, 30]).is_ok());
    // …but its 130 → 62 drop breaks the seed's ±400 steps/s (50 per segment).
    assert_eq!(
        rules::seed_rules(&[62, 100, 130, 130, 62, 30], &L),
        Err((4, Rule::SeedChange))
    );
}

#[test]
fn seed_rules_follow_the_paper() {
    let s = |v: &[i32]| rules::seed_rules(v, &L);
    assert!(s(&[62, 112, 162, 212, 250, 250, 212, 162, 112, 62, 20]).is_ok());
    assert_eq!(
        s(&[100, 150]),
        Err((0, Rule::SeedStartStop)),
        "start above 550 steps/s"
    );
    assert_eq!(
        s(&[62, 112, 50, 62]),
        Err((2, Rule::SeedResonance)),
        "steady below 500 steps/s"
    );
    assert_eq!(s(&[62, 112, 163, 112, 62]), Err((2, Rule::SeedChange)));
    assert!(
        s(&[10, 62, 62, 10]).is_ok(),
        "short first and last elements jump the resonance band"
    );
    assert_eq!(
        s(&[62, 100, 100]),
        Err((2, Rule::SeedStartStop)),
        "stop above 550 steps/s"
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 3000, rng_seed: RngSeed::Fixed(0x5EED_0006), failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn profiles_cover_the_distance_and_pass_both_rule_sets(d in -45_000i32..45_000) {
        let p = waveform::profile(d, &L);
        prop_assert_eq!(p.iter().sum::<i32>(), d);
        prop_assert_eq!(rules::ruleset5(&p, &L), Ok(()));
        prop_assert_eq!(rules::seed_rules(&p, &L), Ok(()));
        // Near the fastest possible: ramps, cruise at 250, and a few extra elements.
        prop_assert!(p.len() as i32 <= d.abs() / 250 + 12, "{} segments for {d}", p.len());
    }
}

#[test]
fn direct_moves_are_equally_long_and_reverse_exactly() {
    let start = [[0, 0], [100, -50], [5000, 3000]];
    let target = [[10_000, 4000], [100, -50], [0, 0]];
    let mv = Move::direct(&start, &target, &L);
    let n = mv.segments();
    assert!(mv.waveforms.iter().all(|w| w.len() == n));
    let net = mv.net();
    for i in 0..3 {
        assert_eq!(
            net[i],
            [target[i][0] - start[i][0], target[i][1] - start[i][1]]
        );
        rules::check(&mv.waveforms[i], &L).unwrap();
    }
    let back = mv.reversed();
    assert_eq!(back.net()[0], [-10_000, -4000]);
    assert_eq!(back.reversed(), mv);
}

fn verifier(n: usize) -> (focal_plane::layout::Layout, Verifier) {
    let layout = grid::moons_like().central(n);
    let zones = ZoneSet::from_params(&layout.params).unwrap();
    let arms = focal_plane::kinematics::Arms::of_layout(&layout);
    let v = Verifier::new(&layout, arms, zones, L);
    (layout, v)
}

#[test]
fn identical_moves_of_many_fpus_verify() {
    let (layout, v) = verifier(61);
    let n = layout.units.len();
    let start = vec![[0, 0]; n];
    let target = vec![[20_000, 6_000]; n];
    let mv = Move::direct(&start, &target, &L);
    let report = v.verify(&start, &mv);
    assert!(report.ok(), "{report:?}");
}

#[test]
fn a_deliberately_colliding_move_is_rejected() {
    // Two neighbours send their fibres to the point midway between them.
    let (layout, v) = verifier(2);
    let p = &layout.params;
    let (ca, cb) = (layout.units[0].centre, layout.units[1].centre);
    let mid = (ca + cb) * 0.5;
    let ta = Arms::new(p, ca, 0.0).inverse(mid, Parity::Right).unwrap();
    let tb = Arms::new(p, cb, 0.0).inverse(mid, Parity::Left).unwrap();
    let steps = |a: kinematics::ArmAngles| {
        [
            kinematics::alpha_steps(a.alpha),
            kinematics::beta_steps(a.beta),
        ]
    };
    let start = [[steps(ta)[0], 0], [steps(tb)[0], 0]];
    let mv = Move::direct(&start, &[steps(ta), steps(tb)], &L);
    let report = v.verify(&start, &mv);
    assert_eq!(report.collisions.len(), 1, "{report:?}");
    assert!(report.rules.is_empty() && report.limits.is_empty());
    let c = &report.collisions[0];
    assert!(c.segment + 1 < mv.segments(), "found before the end: {c:?}");
    // Stopping both just before the first contact is clean.
    let mut cut = mv.clone();
    for w in &mut cut.waveforms {
        w.truncate(c.segment.saturating_sub(3));
    }
    let fine = v.verify(&start, &cut);
    assert!(fine.collisions.is_empty(), "{fine:?}");
}

#[test]
fn limits_rules_and_shape_are_checked() {
    let (_, v) = verifier(3);
    let start = vec![[0, 0]; 3];
    // Alpha below its −180° limit.
    let mv = Move::direct(&start, &[[-500, 0], [0, 0], [0, 0]], &L);
    let r = v.verify(&start, &mv);
    assert_eq!(r.limits.first().map(|l| l.0), Some(0));
    let bad = Move {
        waveforms: vec![vec![[125, 0]], vec![[0, 0]], vec![[0, 0]]],
    };
    let r = v.verify(&start, &bad);
    assert_eq!(r.rules.len(), 1);
    assert!(!r.ok());
    let ragged = Move {
        waveforms: vec![vec![[0, 0]], vec![], vec![[0, 0]]],
    };
    assert!(v.verify(&start, &ragged).shape.is_some());
}

#[test]
fn path_files_round_trip_and_are_checked() {
    let file = PathFile {
        format: "moons-fps-paths".into(),
        version: 1,
        layout: "generated:moons-like".into(),
        segment_ms: 125.0,
        fpus: vec![
            FpuPath {
                fpu: 1,
                start_steps: [0, 0],
                target: Some(TargetPoint {
                    x_mm: 1.5,
                    y_mm: -2.25,
                }),
                outcome: Outcome::Reached,
                why: None,
                segments: vec![[62, 62], [30, 0]],
            },
            FpuPath {
                fpu: 2,
                start_steps: [10, -3],
                target: None,
                outcome: Outcome::NotAssigned,
                why: Some("no target".into()),
                segments: vec![[0, 0], [0, 0]],
            },
        ],
    };
    let text = file.to_json();
    assert!(text.contains("\"reached\""));
    assert_eq!(PathFile::from_json(&text).unwrap(), file);
    let e = PathFile::from_json(&text.replace("\"version\": 1", "\"version\": 2")).unwrap_err();
    assert!(e.0.contains("version 2"));
    let mut ragged = file.clone();
    ragged.fpus[1].segments.pop();
    assert!(
        PathFile::from_json(&ragged.to_json())
            .unwrap_err()
            .0
            .contains("equally long")
    );
    assert!(
        PathFile::from_json("{ nope")
            .unwrap_err()
            .0
            .contains("line 1")
    );
}

/// A planner that stops an FPU a couple of steps short of its goal steps, with its fibre
/// still within the tolerance of its target, labels it stopped; the verification then
/// found "labelled stopped but ends on its target" and the whole plan was rejected, so
/// nothing moved (campaign seed 342691, DNF). Labels now follow where FPUs end; one that
/// ends far from its target stays stopped.
#[test]
fn a_stop_on_the_target_is_labelled_reached() {
    use planner::problem::{Goal, Problem, finish};
    let (layout, v) = verifier(7);
    let n = layout.units.len();
    let start = vec![[0, 0]; n];
    let arms = focal_plane::kinematics::Arms::of_layout(&layout);
    let goal = [20_000, 6_000];
    let target = |i: usize| arms[i].fibre(kinematics::angles_of_steps(goal));
    let problem = Problem {
        start: start.clone(),
        goals: (0..n)
            .map(|i| {
                if i < 2 {
                    Goal::Target {
                        steps: goal,
                        point: target(i),
                    }
                } else {
                    Goal::Stay
                }
            })
            .collect(),
        rejected: vec![None; n],
        wanted: vec![None; n],
        conflict_with: vec![None; n],
    };
    // FPU 0 ends two alpha steps short (a few µm), FPU 1 a tenth of its way.
    let mut end = start.clone();
    end[0] = [goal[0] - 2, goal[1]];
    end[1] = [goal[0] / 10, goal[1] / 10];
    let mv = Move::direct(&start, &end, &L);
    let stopped = problem.results(|_| false);
    let plan = finish(&problem, &v, mv, stopped, std::time::Instant::now())
        .unwrap_or_else(|r| panic!("{r}"));
    assert_eq!(plan.results[0].outcome, Outcome::Reached);
    assert_eq!(plan.results[0].why, None);
    assert_eq!(plan.results[1].outcome, Outcome::Stopped);
    assert!(plan.report.ok());
}
