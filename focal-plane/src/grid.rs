//! The built-in MOONS-like grid: the published geometry (25 mm hexagonal pitch, 8 / 17 mm
//! arms, the 2016 zone sizes) on a circular field of about a thousand positioners, with
//! acquisition cameras on seven sites. It is the default when no layout file is given, so
//! a clean clone runs without the real data.

use std::collections::BTreeMap;

use crate::geometry::Point;
use crate::kinematics::{ArmAngles, Arms};
use crate::layout::{AcquisitionCamera, Layout, PositionerParams, Unit};

/// Grid pitch (mm): kept with the other instrument sizes.
pub use crate::sizes::PITCH;
/// Field radius (mm): positioner centres lie within it.
pub const FIELD_RADIUS: f64 = 432.0;

/// The 2016 prototype parameters as published (arm lengths, widths, limits, zones).
pub fn published_params() -> PositionerParams {
    let all: BTreeMap<String, f64> = [
        ("LENGTH1", 8.0),
        ("LENGTH2", 17.0),
        ("WIDTH1", 8.0),
        ("WIDTH2", 4.0),
        ("LOW1", -180.0),
        ("HIGH1", 180.0),
        ("LOW2", -180.0),
        ("HIGH2", 150.0),
        ("MINDIST", 4.0),
        ("TOLER", 20.0),
        ("CURVRAD", 4212.0),
        ("B1", 5.25),
        ("TB2", 2.0),
        ("TB3", 8.25),
        ("TW1", 4.0),
        ("TW2", 3.0),
        ("DL", 8.0),
        ("DW", 4.0),
        ("SAFETY", 0.5),
        ("PSCALE", 1.718),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    PositionerParams {
        length1: 8.0,
        length2: 17.0,
        width1: 8.0,
        width2: 4.0,
        alpha_limits: (-180.0, 180.0),
        beta_limits: (-180.0, 150.0),
        min_dist: 4.0,
        tolerance_um: 20.0,
        curvature_radius: 4212.0,
        safety: 0.5,
        plate_scale: Some(1.718),
        fp_diameter: None,
        default_angles: Some((0.0, 0.0)),
        speed_limits: None,
        max_steps: None,
        all,
    }
}

/// The generated grid's layout source, as path and target files name it.
pub const SOURCE: &str = "generated:moons-like";

/// The generated grid.
pub fn moons_like() -> Layout {
    let params = published_params();
    // Lattice a = (p, 0), b = (p/2, p·√3/2); column = i, row = j (offset to positive).
    let b = Point::new(PITCH / 2.0, PITCH * 3f64.sqrt() / 2.0);
    let n = (FIELD_RADIUS / b.y).ceil() as i32 + 1;
    let acq_sites: Vec<Point> = std::iter::once(Point::new(0.0, 0.0))
        .chain((0..6).map(|k| Point::from_polar(300.0, 30.0 + 60.0 * k as f64)))
        .collect();
    let mut sites = Vec::new();
    for j in -n..=n {
        for i in -2 * n..=2 * n {
            let p = Point::new(i as f64 * PITCH, 0.0) + b * j as f64;
            if p.norm() <= FIELD_RADIUS {
                sites.push((j, i, p));
            }
        }
    }
    sites.sort_by_key(|s| (s.0, s.1));
    // Each acquisition camera takes the site nearest its nominal place.
    let mut acquisition = Vec::new();
    for (k, target) in acq_sites.iter().enumerate() {
        let (idx, _) = sites
            .iter()
            .enumerate()
            .map(|(i, s)| (i, s.2.distance(*target)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .expect("grid has sites");
        let (j, i, p) = sites.remove(idx);
        acquisition.push(AcquisitionCamera {
            id: k as u32 + 1,
            centre: p,
            fov_arcsec: 40.0,
            column: i + 2 * n,
            row: j + n,
        });
    }
    let units = sites
        .into_iter()
        .enumerate()
        .map(|(k, (j, i, centre))| {
            let arms = Arms::new(&params, centre, 0.0);
            Unit {
                id: k as u32 + 1,
                centre,
                orientation: 0.0,
                column: i + 2 * n,
                row: j + n,
                simulated: true,
                locked: false,
                fibre_default: Some(arms.fibre(ArmAngles {
                    alpha: 0.0,
                    beta: 0.0,
                })),
                fibre_healthy: true,
                spectrograph: if centre.x < 0.0 { "A" } else { "B" }.to_string(),
            }
        })
        .collect();
    Layout {
        source: SOURCE.to_string(),
        params,
        units,
        acquisition,
    }
}
