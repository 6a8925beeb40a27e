//! Checks of a parsed scenario against its grid, made when the file is read: a misspelt
//! expectation, an out-of-range number (NaN included) or a fault naming an FPU, bus or
//! gateway the grid does not have, or a contact between FPUs that are not neighbours, is
//! refused naming the key, instead of failing (or
//! hanging) after the scenario has run.

use std::path::Path;

use focal_plane::canmap::{BUSES_PER_GATEWAY, CanAddress};
use gateway_sim::{Fault, Scope};

use crate::bounds;
use crate::scenario::{STEP_OPS, Scenario, Step, expand};

/// The move results `expect.move` may name (see the format in [`crate::scenario`]).
pub const RESULTS: [&str; 14] = [
    "ok",
    "collision",
    "limit-breach",
    "timeout",
    "aborted",
    "no-connection",
    "can-overflow",
    "step-timing",
    "max-retries",
    "crash",
    "refused",
    "unverified",
    "driver",
    "controller",
];

/// Longest crash delay accepted (ms): an hour, far beyond any move.
pub const MAX_CRASH_MS: u64 = 3_600_000;

/// Checks `s`, whose layout paths are relative to `base`; the error starts with the key.
pub fn check(s: &Scenario, base: &Path) -> Result<(), String> {
    if !RESULTS.contains(&s.expect.result.as_str()) {
        return Err(format!(
            "[expect] move = \"{}\": not a result; one of {}",
            s.expect.result,
            RESULTS.join(", ")
        ));
    }
    if let Some(t) = &s.motion.targets {
        bounds::density(t.density).map_err(|e| format!("[motion] targets.density: {e}"))?;
    }
    if let Some(k) = &s.motion.calibrate {
        bounds::turn_deg(k.alpha_deg).map_err(|e| format!("[motion] calibrate.alpha_deg: {e}"))?;
        bounds::turn_deg(k.beta_deg).map_err(|e| format!("[motion] calibrate.beta_deg: {e}"))?;
    }
    if let Some(c) = &s.crash
        && c.after_ms > MAX_CRASH_MS
    {
        return Err(format!(
            "crash.after_ms: {} is outside 0..={MAX_CRASH_MS}",
            c.after_ms
        ));
    }
    for (k, step) in s.then.iter().enumerate() {
        check_step(step).map_err(|e| format!("then[{k}]: {e}"))?;
    }
    let layout = crate::scenario::layout_of(s, base)?;
    let n = layout.units.len();
    let fpu_ok = |key: &str, f: usize| {
        if f < n {
            Ok(())
        } else {
            Err(format!(
                "{key}: FPU {f} does not exist (the grid has FPUs 0..{n})"
            ))
        }
    };
    for &f in &s.broken {
        fpu_ok("broken", f)?;
    }
    if s.expect.unknown > n {
        return Err(format!(
            "[expect] unknown = {}: the grid has only {n} FPUs",
            s.expect.unknown
        ));
    }
    for (key, ids) in [
        ("[expect] named", &s.expect.named),
        (
            "[expect] metrology_corrected",
            &s.expect.metrology_corrected,
        ),
        ("[expect] fixed_unmoved", &s.expect.fixed_unmoved),
    ] {
        expand(ids, n).map_err(|e| format!("{key}: {e}"))?;
    }
    let gateways = CanAddress::gateways_for(n);
    let faults = crate::scenario::faults(s)?
        .into_iter()
        .map(|(_, f)| ("faults", f));
    let after = crate::scenario::after_move(s)?
        .into_iter()
        .map(|f| ("after_move", f));
    let last = crate::scenario::finally(s)?
        .into_iter()
        .map(|f| ("finally", f));
    for (key, fault) in faults.chain(after).chain(last) {
        for f in fpus_of(&fault) {
            fpu_ok(key, f)?;
        }
        if let Some(g) = gateway_of(&fault).filter(|&g| g >= gateways) {
            return Err(format!(
                "{key}: gateway {g} does not exist ({n} FPUs are on gateways 0..{gateways})"
            ));
        }
        if let Some(b) = bus_of(&fault).filter(|&b| b >= gateways * BUSES_PER_GATEWAY) {
            return Err(format!(
                "{key}: bus {b} does not exist (the grid has buses 0..{})",
                gateways * BUSES_PER_GATEWAY
            ));
        }
    }
    // What the key-by-key checks above do not see: contacts between FPUs that are not
    // neighbours, trigger lines to the master (the simulator's own check, with the line).
    let grid = gateway_sim::ScriptGrid::of(&layout, gateways);
    gateway_sim::parse_script_for(&s.faults.join("\n"), &grid)
        .map_err(|e| format!("faults: {e}"))?;
    for f in crate::scenario::after_move(s)? {
        grid.check(&f).map_err(|e| format!("after_move: {e}"))?;
    }
    for f in crate::scenario::finally(s)? {
        grid.check(&f).map_err(|e| format!("finally: {e}"))?;
    }
    Ok(())
}

