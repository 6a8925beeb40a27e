//! The positioning error model (`gateway_sim::mechanics`): off by default, and with the
//! MOONS preset the blind accuracy and repeatability of the test rig (paper §5.2).

mod common;

use common::{Client, MS};
use focal_plane::grid;
use focal_plane::kinematics::{self, ArmAngles, Arms};
use focal_plane::{Point, layout::Layout};
use fpu_firmware::Arm;
use fpu_firmware::wire::{Request, SegmentFlags, SegmentWord};
use gateway_sim::mechanics::{Camera, ErrorModel, FpuMechanics, Turbulence};
use gateway_sim::node::{Physical, SwitchGeometry};
use gateway_sim::{Grid, GridConfig};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const DATUM: ArmAngles = ArmAngles {
    alpha: -180.0,
    beta: 0.0,
};

/// An FPU at `start`, powered, with `errors`.
fn physical(start: ArmAngles, errors: Option<FpuMechanics>) -> Physical {
    let mut p = Physical::at(start, &SwitchGeometry::default()).with_errors(errors);
    p.motor_power = true;
    p
}

/// Steps arm `arm` by `n` in pieces the motor driver takes.
fn drive(p: &mut Physical, arm: Arm, n: i64) {
    let g = SwitchGeometry::default();
    let mut left = n;
    while left != 0 {
        let k = left.clamp(-30_000, 30_000);
        p.apply_steps(arm, k as i32, &g);
        left -= k;
    }
}

/// The same steps with exact mechanics.
fn nominal(p: &Physical) -> ArmAngles {
    let mut q = p.clone();
    q.errors = None;
    q.angles()
}

fn arms() -> Arms {
    Arms::new(&grid::moons_like().params, Point::new(0.0, 0.0), 0.0)
}

fn mean(xs: &[f64]) -> f64 {
    xs.iter().sum::<f64>() / xs.len() as f64
}

#[test]
fn the_default_model_gives_exactly_todays_angles() {
    let model = ErrorModel::default();
    assert_eq!(model, ErrorModel::none());
    assert!(model.fpu(1, 0).is_none());
    let mut p = physical(DATUM, model.fpu(1, 0));
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut moves = ChaCha8Rng::seed_from_u64(4);
    for _ in 0..200 {
        drive(&mut p, Arm::Alpha, rng.random_range(-5000..5000));
        drive(&mut p, Arm::Beta, rng.random_range(-3000..3000));
        assert!(!p.settle(&mut moves), "nothing drawn without a model");
        p.gear_error = [rng.random_range(-0.01..0.01), 0.0];
        let a = p.angles();
        let g = p.gear_error;
        // Today's formula, verbatim.
        let alpha = p.steps[0] as f64 * (1.0 + g[0]) / kinematics::ALPHA_STEPS_PER_DEGREE
            + kinematics::ALPHA_DATUM_DEG;
        let beta = p.steps[1] as f64 * (1.0 + g[1]) / kinematics::BETA_STEPS_PER_DEGREE
            + kinematics::BETA_DATUM_DEG;
        assert_eq!(a.alpha.to_bits(), alpha.to_bits());
        assert_eq!(a.beta.to_bits(), beta.to_bits());
    }
    assert_eq!((p.jumps, p.travel, p.move_error), (0, [0, 0], [0.0, 0.0]));
    // The moves' stream was never touched.
    let mut fresh = ChaCha8Rng::seed_from_u64(4);
    assert_eq!(moves.random::<u64>(), fresh.random::<u64>());
}

#[test]
fn a_default_grid_has_exact_mechanics_and_its_exposure_is_the_truth() {
    let mut g = Grid::new(grid::moons_like().central(19), GridConfig::default()).unwrap();
    assert!(g.nodes.iter().all(|n| n.physical.errors.is_none()));
    g.nodes[3].physical.steps = [12_345, 2_345];
    g.set_plate_temperature(30.0);
    let truth = g.true_targets();
    assert_eq!(g.exposure(), truth);
    for (i, u) in g.layout.units.iter().enumerate() {
        let a = Arms::new(&g.layout.params, u.centre, u.orientation);
        assert_eq!(truth[i][0], a.fibre(g.nodes[i].physical.angles()));
        assert_eq!(g.true_centres()[i], u.centre);
    }
    // metrology_targets(0) is the truth too, as before.
    assert_eq!(g.metrology_targets(0.0), truth);
}

