//! A focal-plane layout: parameters shared by all positioners and the units themselves.
//!
//! Parameters are data, not constants: the 2016 grid file and the 2015 test-case files
//! differ in arm widths, zone keywords and speed limits, so everything is read and kept.

use std::collections::BTreeMap;
use std::path::Path;

use crate::geometry::Point;
use crate::paf::{Paf, PafError};
use crate::sizes;
use crate::text::number;

pub use crate::params::PositionerParams;

/// One positioner unit (`INS.POSn.*` and `INS.FIBREn.*`).
#[derive(Debug, Clone, PartialEq)]
pub struct Unit {
    /// The layout's id (`n` in `INS.POSn`).
    pub id: u32,
    /// Centre (mm).
    pub centre: Point,
    /// As-assembled orientation (deg).
    pub orientation: f64,
    /// Column and row in the hexagonal grid.
    pub column: i32,
    /// Row in the hexagonal grid.
    pub row: i32,
    /// Simulated unit.
    pub simulated: bool,
    /// Locked: the answer to the file's "Is positioner n locked?" (`LOCK`). The file's
    /// comment also says "(T=ok/F=locked)", which contradicts its question; every unit of
    /// the real grid says "F" while the real fields give targets to 979–1039 of them, so
    /// "F" is read as not locked.
    pub locked: bool,
    /// Default (or locked) fibre position (mm); the 2015 test-case files omit it.
    pub fibre_default: Option<Point>,
    /// Fibre healthy.
    pub fibre_healthy: bool,
    /// Spectrograph the fibre feeds.
    pub spectrograph: String,
}

/// An acquisition-camera site (a grid site without an FPU).
#[derive(Debug, Clone, PartialEq)]
pub struct AcquisitionCamera {
    /// The layout's id.
    pub id: u32,
    /// Centre (mm).
    pub centre: Point,
    /// Field of view (arcsec).
    pub fov_arcsec: f64,
    /// Grid column.
    pub column: i32,
    /// Grid row.
    pub row: i32,
}

/// A complete layout.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// Where it came from (file name, or `generated:…`).
    pub source: String,
    /// Common parameters.
    pub params: PositionerParams,
    /// Units ordered by id; a unit's index here is its driver FPU id.
    pub units: Vec<Unit>,
    /// Acquisition cameras ordered by id.
    pub acquisition: Vec<AcquisitionCamera>,
}

impl Layout {
    /// Reads a PAF layout file.
    pub fn read(path: &Path) -> Result<Layout, PafError> {
        Layout::from_paf(&Paf::read(path)?)
    }

    /// Builds a layout from a parsed PAF file.
    pub fn from_paf(paf: &Paf) -> Result<Layout, PafError> {
        let params = PositionerParams::from_paf(paf)?;
        let mut units = Vec::new();
        for id in indices(paf, "INS.POS", ".RFOCAL")? {
            units.push(unit(paf, id)?);
        }
        let mut acquisition = Vec::new();
        for id in indices(paf, "INS.ACQ", ".RFOCAL")? {
            let k = |s: &str| format!("INS.ACQ{id}.{s}");
            acquisition.push(AcquisitionCamera {
                id,
                centre: centre(
                    paf,
                    &format!("acquisition camera {id}"),
                    &k("RFOCAL"),
                    &k("THFOCAL"),
                )?,
                fov_arcsec: positive(paf, &k("FOV"), sizes::MAX_FOV_ARCSEC, "field of view", "″")?,
                column: grid_index(paf, &k("COLUMN"))?,
                row: grid_index(paf, &k("ROW"))?,
            });
        }
        if units.is_empty() {
            return Err(paf.error("INS.POS1.RFOCAL", "no positioner units in the file"));
        }
        let layout = Layout {
            source: paf.file.clone(),
            params,
            units,
            acquisition,
        };
        sizes::check_sites(paf, &layout)?;
        Ok(layout)
    }

    /// The `n` units nearest the field centre (a compact patch, in id order), for tests
    /// and small simulations.
    pub fn central(&self, n: usize) -> Layout {
        let mut units = self.units.clone();
        units.sort_by(|a, b| {
            a.centre
                .norm()
                .total_cmp(&b.centre.norm())
                .then(a.id.cmp(&b.id))
        });
        units.truncate(n);
        units.sort_by_key(|u| u.id);
        Layout {
            source: format!("{} (central {n})", self.source),
            params: self.params.clone(),
            units,
            acquisition: Vec::new(),
        }
    }

