//! Randomised fault campaigns (`fps campaign`), in the manner of deterministic
//! simulation testing: run `k` of a campaign of seed `S` is the scenario generated from
//! seed `S + k` ([`generate`]) — a grid, an operation sequence and faults at random
//! times, in virtual time — judged by the [`fps_app::scenario::invariants`] alone. A failing run is
//! shrunk ([`shrink`]) and written as a scenario file that `fps scenario` replays with
//! the same result; `fps campaign --seed S+k --runs 1` runs it again as generated.

pub mod cli;
pub mod generate;
pub mod shrink;
pub mod summary;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, mpsc};
use std::time::{Duration, Instant};

use fps_app::scenario::invariants::{Kind, Violation};
use fps_app::scenario::{Expect, Outcome, Scenario};
use generate::Space;

/// How a campaign runs.
#[derive(Debug, Clone)]
pub struct Options {
    /// Runs.
    pub runs: usize,
    /// Seed of run 0 (run `k` has seed `seed + k`).
    pub seed: u64,
    /// Runs at once (threads).
    pub jobs: usize,
    /// What runs are drawn from.
    pub space: Space,
    /// Where shrunk failing runs are written (scenario TOML), if anywhere.
    pub out: Option<PathBuf>,
    /// Candidate runs the shrinker may spend on each failure (0: no shrinking).
    pub shrink_budget: usize,
    /// Virtual time a run may take before it counts as a hang.
    pub deadline: Duration,
    /// Wall time a run may take before the campaign gives up on it (a livelock that
    /// never yields to the virtual clock).
    pub wall_limit: Duration,
}

/// The seed of the last of `runs` runs from `seed` (run `k` has seed `seed + k`): an
/// error naming both options when it would pass `u64::MAX` (never a wrap to seed 0).
pub fn last_seed(seed: u64, runs: usize) -> Result<u64, String> {
    u64::try_from(runs.saturating_sub(1))
        .ok()
        .and_then(|k| seed.checked_add(k))
        .ok_or_else(|| {
            format!(
                "--seed {seed} with --runs {runs}: the last run's seed would pass {} (run k has seed SEED + k); give a smaller --seed",
                u64::MAX
            )
        })
}

/// One run's result.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RunResult {
    /// Its seed.
    pub seed: u64,
    /// FPUs in its grid.
    pub fpus: usize,
    /// Faults injected, by kind word ([`generate::FAULT_KINDS`], and `crash`).
    pub faults: Vec<&'static str>,
    /// Operations after the move.
    pub operations: Vec<String>,
    /// The move's result class (`error` when the run itself could not go on).
    pub result: String,
    /// Broken invariants.
    pub violations: Vec<Violation>,
    /// Virtual seconds.
    pub virtual_s: f64,
    /// Wall seconds.
    pub wall_s: f64,
}

impl RunResult {
    /// The invariant kinds it broke, each once.
    pub fn kinds(&self) -> Vec<Kind> {
        let mut k: Vec<Kind> = self.violations.iter().map(|v| v.kind).collect();
        k.sort();
        k.dedup();
        k
    }
}

/// A failing run after shrinking.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Shrunk {
    /// The run's seed.
    pub seed: u64,
    /// The invariant it breaks.
    pub kind: Kind,
    /// Candidates run while shrinking.
    pub tried: usize,
    /// The file written, if any.
    pub file: Option<PathBuf>,
    /// FPUs and faults left.
    pub fpus: usize,
    /// Faults left.
    pub faults: usize,
}

/// A whole campaign.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Campaign {
    /// Every run, by seed.
    pub runs: Vec<RunResult>,
    /// Failing runs, shrunk.
    pub shrunk: Vec<Shrunk>,
    /// Wall seconds of the runs (shrinking excluded).
    pub wall_s: f64,
    /// Threads used.
    pub jobs: usize,
}

impl Campaign {
    /// Runs that broke an invariant.
    pub fn failing(&self) -> impl Iterator<Item = &RunResult> {
        self.runs.iter().filter(|r| !r.violations.is_empty())
    }
}

