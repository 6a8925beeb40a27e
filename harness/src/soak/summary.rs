//! The end of a soak: each figure's mean over the first and the last observations, its
//! least-squares slope per observation, and whether it stayed flat.
//!
//! Flat means what a night at the telescope needs, not statistical stillness. Memory and
//! time are judged after a warm-up: the first [`WINDOW`] observations (the first carries
//! the start and the metrology of every FPU; the planners' bounded caches and the
//! allocator fill up over the next few), and the observations while the health log fills
//! if enough are left after them (the database's map is part of the resident set):
//!
//! | figure | flat when | why |
//! | --- | --- | --- |
//! | resident memory | grows by at most [`RSS_GROWTH`] of its mean | a leak of even a few hundred KiB per observation shows over a run of 100; allocator noise does not |
//! | CPU time | grows by at most [`TIME_GROWTH`] of its mean | work that grows with the night is a leak too; CPU time, because the wall clock of a shared machine counts the neighbours' work (it is reported beside it) |
//! | database | once the health log is at its retention, its live data (records and health log) grow by at most [`DB_GROWTH`], and the file stays within [`FILE_PER_DATA`] times the largest live data | before that the log grows by design (one datum entry per FPU per observation); the records vary with each plan's waveforms; LMDB's file is the high-water mark of its pages and its copy-on-write writes need free pages beside the data |
//! | on target | the share of the FPUs the plans put on target that the camera saw on target moves by at most [`ON_TARGET_DRIFT_PP`] percentage points | the fields differ, so the counts do; the share must not drift (lost steps, wear) |
//!
//! Fewer than [`MIN_JUDGED`] observations are summarised but not judged.

use serde::Serialize;

use super::figures::Figures;

/// Observations averaged at each end.
pub const WINDOW: usize = 10;
/// Fewest observations a verdict is given for (two windows that do not overlap).
pub const MIN_JUDGED: usize = 2 * WINDOW;
/// Largest growth of resident memory after the warm-up, as a share of its mean then.
pub const RSS_GROWTH: f64 = 0.02;
/// Largest growth of the CPU time per observation after the warm-up, as a share of its
/// mean then.
pub const TIME_GROWTH: f64 = 0.10;
/// Largest growth of the live data once the health log is full, as a share of its mean
/// then (the records alone vary by more than this from plan to plan, the trend must not).
pub const DB_GROWTH: f64 = 0.10;
/// Largest data file, in multiples of the largest live data seen: a write that rewrites
/// every record needs as many free pages again, and the pages it frees stay free until
/// the next write.
pub const FILE_PER_DATA: f64 = 4.0;
/// Largest drift of the on-target share over the run (percentage points).
pub const ON_TARGET_DRIFT_PP: f64 = 0.5;

/// One figure over the run.
#[derive(Debug, Clone, Serialize)]
pub struct Trend {
    /// What it is, with its unit.
    pub name: String,
    /// Mean over the first observations.
    pub first: f64,
    /// Mean over the last observations.
    pub last: f64,
    /// Least-squares slope per observation.
    pub slope: f64,
}

impl Trend {
    fn of(name: &str, values: &[f64]) -> Trend {
        let k = WINDOW.min(values.len() / 2).max(1).min(values.len());
        let mean = |v: &[f64]| {
            if v.is_empty() {
                0.0
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            }
        };
        Trend {
            name: name.to_string(),
            first: mean(&values[..k]),
            last: mean(&values[values.len() - k..]),
            slope: slope(values),
        }
    }
}

/// The least-squares slope of `values` against their index (0 for fewer than two).
pub fn slope(values: &[f64]) -> f64 {
    let n = values.len() as f64;
    if values.len() < 2 {
        return 0.0;
    }
    let mx = (n - 1.0) / 2.0;
    let my = values.iter().sum::<f64>() / n;
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (i, y) in values.iter().enumerate() {
        let dx = i as f64 - mx;
        sxy += dx * (y - my);
        sxx += dx * dx;
    }
    sxy / sxx
}

