//! The rescue pass and its configuration-space routes, judged by the independent verifier.

use std::path::PathBuf;

use focal_plane::layout::Layout;
use focal_plane::targets::TargetSet;
use planner::instrument::Instrument;
use planner::model::rules;
use planner::model::waveform::{MAX_SEGMENTS, Move};
use planner::planners::scrooge::{self, ScroogeOptions};
use planner::route::rescue::{Stranded, rescue};
use planner::route::search::route_around;
use planner::{Goal, Problem};

fn data() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/moons")
}

fn real() -> Instrument {
    Instrument::of(Layout::read(&data().join("layout/mpmcfgINSfps_2016_07_25.cfg")).unwrap())
        .unwrap()
}

/// The real layout and real field 1's problem.
fn field_1() -> (Instrument, Problem) {
    let b = real();
    let set = TargetSet::read(&data().join("fields/field_1.txt"), &b.layout).unwrap();
    let p = b.problem(&set);
    (b, p)
}

/// Every FPU may step aside but the locked or broken ones.
fn movable(p: &Problem) -> Vec<bool> {
    p.goals.iter().map(|g| !matches!(g, Goal::Fixed)).collect()
}

fn target_steps(p: &Problem, i: usize) -> Option<[i32; 2]> {
    match p.goals[i] {
        Goal::Target { steps, .. } => Some(steps),
        _ => None,
    }
}

/// Routes from the datum around neighbours standing on their targets obey both rule sets,
/// end exactly on the target, and pass the verifier with the neighbours standing there.
#[test]
fn routes_around_standing_neighbours_are_lawful_and_clear() {
    let (b, p) = field_1();
    let g = &b.geometry;
    let end = p.end();
    let at = |j: usize, steps: [i32; 2]| g.placed(j, [steps[0] as f64, steps[1] as f64]);
    let (mut tried, mut found) = (0, 0);
    for s in (0..g.len()).step_by(23) {
        let Some(to) = target_steps(&p, s) else {
            continue;
        };
        // Only where both ends are free: a neighbour's target may cover this datum.
        let free = |steps: [i32; 2]| {
            g.reach[s].iter().all(|&j| {
                focal_plane::contact::contact(&g.zones, &at(s, steps), &at(j, end[j])).is_none()
            })
        };
        if !free(p.start[s]) || !free(to) {
            continue;
        }
        tried += 1;
        let obstacles = g.reach[s].iter().map(|&j| at(j, end[j])).collect();
        let Some(w) = route_around(g, s, p.start[s], to, obstacles) else {
            continue;
        };
        found += 1;
        rules::check(&w, &g.limits).unwrap_or_else(|v| panic!("FPU {s}: {v:?}"));
        assert!(w.len() <= MAX_SEGMENTS, "FPU {s}: {} segments", w.len());
        // Everyone else stands on their ends throughout; FPU s runs its route.
        let mut mv = Move {
            waveforms: vec![vec![[0, 0]; w.len()]; g.len()],
        };
        mv.waveforms[s] = w;
        let mut start = end.clone();
        start[s] = p.start[s];
        assert_eq!(mv.net()[s], [to[0] - start[s][0], to[1] - start[s][1]]);
        let report = b.verifier.verify(&start, &mv);
        assert!(report.collisions.is_empty(), "FPU {s}: {report:?}");
    }
    assert!(tried >= 20, "only {tried} FPUs tried");
    // Arriving last among standing neighbours is often impossible (17 of 29 find a way
    // today); what is found must be right.
    assert!(found * 2 >= tried, "routes for {found} of {tried}");
}

/// A small official case planned by Scrooge, with `take` of its FPUs held back at the
/// start (those whose absence keeps the move safe): the move, the stranded and the problem.
fn stranded_case(take: usize) -> (Instrument, Problem, Move, Vec<Stranded>) {
    let cases = data().join("testcases");
    let b = Instrument::of(Layout::read(&cases.join("config_19fp_cases.cfg")).unwrap()).unwrap();
    let set = TargetSet::read(&cases.join("targets_19fp_case_3.txt"), &b.layout).unwrap();
    let p = b.problem(&set);
    let plan = scrooge::plan(&b.geometry, &p, &b.verifier, &ScroogeOptions::default()).unwrap();
    assert_eq!(plan.reached(), 19);
    let mut mv = plan.mv.clone();
    let mut stranded = Vec::new();
    for s in 0..b.geometry.len() {
        if stranded.len() == take {
            break;
        }
        let mut trial = mv.clone();
        trial.waveforms[s].iter_mut().for_each(|x| *x = [0, 0]);
        if b.verifier.verify(&p.start, &trial).ok() {
            mv = trial;
            stranded.push(Stranded {
                fpu: s,
                ends: vec![target_steps(&p, s).unwrap()],
            });
        }
    }
    assert_eq!(stranded.len(), take, "not enough FPUs can be held back");
    (b, p, mv, stranded)
}

