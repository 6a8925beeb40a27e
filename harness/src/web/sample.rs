//! One look at the simulated grid: every FPU's arms where they truly are, its colour,
//! the touching pairs, the bus load since the last look, and what happened meanwhile
//! (commands, error replies, faults, contacts) as log entries.

use std::sync::{Arc, Mutex};

use focal_plane::Point;
use focal_plane::canmap::BUSES_PER_GATEWAY;
use focal_plane::kinematics::Arms;
use fpu_firmware::Ticks;
use fpu_firmware::waveform::WaveformTable;
use fpu_firmware::wire::{ErrorCode, FpuState};
use gateway_sim::{Fault, Grid, Scope};

use super::frame::{Drawn, Frame};
use super::log::Entry;
use super::look::{Facts, Look};
use super::tally::Counts;
use crate::trace::describe::code_name;

/// Error-reply FPUs named in one log line; the rest are counted.
const NAMED: usize = 6;

/// A grid the view is attached to, and where its last look left off.
pub struct Attached {
    /// The grid.
    pub grid: Arc<Mutex<Grid>>,
    /// Its bus tally.
    pub tally: Arc<Mutex<Counts>>,
    /// Every FPU's arms.
    pub arms: Vec<Arms>,
    /// Layout ids by driver id (what the log names).
    pub ids: Vec<u32>,
    /// Each FPU's target, if it has one.
    pub targets: Vec<Option<Point>>,
    /// On-target tolerance (mm).
    pub tolerance_mm: f64,
    /// The controller's UNKNOWN and fixed flags, by driver id, once it runs.
    pub beliefs: Option<Vec<(bool, bool)>>,
    contacts_seen: usize,
    faults_seen: usize,
    last_now: Option<Ticks>,
}

impl Attached {
    /// Attaches to `grid`, whose sink already feeds `tally`.
    pub fn new(grid: Arc<Mutex<Grid>>, tally: Arc<Mutex<Counts>>) -> Attached {
        let (arms, ids, tolerance_mm, n, contacts_seen, faults_seen) = {
            let g = grid.lock().expect("grid lock");
            (
                Arms::of_layout(&g.layout),
                g.layout.units.iter().map(|u| u.id).collect(),
                g.layout.params.tolerance_um / 1000.0,
                g.layout.units.len(),
                g.world.contacts.len(),
                g.faults_applied.len(),
            )
        };
        Attached {
            grid,
            tally,
            arms,
            ids,
            targets: vec![None; n],
            tolerance_mm,
            beliefs: None,
            contacts_seen,
            faults_seen,
            last_now: None,
        }
    }

    fn id(&self, f: usize) -> String {
        self.ids
            .get(f)
            .map_or(format!("driver {f}"), |i| i.to_string())
    }

    /// Takes a look: the frame, and log entries for what happened since the last.
    pub fn sample(&mut self) -> (Frame, Vec<Entry>) {
        let g = self.grid.lock().expect("grid lock");
        let now = g.now;
        let t = now as f64 / 1e7;
        let n = g.nodes.len();
        let touching: Vec<(usize, usize)> = g.world.touching().collect();
        let mut touches = vec![false; n];
        for &(a, b) in &touching {
            touches[a] = true;
            touches[b] = true;
        }
        let fpus = g
            .nodes
            .iter()
            .enumerate()
            .map(|(i, node)| {
                let a = node.physical.angles();
                let fibre = self.arms[i].fibre(a);
                let (unknown, fixed) = self
                    .beliefs
                    .as_ref()
                    .and_then(|b| b.get(i).copied())
                    .unwrap_or((false, false));
                let firmware = node.firmware.as_ref();
                let look = Look::of(&Facts {
                    state: firmware.map(|f| f.state()),
                    touching: touches[i] || node.physical.collision_input,
                    steps: node.physical.steps,
                    // (Read only while it moves: the rest of the time it does not matter.)
                    stepping: firmware
                        .is_some_and(|f| f.state() == FpuState::Moving && stepping(f.waveform())),
                    target_distance_mm: self
                        .targets
                        .get(i)
                        .copied()
                        .flatten()
                        .map(|p| p.distance(fibre)),
                    tolerance_mm: self.tolerance_mm,
                    unknown,
                    fixed,
                });
                Drawn {
                    elbow: self.arms[i].elbow(a),
                    fibre,
                    look,
                }
            })
            .collect();
        let mut log = Vec::new();
        for c in &g.world.contacts[self.contacts_seen.min(g.world.contacts.len())..] {
            log.push(Entry {
                t: c.at as f64 / 1e7,
                kind: "contact",
                text: format!(
                    "contact FPU {} – FPU {} ({:?} / {:?}){}",
                    self.id(c.a),
                    self.id(c.b),
                    c.zones.0,
                    c.zones.1,
                    if c.detected {
                        ""
                    } else {
                        ", not seen by the protection circuit"
                    }
                ),
                count: 1,
            });
        }
        for (at, f) in &g.faults_applied[self.faults_seen.min(g.faults_applied.len())..] {
            log.push(Entry {
                t: *at as f64 / 1e7,
                kind: "fault",
                text: format!("fault: {}", self.fault_words(f)),
                count: 1,
            });
        }
        self.contacts_seen = g.world.contacts.len();
        self.faults_seen = g.faults_applied.len();
        let contacts = g.world.contacts.len() as u32;
        let gateways = g.gateways.len();
        drop(g);

        let counts = std::mem::take(&mut *self.tally.lock().expect("tally lock"));
        let window = self.last_now.map_or(0, |l| now.saturating_sub(l));
        self.last_now = Some(now);
        let bus_load = (0..gateways)
            .map(|gw| {
                let busy: u64 = (0..BUSES_PER_GATEWAY)
                    .filter_map(|b| counts.busy.get(gw * BUSES_PER_GATEWAY + b))
                    .sum();
                if window == 0 {
                    0.0
                } else {
                    busy as f64 / (window * BUSES_PER_GATEWAY as u64) as f64
                }
            })
            .collect();
        for ((code, broadcast), k) in &counts.commands {
            log.push(Entry {
                t,
                kind: "cmd",
                text: format!(
                    "→ {}{}",
                    code_name(*code),
                    if *broadcast { " (broadcast)" } else { "" }
                ),
                count: *k,
            });
        }
        for ((code, error), fpus) in &counts.errors {
            let named: Vec<String> = fpus.iter().take(NAMED).map(|&f| self.id(f)).collect();
            log.push(Entry {
                t,
                kind: "err",
                text: format!(
                    "← {} error {:?} from FPU {}{}",
                    code_name(*code),
                    ErrorCode::from_u8(*error).unwrap_or(ErrorCode::InvalidCommand),
                    named.join(", "),
                    if fpus.len() > NAMED {
                        format!(" and {} more", fpus.len() - NAMED)
                    } else {
                        String::new()
                    }
                ),
                count: 1,
            });
        }
        if counts.damaged > 0 {
            log.push(Entry {
                t,
                kind: "fault",
                text: "frames lost or corrupted by a fault".into(),
                count: counts.damaged,
            });
        }
        log.sort_by(|a, b| a.t.total_cmp(&b.t));
        (
            Frame {
                time_s: t,
                contacts,
                bus_load,
                touching,
                fpus,
            },
            log,
        )
    }

