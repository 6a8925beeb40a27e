//! Target allocation from a catalogue (the Moonlight step of seed §5.3): which object each
//! FPU takes, so that the most priority-weighted objects end on target.
//!
//! The flow: read the catalogue ([`catalogue`]), project sky positions onto the plate
//! ([`projection`]), list every way to take every object ([`board`]: STARE one fibre per
//! object, XSWITCH a fibre at the object and one at object + the field's nod), search an
//! assignment free of conflicts under the conflict check's own contact test, zone (i) as
//! one zone and the parity chosen per option ([`state`], [`search`]), add the requested
//! sky fibres ([`sky`]), give work to FPUs whose resting arm would block a neighbour
//! ([`repair`]), then plan with Scrooge and offer again what the planner could not bring
//! ([`replan`]). Everything is deterministic for a seed (the number of rounds can be cut
//! by the time budget; the report says how many ran). [`report`] counts the outcome.
//! [`baseline`] holds the two assignments it is measured against.

pub mod baseline; // tie-to-a-random-FPU and priority-greedy assignments, for comparison
pub mod board; // units, demands, options: what can go where
pub mod catalogue; // CSV catalogues
pub mod projection; // gnomonic projection, position angle, plate scale, the XSWITCH nod
pub mod repair; // FPUs resting where a neighbour's target touches them
pub mod replan; // planning rounds and re-offering
pub mod report; // counts by priority and for the plate
pub mod rng; // the seeded generator of the tie-breaks
pub mod search; // greedy placement, augmenting relocations, evictions
pub mod sky; // sky fibres clear of objects, spread over the plate
pub mod state;
pub mod synthetic; // seeded catalogues for tests and the benchmark // the assignment with undo and the cached conflict test

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use focal_plane::geometry::Point;
use focal_plane::targets::TargetSet;
use planner::instrument::Instrument;

use board::{Board, UnitKind};
use catalogue::{Kind, Object, Position};
use projection::{FieldCentre, Offset};

/// STARE or XSWITCH.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    /// One fibre per object.
    Stare,
    /// A fibre at the object and one at object + the nod.
    Xswitch(Offset),
}

/// How to assign.
#[derive(Debug, Clone)]
pub struct Options {
    /// STARE or XSWITCH.
    pub mode: Mode,
    /// Sky fibres to place.
    pub sky: usize,
    /// How far sky positions keep from every science object (arcsec).
    pub sky_clear_arcsec: f64,
    /// Field centre and position angle, for RA/Dec catalogues.
    pub field: Option<FieldCentre>,
    /// Plate scale (arcsec/mm).
    pub plate_scale: f64,
    /// Seed of the tie-breaks and the planner.
    pub seed: u64,
    /// Plan (and re-offer) with Scrooge, or only assign and check.
    pub plan: bool,
    /// Most planning rounds.
    pub rounds: usize,
    /// Time assignment and planning rounds may take in all (a round starts only if the
    /// last one's time is left).
    pub budget: Duration,
    /// Improvement passes of the search.
    pub passes: usize,
}

impl Options {
    /// The defaults for a mode: no sky fibres, 5″ sky clearance, the MOONS plate scale,
    /// seed 1, planning in up to 3 rounds within 10 s.
    pub fn new(mode: Mode) -> Options {
        Options {
            mode,
            sky: 0,
            sky_clear_arcsec: 5.0,
            field: None,
            plate_scale: planner::instrument::DEFAULT_PLATE_SCALE,
            seed: 1,
            plan: true,
            rounds: 3,
            budget: Duration::from_secs(10),
            passes: 3,
        }
    }
}

/// Per priority: science objects offered, and of those on the plate.
pub type Counts = BTreeMap<u32, (usize, usize)>;

/// An object on the plate.
#[derive(Debug, Clone)]
pub struct Placed {
    /// Index into the catalogue.
    pub index: usize,
    /// Focal-plane position (mm).
    pub point: Point,
}

