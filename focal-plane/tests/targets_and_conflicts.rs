//! Target files, JSON, generators, and the conflict check on the real fields.

use std::path::PathBuf;
use std::sync::OnceLock;

use focal_plane::conflict::{self, CheckOptions, Verdict};
use focal_plane::generate;
use focal_plane::geometry::Point;
use focal_plane::grid;
use focal_plane::kinematics::{Arms, Parity};
use focal_plane::layout::Layout;
use focal_plane::neighbours::Neighbours;
use focal_plane::targets::{TargetSet, VERSION};
use focal_plane::zones::ZoneSet;
use rand::{RngExt, SeedableRng};

fn data(rel: &str) -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data/moons")
        .join(rel);
    assert!(
        p.exists(),
        "{} missing: the tests read the shared MOONS data",
        p.display()
    );
    p
}

struct Model {
    layout: Layout,
    zones: ZoneSet,
    neighbours: Neighbours,
}

fn model(layout: Layout) -> Model {
    let zones = ZoneSet::from_params(&layout.params).unwrap();
    let neighbours = Neighbours::of(&layout);
    Model {
        layout,
        zones,
        neighbours,
    }
}

fn real() -> &'static Model {
    static M: OnceLock<Model> = OnceLock::new();
    M.get_or_init(|| model(Layout::read(&data("layout/mpmcfgINSfps_2016_07_25.cfg")).unwrap()))
}

fn generated() -> &'static Model {
    static M: OnceLock<Model> = OnceLock::new();
    M.get_or_init(|| model(grid::moons_like()))
}

fn flipped(set: &TargetSet) -> TargetSet {
    let mut s = set.clone();
    for t in &mut s.targets {
        t.parity = t.parity.map(|p| match p {
            Parity::Left => Parity::Right,
            Parity::Right => Parity::Left,
        });
    }
    s
}

#[test]
fn real_fields_parse_and_their_conflicts_are_reported() {
    let m = real();
    // The parity convention is calibrated with every zone piece at its own level (the
    // finest reading); zone (i) as one zone is the next test.
    let pieces =
        ZoneSet::read_as(&m.layout.params, focal_plane::zones::HeadReading::Pieces).unwrap();
    for k in 1..=9 {
        let set = TargetSet::read(&data(&format!("fields/field_{k}.txt")), &m.layout).unwrap();
        assert!(
            (979..=1039).contains(&set.targets.len()),
            "field {k}: {} targets",
            set.targets.len()
        );
        let check = |s: &TargetSet, free| {
            conflict::check(
                &m.layout,
                &pieces,
                &m.neighbours,
                s,
                CheckOptions {
                    free_all_parities: free,
                    ..CheckOptions::default()
                },
            )
        };
        let as_given = check(&set, false);
        let swapped = check(&flipped(&set), false);
        let free = check(&set, true);
        let mut kinds = std::collections::BTreeMap::new();
        for p in &as_given.pairs {
            *kinds
                .entry(format!("{:?}-{:?}", p.zones.0, p.zones.1))
                .or_insert(0) += 1;
        }
        eprintln!(
            "field {k}: {} targets; file parity: {} clear, {} in conflict ({} pairs: {kinds:?}), {} unreachable; \
             opposite parity: {} in conflict; parity chosen freely: {} in conflict",
            set.targets.len(),
            as_given.clear(),
            as_given.in_conflict(),
            as_given.pairs.len(),
            as_given.unreachable(),
            swapped.in_conflict(),
            free.in_conflict(),
        );
        assert_eq!(
            as_given.clear() + as_given.in_conflict() + as_given.unreachable(),
            set.targets.len()
        );
        // The zone model and the parity convention, calibrated on the real data: the
        // fields were prepared by conflict-checking software, and with their own parities
        // at most 1 % of FPUs overlap under the like-zone reading, ten times fewer than with
        // the opposite parity; and every target is reachable.
        assert!(
            as_given.in_conflict() * 100 <= set.targets.len(),
            "field {k}: {} in conflict",
            as_given.in_conflict()
        );
        assert!(
            10 * as_given.in_conflict() < swapped.in_conflict(),
            "field {k}: parity convention"
        );
        assert_eq!(as_given.unreachable(), 0, "field {k}");
        // Choosing parities can only help.
        assert!(free.in_conflict() <= as_given.in_conflict(), "field {k}");
        for v in &as_given.verdicts {
            if let Verdict::Clear { clearance, .. } = v {
                assert!(*clearance > 0.0);
            }
        }
    }
}

