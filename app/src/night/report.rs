//! What a night did, per block and for the night, and its table as printed.

use serde::Serialize;

use crate::observe::Metrology;

/// One exposure of a block: what the camera saw before adjusting (after the plate
/// drifted), and after the last correction round.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ExposureReport {
    /// The plate's temperature offset (K).
    pub plate_k: f64,
    /// Before the corrections (with a camera).
    pub seen: Option<Metrology>,
    /// After the last correction round (with corrections).
    pub corrected: Option<Metrology>,
    /// FPUs whose correction was refused as too large, over the rounds.
    pub too_large: usize,
    /// FPUs not corrected for another reason (out of reach, unseen, a neighbour too
    /// close), over the rounds.
    pub not_corrected: usize,
}

/// One block.
#[derive(Debug, Clone, Default, Serialize)]
pub struct BlockReport {
    /// Its name.
    pub name: String,
    /// `targets` (planned when it came), `planned ahead` or `path file`.
    pub kind: &'static str,
    /// It kept the targets of the block before: no reverse, no blind move.
    pub stayed: bool,
    /// FPUs given a target.
    pub planned: usize,
    /// FPUs the plan put on target.
    pub reached: usize,
    /// Segments of its move (0 when it stayed).
    pub segments: usize,
    /// Its exposures, in order.
    pub exposures: Vec<ExposureReport>,
    /// Contacts in the simulated world during the block (in-process simulator only).
    pub contacts: Option<usize>,
    /// The plate's temperature offset at its end (K).
    pub plate_k: f64,
    /// Driver-clock time (s).
    pub virtual_s: f64,
    /// Wall time (s).
    pub wall_s: f64,
    /// Why it stopped, if it did.
    pub failed: Option<String>,
    /// After a failure: whether recovery brought the grid home.
    pub recovered: bool,
    /// The controller's journal lines of the block.
    #[serde(skip)]
    pub journal: Vec<String>,
}

/// The night.
#[derive(Debug, Clone, Default, Serialize)]
pub struct NightReport {
    /// The blocks, in order (a night stops at a block recovery could not mend).
    pub blocks: Vec<BlockReport>,
    /// Wall time of the start and the preparation (planning the `ahead` blocks) (s).
    pub preparation_s: f64,
    /// Driver-clock time of the way home after the last block (s).
    pub home_s: f64,
    /// FPUs in the grid.
    pub fpus: usize,
    /// FPUs at the datum at the end.
    pub back_at_datum: usize,
    /// Contacts in the simulated world over the night.
    pub contacts: Option<usize>,
    /// Driver-clock time of the night (s).
    pub virtual_s: f64,
    /// Wall time (s).
    pub wall_s: f64,
    /// The gearbox calibration tables the night used.
    pub tables: crate::observe::TablesUsed,
    /// The controller's journal after the last block.
    #[serde(skip)]
    pub journal: Vec<String>,
}

impl BlockReport {
    /// The blind move's true accuracy (rms µm), when it made one and the simulator knows.
    pub fn blind_rms_um(&self) -> Option<f64> {
        (!self.stayed)
            .then(|| {
                self.exposures
                    .first()?
                    .seen
                    .as_ref()?
                    .truth
                    .map(|t| t.rms_um)
            })
            .flatten()
    }

    /// The worst true rms (µm) after correction over its exposures.
    pub fn corrected_rms_um(&self) -> Option<f64> {
        self.exposures
            .iter()
            .filter_map(|e| e.corrected.as_ref()?.truth.map(|t| t.rms_um))
            .reduce(f64::max)
    }

    /// The worst true max (µm) after correction over its exposures.
    pub fn corrected_max_um(&self) -> Option<f64> {
        self.exposures
            .iter()
            .filter_map(|e| e.corrected.as_ref()?.truth.map(|t| t.max_um))
            .reduce(f64::max)
    }

    /// The worst true rms (µm) seen before adjusting, on exposures after the first (how
    /// far the drift took the fibres).
    pub fn drifted_rms_um(&self) -> Option<f64> {
        self.exposures
            .iter()
            .skip(usize::from(!self.stayed))
            .filter_map(|e| e.seen.as_ref()?.truth.map(|t| t.rms_um))
            .reduce(f64::max)
    }
}

impl NightReport {
    /// The table: one line per block, then the night's line.
    pub fn table(&self) -> String {
        let um = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.1}"));
        let mut out = self.tables.line();
        out.push('\n');
        out.push_str(
            "block                 kind           on target   blind µm  drifted µm  corrected µm (max)  contacts  virtual s  wall s  outcome\n",
        );
        for b in &self.blocks {
            out.push_str(&format!(
                "{:<21} {:<14} {:>4} / {:<4}  {:>8}  {:>10}  {:>12} ({:>5})  {:>8}  {:>9.1}  {:>6.2}  {}\n",
                truncate(&b.name, 21),
                if b.stayed { "stays" } else { b.kind },
                b.reached,
                b.planned,
                um(b.blind_rms_um()),
                um(b.drifted_rms_um()),
                um(b.corrected_rms_um()),
                um(b.corrected_max_um()),
                b.contacts.map_or("-".to_string(), |k| k.to_string()),
                b.virtual_s,
                b.wall_s,
                match (&b.failed, b.recovered) {
                    (None, _) => "ok".to_string(),
                    (Some(e), true) => format!("failed, recovered: {e}"),
                    (Some(e), false) => format!("failed, not recovered: {e}"),
                }
            ));
        }
        let failed = self.blocks.iter().filter(|b| b.failed.is_some()).count();
        out.push_str(&format!(
            "night: {} blocks ({} failed), {} of {} FPUs home at the end, contacts {}, virtual {:.1} s, wall {:.1} s (preparation {:.1} s)\n",
            self.blocks.len(),
            failed,
            self.back_at_datum,
            self.fpus,
            self.contacts.map_or("-".to_string(), |k| k.to_string()),
            self.virtual_s,
            self.wall_s,
            self.preparation_s
        ));
        out
    }
}

fn truncate(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_string()
    } else {
        s.chars().take(n - 1).chain(['…']).collect()
    }
}

impl NightReport {
    /// How `fps night` judges a night: contacts, a block that failed and was not
    /// recovered, or FPUs not home make it a failure (the error says which).
    pub fn verdict(&self) -> Result<(), String> {
        if let Some(k) = self.contacts.filter(|&k| k > 0) {
            return Err(format!("{k} contacts in the simulated world"));
        }
        if let Some(b) = self
            .blocks
            .iter()
            .find(|b| b.failed.is_some() && !b.recovered)
        {
            return Err(format!("block `{}` failed and was not recovered", b.name));
        }
        if self.back_at_datum < self.fpus {
            return Err(format!(
                "{} of {} FPUs are not home",
                self.fpus - self.back_at_datum,
                self.fpus
            ));
        }
        Ok(())
    }
}
