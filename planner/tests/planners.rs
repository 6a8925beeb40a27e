//! The planners: official test cases, a real field, generated problems (property test),
//! determinism, tampering, recovery strategies and free commands (one arm, two axes at
//! once, within the travel), and the speed ladder's rule safety.

use std::path::PathBuf;

use focal_plane::generate;
use focal_plane::kinematics;
use focal_plane::layout::Layout;
use focal_plane::targets::TargetSet;
use planner::check::pathfile::Outcome;
use planner::instrument::Instrument;
use planner::model::motion::{ArmState, Ladder};
use planner::model::rules::{self, Limits};
use planner::planners::dnf::{self, DnfOptions};
use planner::planners::recovery::{self, Strategy};
use planner::planners::scrooge::{self, ScroogeOptions};
use planner::{Goal, Plan, Problem};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;

fn data() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/moons")
}

/// The controller's instrument (driver ranges, zone (i) as one zone).
type Setup = Instrument;

fn setup(layout: Layout) -> Setup {
    Instrument::of(layout).unwrap()
}

/// A returned plan verifies, fits the driver's 255 segments, obeys both rule sets, ends
/// every reached FPU on its target (with the given parity's steps, or the other parity's
/// fibre position within 20 µm) and leaves fixed FPUs alone.
fn check_plan(s: &Setup, problem: &Problem, plan: &Plan) {
    assert!(plan.report.ok(), "{:?}", plan.report);
    let n = plan.mv.segments();
    assert!(n <= planner::model::waveform::MAX_SEGMENTS);
    let net = plan.mv.net();
    for (i, w) in plan.mv.waveforms.iter().enumerate() {
        assert_eq!(w.len(), n);
        rules::check(w, &Limits::default()).unwrap_or_else(|v| panic!("FPU {i}: {v:?}"));
        let end = [
            problem.start[i][0] + net[i][0],
            problem.start[i][1] + net[i][1],
        ];
        match (problem.goals[i], plan.results[i].outcome) {
            (Goal::Target { steps, point }, Outcome::Reached) if end != steps => {
                let at = s.geometry.arms[i].fibre(planner::check::verify::angles_of(end));
                assert!(
                    at.distance(point) <= 0.020,
                    "FPU {i} ends {at:?}, target {point:?}"
                );
                assert!(
                    (kinematics::beta_deg(end[1]) > 0.0) != (kinematics::beta_deg(steps[1]) > 0.0),
                    "FPU {i}: off its steps only with the other parity"
                );
            }
            (Goal::Target { .. }, Outcome::Reached) => {}
            (_, Outcome::Reached) => panic!("FPU {i} reached without a target"),
            (Goal::Fixed, _) => assert_eq!(net[i], [0, 0], "fixed FPU {i} moved"),
            (_, _) => {}
        }
    }
}

/// Scrooge's known misses on the official cases (case, reached, planned): everything
/// else reaches every conflict-free target. DNF's floors are what it reaches today.
const SCROOGE_SHORT: &[(&str, usize)] = &[("targets_2fp_case_1.txt", 1)];

#[test]
fn official_test_cases() {
    let cases = data().join("testcases");
    let mut names: Vec<String> = std::fs::read_dir(&cases)
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.starts_with("targets_") && !n.contains("_full"))
        .collect();
    names.sort();
    assert_eq!(names.len(), 30);
    let (mut full_scrooge, mut dnf_reached) = (0, 0);
    for name in &names {
        let family = name.split('_').nth(1).unwrap();
        let s = setup(Layout::read(&cases.join(format!("config_{family}_cases.cfg"))).unwrap());
        let set = TargetSet::read(&cases.join(name), &s.layout).unwrap();
        let problem = s.problem(&set);
        let plan = scrooge::plan(
            &s.geometry,
            &problem,
            &s.verifier,
            &ScroogeOptions::default(),
        )
        .unwrap_or_else(|e| panic!("{name}: {e}"));
        check_plan(&s, &problem, &plan);
        match SCROOGE_SHORT.iter().find(|(n, _)| n == name) {
            Some(&(_, r)) => assert!(plan.reached() >= r, "{name}: {}", plan.reached()),
            None => {
                assert_eq!(plan.reached(), problem.assigned(), "{name}");
                full_scrooge += 1;
            }
        }
        let plan = dnf::plan(&s.geometry, &problem, &s.verifier, &DnfOptions::default())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        check_plan(&s, &problem, &plan);
        dnf_reached += plan.reached();
    }
    assert_eq!(full_scrooge, 29);
    assert!(dnf_reached >= 210, "DNF reached {dnf_reached}");
}

