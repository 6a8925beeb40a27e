//! The real MOONS layout and test-case configurations (read from ../shared, never copied),
//! and the generated default grid.

use std::path::PathBuf;

use focal_plane::canmap::{CanAddress, MAX_FPUS};
use focal_plane::kinematics::{self, ArmAngles, Arms, Parity};
use focal_plane::layout::Layout;
use focal_plane::neighbours::Neighbours;
use focal_plane::paf::Paf;
use focal_plane::{Point, grid, voltage};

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

fn real_layout() -> Layout {
    Layout::read(&data("layout/mpmcfgINSfps_2016_07_25.cfg")).unwrap()
}

#[test]
fn the_2016_layout_has_its_known_facts() {
    let layout = real_layout();
    assert_eq!(layout.units.len(), 1051);
    assert_eq!(layout.units.first().unwrap().id, 2);
    assert_eq!(layout.units.last().unwrap().id, 1069);
    let p = &layout.params;
    assert_eq!(
        (p.length1, p.length2, p.width1, p.width2),
        (8.0, 17.0, 8.0, 4.0)
    );
    assert_eq!(p.alpha_limits, (-180.0, 180.0));
    assert_eq!(p.beta_limits, (-180.0, 150.0));
    assert_eq!(p.all["TB3"], 8.25);
    assert_eq!(p.all["DL"], 8.0);
    assert_eq!(p.safety, 0.5);
    assert_eq!(p.plate_scale, None);
    assert!(layout.acquisition.len() >= 15);
    for u in &layout.units {
        let d = u.fibre_default.unwrap().distance(u.centre);
        assert!(
            (d - 9.0).abs() < 1e-3,
            "unit {}: default fibre {d} mm from centre",
            u.id
        );
        assert!(u.fibre_healthy && !u.simulated);
        // LOCK "F" answers "Is positioner n locked?": none is.
        assert!(!u.locked, "unit {} reads as locked", u.id);
    }
    let n = Neighbours::of(&layout);
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for (i, near) in n.nearest.iter().enumerate() {
        for &j in near {
            let d = layout.units[i].centre.distance(layout.units[j].centre);
            lo = lo.min(d);
            hi = hi.max(d);
        }
    }
    // "24.9–25.3 mm" to one decimal.
    assert_eq!(
        ((lo * 10.0).round(), (hi * 10.0).round()),
        (249.0, 253.0),
        "{lo}..{hi} mm"
    );
    assert!(n.reach.iter().all(|r| r.len() <= 18));
    assert_eq!(n.reach.iter().map(Vec::len).max(), Some(18));
}

#[test]
fn default_fibre_positions_fix_the_alpha_zero_direction() {
    let layout = real_layout();
    for u in &layout.units {
        let arms = Arms::new(&layout.params, u.centre, u.orientation);
        let f = arms.fibre(ArmAngles {
            alpha: 0.0,
            beta: 0.0,
        });
        assert!(f.distance(u.fibre_default.unwrap()) < 1e-3, "unit {}", u.id);
    }
}

#[test]
fn every_test_case_configuration_parses_with_its_own_parameters() {
    for n in [2, 3, 4, 5, 6, 19] {
        let layout = Layout::read(&data(&format!("testcases/config_{n}fp_cases.cfg"))).unwrap();
        // As many units as the family's first target file has lines (the "6 FPU" family
        // is six around a seventh).
        let case = if n == 19 { 0 } else { 1 };
        let targets =
            std::fs::read_to_string(data(&format!("testcases/targets_{n}fp_case_{case}.txt")))
                .unwrap();
        let lines = targets.lines().filter(|l| !l.trim().is_empty()).count();
        assert_eq!(layout.units.len(), lines, "config_{n}fp");
        assert!(layout.units.len() >= n);
        let p = &layout.params;
        assert_eq!(p.plate_scale, Some(1.718));
        assert_eq!(p.max_steps, Some(128));
        assert_eq!(p.width1, 4.0, "2015 files have 4 mm alpha arms");
        assert!(p.all.contains_key("W4") && !p.all.contains_key("TB3"));
        assert!(p.speed_limits.is_some());
    }
}