#[test]
fn the_gearbox_error_is_deterministic_smooth_and_differs_between_fpus() {
    let model = ErrorModel {
        gearbox: ErrorModel::moons().gearbox,
        ..ErrorModel::default()
    };
    let m = model.fpu(7, 3).unwrap();
    assert_eq!(Some(m.clone()), model.fpu(7, 3));
    assert_ne!(Some(m.clone()), model.fpu(7, 4));
    assert_ne!(Some(m.clone()), model.fpu(8, 3));
    // Whatever else was drawn before (another FPU's curve) changes nothing.
    let _ = model.fpu(7, 99);
    assert_eq!(Some(m.clone()), model.fpu(7, 3));
    for arm in 0..2 {
        let spd = [
            kinematics::ALPHA_STEPS_PER_DEGREE,
            kinematics::BETA_STEPS_PER_DEGREE,
        ][arm];
        let range = (360.0 * spd) as i64;
        assert_eq!(m.gearbox_deg(arm, 0), 0.0, "zero at the datum");
        let e: Vec<f64> = (0..=range).map(|s| m.gearbox_deg(arm, s)).collect();
        let biggest = e.iter().fold(0.0f64, |b, x| b.max(x.abs()));
        assert!(
            (0.02..0.5).contains(&biggest),
            "arm {arm}: at most {biggest}°"
        );
        // Smooth: from one step to the next it changes by far less than the error.
        let step = e.windows(2).fold(0.0f64, |b, w| b.max((w[1] - w[0]).abs()));
        assert!(step < 2e-3, "arm {arm}: {step}° in one step");
        // Not a constant scale: the error turns back within the travel.
        let sign_changes = e
            .chunks(500)
            .map(|c| c[c.len() - 1] - c[0])
            .collect::<Vec<_>>()
            .windows(2)
            .filter(|w| w[0] * w[1] < 0.0)
            .count();
        assert!(sign_changes >= 1, "arm {arm}: monotonic");
    }
    // Different arms, different curves.
    assert_ne!(m.gear[0], m.gear[1]);
}

/// A blind move from the datum to a random target (positive motion on both arms): the
/// fibre's distance (mm) from where the counted steps put it.
fn blind_errors(model: &ErrorModel, fpus: usize) -> Vec<f64> {
    let arms = arms();
    let mut targets = ChaCha8Rng::seed_from_u64(11);
    let mut moves = ChaCha8Rng::seed_from_u64(12);
    let mut errors = Vec::new();
    for i in 0..fpus {
        for _ in 0..4 {
            let mut p = physical(DATUM, model.fpu(5, i));
            let alpha = targets.random_range(-180.0..180.0);
            let beta = targets.random_range(0.0..150.0);
            drive(&mut p, Arm::Alpha, kinematics::alpha_steps(alpha) as i64);
            drive(&mut p, Arm::Beta, kinematics::beta_steps(beta) as i64);
            p.settle(&mut moves);
            errors.push(arms.fibre(p.angles()).distance(arms.fibre(nominal(&p))));
        }
    }
    errors
}