#[test]
fn scrooge_on_a_real_field() {
    let s = setup(Layout::read(&data().join("layout/mpmcfgINSfps_2016_07_25.cfg")).unwrap());
    let set = TargetSet::read(&data().join("fields/field_1.txt"), &s.layout).unwrap();
    let problem = s.problem(&set);
    assert_eq!(problem.assigned(), 980);
    let plan = scrooge::plan(
        &s.geometry,
        &problem,
        &s.verifier,
        &ScroogeOptions::default(),
    )
    .unwrap();
    check_plan(&s, &problem, &plan);
    assert!(plan.reached() >= 979, "reached {}", plan.reached());
    // Deadlocked FPUs try the other parity before their targets are dropped; on this
    // field some of them make it that way.
    let net = plan.mv.net();
    let flipped = (0..s.layout.units.len())
        .filter(|&i| match problem.goals[i] {
            Goal::Target { steps, .. } => {
                plan.results[i].outcome == Outcome::Reached
                    && problem.start[i][1] + net[i][1] != steps[1]
            }
            _ => false,
        })
        .count();
    assert!(flipped > 0, "no target reached with the other parity");
}

/// DNF at the seed's level on a real field: at least 80 % of the conflict-free targets.
#[test]
fn dnf_on_a_real_field() {
    let s = setup(Layout::read(&data().join("layout/mpmcfgINSfps_2016_07_25.cfg")).unwrap());
    let set = TargetSet::read(&data().join("fields/field_5.txt"), &s.layout).unwrap();
    let problem = s.problem(&set);
    let plan = dnf::plan(&s.geometry, &problem, &s.verifier, &DnfOptions::default()).unwrap();
    check_plan(&s, &problem, &plan);
    assert!(
        plan.reached() * 100 >= problem.assigned() * 80,
        "DNF reached {} of {}",
        plan.reached(),
        problem.assigned()
    );
}

fn small_grid(n: usize) -> Setup {
    setup(focal_plane::grid::moons_like().central(n))
}

#[test]
fn plans_are_reproducible_and_independent_of_threads() {
    let s = small_grid(61);
    let set = generate::stare(&s.layout, 1.718, 6.0, 11);
    let problem = s.problem(&set);
    let options = ScroogeOptions::default();
    let a = scrooge::plan(&s.geometry, &problem, &s.verifier, &options).unwrap();
    let b = scrooge::plan(&s.geometry, &problem, &s.verifier, &options).unwrap();
    assert_eq!(a.mv, b.mv);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let c = one
        .install(|| scrooge::plan(&s.geometry, &problem, &s.verifier, &options))
        .unwrap();
    assert_eq!(a.mv, c.mv);
    let other = ScroogeOptions {
        seed: 99,
        ..options
    };
    let d = scrooge::plan(&s.geometry, &problem, &s.verifier, &other).unwrap();
    check_plan(&s, &problem, &d);
}

#[test]
fn a_plan_survives_its_path_file() {
    let s = small_grid(19);
    let set = generate::stare(&s.layout, 1.718, 8.0, 4);
    let problem = s.problem(&set);
    let plan = scrooge::plan(
        &s.geometry,
        &problem,
        &s.verifier,
        &ScroogeOptions::default(),
    )
    .unwrap();
    let text = plan
        .to_path_file(&s.layout, &problem, "generated:test")
        .to_json();
    let back = planner::check::pathfile::PathFile::from_json(&text).unwrap();
    let (start, mv) = back.to_move(&s.layout).unwrap();
    assert_eq!(start, problem.start);
    assert_eq!(mv, plan.mv);
    assert!(s.verifier.verify(&start, &mv).ok());
    // A path file for another layout is refused by name.
    let other = small_grid(7);
    let e = back.to_move(&other.layout).unwrap_err();
    assert!(e.0.contains("not in layout"), "{e}");
}