/// Runs a scenario under the run rules: in its own virtual-time runtime, a panic caught
/// and reported, a virtual deadline.
pub fn run_scenario(s: &Scenario, deadline: Duration) -> (Outcome, Vec<Violation>) {
    let text = toml::to_string(s).unwrap_or_default();
    let attempt = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let runtime = fps_app::observe::virtual_runtime().map_err(|e| e.to_string())?;
        runtime.block_on(async {
            let run = fps_app::scenario::run::run(s, &text, Path::new("."), false);
            match tokio::time::timeout(deadline, run).await {
                Ok(r) => r.map(|(o, _)| Some(o)),
                Err(_) => Ok(None),
            }
        })
    }));
    let failed = |kind, detail: String| {
        let v = vec![Violation { kind, detail }];
        let o = Outcome {
            name: s.name.clone(),
            result: "error".into(),
            violations: v.clone(),
            ..Outcome::default()
        };
        (o, v)
    };
    match attempt {
        Ok(Ok(Some(o))) => {
            let v = o.violations.clone();
            (o, v)
        }
        Ok(Ok(None)) => failed(
            Kind::Hang,
            format!(
                "the run passed its deadline of {} s of virtual time",
                deadline.as_secs()
            ),
        ),
        Ok(Err(e)) => failed(Kind::NoWayForward, format!("the run stopped: {e}")),
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "a panic".into());
            failed(Kind::Panic, what)
        }
    }
}

/// The campaign's judgement of one run: the invariants, and (since every lasting fault
/// is healed) getting back to KNOWN, SAFE and INITIALISED.
pub fn judge(s: &Scenario, deadline: Duration) -> (Outcome, Vec<Violation>) {
    let (o, mut v) = run_scenario(s, deadline);
    if o.result != "error" && !o.recovered {
        v.push(Violation {
            kind: Kind::NoWayForward,
            detail: format!(
                "every fault was healed, yet the grid is not KNOWN, SAFE and INITIALISED at \
                 the end: {}",
                o.recovery_error.as_deref().unwrap_or("no error given")
            ),
        });
    }
    (o, v)
}

fn result_of(space: &Space, seed: u64, deadline: Duration) -> RunResult {
    let s = generate::scenario(space, seed);
    let started = Instant::now();
    let (o, violations) = judge(&s, deadline);
    let mut faults: Vec<&'static str> = s
        .faults
        .iter()
        .filter_map(|l| generate::kind_of(l))
        .collect();
    if s.crash.is_some() || s.then.iter().any(|t| t.crash_after_ms.is_some()) {
        faults.push("crash");
    }
    RunResult {
        seed,
        fpus: s.grid.fpus.unwrap_or(space.layout.units.len()),
        faults,
        operations: s.then.iter().map(|t| t.op.clone()).collect(),
        result: o.result,
        violations,
        virtual_s: o.virtual_s,
        wall_s: started.elapsed().as_secs_f64(),
    }
}

