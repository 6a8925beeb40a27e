//! Avoidance zones and contact tests: the exact test, the fast clearance bound and the
//! swept test.

use focal_plane::contact::{self, AngleMove, Placed};
use focal_plane::kinematics::{ArmAngles, Arms, Parity};
use focal_plane::layout::Layout;
use focal_plane::zones::{ZoneKind, ZoneSet};
use focal_plane::{Point, grid};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;
use rand::{RngExt, SeedableRng};

fn zones() -> &'static ZoneSet {
    static ZONES: std::sync::OnceLock<ZoneSet> = std::sync::OnceLock::new();
    ZONES.get_or_init(|| ZoneSet::from_params(&grid::published_params()).unwrap())
}

fn arms_at(x: f64, y: f64) -> Arms {
    Arms::new(&grid::published_params(), Point::new(x, y), 0.0)
}

fn angles(alpha: f64, beta: f64) -> ArmAngles {
    ArmAngles { alpha, beta }
}

/// Zone (i), the fibre holder and metrology target area, is one zone: any of its pieces
/// meets any of a neighbour's; the beta arm, datum actuator and alpha arm meet only their
/// like (seed §2.1).
#[test]
fn zones_meet_only_the_same_zone_of_a_neighbour() {
    let head = |k: ZoneKind| {
        matches!(
            k,
            ZoneKind::Fibre | ZoneKind::Metrology | ZoneKind::FibreSnag
        )
    };
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/moons");
    let old = Layout::read(&root.join("testcases/config_2fp_cases.cfg")).unwrap();
    let z15 = ZoneSet::from_params(&old.params).unwrap();
    for zs in [zones(), &z15] {
        for (i, a) in zs.zones.iter().enumerate() {
            for (j, b) in zs.zones.iter().enumerate() {
                let like = i == j || (head(a.kind) && head(b.kind));
                assert_eq!(
                    a.levels.meets(b.levels),
                    like,
                    "{:?} / {:?}",
                    a.kind,
                    b.kind
                );
            }
        }
    }
    // The finer reading keeps every piece apart.
    let pieces = ZoneSet::read_as(
        &grid::published_params(),
        focal_plane::zones::HeadReading::Pieces,
    )
    .unwrap();
    for (i, a) in pieces.zones.iter().enumerate() {
        for (j, b) in pieces.zones.iter().enumerate() {
            assert_eq!(a.levels.meets(b.levels), i == j);
        }
    }
}

/// A fibre holder inside a neighbour's metrology area is a contact: the case the finer
/// reading missed (the independent check found such overlaps up to 0.96 mm deep in earlier
/// plans). A brute-force search over the neighbour's angles finds such configurations, and
/// the union calls every one a contact of zone (i).
#[test]
fn a_fibre_holder_in_a_neighbours_metrology_area_is_a_contact() {
    let zs = zones();
    let pieces = ZoneSet::read_as(
        &grid::published_params(),
        focal_plane::zones::HeadReading::Pieces,
    )
    .unwrap();
    let a = arms_at(0.0, 0.0);
    let b = arms_at(25.0, 0.0);
    let at = a.inverse(Point::new(16.0, 1.0), Parity::Right).unwrap();
    let pa = Placed::new(&a, at);
    let mut missed = 0;
    let mut fibre_in_metrology = false;
    for i in 0..72 {
        for j in 0..36 {
            let ab = angles(-180.0 + 5.0 * i as f64, -175.0 + 10.0 * j as f64);
            let pb = Placed::new(&b, ab);
            if contact::contact(&pieces, &pa, &pb).is_some() {
                continue;
            }
            if let Some((za, zb)) = contact::contact(zs, &pa, &pb) {
                missed += 1;
                assert!(
                    za == ZoneKind::Head && zb == ZoneKind::Head,
                    "{za:?} / {zb:?}"
                );
                // Where the pieces are: a fibre holder against a metrology area.
                let fibre_b = pb.to_world(focal_plane::zones::Frame::Beta, Point::default());
                let fibre_a = pa.to_world(focal_plane::zones::Frame::Beta, Point::default());
                fibre_in_metrology |= fibre_a.distance(fibre_b) > 5.0;
            }
        }
    }
    assert!(
        missed > 0 && fibre_in_metrology,
        "the finer reading misses fibre-holder contacts"
    );
}

#[test]
fn both_file_generations_build_zones() {
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/moons");
    let real = Layout::read(&root.join("layout/mpmcfgINSfps_2016_07_25.cfg")).unwrap();
    let z16 = ZoneSet::from_params(&real.params).unwrap();
    assert_eq!(z16.zones.len(), 6);
    let old = Layout::read(&root.join("testcases/config_2fp_cases.cfg")).unwrap();
    let z15 = ZoneSet::from_params(&old.params).unwrap();
    assert!(z15.zones.iter().any(|z| z.kind == ZoneKind::FibreSnag));
    // A parameter missing from both schemes is named.
    let mut p = real.params.clone();
    p.all.remove("DW");
    let e = ZoneSet::from_params(&p).unwrap_err();
    assert_eq!(e.keyword, "DW");
    // The fibre holder is the MINDIST circle plus the safety padding.
    let fibre = z16
        .zones
        .iter()
        .find(|z| z.kind == ZoneKind::Fibre)
        .unwrap();
    assert_eq!(fibre.radius, 2.5);
}