#[test]
fn every_test_case_file_parses_against_its_configuration() {
    let dir = data("testcases");
    let mut files = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let name = entry.unwrap().file_name().into_string().unwrap();
        let Some(rest) = name.strip_prefix("targets_") else {
            continue;
        };
        let n: usize = rest.split("fp").next().unwrap().parse().unwrap();
        let layout = Layout::read(&dir.join(format!("config_{n}fp_cases.cfg"))).unwrap();
        let set = TargetSet::read(&dir.join(&name), &layout).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(set.targets.len(), layout.units.len(), "{name}");
        files += 1;
    }
    assert_eq!(files, 62);
}

#[test]
fn short_and_full_forms_of_a_case_agree() {
    let dir = data("testcases");
    let layout = Layout::read(&dir.join("config_2fp_cases.cfg")).unwrap();
    let mut disagree = Vec::new();
    for k in 1..=15 {
        let mut a = TargetSet::read(&dir.join(format!("targets_2fp_case_{k}.txt")), &layout)
            .unwrap()
            .targets;
        let mut b = TargetSet::read(&dir.join(format!("targets_2fp_case_{k}_full.txt")), &layout)
            .unwrap()
            .targets;
        a.sort_by_key(|t| t.fpu);
        b.sort_by_key(|t| t.fpu);
        let same = a.len() == b.len()
            && a.iter().zip(&b).all(|(x, y)| {
                (x.fpu, x.parity, x.priority) == (y.fpu, y.parity, y.priority)
                    && x.position().distance(y.position()) < 0.01
            });
        if !same {
            disagree.push(k);
        }
    }
    // The data's own inconsistencies: case 4's files give FPU 14 different targets
    // (37.363 mm, 195.524° against 39.294 mm, 194.544°), case 12's give opposite parities
    // (R R against 1 0 / 1 0). Every other case agrees, which also confirms (0, 1) = R.
    assert_eq!(disagree, [4, 12]);
}

#[test]
fn bad_target_files_name_file_and_line() {
    let m = real();
    let e = TargetSet::parse_moons("t.txt", "1 2 3 4 0 1 1\n1 2 3 4 5\n", &m.layout).unwrap_err();
    assert_eq!((e.file.as_str(), e.line), ("t.txt", 1), "{e}");
    let e = TargetSet::parse_moons(
        "t.txt",
        "25.2587 30 39.5 10.0 0 1 1\n25.2587 30 3x 10 0 1 1\n",
        &m.layout,
    )
    .unwrap_err();
    assert_eq!(e.line, 2, "{e}");
    let e = TargetSet::parse_moons("t.txt", "25.2587 30 39.5 10.0 1 1 1\n", &m.layout).unwrap_err();
    assert!(e.message.contains("parity"), "{e}");
    let e = TargetSet::parse_moons(
        "t.txt",
        "25.2587 30 39.5 10.0 0 1 1\n25.2587 30 39.5 10.0 0 1 1\n",
        &m.layout,
    )
    .unwrap_err();
    assert!(e.message.contains("two targets"), "{e}");
    let e = TargetSet::parse_moons("t.txt", "9999 10 20 R 1\n", &m.layout).unwrap_err();
    assert!(e.message.contains("9999"), "{e}");
}

#[test]
fn json_round_trips_and_is_checked() {
    let m = generated();
    let set = generate::stare(&m.layout, 1.718, 5.0, 7);
    let text = set.to_json();
    // Exact, bit for bit (serde_json's float_roundtrip).
    assert!(TargetSet::from_json("s.json", &text, &m.layout).unwrap() == set);
    let bad_version = text.replacen(&format!("\"version\": {VERSION}"), "\"version\": 99", 1);
    let e = TargetSet::from_json("s.json", &bad_version, &m.layout).unwrap_err();
    assert!(e.message.contains("version 99"), "{e}");
    let e = TargetSet::from_json("s.json", "{ \"format\": 3 }", &m.layout).unwrap_err();
    assert_eq!(e.line, 1, "{e}");
    let mut dup = set.clone();
    dup.targets.push(dup.targets[0].clone());
    let e = TargetSet::from_json("s.json", &dup.to_json(), &m.layout).unwrap_err();
    assert!(e.message.contains("two targets"), "{e}");
    let bad_parity = text.replacen("\"parity\": null", "\"parity\": \"X\"", 1);
    assert!(TargetSet::from_json("s.json", &bad_parity, &m.layout).is_err());
    // Made for another layout: refused, naming both; a central part of the layout it was
    // made for (the same units) takes it.
    let mut other = set.clone();
    other.layout = "another-layout.cfg".into();
    let e = TargetSet::from_json("s.json", &other.to_json(), &m.layout).unwrap_err();
    assert!(
        e.message.contains("another-layout.cfg") && e.message.contains(&m.layout.source),
        "{e}"
    );
    let part = m.layout.central(1062);
    assert!(TargetSet::from_json("s.json", &text, &part).is_ok());
    let mut partial = set.clone();
    partial.layout = part.source.clone();
    assert!(TargetSet::from_json("s.json", &partial.to_json(), &m.layout).is_err());
}

