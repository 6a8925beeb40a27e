//! Routes of one FPU around neighbours that stand still: a shortest-time search over its
//! own configuration space.
//!
//! The arms' angles are cut into stations (every [`STATION_DEG`], plus the exact start and
//! end), and the search moves one arm one station at a time, so that the route it finds is
//! a chain of single-arm legs: exactly what a waveform of one rule-abiding profile per leg
//! runs, arm after arm. A move between neighbouring stations is open when the FPU's
//! clearances from every obstacle at both ends together exceed the displacement between
//! them, so no zone point can close the gap on the way (the bound of `safety`); the timed
//! check against the neighbours' real motions comes after, in `timed`.

use std::cell::RefCell;
use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};
use std::sync::{LazyLock, Mutex};

use focal_plane::contact::Placed;
use focal_plane::kinematics::{ALPHA_STEPS_PER_DEGREE, BETA_STEPS_PER_DEGREE};

use crate::model::geometry::Geometry;
use crate::model::safety::EPSILON_MM;
use crate::model::waveform::{Waveform, profile};

/// Spacing of the stations (degrees).
pub const STATION_DEG: f64 = 3.0;

/// Cost of stopping one arm and starting the other (segments), on top of running time.
const TURN: u32 = 4;

/// Most stations expanded before the search gives up.
const BUDGET: usize = 40_000;

/// One arm's stations: every `step` steps inside `[lo, hi]`, and the start and the end.
fn stations(lo: i32, hi: i32, step: f64, from: i32, to: i32) -> Vec<i32> {
    let (lo, hi) = (lo.min(from).min(to), hi.max(from).max(to));
    let mut v: Vec<i32> = Vec::new();
    let mut x = lo as f64;
    while x <= hi as f64 {
        v.push(x.round() as i32);
        x += step;
    }
    v.push(hi);
    v.push(from);
    v.push(to);
    v.sort_unstable();
    v.dedup();
    v
}

/// The waveform of a shortest-time route of FPU `s` from `from` to `to` (step counts, at
/// rest at both ends) that keeps clear of `obstacles` standing still, within its travel
/// ranges; `None` when the stations open to it do not connect the two ends.
pub fn route_around(
    g: &Geometry,
    s: usize,
    from: [i32; 2],
    to: [i32; 2],
    obstacles: Vec<Placed>,
) -> Option<Waveform> {
    let legs = Legs {
        obstacles: [obstacles, Vec::new()],
        two: false,
    };
    let [w, _] = search(g, s, from, to, legs)?;
    Some(w)
}

/// A shortest-time route in two legs: the first clear of `early` (the neighbours where they
/// stand before they move), the second clear of `late` (where they stand after), meeting
/// at a station clear of both, where the FPU may wait between the legs. `None` when no
/// such pair of legs connects the ends.
pub fn route_in_two_legs(
    g: &Geometry,
    s: usize,
    from: [i32; 2],
    to: [i32; 2],
    [early, late]: [Vec<Placed>; 2],
) -> Option<[Waveform; 2]> {
    let legs = Legs {
        obstacles: [early, late],
        two: true,
    };
    search(g, s, from, to, legs)
}

/// The obstacles a route keeps clear of, per leg, and whether it has a second leg (else
/// every move is in the first, and the second's obstacles are none).
struct Legs {
    obstacles: [Vec<Placed>; 2],
    two: bool,
}

/// A search, or its answer from an earlier one with the same inputs.
fn search(
    g: &Geometry,
    s: usize,
    from: [i32; 2],
    to: [i32; 2],
    legs: Legs,
) -> Option<[Waveform; 2]> {
    let key: RouteKey = (
        (g.id(), s, from, to),
        legs.two,
        legs.obstacles
            .each_ref()
            .map(|leg| leg.iter().map(pose_bits).collect()),
    );
    let routes = || {
        ROUTES
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    };
    if let Some(known) = routes().get(&key) {
        return known.clone();
    }
    let found = Stations::new(g, s, from, to, legs).route();
    let mut routes = routes();
    if routes.len() >= ROUTES_KEPT {
        routes.clear();
    }
    routes.insert(key, found.clone());
    found
}