#[test]
fn a_tampered_plan_is_rejected() {
    let s = small_grid(19);
    let set = generate::stare(&s.layout, 1.718, 8.0, 3);
    let problem = s.problem(&set);
    let plan = scrooge::plan(
        &s.geometry,
        &problem,
        &s.verifier,
        &ScroogeOptions::default(),
    )
    .unwrap();
    // Send one reached FPU at the end into a pose touching a neighbour's target.
    let g = &s.geometry;
    let end = problem.end();
    let touches = |i: usize, p: [i32; 2]| {
        let pi = g.placed(i, [p[0] as f64, p[1] as f64]);
        g.reach[i].iter().any(|&j| {
            let pj = g.placed(j, [end[j][0] as f64, end[j][1] as f64]);
            focal_plane::contact::contact(&s.zones, &pi, &pj).is_some()
        })
    };
    let (i, pose) = (0..19)
        .filter(|&i| plan.results[i].outcome == Outcome::Reached)
        .find_map(|i| {
            // Inside the driver's ranges (alpha ≤ 159°, beta ≤ 141°).
            (0..38_000).step_by(700).find_map(|a| {
                (0..11_800)
                    .step_by(700)
                    .map(|b| [a, b])
                    .find(|&p| touches(i, p))
                    .map(|p| (i, p))
            })
        })
        .unwrap();
    let mut mv = plan.mv.clone();
    let extra = planner::model::waveform::Move::direct(&[end[i]], &[pose], &Limits::default());
    mv.waveforms[i].extend(extra.waveforms[0].iter().copied());
    let len = mv.waveforms[i].len();
    for w in &mut mv.waveforms {
        w.resize(len, [0, 0]);
    }
    let report = s.verifier.verify(&problem.start, &mv);
    assert!(
        report.rules.is_empty() && report.limits.is_empty(),
        "{report:?}"
    );
    assert!(
        report.collisions.iter().any(|c| c.a == i || c.b == i),
        "{report:?}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, rng_seed: RngSeed::Fixed(0x5EED_0601), failure_persistence: None, ..ProptestConfig::default() })]

    /// Every plan either planner returns passes verification and ends where it says.
    #[test]
    fn every_returned_plan_verifies(seed in 0u64..1_000_000, density in 2.0f64..9.0, dnf_too in any::<bool>()) {
        let s = small_grid(37);
        let set = generate::stare(&s.layout, 1.718, density, seed);
        let problem = s.problem(&set);
        let options = ScroogeOptions { seed, ..ScroogeOptions::default() };
        let plan = scrooge::plan(&s.geometry, &problem, &s.verifier, &options).unwrap();
        check_plan(&s, &problem, &plan);
        if dnf_too {
            let plan = dnf::plan(&s.geometry, &problem, &s.verifier, &DnfOptions::default()).unwrap();
            check_plan(&s, &problem, &plan);
        }
    }

    /// Any sequence of the ladder's legal choices is a waveform both rule sets accept.
    #[test]
    fn ladder_choices_always_obey_both_rule_sets(picks in proptest::collection::vec((0usize..6, -400i32..400), 1..120)) {
        let l = Limits::default();
        let ladder = Ladder::new(&l);
        let mut s = ArmState::rest(0);
        let mut steps = Vec::new();
        let mut opts = Vec::new();
        for (pick, goal_offset) in picks {
            s.options(&ladder, s.pos + goal_offset, &mut opts);
            let o = opts[pick % opts.len()];
            steps.push(o.steps);
            s = o.next;
        }
        // Brake to rest at the end, as every planned move does.
        while s.rung != 0 {
            let b = s.brake(&ladder);
            steps.push(b.steps);
            s = b.next;
        }
        prop_assert!(rules::ruleset5(&steps, &l).is_ok(), "{:?}: {:?}", rules::ruleset5(&steps, &l), steps);
        prop_assert!(rules::seed_rules(&steps, &l).is_ok(), "{:?}: {:?}", rules::seed_rules(&steps, &l), steps);
    }

    /// The time-optimal choice lands exactly on any goal and reports its own duration.
    #[test]
    fn direct_choices_land_exactly(goal in -41_000i32..41_000) {
        let ladder = Ladder::new(&Limits::default());
        let mut s = ArmState::rest(0);
        let expect = s.time_to_go(&ladder, goal);
        let mut steps = Vec::new();
        while !s.settled(goal) {
            let c = s.direct(&ladder, goal);
            steps.push(c.steps);
            s = c.next;
            prop_assert!(steps.len() < 400);
        }
        prop_assert_eq!(s.pos, goal);
        prop_assert_eq!(steps.len() as u32, expect);
        prop_assert!(rules::check(&steps.iter().map(|&b| [b, 0]).collect::<Vec<_>>(), &Limits::default()).is_ok());
    }
}

#[test]
fn recovery_from_a_collision_reaches_safe() {
    // Within the layout's limits: inside the driver's ranges this field takes one far
    // target left-armed (beta −144°), and SAFE cannot fold that arm past its folded
    // neighbour in four moves (a known limit of the SAFE strategy, see the issue notes).
    let s = Instrument::with_ranges(
        focal_plane::grid::moons_like().central(19),
        planner::model::ranges::Ranges::Mechanical,
    )
    .unwrap();
    let g = &s.geometry;
    // A field's end configuration with two neighbours pushed into contact.
    let set = generate::stare(&s.layout, 1.718, 8.0, 5);
    let problem = s.problem(&set);
    let mut start = problem.end();
    let (a, b) = (0, g.reach[0][0]);
    let touching = |p: &[[i32; 2]]| {
        let pa = g.placed(a, [p[a][0] as f64, p[a][1] as f64]);
        let pb = g.placed(b, [p[b][0] as f64, p[b][1] as f64]);
        focal_plane::contact::contact(&s.zones, &pa, &pb).is_some()
    };
    // Turn a's arms towards b until they touch.
    let mut found = false;
    'search: for alpha in (0..41_000).step_by(500) {
        for beta in (0..12_600).step_by(500) {
            start[a] = [alpha, beta];
            if touching(&start) {
                found = true;
                break 'search;
            }
        }
    }
    assert!(found);
    let fixed = vec![false; 19];
    for strategy in [
        Strategy::Safe,
        Strategy::Space,
        Strategy::FSpace,
        Strategy::RSafe(7),
    ] {
        let r = recovery::recover(g, &s.verifier, &start, &fixed, strategy)
            .unwrap_or_else(|e| panic!("{strategy:?}: {e}"));
        assert!(
            !r.free.is_empty(),
            "{strategy:?}: the contact needs a free move"
        );
        assert!(!touching(&r.start));
        assert!(r.moves.iter().all(|m| m.report.ok()));
        if matches!(strategy, Strategy::Safe) {
            assert!(
                r.safe.iter().all(|&s| s),
                "{strategy:?}: {:?} end {:?} start {:?} moves {} results {:?}",
                r.safe,
                r.end,
                r.start,
                r.moves.len(),
                r.moves.iter().map(|m| m.results[5]).collect::<Vec<_>>()
            );
        }
    }
    let r = recovery::recover(g, &s.verifier, &start, &fixed, Strategy::Default).unwrap();
    let home = r.end.iter().filter(|&&p| p == recovery::NEAR_DATUM).count();
    assert_eq!(home, 19, "{home} of 19 back just short of the datum");
}