#[test]
fn folded_neighbours_never_touch_and_shared_targets_do() {
    let zs = zones();
    let a = arms_at(0.0, 0.0);
    let b = arms_at(25.0, 0.0);
    for alpha_a in (-180..180).step_by(15) {
        for alpha_b in (-180..180).step_by(15) {
            let pa = Placed::new(&a, angles(alpha_a as f64, 0.0));
            let pb = Placed::new(&b, angles(alpha_b as f64, 0.0));
            assert_eq!(contact::contact(zs, &pa, &pb), None);
            assert!(contact::clearance(zs, &pa, &pb) > 0.0);
        }
    }
    // Both fibres on the same point between them.
    let target = Point::new(12.5, 0.0);
    let ta = a.inverse(target, Parity::Right).unwrap();
    let tb = b.inverse(target, Parity::Left).unwrap();
    let (pa, pb) = (Placed::new(&a, ta), Placed::new(&b, tb));
    assert_eq!(
        contact::contact(zs, &pa, &pb).map(|c| c.0),
        Some(ZoneKind::Head)
    );
    assert_eq!(contact::distance(zs, &pa, &pb), 0.0);
    assert!(contact::clearance(zs, &pa, &pb) <= 0.0);
}

#[test]
fn clearance_margin_is_small() {
    let zs = zones();
    let m = contact::clearance_margin(zs);
    let mb = contact::beta_clearance_margin(zs);
    eprintln!("fast clearance margin: {m:.3} mm overall, {mb:.3} mm between beta-arm zones");
    assert!(m < 2.0, "margin {m} mm");
    assert!(mb > 0.0 && mb < 1.0, "beta margin {mb} mm");
}

fn neighbour_pair() -> impl Strategy<Value = (f64, ArmAngles, ArmAngles)> {
    (
        prop::sample::select(vec![25.0, 43.30127, 50.0]),
        -180.0f64..180.0,
        -180.0f64..150.0,
        -180.0f64..180.0,
        -180.0f64..150.0,
    )
        .prop_map(|(d, a1, b1, a2, b2)| (d, angles(a1, b1), angles(a2, b2)))
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 2000,
        rng_seed: RngSeed::Fixed(0x5EED_0003),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    /// The fast clearance never reports clearance where the exact test reports contact,
    /// never exceeds the exact distance, and underestimates it by at most the margin.
    #[test]
    fn fast_clearance_bounds_the_exact_distance((d, x, y) in neighbour_pair()) {
        let zs = zones();
        let pa = Placed::new(&arms_at(0.0, 0.0), x);
        let pb = Placed::new(&arms_at(d, 0.0), y);
        let exact = contact::distance(zs, &pa, &pb);
        let fast = contact::clearance(zs, &pa, &pb);
        let touching = contact::contact(zs, &pa, &pb).is_some();
        prop_assert_eq!(touching, exact <= 1e-9, "exact test and distance agree");
        if touching {
            prop_assert!(fast <= 0.0, "fast {fast} > 0 on contact");
        }
        prop_assert!(fast <= exact + 1e-9, "fast {fast} > exact {exact}");
        prop_assert!(exact - fast.max(0.0) <= contact::clearance_margin(zs) + 1e-9 || fast < 0.0,
            "fast {fast} too far below exact {exact}");
    }

    /// The swept test never misses a contact that dense sampling finds, and every
    /// contact it reports is real (within the contact epsilon).
    #[test]
    fn swept_test_cannot_miss_contacts((d, x0, y0) in neighbour_pair(), (_, x1, y1) in neighbour_pair()) {
        let zs = zones();
        let a = arms_at(0.0, 0.0);
        let b = arms_at(d, 0.0);
        let ma = AngleMove { from: x0, to: x1 };
        let mb = AngleMove { from: y0, to: y1 };
        let swept = contact::swept_contact(zs, &a, ma, &b, mb);
        let n = 200;
        let sampled = (0..=n).map(|k| k as f64 / n as f64).find(|&t| {
            contact::contact(zs, &Placed::new(&a, ma.at(t)), &Placed::new(&b, mb.at(t))).is_some()
        });
        if let Some(ts) = sampled {
            let t = swept.expect("swept test missed a sampled contact");
            prop_assert!(t <= ts + 1e-12, "swept {t} after sampled {ts}");
        }
        if let Some(t) = swept {
            let gap = contact::distance(zs, &Placed::new(&a, ma.at(t)), &Placed::new(&b, mb.at(t)));
            prop_assert!(gap <= contact::CONTACT_EPSILON, "gap {gap} at {t}");
        }
    }
}

