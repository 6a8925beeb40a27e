//! Scenarios: a grid, a move, a timeline of faults and what must happen — run through
//! the FPS controller against the in-process simulator in virtual time, and judged.
//!
//! The format (TOML; every key but `name`, `grid`, `motion` and `expect` may be left out):
//!
//! ```toml
//! name = "collision mid-move"
//! description = "two neighbours touch half a second into a calibration move"
//!
//! # Top-level keys come before the first [table].
//! broken = [5]          # FPUs locked before the move: fixed obstacles
//! # Faults in the fault-script syntax of gateway-sim (`gateway_sim::parse_script`);
//! # `at MS` counts from the start of the move (upload included), `on CODE+MS` from the
//! # first FPU reply with that code (2: EXECUTE_MOTION, i.e. the motion started).
//! faults = ["on 2+500 contact 0 1"]
//! after_move = ["release 0 1"]     # faults applied when the move call returned
//! # finally = ["power-on grid"]  # faults applied after the last operation (pending ones
//! #                              # dropped first); a last way home follows
//! # crash = { after_ms = 3000 }    # the controller dies that long into the move and
//! #                                # restarts on the same status database
//!
//! [grid]
//! fpus = 7              # the N FPUs nearest the centre of the generated grid …
//! # layout = "path.cfg" # … or of a PAF layout (relative to the scenario file)
//! seed = 1              # simulator seed (gateway jitter, gearboxes, metrology noise)
//!
//! [motion]              # either a planned observation …
//! # targets = { density = 20.0, seed = 3, planner = "scrooge" }
//! calibrate = { alpha_deg = 40.0, beta_deg = 60.0 }   # … or every FPU by the same angles
//!
//! # [[then]]             # operations after the move and its way home, in order:
//! # op = "observe"       # observe (density, seed, planner), reverse, calibrate
//! # density = 10.0       # (alpha_deg, beta_deg), recover, datum; crash_after_ms kills
//! #                      # the controller that long into it
//!
//! [expect]
//! move = "collision"    # ok, collision, limit-breach, timeout, aborted, no-connection,
//!                       # can-overflow, step-timing, max-retries, crash (the planned
//!                       # crash happened), refused, unverified
//! named = [0, 1]        # FPUs the error must name (ranges as "380-449")
//! unknown = 0           # FPUs UNKNOWN after the move
//! metrology_corrected = []   # FPUs whose counts metrology must find wrong
//! upload_repeated = false    # the upload needed resends or retries
//! interrupted_moves = false  # the restart after a crash finds a move inside its envelope
//! interrupted_uploads = false
//! fixed_unmoved = [5]   # FPUs that must not have moved
//! contacts = 0          # geometric contacts the simulated world saw
//! recovered = true      # afterwards KNOWN, SAFE and INITIALISED (datum found)
//! ```
//!
//! After the move the runner restarts the controller if it crashed or lost its
//! connection, measures with metrology (restoring UNKNOWN FPUs, finding lost steps), goes
//! home — the move reversed if it ran to its end, otherwise recovery (free commands, a
//! verified SAFE move) — and initialises (near the datum, datum found), then checks the
//! status database against the grid. `contacts` counts every contact the world saw, the
//! forced ones of a `contact` fault included.

pub mod check; // checks of a parsed scenario against its grid, made when it is read
pub mod invariants; // what must hold after any run, whatever faults it met
pub mod report; // the outcome as a person reads it (`fps scenario --report`)
pub mod run; // running one: the controller against the simulator in virtual time

use std::path::{Path, PathBuf};

use controller::control::{ControlError, StartReport};
use controller::driver::DriverError;
use gateway_sim::{Fault, Trigger};
use serde::{Deserialize, Serialize};

use crate::scenario::invariants::Violation;
use crate::setup::{Instrument, Planner};

/// A scenario file.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name.
    pub name: String,
    /// What it shows.
    #[serde(default)]
    pub description: String,
    /// The grid.
    pub grid: GridSpec,
    /// The move.
    pub motion: MotionSpec,
    /// FPUs locked before the move.
    #[serde(default)]
    pub broken: Vec<usize>,
    /// Fault-script lines scheduled at the start of the move.
    #[serde(default)]
    pub faults: Vec<String>,
    /// Fault-script faults (without a time) applied after the move.
    #[serde(default)]
    pub after_move: Vec<String>,
    /// A controller crash mid-move.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub crash: Option<Crash>,
    /// Operations after the move and its way home, in order (judged by the invariants).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub then: Vec<Step>,
    /// Fault-script faults (without a time) applied after the last operation, once every
    /// fault still pending is dropped; a last way home follows (measure, recover, datum).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub finally: Vec<String>,
    /// What must happen.
    pub expect: Expect,
}

