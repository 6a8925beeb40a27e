//! Per-call cost of the geometry primitives planners and the world lean on: the exact
//! pair test, the exact distance, the fast clearance, the swept test, inverse and forward
//! kinematics, and a whole-field conflict check. Configurations come from a fixed seed and
//! mix touching, near and far neighbour pairs.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use focal_plane::conflict::{self, CheckOptions};
use focal_plane::contact::{self, AngleMove, Placed};
use focal_plane::kinematics::{ArmAngles, Arms, Parity};
use focal_plane::neighbours::Neighbours;
use focal_plane::zones::ZoneSet;
use focal_plane::{Point, generate, grid};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn pairs(n: usize) -> Vec<(Placed, Placed)> {
    let p = grid::published_params();
    let a = Arms::new(&p, Point::new(0.0, 0.0), 0.0);
    let b = Arms::new(&p, Point::new(25.0, 0.0), 0.0);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut angles = || ArmAngles {
        alpha: rng.random_range(-180.0..180.0),
        beta: rng.random_range(-180.0..150.0),
    };
    (0..n)
        .map(|_| (Placed::new(&a, angles()), Placed::new(&b, angles())))
        .collect()
}

fn bench(c: &mut Criterion) {
    let zs = ZoneSet::from_params(&grid::published_params()).unwrap();
    let configs = pairs(1024);
    let mut k = 0;
    let mut next = || {
        k = (k + 1) % configs.len();
        &configs[k]
    };
    c.bench_function("exact contact test (pair)", |bch| {
        bch.iter(|| {
            let (a, b) = next();
            black_box(contact::contact(&zs, a, b))
        })
    });
    c.bench_function("exact distance (pair)", |bch| {
        bch.iter(|| {
            let (a, b) = next();
            black_box(contact::distance(&zs, a, b))
        })
    });
    c.bench_function("fast clearance (pair)", |bch| {
        bch.iter(|| {
            let (a, b) = next();
            black_box(contact::clearance(&zs, a, b))
        })
    });
    let p = grid::published_params();
    let arms = Arms::new(&p, Point::new(10.0, -5.0), 0.0);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let targets: Vec<Point> = (0..1024)
        .map(|_| {
            arms.centre
                + Point::from_polar(rng.random_range(9.0..25.0), rng.random_range(0.0..360.0))
        })
        .collect();
    let mut t = 0;
    c.bench_function("inverse kinematics", |bch| {
        bch.iter(|| {
            t = (t + 1) % targets.len();
            black_box(arms.inverse(targets[t], Parity::Right))
        })
    });
    c.bench_function("forward kinematics (fibre)", |bch| {
        bch.iter(|| {
            t = (t + 1) % targets.len();
            black_box(arms.fibre(ArmAngles {
                alpha: targets[t].x,
                beta: targets[t].y,
            }))
        })
    });
    let a = Arms::new(&p, Point::new(0.0, 0.0), 0.0);
    let b = Arms::new(&p, Point::new(25.0, 0.0), 0.0);
    let moves = [(
        AngleMove {
            from: ArmAngles {
                alpha: -180.0,
                beta: 0.0,
            },
            to: ArmAngles {
                alpha: 90.0,
                beta: 120.0,
            },
        },
        AngleMove {
            from: ArmAngles {
                alpha: -180.0,
                beta: 0.0,
            },
            to: ArmAngles {
                alpha: -60.0,
                beta: 100.0,
            },
        },
    )];
    c.bench_function("swept test (two FPUs, one move)", |bch| {
        bch.iter(|| black_box(contact::swept_contact(&zs, &a, moves[0].0, &b, moves[0].1)))
    });
    let layout = grid::moons_like();
    let n = Neighbours::of(&layout);
    let set = generate::stare(&layout, 1.718, 20.0, 3);
    let mut group = c.benchmark_group("field");
    group.sample_size(10);
    group.bench_function(
        "conflict check (generated grid, dense STARE field)",
        |bch| {
            bch.iter(|| {
                black_box(conflict::check(&layout, &zs, &n, &set, CheckOptions::default()).clear())
            })
        },
    );
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
