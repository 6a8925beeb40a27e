//! Shrinking a failing run to a small case that fails the same way: fewer faults, fewer
//! operations, fewer FPUs, shorter moves — each candidate kept only if it still breaks
//! the same invariant (greedy, like a property-testing shrinker, in a bounded number of
//! runs since each one is a whole simulation).

use super::generate::{heal_of, kind_of};
use fps_app::scenario::Scenario;
use fps_app::scenario::invariants::Kind;

/// Shrinks `s`, which `fails` says breaks `kind`; at most `budget` candidates are run.
/// Returns the smallest scenario found and how many candidates were tried.
pub fn shrink(
    s: &Scenario,
    kind: Kind,
    budget: usize,
    mut fails: impl FnMut(&Scenario) -> Vec<Kind>,
) -> (Scenario, usize) {
    let mut best = s.clone();
    let mut tried = 0;
    loop {
        let mut improved = false;
        for candidate in candidates(&best) {
            if tried >= budget {
                return (best, tried);
            }
            if !valid(&candidate) {
                continue;
            }
            tried += 1;
            if fails(&candidate).contains(&kind) {
                best = candidate;
                improved = true;
                break;
            }
        }
        if !improved {
            return (best, tried);
        }
    }
}

/// Smaller variants of `s`, the boldest first.
fn candidates(s: &Scenario) -> Vec<Scenario> {
    let mut out = Vec::new();
    let with = |f: &dyn Fn(&mut Scenario)| {
        let mut c = s.clone();
        f(&mut c);
        c
    };
    if !s.faults.is_empty() || !s.after_move.is_empty() {
        out.push(with(&|c| {
            c.faults.clear();
            c.after_move.clear();
            c.finally.clear();
        }));
    }
    if !s.then.is_empty() {
        out.push(with(&|c| c.then.clear()));
    }
    // A fault goes with its heals (a heal alone is never dropped: the fault would last
    // and the run fail for that reason alone).
    for k in 0..s.faults.len() {
        if kind_of(&s.faults[k]).is_some() {
            out.push(with(&|c| drop_fault(c, k)));
        }
    }
    for k in (0..s.then.len()).rev() {
        out.push(with(&|c| {
            c.then.truncate(k);
        }));
        out.push(with(&|c| {
            c.then.remove(k);
        }));
    }
    if s.crash.is_some() {
        out.push(with(&|c| c.crash = None));
    }
    for k in 0..s.then.len() {
        if s.then[k].crash_after_ms.is_some() {
            out.push(with(&|c| c.then[k].crash_after_ms = None));
        }
    }
    if !s.broken.is_empty() {
        out.push(with(&|c| c.broken.clear()));
    }
    let n = s.grid.fpus.unwrap_or(usize::MAX);
    for smaller in [7, 19, 37, n / 2] {
        if smaller >= 7 && smaller < n {
            out.push(with(&|c| c.grid.fpus = Some(smaller)));
        }
    }
    if let Some(k) = s.motion.calibrate
        && (k.alpha_deg.abs() > 5.0 || k.beta_deg.abs() > 5.0)
    {
        out.push(with(&|c| {
            if let Some(k) = c.motion.calibrate.as_mut() {
                k.alpha_deg = (k.alpha_deg / 2.0).round().max(5.0);
                k.beta_deg = (k.beta_deg / 2.0).round();
            }
        }));
    }
    if let Some(t) = &s.motion.targets
        && t.density > 2.0
    {
        out.push(with(&|c| {
            if let Some(t) = c.motion.targets.as_mut() {
                t.density = (t.density / 2.0).round().max(2.0);
            }
        }));
    }
    out
}

/// `s` without its `k`-th fault line and the heals no other fault needs.
fn drop_fault(s: &mut Scenario, k: usize) {
    let body = |line: &str| {
        line.split_whitespace()
            .skip(2)
            .collect::<Vec<_>>()
            .join(" ")
    };
    let line = s.faults.remove(k);
    let Some(heal) = heal_of(&body(&line)) else {
        return;
    };
    let needed = s
        .faults
        .iter()
        .any(|l| kind_of(l).is_some() && heal_of(&body(l)).as_ref() == Some(&heal));
    if needed {
        return;
    }
    s.faults.retain(|l| kind_of(l).is_some() || body(l) != heal);
    s.after_move.retain(|l| *l != heal);
    s.finally.retain(|l| *l != heal);
}

/// Whether a candidate is still a scenario its grid can run (a smaller grid may no
/// longer have the FPUs a fault names).
fn valid(s: &Scenario) -> bool {
    let Ok(text) = toml::to_string(s) else {
        return false;
    };
    fps_app::scenario::parse(&text)
        .and_then(|p| fps_app::scenario::check::check(&p, std::path::Path::new(".")))
        .is_ok()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::campaign::generate::{Space, scenario};

    /// A stand-in for a run: "fails" whenever a fault script names FPU 3 and the grid
    /// has at least 7 FPUs — the shrinker must keep exactly that and drop the rest.
    fn names_fpu_3(s: &Scenario) -> Vec<Kind> {
        let hit = s
            .faults
            .iter()
            .any(|l| l.split_whitespace().skip(3).any(|w| w == "3"));
        if hit { vec![Kind::LostTrack] } else { vec![] }
    }

    #[test]
    fn shrinks_to_the_one_fault_that_matters() {
        let space = Space {
            layout: focal_plane::grid::moons_like(),
            min_fpus: 7,
            max_fpus: 200,
            max_faults: 6,
            max_steps: 3,
        };
        let mut s = scenario(&space, 11);
        s.grid.fpus = Some(150);
        s.faults.push("at 100 stuck 3 alpha".into());
        s.faults.push("at 900 can-overflow 40".into());
        s.then.push(fps_app::scenario::Step {
            op: "datum".into(),
            ..Default::default()
        });
        let (small, tried) = shrink(&s, Kind::LostTrack, 500, names_fpu_3);
        assert!(tried > 0);
        assert_eq!(small.faults.len(), 1, "{:?}", small.faults);
        assert!(small.faults[0].contains(" 3"), "{:?}", small.faults);
        assert!(small.after_move.is_empty() && small.then.is_empty());
        let heals: Vec<&String> = small.finally.iter().collect();
        assert!(
            heals.len() <= 1,
            "only the kept fault's heal is left: {heals:?}"
        );
        assert_eq!(small.grid.fpus, Some(7), "FPU 3 exists on 7 FPUs");
        assert!(!names_fpu_3(&small).is_empty(), "it still fails");
    }

    #[test]
    fn a_budget_of_zero_leaves_the_run_as_it_was() {
        let space = Space {
            layout: focal_plane::grid::moons_like(),
            min_fpus: 7,
            max_fpus: 37,
            max_faults: 3,
            max_steps: 2,
        };
        let s = scenario(&space, 5);
        let (same, tried) = shrink(&s, Kind::Hang, 0, |_| vec![Kind::Hang]);
        assert_eq!(tried, 0);
        assert_eq!(
            toml::to_string(&same).unwrap(),
            toml::to_string(&s).unwrap()
        );
    }
}
