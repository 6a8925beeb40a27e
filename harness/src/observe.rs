//! A full observation on the simulated grid in virtual time: initialise (ping, serial
//! numbers), datum, conflict check, plan, verify, upload, SYNC execute, metrology check,
//! reverse, execute — the grid driver speaking the real protocol to the simulator's
//! gateways, the clock advanced by the simulation.

use std::time::Instant;

use controller::driver::{Driver, DriverConfig, GridState};
use controller::plan::pathfile::Outcome;
use controller::plan::problem::Why;
use controller::plan::{Goal, Plan, Problem};
use focal_plane::targets::TargetSet;
use fpu_firmware::wire::Request;
use gateway_sim::{Grid, GridConfig};
use serde::Serialize;

use crate::setup::{Instrument, Planner};

/// Simulator ticks per millisecond (100 ns ticks).
const MS: u64 = 10_000;

/// Options of an observation.
#[derive(Debug, Clone, Copy)]
pub struct ObserveOptions {
    /// Which planner.
    pub planner: Planner,
    /// Seed of the simulator and the planner.
    pub seed: u64,
    /// Metrology noise (mm, 1σ).
    pub metrology_sigma_mm: f64,
    /// A fibre within this of its target counts as on target (mm).
    pub on_target_mm: f64,
}

impl Default for ObserveOptions {
    fn default() -> Self {
        ObserveOptions {
            planner: Planner::Scrooge,
            seed: 1,
            metrology_sigma_mm: 0.012,
            on_target_mm: 0.05,
        }
    }
}

/// Virtual time of each phase (s).
#[derive(Debug, Clone, Default, Serialize)]
pub struct Phases {
    /// Ping and serial numbers of every FPU.
    pub initialise: f64,
    /// Datum search.
    pub datum: f64,
    /// Waveform upload.
    pub upload: f64,
    /// The move to the targets.
    pub execute: f64,
    /// Reverse and the move back.
    pub reverse: f64,
    /// All of them.
    pub total: f64,
}

/// What the metrology camera saw after the move.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Metrology {
    /// FPUs the plan put on target.
    pub measured: usize,
    /// Of those, within the on-target tolerance.
    pub on_target: usize,
    /// Mean fibre-to-target distance (µm).
    pub mean_um: f64,
    /// Largest fibre-to-target distance (µm).
    pub max_um: f64,
}

/// The result of an observation.
#[derive(Debug, Clone, Serialize)]
pub struct Observation {
    /// Layout source.
    pub layout: String,
    /// FPUs in the grid.
    pub fpus: usize,
    /// Planner used.
    pub planner: Planner,
    /// Seed.
    pub seed: u64,
    /// Targets in the set.
    pub targets: usize,
    /// Targets dropped by the conflict check.
    pub conflict_rejected: usize,
    /// Targets out of reach.
    pub unreachable: usize,
    /// FPUs planned for.
    pub planned: usize,
    /// FPUs the plan puts on target.
    pub reached: usize,
    /// XSWITCH pairs with both fibres on target, of all pairs (if any).
    pub pairs: Option<(usize, usize)>,
    /// Segments of the move.
    pub segments: usize,
    /// Planning wall time (s).
    pub planning_s: f64,
    /// Verification wall time (s).
    pub verification_s: f64,
    /// Virtual time of each phase.
    pub virtual_s: Phases,
    /// Wall time of the whole observation (s).
    pub wall_s: f64,
    /// Metrology after the move.
    pub metrology: Metrology,
    /// Contacts the simulated world saw (must be 0).
    pub contacts: usize,
    /// FPUs back at step counts 0 / 0 after the reverse move.
    pub back_at_datum: usize,
    /// Driver time-outs.
    pub timeouts: u32,
}

/// Why an observation stopped.
#[derive(Debug, Clone)]
pub struct ObserveError(pub String);

impl std::fmt::Display for ObserveError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ObserveError {}

/// The driver and the simulated grid, joined byte for byte in virtual time.
pub struct VirtualLink {
    /// The controller's driver.
    pub driver: Driver,
    /// The simulated grid.
    pub grid: Grid,
}

impl VirtualLink {
    /// Moves bytes both ways in 1 ms steps until the driver has nothing pending (or
    /// `limit_ms` passed); returns the virtual milliseconds spent.
    pub fn run_until_idle(&mut self, limit_ms: u64) -> u64 {
        run_until_idle(&mut self.driver, &mut self.grid, limit_ms)
    }

    fn expect(&self, phase: &str, state: GridState) -> Result<(), ObserveError> {
        let s = self.driver.summary();
        if s == state {
            Ok(())
        } else {
            Err(ObserveError(format!(
                "{phase}: the grid is {s:?}, expected {state:?}"
            )))
        }
    }
}

/// Joins a driver and a grid in virtual time: bytes move both ways in 1 ms steps until
/// the driver has nothing pending (or `limit_ms` passed); returns the virtual
/// milliseconds spent.
pub fn run_until_idle(d: &mut Driver, g: &mut Grid, limit_ms: u64) -> u64 {
    let start = g.now;
    loop {
        for gw in 0..d.gateways() {
            let out = d.take_outgoing(gw);
            if !out.is_empty() {
                g.client_send(gw, &out);
            }
        }
        g.advance(MS);
        for gw in 0..d.gateways() {
            let bytes = g.client_take(gw);
            d.receive(gw, &bytes);
        }
        d.set_time(g.now / MS);
        d.expire();
        if d.idle() || (g.now - start) / MS >= limit_ms {
            return (g.now - start) / MS;
        }
    }
}

