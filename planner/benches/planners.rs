//! Planner benchmark: Scrooge and DNF on the nine real MOONS fields, the official test
//! cases, and generated STARE (5 and 10 per arcmin²) and XSWITCH (10″, 30″) sets; one
//! table row per set and planner (`cargo bench -p controller --bench planners`;
//! `-- --quick` for fields 1–3 and one generated set of each kind; `-- --planner dnf` or
//! `-- --planner scrooge` for one planner only; `-- --fields-only` for the nine real
//! fields alone; `-- --only TEXT` for the rows whose name contains TEXT, e.g.
//! `--only "XSWITCH 10″ seed 1"`).
//!
//! Reached % counts FPUs on target among those the conflict check left a target; pairs
//! counts XSWITCH pairs with both fibres on target among all pairs of the set, then among
//! the pairs both of whose targets the conflict check kept. Every plan
//! is independently verified; a plan that fails is printed as REJECTED with its findings.

use std::path::{Path, PathBuf};
use std::time::Instant;

use focal_plane::generate;
use focal_plane::layout::Layout;
use focal_plane::targets::TargetSet;
use planner::instrument::Instrument;
use planner::planners::dnf::{self, DnfOptions};
use planner::planners::scrooge::{self, ScroogeOptions};
use planner::problem::Why;

fn data() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/moons")
}

/// The instrument a row plans on.
type Bench = Instrument;

fn bench(layout: Layout) -> Bench {
    Instrument::of(layout).expect("a layout with zones")
}

fn row(name: &str, b: &Bench, set: &TargetSet, planner: &str, before: Option<(f64, f64)>) {
    if !wanted(name) {
        return;
    }
    let problem = b.problem(set);
    let assigned = set.targets.len();
    let rejected = problem
        .rejected
        .iter()
        .filter(|r| **r == Some(Why::TargetConflict))
        .count();
    let unreachable = problem
        .rejected
        .iter()
        .filter(|r| **r == Some(Why::OutOfReach))
        .count();
    let t = Instant::now();
    let result = match planner {
        "scrooge" => scrooge::plan(
            &b.geometry,
            &problem,
            &b.verifier,
            &ScroogeOptions::default(),
        ),
        _ => dnf::plan(&b.geometry, &problem, &b.verifier, &DnfOptions::default()),
    };
    let wall = t.elapsed().as_secs_f64();
    match result {
        Ok(plan) => {
            let kept = problem.assigned().max(1);
            let pct = |(k, n): (usize, usize)| {
                format!("{:.1} % ({k}/{n})", 100.0 * k as f64 / n.max(1) as f64)
            };
            let pairs = match (
                plan.pairs(&b.layout, set),
                plan.kept_pairs(&b.layout, set, &problem),
            ) {
                (Some(all), kept) => {
                    format!("{}; {}", pct(all), kept.map_or("–".into(), pct))
                }
                _ => "–".to_string(),
            };
            let before = before.map_or("–".to_string(), |(p, s)| format!("{p:.2} % in {s:.2} s"));
            println!(
                "| {name} | {planner} | {assigned} | {rejected} | {unreachable} | {:.2} % ({}/{}) | {pairs} | {} | {} | {:.2} | {:.2} | {:.2} | {before} |",
                100.0 * plan.reached() as f64 / kept as f64,
                plan.reached(),
                problem.assigned(),
                plan.report.collisions.len(),
                plan.mv.segments(),
                plan.planning.as_secs_f64(),
                plan.verification.as_secs_f64(),
                wall,
            );
        }
        Err(e) => println!(
            "| {name} | {planner} | {assigned} | {rejected} | {unreachable} | REJECTED: {e} | | | | | | {wall:.2} | |"
        ),
    }
}

/// The figures of the planners before the second round of issue 12 (recorded in the
/// README, same machine): reached % of conflict-free targets and plan + verify seconds,
/// per real field — under the older, less cautious reading (zone (i) in pieces, the
/// layout's mechanical limits, up to 256 segments), so they flatter the old planners.
const BEFORE: [(f64, f64, f64, f64); 9] = [
    // (Scrooge %, Scrooge s, DNF %, DNF s)
    (99.10, 5.22, 57.27, 4.15),
    (97.77, 9.02, 58.20, 4.45),
    (98.98, 6.33, 59.67, 3.46),
    (97.68, 7.83, 59.17, 3.55),
    (97.01, 8.09, 58.40, 3.57),
    (99.00, 5.53, 59.94, 3.66),
    (97.95, 6.73, 57.33, 4.06),
    (98.70, 5.40, 55.30, 3.78),
    (98.34, 6.37, 58.58, 3.82),
];

