//! The end of a soak: each figure's mean over the first and the last observations, its
//! least-squares slope per observation, and whether it stayed flat.
//!
//! Flat means what a night at the telescope needs, not statistical stillness:
//!
//! | figure | flat when, over the whole run | why |
//! | --- | --- | --- |
//! | resident memory | grows by at most [`RSS_GROWTH`] of its early mean | a leak of even a few KiB per observation shows over a run of 100; allocator noise does not |
//! | database | once the health log is at its retention, grows by at most [`DB_GROWTH`] | before that the log grows by design (one datum entry per FPU per observation) |
//! | on target | the share of planned FPUs the camera saw on target moves by at most [`ON_TARGET_DRIFT_PP`] percentage points | the fields differ, so the counts do; the share must not drift (lost steps, wear) |
//! | wall time | grows by at most [`WALL_GROWTH`] of its early mean | reported, not judged: it is this machine's load as much as the software's |
//!
//! Fewer than [`MIN_JUDGED`] observations are summarised but not judged: the first few
//! carry the start and the allocator's warm-up.

use serde::Serialize;

use super::figures::Figures;

/// Observations averaged at each end.
pub const WINDOW: usize = 10;
/// Fewest observations a verdict is given for (two windows that do not overlap).
pub const MIN_JUDGED: usize = 2 * WINDOW;
/// Largest growth of resident memory over the run, as a share of its early mean.
pub const RSS_GROWTH: f64 = 0.02;
/// Largest growth of the database over the observations after its health log is full,
/// as a share of its size then.
pub const DB_GROWTH: f64 = 0.02;
/// Largest drift of the on-target share over the run (percentage points).
pub const ON_TARGET_DRIFT_PP: f64 = 0.5;
/// Largest growth of the wall time over the run, as a share of its early mean.
pub const WALL_GROWTH: f64 = 0.10;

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
    /// Whether something that must stay flat did not (wall time aside).
    pub fn failed(&self) -> bool {
        self.verdicts
            .iter()
            .any(|v| v.flat == Some(false) && v.figure != "wall time")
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

/// The on-target share of one observation (percent of the FPUs the plan put on target).
fn share(f: &Figures) -> f64 {
    100.0 * f.on_target as f64 / f.reached.max(1) as f64
}

/// Summarises a soak whose database keeps `health_keep` health-log entries per FPU.
pub fn summarise(figures: &[Figures], health_keep: usize) -> Summary {
    let n = figures.len();
    let rss = series(figures, |f| f.rss_kb.unwrap_or(0) as f64 / 1024.0);
    let used = series(figures, |f| kib(f.db_used_bytes.unwrap_or(f.db_file_bytes)));
    let trends = vec![
        Trend::of("wall time (s)", &series(figures, |f| f.wall_s)),
        Trend::of("RSS (MiB)", &rss),
        Trend::of(
            "peak RSS (MiB)",
            &series(figures, |f| f.hwm_kb.unwrap_or(0) as f64 / 1024.0),
        ),
        Trend::of(
            "data.mdb file (KiB)",
            &series(figures, |f| kib(f.db_file_bytes)),
        ),
        Trend::of("LMDB pages used (KiB)", &used),
        Trend::of(
            "health entries / FPU",
            &series(figures, |f| f.health_entries as f64),
        ),
        Trend::of("on target (FPUs)", &series(figures, |f| f.on_target as f64)),
        Trend::of("on target (% reached)", &series(figures, share)),
        Trend::of("contacts", &series(figures, |f| f.contacts as f64)),
    ];
    let judged = n >= MIN_JUDGED;
    let not_judged = |figure: &str| Verdict {
        figure: figure.into(),
        flat: None,
        words: format!("{n} observations; {MIN_JUDGED} are needed to judge"),
    };
    let growth = |t: &Trend| t.slope * (n.saturating_sub(1)) as f64;
    let mut verdicts = Vec::new();
    let memory = &trends[1];
    verdicts.push(if !judged || figures.iter().any(|f| f.rss_kb.is_none()) {
        not_judged("memory")
    } else {
        let g = growth(memory);
        Verdict {
            figure: "memory".into(),
            flat: Some(g <= RSS_GROWTH * memory.first),
            words: format!(
                "RSS {:+.1} KiB per observation, {:+.1} MiB over the run ({:.0} → {:.0} MiB; allowed {:.0} % of {:.0} MiB)",
                memory.slope * 1024.0,
                g,
                memory.first,
                memory.last,
                RSS_GROWTH * 100.0,
                memory.first
            ),
        }
    });
    verdicts.push(database(figures, &used, health_keep, judged));
    let on = Trend::of("", &series(figures, share));
    verdicts.push(if !judged {
        not_judged("on target")
    } else {
        let g = growth(&on);
        Verdict {
            figure: "on target".into(),
            flat: Some(g.abs() <= ON_TARGET_DRIFT_PP),
            words: format!(
                "{:.2} % → {:.2} % of the FPUs the plans put on target, {:+.3} points over the run (allowed ±{ON_TARGET_DRIFT_PP})",
                on.first, on.last, g
            ),
        }
    });
    let wall = &trends[0];
    verdicts.push(if !judged {
        not_judged("wall time")
    } else {
        let g = growth(wall);
        Verdict {
            figure: "wall time".into(),
            flat: Some(g <= WALL_GROWTH * wall.first),
            words: format!(
                "{:+.3} s per observation ({:.2} → {:.2} s; allowed {:.0} %; this machine's load counts too, so it does not set the exit status)",
                wall.slope,
                wall.first,
                wall.last,
                WALL_GROWTH * 100.0
            ),
        }
    });
    Summary {
        observations: n,
        trends,
        verdicts,
    }
}

/// The database: judged over the observations after its health log reached the
/// retention (before that it grows by design).
fn database(figures: &[Figures], used_kib: &[f64], keep: usize, judged: bool) -> Verdict {
    let n = figures.len();
    let full = figures.iter().position(|f| f.health_entries >= keep);
    let filling = |words: String| Verdict {
        figure: "database".into(),
        flat: None,
        words,
    };
    if !judged {
        return filling(format!(
            "{n} observations; {MIN_JUDGED} are needed to judge ({:+.1} KiB per observation)",
            slope(used_kib)
        ));
    }
    let Some(j) = full.filter(|&j| n - j >= WINDOW) else {
        let last = figures.last().map_or(0, |f| f.health_entries);
        return filling(format!(
            "{:+.1} KiB per observation while the health log fills ({last} of {keep} entries per FPU at the end); give --health-keep well below --observations to see it level off",
            slope(used_kib)
        ));
    };
    let after = &used_kib[j..];
    let g = slope(after) * (after.len() - 1) as f64;
    Verdict {
        figure: "database".into(),
        flat: Some(g <= DB_GROWTH * after[0]),
        words: format!(
            "health log full ({keep} entries per FPU) from observation {}: LMDB pages {:.0} → {:.0} KiB, {:+.1} KiB per observation since (allowed {:.0} % over the run; {:+.1} KiB per observation before, while it filled)",
            figures[j].index,
            after[0],
            after[after.len() - 1],
            slope(after),
            DB_GROWTH * 100.0,
            slope(&used_kib[..=j])
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::slope;

    #[test]
    fn the_slope_of_a_line_is_its_gradient() {
        let v: Vec<f64> = (0..7).map(|i| 3.0 + 0.5 * i as f64).collect();
        assert!((slope(&v) - 0.5).abs() < 1e-12);
        assert_eq!(slope(&[4.0]), 0.0);
        assert_eq!(slope(&[2.0, 2.0, 2.0]), 0.0);
    }
}
