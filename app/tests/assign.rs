//! `fps_app::assign`: the projection against the gnomonic formula worked by hand, the
//! catalogue reader's refusals, the XSWITCH pair constraint, sky positions clear of
//! objects, re-offering after planning, and determinism for a seed.

use fps_app::assign::catalogue::{self, Kind, Object, Position};
use fps_app::assign::projection::{self, ARCSEC_PER_RAD, FieldCentre, Offset};
use fps_app::assign::{self, Mode, Options, board::UnitKind, replan, synthetic};
use planner::instrument::Instrument;
use planner::problem::Goal;

const SCALE: f64 = 1.718;

fn close(a: f64, b: f64, what: &str) {
    assert!((a - b).abs() < 1e-6, "{what}: {a} vs {b}");
}

#[test]
fn one_degree_north_at_pa_0_is_tan_1_deg_up_the_plate() {
    let c = FieldCentre {
        ra_deg: 150.0,
        dec_deg: 20.0,
        pa_deg: 0.0,
    };
    let p = projection::to_plate(&c, SCALE, 150.0, 21.0).unwrap();
    // On the centre's meridian: ξ = 0 and η = tan(δ − δ0).
    let expected = 1f64.to_radians().tan() * ARCSEC_PER_RAD / SCALE;
    close(p.x, 0.0, "x");
    close(p.y, expected, "y");
    // About 2095.7 mm: 3600.4″ at 1.718″/mm.
    assert!((p.y - 2095.7).abs() < 0.1, "{}", p.y);
    // Turned by PA 90 (the plate's +y points east), north lies along +x.
    let turned = FieldCentre { pa_deg: 90.0, ..c };
    let q = projection::to_plate(&turned, SCALE, 150.0, 21.0).unwrap();
    close(q.x, expected, "x at PA 90");
    close(q.y, 0.0, "y at PA 90");
}

#[test]
fn east_is_minus_x_and_an_off_axis_point_follows_the_formula() {
    let c = FieldCentre {
        ra_deg: 10.0,
        dec_deg: 0.0,
        pa_deg: 0.0,
    };
    // 1° east on the equator: ξ = tan 1°, η = 0; east is −x at PA 0.
    let p = projection::to_plate(&c, SCALE, 11.0, 0.0).unwrap();
    close(
        p.x,
        -(1f64.to_radians().tan()) * ARCSEC_PER_RAD / SCALE,
        "x",
    );
    close(p.y, 0.0, "y");
    // A point off both axes, the formula worked out here step by step.
    let c = FieldCentre {
        ra_deg: 200.0,
        dec_deg: -30.0,
        pa_deg: 30.0,
    };
    let (ra, dec) = (200.2_f64, -29.9_f64);
    let (a0, d0, a, d) = (
        200f64.to_radians(),
        (-30f64).to_radians(),
        ra.to_radians(),
        dec.to_radians(),
    );
    let cos_c = d0.sin() * d.sin() + d0.cos() * d.cos() * (a - a0).cos();
    let xi = d.cos() * (a - a0).sin() / cos_c * ARCSEC_PER_RAD;
    let eta = (d0.cos() * d.sin() - d0.sin() * d.cos() * (a - a0).cos()) / cos_c * ARCSEC_PER_RAD;
    let (s, k) = 30f64.to_radians().sin_cos();
    let (x, y) = ((eta * s - xi * k) / SCALE, (eta * k + xi * s) / SCALE);
    let p = projection::to_plate(&c, SCALE, ra, dec).unwrap();
    close(p.x, x, "x");
    close(p.y, y, "y");
    // About 0.2°·cos δ east and 0.1° north: a few hundred mm, both signs as expected.
    assert!(xi > 600.0 && eta > 350.0, "{xi} {eta}");
    // The far side of the sky has no image.
    assert!(projection::to_plate(&c, SCALE, 20.0, 30.0).is_none());
}