/// Runs a campaign; `progress` hears of every finished run (done, of, the run).
pub fn campaign(o: &Options, progress: impl Fn(usize, usize, &RunResult)) -> Campaign {
    let started = Instant::now();
    let next = Arc::new(AtomicUsize::new(0));
    let in_flight: Arc<Mutex<BTreeMap<u64, Instant>>> = Arc::default();
    let (tx, rx) = mpsc::channel::<RunResult>();
    let jobs = o.jobs.clamp(1, o.runs.max(1));
    for _ in 0..jobs {
        let (next, in_flight, tx) = (next.clone(), in_flight.clone(), tx.clone());
        let (space, runs, seed, deadline) = (o.space.clone(), o.runs, o.seed, o.deadline);
        std::thread::spawn(move || {
            loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                if k >= runs {
                    break;
                }
                // (`last_seed` checked at the start: no run's seed wraps.)
                let Some(s) = seed.checked_add(k as u64) else {
                    break;
                };
                in_flight
                    .lock()
                    .expect("in flight")
                    .insert(s, Instant::now());
                let r = result_of(&space, s, deadline);
                in_flight.lock().expect("in flight").remove(&s);
                if tx.send(r).is_err() {
                    break;
                }
            }
        });
    }
    drop(tx);
    let mut runs = Vec::with_capacity(o.runs);
    let mut abandoned = std::collections::BTreeSet::new();
    while runs.len() < o.runs {
        match rx.recv_timeout(Duration::from_millis(500)) {
            Ok(r) => {
                progress(runs.len() + 1, o.runs, &r);
                runs.push(r);
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {
                // A run stuck in wall time never yields to the virtual deadline: report it
                // as a hang; its thread is lost (the process ends with the campaign).
                let stuck: Vec<u64> = in_flight
                    .lock()
                    .expect("in flight")
                    .iter()
                    .filter(|(s, t)| t.elapsed() > o.wall_limit && !abandoned.contains(*s))
                    .map(|(s, _)| *s)
                    .collect();
                for s in stuck {
                    abandoned.insert(s);
                    let r = RunResult {
                        seed: s,
                        fpus: 0,
                        faults: Vec::new(),
                        operations: Vec::new(),
                        result: "error".into(),
                        violations: vec![Violation {
                            kind: Kind::Hang,
                            detail: format!(
                                "no end after {} s of wall time",
                                o.wall_limit.as_secs()
                            ),
                        }],
                        virtual_s: 0.0,
                        wall_s: o.wall_limit.as_secs_f64(),
                    };
                    progress(runs.len() + 1, o.runs, &r);
                    runs.push(r);
                }
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
    }
    runs.sort_by_key(|r| r.seed);
    let wall_s = started.elapsed().as_secs_f64();
    let mut c = Campaign {
        runs,
        shrunk: Vec::new(),
        wall_s,
        jobs,
    };
    if o.shrink_budget > 0 {
        c.shrunk = shrink_failures(o, &c);
    }
    c
}

/// Shrinks the first failing run of each invariant kind (and writes it, with `o.out`).
fn shrink_failures(o: &Options, c: &Campaign) -> Vec<Shrunk> {
    let mut done: Vec<Kind> = Vec::new();
    let mut out = Vec::new();
    for r in c.failing() {
        for kind in r.kinds() {
            // (A run lost to a wall-clock hang cannot be run again here.)
            if done.contains(&kind) || r.fpus == 0 {
                continue;
            }
            done.push(kind);
            let s = generate::scenario(&o.space, r.seed);
            let (small, tried) = shrink::shrink(&s, kind, o.shrink_budget, |cand| {
                let (_, v) = judge(cand, o.deadline);
                v.iter().map(|v| v.kind).collect()
            });
            let file = o
                .out
                .as_ref()
                .and_then(|dir| write_case(dir, r.seed, kind, &small, o.deadline).ok());
            out.push(Shrunk {
                seed: r.seed,
                kind,
                tried,
                file,
                fpus: small.grid.fpus.unwrap_or(o.space.layout.units.len()),
                faults: small.faults.len(),
            });
        }
    }
    out
}

/// Writes a shrunk case as a scenario whose expectations are what it does, so that
/// `fps scenario` fails it on the broken invariant alone.
pub fn write_case(
    dir: &Path,
    seed: u64,
    kind: Kind,
    s: &Scenario,
    deadline: Duration,
) -> Result<PathBuf, String> {
    let (o, v) = judge(s, deadline);
    let mut s = s.clone();
    s.name = format!("campaign seed {seed}: {}", kind.word());
    s.description = v
        .iter()
        .map(|v| v.to_string())
        .collect::<Vec<_>>()
        .join("\n");
    s.expect = Expect::of(&o);
    // (What must happen: with every fault healed, the grid gets back.)
    s.expect.recovered = true;
    if o.result == "error" {
        // (The run could not go on: no move result to expect; `fps scenario` reports
        // the error itself.)
        s.expect.result = "ok".into();
    }
    let text = toml::to_string(&s).map_err(|e| e.to_string())?;
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let path = dir.join(format!("campaign-{seed}-{}.toml", kind.word()));
    std::fs::write(&path, text).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> Space {
        Space {
            layout: focal_plane::grid::moons_like(),
            min_fpus: 7,
            max_fpus: 7,
            max_faults: 0,
            max_steps: 0,
        }
    }

    #[test]
    fn a_run_past_its_virtual_deadline_is_a_hang() {
        let s = generate::scenario(&small(), 3);
        let (o, v) = run_scenario(&s, Duration::from_millis(200));
        assert_eq!(o.result, "error");
        assert_eq!(v.len(), 1);
        assert_eq!(v[0].kind, Kind::Hang, "{v:?}");
    }

    #[test]
    fn a_calm_run_breaks_nothing_and_recovers() {
        let s = generate::scenario(&small(), 3);
        assert!(s.faults.is_empty() && s.then.is_empty());
        let (o, v) = judge(&s, Duration::from_secs(3600));
        assert!(v.is_empty(), "{v:?}");
        assert!(o.recovered);
    }

    #[test]
    fn a_written_case_expects_what_the_run_did_and_a_recovery() {
        let dir = tempfile::tempdir().unwrap();
        let s = generate::scenario(&small(), 4);
        let path = write_case(
            dir.path(),
            4,
            Kind::LostTrack,
            &s,
            Duration::from_secs(3600),
        )
        .unwrap();
        let (back, _) = fps_app::scenario::check::load(&path).unwrap();
        assert_eq!(back.name, "campaign seed 4: lost-track");
        assert!(back.expect.recovered);
        let (o, _) = judge(&back, Duration::from_secs(3600));
        assert_eq!(back.expect.result, o.result);
    }
}