/// Everything a search depends on: whose stations (its geometry, the FPU, the two ends
/// they are cut around), whether in two legs, and each leg's obstacles' poses.
type RouteKey = (Grid, bool, [Vec<[u64; 4]>; 2]);

/// Searches done before and what they found (a route, or none): the rescue asks the same
/// search again and again (a detour's tries, a pass searched again where the move grew),
/// and each answer is the one the search would give again, so only the time changes.
static ROUTES: LazyLock<Mutex<HashMap<RouteKey, Option<[Waveform; 2]>>>> =
    LazyLock::new(|| Mutex::new(HashMap::new()));

/// Most searches [`ROUTES`] keeps; past that it starts over.
const ROUTES_KEPT: usize = 1024;

/// One FPU's stations between two rests, with its clearance at each from the obstacles
/// of each leg (measured on first need).
struct Stations<'a> {
    g: &'a Geometry,
    s: usize,
    axes: [Vec<i32>; 2],
    start: [usize; 2],
    goal: [usize; 2],
    obstacles: [Vec<Placed>; 2],
    /// Per leg and station: the clearance (NaN: not measured yet).
    clear: [Vec<f64>; 2],
    /// Per leg and obstacle: its slot in this thread's [`Rooms`].
    slots: [Vec<usize>; 2],
    /// Whether the route has a second leg (else every move is in the first).
    two: bool,
    cap: f64,
}

