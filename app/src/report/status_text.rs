//! `fps status` for a person: how many FPUs are in which state, the FPS states of seed
//! Table 2, and the FPUs that need attention with why (FPUs by layout id, driver id in
//! brackets); every position only when asked for. `--json` prints [`crate::session::ops::Status`].

use std::collections::BTreeMap;
use std::fmt::Write;

use focal_plane::kinematics;
use focal_plane::layout::Layout;
use planner::check::verify::angles_of;

use crate::session::ops::Status;

const SILENT: &str = "does not answer";
const FIXED: &str = "locked or broken: a fixed obstacle";

/// Why each FPU needs attention (driver id → reasons), from what start found and where
/// the FPUs are.
pub fn attention(s: &Status) -> BTreeMap<usize, Vec<&'static str>> {
    let mut why: BTreeMap<usize, Vec<&'static str>> = BTreeMap::new();
    let st = &s.start;
    let mut add = |list: &[usize], reason: &'static str| {
        for &f in list {
            why.entry(f).or_default().push(reason);
        }
    };
    add(&st.silent, SILENT);
    add(&st.new, "new to the database: UNKNOWN until measured");
    let outside: Vec<usize> = st
        .mismatched
        .iter()
        .copied()
        .filter(|f| !st.restarted.contains(f))
        .collect();
    add(
        &outside,
        "counts contradict the database: UNKNOWN until measured",
    );
    add(
        &st.restarted,
        "counters restarted inside a move's envelope: UNKNOWN until measured",
    );
    add(&st.were_moving, "was still moving at start");
    add(&st.interrupted_moves, "its last move was interrupted");
    add(
        &st.interrupted_uploads,
        "an interrupted upload was discarded",
    );
    add(&st.fixed, FIXED);
    add(
        &s.held,
        "held still beside a silent FPU whose place is not known, until metrology places it",
    );
    let unknown: Vec<usize> = s
        .unknown
        .iter()
        .copied()
        .filter(|f| !st.new.contains(f) && !st.mismatched.contains(f))
        .collect();
    add(&unknown, "position UNKNOWN");
    let collided: Vec<usize> = (0..s.states.len())
        .filter(|&f| s.states[f] == "OBSTACLE_ERROR")
        .collect();
    add(&collided, "collided or breached its alpha limit");
    let aborted: Vec<usize> = (0..s.states.len())
        .filter(|&f| s.states[f] == "ABORTED")
        .collect();
    add(&aborted, "movement aborted");
    let unsafe_: Vec<usize> = (0..s.positions.len())
        .filter(|&f| !kinematics::is_safe(angles_of(s.positions[f])))
        .collect();
    add(&unsafe_, "outside its local patrol area (UNSAFE)");
    why
}

/// How many FPUs can move, and the flags over them when they differ from the grid's:
/// "18 of 20 FPUs can move (the others are obstacles): INITIALISED, KNOWN, …".
fn movers_line(s: &Status) -> String {
    let f = &s.fps;
    if f.movable == 0 {
        return format!("0 of {} FPUs can move", f.fpus);
    }
    if f.movable == f.fpus {
        return format!("all {} FPUs can move", f.fpus);
    }
    let m = f.movers;
    let movers = controller::fps::FpsStatus {
        initialised: m.initialised,
        known: m.known,
        safe: m.safe,
        can_calibrate: m.can_calibrate,
        can_reverse: m.can_reverse,
        ..*f
    };
    format!(
        "{} of {} FPUs can move, the others are obstacles; over the {}: {}",
        f.movable,
        f.fpus,
        f.movable,
        crate::report::words::fps_states(&movers)
    )
}

/// At most this many FPUs are listed under "needing attention"; the rest are counted.
const LISTED: usize = 40;

