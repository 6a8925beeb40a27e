//! The assignment benchmark of issue 32: catalogues of 1×, 2× and 4× as many objects as
//! FPUs (uniform and clustered, seeded), STARE and XSWITCH at 10″ and 30″, and the nine
//! real fields' targets used as a catalogue (their FPU ties dropped); for each, three
//! assignments side by side — tie to a random FPU (on the real fields: the files' own
//! ties), priority-greedy with the conflict check, and `fps_app::assign` — each planned
//! with Scrooge and verified. Prints one Markdown table.
//!
//! `cargo run -p fps-app --release --example assign_bench [-- FILTER…]`: rows whose
//! catalogue name contains any FILTER (e.g. `uniform-2x`, `real`); the real fields are read
//! from `../shared/data/moons` next to the workspace. With `ASSIGN_BENCH_REPORTS` set,
//! each `fps assign` report goes to stderr.

use std::path::PathBuf;
use std::time::Instant;

use focal_plane::targets::TargetSet;
use fps_app::assign::{self, Mode, Options, baseline, catalogue, projection::Offset, synthetic};
use planner::check::pathfile::Outcome;
use planner::instrument::{Instrument, Planner};

/// The margin `fps plan` and `fps assign` plan with (µm).
const MARGIN_UM: f64 = 100.0;
const SEED: u64 = 1;

struct Line {
    on: usize,
    pairs: usize,
    top: usize,
    assign_s: f64,
    plan_s: f64,
}

/// Plans a target set and counts what ended on target.
fn evaluate(inst: &Instrument, set: &TargetSet, top_priority: u32, assign_s: f64) -> Line {
    let t = Instant::now();
    let problem = inst.problem(set);
    let reached: Vec<bool> = match inst.plan(&problem, Planner::Scrooge, SEED) {
        Ok(p) => p
            .results
            .iter()
            .map(|r| r.outcome == Outcome::Reached)
            .collect(),
        Err(_) => vec![false; inst.layout.units.len()],
    };
    let plan_s = t.elapsed().as_secs_f64();
    let at = |fpu: u32| inst.layout.index_of(fpu).is_some_and(|i| reached[i]);
    let mut pairs: std::collections::BTreeMap<u32, (usize, usize, u32)> = Default::default();
    let mut top = 0;
    for t in &set.targets {
        match t.pair {
            Some(p) => {
                let e = pairs.entry(p).or_insert((0, 0, t.priority));
                e.0 += 1;
                e.1 += usize::from(at(t.fpu));
            }
            None => top += usize::from(t.priority == top_priority && at(t.fpu)),
        }
    }
    let complete: Vec<_> = pairs.values().filter(|v| v.0 == 2 && v.1 == 2).collect();
    top += complete.iter().filter(|v| v.2 == top_priority).count();
    Line {
        on: reached.iter().filter(|&&r| r).count(),
        pairs: complete.len(),
        top,
        assign_s,
        plan_s,
    }
}

fn row(
    name: &str,
    mode: &str,
    who: &str,
    l: &Line,
    in_reach: usize,
    top_reachable: usize,
    xswitch: bool,
) {
    let pct = |a: usize, b: usize| {
        if b == 0 {
            0.0
        } else {
            100.0 * a as f64 / b as f64
        }
    };
    let pairs = if xswitch {
        format!("{} ({:.1} %)", l.pairs, pct(2 * l.pairs, in_reach))
    } else {
        "–".into()
    };
    println!(
        "| {name} | {mode} | {who} | {} ({:.1} %) | {pairs} | {}/{} ({:.1} %) | {:.2} | {:.2} |",
        l.on,
        pct(l.on, in_reach),
        l.top,
        top_reachable,
        pct(l.top, top_reachable),
        l.assign_s,
        l.plan_s
    );
}

