//! The report's pictures tell the one real failure apart: on the default field an FPU
//! that stopped short of its target is drawn in a colour of its own, not in the colour
//! of the FPUs whose targets the conflict check dropped, and `paths.svg` does not draw it
//! like an FPU with no target, and rings it in both; the FPUs' labels stand on top, not
//! under the arms, beside their centre clear of their own arms.

use std::collections::HashMap;

use fps_app::setup::{Instrument, Planner};

/// The fill colour of every `.kN` class, from the picture's style sheet.
fn classes(svg: &str) -> HashMap<String, String> {
    let style = svg
        .split("<style>")
        .nth(1)
        .and_then(|s| s.split("</style>").next())
        .expect("a style sheet");
    let mut out = HashMap::new();
    for rule in style.split('}') {
        // ".k3 .za,.k3 .zb,.k3 .zp{fill:#e0102a;stroke:#e0102a"
        let Some((selector, body)) = rule.split_once('{') else {
            continue;
        };
        let Some(k) = selector.strip_prefix('.').and_then(|s| s.split(' ').next()) else {
            continue;
        };
        if !selector.contains(" .za") {
            continue;
        }
        if let Some(fill) = body
            .split(';')
            .find_map(|d| d.strip_prefix("fill:"))
            .map(str::to_string)
        {
            out.insert(k.to_string(), fill);
        }
    }
    out
}

/// The colour of each FPU group, by its hover text ("FPU 358 (driver 357): stopped
/// short: …").
fn fpu_colours(svg: &str) -> Vec<(String, String)> {
    let fills = classes(svg);
    svg.split(r#"<g class=""#)
        .skip(1)
        .filter_map(|g| {
            let class = g.split('"').next()?;
            let title = g.split("<title>").nth(1)?.split("</title>").next()?;
            let fill = fills.get(class)?;
            title
                .starts_with("FPU ")
                .then(|| (title.to_string(), fill.clone()))
        })
        .collect()
}

fn colour_of<'a>(fpus: &'a [(String, String)], why: &str) -> Vec<&'a str> {
    let mut c: Vec<&str> = fpus
        .iter()
        .filter(|(t, _)| t.contains(why))
        .map(|(_, c)| c.as_str())
        .collect();
    c.sort();
    c.dedup();
    c
}