/// The contact tests see zone (i) as one convex zone where its pieces' union is convex (the
/// 2016 grid's; the 2015 test cases' metrology overhang and snag zone are not, and stay
/// pieces at one level); merging changes no distance by more than the merge tolerance, and
/// only ever towards caution.
#[test]
fn merged_zone_i_agrees_with_its_pieces() {
    use focal_plane::zones::HEAD_MERGE_TOLERANCE;
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/moons");
    let old = Layout::read(&root.join("testcases/config_2fp_cases.cfg")).unwrap();
    for (params, merges) in [
        (grid::published_params(), true),
        (old.params.clone(), false),
    ] {
        let merged = ZoneSet::from_params(&params).unwrap();
        assert_eq!(
            merged.checks.iter().any(|z| z.kind == ZoneKind::Head),
            merges,
            "zone (i) merged"
        );
        let pieces = merged.exact();
        let a = Arms::new(&params, Point::new(0.0, 0.0), 0.0);
        let b = Arms::new(&params, Point::new(25.0, 0.0), 0.0);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x1234_5678);
        let mut next = || rng.random::<f64>();
        let mut near = 0;
        for _ in 0..4000 {
            let pa = Placed::new(&a, angles(-180.0 + 360.0 * next(), -180.0 + 330.0 * next()));
            let pb = Placed::new(&b, angles(-180.0 + 360.0 * next(), -180.0 + 330.0 * next()));
            let (dm, dp) = (
                contact::distance(&merged, &pa, &pb),
                contact::distance(&pieces, &pa, &pb),
            );
            assert!(dm <= dp + 1e-6, "merged {dm} > pieces {dp}");
            assert!(dm >= dp - HEAD_MERGE_TOLERANCE, "merged {dm} ≪ pieces {dp}");
            if dp > 0.0 {
                assert!(contact::clearance(&merged, &pa, &pb) <= dm + 1e-6);
            }
            if dp < 1.0 {
                near += 1;
                assert_eq!(
                    contact::contact(&merged, &pa, &pb).is_some(),
                    dm <= 0.0,
                    "contact and distance agree"
                );
            }
        }
        assert!(near > 50, "{near} configurations near contact");
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 4000,
        rng_seed: RngSeed::Fixed(0x5EED_0004),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    /// The clearance asked only whether it reaches `need` agrees with the full one below
    /// `need`, and reaches `need` only when the full one does.
    #[test]
    fn clearance_above_agrees_below_need((d, x, y) in neighbour_pair(), need in prop::sample::select(vec![1e-3, 0.1, 0.5, 2.0, 10.0])) {
        let zs = zones();
        let pa = Placed::new(&arms_at(0.0, 0.0), x);
        let pb = Placed::new(&arms_at(d, 0.0), y);
        let full = contact::clearance(zs, &pa, &pb);
        let above = contact::clearance_above(zs, &pa, &pb, need);
        if full < need {
            prop_assert!((above - full).abs() < 1e-9, "full {full}, above {above} for need {need}");
        } else {
            prop_assert!(above >= need && above <= full + 1e-9, "full {full}, above {above} for need {need}");
        }
    }
}

/// Zone sets of both layout-file generations (the 2016 layout, the 2015 test cases with
/// their fibre snag).
fn file_zone_sets() -> &'static [(ZoneSet, focal_plane::layout::PositionerParams); 2] {
    static SETS: std::sync::OnceLock<[(ZoneSet, focal_plane::layout::PositionerParams); 2]> =
        std::sync::OnceLock::new();
    SETS.get_or_init(|| {
        let root =
            std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/moons");
        [
            "layout/mpmcfgINSfps_2016_07_25.cfg",
            "testcases/config_2fp_cases.cfg",
        ]
        .map(|f| {
            let l = Layout::read(&root.join(f)).unwrap();
            (ZoneSet::from_params(&l.params).unwrap(), l.params)
        })
    })
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 3000,
        rng_seed: RngSeed::Fixed(0x5EED_0012),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    /// The planners' exact distance from the zones' own vertices agrees with parry's on
    /// both file generations' zones, and with the exact contact test.
    #[test]
    fn vertex_distance_agrees_with_parry_on_file_zones(
        set in 0usize..2,
        (d, x, y) in neighbour_pair(),
    ) {
        let (zs, params) = &file_zone_sets()[set];
        let pa = Placed::new(&Arms::new(params, Point::new(0.0, 0.0), 0.0), x);
        let pb = Placed::new(&Arms::new(params, Point::new(d, 0.0), 0.0), y);
        let (ours, parrys) = (contact::vertex_distance(zs, &pa, &pb), contact::distance(zs, &pa, &pb));
        prop_assert!((ours - parrys).abs() <= 1e-9 + 1e-7 * parrys, "{} against parry's {}", ours, parrys);
        prop_assert_eq!(ours == 0.0, contact::contact(zs, &pa, &pb).is_some());
    }
}