impl<'a> Stations<'a> {
    fn new(
        g: &'a Geometry,
        s: usize,
        from: [i32; 2],
        to: [i32; 2],
        Legs { obstacles, two }: Legs,
    ) -> Stations<'a> {
        let t = g.travel[s];
        let per = [ALPHA_STEPS_PER_DEGREE, BETA_STEPS_PER_DEGREE];
        let axes = [0, 1].map(|k| stations(t[k][0], t[k][1], STATION_DEG * per[k], from[k], to[k]));
        let find = |axis: usize, v: i32| axes[axis].binary_search(&v).expect("a station");
        let start = [find(0, from[0]), find(1, from[1])];
        let goal = [find(0, to[0]), find(1, to[1])];
        let cells = axes[0].len() * axes[1].len();
        let cap = 2.0
            * [
                g.displacement([STATION_DEG * per[0], 0.0]),
                g.displacement([0.0, STATION_DEG * per[1]]),
            ]
            .into_iter()
            .fold(0.0, f64::max);
        let grid = (g.id(), s, from, to);
        let slots = ROOMS.with(|rooms| {
            let mut rooms = rooms.borrow_mut();
            rooms.make_room(obstacles[0].len() + obstacles[1].len());
            [0, 1].map(|leg| {
                obstacles[leg]
                    .iter()
                    .map(|o| rooms.slot(room_key(grid, o), cells))
                    .collect()
            })
        });
        Stations {
            g,
            s,
            axes,
            start,
            goal,
            clear: [vec![f64::NAN; cells], vec![f64::NAN; cells]],
            slots,
            obstacles,
            two,
            cap,
        }
    }

    fn index(&self, c: [usize; 2]) -> usize {
        c[0] * self.axes[1].len() + c[1]
    }

    /// Clearance (exact, capped) at station `c` in leg `leg`.
    fn clearance(&mut self, leg: usize, c: [usize; 2]) -> f64 {
        let k = self.index(c);
        let known = self.clear[leg][k];
        if !known.is_nan() {
            return known;
        }
        let (g, s, cap) = (self.g, self.s, self.cap);
        let at = [self.axes[0][c[0]] as f64, self.axes[1][c[1]] as f64];
        let mut me: Option<Placed> = None;
        let d = ROOMS.with(|rooms| {
            let mut rooms = rooms.borrow_mut();
            let mut d = cap;
            for (o, &slot) in self.obstacles[leg].iter().zip(&self.slots[leg]) {
                let room = &mut rooms.slots[slot];
                let mut v = room.clear[k];
                if v.is_nan() {
                    let me = me.get_or_insert_with(|| g.placed(s, at));
                    v = g.distance_up_to(me, o, cap);
                    room.clear[k] = v;
                }
                d = d.min(v);
            }
            d
        });
        self.clear[leg][k] = d;
        d
    }

    /// Whether the move between stations `c` and `n` in leg `leg` is open: the
    /// clearances at both ends together exceed the displacement between them, so no zone
    /// point can close the gap from both sides.
    fn open(&mut self, leg: usize, c: [usize; 2], n: [usize; 2], gap: f64) -> bool {
        self.clearance(leg, c) + self.clearance(leg, n) >= gap
    }

    /// The legs of a shortest-time route (the second empty without `two`).
    fn route(&mut self) -> Option<[Waveform; 2]> {
        let last_leg = usize::from(self.two);
        if self.clearance(0, self.start) <= 0.0 || self.clearance(last_leg, self.goal) <= 0.0 {
            return None;
        }
        let size = [self.axes[0].len(), self.axes[1].len()];
        let (goal, speed) = (self.goal, self.g.limits.max as f64);
        // Costs in 1/16 segment: one station along an arm at full speed.
        let cost = |axes: &[Vec<i32>; 2], axis: usize, a: usize, b: usize| -> u32 {
            ((axes[axis][a] - axes[axis][b]).abs() as f64 / speed * 16.0).ceil() as u32
        };
        // Lower bound of the rest: both arms' distances at full speed, one after the other.
        let h = |axes: &[Vec<i32>; 2], c: [usize; 2]| -> u32 {
            cost(axes, 0, c[0], goal[0]) + cost(axes, 1, c[1], goal[1])
        };
        // State: station, leg, and the axis of the last move (2: none yet in this leg).
        let state = |cell: usize, leg: usize, last: usize| (cell * 2 + leg) * 3 + last;
        let states = size[0] * size[1] * 6;
        let mut best = vec![u32::MAX; states];
        let mut came: Vec<usize> = vec![usize::MAX; states];
        let mut heap = BinaryHeap::new();
        let s0 = state(self.index(self.start), 0, 2);
        best[s0] = 0;
        heap.push(Reverse((h(&self.axes, self.start), 0u32, s0)));
        let mut expanded = 0;
        let mut reached = None;
        while let Some(Reverse((_, d, st))) = heap.pop() {
            if d > best[st] {
                continue;
            }
            let (cell, leg, last) = (st / 6, st / 3 % 2, st % 3);
            let c = [cell / size[1], cell % size[1]];
            if c == goal && leg == last_leg {
                reached = Some(st);
                break;
            }
            expanded += 1;
            if expanded > BUDGET {
                return None;
            }
            let mut next: heapless::Vec<(usize, u32), 5> = heapless::Vec::new();
            // The second leg may start wherever the FPU is clear of both obstacle sets.
            if leg == 0 && self.two && self.clearance(1, c) > 0.0 {
                let _ = next.push((state(cell, 1, 2), TURN * 16));
            }
            for (axis, delta) in [(0, -1i64), (0, 1), (1, -1), (1, 1)] {
                let v = c[axis] as i64 + delta;
                if v < 0 || v >= size[axis] as i64 {
                    continue;
                }
                let mut n = c;
                n[axis] = v as usize;
                let mut d_steps = [0.0, 0.0];
                d_steps[axis] = (self.axes[axis][n[axis]] - self.axes[axis][c[axis]]) as f64;
                let gap = self.g.displacement(d_steps) + 2.0 * EPSILON_MM;
                if !self.open(leg, c, n, gap) {
                    continue;
                }
                let turn = if last != 2 && last != axis {
                    TURN * 16
                } else {
                    0
                };
                let step = cost(&self.axes, axis, c[axis], n[axis]) + turn;
                let _ = next.push((state(self.index(n), leg, axis), step));
            }
            for (ns, step) in next {
                let nd = d + step;
                if nd < best[ns] {
                    best[ns] = nd;
                    came[ns] = st;
                    let nc = ns / 6;
                    heap.push(Reverse((
                        nd + h(&self.axes, [nc / size[1], nc % size[1]]),
                        nd,
                        ns,
                    )));
                }
            }
        }
        // Back from the goal: the stations passed in each leg, then each leg's moves.
        let mut paths: [Vec<[i32; 2]>; 2] = [Vec::new(), Vec::new()];
        let mut st = reached?;
        while st != usize::MAX {
            let cell = st / 6;
            paths[st / 3 % 2].push([self.axes[0][cell / size[1]], self.axes[1][cell % size[1]]]);
            st = came[st];
        }
        Some(paths.map(|mut p| {
            p.reverse();
            legs(self.g, &p)
        }))
    }
}