#[test]
fn stare_fields_are_seeded_reachable_and_at_the_density() {
    let m = generated();
    let a = generate::stare(&m.layout, 1.718, 3.0, 42);
    let b = generate::stare(&m.layout, 1.718, 3.0, 42);
    let c = generate::stare(&m.layout, 1.718, 3.0, 43);
    assert_eq!(a, b, "same seed, same field");
    assert_ne!(a, c);
    a.validate(&m.layout).unwrap();
    for t in &a.targets {
        let u = m.layout.unit(t.fpu).unwrap();
        assert!(Arms::new(&m.layout.params, u.centre, u.orientation).reaches(t.position()));
    }
    // Sparse: targets ≈ density × area; dense: nearly every FPU busy.
    let sparse = generate::stare(&m.layout, 1.718, 0.3, 1).targets.len();
    let field_r = m
        .layout
        .units
        .iter()
        .map(|u| u.centre.norm())
        .fold(0.0, f64::max)
        + 25.0;
    let expected =
        0.3 * std::f64::consts::PI * field_r * field_r * generate::arcmin2_per_mm2(1.718);
    assert!(
        (sparse as f64) < expected && sparse as f64 > 0.7 * expected,
        "{sparse} of {expected}"
    );
    let dense = generate::stare(&m.layout, 1.718, 20.0, 1).targets.len();
    assert!(dense as f64 > 0.95 * m.layout.units.len() as f64, "{dense}");
}

#[test]
fn xswitch_pairs_sit_on_two_fpus_at_the_separation() {
    let m = generated();
    for sep in [10.0, 30.0] {
        let set = generate::xswitch(&m.layout, 1.718, 4.0, sep, 9);
        set.validate(&m.layout).unwrap();
        assert!(set.targets.len() > 600, "{} targets", set.targets.len());
        assert_eq!(set.targets.len() % 2, 0);
        for p in set.targets.chunks(2) {
            assert_eq!(p[0].pair, p[1].pair);
            assert_ne!(p[0].fpu, p[1].fpu);
            let d = p[0].position().distance(p[1].position()) * 1.718;
            assert!((d - sep).abs() < 1e-9, "{d}″");
        }
        assert_eq!(set, generate::xswitch(&m.layout, 1.718, 4.0, sep, 9));
    }
    assert!(
        generate::plate_scale(&real().layout).is_err(),
        "the 2016 file has no PSCALE"
    );
    assert_eq!(generate::plate_scale(&m.layout), Ok(1.718));
}