fn header() {
    println!(
        "| set | planner | targets | conflict-rejected | unreachable | reached | XSWITCH pairs both reached (of all pairs; of pairs with both targets kept) | collisions | segments | planning s | verification s | total s | before |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
}

fn read_layout(p: &Path) -> Layout {
    Layout::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Whether a row is run: `--only TEXT` runs the rows whose name contains TEXT.
fn wanted(name: &str) -> bool {
    let args: Vec<String> = std::env::args().collect();
    match args.iter().position(|a| a == "--only") {
        Some(k) => args.get(k + 1).is_some_and(|t| name.contains(t.as_str())),
        None => true,
    }
}

/// The planners to run (`--planner NAME`, default both).
fn planners() -> Vec<&'static str> {
    let args: Vec<String> = std::env::args().collect();
    match args.iter().position(|a| a == "--planner") {
        Some(k) => match args.get(k + 1).map(String::as_str) {
            Some("dnf") => vec!["dnf"],
            Some("scrooge") => vec!["scrooge"],
            other => panic!("--planner takes scrooge or dnf, not {other:?}"),
        },
        None => vec!["scrooge", "dnf"],
    }
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let cases_only = std::env::args().any(|a| a == "--cases");
    let fields_only = std::env::args().any(|a| a == "--fields-only");
    let root = data();
    println!(
        "planner benchmark on {} threads (EPFL 2017 on the real fields: DNF 72.0 %, DNF + priority layer 88.6 %)\n",
        rayon::current_num_threads()
    );
    header();
    if cases_only {
        test_cases(&root);
        return;
    }
    let real = bench(read_layout(
        &root.join("layout/mpmcfgINSfps_2016_07_25.cfg"),
    ));
    let fields = if quick { 1..=3 } else { 1..=9 };
    for f in fields {
        let set = TargetSet::read(&root.join(format!("fields/field_{f}.txt")), &real.layout)
            .expect("field");
        for &planner in &planners() {
            let (sp, ss, dp, ds) = BEFORE[f - 1];
            let before = if planner == "scrooge" {
                (sp, ss)
            } else {
                (dp, ds)
            };
            row(&format!("field {f}"), &real, &set, planner, Some(before));
        }
    }
    if fields_only {
        return;
    }
    let scale = 1.718;
    let seeds: &[u64] = if quick { &[1] } else { &[1, 2, 3] };
    for &seed in seeds {
        for density in [5.0, 10.0] {
            let stare = generate::stare(&real.layout, scale, density, seed);
            for &planner in &planners() {
                row(
                    &format!("STARE {density}/arcmin² seed {seed}"),
                    &real,
                    &stare,
                    planner,
                    None,
                );
            }
        }
        for sep in [10.0, 30.0] {
            let x = generate::xswitch(&real.layout, scale, 2.0, sep, seed);
            for &planner in &planners() {
                row(
                    &format!("XSWITCH {sep}″ seed {seed}"),
                    &real,
                    &x,
                    planner,
                    None,
                );
            }
        }
    }
    if !quick {
        test_cases(&root);
    }
}

fn test_cases(root: &Path) {
    let cases = root.join("testcases");
    let mut names: Vec<String> = std::fs::read_dir(&cases)
        .expect("testcases")
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.starts_with("targets_") && !n.contains("_full"))
        .collect();
    names.sort();
    for name in names {
        let family = name.split('_').nth(1).expect("family").to_string();
        let b = bench(read_layout(
            &cases.join(format!("config_{family}_cases.cfg")),
        ));
        let set = match TargetSet::read(&cases.join(&name), &b.layout) {
            Ok(s) => s,
            Err(e) => {
                println!("| {name} | – | unreadable: {e} |");
                continue;
            }
        };
        for &planner in &planners() {
            row(&name, &b, &set, planner, None);
        }
    }
}