/// Whose stations: the geometry, the FPU and the two ends its stations are cut around.
type Grid = (u64, usize, [i32; 2], [i32; 2]);

/// Which obstacle, seen from which FPU's stations: the stations, and the bits of the
/// obstacle's placement (a function of its FPU and step counts, so equal bits mean the
/// same pose).
type RoomKey = (Grid, [u64; 4]);

fn room_key(grid: Grid, o: &Placed) -> RoomKey {
    (grid, pose_bits(o))
}

/// The bits of a placement that tell it from any other of the same geometry.
fn pose_bits(o: &Placed) -> [u64; 4] {
    [
        o.alpha.origin.x.to_bits(),
        o.alpha.origin.y.to_bits(),
        o.alpha.angle.to_bits(),
        o.beta.angle.to_bits(),
    ]
}

/// Clearances of one FPU's stations from single obstacles, kept between searches: a
/// stranded FPU and the neighbours routed again with it search many times among mostly
/// the same neighbours' poses. The values are the ones the search would measure anyway,
/// so the cache changes no route, only how often the same clearance is measured.
#[derive(Default)]
struct Rooms {
    index: HashMap<RoomKey, usize>,
    slots: Vec<Room>,
}

/// One obstacle's clearance at each station (NaN: not measured).
struct Room {
    clear: Vec<f64>,
}

/// Most obstacles' stations a thread keeps (about 0.1 MB each); past that it starts over.
const ROOMS_KEPT: usize = 256;

impl Rooms {
    /// Starts over if `n` more slots might not fit (never while a search holds slots: each
    /// search makes room before it takes its own).
    fn make_room(&mut self, n: usize) {
        if self.slots.len() + n > ROOMS_KEPT {
            self.index.clear();
            self.slots.clear();
        }
    }

    /// The slot of the obstacle `key`, new and unmeasured if it has none.
    fn slot(&mut self, key: RoomKey, cells: usize) -> usize {
        let slots = &mut self.slots;
        *self.index.entry(key).or_insert_with(|| {
            slots.push(Room {
                clear: vec![f64::NAN; cells],
            });
            slots.len() - 1
        })
    }
}

thread_local! {
    static ROOMS: RefCell<Rooms> = RefCell::new(Rooms::default());
}

/// The waveform running a chain of single-arm moves: one profile per straight stretch
/// (consecutive moves of the same arm in the same direction).
fn legs(g: &Geometry, path: &[[i32; 2]]) -> Waveform {
    let mut w = Waveform::new();
    let mut k = 0;
    while k + 1 < path.len() {
        let axis = if path[k + 1][0] != path[k][0] { 0 } else { 1 };
        let dir = (path[k + 1][axis] - path[k][axis]).signum();
        let mut e = k + 1;
        while e + 1 < path.len()
            && path[e + 1][1 - axis] == path[e][1 - axis]
            && (path[e + 1][axis] - path[e][axis]).signum() == dir
        {
            e += 1;
        }
        for x in profile(path[e][axis] - path[k][axis], &g.limits) {
            let mut seg = [0, 0];
            seg[axis] = x;
            w.push(seg);
        }
        k = e;
    }
    w
}