    /// A fault in words, FPUs by layout id.
    fn fault_words(&self, f: &Fault) -> String {
        let scope = |s: &Scope| match s {
            Scope::Fpu(i) => format!("FPU {}", self.id(*i)),
            Scope::Bus(g, b) => format!("gateway {g} bus {b}"),
            Scope::Gateway(g) => format!("gateway {g}"),
            Scope::Grid => "the grid".into(),
        };
        let arm = |a: usize| if a == 0 { "alpha" } else { "beta" };
        match f {
            Fault::ForceContact { a, b, on } => format!(
                "{} FPU {} – FPU {}",
                if *on { "contact" } else { "release" },
                self.id(*a),
                self.id(*b)
            ),
            Fault::PowerOff(s) => format!("power off {}", scope(s)),
            Fault::PowerOn(s) => format!("power on {}", scope(s)),
            Fault::StuckMotor { fpu, arm: a, on } => format!(
                "{} FPU {} {}",
                if *on { "stuck" } else { "unstuck" },
                self.id(*fpu),
                arm(*a)
            ),
            Fault::StepLoss { fpu, arm: a, every } => {
                format!("step loss FPU {} {} every {every}", self.id(*fpu), arm(*a))
            }
            Fault::CanOverflow { fpu } => format!("CAN overflow FPU {}", self.id(*fpu)),
            Fault::FrameLoss { bus, probability } => {
                format!("frame loss on bus {bus}, probability {probability}")
            }
            Fault::FrameCorruption { bus, probability } => {
                format!("frame corruption on bus {bus}, probability {probability}")
            }
            Fault::BrokenTriggerLine { gateway, on } => format!(
                "trigger line to gateway {gateway} {}",
                if *on { "broken" } else { "mended" }
            ),
            Fault::TriggerDelay { gateway, ticks } => format!(
                "trigger line to gateway {gateway} delayed by {} µs",
                ticks / 10
            ),
            Fault::TcpDisconnect { gateway } => format!("gateway {gateway} drops its client"),
        }
    }
}

/// Whether a waveform has a segment with steps (one of zeros moves nothing).
fn stepping(w: &WaveformTable) -> bool {
    (0..w.len()).any(|k| w.executed_segment(k) != [0, 0])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::web::tally::TallySink;

    #[test]
    fn a_look_at_a_grid_shows_its_fpus_contacts_and_faults() {
        let layout = focal_plane::grid::moons_like().patch(7).unwrap();
        let mut grid = Grid::new(layout, gateway_sim::GridConfig::default()).unwrap();
        let tally = Arc::new(Mutex::new(Counts::default()));
        grid.capture = Some(Box::new(TallySink(tally.clone())));
        let grid = Arc::new(Mutex::new(grid));
        let mut a = Attached::new(grid.clone(), tally);
        let (f, log) = a.sample();
        assert_eq!(f.fpus.len(), 7);
        assert!(
            f.fpus.iter().all(|d| d.look == Look::AtDatum),
            "power-on datum"
        );
        assert!(log.is_empty(), "{log:?}");
        {
            let mut g = grid.lock().unwrap();
            g.apply(Fault::ForceContact {
                a: 0,
                b: 1,
                on: true,
            });
            g.advance(20_000);
        }
        let (f, log) = a.sample();
        assert_eq!(f.touching, vec![(0, 1)]);
        assert_eq!(f.contacts, 1);
        let (id0, id1) = (a.id(0), a.id(1));
        for want in [
            format!("fault: contact FPU {id0} – FPU {id1}"),
            format!("contact FPU {id0} – FPU {id1}"),
        ] {
            assert!(
                log.iter().any(|e| e.text.starts_with(&want)),
                "{want}: {log:?}"
            );
        }
        assert_eq!(f.fpus[0].look, Look::Collided);
        assert_eq!(f.fpus[1].look, Look::Collided);
        // What was logged once is not logged again.
        let (_, again) = a.sample();
        assert!(again.is_empty(), "{again:?}");
    }
}