/// Whether one figure stayed flat.
#[derive(Debug, Clone, Serialize)]
pub struct Verdict {
    /// The figure.
    pub figure: String,
    /// Flat by the table above (`None`: not judged).
    pub flat: Option<bool>,
    /// Why, in words.
    pub words: String,
}

/// The summary of a soak.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Observations.
    pub observations: usize,
    /// Each figure's trend.
    pub trends: Vec<Trend>,
    /// The verdicts.
    pub verdicts: Vec<Verdict>,
}

impl Summary {
    /// Whether something that must stay flat did not.
    pub fn failed(&self) -> bool {
        self.verdicts.iter().any(|v| v.flat == Some(false))
    }

    /// The table and verdict lines, for the terminal.
    pub fn lines(&self) -> Vec<String> {
        let k = WINDOW.min(self.observations / 2).max(1);
        let mut out = vec![format!(
            "summary of {} observations (mean of the first {k} → mean of the last {k}; least-squares slope per observation):",
            self.observations
        )];
        for t in &self.trends {
            out.push(format!(
                "  {:<22} {:>12.3} → {:>12.3}   slope {:+.4}",
                t.name, t.first, t.last, t.slope
            ));
        }
        for v in &self.verdicts {
            let word = match v.flat {
                Some(true) => "flat",
                Some(false) => "NOT FLAT",
                None => "not judged",
            };
            out.push(format!("verdict: {} {word}: {}", v.figure, v.words));
        }
        out
    }
}

fn series(figures: &[Figures], f: impl Fn(&Figures) -> f64) -> Vec<f64> {
    figures.iter().map(f).collect()
}