/// One operation after the move: `op` is one of [`STEP_OPS`]; `observe` takes a
/// generated field (`density`, `seed`, `planner`), `calibrate` the turn (`alpha_deg`,
/// `beta_deg`); `crash_after_ms` kills the controller that long into it (it restarts on
/// the same database, as after a crash of the move).
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Step {
    /// What to do.
    pub op: String,
    /// `observe`: targets per arcmin².
    #[serde(skip_serializing_if = "Option::is_none")]
    pub density: Option<f64>,
    /// `observe`: field and planner seed (default 1).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// `observe`: planner (default scrooge).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub planner: Option<String>,
    /// `calibrate`: alpha turn (degrees).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub alpha_deg: Option<f64>,
    /// `calibrate`: beta turn (degrees).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub beta_deg: Option<f64>,
    /// The controller dies this long (driver ms) into the operation.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub crash_after_ms: Option<u64>,
}

/// The operations a [`Step`] may name.
pub const STEP_OPS: [&str; 5] = ["observe", "reverse", "calibrate", "recover", "datum"];

/// The grid of a scenario.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct GridSpec {
    /// Only the N FPUs nearest the centre.
    pub fpus: Option<usize>,
    /// A PAF layout (default: the generated grid).
    pub layout: Option<PathBuf>,
    /// Simulator seed.
    #[serde(default = "one")]
    pub seed: u64,
}

fn one() -> u64 {
    1
}

/// The move of a scenario.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MotionSpec {
    /// A planned observation of a generated field.
    pub targets: Option<TargetsSpec>,
    /// Every FPU by the same angles.
    pub calibrate: Option<CalibrateSpec>,
    /// The controller lets a move run on after a contact, as the MOONS driver's wait
    /// does, instead of aborting the FPUs still moving: the cascades of contacts a
    /// controller crash mid-move leaves, which recovery must undo.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub run_on_contact: bool,
}

/// A generated field and its planner.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TargetsSpec {
    /// Targets per arcmin².
    pub density: f64,
    /// Field and planner seed.
    #[serde(default = "one")]
    pub seed: u64,
    /// Planner (scrooge, dnf).
    #[serde(default = "scrooge")]
    pub planner: String,
}

fn scrooge() -> String {
    "scrooge".into()
}

/// A calibration move.
#[derive(Debug, Clone, Copy, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrateSpec {
    /// Alpha turn (degrees).
    pub alpha_deg: f64,
    /// Beta turn (degrees).
    pub beta_deg: f64,
}

/// A controller crash.
#[derive(Debug, Clone, Copy, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Crash {
    /// Driver milliseconds after the move started.
    pub after_ms: u64,
}

/// FPU ids: a number or a range "a-b".
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(untagged)]
pub enum Ids {
    /// One FPU.
    One(usize),
    /// A range, both ends included.
    Range(String),
}

/// The ends of a range "a-b" (both included, `a <= b`).
fn range_ends(r: &str) -> Result<(usize, usize), String> {
    let (a, b) = r
        .split_once('-')
        .and_then(|(a, b)| {
            Some((
                a.trim().parse::<usize>().ok()?,
                b.trim().parse::<usize>().ok()?,
            ))
        })
        .ok_or_else(|| format!("`{r}` is not an FPU range like \"380-449\""))?;
    if a > b {
        return Err(format!(
            "`{r}` runs backwards (it would name no FPU); write \"{b}-{a}\""
        ));
    }
    Ok((a, b))
}

/// Checks the ids' form (ranges that parse and run forwards) without expanding them.
pub(crate) fn check_ids(ids: &[Ids]) -> Result<(), String> {
    for i in ids {
        if let Ids::Range(r) = i {
            range_ends(r)?;
        }
    }
    Ok(())
}