#[test]
fn the_nod_is_turned_with_the_field() {
    let north = Offset {
        arcsec: 10.0,
        pa_deg: 0.0,
    };
    let v = north.on_plate(0.0, SCALE);
    close(v.x, 0.0, "x");
    close(v.y, 10.0 / SCALE, "y");
    let east = Offset {
        arcsec: 30.0,
        pa_deg: 90.0,
    };
    let v = east.on_plate(0.0, SCALE);
    close(v.x, -30.0 / SCALE, "x");
    close(v.y, 0.0, "y");
    assert!(Offset::parse("0").is_err() && Offset::parse("10,x").is_err());
    assert_eq!(Offset::parse("30,45").unwrap().pa_deg, 45.0);
    assert!(FieldCentre::parse("10,95,0").is_err());
}

#[test]
fn catalogues_are_read_as_written_and_refused_with_file_line_and_column() {
    let ok = "\u{feff}id,x_mm,y_mm,priority,kind\n# a comment\n\"a,1\",1.5,2,1,science\nb,3,4,2,SKY\n\nc,5,6,3,\n";
    let objs = catalogue::parse("cat.csv", ok).unwrap();
    assert_eq!(objs.len(), 3);
    assert_eq!(objs[0].id, "a,1");
    assert_eq!(objs[1].kind, Kind::Sky);
    assert_eq!(objs[2].kind, Kind::Science);
    assert_eq!(objs[2].line, 6);
    let sky = catalogue::parse("s.csv", "priority,dec_deg,ra_deg,id\n1,-30,200,x\n").unwrap();
    assert_eq!(
        sky[0].position,
        Position::Sky {
            ra_deg: 200.0,
            dec_deg: -30.0
        }
    );
    let refused = |text: &str| catalogue::parse("cat.csv", text).unwrap_err().to_string();
    let e = refused("id,x_mm,priority\n1,2,3\n");
    assert!(e.starts_with("cat.csv:1: column `y_mm`"), "{e}");
    let e = refused("id,x_mm,y_mm,kind\n1,2,3,science\n");
    assert!(
        e.contains("column `priority`") && e.contains("missing"),
        "{e}"
    );
    let e = refused("id,x_mm,y_mm,priority\na,1,2,1\nb,NaN,2,1\n");
    assert!(
        e.starts_with("cat.csv:3: column `x_mm`") && e.contains("NaN"),
        "{e}"
    );
    let e = refused("id,x_mm,y_mm,priority\na,1,2,1\na,3,4,1\n");
    assert!(
        e.starts_with("cat.csv:3: column `id`") && e.contains("duplicate"),
        "{e}"
    );
    let e = refused("id,x_mm,y_mm,priority\na,1,2,0\n");
    assert!(e.contains("column `priority`"), "{e}");
    let e = refused("id,x_mm,y_mm,priority\na,1,2\n");
    assert!(e.starts_with("cat.csv:2:") && e.contains("3 fields"), "{e}");
    let e = refused("id,x_mm,y_mm,priority,kind\na,1,2,1,galaxy\n");
    assert!(e.contains("column `kind`"), "{e}");
    let e = refused("id,ra_deg,dec_deg,priority\na,1,91,1\n");
    assert!(e.contains("column `dec_deg`"), "{e}");
    assert!(refused("").contains("empty"));
    assert!(refused("id,x_mm,y_mm,ra_deg,dec_deg,priority\n").contains("both"));
}

/// The central 91 FPUs of the generated grid, with the margin `fps assign` plans with.
fn small() -> Instrument {
    let grid = focal_plane::grid::moons_like().central(91);
    Instrument::of(grid).unwrap().with_margin(0.1).unwrap()
}

fn at(x: f64, y: f64, id: usize, priority: u32) -> Object {
    Object {
        id: format!("o{id}"),
        position: Position::Plate { x_mm: x, y_mm: y },
        priority,
        kind: Kind::Science,
        line: 0,
    }
}