    /// [`Layout::central`] for a count a user gave: refuses 0 (an empty grid has no
    /// voltages, buses or moves) and more units than the layout has (silently serving fewer
    /// would hide the mistake). The error says the allowed range; callers prefix the option.
    pub fn patch(&self, n: usize) -> Result<Layout, String> {
        let max = self.units.len();
        if n == 0 || n > max {
            return Err(format!(
                "{n} FPUs: {} has {max}, give 1..={max}",
                self.source
            ));
        }
        Ok(self.central(n))
    }

    /// Whether `claimed` names this layout: the same source string, or (for layout files)
    /// the same file once both paths are resolved, or the same file name where the claimed
    /// path does not resolve from here (made in another directory).
    pub fn is_named(&self, claimed: &str) -> bool {
        let actual = &self.source;
        if claimed == actual {
            return true;
        }
        if claimed.starts_with("generated:") || actual.starts_with("generated:") {
            return false;
        }
        let (c, a) = (std::path::Path::new(claimed), std::path::Path::new(actual));
        match (std::fs::canonicalize(c), std::fs::canonicalize(a)) {
            (Ok(c), Ok(a)) => c == a,
            _ => c.file_name().is_some() && c.file_name() == a.file_name(),
        }
    }

    /// Whether this layout is the one `claimed` names or a central part of it
    /// ([`Layout::central`]: the same units, fewer of them), so that what was made for the
    /// whole of it still means the same here.
    pub fn is_part_of(&self, claimed: &str) -> bool {
        if self.is_named(claimed) {
            return true;
        }
        let Some((whole, part)) = self.source.rsplit_once(" (central ") else {
            return false;
        };
        let whole_layout = Layout {
            source: whole.to_string(),
            params: self.params.clone(),
            units: Vec::new(),
            acquisition: Vec::new(),
        };
        part.strip_suffix(')')
            .is_some_and(|n| n.parse::<usize>().is_ok())
            && whole_layout.is_named(claimed)
    }

    /// The unit with a layout id.
    pub fn unit(&self, id: u32) -> Option<&Unit> {
        self.units
            .binary_search_by_key(&id, |u| u.id)
            .ok()
            .map(|i| &self.units[i])
    }

    /// The driver FPU index (position in [`Layout::units`]) of a layout id.
    pub fn index_of(&self, id: u32) -> Option<usize> {
        self.units.binary_search_by_key(&id, |u| u.id).ok()
    }
}

impl PositionerParams {
    fn from_paf(paf: &Paf) -> Result<PositionerParams, PafError> {
        let n = |k: &str| paf.required(&format!("INS.POS.{k}"));
        let o = |k: &str| paf.number(&format!("INS.POS.{k}"));
        let mut all = BTreeMap::new();
        for (key, _) in paf.with_prefix("INS.POS.") {
            all.insert(key["INS.POS.".len()..].to_string(), paf.required(key)?);
        }
        let pair = |a: Option<f64>, b: Option<f64>| a.zip(b);
        let speed = |i: u8| -> Result<Option<(f64, f64, f64)>, PafError> {
            Ok(
                match (
                    o(&format!("SLOW{i}"))?,
                    o(&format!("FAST{i}"))?,
                    o(&format!("CHANGE{i}"))?,
                ) {
                    (Some(s), Some(f), Some(c)) => Some((s, f, c)),
                    _ => None,
                },
            )
        };
        let params = PositionerParams {
            length1: n("LENGTH1")?,
            length2: n("LENGTH2")?,
            width1: n("WIDTH1")?,
            width2: n("WIDTH2")?,
            alpha_limits: (n("LOW1")?, n("HIGH1")?),
            beta_limits: (n("LOW2")?, n("HIGH2")?),
            min_dist: n("MINDIST")?,
            tolerance_um: n("TOLER")?,
            curvature_radius: n("CURVRAD")?,
            safety: n("SAFETY")?,
            plate_scale: o("PSCALE")?,
            fp_diameter: o("FPDIAM")?,
            default_angles: pair(o("DEF1")?, o("DEF2")?),
            speed_limits: speed(1)?.zip(speed(2)?).map(|(a, b)| [a, b]),
            max_steps: match paf.get("INS.POS.MAXSTEP") {
                Some(_) => Some(paf.integer_in("INS.POS.MAXSTEP", 1..=u32::from(u16::MAX))?),
                None => None,
            },
            all,
        };
        crate::sizes::check(paf, &params)?;
        for (key, (lo, hi)) in [("LOW1", params.alpha_limits), ("LOW2", params.beta_limits)] {
            if lo >= hi {
                return Err(paf.error(
                    &format!("INS.POS.{key}"),
                    format!("lower limit {lo} not below upper {hi}"),
                ));
            }
        }
        Ok(params)
    }

    /// Outer radius of the patrol annulus (mm): both arms stretched.
    pub fn max_reach(&self) -> f64 {
        self.length1 + self.length2
    }