/// The FPUs `ids` name on a grid of `n`: every id and both ends of every range are
/// checked against the grid before a range is expanded (so a range's size is bounded by
/// the grid, never by what the file says).
pub(crate) fn expand(ids: &[Ids], n: usize) -> Result<Vec<usize>, String> {
    let exists = |f: usize, what: &str| {
        if f < n {
            Ok(())
        } else {
            Err(format!(
                "{what}FPU {f} does not exist (the grid has FPUs 0..{n})"
            ))
        }
    };
    let mut out = Vec::new();
    for i in ids {
        match i {
            Ids::One(f) => {
                exists(*f, "")?;
                out.push(*f);
            }
            Ids::Range(r) => {
                let (a, b) = range_ends(r)?;
                exists(b, &format!("`{r}`: "))?;
                out.extend(a..=b);
            }
        }
    }
    Ok(out)
}

/// What must happen.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Expect {
    /// The move's result class.
    #[serde(rename = "move")]
    pub result: String,
    /// FPUs the error must name.
    #[serde(default)]
    pub named: Vec<Ids>,
    /// FPUs UNKNOWN after the move.
    #[serde(default)]
    pub unknown: usize,
    /// FPUs metrology must find off their counts.
    #[serde(default)]
    pub metrology_corrected: Vec<Ids>,
    /// The upload needed resends or retries.
    #[serde(default)]
    pub upload_repeated: bool,
    /// The restart found a move inside its envelope.
    #[serde(default)]
    pub interrupted_moves: bool,
    /// The restart found half-loaded waveforms.
    #[serde(default)]
    pub interrupted_uploads: bool,
    /// FPUs that must not move.
    #[serde(default)]
    pub fixed_unmoved: Vec<Ids>,
    /// Geometric contacts the world saw.
    #[serde(default)]
    pub contacts: usize,
    /// KNOWN, SAFE and INITIALISED at the end.
    #[serde(default = "yes")]
    pub recovered: bool,
}

fn yes() -> bool {
    true
}

impl Expect {
    /// What a run that meets no trouble does: the move completes, nothing is lost, all
    /// is recovered.
    pub fn calm() -> Expect {
        Expect {
            result: "ok".into(),
            named: Vec::new(),
            unknown: 0,
            metrology_corrected: Vec::new(),
            upload_repeated: false,
            interrupted_moves: false,
            interrupted_uploads: false,
            fixed_unmoved: Vec::new(),
            contacts: 0,
            recovered: true,
        }
    }

    /// Exactly what `o` did (so a scenario written from a run replays as passing its
    /// expectations, and fails only on its broken invariants).
    pub fn of(o: &Outcome) -> Expect {
        let restart = o.restart.clone().unwrap_or_default();
        let ids = |v: &[usize]| v.iter().map(|&f| Ids::One(f)).collect();
        Expect {
            result: o.result.clone(),
            named: ids(&o.named),
            unknown: o.unknown,
            metrology_corrected: ids(&o.metrology_corrected),
            upload_repeated: o.upload_repeats != (0, 0),
            interrupted_moves: !restart.interrupted_moves.is_empty(),
            interrupted_uploads: !restart.interrupted_uploads.is_empty(),
            fixed_unmoved: Vec::new(),
            contacts: o.contacts,
            recovered: o.recovered,
        }
    }
}

/// What happened.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Outcome {
    /// Scenario name.
    pub name: String,
    /// The move's result class.
    pub result: String,
    /// The error, in words.
    pub error: Option<String>,
    /// FPUs the error named.
    pub named: Vec<usize>,
    /// FPUs UNKNOWN after the move.
    pub unknown: usize,
    /// Upload restarts and repeats.
    pub upload_repeats: (u32, u32),
    /// The restart's findings (after a crash or lost connection).
    pub restart: Option<StartReport>,
    /// FPUs metrology found off their counts.
    pub metrology_corrected: Vec<usize>,
    /// Geometric contacts the world saw.
    pub contacts: usize,
    /// KNOWN, SAFE, INITIALISED at the end.
    pub recovered: bool,
    /// Why recovery or initialisation failed.
    pub recovery_error: Option<String>,
    /// FPUs outside SAFE at the end (position in steps).
    pub not_safe: Vec<(usize, [i32; 2])>,
    /// Database records that disagree with the grid at the end.
    pub database_mismatches: Vec<usize>,
    /// The controller's journal.
    pub journal: Vec<String>,
    /// Invariants broken (see [`crate::scenario::invariants`]); each is a failure too.
    pub violations: Vec<Violation>,
    /// The operations after the move: what each was and its result class.
    pub steps: Vec<(String, String)>,
    /// Expectations not met (empty: passed).
    pub failures: Vec<String>,
    /// Virtual seconds the scenario took.
    pub virtual_s: f64,
    /// Where the controller had the FPUs when the move call returned (for the snapshot).
    #[serde(skip)]
    pub after_move: Vec<[i32; 2]>,
}