#[test]
fn xswitch_pairs_take_the_object_and_the_nod_on_two_fpus_without_conflict() {
    let inst = small();
    let objects = synthetic::uniform(&inst, 2 * inst.layout.units.len(), 5);
    let nod = Offset {
        arcsec: 10.0,
        pa_deg: 60.0,
    };
    let options = Options {
        plan: false,
        ..Options::new(Mode::Xswitch(nod))
    };
    let a = assign::assign(&inst, &objects, &options).unwrap();
    let v = nod.on_plate(0.0, SCALE);
    let mut pairs: std::collections::BTreeMap<u32, Vec<&focal_plane::targets::Target>> =
        Default::default();
    for t in &a.set.targets {
        let role = a.rows.iter().find(|r| r.fpu == t.fpu).unwrap().role;
        if role == "parked" {
            // An FPU moved off its start so as not to block a neighbour: no pair.
            assert_eq!(t.pair, None);
            continue;
        }
        pairs
            .entry(t.pair.expect("every object and nod is numbered"))
            .or_default()
            .push(t);
    }
    assert!(pairs.len() > 20, "{} pairs", pairs.len());
    assert_eq!(
        pairs.keys().copied().collect::<Vec<_>>(),
        (1..=pairs.len() as u32).collect::<Vec<_>>()
    );
    for (n, p) in &pairs {
        assert_eq!(p.len(), 2, "pair {n}");
        assert_ne!(p[0].fpu, p[1].fpu, "pair {n}");
        // One is the object, the other the object + the nod.
        let d = (p[1].x_mm - p[0].x_mm, p[1].y_mm - p[0].y_mm);
        let matches = |s: f64| (d.0 - s * v.x).abs() < 1e-9 && (d.1 - s * v.y).abs() < 1e-9;
        assert!(matches(1.0) || matches(-1.0), "pair {n}: {d:?} vs {v:?}");
        let obj = if matches(1.0) { p[0] } else { p[1] };
        assert!(
            objects.iter().any(|o| o.position
                == Position::Plate {
                    x_mm: obj.x_mm,
                    y_mm: obj.y_mm
                }),
            "pair {n}: the object is a catalogue object"
        );
    }
    // The conflict check keeps every target: the assignment is free of conflicts,
    // resting FPUs included.
    let problem = inst.problem(&a.set);
    assert_eq!(problem.assigned(), a.set.targets.len());
    assert_eq!(a.report.check_drops, 0);
    assert_eq!(a.report.pairs_assigned, pairs.len());
}

#[test]
fn sky_fibres_keep_clear_of_every_object_and_spread_over_the_plate() {
    let inst = small();
    let objects = synthetic::clustered(&inst, 2 * inst.layout.units.len(), 9);
    let options = Options {
        plan: false,
        sky: 8,
        sky_clear_arcsec: 6.0,
        ..Options::new(Mode::Stare)
    };
    let a = assign::assign(&inst, &objects, &options).unwrap();
    let sky: Vec<_> = a.rows.iter().filter(|r| r.role == "sky").collect();
    assert_eq!(sky.len(), 8, "{}", a.report);
    assert_eq!(a.report.sky, (8, 8));
    let clear_mm = 6.0 / SCALE;
    let mut points = Vec::new();
    for r in &sky {
        let t = a.set.targets.iter().find(|t| t.fpu == r.fpu).unwrap();
        for o in &objects {
            let Position::Plate { x_mm, y_mm } = o.position else {
                unreachable!()
            };
            let d = ((t.x_mm - x_mm).powi(2) + (t.y_mm - y_mm).powi(2)).sqrt();
            assert!(
                d >= clear_mm,
                "sky on FPU {} is {d} mm from {}",
                r.fpu,
                o.id
            );
        }
        points.push((t.x_mm, t.y_mm));
    }
    // Spread: no two sky fibres on neighbouring FPUs' patch (closer than one pitch).
    for (i, p) in points.iter().enumerate() {
        for q in &points[i + 1..] {
            let d = ((p.0 - q.0).powi(2) + (p.1 - q.1).powi(2)).sqrt();
            assert!(d > 25.0, "sky fibres {d} mm apart");
        }
    }
    assert_eq!(inst.problem(&a.set).assigned(), a.set.targets.len());
}