    /// Inner radius of the patrol annulus (mm): arms folded.
    pub fn min_reach(&self) -> f64 {
        (self.length2 - self.length1).abs()
    }
}

/// The sorted ids `n` of keywords `{prefix}{n}{suffix}`.
fn indices(paf: &Paf, prefix: &str, suffix: &str) -> Result<Vec<u32>, PafError> {
    let mut ids = Vec::new();
    for (key, _) in paf.with_prefix(prefix) {
        let Some(rest) = key[prefix.len()..].strip_suffix(suffix) else {
            continue;
        };
        if rest.is_empty() || rest.contains('.') {
            continue;
        }
        // Written the one way: `INS.POS02` next to `INS.POS2` would be a second unit 2.
        let id = rest
            .parse::<u32>()
            .ok()
            .filter(|id| id.to_string() == rest)
            .ok_or_else(|| {
                paf.error(
                    key,
                    format!("`{rest}` is not a unit number (decimal digits, no leading zero, at most {})", u32::MAX),
                )
            })?;
        ids.push(id);
    }
    ids.sort_unstable();
    Ok(ids)
}

fn unit(paf: &Paf, id: u32) -> Result<Unit, PafError> {
    let p = |s: &str| format!("INS.POS{id}.{s}");
    let f = |s: &str| format!("INS.FIBRE{id}.{s}");
    let centre = centre(paf, &format!("FPU {id}"), &p("RFOCAL"), &p("THFOCAL"))?;
    let fibre = match (paf.get(&f("RFOCAL")), paf.get(&f("THFOCAL"))) {
        // Not checked against the arms' reach: the official 6-FPU test-case file puts
        // fibre 2 at 30.8 mm from its centre (a copy of another unit's position).
        (Some(_), Some(_)) => {
            let fibre = Point::from_polar(
                paf.required_in(
                    &f("RFOCAL"),
                    0.0..=sizes::MAX_PLATE_RADIUS_MM,
                    "fibre radius",
                    " mm",
                )?,
                paf.required_in(&f("THFOCAL"), -360.0..=360.0, "fibre angle", "°")?,
            );
            Some(fibre)
        }
        (None, None) => None,
        (None, Some(_)) => return Err(paf.error(&f("RFOCAL"), "missing (THFOCAL is given)")),
        (Some(_), None) => return Err(paf.error(&f("THFOCAL"), "missing (RFOCAL is given)")),
    };
    Ok(Unit {
        id,
        centre,
        orientation: paf.required_in(&p("ORIENT"), -360.0..=360.0, "orientation", "°")?,
        column: grid_index(paf, &p("COLUMN"))?,
        row: grid_index(paf, &p("ROW"))?,
        simulated: paf.flag(&p("SIM"))?,
        locked: paf.flag(&p("LOCK"))?,
        fibre_default: fibre,
        fibre_healthy: paf.flag(&f("HEALTH"))?,
        spectrograph: paf.string(&f("SPECTRO"))?.to_string(),
    })
}

/// The centre of `site` (e.g. "FPU 14") on the plate: `0 ≤ r ≤ MAX_PLATE_RADIUS_MM`,
/// `−360 ≤ θ ≤ 360`.
fn centre(paf: &Paf, site: &str, r: &str, theta: &str) -> Result<Point, PafError> {
    let max = sizes::MAX_PLATE_RADIUS_MM;
    let rv = paf.required(r)?;
    if !(0.0..=max).contains(&rv) {
        return Err(paf.error(
            r,
            format!(
                "{site}: centre radius {} mm is off the plate (0 ≤ RFOCAL ≤ {max} mm)",
                number(rv)
            ),
        ));
    }
    let tv = paf.required(theta)?;
    if !(-360.0..=360.0).contains(&tv) {
        return Err(paf.error(
            theta,
            format!(
                "{site}: centre angle {}° outside −360 ≤ THFOCAL ≤ 360°",
                number(tv)
            ),
        ));
    }
    Ok(Point::from_polar(rv, tv))
}

/// A grid column or row: an exact integer in `0..=MAX_GRID_INDEX`.
fn grid_index(paf: &Paf, key: &str) -> Result<i32, PafError> {
    paf.integer_in(key, 0..=sizes::MAX_GRID_INDEX)
}

/// A positive number no larger than `max`.
fn positive(paf: &Paf, key: &str, max: f64, what: &str, unit: &str) -> Result<f64, PafError> {
    let v = paf.required(key)?;
    if !(v > 0.0 && v <= max) {
        return Err(paf.error(
            key,
            format!(
                "{what} {}{unit} outside 0 < {what} ≤ {max}{unit}",
                number(v)
            ),
        ));
    }
    Ok(v)
}