impl Outcome {
    /// Whether every expectation held.
    pub fn passed(&self) -> bool {
        self.failures.is_empty()
    }
}

/// Parses and checks a scenario (a leading byte-order mark dropped).
pub fn parse(text: &str) -> Result<Scenario, String> {
    let text = focal_plane::text::strip_bom(text);
    let s: Scenario = toml::from_str(text).map_err(|e| e.to_string())?;
    if s.motion.targets.is_some() == s.motion.calibrate.is_some() {
        return Err("[motion] needs exactly one of `targets` and `calibrate`".into());
    }
    faults(&s)?;
    after_move(&s)?;
    finally(&s)?;
    for (key, ids) in [
        ("[expect] named", &s.expect.named),
        (
            "[expect] metrology_corrected",
            &s.expect.metrology_corrected,
        ),
        ("[expect] fixed_unmoved", &s.expect.fixed_unmoved),
    ] {
        check_ids(ids).map_err(|e| format!("{key}: {e}"))?;
    }
    if let Some(t) = &s.motion.targets {
        t.planner.parse::<Planner>()?;
    }
    Ok(s)
}

pub(crate) fn faults(s: &Scenario) -> Result<Vec<(Trigger, Fault)>, String> {
    gateway_sim::parse_script(&s.faults.join("\n")).map_err(|e| format!("faults: {e}"))
}

pub(crate) fn after_move(s: &Scenario) -> Result<Vec<Fault>, String> {
    untimed(&s.after_move, "after_move")
}

pub(crate) fn finally(s: &Scenario) -> Result<Vec<Fault>, String> {
    untimed(&s.finally, "finally")
}

/// Fault-script faults written without their time.
fn untimed(lines: &[String], key: &str) -> Result<Vec<Fault>, String> {
    let lines: Vec<String> = lines.iter().map(|l| format!("at 0 {l}")).collect();
    Ok(gateway_sim::parse_script(&lines.join("\n"))
        .map_err(|e| format!("{key}: {e}"))?
        .into_iter()
        .map(|(_, f)| f)
        .collect())
}

pub fn layout_of(s: &Scenario, base: &Path) -> Result<focal_plane::layout::Layout, String> {
    let layout = match &s.grid.layout {
        Some(p) => {
            let p = base.join(p);
            // (A layout error starts with the file and line already.)
            focal_plane::layout::Layout::read(&p).map_err(|e| e.to_string())?
        }
        None => focal_plane::grid::moons_like(),
    };
    Ok(match s.grid.fpus {
        Some(n) => layout.patch(n).map_err(|e| format!("[grid] fpus = {e}"))?,
        None => layout,
    })
}

/// The instrument of a scenario (for its pictures).
pub fn instrument(s: &Scenario, base: &Path) -> Result<Instrument, String> {
    Instrument::of(layout_of(s, base)?)
}

/// The class name of a controller error, as scenarios name it.
pub fn class(e: &ControlError) -> String {
    match e {
        ControlError::Driver(d) => match d {
            DriverError::Collision(_) => "collision",
            DriverError::LimitBreach(_) => "limit-breach",
            DriverError::Timeout(_) => "timeout",
            DriverError::Aborted(_) => "aborted",
            DriverError::NoConnection { .. } => "no-connection",
            DriverError::CanOverflow(_) => "can-overflow",
            DriverError::StepTiming(_) => "step-timing",
            DriverError::MaxRetries(_) => "max-retries",
            _ => "driver",
        }
        .into(),
        ControlError::Refused(_) => "refused".into(),
        ControlError::Unverified(_) => "unverified".into(),
        _ => "controller".into(),
    }
}