/// The table.
pub fn table(layout: &Layout, s: &Status, positions: bool) -> String {
    let mut out = String::new();
    let id = |f: usize| crate::report::ids::layout_id(layout, f);
    let _ = writeln!(out, "{} FPUs ({})", s.start.fpus, layout.source);
    let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
    for st in &s.states {
        *counts.entry(st.as_str()).or_default() += 1;
    }
    let _ = writeln!(out, "  {:<16} {:>5}", "state", "FPUs");
    for (st, n) in &counts {
        let _ = writeln!(out, "  {st:<16} {n:>5}");
    }
    let _ = writeln!(out, "FPS: {}", crate::report::words::fps_states(&s.fps));
    let _ = writeln!(out, "{}", movers_line(s));
    let why = attention(s);
    if why.is_empty() {
        let _ = writeln!(out, "needing attention: none");
    } else {
        let _ = writeln!(out, "needing attention: {} FPUs", why.len());
        for (f, reasons) in why.iter().take(LISTED) {
            let _ = writeln!(
                out,
                "  FPU {:>4} (driver {:>4}): {}",
                id(*f),
                f,
                reasons.join("; ")
            );
        }
        if why.len() > LISTED {
            let _ = writeln!(
                out,
                "  … and {} more (--json lists all)",
                why.len() - LISTED
            );
        }
        let fixed_only = why.values().flatten().all(|r| *r == FIXED);
        let silent = s.start.silent.len();
        let answering = s.start.fpus - silent;
        let strangers;
        let way = if !s.not_gateways.is_empty() {
            strangers = format!(
                "{}: not a gateway (it does not speak the EtherCAN gateway protocol); check --gateways (`fps sim` prints its gateways' addresses)",
                s.not_gateways.join("; ")
            );
            &strangers
        } else if silent == s.start.fpus {
            "no FPU answers: check the gateways' power and that the addresses are the grid's gateways (`fps sim` prints them)"
        } else if silent > 0 {
            &format!(
                "the gateways answer for {answering} of the layout's {} FPUs: if the grid is that small, give `--fpus {answering}`; otherwise the {silent} silent FPUs need their power back, then `fps recover --gateways … --db … --metrology HOST:PORT`",
                s.start.fpus
            )
        } else if !s.unknown.is_empty() {
            crate::session::way_out::MEASURE
        } else if fixed_only {
            "none needed: fixed obstacles are planned around (`fps fpu --gateways … --fpu N unlock` returns a locked FPU to service)"
        } else {
            "`fps recover --gateways … --db …` (silent and locked FPUs stay fixed obstacles)"
        };
        let _ = writeln!(out, "way out: {way}");
    }
    let _ = writeln!(out, "{}", tables_line(layout, s));
    if positions {
        let _ = writeln!(
            out,
            "  {:>4} {:>6} {:>8} {:>8} {:>8} {:>8}  state",
            "FPU", "driver", "α steps", "α °", "β steps", "β °"
        );
        for (f, p) in s.positions.iter().enumerate() {
            let _ = writeln!(
                out,
                "  {:>4} {:>6} {:>8} {:>8.2} {:>8} {:>8.2}  {}",
                id(f),
                f,
                p[0],
                kinematics::alpha_deg(p[0]),
                p[1],
                kinematics::beta_deg(p[1]),
                s.states.get(f).map_or("?", |s| s.as_str())
            );
        }
    }
    out
}

/// Which FPUs have a gearbox calibration table and how old the tables are.
fn tables_line(layout: &Layout, s: &Status) -> String {
    let have: Vec<&crate::session::ops::TableAge> = s.tables.iter().flatten().collect();
    let n = s.start.fpus;
    if have.is_empty() {
        return format!(
            "calibration tables: none of {n} FPUs (targets are turned into counts nominally; `fps observe --tables measure` measures them)"
        );
    }
    let oldest = have.iter().map(|t| t.stored_unix_s).min().unwrap_or(0);
    let newest = have.iter().map(|t| t.stored_unix_s).max().unwrap_or(0);
    let versions = (
        have.iter().map(|t| t.version).min().unwrap_or(0),
        have.iter().map(|t| t.version).max().unwrap_or(0),
    );
    let mut line = format!(
        "calibration tables: {} of {n} FPUs, versions {}–{}, the oldest stored {} ago, the newest {} ago",
        have.len(),
        versions.0,
        versions.1,
        age(s.now_unix_s.saturating_sub(oldest)),
        age(s.now_unix_s.saturating_sub(newest)),
    );
    let without: Vec<usize> = (0..s.tables.len())
        .filter(|&f| s.tables[f].is_none())
        .collect();
    if !without.is_empty() {
        let ids: Vec<String> = without
            .iter()
            .take(LISTED)
            .map(|&f| crate::report::ids::layout_id(layout, f).to_string())
            .collect();
        let more = without.len().saturating_sub(LISTED);
        line.push_str(&format!(
            "; without one: FPU {}{}",
            ids.join(", "),
            if more > 0 {
                format!(" and {more} more")
            } else {
                String::new()
            }
        ));
    }
    line
}