/// Held-back FPUs are brought to their targets, and the whole move still verifies.
#[test]
fn rescue_brings_held_back_fpus_in_safely() {
    let (b, p, mut mv, stranded) = stranded_case(3);
    let rescued = rescue(
        &b.geometry,
        &p.start,
        &mut mv,
        &stranded,
        &movable(&p),
        MAX_SEGMENTS,
    );
    assert!(!rescued.is_empty(), "nobody rescued");
    let net = mv.net();
    for (s, end) in &rescued {
        assert_eq!(
            [p.start[*s][0] + net[*s][0], p.start[*s][1] + net[*s][1]],
            *end
        );
    }
    for st in &stranded {
        if !rescued.iter().any(|r| r.0 == st.fpu) {
            // It may have stepped aside for a neighbour, but is not on its target.
            let at = [
                p.start[st.fpu][0] + net[st.fpu][0],
                p.start[st.fpu][1] + net[st.fpu][1],
            ];
            assert!(!st.ends.contains(&at), "FPU {} unrescued on target", st.fpu);
        }
    }
    assert!(mv.segments() <= MAX_SEGMENTS);
    let report = b.verifier.verify(&p.start, &mv);
    assert!(report.ok(), "{report:?}");
}

/// The rescue searches side by side but decides in order: one thread or two, one result.
#[test]
fn rescue_is_independent_of_threads() {
    let (b, p, mv, stranded) = stranded_case(4);
    let mut a = mv.clone();
    let ra = rescue(
        &b.geometry,
        &p.start,
        &mut a,
        &stranded,
        &movable(&p),
        MAX_SEGMENTS,
    );
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let mut c = mv.clone();
    let rc = one.install(|| {
        rescue(
            &b.geometry,
            &p.start,
            &mut c,
            &stranded,
            &movable(&p),
            MAX_SEGMENTS,
        )
    });
    assert_eq!(ra, rc);
    assert_eq!(a, c);
}

/// FPUs that may not move (locked or broken) keep their motion: only the stranded ones and
/// neighbours routed again to their own ends change, and nobody else steps aside.
#[test]
fn fpus_that_may_not_move_never_step_aside() {
    let (b, p, mv, stranded) = stranded_case(4);
    let is_stranded = |i: usize| stranded.iter().any(|st| st.fpu == i);
    let still: Vec<bool> = (0..p.start.len()).map(is_stranded).collect();
    let before = mv.net();
    let mut m = mv.clone();
    rescue(
        &b.geometry,
        &p.start,
        &mut m,
        &stranded,
        &still,
        MAX_SEGMENTS,
    );
    let after = m.net();
    for i in (0..p.start.len()).filter(|&i| !is_stranded(i)) {
        assert_eq!(before[i], after[i], "FPU {i} ends elsewhere");
    }
}

/// A neighbour that sweeps across an FPU's target until the very end of the move leaves
/// it only one way in: after the neighbour has passed. The move grows at its end (within
/// the 255 segments the real driver can upload), the others resting on their ends, and
/// the whole still verifies.
#[test]
fn an_fpu_goes_in_after_the_rest_where_the_move_grows_at_its_end() {
    let (b, p) = field_1();
    let g = &b.geometry;
    let end = p.end();
    let (mut tried, mut grown) = (0, 0);
    for s in (0..g.len()).step_by(10) {
        let Some(to) = target_steps(&p, s) else {
            continue;
        };
        for &j in &g.reach[s] {
            if target_steps(&p, j).is_none() {
                continue;
            }
            // Everyone else stands on their ends; j runs straight from its start to its
            // end over the whole move, FPU s waits at its start.
            let mut start = end.clone();
            start[s] = p.start[s];
            start[j] = p.start[j];
            let sweep = Move::direct(&[start[j]], &[end[j]], &g.limits)
                .waveforms
                .remove(0);
            let len = sweep.len();
            let mut mv = Move {
                waveforms: vec![vec![[0, 0]; len]; g.len()],
            };
            mv.waveforms[j] = sweep.clone();
            if !b.verifier.verify(&start, &mv).collisions.is_empty() {
                continue; // j's own way is not clear
            }
            // Only where s on its target stands in j's way: then s cannot go first.
            let mut on_target = start.clone();
            on_target[s] = to;
            if b.verifier.verify(&on_target, &mv).collisions.is_empty() {
                continue;
            }
            tried += 1;
            let stranded = [Stranded {
                fpu: s,
                ends: vec![to],
            }];
            let rescued = rescue(g, &start, &mut mv, &stranded, &movable(&p), MAX_SEGMENTS);
            if rescued.is_empty() {
                continue;
            }
            assert_eq!(rescued, vec![(s, to)]);
            assert!(mv.segments() <= MAX_SEGMENTS, "{} segments", mv.segments());
            let report = b.verifier.verify(&start, &mv);
            assert!(
                report.collisions.is_empty(),
                "FPU {s} after {j}: {report:?}"
            );
            assert_eq!(mv.net()[s], [to[0] - start[s][0], to[1] - start[s][1]]);
            // Grown at its end: j's motion unshifted, resting after it, and s in last.
            if mv.segments() > len && mv.waveforms[j][..len] == sweep[..] {
                grown += 1;
                assert!(mv.waveforms[j][len..].iter().all(|x| *x == [0, 0]));
                assert!(mv.waveforms[s][len..].iter().any(|x| *x != [0, 0]));
            }
        }
    }
    // (18 such pairs, 4 of them grown, when this was written.)
    assert!(
        tried >= 12,
        "only {tried} pairs where the FPU must go in last"
    );
    assert!(
        grown >= 2,
        "only {grown} moves grew at their end in {tried} pairs"
    );
}

