//! One campaign run from one seed: a grid, an operation sequence and a schedule of
//! faults, as a scenario (so a failing run is a file `fps scenario` replays). Every
//! fault that lasts is healed — at a later time, or when the move returns — so a run
//! that does not end KNOWN, SAFE and INITIALISED has found a state without a way out.

use focal_plane::canmap::{BUSES_PER_GATEWAY, CanAddress};
use focal_plane::layout::Layout;
use focal_plane::neighbours::Neighbours;
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use fps_app::scenario::{
    CalibrateSpec, Crash, Expect, GridSpec, MotionSpec, Scenario, Step, TargetsSpec,
};

/// What a campaign may draw from.
#[derive(Debug, Clone)]
pub struct Space {
    /// The full layout runs take their central FPUs from.
    pub layout: Layout,
    /// Smallest grid drawn (7 leaves the draw as it is; more, e.g. 381 for grids of two
    /// gateways where trigger faults can happen, draws those below it again uniformly).
    pub min_fpus: usize,
    /// Largest grid drawn (at most the layout's size).
    pub max_fpus: usize,
    /// Most faults in one run.
    pub max_faults: usize,
    /// Most operations after the move.
    pub max_steps: usize,
}

/// The fault kinds a campaign injects, by the words its summary uses.
pub const FAULT_KINDS: [&str; 13] = [
    "contact",
    "power-fpu",
    "power-bus",
    "power-gateway",
    "power-grid",
    "stuck",
    "step-loss",
    "frame-loss",
    "corruption",
    "broken-trigger",
    "trigger-delay",
    "can-overflow",
    "tcp-disconnect",
];

/// The run of `seed`.
pub fn scenario(space: &Space, seed: u64) -> Scenario {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let max = space.max_fpus.min(space.layout.units.len());
    let mut n = grid_size(&mut rng, max);
    // (Drawn again only below the minimum: with the default the runs of a seed stay
    // what they were.)
    if n < space.min_fpus {
        n = rng.random_range(space.min_fpus.min(max)..=max);
    }
    let layout = space.layout.central(n);
    let mut s = Scenario {
        name: format!("campaign run {seed}"),
        description: String::new(),
        grid: GridSpec {
            fpus: (n < space.layout.units.len()).then_some(n),
            layout: None,
            seed: rng.random_range(1..1_000_000),
        },
        motion: motion(&mut rng),
        broken: Vec::new(),
        faults: Vec::new(),
        after_move: Vec::new(),
        finally: Vec::new(),
        crash: None,
        then: Vec::new(),
        expect: Expect::calm(),
    };
    if rng.random_bool(0.1) {
        s.broken.push(rng.random_range(0..n));
    }
    let faults = rng.random_range(0..=space.max_faults);
    let reach = Neighbours::of(&layout).reach;
    for _ in 0..faults {
        add_fault(&mut rng, &mut s, n, &reach);
    }
    if rng.random_bool(0.15) {
        s.crash = Some(Crash {
            after_ms: rng.random_range(50..20_000),
        });
    }
    let steps = rng.random_range(0..=space.max_steps);
    for _ in 0..steps {
        s.then.push(step(&mut rng));
    }
    // Drawn last, so the rest of a seed's run is what it was before the controller
    // halted moves on a contact: a fifth of the runs let the cascades happen.
    s.motion.run_on_contact = rng.random_bool(0.2);
    s
}

/// Mostly small grids (fast, and most faults are local), now and then a large one.
fn grid_size(rng: &mut impl Rng, max: usize) -> usize {
    let (lo, hi) = match rng.random_range(0..100) {
        0..60 => (7, 37),
        60..85 => (38, 200),
        85..95 => (201, 760),
        _ => (max, max),
    };
    let hi = hi.min(max);
    let lo = lo.min(hi);
    rng.random_range(lo..=hi)
}

fn motion(rng: &mut impl Rng) -> MotionSpec {
    if rng.random_bool(0.5) {
        MotionSpec {
            targets: Some(TargetsSpec {
                density: rng.random_range(2.0_f64..30.0).round(),
                seed: rng.random_range(1..10_000),
                planner: if rng.random_bool(0.85) {
                    "scrooge".into()
                } else {
                    "dnf".into()
                },
            }),
            calibrate: None,
            run_on_contact: false,
        }
    } else {
        MotionSpec {
            targets: None,
            calibrate: Some(turn(rng)),
            run_on_contact: false,
        }
    }
}

/// A calibration turn from the datum (alpha starts at its lower end).
fn turn(rng: &mut impl Rng) -> CalibrateSpec {
    CalibrateSpec {
        alpha_deg: rng.random_range(5..120) as f64,
        beta_deg: rng.random_range(-60..90) as f64,
    }
}