#[test]
fn moons_blind_moves_land_about_36_microns_off() {
    let e = blind_errors(&ErrorModel::moons(), 400);
    let m = mean(&e) * 1000.0;
    let rms = (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt() * 1000.0;
    println!("blind fibre error: mean {m:.1} µm, rms {rms:.1} µm");
    assert!((30.0..42.0).contains(&m), "mean blind error {m} µm");
    // The gearbox makes most of it.
    let gear_only = ErrorModel {
        gearbox: ErrorModel::moons().gearbox,
        ..ErrorModel::default()
    };
    let g = mean(&blind_errors(&gear_only, 400)) * 1000.0;
    println!("gearbox alone: mean {g:.1} µm");
    assert!(g > 0.8 * m && g < 1.02 * m, "gearbox alone {g} µm");
}

/// The repeatability (mm) of moves of `fraction` of the full travel, ending at beta +90°
/// (mean fibre radius): the rms change of the fibre between successive arrivals at the
/// same place (out and back between them), over √2. Each arrival keeps `√(1 − f)` of the
/// error it left with and adds a fresh `σ_full·√f`, so two moves apart the change has
/// variance `2fσ²` whatever the error was: the estimate is `σ_full·√f` (the figure the
/// seed's test rig quotes for full moves).
fn repeat_rms(fraction: f64) -> f64 {
    let model = ErrorModel::moons();
    let arms = arms();
    let mut moves = ChaCha8Rng::seed_from_u64(21);
    let alpha_steps = (360.0 * fraction * kinematics::ALPHA_STEPS_PER_DEGREE) as i64;
    let beta_steps = (180.0 * fraction * kinematics::BETA_STEPS_PER_DEGREE) as i64;
    let start = ArmAngles {
        alpha: 170.0 - 360.0 * fraction,
        beta: 90.0 - 180.0 * fraction,
    };
    let mut sq = 0.0;
    let mut n = 0;
    for i in 0..150 {
        let mut p = physical(start, model.fpu(9, i));
        let mut seen = Vec::new();
        for _ in 0..12 {
            drive(&mut p, Arm::Alpha, alpha_steps);
            drive(&mut p, Arm::Beta, beta_steps);
            p.settle(&mut moves);
            seen.push(arms.fibre(p.angles()));
            drive(&mut p, Arm::Alpha, -alpha_steps);
            drive(&mut p, Arm::Beta, -beta_steps);
            p.settle(&mut moves);
        }
        for w in seen.windows(2) {
            sq += w[1].distance(w[0]).powi(2);
            n += 1;
        }
    }
    (sq / n as f64 / 2.0).sqrt()
}

#[test]
fn moons_repeatability_is_12_microns_for_full_moves_and_smaller_for_short_ones() {
    let full = repeat_rms(1.0) * 1000.0;
    let quarter = repeat_rms(0.25) * 1000.0;
    let tiny = repeat_rms(0.001) * 1000.0;
    println!("repeatability: full {full:.1} µm, quarter {quarter:.1} µm, tiny {tiny:.1} µm");
    assert!((8.0..16.0).contains(&full), "full moves {full} µm");
    // σ ∝ √travel: a quarter of the travel scatters half as much.
    assert!((quarter / full - 0.5).abs() < 0.1, "quarter {quarter} µm");
    // The floor: 5 % of the travel's σ, √0.05 ≈ 0.22 of a full move's.
    assert!(
        (tiny / full - 0.05f64.sqrt()).abs() < 0.06,
        "tiny {tiny} µm"
    );
}

#[test]
fn backlash_lags_the_motion_and_flips_with_its_direction() {
    let model = ErrorModel {
        backlash_deg: [0.02, 0.04],
        ..ErrorModel::default()
    };
    let mut p = physical(
        ArmAngles {
            alpha: 0.0,
            beta: 30.0,
        },
        model.fpu(1, 0),
    );
    let at = p.steps;
    assert_eq!(p.angles(), nominal(&p), "no offset before the first motion");
    // Approach from below: the output lags behind, below the nominal angle.
    drive(&mut p, Arm::Alpha, -1000);
    drive(&mut p, Arm::Alpha, 1000);
    drive(&mut p, Arm::Beta, -1000);
    drive(&mut p, Arm::Beta, 1000);
    assert_eq!(p.steps, at);
    let from_below = p.angles();
    assert!((from_below.alpha - nominal(&p).alpha + 0.01).abs() < 1e-12);
    assert!((from_below.beta - nominal(&p).beta + 0.02).abs() < 1e-12);
    // From above: above it.
    drive(&mut p, Arm::Alpha, 1000);
    drive(&mut p, Arm::Alpha, -1000);
    drive(&mut p, Arm::Beta, 1000);
    drive(&mut p, Arm::Beta, -1000);
    let from_above = p.angles();
    assert!((from_above.alpha - nominal(&p).alpha - 0.01).abs() < 1e-12);
    assert!((from_above.beta - nominal(&p).beta - 0.02).abs() < 1e-12);
    // An unpowered motor moves nothing, and takes up no backlash.
    p.motor_power = false;
    drive(&mut p, Arm::Alpha, 1000);
    assert_eq!(p.angles(), from_above);
}

fn axis_rms(seen: &[Vec<[Point; 2]>], truth: &[[Point; 2]]) -> f64 {
    let mut sq = 0.0;
    let mut n = 0;
    for e in seen {
        for (m, t) in e.iter().zip(truth) {
            for k in 0..2 {
                sq += (m[k].x - t[k].x).powi(2) + (m[k].y - t[k].y).powi(2);
                n += 2;
            }
        }
    }
    (sq / n as f64).sqrt()
}

#[test]
fn the_camera_noise_is_the_presets_and_metrology_targets_is_unchanged() {
    let only_noise = ErrorModel {
        camera: Camera {
            centroid_sigma_mm: 0.003,
            ..Camera::default()
        },
        ..ErrorModel::default()
    };
    let config = GridConfig {
        errors: only_noise,
        ..GridConfig::default()
    };
    let mut g = Grid::new(grid::moons_like().central(19), config).unwrap();
    let truth = g.true_targets();
    let before = g.metrology_targets(0.012);
    let seen: Vec<_> = (0..300).map(|_| g.exposure()).collect();
    let rms = axis_rms(&seen, &truth);
    assert!((rms - 0.003).abs() < 0.0002, "centroid noise {rms} mm");
    // Exposures draw from their own stream: the legacy metrology continues as it would.
    let mut h = Grid::new(grid::moons_like().central(19), GridConfig::default()).unwrap();
    assert_eq!(h.metrology_targets(0.012), before);
    assert_eq!(h.metrology_targets(0.012), g.metrology_targets(0.012));
    // The MOONS camera: noise and turbulence together.
    let config = GridConfig {
        errors: ErrorModel::moons(),
        ..GridConfig::default()
    };
    let mut g = Grid::new(grid::moons_like().central(19), config).unwrap();
    let truth = g.true_targets();
    let seen: Vec<_> = (0..300).map(|_| g.exposure()).collect();
    let rms = axis_rms(&seen, &truth);
    let c = ErrorModel::moons().camera;
    let expected = c.centroid_sigma_mm.hypot(c.turbulence_mm);
    assert!((rms - expected).abs() < 0.1 * expected, "camera {rms} mm");
    // The camera server exposes with the model's camera, not its own sigma.
    let served: Vec<_> = (0..50)
        .map(|_| gateway_sim::Backend::metrology(&mut g, 0.5).unwrap())
        .collect();
    let rms = axis_rms(&served, &truth);
    assert!((rms - expected).abs() < 0.2 * expected, "served {rms} mm");
    // Without it, the server's own sigma as before.
    let served: Vec<_> = (0..50)
        .map(|_| gateway_sim::Backend::metrology(&mut h, 0.5).unwrap())
        .collect();
    let rms = axis_rms(&served, &h.true_targets());
    assert!((rms - 0.5).abs() < 0.05, "legacy served {rms} mm");
}

fn correlation(xs: &[f64], ys: &[f64]) -> f64 {
    let (mx, my) = (mean(xs), mean(ys));
    let cov: f64 = xs.iter().zip(ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    let vx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
    let vy: f64 = ys.iter().map(|y| (y - my).powi(2)).sum();
    cov / (vx * vy).sqrt()
}

#[test]
fn turbulence_is_correlated_between_near_points_and_not_far_ones() {
    let camera = ErrorModel::moons().camera;
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    let points = [
        Point::new(100.0, -50.0),
        Point::new(105.0, -50.0),
        Point::new(100.0, 550.0),
        Point::new(-500.0, -50.0),
    ];
    let mut d: [Vec<f64>; 4] = Default::default();
    for _ in 0..3000 {
        let t = Turbulence::draw(&camera, &mut rng);
        for (k, p) in points.iter().enumerate() {
            d[k].push(t.at(*p).x);
        }
    }
    let rms = (d[0].iter().map(|x| x * x).sum::<f64>() / d[0].len() as f64).sqrt();
    assert!((rms - camera.turbulence_mm).abs() < 0.1 * camera.turbulence_mm);
    let near = correlation(&d[0], &d[1]);
    // exp(−5² / 2·75²) ≈ 0.998.
    assert!(near > 0.95, "5 mm apart: {near}");
    for far in [&d[2], &d[3]] {
        let c = correlation(&d[0], far);
        assert!(c.abs() < 0.1, "600 mm apart: {c}");
    }
    // Every exposure a new field: one exposure's turbulence does not predict the next.
    let next = correlation(&d[0][..2999], &d[0][1..]);
    assert!(next.abs() < 0.1, "successive exposures: {next}");
}

#[test]
fn thermal_expansion_scales_the_true_centres_about_the_plate_centre() {
    let model = ErrorModel::moons();
    let alpha = model.thermal.expansion_per_k;
    assert_eq!(alpha, 12e-6);
    // 400 mm out, 10 K warmer: 400 · α · ΔT = 48 µm outwards.
    let p = model.thermal_position(Point::new(0.0, 400.0), 10.0);
    assert!((p.y - 400.0 - 400.0 * alpha * 10.0).abs() < 1e-12 && p.x == 0.0);
    let layout: Layout = grid::moons_like().central(37);
    let config = GridConfig {
        errors: model,
        ..GridConfig::default()
    };
    let mut g = Grid::new(layout.clone(), config).unwrap();
    let fibres = g.true_fibre_positions();
    g.set_plate_temperature(-8.0);
    assert_eq!(g.plate_temperature(), -8.0);
    let centres = g.true_centres();
    let moved = g.true_fibre_positions();
    for (i, u) in layout.units.iter().enumerate() {
        let r = u.centre.norm();
        let dr = centres[i].norm() - r;
        assert!((dr - r * alpha * -8.0).abs() < 1e-9, "unit {i}: {dr}");
        // The fibre goes with its centre.
        let shift = moved[i] - fibres[i];
        let expected = centres[i] - u.centre;
        assert!((shift - expected).norm() < 1e-9);
        // So do the world's contact geometry and the camera.
        assert_eq!(g.world.arms()[i].centre, centres[i]);
    }
    // Set in the configuration, it holds from the start.
    let mut model = ErrorModel::moons();
    model.thermal.delta_k = -8.0;
    let g2 = Grid::new(
        layout,
        GridConfig {
            errors: model,
            ..GridConfig::default()
        },
    )
    .unwrap();
    assert_eq!(g2.true_centres(), centres);
}

fn segment(first: bool, last: bool, a: i32, b: i32) -> Request {
    Request::ConfigMotion {
        flags: SegmentFlags {
            first,
            last,
            confirm: first || last,
        },
        alpha: SegmentWord::from_steps(a, 62).unwrap(),
        beta: SegmentWord::from_steps(b, 62).unwrap(),
    }
}

/// Runs the same small waveform on `n` FPUs of a grid with `errors`.
fn run_move(n: usize, errors: ErrorModel) -> (Grid, Vec<Physical>) {
    let config = GridConfig {
        errors,
        ..GridConfig::default()
    };
    let mut g = Grid::new(grid::moons_like().central(n), config).unwrap();
    let mut c = Client::new(&g);
    c.configure_sync(&mut g);
    for i in 0..n {
        c.request(&mut g, i, 1, Request::EnableMove);
    }
    c.run(&mut g, 10 * MS);
    let ramp = [(62, 62), (150, 150), (250, 250), (150, 150), (62, 62)];
    for (k, &(a, b)) in ramp.iter().enumerate() {
        for i in 0..n {
            c.request(&mut g, i, 2, segment(k == 0, k + 1 == ramp.len(), a, b));
        }
        c.run(&mut g, 5 * MS);
    }
    c.run(&mut g, 20 * MS);
    c.sync(&mut g, 1);
    c.run(&mut g, 300 * MS);
    let during: Vec<Physical> = g.nodes.iter().map(|n| n.physical.clone()).collect();
    c.run(&mut g, 1500 * MS);
    (g, during)
}

#[test]
fn on_a_grid_a_move_ends_with_its_random_error_drawn_deterministically() {
    let (g, during) = run_move(7, ErrorModel::moons());
    for (i, n) in g.nodes.iter().enumerate() {
        let p = &n.physical;
        assert!(p.steps[0] > 0 && p.steps[1] > 0, "FPU {i} moved");
        assert!(
            during[i].steps[0] < p.steps[0],
            "FPU {i} still moving at 300 ms"
        );
        assert_eq!(during[i].move_error, [0.0, 0.0], "not drawn while moving");
        assert_eq!(p.travel, [0, 0], "FPU {i} settled");
        assert!(p.move_error[0] != 0.0 && p.move_error[1] != 0.0);
        assert_eq!(p.last_direction, [1, 1]);
    }
    let truth = g.true_fibre_positions();
    let (again, _) = run_move(7, ErrorModel::moons());
    assert_eq!(again.true_fibre_positions(), truth, "fixed by the seed");
    // Exact mechanics: the same steps, exactly today's angles.
    let (exact, _) = run_move(7, ErrorModel::default());
    for (a, b) in exact.nodes.iter().zip(&g.nodes) {
        assert_eq!(a.physical.steps, b.physical.steps);
        assert_eq!(a.physical.angles(), nominal(&b.physical));
        assert_eq!(a.physical.jumps, 0);
    }
    let off = exact
        .true_fibre_positions()
        .iter()
        .zip(&truth)
        .map(|(a, b)| a.distance(*b))
        .fold(0.0f64, f64::max);
    assert!(
        off > 0.001 && off < 0.2,
        "error model moved fibres by up to {off} mm"
    );
}

#[test]
fn an_unknown_key_in_the_errors_section_is_refused() {
    use serde::Deserialize;
    use serde::de::value::{Error, MapDeserializer};
    let empty = MapDeserializer::<_, Error>::new(Vec::<(&str, f64)>::new().into_iter());
    assert_eq!(ErrorModel::deserialize(empty).unwrap(), ErrorModel::none());
    let bad = MapDeserializer::<_, Error>::new(vec![("gear_box", 1.0)].into_iter());
    assert!(ErrorModel::deserialize(bad).is_err());
}

#[test]
fn a_cooler_plate_brings_neighbours_into_contact() {
    let model = ErrorModel {
        thermal: gateway_sim::mechanics::Thermal {
            expansion_per_k: 12e-6,
            delta_k: 0.0,
        },
        ..ErrorModel::default()
    };
    let layout = grid::moons_like().central(7);
    let config = GridConfig {
        errors: model,
        ..GridConfig::default()
    };
    let mut g = Grid::new(layout.clone(), config).unwrap();
    let (a, b) = focal_plane::neighbours::Neighbours::of(&layout)
        .pairs()
        .next()
        .unwrap();
    let arms: Vec<Arms> = g.world.arms().to_vec();
    // Alpha of `from` pointing at `to` (to the nearest step).
    let towards = |from: usize, to: usize| {
        let d = arms[to].centre - arms[from].centre;
        let want = d.y.atan2(d.x).to_degrees();
        (0..3600)
            .map(|k| -180.0 + k as f64 * 0.1)
            .min_by(|x, y| {
                let off = |al: f64| {
                    let e = (arms[from].alpha_direction(al) - want).rem_euclid(360.0);
                    e.min(360.0 - e)
                };
                off(*x).total_cmp(&off(*y))
            })
            .unwrap()
    };
    let (alpha_a, alpha_b) = (towards(a, b), towards(b, a));
    let place = |g: &mut Grid, beta_a_steps: i64| {
        g.nodes[a].physical.steps = [kinematics::alpha_steps(alpha_a) as i64, beta_a_steps];
        g.nodes[b].physical.steps = [
            kinematics::alpha_steps(alpha_b) as i64,
            kinematics::beta_steps(150.0) as i64,
        ];
        g.world.invalidate(a);
        g.world.invalidate(b);
        let now = g.now;
        g.world.update(now, &mut g.nodes);
        g.world.touching().any(|p| p == (a.min(b), a.max(b)))
    };
    // Unfold a's beta towards b (from folded, β = 0, the other way round from b's) until
    // their beta arms cross, and find the last step clear.
    let (mut clear, mut touch) = (0i64, kinematics::beta_steps(-150.0) as i64);
    let ends = (place(&mut g, clear), place(&mut g, touch));
    assert_eq!(
        ends,
        (false, true),
        "{a}-{b} alpha {alpha_a} {alpha_b}: {:?}",
        g.world.touching().collect::<Vec<_>>()
    );
    while (touch - clear).abs() > 1 {
        let mid = (clear + touch) / 2;
        if place(&mut g, mid) {
            touch = mid;
        } else {
            clear = mid;
        }
    }
    assert!(!place(&mut g, clear));
    // 200 K colder: the pitch shrinks by ~25 mm · 12e-6 · 200 = 60 µm, more than a step.
    g.set_plate_temperature(-200.0);
    assert!(place(&mut g, clear), "the colder plate's neighbours touch");
    g.set_plate_temperature(0.0);
    assert!(!place(&mut g, clear));
}