#[test]
fn malformed_input_names_file_line_and_keyword() {
    let e = Paf::parse("x.cfg", "INS.POS.LENGTH1 8.0;\nINS.POS.LENGTH2 17.0\n").unwrap_err();
    assert_eq!((e.file.as_str(), e.line), ("x.cfg", 2));
    assert!(e.to_string().starts_with("x.cfg:2:"), "{e}");
    let e = Paf::parse("x.cfg", "A 1;\nA 2;\n").unwrap_err();
    assert_eq!((e.line, e.keyword.as_deref()), (2, Some("A")));
    let e = Paf::parse("x.cfg", "A \"open;\n").unwrap_err();
    assert_eq!(e.line, 1);

    let real = std::fs::read_to_string(data("layout/mpmcfgINSfps_2016_07_25.cfg")).unwrap();
    let broken = real.replacen(
        "INS.POS14.RFOCAL      43.74780;",
        "INS.POS14.RFOCAL      4x.74780;",
        1,
    );
    assert_ne!(real, broken);
    let line = broken.lines().position(|l| l.contains("4x.74780")).unwrap() + 1;
    let e = Layout::from_paf(&Paf::parse("broken.cfg", &broken).unwrap()).unwrap_err();
    assert_eq!(e.keyword.as_deref(), Some("INS.POS14.RFOCAL"));
    assert_eq!(e.line, line);
    let missing = real.replacen("INS.POS.LENGTH2", "INS.POS.LENGTHX", 1);
    let e = Layout::from_paf(&Paf::parse("m.cfg", &missing).unwrap()).unwrap_err();
    assert_eq!(e.keyword.as_deref(), Some("INS.POS.LENGTH2"));
    assert!(e.to_string().contains("missing"));
}

#[test]
fn voltages_are_valid_on_the_real_and_generated_layouts() {
    for layout in [real_layout(), grid::moons_like()] {
        let n = Neighbours::of(&layout);
        let v = voltage::assign(&layout, &n).unwrap_or_else(|e| panic!("{}: {e:?}", layout.source));
        assert!(v.iter().all(|&c| c < 7));
        // The check is not vacuous: a single change breaks it.
        let mut bad = v.clone();
        let i = (0..bad.len()).find(|&i| n.nearest[i].len() == 6).unwrap();
        bad[i] = bad[n.nearest[i][0]];
        assert!(voltage::verify(&layout, &n, &bad).is_err());
    }
}

#[test]
fn generated_grid_is_moons_like() {
    let g = grid::moons_like();
    assert!(
        (950..=1100).contains(&g.units.len()),
        "{} FPUs",
        g.units.len()
    );
    assert_eq!(g.acquisition.len(), 7);
    let n = Neighbours::of(&g);
    for (i, near) in n.nearest.iter().enumerate() {
        for &j in near {
            assert!((g.units[i].centre.distance(g.units[j].centre) - 25.0).abs() < 1e-9);
        }
    }
    assert!(CanAddress::gateways_for(g.units.len()) <= 3);
}

#[test]
fn can_mapping_follows_the_driver_formula() {
    assert_eq!(
        CanAddress::of(0),
        Some(CanAddress {
            gateway: 0,
            bus: 0,
            can_id: 1
        })
    );
    assert_eq!(
        CanAddress::of(75),
        Some(CanAddress {
            gateway: 0,
            bus: 0,
            can_id: 76
        })
    );
    assert_eq!(
        CanAddress::of(76),
        Some(CanAddress {
            gateway: 0,
            bus: 1,
            can_id: 1
        })
    );
    assert_eq!(
        CanAddress::of(380),
        Some(CanAddress {
            gateway: 1,
            bus: 0,
            can_id: 1
        })
    );
    assert_eq!(
        CanAddress::of(1139),
        Some(CanAddress {
            gateway: 2,
            bus: 4,
            can_id: 76
        })
    );
    assert_eq!(CanAddress::of(MAX_FPUS), None);
    for fpu in 0..MAX_FPUS {
        assert_eq!(CanAddress::of(fpu).unwrap().fpu(), Some(fpu));
    }
    assert_eq!(
        CanAddress {
            gateway: 0,
            bus: 0,
            can_id: 0
        }
        .fpu(),
        None
    );
    assert_eq!(CanAddress::gateways_for(1051), 3);
}

#[test]
fn steps_and_degrees_use_the_gear_ratios() {
    assert!((kinematics::ALPHA_STEPS_PER_DEGREE - 113.898646).abs() < 1e-6);
    assert!((kinematics::BETA_STEPS_PER_DEGREE - 84.314582).abs() < 1e-6);
    assert_eq!(kinematics::alpha_deg(0), -180.0);
    assert_eq!(kinematics::alpha_steps(-180.0), 0);
    assert_eq!(kinematics::beta_steps(kinematics::beta_deg(-421)), -421);
    assert!(
        (kinematics::beta_deg(-421) + 5.0).abs() < 0.01,
        "−421 steps ≈ −5°"
    );
}