#[test]
fn stopped_short_and_dropped_in_conflict_have_colours_of_their_own() {
    let inst = Instrument::load(None).unwrap();
    let set = inst.targets(None, 5.0, 1).unwrap();
    let problem = inst.problem(&set);
    let plan = inst.plan(&problem, Planner::Scrooge, 1).unwrap();
    let focal = fps_app::report::focal_plane_svg(&inst, &problem, &plan, "focal plane");
    let paths = fps_app::report::paths_svg(&inst, &problem, &plan, "paths");

    let fpus = fpu_colours(&focal);
    assert_eq!(fpus.len(), inst.layout.units.len(), "one group per FPU");
    let short = colour_of(&fpus, "): stopped short");
    let conflict = colour_of(&fpus, "): conflict with");
    let none = colour_of(&fpus, "): no target");
    assert!(
        !short.is_empty() && !conflict.is_empty(),
        "the default field has both kinds (the test needs them): {short:?} {conflict:?}"
    );
    assert_eq!(short.len(), 1, "one colour for stopped short: {short:?}");
    assert_eq!(conflict.len(), 1, "one colour for conflict: {conflict:?}");
    assert_ne!(short, conflict, "stopped short and conflict look alike");
    assert_ne!(short, none, "stopped short and no target look alike");
    for meaning in [
        "FPU: stopped short of its target</text>",
        "FPU: target dropped in conflict</text>",
    ] {
        assert!(focal.contains(meaning), "{meaning} not in the legend");
    }

    // paths.svg draws FPUs at their start in grey, but not one that stopped short.
    let at_start = fpu_colours(&paths);
    let short = colour_of(&at_start, "): stopped short");
    let none = colour_of(&at_start, "): no target");
    assert_eq!(short.len(), 1, "{short:?}");
    assert_ne!(
        short, none,
        "paths.svg draws a stopped-short FPU like one with no target"
    );
    assert!(paths.contains("FPU that stopped short (at its start)</text>"));

    // Labels come after every FPU group (over the arms) and have a halo.
    for svg in [&focal, &paths] {
        let last_group = svg.rfind("<title>FPU ").unwrap();
        let first_label = svg.find(r#"<text class="l""#).unwrap();
        assert!(first_label > last_group, "labels under later FPUs' arms");
        assert!(
            svg.contains("paint-order:stroke;stroke:#fff"),
            "labels without a halo"
        );
    }
}

/// Numbers of an SVG attribute: `name="…"` in `s`.
fn attr<'a>(s: &'a str, name: &str) -> Option<&'a str> {
    s.split(&format!(r#" {name}=""#)).nth(1)?.split('"').next()
}

/// Each FPU's arms as drawn (the polyline centre – elbow – fibre of its group, SVG
/// coordinates), in drawing order.
fn arms(svg: &str) -> Vec<[(f64, f64); 3]> {
    svg.split(r#"<polyline class="a""#)
        .skip(1)
        .map(|p| {
            let pts: Vec<(f64, f64)> = attr(p, "points")
                .unwrap()
                .split(' ')
                .map(|xy| {
                    let (x, y) = xy.split_once(',').unwrap();
                    (x.parse().unwrap(), y.parse().unwrap())
                })
                .collect();
            [pts[0], pts[1], pts[2]]
        })
        .collect()
}

/// Each FPU's label: where its text is centred (SVG coordinates) and the text, in
/// drawing order.
fn labels(svg: &str) -> Vec<((f64, f64), String)> {
    svg.split(r#"<text class="l""#)
        .skip(1)
        .map(|t| {
            let x: f64 = attr(t, "x").unwrap().parse().unwrap();
            let y: f64 = attr(t, "y").unwrap().parse().unwrap();
            let text = t.split('>').nth(1).unwrap().split('<').next().unwrap();
            // (The baseline is written 0.9 mm below the centre the label was placed at.)
            ((x, y - 0.9), text.to_string())
        })
        .collect()
}

#[test]
fn fpu_labels_stand_beside_their_centre_clear_of_their_own_arms() {
    let inst = Instrument::load(None).unwrap();
    let set = inst.targets(None, 5.0, 1).unwrap();
    let problem = inst.problem(&set);
    let plan = inst.plan(&problem, Planner::Scrooge, 1).unwrap();
    let focal = fps_app::report::focal_plane_svg(&inst, &problem, &plan, "focal plane");
    let arms = arms(&focal);
    let labels = labels(&focal);
    assert_eq!(arms.len(), inst.layout.units.len());
    assert_eq!(labels.len(), arms.len(), "one label per FPU");
    // The label's box: 2.5 mm type, digits about 0.56 em wide, centred on its point; the
    // arms' lines are 0.2 mm wide.
    const SIZE: f64 = 2.5;
    let mut nearest = f64::INFINITY;
    for (i, (&[c, e, f], ((x, y), text))) in arms.iter().zip(&labels).enumerate() {
        assert_eq!(
            text,
            &inst.layout.units[i].id.to_string(),
            "labels in FPU order"
        );
        let half_w = 0.56 * SIZE * text.chars().count() as f64 / 2.0 + 0.1;
        let half_h = 0.36 * SIZE + 0.1;
        let from_centre = ((x - c.0).powi(2) + (y - c.1).powi(2)).sqrt();
        assert!(
            (from_centre - 3.5).abs() < 0.05,
            "FPU {text}: label {from_centre:.2} mm from its centre"
        );
        // Every point of both arms lies outside the label's box.
        for (a, b) in [(c, e), (e, f)] {
            for k in 0..=200 {
                let t = k as f64 / 200.0;
                let (px, py) = (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
                let (dx, dy) = ((px - x).abs() - half_w, (py - y).abs() - half_h);
                assert!(
                    dx > 0.0 || dy > 0.0,
                    "FPU {text}: its arm crosses its label at ({px:.2}, {py:.2})"
                );
                nearest = nearest.min(dx.max(dy));
            }
        }
    }
    assert!(nearest > 0.0, "{nearest}");
}

#[test]
fn an_fpu_that_stopped_short_is_ringed_in_both_pictures() {
    let inst = Instrument::load(None).unwrap();
    let set = inst.targets(None, 5.0, 1).unwrap();
    let problem = inst.problem(&set);
    let plan = inst.plan(&problem, Planner::Scrooge, 1).unwrap();
    let short: Vec<u32> = (0..inst.layout.units.len())
        .filter(|&i| fps_app::report::Shown::of(&plan, i) == fps_app::report::Shown::StoppedShort)
        .map(|i| inst.layout.units[i].id)
        .collect();
    assert!(
        !short.is_empty(),
        "the default field has an FPU that stops short"
    );
    for svg in [
        fps_app::report::focal_plane_svg(&inst, &problem, &plan, "focal plane"),
        fps_app::report::paths_svg(&inst, &problem, &plan, "paths"),
    ] {
        for id in &short {
            let tip = format!("<title>ring: FPU {id} stopped short of its target</title>");
            assert_eq!(svg.matches(&tip).count(), 1, "FPU {id} not ringed");
        }
        assert_eq!(
            svg.matches("<title>ring: FPU ").count(),
            short.len(),
            "only FPUs that stopped short are ringed"
        );
        assert!(svg.contains(&format!("{}</text>", fps_app::report::RING_MEANING)));
        // Each ring is a path in the stopped-short colour.
        let red = fps_app::report::Shown::StoppedShort.colour();
        let mut rings = 0;
        for (before, _) in svg.match_indices("<title>ring: FPU ") {
            let path = &svg[svg[..before].rfind("<path ").unwrap()..before];
            let class = attr(path, "class").unwrap();
            assert!(
                svg.contains(&format!(".{class}{{stroke:{red}}}")),
                "ring {path} not in {red}"
            );
            rings += 1;
        }
        assert_eq!(rings, short.len());
    }
}