fn step(rng: &mut impl Rng) -> Step {
    let mut s = match rng.random_range(0..5) {
        0 => Step {
            op: "observe".into(),
            density: Some(rng.random_range(2.0_f64..30.0).round()),
            seed: Some(rng.random_range(1..10_000)),
            ..Step::default()
        },
        1 => Step {
            op: "reverse".into(),
            ..Step::default()
        },
        2 => {
            let t = turn(rng);
            Step {
                op: "calibrate".into(),
                alpha_deg: Some(t.alpha_deg),
                beta_deg: Some(t.beta_deg),
                ..Step::default()
            }
        }
        3 => Step {
            op: "recover".into(),
            ..Step::default()
        },
        _ => Step {
            op: "datum".into(),
            ..Step::default()
        },
    };
    if rng.random_bool(0.08) {
        s.crash_after_ms = Some(rng.random_range(50..15_000));
    }
    s
}

/// A fault of a random kind at a random time, and (if it lasts) its healing.
fn add_fault(rng: &mut impl Rng, s: &mut Scenario, n: usize, reach: &[Vec<usize>]) {
    let gateways = CanAddress::gateways_for(n);
    let fpu = rng.random_range(0..n);
    let arm = if rng.random_bool(0.5) {
        "alpha"
    } else {
        "beta"
    };
    let bus_of = |f: usize| {
        let a = CanAddress::of(f).expect("a grid's FPU has an address");
        a.gateway as usize * BUSES_PER_GATEWAY + a.bus as usize
    };
    let (fault, heal): (String, Option<String>) = match FAULT_KINDS[rng.random_range(0..13)] {
        "contact" if !reach[fpu].is_empty() => {
            let other = reach[fpu][rng.random_range(0..reach[fpu].len())];
            (
                format!("contact {fpu} {other}"),
                Some(format!("release {fpu} {other}")),
            )
        }
        "contact" => return,
        "power-fpu" => power(&format!("fpu {fpu}")),
        "power-bus" => {
            let a = CanAddress::of(fpu).expect("address");
            power(&format!("bus {} {}", a.gateway, a.bus))
        }
        "power-gateway" => power(&format!("gateway {}", rng.random_range(0..gateways))),
        "power-grid" => power("grid"),
        "stuck" => (
            format!("stuck {fpu} {arm}"),
            Some(format!("unstick {fpu} {arm}")),
        ),
        "step-loss" => (
            format!("step-loss {fpu} {arm} {}", rng.random_range(2..50)),
            Some(format!("step-loss {fpu} {arm} 0")),
        ),
        "frame-loss" => {
            let bus = bus_of(fpu);
            (
                format!("frame-loss {bus} {:.2}", rng.random_range(0.01..0.3)),
                Some(format!("frame-loss {bus} 0")),
            )
        }
        "corruption" => {
            let bus = bus_of(fpu);
            (
                format!("corruption {bus} {:.3}", rng.random_range(0.001..0.05)),
                Some(format!("corruption {bus} 0")),
            )
        }
        "broken-trigger" if gateways > 1 => {
            let g = rng.random_range(1..gateways);
            (
                format!("broken-trigger {g}"),
                Some(format!("mend-trigger {g}")),
            )
        }
        "trigger-delay" if gateways > 1 => {
            let g = rng.random_range(1..gateways);
            (
                format!("trigger-delay {g} {}", rng.random_range(100..5_000)),
                Some(format!("trigger-delay {g} 0")),
            )
        }
        "broken-trigger" | "trigger-delay" => return,
        "can-overflow" => (format!("can-overflow {fpu}"), None),
        _ => (
            format!("tcp-disconnect {}", rng.random_range(0..gateways)),
            None,
        ),
    };
    // When: a time into the run (upload included), or after the motion started.
    let (when, at) = if rng.random_bool(0.5) {
        let t = rng.random_range(0..30_000u64);
        (format!("at {t}"), Some(t))
    } else {
        (format!("on 2+{}", rng.random_range(0..6_000)), None)
    };
    debug_assert_eq!(heal, heal_of(&fault));
    s.faults.push(format!("{when} {fault}"));
    if let Some(heal) = heal {
        match at {
            Some(t) if rng.random_bool(0.5) => s
                .faults
                .push(format!("at {} {heal}", t + rng.random_range(100..10_000))),
            _ if rng.random_bool(0.5) => s.after_move.push(heal.clone()),
            _ => {}
        }
        // Whatever happened before, everything is healed before the last way home.
        if !s.finally.contains(&heal) {
            s.finally.push(heal);
        }
    }
}

/// The fault kind a script line injects (`None` for the lines that heal).
pub fn kind_of(line: &str) -> Option<&'static str> {
    let w: Vec<&str> = line.split_whitespace().collect();
    let kind = match (w.get(2).copied()?, w.get(3).copied()) {
        ("power-off", Some("fpu")) => "power-fpu",
        ("power-off", Some("bus")) => "power-bus",
        ("power-off", Some("gateway")) => "power-gateway",
        ("power-off", Some("grid")) => "power-grid",
        ("step-loss", _) if w.get(5) == Some(&"0") => return None,
        ("frame-loss" | "corruption" | "trigger-delay", _) if w.last() == Some(&"0") => {
            return None;
        }
        (k, _) => FAULT_KINDS.iter().find(|&&f| f == k).copied()?,
    };
    Some(kind)
}