#[test]
fn safe_means_beta_within_20_degrees() {
    assert!(kinematics::is_safe(ArmAngles {
        alpha: 100.0,
        beta: -20.0
    }));
    assert!(!kinematics::is_safe(ArmAngles {
        alpha: 100.0,
        beta: 20.5
    }));
    let arms = Arms::new(&grid::published_params(), Point::new(0.0, 0.0), 0.0);
    let f = arms.fibre(ArmAngles {
        alpha: 10.0,
        beta: 0.0,
    });
    assert!((f.norm() - 9.0).abs() < 1e-12, "folded at beta 0");
    let f = arms.fibre(ArmAngles {
        alpha: 10.0,
        beta: 180.0 - 1e-9,
    });
    assert!((f.norm() - 25.0).abs() < 1e-6, "stretched at beta ±180");
    // SAFE implies the local patrol area; the area reaches further (|β| ≈ 43.7°).
    for beta in [-20.0, -5.0, 0.0, 12.0, 20.0] {
        assert!(arms.in_local_patrol_area(ArmAngles { alpha: 33.0, beta }));
    }
    assert!(arms.in_local_patrol_area(ArmAngles {
        alpha: 0.0,
        beta: 43.0
    }));
    assert!(!arms.in_local_patrol_area(ArmAngles {
        alpha: 0.0,
        beta: 45.0
    }));
    assert!(arms.inverse(Point::new(30.0, 0.0), Parity::Left).is_none());
    assert!(arms.inverse(Point::new(5.0, 0.0), Parity::Left).is_none());
}

/// Zone sizes are checked when the layout is read: a degenerate, absurd or negative size is
/// named by file, line and keyword (issue 13: these panicked in the zone builder, or
/// planned for a minute before failing).
#[test]
fn zone_sizes_out_of_bounds_name_file_line_and_keyword() {
    let real = std::fs::read_to_string(data("layout/mpmcfgINSfps_2016_07_25.cfg")).unwrap();
    for (key, bad) in [
        ("INS.POS.WIDTH2", "0.000"),
        ("INS.POS.LENGTH2", "1e20"),
        ("INS.POS.SAFETY", "-10"),
        ("INS.POS.B1", "500"),
        ("INS.POS.TB2", "0"),
        ("INS.POS.HIGH1", "1e9"),
        ("INS.POS.LENGTH1", "1e-12"),
        ("INS.POS.TW1", "1e-9"),
    ] {
        let line = real
            .lines()
            .position(|l| l.starts_with(&format!("{key} ")))
            .unwrap();
        let text: Vec<String> = real
            .lines()
            .enumerate()
            .map(|(i, l)| {
                if i == line {
                    format!("{key} {bad};")
                } else {
                    l.to_string()
                }
            })
            .collect();
        let paf = Paf::parse("bad.cfg", &text.join("\n")).unwrap();
        let e = Layout::from_paf(&paf).unwrap_err();
        assert_eq!(e.keyword.as_deref(), Some(key), "{key} {bad}: {e}");
        assert_eq!(e.line, line + 1, "{key} {bad}: {e}");
        assert!(e.to_string().starts_with("bad.cfg:"), "{e}");
    }
}

/// The optional pieces of the 2015 files may be absent (0) but not sub-micron: a 1e-12 mm
/// snag triangle was a degenerate polygon.
#[test]
fn optional_zone_pieces_are_absent_or_sized() {
    let file = data("testcases/config_2fp_cases.cfg");
    let real = std::fs::read_to_string(&file).unwrap();
    let with = |key: &str, v: &str| -> String {
        real.lines()
            .map(|l| {
                if l.starts_with(&format!("{key} ")) {
                    format!("{key} {v};")
                } else {
                    l.to_string()
                }
            })
            .collect::<Vec<_>>()
            .join("\n")
    };
    let read = |text: String| Layout::from_paf(&Paf::parse("t.cfg", &text).unwrap());
    let layout = read(with("INS.POS.W3", "0")).unwrap();
    focal_plane::zones::ZoneSet::from_params(&layout.params).unwrap();
    let e = read(with("INS.POS.W3", "1e-12")).unwrap_err();
    assert_eq!(e.keyword.as_deref(), Some("INS.POS.W3"), "{e}");
    let e = read(with("INS.POS.B2", "-1")).unwrap_err();
    assert_eq!(e.keyword.as_deref(), Some("INS.POS.B2"), "{e}");
}
