use controller::plan::Problem;
use controller::plan::engine::Geometry;
use controller::plan::rules::Limits;
use controller::plan::scrooge::{self, ScroogeOptions};
use controller::plan::verify::Verifier;
use focal_plane::layout::Layout;
use focal_plane::neighbours::Neighbours;
use focal_plane::targets::TargetSet;
use focal_plane::zones::ZoneSet;
use std::time::Instant;

fn main() {
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/moons");
    let layout = Layout::read(&root.join("layout/mpmcfgINSfps_2016_07_25.cfg")).unwrap();
    let field = std::env::args().nth(1).unwrap_or("1".into());
    let set = TargetSet::read(&root.join(format!("fields/field_{field}.txt")), &layout).unwrap();
    let zones = ZoneSet::from_params(&layout.params).unwrap();
    let nb = Neighbours::of(&layout);
    let t = Instant::now();
    let g = Geometry::new(&layout, zones.clone(), Limits::default());
    let v = Verifier::new(&layout, zones.clone(), Limits::default());
    println!("geometry {:?}, colours {}", t.elapsed(), g.colours.len());
    let n = layout.units.len();
    let t = Instant::now();
    let p = Problem::from_targets(&layout, &zones, &nb, &set, vec![[0, 0]; n], &[]);
    println!("problem {:?}: assigned {}", t.elapsed(), p.assigned());
    let markov = std::env::args().nth(2).map(|s| s.parse::<f64>().unwrap());
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<usize>().ok());
    let mut opts = ScroogeOptions {
        markov,
        ..Default::default()
    };
    if let Some(v) = env("EA") {
        opts.evade_after = v as u32;
    }
    if let Some(v) = env("EF") {
        opts.evade_for = v;
    }
    if let Some(v) = env("ROUNDS") {
        opts.rounds = v;
    }
    let res = if std::env::var_os("DNF").is_some() {
        let mut o = controller::plan::dnf::DnfOptions::default();
        let envf = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<f64>().ok());
        if let Some(x) = envf("LR") {
            o.lambda_repel = x;
        }
        if let Some(x) = envf("DON") {
            o.d_on = x;
        }
        if let Some(x) = envf("DS") {
            o.d_safe = x;
        }
        if let Some(x) = envf("PINCER") {
            o.pincer = x as usize;
        }
        if let Some(x) = envf("TT") {
            o.tiptoe_segments = x as u32;
        }
        if let Some(x) = envf("EA") {
            o.evade_after = x as u32;
        }
        if let Some(x) = envf("EF") {
            o.evade_for = x as usize;
        }
        controller::plan::dnf::plan(&g, &p, &v, &o)
    } else {
        scrooge::plan(&g, &p, &v, &opts)
    };
    match res {
        Ok(plan) => println!(
            "reached {} / {} ({:.2} %), segments {}, planning {:?}, verification {:?}",
            plan.reached(),
            p.assigned(),
            100.0 * plan.reached() as f64 / p.assigned() as f64,
            plan.mv.segments(),
            plan.planning,
            plan.verification
        ),
        Err(e) => println!(
            "rejected: {e} {:?}",
            &e.report.collisions.iter().take(5).collect::<Vec<_>>()
        ),
    }
}

#[allow(dead_code)]
fn diag() {}
