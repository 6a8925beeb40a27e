//! The closed-loop benchmark of issue 30: `fps observe`'s flow (MOONS error model, three
//! exposures per measurement, Scrooge, two correction rounds) on the generated grid's
//! default field and the nine real fields of the MOONS layout, once with the nominal
//! counts and once with gearbox calibration tables measured at the datum first, side by
//! side in one run. Every accuracy is the simulator's truth (true fibre against target)
//! over the FPUs on target. Prints one Markdown table.
//!
//! `cargo run -p fps-app --release --example closed_loop_bench [-- FILTER…]`: rows whose
//! field name contains any FILTER (`generated`, `real 3`); the real fields are read from
//! `../shared/data/moons` next to the workspace.

use std::path::PathBuf;
use std::sync::Arc;

use focal_plane::layout::Layout;
use fps_app::observe::{self, Arrival, Observation, ObserveOptions, Tables};
use planner::instrument::Instrument;

const SEED: u64 = 1;

fn data() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/moons")
}

/// The fields: a name, the layout, a target file (none: the generated default field).
fn fields() -> Vec<(String, Layout, Option<PathBuf>)> {
    let mut v = vec![(
        "generated default".to_string(),
        focal_plane::grid::moons_like(),
        None,
    )];
    let layout = data().join("layout/mpmcfgINSfps_2016_07_25.cfg");
    match Layout::read(&layout) {
        Ok(real) => {
            for n in 1..=9 {
                let file = data().join(format!("fields/field_{n}.txt"));
                v.push((format!("real {n}"), real.clone(), Some(file)));
            }
        }
        Err(e) => eprintln!("{}: {e}; the real fields are left out", layout.display()),
    }
    v
}

fn observe_once(layout: &Layout, targets: Option<&PathBuf>, tables: Tables) -> Observation {
    let inst = Instrument::of(layout.clone())
        .and_then(|i| i.with_margin(observe::MOONS_MARGIN_UM / 1000.0))
        .expect("instrument");
    let set = inst
        .targets(targets.map(|p| p.as_path()), 5.0, SEED)
        .expect("targets");
    let options = ObserveOptions {
        seed: SEED,
        errors: gateway_sim::ErrorModel::moons(),
        lost_steps_mm: Some(0.3),
        corrections: 2,
        exposures: 3,
        tables,
        ..ObserveOptions::default()
    };
    let (obs, _, _) = observe::virtual_runtime()
        .expect("runtime")
        .block_on(observe::observe(
            Arc::new(inst),
            Arrival::Targets(&set),
            &options,
        ))
        .expect("observation");
    obs
}

/// `rms / p95 / max` of the truth of a measurement, µm.
fn truth(m: Option<&observe::Metrology>) -> String {
    match m.and_then(|m| m.truth.as_ref()) {
        Some(a) => format!("{:.1} / {:.1} / {:.1}", a.rms_um, a.p95_um, a.max_um),
        None => "-".into(),
    }
}

/// One row of the table: what ended on target, the true error blind and after each
/// correction round, the FPUs the first round left alone, that round's cost (driver-clock
/// upload + move; wall time including simulating the move), the time the tables took.
fn row(name: &str, tables: &str, o: &Observation) {
    let c1 = o.corrected.first();
    let c2 = o.corrected.get(1);
    println!(
        "| {name} | {tables} | {} / {} | {} | {} | {} | {} | {:.1} / {:.2} | {:.0} | {} | {:.1} |",
        o.reached,
        o.planned,
        truth(o.metrology.as_ref()),
        truth(c1.map(|c| &c.metrology)),
        truth(c2.map(|c| &c.metrology)),
        c1.map_or(0, |c| c.too_large.len() + c.uncorrectable.len()),
        c1.map_or(0.0, |c| c.move_s),
        c1.map_or(0.0, |c| c.wall_s),
        o.tables.measure_s,
        o.contacts.map_or("-".into(), |k| k.to_string()),
        o.wall_s,
    );
}

fn main() {
    let filters: Vec<String> = std::env::args().skip(1).collect();
    println!(
        "| field | tables | on target | blind rms / p95 / max (µm) | after 1 | after 2 | not corrected | 1st round: move s / wall s | tables measured in s | contacts | wall s |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    for (name, layout, targets) in fields() {
        if !filters.is_empty() && !filters.iter().any(|f| name.contains(f.as_str())) {
            continue;
        }
        for (word, tables) in [
            ("none", Tables::Ignore),
            ("measured", Tables::Measure(Default::default())),
        ] {
            let o = observe_once(&layout, targets.as_ref(), tables);
            row(&name, word, &o);
        }
    }
}