fn kib(bytes: u64) -> f64 {
    bytes as f64 / 1024.0
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        0.0
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// The growth over `v` by its least-squares slope.
fn growth(v: &[f64]) -> f64 {
    slope(v) * v.len().saturating_sub(1) as f64
}

/// The on-target share of one observation (percent of the FPUs the plan put on target).
fn share(f: &Figures) -> f64 {
    100.0 * f.on_target as f64 / f.reached.max(1) as f64
}

/// Summarises a soak whose database keeps `health_keep` health-log entries per FPU.
pub fn summarise(figures: &[Figures], health_keep: usize) -> Summary {
    let n = figures.len();
    let mib = |kb: Option<u64>| kb.unwrap_or(0) as f64 / 1024.0;
    let wall = series(figures, |f| f.wall_s);
    let cpu = series(figures, |f| f.cpu_s.unwrap_or(0.0));
    let rss = series(figures, |f| mib(f.rss_kb));
    let file = series(figures, |f| kib(f.db_used_bytes.unwrap_or(f.db_file_bytes)));
    let data = series(figures, |f| kib(f.tables().unwrap_or(0)));
    let shares = series(figures, share);
    let trends = vec![
        Trend::of("wall time (s)", &wall),
        Trend::of("CPU time (s)", &cpu),
        Trend::of("RSS (MiB)", &rss),
        Trend::of("peak RSS (MiB)", &series(figures, |f| mib(f.hwm_kb))),
        Trend::of(
            "RSS of files (MiB)",
            &series(figures, |f| mib(f.rss_file_kb)),
        ),
        Trend::of(
            "data.mdb file (KiB)",
            &series(figures, |f| kib(f.db_file_bytes)),
        ),
        Trend::of("LMDB pages used (KiB)", &file),
        Trend::of("LMDB live data (KiB)", &data),
        Trend::of(
            "health entries / FPU",
            &series(figures, |f| f.health_entries as f64),
        ),
        Trend::of("on target (FPUs)", &series(figures, |f| f.on_target as f64)),
        Trend::of("on target (% reached)", &shares),
        Trend::of("contacts", &series(figures, |f| f.contacts as f64)),
    ];
    let judged = n >= MIN_JUDGED;
    let not_judged = |figure: &str| Verdict {
        figure: figure.into(),
        flat: None,
        words: format!("{n} observations; {MIN_JUDGED} are needed to judge"),
    };
    // Memory and time are judged from where the warm-up is over and the database stops
    // growing by design: its map is part of the resident set.
    let settled_from = warm_up(figures, health_keep);
    let from = settled_from.unwrap_or(WINDOW);
    let settled = |v: &[f64]| v[from.min(v.len())..].to_vec();
    let mut verdicts = Vec::new();
    verdicts.push(if !judged || figures.iter().any(|f| f.rss_kb.is_none()) {
        not_judged("memory")
    } else if settled_from.is_none() {
        // The database's map, and LMDB's own buffers with it, grow while the health log
        // fills: a leak cannot be told from that growth.
        let heap = settled(&series(figures, |f| {
            mib(f.rss_kb) - mib(f.rss_file_kb.or(Some(0)))
        }));
        Verdict {
            figure: "memory".into(),
            flat: None,
            words: format!(
                "the health log fills until the end (retention {health_keep}), and the database's map and buffers grow with it: after observation {from} RSS {:+.1} KiB per observation, of which mapped files {:+.1}; give --health-keep well below --observations to judge it",
                slope(&settled(&rss)) * 1024.0,
                (slope(&settled(&rss)) - slope(&heap)) * 1024.0
            ),
        }
    } else {
        after_warm_up("memory", &rss, from, RSS_GROWTH, |after, g| {
            format!(
                "after observation {from}: RSS {:+.1} KiB per observation, {g:+.1} MiB over {} observations (mean {:.1} MiB; allowed {:.0} %); over the whole run {:.1} → {:.1} MiB",
                slope(after) * 1024.0,
                after.len(),
                mean(after),
                RSS_GROWTH * 100.0,
                rss[0],
                rss[n - 1]
            )
        })
    });
    verdicts.push(if !judged || figures.iter().any(|f| f.cpu_s.is_none()) {
        not_judged("CPU time")
    } else {
        after_warm_up("CPU time", &cpu, from, TIME_GROWTH, |after, _| {
            format!(
                "after observation {from}: {:+.4} s per observation (mean {:.2} s; allowed {:.0} % over the run); wall time {:+.4} s per observation (mean {:.2} s; this machine's load counts in it)",
                slope(after),
                mean(after),
                TIME_GROWTH * 100.0,
                slope(&settled(&wall)),
                mean(&settled(&wall))
            )
        })
    });
    verdicts.push(database(figures, &file, &data, health_keep, judged));
    verdicts.push(if !judged {
        not_judged("on target")
    } else {
        let g = growth(&shares);
        Verdict {
            figure: "on target".into(),
            flat: Some(g.abs() <= ON_TARGET_DRIFT_PP),
            words: format!(
                "{:.2} % of the FPUs the plans put on target (lowest {:.2} %), {:+.3} points over the run (allowed ±{ON_TARGET_DRIFT_PP})",
                mean(&shares),
                shares.iter().copied().fold(f64::INFINITY, f64::min),
                g
            ),
        }
    });
    Summary {
        observations: n,
        trends,
        verdicts,
    }
}

/// Observations of the warm-up: the first [`WINDOW`], and those while the health log
/// fills if enough observations are left after them to judge.
/// `None` when the health log fills too late to leave [`WINDOW`] observations after it.
fn warm_up(figures: &[Figures], keep: usize) -> Option<usize> {
    let full = figures.iter().position(|f| f.health_entries >= keep)? + 1;
    (full + WINDOW <= figures.len()).then_some(full.max(WINDOW))
}

/// A figure judged after the first `from` observations: flat when it grows by at most
/// `allowed` of its mean there; `say` words it from those values and their growth.
fn after_warm_up(
    figure: &str,
    values: &[f64],
    from: usize,
    allowed: f64,
    say: impl Fn(&[f64], f64) -> String,
) -> Verdict {
    let after = &values[from.min(values.len())..];
    let g = growth(after);
    Verdict {
        figure: figure.into(),
        flat: Some(g <= allowed * mean(after)),
        words: say(after, g),
    }
}

/// The database: judged over the observations after its health log reached the
/// retention (before that it grows by design).
fn database(
    figures: &[Figures],
    file_kib: &[f64],
    data_kib: &[f64],
    keep: usize,
    judged: bool,
) -> Verdict {
    let n = figures.len();
    let open = |words: String| Verdict {
        figure: "database".into(),
        flat: None,
        words,
    };
    if !judged {
        return open(format!(
            "{n} observations; {MIN_JUDGED} are needed to judge ({:+.1} KiB of pages per observation)",
            slope(file_kib)
        ));
    }
    let full = figures.iter().position(|f| f.health_entries >= keep);
    let Some(j) = full.filter(|&j| n - j >= WINDOW) else {
        let last = figures.last().map_or(0, |f| f.health_entries);
        return open(format!(
            "{:+.1} KiB of pages per observation while the health log fills ({last} of {keep} entries per FPU at the end); give --health-keep well below --observations to see it level off",
            slope(file_kib)
        ));
    };
    let data = &data_kib[j..];
    let most = data_kib.iter().copied().fold(0.0, f64::max);
    let file = &file_kib[j..];
    let biggest = file.iter().copied().fold(0.0, f64::max);
    let g = growth(data);
    let flat = g <= DB_GROWTH * mean(data) && biggest <= FILE_PER_DATA * most;
    Verdict {
        figure: "database".into(),
        flat: Some(flat),
        words: format!(
            "health log full ({keep} entries per FPU) from observation {}: live data {:.0} KiB on average, {:+.1} KiB per observation since (allowed {:.0} % over the run); data.mdb {:.0} → {:.0} KiB, {:.1} times the largest live data ({most:.0} KiB; allowed {FILE_PER_DATA}); {:+.1} KiB of pages per observation before, while the log filled",
            figures[j].index,
            mean(data),
            slope(data),
            DB_GROWTH * 100.0,
            file[0],
            file[file.len() - 1],
            biggest / most.max(1.0),
            slope(&file_kib[..=j])
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::{Figures, slope, summarise};

    /// Observation `i` of a soak whose resident set grows by `leak_kb` per observation and
    /// whose health log is full (`keep`) from observation `full`.
    fn figures(i: usize, leak_kb: u64, full: usize, keep: usize) -> Figures {
        Figures {
            index: i + 1,
            seed: i as u64,
            wall_s: 5.0,
            cpu_s: Some(5.0),
            virtual_s: 60.0,
            rss_kb: Some(100_000 + leak_kb * i as u64),
            hwm_kb: Some(120_000 + leak_kb * i as u64),
            rss_file_kb: Some(20_000),
            db_file_bytes: 20 << 20,
            db_used_bytes: Some(20 << 20),
            db_records_bytes: Some(4 << 20),
            db_health_bytes: Some(2 << 20),
            health_entries: (i + 1).min(full).min(keep),
            targets: 1000,
            planned: 900,
            reached: 900,
            on_target: 899,
            contacts: 0,
            back_at_datum: 1062,
        }
    }

    fn memory(leak_kb: u64, full: usize, keep: usize) -> Option<bool> {
        let run: Vec<Figures> = (0..100).map(|i| figures(i, leak_kb, full, keep)).collect();
        let s = summarise(&run, keep);
        s.verdicts
            .iter()
            .find(|v| v.figure == "memory")
            .unwrap()
            .flat
    }

    #[test]
    fn a_leak_is_not_flat_a_steady_state_is_and_a_filling_log_is_not_judged() {
        assert_eq!(memory(0, 20, 20), Some(true));
        // 100 KiB per observation: 8 MiB over the 80 judged, 8 % of ~104 MiB.
        assert_eq!(memory(100, 20, 20), Some(false));
        assert_eq!(memory(0, 100, 100), None);
    }

    #[test]
    fn the_slope_of_a_line_is_its_gradient() {
        let v: Vec<f64> = (0..7).map(|i| 3.0 + 0.5 * i as f64).collect();
        assert!((slope(&v) - 0.5).abs() < 1e-12);
        assert_eq!(slope(&[4.0]), 0.0);
        assert_eq!(slope(&[2.0, 2.0, 2.0]), 0.0);
    }
}