#[test]
fn what_the_planner_could_not_bring_is_offered_again_elsewhere() {
    let inst = small();
    let objects = synthetic::uniform(&inst, 3 * inst.layout.units.len(), 11);
    let options = Options {
        plan: false,
        ..Options::new(Mode::Stare)
    };
    let mut p = assign::prepare(&inst, &objects, &options).unwrap();
    let before = replan::target_set(&p.state);
    // Say the planner could not bring the first three science FPUs.
    let failed: Vec<usize> = (0..p.state.at.len())
        .filter(|&f| {
            p.state.at[f].is_some_and(|o| {
                let u = p.state.board.demands[p.state.board.opts[o].demand].unit;
                p.state.board.units[u].kind == UnitKind::Science
            })
        })
        .take(3)
        .collect();
    let banned: Vec<usize> = failed.iter().map(|&f| p.state.at[f].unwrap()).collect();
    replan::reoffer(&mut p.state, &failed, &p.order, options.passes);
    for (&f, &o) in failed.iter().zip(&banned) {
        // The option that failed is never taken again …
        assert!(p.state.at.iter().all(|&x| x != Some(o)));
        // … the FPU has other work (another object, or the same with the other parity).
        assert!(
            p.state.at[f].is_some(),
            "FPU {f} left idle with objects to spare"
        );
        let d = p.state.board.opts[o].demand;
        // … and the object it lost found another FPU or parity, or gave way to others.
        if let Some(o2) = p.state.placed[d] {
            assert_ne!(o2, o);
        }
    }
    let after = replan::target_set(&p.state);
    assert_ne!(before, after);
    assert_eq!(inst.problem(&after).assigned(), after.targets.len());
}

#[test]
fn planned_rounds_keep_the_best_and_end_on_target() {
    let inst = small();
    let objects = synthetic::uniform(&inst, 2 * inst.layout.units.len(), 2);
    let a = assign::assign(&inst, &objects, &Options::new(Mode::Stare)).unwrap();
    let plan = a.plan.as_ref().expect("planned");
    let reached = plan.reached();
    assert_eq!(reached, a.rows.iter().filter(|r| r.on_target).count());
    assert!(a.report.rounds.0 >= 1);
    // Nearly every FPU with an object in reach ends on one (the goal at 2×: 97 %).
    let on = a.report.on_science as f64 / a.report.fpus_in_reach as f64;
    assert!(on >= 0.9, "{}", a.report);
    for (i, g) in a.problem.goals.iter().enumerate() {
        if let Goal::Target { .. } = g {
            assert!(
                a.set
                    .targets
                    .iter()
                    .any(|t| t.fpu == inst.layout.units[i].id)
            );
        }
    }
}

#[test]
fn the_same_seed_gives_the_same_assignment_and_off_plate_objects_are_counted() {
    let inst = small();
    let mut objects = synthetic::clustered(&inst, 150, 4);
    objects.push(at(5000.0, 0.0, 9999, 1));
    let options = Options {
        plan: false,
        ..Options::new(Mode::Stare)
    };
    let a = assign::assign(&inst, &objects, &options).unwrap();
    let b = assign::assign(&inst, &objects, &options).unwrap();
    assert_eq!(a.set, b.set);
    assert_eq!(a.rows, b.rows);
    let top = &a.report.classes[0];
    assert_eq!(top.priority, 1);
    assert_eq!(
        top.offered,
        top.on_plate + 1,
        "the far object is off the plate"
    );
    // RA/Dec without a field centre is refused, not guessed.
    let mut sky = objects.clone();
    sky.push(Object {
        position: Position::Sky {
            ra_deg: 1.0,
            dec_deg: 2.0,
        },
        id: "radec".into(),
        ..objects[0].clone()
    });
    let e = assign::assign(&inst, &sky, &options).err().unwrap();
    assert!(e.contains("--field"), "{e}");
}