/// An age in the largest unit that fits (s, min, h, d).
fn age(secs: u64) -> String {
    match secs {
        0..120 => format!("{secs} s"),
        120..7200 => format!("{} min", secs / 60),
        7200..172_800 => format!("{} h", secs / 3600),
        _ => format!("{} d", secs / 86_400),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use controller::control::StartReport;
    use controller::fps::FpsStatus;

    fn status(n: usize) -> Status {
        Status {
            start: StartReport {
                fpus: n,
                silent: vec![2],
                ..StartReport::default()
            },
            fps: FpsStatus::default(),
            positions: vec![[0, 0]; n],
            states: vec!["AT_DATUM".into(); n],
            unknown: Vec::new(),
            held: vec![1],
            records: vec![None; n],
            tables: vec![None; n],
            now_unix_s: 1_000_000,
            not_gateways: Vec::new(),
        }
    }

    #[test]
    fn the_table_counts_states_names_flags_and_says_why() {
        let layout = focal_plane::grid::moons_like().central(4);
        let mut s = status(4);
        s.states[3] = "OBSTACLE_ERROR".into();
        let t = table(&layout, &s, false);
        assert!(t.contains("AT_DATUM             3"), "{t}");
        assert!(t.contains("OBSTACLE_ERROR       1"), "{t}");
        assert!(t.contains("FPS: NOT INITIALISED, UNKNOWN, UNSAFE"), "{t}");
        let id2 = layout.units[2].id;
        assert!(
            t.contains(&format!("FPU {id2:>4} (driver    2): does not answer")),
            "{t}"
        );
        assert!(t.contains("collided"), "{t}");
        let id1 = layout.units[1].id;
        assert!(
            t.contains(&format!(
                "FPU {id1:>4} (driver    1): held still beside a silent FPU"
            )),
            "{t}"
        );
        assert!(!t.contains("FpsStatus") && !t.contains("α steps"), "{t}");
        assert!(table(&layout, &s, true).contains("α steps"));
    }

    /// A grid of `n` FPUs of which only the first `answering` answer, at their datum.
    fn partly_silent(n: usize, answering: usize) -> Status {
        let silent: Vec<usize> = (answering..n).collect();
        let mut fpus = vec![controller::driver::FpuMirror::default(); n];
        let mut k = vec![controller::fps::FpuKnowledge::default(); n];
        for m in fpus.iter_mut().take(answering) {
            m.state = fpu_firmware::wire::FpuState::AtDatum;
        }
        for &f in &silent {
            k[f].fixed = true;
            k[f].unknown = true;
            k[f].silent_at_start = true;
        }
        Status {
            start: StartReport {
                fpus: n,
                silent: silent.clone(),
                ..StartReport::default()
            },
            fps: controller::fps::status(&fpus, &k),
            positions: vec![[0, 0]; n],
            states: (0..n)
                .map(|f| if f < answering { "AT_DATUM" } else { "UNKNOWN" }.into())
                .collect(),
            unknown: silent,
            held: Vec::new(),
            records: vec![None; n],
            tables: vec![None; n],
            now_unix_s: 1_000_000,
            not_gateways: Vec::new(),
        }
    }

    #[test]
    fn the_tables_line_says_which_fpus_have_one_and_how_old() {
        let layout = focal_plane::grid::moons_like().central(5);
        let mut s = status(5);
        let t = table(&layout, &s, false);
        assert!(t.contains("calibration tables: none of 5 FPUs"), "{t}");
        let age = |v: u64, ago: u64| {
            Some(crate::session::ops::TableAge {
                version: v,
                stored_unix_s: 1_000_000 - ago,
                residual_rms_deg: [0.02, 0.02],
            })
        };
        s.tables = vec![age(1, 3 * 86_400), age(2, 90), None, age(2, 4000), None];
        let t = table(&layout, &s, false);
        let ids: Vec<String> = [2, 4]
            .iter()
            .map(|&f| crate::report::ids::layout_id(&layout, f).to_string())
            .collect();
        let want = format!(
            "calibration tables: 3 of 5 FPUs, versions 1–2, the oldest stored 3 d ago, the newest 90 s ago; without one: FPU {}, {}",
            ids[0], ids[1]
        );
        assert!(t.contains(&want), "{t}\nwanted: {want}");
    }

    #[test]
    fn a_powered_off_grid_is_neither_known_nor_movable_and_says_why() {
        let layout = focal_plane::grid::moons_like().central(20);
        let t = table(&layout, &partly_silent(20, 0), false);
        assert!(
            t.contains("FPS: NOT INITIALISED, UNKNOWN, UNSAFE, cannot calibrate, cannot reverse"),
            "{t}"
        );
        assert!(t.contains("0 of 20 FPUs can move"), "{t}");
        assert!(t.contains("way out: no FPU answers"), "{t}");
        assert!(!t.contains("none needed"), "{t}");
    }

    #[test]
    fn a_port_that_is_not_a_gateway_is_named_as_such() {
        let layout = focal_plane::grid::moons_like().central(20);
        let mut s = partly_silent(20, 0);
        s.not_gateways = vec![
            "gateway 0 (127.0.0.1:8080): 96 bytes and no FPU reply, beginning `HTTP/1.0 400`"
                .into(),
        ];
        let t = table(&layout, &s, false);
        assert!(
            t.contains("way out: gateway 0 (127.0.0.1:8080): 96 bytes and no FPU reply, beginning `HTTP/1.0 400`: not a gateway"),
            "{t}"
        );
        assert!(t.contains("0 of 20 FPUs can move"), "{t}");
        assert!(!t.contains("none needed"), "{t}");
    }

    #[test]
    fn a_grid_smaller_than_the_layout_suggests_fpus() {
        let layout = focal_plane::grid::moons_like();
        let n = layout.units.len();
        let t = table(&layout, &partly_silent(n, 20), false);
        assert!(t.contains("FPS: NOT INITIALISED, UNKNOWN"), "{t}");
        assert!(t.contains(&format!("20 of {n} FPUs can move")), "{t}");
        assert!(t.contains("--fpus 20"), "{t}");
    }
}
