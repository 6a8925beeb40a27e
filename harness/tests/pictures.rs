//! The report's pictures tell the one real failure apart: on the default field an FPU
//! that stopped short of its target is drawn in a colour of its own, not in the colour
//! of the FPUs whose targets the conflict check dropped, and `paths.svg` does not draw it
//! like an FPU with no target; the FPUs' labels stand on top, not under the arms.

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
