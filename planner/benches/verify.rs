//! Time to verify a move of the whole grid (printed; `cargo bench -p controller --bench verify`).

use std::time::Instant;

use focal_plane::zones::ZoneSet;
use planner::check::verify::Verifier;
use planner::model::rules::Limits;
use planner::model::waveform::Move;

fn main() {
    let layout = focal_plane::grid::moons_like();
    let n = layout.units.len();
    let zones = ZoneSet::from_params(&layout.params).unwrap();
    let t = Instant::now();
    let arms = focal_plane::kinematics::Arms::of_layout(&layout);
    let v = Verifier::new(&layout, arms, zones, Limits::default());
    println!(
        "verifier for {n} FPUs built in {:.3} s",
        t.elapsed().as_secs_f64()
    );
    // Every FPU out to alpha −120°, beta +60°, the same move (no contact).
    let start = vec![[0, 0]; n];
    let target = vec![[6_834, 5_059]; n];
    let mv = Move::direct(&start, &target, &Limits::default());
    let t = Instant::now();
    let report = v.verify(&start, &mv);
    println!(
        "verified a {}-segment move of {n} FPUs in {:.3} s: ok = {}",
        mv.segments(),
        t.elapsed().as_secs_f64(),
        report.ok()
    );
}
