//! Seeded target-set generators: STARE fields and XSWITCH pair sets.
//!
//! Sky positions are drawn uniformly over the patrol field at a density per arcmin²
//! (converted with the plate scale), then handed to FPUs that can reach them, at most one
//! target per FPU; so a sparse field leaves FPUs idle as a real one would. Everything is
//! drawn from a ChaCha8 generator seeded by the caller: the same seed gives the same set on
//! every machine.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::geometry::Point;
use crate::kinematics::Arms;
use crate::layout::Layout;
use crate::targets::{Target, TargetSet};

/// Square arcminutes of one square millimetre at `plate_scale` arcsec/mm.
pub fn arcmin2_per_mm2(plate_scale: f64) -> f64 {
    (plate_scale / 60.0).powi(2)
}

/// The plate scale of a layout, or an error naming the missing keyword.
pub fn plate_scale(layout: &Layout) -> Result<f64, String> {
    layout.params.plate_scale.ok_or_else(|| {
        format!(
            "{} has no INS.POS.PSCALE; give the plate scale explicitly",
            layout.source
        )
    })
}

/// Spatial index of which FPUs reach a point.
struct Reach<'a> {
    layout: &'a Layout,
    arms: Vec<Arms>,
    cell: f64,
    buckets: std::collections::HashMap<(i64, i64), Vec<usize>>,
    field_radius: f64,
}

impl<'a> Reach<'a> {
    fn new(layout: &'a Layout) -> Reach<'a> {
        let cell = layout.params.max_reach();
        let arms: Vec<Arms> = Arms::of_layout(layout);
        let mut buckets: std::collections::HashMap<(i64, i64), Vec<usize>> = Default::default();
        for (i, u) in layout.units.iter().enumerate() {
            buckets.entry(key(u.centre, cell)).or_default().push(i);
        }
        let field_radius = layout
            .units
            .iter()
            .map(|u| u.centre.norm())
            .fold(0.0, f64::max)
            + cell;
        Reach {
            layout,
            arms,
            cell,
            buckets,
            field_radius,
        }
    }

    /// Indices of units that reach `p` and are still free.
    fn candidates(&self, p: Point, taken: &[bool]) -> Vec<usize> {
        let (cx, cy) = key(p, self.cell);
        let mut out = Vec::new();
        for dx in -1..=1 {
            for dy in -1..=1 {
                for &i in self.buckets.get(&(cx + dx, cy + dy)).into_iter().flatten() {
                    if !taken[i] && !self.layout.units[i].locked && self.arms[i].reaches(p) {
                        out.push(i);
                    }
                }
            }
        }
        out.sort_unstable();
        out
    }

    fn random_point(&self, rng: &mut ChaCha8Rng) -> Point {
        let r = self.field_radius * rng.random::<f64>().sqrt();
        Point::from_polar(r, rng.random_range(0.0..360.0))
    }

    fn area_mm2(&self) -> f64 {
        std::f64::consts::PI * self.field_radius * self.field_radius
    }
}

fn key(p: Point, cell: f64) -> (i64, i64) {
    ((p.x / cell).floor() as i64, (p.y / cell).floor() as i64)
}

fn target(layout: &Layout, i: usize, p: Point, pair: Option<u32>) -> Target {
    Target {
        fpu: layout.units[i].id,
        x_mm: p.x,
        y_mm: p.y,
        parity: None,
        priority: 1,
        pair,
    }
}

/// A STARE field: sky targets at `density` per arcmin², each given to a random free FPU
/// that reaches it. Parity is left free.
pub fn stare(layout: &Layout, plate_scale: f64, density: f64, seed: u64) -> TargetSet {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let reach = Reach::new(layout);
    let n = (density * reach.area_mm2() * arcmin2_per_mm2(plate_scale)).round() as usize;
    let mut taken = vec![false; layout.units.len()];
    let mut set = TargetSet::new(layout);
    for _ in 0..n {
        let p = reach.random_point(&mut rng);
        let c = reach.candidates(p, &taken);
        if c.is_empty() {
            continue;
        }
        let i = c[rng.random_range(0..c.len())];
        taken[i] = true;
        set.targets.push(target(layout, i, p, None));
    }
    set
}

/// An XSWITCH set: objects at `density` per arcmin², each with a sky position
/// `separation` arcsec away in a random direction; a pair is kept only when two different
/// free FPUs take the object and the sky.
pub fn xswitch(
    layout: &Layout,
    plate_scale: f64,
    density: f64,
    separation: f64,
    seed: u64,
) -> TargetSet {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let reach = Reach::new(layout);
    let n = (density * reach.area_mm2() * arcmin2_per_mm2(plate_scale)).round() as usize;
    let sep_mm = separation / plate_scale;
    let mut taken = vec![false; layout.units.len()];
    let mut set = TargetSet::new(layout);
    let mut pair = 0;
    for _ in 0..n {
        let object = reach.random_point(&mut rng);
        let sky = object + Point::from_polar(sep_mm, rng.random_range(0.0..360.0));
        let co = reach.candidates(object, &taken);
        let cs = reach.candidates(sky, &taken);
        // Try object FPUs in random order until one leaves a different FPU for the sky.
        let start = if co.is_empty() {
            0
        } else {
            rng.random_range(0..co.len())
        };
        let choice = (0..co.len())
            .map(|k| co[(start + k) % co.len()])
            .find_map(|i| {
                let others: Vec<usize> = cs.iter().copied().filter(|&j| j != i).collect();
                (!others.is_empty()).then_some((i, others))
            });
        let Some((i, others)) = choice else {
            continue;
        };
        let j = others[rng.random_range(0..others.len())];
        taken[i] = true;
        taken[j] = true;
        pair += 1;
        set.targets.push(target(layout, i, object, Some(pair)));
        set.targets.push(target(layout, j, sky, Some(pair)));
    }
    set
}