/// Clearances and routes kept between searches change no route: each FPU's way around its
/// neighbours on their targets is the same searched cold (a fresh thread, and a geometry
/// of its own, which nothing kept answers for) as after searches among partly the same
/// neighbours (the neighbours at their starts, then at their targets without the first of
/// them).
#[test]
fn routes_do_not_depend_on_earlier_searches() {
    let (b, p) = field_1();
    let fresh = real();
    let g = &b.geometry;
    let end = p.end();
    let at = |j: usize, steps: [i32; 2]| g.placed(j, [steps[0] as f64, steps[1] as f64]);
    let mut compared = 0;
    for s in (0..g.len()).step_by(41) {
        let Some(to) = target_steps(&p, s) else {
            continue;
        };
        let on_targets: Vec<_> = g.reach[s].iter().map(|&j| at(j, end[j])).collect();
        let at_starts = g.reach[s].iter().map(|&j| at(j, p.start[j])).collect();
        let _ = route_around(g, s, p.start[s], to, at_starts);
        let _ = route_around(g, s, p.start[s], to, on_targets[1..].to_vec());
        let warm = route_around(g, s, p.start[s], to, on_targets.clone());
        let cold = std::thread::scope(|t| {
            t.spawn(|| route_around(&fresh.geometry, s, p.start[s], to, on_targets))
                .join()
                .unwrap()
        });
        assert_eq!(cold, warm, "FPU {s}");
        compared += usize::from(warm.is_some());
    }
    assert!(compared >= 5, "only {compared} routes compared");
}

/// What is kept between searches belongs to the geometry it was measured in: after a
/// search in the real layout, the same search in the layout with 1 mm more safety padding
/// (the same FPUs, stations and neighbour poses) is answered by the wider zones, as it is
/// searched cold, and the padding does change routes.
#[test]
fn kept_measurements_belong_to_their_geometry() {
    let (b, p) = field_1();
    let widened = || {
        let mut layout = b.layout.clone();
        layout.params.safety += 1.0;
        Instrument::of(layout).unwrap()
    };
    let (wide, wide_fresh) = (widened(), widened());
    let g = &b.geometry;
    let end = p.end();
    let (mut compared, mut changed) = (0, 0);
    for s in (0..g.len()).step_by(29) {
        let Some(to) = target_steps(&p, s) else {
            continue;
        };
        let near = |g: &planner::model::geometry::Geometry| -> Vec<_> {
            g.reach[s]
                .iter()
                .map(|&j| g.placed(j, [end[j][0] as f64, end[j][1] as f64]))
                .collect()
        };
        let narrow = route_around(g, s, p.start[s], to, near(g));
        let warm = route_around(&wide.geometry, s, p.start[s], to, near(&wide.geometry));
        let cold = std::thread::scope(|t| {
            t.spawn(|| {
                let g = &wide_fresh.geometry;
                route_around(g, s, p.start[s], to, near(g))
            })
            .join()
            .unwrap()
        });
        assert_eq!(cold, warm, "FPU {s}");
        compared += usize::from(warm.is_some() || narrow.is_some());
        changed += usize::from(warm != narrow);
    }
    assert!(compared >= 5, "only {compared} routes compared");
    assert!(
        changed >= 1,
        "1 mm more padding changed none of {compared} routes"
    );
}