/// An operation after the move takes exactly the keys its kind needs.
fn check_step(step: &Step) -> Result<(), String> {
    if !STEP_OPS.contains(&step.op.as_str()) {
        return Err(format!(
            "op = \"{}\": not an operation; one of {}",
            step.op,
            STEP_OPS.join(", ")
        ));
    }
    let observe = step.op == "observe";
    let calibrate = step.op == "calibrate";
    let stray = [
        ("density", step.density.is_some() && !observe),
        ("seed", step.seed.is_some() && !observe),
        ("planner", step.planner.is_some() && !observe),
        ("alpha_deg", step.alpha_deg.is_some() && !calibrate),
        ("beta_deg", step.beta_deg.is_some() && !calibrate),
    ];
    if let Some((key, _)) = stray.iter().find(|(_, bad)| *bad) {
        return Err(format!("{key} does not belong to op = \"{}\"", step.op));
    }
    if observe {
        let d = step.density.ok_or("op = \"observe\" needs a density")?;
        bounds::density(d).map_err(|e| format!("density: {e}"))?;
        if let Some(p) = &step.planner {
            p.parse::<crate::setup::Planner>()
                .map_err(|e| format!("planner: {e}"))?;
        }
    }
    if calibrate {
        for (key, v) in [("alpha_deg", step.alpha_deg), ("beta_deg", step.beta_deg)] {
            let v = v.ok_or_else(|| format!("op = \"calibrate\" needs {key}"))?;
            bounds::turn_deg(v).map_err(|e| format!("{key}: {e}"))?;
        }
    }
    if let Some(ms) = step.crash_after_ms.filter(|&ms| ms > MAX_CRASH_MS) {
        return Err(format!(
            "crash_after_ms: {ms} is outside 0..={MAX_CRASH_MS}"
        ));
    }
    Ok(())
}

fn fpus_of(f: &Fault) -> Vec<usize> {
    match f {
        Fault::ForceContact { a, b, .. } => vec![*a, *b],
        Fault::PowerOff(Scope::Fpu(x)) | Fault::PowerOn(Scope::Fpu(x)) => vec![*x],
        Fault::StuckMotor { fpu, .. }
        | Fault::StepLoss { fpu, .. }
        | Fault::CanOverflow { fpu } => {
            vec![*fpu]
        }
        _ => Vec::new(),
    }
}

fn gateway_of(f: &Fault) -> Option<usize> {
    match f {
        Fault::PowerOff(Scope::Gateway(g) | Scope::Bus(g, _))
        | Fault::PowerOn(Scope::Gateway(g) | Scope::Bus(g, _))
        | Fault::BrokenTriggerLine { gateway: g, .. }
        | Fault::TriggerDelay { gateway: g, .. }
        | Fault::TcpDisconnect { gateway: g } => Some(*g),
        _ => None,
    }
}

/// The global bus index of a fault (gateway × 5 + bus).
fn bus_of(f: &Fault) -> Option<usize> {
    match f {
        Fault::FrameLoss { bus, .. } | Fault::FrameCorruption { bus, .. } => Some(*bus),
        Fault::PowerOff(Scope::Bus(g, b)) | Fault::PowerOn(Scope::Bus(g, b)) => {
            Some(g * BUSES_PER_GATEWAY + b)
        }
        _ => None,
    }
}

/// Reads a scenario file and checks it against its grid ([`check`]); errors name the
/// file and the key.
pub fn load(path: &Path) -> Result<(Scenario, String), String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let s = crate::scenario::parse(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    let base = path.parent().unwrap_or(Path::new("."));
    check(&s, base).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok((s, text))
}
