//! Seeded synthetic catalogues for tests and the benchmark: uniform over the area the
//! FPUs cover, or clustered (half the objects in Gaussian clumps, as galaxies group), with
//! a spread of priorities (10 % class 1, 20 % class 2, 30 % class 3, 40 % class 4).

use focal_plane::geometry::Point;
use planner::instrument::Instrument;

use super::catalogue::{Kind, Object, Position};
use super::rng::Rng;

/// Clumps of a clustered catalogue.
const CLUMPS: usize = 40;
/// Their spread (mm, one sigma).
const CLUMP_SIGMA_MM: f64 = 20.0;

/// The radius (mm) objects are drawn within: the farthest FPU centre plus half a pitch.
pub fn field_radius(inst: &Instrument) -> f64 {
    inst.layout
        .units
        .iter()
        .map(|u| u.centre.norm())
        .fold(0.0, f64::max)
        + 12.5
}

fn in_disc(rng: &mut Rng, radius: f64) -> Point {
    let r = radius * rng.unit().sqrt();
    let t = rng.unit() * std::f64::consts::TAU;
    Point::new(r * t.cos(), r * t.sin())
}

fn priority(rng: &mut Rng) -> u32 {
    match rng.unit() {
        u if u < 0.1 => 1,
        u if u < 0.3 => 2,
        u if u < 0.6 => 3,
        _ => 4,
    }
}

fn object(k: usize, p: Point, priority: u32) -> Object {
    Object {
        id: format!("s{k}"),
        position: Position::Plate {
            x_mm: p.x,
            y_mm: p.y,
        },
        priority,
        kind: Kind::Science,
        line: 0,
    }
}

/// `n` objects uniform over the FPUs' area.
pub fn uniform(inst: &Instrument, n: usize, seed: u64) -> Vec<Object> {
    let mut rng = Rng::new(seed);
    let radius = field_radius(inst);
    (0..n)
        .map(|k| {
            let p = in_disc(&mut rng, radius);
            object(k, p, priority(&mut rng))
        })
        .collect()
}

/// `n` objects, half in Gaussian clumps, half uniform.
pub fn clustered(inst: &Instrument, n: usize, seed: u64) -> Vec<Object> {
    let mut rng = Rng::new(seed);
    let radius = field_radius(inst);
    let centres: Vec<Point> = (0..CLUMPS).map(|_| in_disc(&mut rng, radius)).collect();
    (0..n)
        .map(|k| {
            let p = if k % 2 == 0 {
                let c = centres[rng.below(CLUMPS)];
                loop {
                    let p = c + Point::new(rng.normal(), rng.normal()) * CLUMP_SIGMA_MM;
                    if p.norm() <= radius {
                        break p;
                    }
                }
            } else {
                in_disc(&mut rng, radius)
            };
            object(k, p, priority(&mut rng))
        })
        .collect()
}
