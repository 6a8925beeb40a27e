//! What can go where: every demand (a point a fibre must take) with its options (an FPU
//! that reaches the point, with a parity), grouped into units that count only whole (a
//! STARE object: one demand; an XSWITCH object: the object and the object + offset).
//!
//! Options are built once from the instrument's arms (the travel ranges plans keep to), so
//! an option is exactly what the conflict check will compute for that target and parity.

use focal_plane::contact::Placed;
use focal_plane::geometry::Point;
use focal_plane::kinematics::{ArmAngles, Parity};
use planner::instrument::Instrument;

/// One way to take a demand: an FPU, a parity and the pose it gives.
#[derive(Debug, Clone)]
pub struct Opt {
    /// The FPU (layout index).
    pub fpu: usize,
    /// The demand it serves.
    pub demand: usize,
    /// The elbow side.
    pub parity: Parity,
    /// The arm angles on the point.
    pub angles: ArmAngles,
    /// The zones' frames there.
    pub placed: Placed,
}

/// A point a fibre must take.
#[derive(Debug, Clone)]
pub struct Demand {
    /// Where (mm).
    pub point: Point,
    /// The unit it belongs to.
    pub unit: usize,
    /// Its options (indices into [`Board::opts`]).
    pub opts: Vec<usize>,
}

/// What a unit is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UnitKind {
    /// A STARE science object.
    Science,
    /// An XSWITCH object with its nodded position.
    Pair,
    /// A sky fibre (requested with `--sky`).
    Sky,
    /// A parking place for an FPU whose resting arm would touch a neighbour's target.
    Parked,
}

/// Demands that count only together.
#[derive(Debug, Clone)]
pub struct Unit {
    /// What it is.
    pub kind: UnitKind,
    /// Its demands (one, or two for a pair: object first).
    pub demands: Vec<usize>,
    /// Its worth when complete.
    pub weight: f64,
    /// Priority (1 = highest) it is written with.
    pub priority: u32,
    /// The catalogue object (index into the projected objects), if any.
    pub object: Option<usize>,
}

/// What a new unit is, besides its points.
#[derive(Debug, Clone, Copy)]
pub struct Spec {
    /// What it is.
    pub kind: UnitKind,
    /// Its worth when complete.
    pub weight: f64,
    /// Priority it is written with.
    pub priority: u32,
    /// The catalogue object, if any.
    pub object: Option<usize>,
}

/// Every unit, demand and option of one assignment.
pub struct Board {
    /// Options, by index.
    pub opts: Vec<Opt>,
    /// Demands, by index.
    pub demands: Vec<Demand>,
    /// Units, by index.
    pub units: Vec<Unit>,
    /// Options per FPU.
    pub by_fpu: Vec<Vec<usize>>,
    index: Reach,
}

/// Which FPUs can reach a point: a hash of FPU centres by cells of the longest reach.
struct Reach {
    cell: f64,
    buckets: std::collections::HashMap<(i64, i64), Vec<usize>>,
}

impl Reach {
    fn key(&self, p: Point) -> (i64, i64) {
        (
            (p.x / self.cell).floor() as i64,
            (p.y / self.cell).floor() as i64,
        )
    }
}

impl Board {
    /// An empty board for an instrument.
    pub fn new(inst: &Instrument) -> Board {
        let cell = inst.layout.params.max_reach().max(1.0);
        let mut index = Reach {
            cell,
            buckets: Default::default(),
        };
        for (i, u) in inst.layout.units.iter().enumerate() {
            let k = index.key(u.centre);
            index.buckets.entry(k).or_default().push(i);
        }
        Board {
            opts: Vec::new(),
            demands: Vec::new(),
            units: Vec::new(),
            by_fpu: vec![Vec::new(); inst.layout.units.len()],
            index,
        }
    }

    /// The movable FPUs that reach `p` (either parity), in layout order.
    pub fn reaching(&self, inst: &Instrument, p: Point) -> Vec<usize> {
        let (cx, cy) = self.index.key(p);
        let mut out = Vec::new();
        for dx in -1..=1 {
            for dy in -1..=1 {
                for &i in self
                    .index
                    .buckets
                    .get(&(cx + dx, cy + dy))
                    .into_iter()
                    .flatten()
                {
                    if !inst.layout.units[i].locked && inst.geometry.arms[i].reaches(p) {
                        out.push(i);
                    }
                }
            }
        }
        out.sort_unstable();
        out
    }

    /// Adds a unit whose demands are `points`; `only` limits the options to one FPU.
    pub fn add(
        &mut self,
        inst: &Instrument,
        spec: Spec,
        points: &[Point],
        only: Option<usize>,
    ) -> usize {
        let u = self.units.len();
        let mut demands = Vec::new();
        for &p in points {
            let d = self.demands.len();
            let mut opts = Vec::new();
            let fpus = match only {
                Some(f) => vec![f],
                None => self.reaching(inst, p),
            };
            for f in fpus {
                let arms = &inst.geometry.arms[f];
                for parity in [Parity::Right, Parity::Left] {
                    if let Some(angles) = arms.inverse(p, parity) {
                        let o = self.opts.len();
                        self.opts.push(Opt {
                            fpu: f,
                            demand: d,
                            parity,
                            angles,
                            placed: Placed::new(arms, angles),
                        });
                        self.by_fpu[f].push(o);
                        opts.push(o);
                    }
                }
            }
            self.demands.push(Demand {
                point: p,
                unit: u,
                opts,
            });
            demands.push(d);
        }
        self.units.push(Unit {
            kind: spec.kind,
            demands,
            weight: spec.weight,
            priority: spec.priority,
            object: spec.object,
        });
        u
    }

    /// Whether a unit could be placed on an empty plate: every demand has an option, on
    /// distinct FPUs.
    pub fn reachable(&self, u: usize) -> bool {
        let ds = &self.units[u].demands;
        match ds[..] {
            [d] => !self.demands[d].opts.is_empty(),
            [a, b] => self.demands[a].opts.iter().any(|&x| {
                self.demands[b]
                    .opts
                    .iter()
                    .any(|&y| self.opts[x].fpu != self.opts[y].fpu)
            }),
            _ => false,
        }
    }
}