#[test]
fn free_parity_avoids_a_conflict_a_fixed_one_has() {
    // Two neighbours with targets in their common patrol area (seeded draws): for some,
    // the given parities overlap and the checker finds a pair that does not.
    let m = model(grid::moons_like().central(7));
    let (i, j) = (0, m.neighbours.nearest[0][0]);
    let (ci, cj) = (m.layout.units[i].centre, m.layout.units[j].centre);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x9E37_79B9);
    let mut next = || rng.random::<f64>();
    let mut found = None;
    for _ in 0..4000 {
        let mid = (ci + cj) * 0.5;
        let at = |r: f64, t: f64| mid + Point::new(t.cos(), t.sin()) * r;
        let (ti, tj) = (
            at(9.0 * next(), 6.3 * next()),
            at(9.0 * next(), 6.3 * next()),
        );
        let (pa, pb) = (
            [Parity::Left, Parity::Right][(next() * 2.0) as usize],
            [Parity::Left, Parity::Right][(next() * 2.0) as usize],
        );
        let mut s = TargetSet::new(&m.layout);
        for (k, t, p) in [(i, ti, pa), (j, tj, pb)] {
            s.targets.push(focal_plane::targets::Target {
                fpu: m.layout.units[k].id,
                x_mm: t.x,
                y_mm: t.y,
                parity: Some(p),
                priority: 1,
                pair: None,
            });
        }
        let check = |free| {
            conflict::check(
                &m.layout,
                &m.zones,
                &m.neighbours,
                &s,
                CheckOptions {
                    free_all_parities: free,
                    ..CheckOptions::default()
                },
            )
        };
        let (given, free) = (check(false), check(true));
        if given.unreachable() == 0 && given.in_conflict() == 2 && free.in_conflict() == 0 {
            // Freeing only the parities in conflict finds a clear choice too.
            let in_conflict = conflict::check(
                &m.layout,
                &m.zones,
                &m.neighbours,
                &s,
                CheckOptions {
                    free_in_conflict: true,
                    ..CheckOptions::default()
                },
            );
            assert!(in_conflict.in_conflict() < 2, "{:?}", in_conflict.pairs);
            found = Some(free);
            break;
        }
    }
    let free = found.expect("a conflicting parity choice with a clear alternative exists");
    assert_eq!(free.clear(), 2);
}

/// On the real fields, freeing only the parities in conflict resolves overlaps and never
/// changes the parity of an FPU that was clear with the file's.
#[test]
fn parities_change_only_where_they_overlap() {
    let m = real();
    for k in [1, 5, 8] {
        let set = TargetSet::read(&data(&format!("fields/field_{k}.txt")), &m.layout).unwrap();
        let check = |free_in_conflict| {
            conflict::check(
                &m.layout,
                &m.zones,
                &m.neighbours,
                &set,
                CheckOptions {
                    free_in_conflict,
                    ..CheckOptions::default()
                },
            )
        };
        let (given, freed) = (check(false), check(true));
        assert!(freed.in_conflict() < given.in_conflict(), "field {k}");
        let parity = |v: &Verdict| match v {
            Verdict::Clear { parity, .. } | Verdict::Conflict { parity, .. } => Some(*parity),
            _ => None,
        };
        let mut changed = 0;
        for (a, b) in given.verdicts.iter().zip(&freed.verdicts) {
            if parity(a) != parity(b) {
                changed += 1;
                assert!(
                    matches!(a, Verdict::Conflict { .. }),
                    "field {k}: a clear FPU changed parity"
                );
            }
        }
        eprintln!(
            "field {k}: {} in conflict with the file's parities, {} after changing {changed}",
            given.in_conflict(),
            freed.in_conflict()
        );
        assert!(changed > 0);
    }
}

/// Zone (i) read as one zone (fibre holder ∪ metrology area) against every piece at its
/// own level: the union can only add overlaps, and on the real fields — prepared by the
/// MOONS conflict-checking software — it adds only a few (printed for the issue notes).
#[test]
fn zone_i_as_one_zone_on_the_real_fields() {
    use focal_plane::zones::HeadReading;
    let m = real();
    let pieces = ZoneSet::read_as(&m.layout.params, HeadReading::Pieces).unwrap();
    for k in 1..=9 {
        let set = TargetSet::read(&data(&format!("fields/field_{k}.txt")), &m.layout).unwrap();
        let check = |zones: &ZoneSet| {
            conflict::check(
                &m.layout,
                zones,
                &m.neighbours,
                &set,
                CheckOptions::default(),
            )
        };
        let (union, apart) = (check(&m.zones), check(&pieces));
        let head_pairs = union
            .pairs
            .iter()
            .filter(|p| p.zones.0 != p.zones.1)
            .count();
        eprintln!(
            "field {k}: zone (i) as one zone: {} FPUs in conflict ({} pairs, {head_pairs} of them fibre holder against metrology area); pieces apart: {} FPUs ({} pairs)",
            union.in_conflict(),
            union.pairs.len(),
            apart.in_conflict(),
            apart.pairs.len()
        );
        assert!(union.in_conflict() >= apart.in_conflict(), "field {k}");
        for p in &apart.pairs {
            assert!(
                union.pairs.iter().any(|q| (q.a, q.b) == (p.a, p.b)),
                "field {k}: pair {}-{} overlaps apart but not as one zone",
                p.a,
                p.b
            );
        }
        assert!(
            union.in_conflict() * 25 <= set.targets.len(),
            "field {k}: {} in conflict as one zone",
            union.in_conflict()
        );
    }
}