/// Runs a full observation of `set` on a simulated grid of `inst`'s layout.
pub fn observe(
    inst: &Instrument,
    set: &TargetSet,
    options: &ObserveOptions,
) -> Result<(Observation, Problem, Plan), ObserveError> {
    let wall = Instant::now();
    let n = inst.layout.units.len();
    let config = GridConfig {
        seed: options.seed,
        ..GridConfig::default()
    };
    let grid = Grid::new(inst.layout.clone(), config).map_err(|e| ObserveError(e.to_string()))?;
    let mut link = VirtualLink {
        driver: Driver::new(DriverConfig::new(n)),
        grid,
    };
    let mut phases = Phases::default();
    let secs = |ms: u64| ms as f64 / 1000.0;

    link.driver.connect();
    for f in 0..n {
        link.driver.send(f, Request::PingFpu);
        link.driver.send(f, Request::ReadSerialNumber);
    }
    phases.initialise = secs(link.run_until_idle(10_000));
    link.expect("initialise", GridState::Uninitialized)?;
    for f in 0..n {
        link.driver.send(f, Request::FindDatum(Default::default()));
    }
    phases.datum = secs(link.run_until_idle(120_000));
    link.expect("datum", GridState::AtDatum)?;

    let problem = inst.problem(set);
    let plan = inst
        .plan(&problem, options.planner, options.seed)
        .map_err(|e| ObserveError(format!("planning: {e}")))?;

    let table: Vec<(usize, &[[i32; 2]])> = plan
        .mv
        .waveforms
        .iter()
        .enumerate()
        .map(|(f, w)| (f, w.as_slice()))
        .collect();
    link.driver.upload(&table).map_err(|(f, seg, steps)| {
        ObserveError(format!(
            "FPU {}: segment {seg} has {steps} steps, more than the protocol carries",
            inst.layout.units[f].id
        ))
    })?;
    phases.upload = secs(link.run_until_idle(60_000));
    if plan.mv.segments() > 0 {
        link.expect("upload", GridState::ReadyForward)?;
    }
    link.driver.sync(1);
    phases.execute = secs(link.run_until_idle(120_000));
    link.expect("execute", GridState::Finished)?;
    let end = {
        let net = plan.mv.net();
        (0..n)
            .map(|i| {
                [
                    problem.start[i][0] + net[i][0],
                    problem.start[i][1] + net[i][1],
                ]
            })
            .collect::<Vec<_>>()
    };
    if let Some(f) = (0..n).find(|&f| link.driver.fpus[f].steps != end[f]) {
        return Err(ObserveError(format!(
            "FPU {} reports step counts {:?}, the plan ends at {:?}",
            inst.layout.units[f].id, link.driver.fpus[f].steps, end[f]
        )));
    }

    let seen = link.grid.metrology(options.metrology_sigma_mm);
    let mut m = Metrology::default();
    let mut sum = 0.0;
    for (i, at) in seen.iter().enumerate() {
        if let (Goal::Target { point, .. }, Outcome::Reached) =
            (problem.goals[i], plan.results[i].outcome)
        {
            let d = at.distance(point) * 1000.0;
            m.measured += 1;
            sum += d;
            m.max_um = m.max_um.max(d);
            m.on_target += usize::from(d <= options.on_target_mm * 1000.0);
        }
    }
    m.mean_um = if m.measured > 0 {
        sum / m.measured as f64
    } else {
        0.0
    };

    let t = link.grid.now;
    for f in 0..n {
        link.driver.send(f, Request::ReverseMotion);
    }
    link.run_until_idle(10_000);
    link.driver.sync(1);
    link.run_until_idle(120_000);
    phases.reverse = (link.grid.now - t) as f64 / MS as f64 / 1000.0;
    link.expect("reverse", GridState::Finished)?;
    phases.total = link.grid.now as f64 / MS as f64 / 1000.0;

    let count = |w: Why| problem.rejected.iter().filter(|r| **r == Some(w)).count();
    let obs = Observation {
        layout: inst.layout.source.clone(),
        fpus: n,
        planner: options.planner,
        seed: options.seed,
        targets: set.targets.len(),
        conflict_rejected: count(Why::TargetConflict),
        unreachable: count(Why::OutOfReach),
        planned: problem.assigned(),
        reached: plan.reached(),
        pairs: plan.pairs(&inst.layout, set),
        segments: plan.mv.segments(),
        planning_s: plan.planning.as_secs_f64(),
        verification_s: plan.verification.as_secs_f64(),
        virtual_s: phases,
        wall_s: wall.elapsed().as_secs_f64(),
        metrology: m,
        contacts: link.grid.world.contacts.len(),
        back_at_datum: link
            .driver
            .fpus
            .iter()
            .filter(|f| f.steps == [0, 0])
            .count(),
        timeouts: link.driver.fpus.iter().map(|f| f.timeouts).sum(),
    };
    Ok((obs, problem, plan))
}