/// What each FPU of the result takes.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Layout id of the FPU.
    pub fpu: u32,
    /// The catalogue id, or `sky`/`parked` for positions the assignment chose.
    pub object: String,
    /// `science`, `object` or `nod` (XSWITCH), `sky`, `parked`.
    pub role: &'static str,
    /// On target at the end (as planned; without planning: kept by the conflict check).
    pub on_target: bool,
}

/// The result: the target file, what each FPU takes, the report.
pub struct Assignment {
    /// The target set to write (`fps plan` and `fps observe` read it).
    pub set: TargetSet,
    /// Per FPU with a target, in layout order.
    pub rows: Vec<Row>,
    /// The counts.
    pub report: report::Report,
    /// The best round's plan, if planned.
    pub plan: Option<planner::Plan>,
    /// The best round's problem.
    pub problem: planner::Problem,
}

/// The plate's radius (mm): the farthest FPU centre plus the longest reach.
pub fn plate_radius(inst: &Instrument) -> f64 {
    inst.layout
        .units
        .iter()
        .map(|u| u.centre.norm())
        .fold(0.0, f64::max)
        + inst.layout.params.max_reach()
}

/// Projects a catalogue onto the plate: objects on it, and how many of each priority
/// were offered and landed on it (science only). Sky coordinates need a field centre.
pub fn project(
    inst: &Instrument,
    objects: &[Object],
    options: &Options,
) -> Result<(Vec<Placed>, Counts), String> {
    let radius = plate_radius(inst);
    let mut out = Vec::new();
    let mut offered = Counts::new();
    for (index, o) in objects.iter().enumerate() {
        let point = match o.position {
            Position::Plate { x_mm, y_mm } => Some(Point::new(x_mm, y_mm)),
            Position::Sky { ra_deg, dec_deg } => {
                let field = options.field.ok_or_else(|| {
                    format!(
                        "object {} (line {}) is given in RA/Dec: give the field centre with --field RA,DEC,PA",
                        o.id, o.line
                    )
                })?;
                projection::to_plate(&field, options.plate_scale, ra_deg, dec_deg)
            }
        };
        let on = point.filter(|p| p.norm() <= radius);
        if o.kind == Kind::Science {
            let e = offered.entry(o.priority).or_default();
            e.0 += 1;
            e.1 += usize::from(on.is_some());
        }
        if let Some(point) = on {
            out.push(Placed { index, point });
        }
    }
    Ok((out, offered))
}

/// The weight of each priority class: classes in order, each worth four times the next
/// (so that one object never gives way to fewer than four of the class below).
fn weights(objects: &[Object]) -> BTreeMap<u32, f64> {
    let mut classes: Vec<u32> = objects
        .iter()
        .filter(|o| o.kind == Kind::Science)
        .map(|o| o.priority)
        .collect();
    classes.sort_unstable();
    classes.dedup();
    let n = classes.len();
    classes
        .into_iter()
        .enumerate()
        .map(|(k, p)| (p, 4f64.powi((n - 1 - k).min(15) as i32)))
        .collect()
}

/// An assignment searched but not planned yet: the state, the order units are offered
/// in, and the catalogue's counts by priority (offered, on the plate).
pub struct Prepared<'a> {
    /// The conflict-free assignment.
    pub state: state::State<'a>,
    /// Science units in the order they are offered.
    pub order: Vec<usize>,
    /// Per priority: science objects offered, and on the plate.
    pub offered: Counts,
}