/// Free commands run with the protection off: their direction keeps an arm off a
/// neighbour it is near but not touching, and the command that would reach one is not
/// sent (campaign seed 200040: a circuit still closed after the neighbour moved off, the
/// fold rule led the arm back onto it), unless the neighbour makes way.
#[test]
fn free_commands_keep_off_a_neighbour_they_are_not_touching() {
    let s = Instrument::with_ranges(
        focal_plane::grid::moons_like().central(7),
        planner::model::ranges::Ranges::Mechanical,
    )
    .unwrap();
    let g = &s.geometry;
    let mut at = vec![[0, 0]; 7];
    let (a, b) = (0, g.reach[0][0]);
    let sep = |at: &[[i32; 2]]| recovery::separation(g, a, at[a], b, at[b]);
    // Turn a's arms towards b until they touch, then back beta off step by step to just
    // beyond the free clearance.
    let mut found = None;
    'search: for alpha in (0..41_000).step_by(500) {
        for beta in (0..12_600).step_by(500) {
            at[a] = [alpha, beta];
            if sep(&at) >= recovery::TOUCHING {
                continue;
            }
            for back in [-1, 1] {
                let mut p = at.clone();
                while sep(&p) < recovery::FREE_CLEARANCE && (p[a][1] - beta).abs() < 4_000 {
                    p[a][1] += back;
                }
                if sep(&p) >= recovery::FREE_CLEARANCE {
                    found = Some((p, back));
                    break 'search;
                }
            }
        }
    }
    let (at, back) = found.expect("a pose of FPU 0 just off its neighbour");
    let d = sep(&at);
    assert!(
        (recovery::FREE_CLEARANCE..0.06).contains(&d),
        "{d} mm apart"
    );
    // Towards the neighbour (−back) is refused as the rule; away from it stands.
    assert_eq!(recovery::free_direction(g, &at, a, 1, -back), back);
    assert_eq!(recovery::free_direction(g, &at, a, 1, back), back);
    // Far from every neighbour the rule stands either way.
    let home = vec![[0, 0]; 7];
    for rule in [-1, 1] {
        assert_eq!(recovery::free_direction(g, &home, a, 1, rule), rule);
    }
    // Command by command towards it: the last one sent leaves it no nearer than the
    // approach limit, and the one that would cross it is named.
    let mut p = at.clone();
    let mut sent = 0;
    while recovery::free_would_reach(g, &p, a, 1, -back, &[]).is_none() {
        p[a][1] -= back * recovery::FREE_COMMAND_STEPS;
        sent += 1;
        assert!(sent < 100, "never stopped");
    }
    assert_eq!(recovery::free_would_reach(g, &p, a, 1, -back, &[]), Some(b));
    assert!(sep(&p) >= recovery::FREE_APPROACH, "{} mm", sep(&p));
    // A neighbour it touched when the series began is the one it is freed from.
    assert_eq!(recovery::free_would_reach(g, &p, a, 1, -back, &[b]), None);
    // Away from it nothing stops the series.
    assert_eq!(recovery::free_would_reach(g, &p, a, 1, back, &[]), None);
    // The neighbour in the way can make way (seed 351496: the FPU caught between two):
    // command by command its beta goes the way that takes it off the next step, within
    // its travel, until the series towards it may go on.
    let next = |q: &[[i32; 2]]| {
        let mut n = q[a];
        n[1] -= back * recovery::FREE_COMMAND_STEPS;
        n
    };
    let mut q = p.clone();
    let mut made = 0;
    while recovery::free_would_reach(g, &q, a, 1, -back, &[]) == Some(b) {
        let s = recovery::make_way_direction(g, &q, b, a, next(&q)).expect("a way for b");
        let before = recovery::separation(g, a, next(&q), b, q[b]);
        q[b][1] += s * recovery::FREE_COMMAND_STEPS;
        assert!(recovery::separation(g, a, next(&q), b, q[b]) > before);
        let [lo, hi] = g.travel[b][1];
        assert!(
            (lo..=hi).contains(&q[b][1]),
            "b's beta {} in its travel",
            q[b][1]
        );
        made += 1;
        assert!(made < 50, "never made way");
    }
    assert!(made > 0);
    assert_eq!(recovery::free_would_reach(g, &q, a, 1, -back, &[]), None);
}