/// The three rows of one catalogue; `own` is the real field's own target set.
fn compare(
    inst: &Instrument,
    name: &str,
    objects: &[catalogue::Object],
    mode: Mode,
    own: Option<&TargetSet>,
) {
    let options = Options {
        seed: SEED,
        ..Options::new(mode)
    };
    let (mode_name, xswitch) = match mode {
        Mode::Stare => ("STARE".to_string(), false),
        Mode::Xswitch(o) => (format!("XSWITCH {}″", o.arcsec), true),
    };
    let t = Instant::now();
    let ours = assign::assign(inst, objects, &options).expect("catalogue assigns");
    let total = t.elapsed().as_secs_f64();
    let r = &ours.report;
    if std::env::var_os("ASSIGN_BENCH_REPORTS").is_some() {
        eprintln!("{name} {mode:?}\n{r}\n");
    }
    let top_p = r.classes.first().map_or(1, |c| c.priority);
    let top_reachable = r.classes.first().map_or(0, |c| c.reachable);
    let ours_line = Line {
        on: r.on_science + r.on_sky,
        pairs: r.pairs_complete,
        top: r.classes.first().map_or(0, |c| c.on_target),
        assign_s: r.assign_time.as_secs_f64(),
        plan_s: total - r.assign_time.as_secs_f64(),
    };
    let t = Instant::now();
    let (who, set) = match own {
        Some(s) => ("the file's own ties", s.clone()),
        None => (
            "tie to a random FPU",
            baseline::random_ties(inst, objects, &options).expect("baseline"),
        ),
    };
    let l = evaluate(inst, &set, top_p, t.elapsed().as_secs_f64());
    row(
        name,
        &mode_name,
        who,
        &l,
        r.fpus_in_reach,
        top_reachable,
        xswitch,
    );
    let t = Instant::now();
    let set = baseline::priority_greedy(inst, objects, &options).expect("baseline");
    let l = evaluate(inst, &set, top_p, t.elapsed().as_secs_f64());
    row(
        name,
        &mode_name,
        "priority-greedy + conflict check",
        &l,
        r.fpus_in_reach,
        top_reachable,
        xswitch,
    );
    row(
        name,
        &mode_name,
        &format!("fps assign ({} rounds)", r.rounds.0),
        &ours_line,
        r.fpus_in_reach,
        top_reachable,
        xswitch,
    );
}

fn main() {
    let filters: Vec<String> = std::env::args().skip(1).collect();
    let wanted =
        |name: &str| filters.is_empty() || filters.iter().any(|f| name.contains(f.as_str()));
    println!(
        "| catalogue | mode | assignment | FPUs on target (% of FPUs with an object in reach) | complete pairs (% FPUs in them) | top priority on target / in reach | assign s | plan + verify s |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- |");
    let inst = Instrument::load(None)
        .and_then(|i| i.with_margin(MARGIN_UM / 1000.0))
        .expect("the generated grid");
    let n = inst.layout.units.len();
    for k in [1, 2, 4] {
        for (kind, make) in [
            (
                "uniform",
                synthetic::uniform as fn(&Instrument, usize, u64) -> Vec<_>,
            ),
            ("clustered", synthetic::clustered),
        ] {
            let name = format!("{kind}-{k}x");
            if !wanted(&name) {
                continue;
            }
            let objects = make(&inst, k * n, SEED + k as u64);
            for mode in [
                Mode::Stare,
                Mode::Xswitch(Offset {
                    arcsec: 10.0,
                    pa_deg: 0.0,
                }),
                Mode::Xswitch(Offset {
                    arcsec: 30.0,
                    pa_deg: 0.0,
                }),
            ] {
                compare(&inst, &name, &objects, mode, None);
            }
        }
    }
    let data = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/moons");
    let real = Instrument::load(Some(&data.join("layout/mpmcfgINSfps_2016_07_25.cfg")))
        .and_then(|i| i.with_margin(MARGIN_UM / 1000.0));
    let Ok(real) = real else {
        eprintln!(
            "real layout not found under {}: real fields skipped",
            data.display()
        );
        return;
    };
    for f in 1..=9 {
        let name = format!("real field {f}");
        if !wanted(&name) {
            continue;
        }
        let path = data.join(format!("fields/field_{f}.txt"));
        let own = TargetSet::read(&path, &real.layout).expect("real field");
        let objects: Vec<catalogue::Object> = own
            .targets
            .iter()
            .map(|t| catalogue::Object {
                id: format!("{}", t.fpu),
                position: catalogue::Position::Plate {
                    x_mm: t.x_mm,
                    y_mm: t.y_mm,
                },
                priority: t.priority.max(1),
                kind: catalogue::Kind::Science,
                line: 0,
            })
            .collect();
        compare(&real, &name, &objects, Mode::Stare, Some(&own));
    }
}