/// Projects, searches, adds sky fibres and repairs resting FPUs: everything before
/// planning.
pub fn prepare<'a>(
    inst: &'a Instrument,
    objects: &[Object],
    options: &Options,
) -> Result<Prepared<'a>, String> {
    let (on_plate, offered) = project(inst, objects, options)?;
    let weights = weights(objects);
    let top = weights.values().copied().fold(1.0, f64::max);
    let nod = match options.mode {
        Mode::Stare => None,
        Mode::Xswitch(off) => {
            let pa = options.field.map_or(0.0, |f| f.pa_deg);
            Some(off.on_plate(pa, options.plate_scale))
        }
    };
    let mut board = Board::new(inst);
    let mut given_sky = Vec::new();
    let mut science_points = Vec::new();
    for p in &on_plate {
        let o = &objects[p.index];
        match o.kind {
            Kind::Sky => given_sky.push(p.point),
            Kind::Science => {
                science_points.push(p.point);
                let (kind, points) = match nod {
                    None => (UnitKind::Science, vec![p.point]),
                    Some(v) => (UnitKind::Pair, vec![p.point, p.point + v]),
                };
                let spec = board::Spec {
                    kind,
                    weight: weights[&o.priority],
                    priority: o.priority,
                    object: Some(p.index),
                };
                board.add(inst, spec, &points, None);
            }
        }
    }
    let science_units = board.units.len();
    let mut state = state::State::new(inst, board, options.seed);
    let order = state.order(0..science_units);
    state.solve(&order, options.passes);
    let clearance = sky::Clearance::new(
        &science_points,
        options.sky_clear_arcsec / options.plate_scale,
    );
    sky::place(
        &mut state,
        options.sky,
        &given_sky,
        &clearance,
        plate_radius(inst) - inst.layout.params.max_reach(),
        nod.is_none(),
        2.0 * top,
    );
    repair::rest(&mut state);
    state.improve(&order, options.passes);
    repair::rest(&mut state);
    Ok(Prepared {
        state,
        order,
        offered,
    })
}

/// Assigns a catalogue to the FPUs of `inst` (with the margin and ranges it plans with).
pub fn assign(
    inst: &Instrument,
    objects: &[Object],
    options: &Options,
) -> Result<Assignment, String> {
    let t0 = Instant::now();
    let Prepared {
        mut state,
        order,
        offered,
    } = prepare(inst, objects, options)?;
    let assign_time = t0.elapsed();
    let t1 = Instant::now();
    let rounds = replan::run(
        &mut state,
        &order,
        &replan::RoundOptions {
            t0,
            plan: options.plan,
            max_rounds: options.rounds.max(1),
            budget: options.budget,
            seed: options.seed,
            passes: options.passes,
        },
    );
    let plan_time = t1.elapsed();
    let mut report = report::Report::of(&state, &rounds, &offered);
    report.sky.0 = options.sky;
    report.assign_time = assign_time;
    report.plan_time = plan_time;
    let best = rounds.best;
    let rows = best
        .at
        .iter()
        .enumerate()
        .filter_map(|(f, o)| {
            let o = (*o)?;
            let b = &state.board;
            let d = b.opts[o].demand;
            let unit = &b.units[b.demands[d].unit];
            let (object, role) = match unit.kind {
                UnitKind::Science => (objects[unit.object?].id.clone(), "science"),
                UnitKind::Pair if unit.demands[0] == d => {
                    (objects[unit.object?].id.clone(), "object")
                }
                UnitKind::Pair => (objects[unit.object?].id.clone(), "nod"),
                UnitKind::Sky => ("sky".into(), "sky"),
                UnitKind::Parked => ("parked".into(), "parked"),
            };
            Some(Row {
                fpu: inst.layout.units[f].id,
                object,
                role,
                on_target: best.reached[f],
            })
        })
        .collect();
    Ok(Assignment {
        set: best.set,
        rows,
        report,
        plan: best.plan,
        problem: best.problem,
    })
}

/// The rows as CSV (`fpu,object,role,on_target`).
pub fn rows_csv(rows: &[Row]) -> String {
    let mut s = String::from("fpu,object,role,on_target\n");
    for r in rows {
        let id = if r.object.contains(',') || r.object.contains('"') {
            format!("\"{}\"", r.object.replace('"', "\"\""))
        } else {
            r.object.clone()
        };
        s.push_str(&format!("{},{},{},{}\n", r.fpu, id, r.role, r.on_target));
    }
    s
}