/// The fault-script words that end a lasting fault (`fault` without its time), or
/// `None` for a fault that is over once it happened (a CAN overflow, a dropped
/// connection).
pub fn heal_of(fault: &str) -> Option<String> {
    let w: Vec<&str> = fault.split_whitespace().collect();
    let rest = w.get(1..).unwrap_or(&[]).join(" ");
    let but_last = w.get(1..w.len().saturating_sub(1)).unwrap_or(&[]).join(" ");
    Some(match *w.first()? {
        "contact" => format!("release {rest}"),
        "power-off" => format!("power-on {rest}"),
        "stuck" => format!("unstick {rest}"),
        "broken-trigger" => format!("mend-trigger {rest}"),
        "step-loss" | "frame-loss" | "corruption" | "trigger-delay" => {
            format!("{} {but_last} 0", w[0])
        }
        _ => return None,
    })
}

fn power(scope: &str) -> (String, Option<String>) {
    (
        format!("power-off {scope}"),
        Some(format!("power-on {scope}")),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn space() -> Space {
        Space {
            layout: focal_plane::grid::moons_like(),
            min_fpus: 7,
            max_fpus: 1062,
            max_faults: 4,
            max_steps: 3,
        }
    }

    #[test]
    fn a_minimum_grid_size_keeps_every_run_at_or_above_it() {
        let wide = Space {
            min_fpus: 381,
            ..space()
        };
        let mut two_gateways = 0;
        for seed in 0..100 {
            let s = scenario(&wide, seed);
            let n = s.grid.fpus.unwrap_or(1062);
            assert!(n >= 381, "seed {seed}: {n} FPUs");
            two_gateways += usize::from(
                s.faults
                    .iter()
                    .any(|f| f.contains("trigger-delay") || f.contains("broken-trigger")),
            );
        }
        assert!(two_gateways > 0, "trigger faults happen on such grids");
        // The default minimum draws what it always drew: seed 400072 was the full grid
        // on simulator seed 998081 before there was a minimum.
        let before = scenario(&space(), 400072);
        assert_eq!((before.grid.fpus, before.grid.seed), (None, 998081));
    }

    #[test]
    fn every_lasting_fault_has_its_heal_in_finally() {
        for seed in 0..200 {
            let s = scenario(&space(), seed);
            for line in &s.faults {
                let fault: Vec<&str> = line.split_whitespace().skip(2).collect();
                let fault = fault.join(" ");
                if kind_of(line).is_none() {
                    continue;
                }
                if let Some(heal) = heal_of(&fault) {
                    assert!(
                        s.finally.contains(&heal),
                        "seed {seed}: {line} without {heal}"
                    );
                }
            }
        }
        assert_eq!(
            heal_of("step-loss 3 beta 7").as_deref(),
            Some("step-loss 3 beta 0")
        );
        assert_eq!(
            heal_of("power-off bus 1 2").as_deref(),
            Some("power-on bus 1 2")
        );
        assert_eq!(heal_of("can-overflow 4"), None);
    }

    #[test]
    fn a_seed_always_gives_the_same_run_and_seeds_differ() {
        let a = toml::to_string(&scenario(&space(), 7)).unwrap();
        let b = toml::to_string(&scenario(&space(), 7)).unwrap();
        assert_eq!(a, b);
        let c = toml::to_string(&scenario(&space(), 8)).unwrap();
        assert_ne!(a, c);
    }

    #[test]
    fn every_generated_run_is_a_valid_scenario() {
        for seed in 0..300 {
            let s = scenario(&space(), seed);
            let text = toml::to_string(&s).unwrap();
            let back = fps_app::scenario::parse(&text)
                .unwrap_or_else(|e| panic!("seed {seed}: {e}\n{text}"));
            fps_app::scenario::check::check(&back, std::path::Path::new("."))
                .unwrap_or_else(|e| panic!("seed {seed}: {e}\n{text}"));
        }
    }

    #[test]
    fn the_runs_cover_every_fault_kind_and_operation() {
        let mut words = String::new();
        for seed in 0..400 {
            let s = scenario(&space(), seed);
            words += &s.faults.join("\n");
            for t in &s.then {
                words += &format!("\nop {}", t.op);
            }
            if s.crash.is_some() {
                words += "\ncrash";
            }
        }
        for w in [
            "contact",
            "power-off fpu",
            "power-off bus",
            "power-off gateway",
            "power-off grid",
            "stuck",
            "step-loss",
            "frame-loss",
            "corruption",
            "broken-trigger",
            "trigger-delay",
            "can-overflow",
            "tcp-disconnect",
            "op observe",
            "op reverse",
            "op calibrate",
            "op recover",
            "op datum",
            "crash",
        ] {
            assert!(words.contains(w), "no `{w}` in 400 runs");
        }
    }
}