pub(crate) fn judge(
    s: &Scenario,
    out: &mut Outcome,
    before: &[[i32; 2]],
    after: &[[i32; 2]],
) -> Result<(), String> {
    let e = &s.expect;
    // (The grid's size: the ids were checked against it when the scenario was read; a
    // scenario run without that check is refused here, never expanded unbounded.)
    let n = after.len();
    let violations = out.violations.clone();
    let mut fail = |what: String| out.failures.push(what);
    if out.result != e.result {
        fail(format!(
            "move: expected {}, got {} ({})",
            e.result,
            out.result,
            out.error.as_deref().unwrap_or("no error")
        ));
    }
    let named = expand(&e.named, n)?;
    let missing: Vec<usize> = named
        .iter()
        .copied()
        .filter(|f| !out.named.contains(f))
        .collect();
    if !missing.is_empty() {
        fail(format!(
            "the error should name FPUs (driver ids) {missing:?}, it named {:?}",
            out.named
        ));
    }
    if out.unknown != e.unknown {
        fail(format!(
            "{} FPUs UNKNOWN after the move, expected {}",
            out.unknown, e.unknown
        ));
    }
    let corrected = expand(&e.metrology_corrected, n)?;
    if corrected != out.metrology_corrected {
        fail(format!(
            "metrology corrected FPUs (driver ids) {:?}, expected {corrected:?}",
            out.metrology_corrected
        ));
    }
    let repeated = out.upload_repeats != (0, 0);
    if repeated != e.upload_repeated {
        fail(format!(
            "upload repeats {:?}, expected repeated = {}",
            out.upload_repeats, e.upload_repeated
        ));
    }
    let restart = out.restart.clone().unwrap_or_default();
    if e.interrupted_moves == restart.interrupted_moves.is_empty() {
        fail(format!(
            "interrupted moves at restart {:?}",
            restart.interrupted_moves.len()
        ));
    }
    if e.interrupted_uploads == restart.interrupted_uploads.is_empty() {
        fail(format!(
            "interrupted uploads at restart {:?}",
            restart.interrupted_uploads.len()
        ));
    }
    for f in expand(&e.fixed_unmoved, n)? {
        if before.get(f) != after.get(f) {
            let at = |p: Option<&[i32; 2]>| {
                p.map_or("nowhere".into(), |p| crate::report::words::steps(*p))
            };
            fail(format!(
                "fixed FPU (driver id) {f} moved from {} to {}",
                at(before.get(f)),
                at(after.get(f))
            ));
        }
    }
    if out.contacts != e.contacts {
        fail(format!(
            "{} contacts in the world, expected {}",
            out.contacts, e.contacts
        ));
    }
    if out.recovered != e.recovered {
        fail(format!(
            "recovered = {}, expected {} ({})",
            out.recovered,
            e.recovered,
            out.recovery_error.as_deref().unwrap_or("")
        ));
    }
    for v in violations {
        fail(format!("invariant {v}"));
    }
    if !out.database_mismatches.is_empty() {
        fail(format!(
            "database disagrees with the grid on FPUs (driver ids) {:?}",
            out.database_mismatches
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ids(v: &[&str]) -> Vec<Ids> {
        v.iter().map(|r| Ids::Range(r.to_string())).collect()
    }

    #[test]
    fn ranges_are_checked_against_the_grid_before_they_are_expanded() {
        assert_eq!(expand(&ids(&["2-4"]), 7).unwrap(), vec![2, 3, 4]);
        assert_eq!(expand(&[Ids::One(6)], 7).unwrap(), vec![6]);
        for (r, word) in [
            ("0-18446744073709551615", "18446744073709551615"),
            ("0-4000000000", "4000000000"),
            ("0-7", "FPU 7"),
            ("5-2", "backwards"),
            (
                "18446744073709551615-18446744073709551615",
                "does not exist",
            ),
            ("0-18446744073709551616", "not an FPU range"),
        ] {
            let e = expand(&ids(&[r]), 7).unwrap_err();
            assert!(e.contains(word), "{r}: {e}");
        }
        assert!(expand(&[Ids::One(7)], 7).unwrap_err().contains("FPU 7"));
        assert!(check_ids(&ids(&["5-2"])).unwrap_err().contains("backwards"));
        assert!(check_ids(&ids(&["0-18446744073709551615"])).is_ok());
    }

    #[test]
    fn a_byte_order_mark_at_the_start_is_dropped() {
        let text = "\u{feff}name = \"x\"\n[grid]\nfpus = 7\n[motion]\ncalibrate = { alpha_deg = 1.0, beta_deg = 1.0 }\n[expect]\nmove = \"ok\"\n";
        assert_eq!(parse(text).unwrap().name, "x");
    }
}