/// A collided FPU one arm's free commands cannot part is freed on two axes at once: its
/// beta with its neighbour's, or its alpha with its beta. Whatever turns the search
/// returns end with both FPUs clear, within their travel, and the commands in their
/// order never close on anyone once near (campaign seeds 302244, 305856, 305141).
#[test]
fn a_joint_free_parts_what_one_arm_cannot_and_never_closes_on_the_way() {
    use planner::planners::joint_free::{self, Order};
    let s = Instrument::with_ranges(
        focal_plane::grid::moons_like().central(7),
        planner::model::ranges::Ranges::Mechanical,
    )
    .unwrap();
    let g = &s.geometry;
    let (a, b) = (0, g.reach[0][0]);
    let sep = |at: &[[i32; 2]], i: usize, j: usize| recovery::separation(g, i, at[i], j, at[j]);
    // Both arms turned into each other, as deep as the search allows.
    let mut at = vec![[0, 0]; 7];
    let mut poses = 0;
    for alpha in (0..41_000).step_by(2_000) {
        for beta in (2_000..12_600).step_by(2_000) {
            at[a] = [alpha, beta];
            if sep(&at, a, b) >= recovery::TOUCHING {
                continue;
            }
            for (n, axes) in [[(a, 1), (b, 1)], [(a, 0), (a, 1)]].into_iter().enumerate() {
                let Some((d, order)) = joint_free::joint_free(g, &at, axes) else {
                    continue;
                };
                poses += 1;
                let commands = d.map(|x| x.unsigned_abs() / recovery::FREE_COMMAND_STEPS as u32);
                let plan = joint_free::schedule(commands, order);
                assert_eq!(plan.iter().filter(|&&i| i == 0).count() as u32, commands[0]);
                assert_eq!(plan.iter().filter(|&&i| i == 1).count() as u32, commands[1]);
                let mut p = at.clone();
                for i in plan {
                    let (f, arm) = axes[i];
                    let mut next = p.clone();
                    next[f][arm] += d[i].signum() * recovery::FREE_COMMAND_STEPS;
                    for &j in &g.reach[f] {
                        let (now, then) = (sep(&p, f, j), sep(&next, f, j));
                        assert!(
                            then >= recovery::FREE_APPROACH || then >= now,
                            "case {n} at {at:?}: {f} closes on {j} ({now} → {then} mm)"
                        );
                    }
                    p = next;
                }
                for f in [axes[0].0, axes[1].0] {
                    assert!(recovery::clearance_of(g, &p, f) >= recovery::FREE_CLEARANCE);
                    let t = g.travel[f];
                    assert!((0..2).all(|k| (t[k][0]..=t[k][1]).contains(&p[f][k])));
                }
            }
        }
    }
    assert!(poses > 0, "no pose parted");
    // The orders: in proportion, both arrive together; or one axis after the other.
    assert_eq!(
        joint_free::schedule([2, 4], Order::Together),
        vec![1, 0, 1, 1, 0, 1]
    );
    assert_eq!(
        joint_free::schedule([2, 1], Order::FirstThenSecond),
        vec![0, 0, 1]
    );
    assert_eq!(
        joint_free::schedule([2, 1], Order::SecondThenFirst),
        vec![1, 0, 0]
    );
    assert!(joint_free::schedule([0, 0], Order::Together).is_empty());
}

/// Beyond its travel beta's collision circuit is closed by the range itself: free
/// commands go back inside, and never further out (campaign seed 305141: 200 free
/// commands drove a beta from 134° to 158°, past the 150.5° where the circuit closes).
#[test]
fn free_commands_never_take_an_arm_beyond_its_travel() {
    let s = small_grid(7);
    let g = &s.geometry;
    let [lo, hi] = g.travel[0][1];
    for (beta, back) in [(hi + 50, -1), (lo - 50, 1)] {
        let at = vec![[0, beta]; 7];
        for rule in [-1, 1] {
            assert_eq!(recovery::free_direction(g, &at, 0, 1, rule), back);
        }
        assert!(recovery::free_would_leave_travel(g, &at, 0, 1, -back));
        assert!(!recovery::free_would_leave_travel(g, &at, 0, 1, back));
    }
    let edge = vec![[0, hi]; 7];
    assert!(recovery::free_would_leave_travel(g, &edge, 0, 1, 1));
    assert!(!recovery::free_would_leave_travel(g, &edge, 0, 1, -1));
}
