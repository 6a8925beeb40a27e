//! The campaign's summary table: runs, faults injected by kind, move results, invariant
//! failures by kind, runs per second.

use std::collections::BTreeMap;
use std::fmt::Write;

use super::Campaign;
use super::generate::FAULT_KINDS;
use fps_app::scenario::invariants::Kind;

/// The summary in words (a few aligned tables).
pub fn text(c: &Campaign) -> String {
    let mut s = String::new();
    let n = c.runs.len();
    let virtual_h: f64 = c.runs.iter().map(|r| r.virtual_s).sum::<f64>() / 3600.0;
    let _ = writeln!(
        s,
        "{n} runs in {:.1} s on {} threads: {:.2} runs/s, {:.1} h of virtual time",
        c.wall_s,
        c.jobs,
        n as f64 / c.wall_s.max(1e-9),
        virtual_h
    );
    let sizes = |lo: usize, hi: usize| {
        c.runs
            .iter()
            .filter(|r| (lo..=hi).contains(&r.fpus))
            .count()
    };
    let _ = writeln!(
        s,
        "grids: {} of 7–37 FPUs, {} of 38–200, {} of 201–760, {} larger",
        sizes(1, 37),
        sizes(38, 200),
        sizes(201, 760),
        sizes(761, usize::MAX)
    );

    let mut faults: BTreeMap<&str, usize> = FAULT_KINDS.iter().map(|k| (*k, 0)).collect();
    faults.insert("crash", 0);
    for r in &c.runs {
        for f in &r.faults {
            *faults.entry(f).or_default() += 1;
        }
    }
    table(
        &mut s,
        "faults injected",
        faults.into_iter().map(|(k, v)| (k.to_string(), v)),
    );

    let mut ops: BTreeMap<String, usize> = BTreeMap::new();
    for r in &c.runs {
        for op in &r.operations {
            *ops.entry(op.clone()).or_default() += 1;
        }
    }
    table(&mut s, "operations after the move", ops.into_iter());

    let mut results: BTreeMap<String, usize> = BTreeMap::new();
    for r in &c.runs {
        *results.entry(r.result.clone()).or_default() += 1;
    }
    table(&mut s, "move results", results.into_iter());

    let failing: Vec<(String, usize)> = Kind::ALL
        .iter()
        .map(|k| {
            let runs = c.runs.iter().filter(|r| r.kinds().contains(k)).count();
            (k.word().to_string(), runs)
        })
        .collect();
    table(&mut s, "invariant failures (runs)", failing.into_iter());
    let bad: Vec<u64> = c.failing().map(|r| r.seed).collect();
    if bad.is_empty() {
        let _ = writeln!(s, "no invariant failed");
    } else {
        let shown: Vec<String> = bad.iter().take(20).map(|s| s.to_string()).collect();
        let _ = writeln!(
            s,
            "{} runs failed; seeds {}{} (`fps campaign --seed SEED --runs 1` runs one again)",
            bad.len(),
            shown.join(", "),
            if bad.len() > 20 { ", …" } else { "" }
        );
    }
    for k in &c.shrunk {
        let _ = writeln!(
            s,
            "shrunk seed {} ({}): {} FPUs, {} faults after {} runs{}",
            k.seed,
            k.kind.word(),
            k.fpus,
            k.faults,
            k.tried,
            k.file
                .as_ref()
                .map_or(String::new(), |f| format!(" → {}", f.display()))
        );
    }
    s
}

fn table(s: &mut String, title: &str, rows: impl Iterator<Item = (String, usize)>) {
    let rows: Vec<(String, usize)> = rows.collect();
    let _ = writeln!(s, "{title}:");
    if rows.is_empty() {
        let _ = writeln!(s, "  (none)");
    }
    for (k, v) in rows {
        let _ = writeln!(s, "  {k:<22} {v:>7}");
    }
}
