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
    {
        use controller::plan::engine::pair_safe;
        let end = p.end();
        let mut small = 0;
        for i in [13usize, 25, 34, 12] {
            let fut = vec![[-62, 0]];
            let futb = vec![[0, -62]];
            for &j in &g.reach[i] {
                let pa = g.placed(i, [end[i][0] as f64, end[i][1] as f64]);
                let pb = g.placed(j, [end[j][0] as f64, end[j][1] as f64]);
                let d = g.separation(&pa, &pb, 1e9);
                let ok = pair_safe(&g, (i, end[i], &fut), (j, end[j], &[]));
                let okb = pair_safe(&g, (i, end[i], &futb), (j, end[j], &[]));
                if !ok || !okb {
                    println!("{i} vs {j}: sep {d:.3} alpha-ok {ok} beta-ok {okb}");
                }
            }
        }
        for i in 0..n {
            for &j in &g.reach[i] {
                let pa = g.placed(i, [end[i][0] as f64, end[i][1] as f64]);
                let pb = g.placed(j, [end[j][0] as f64, end[j][1] as f64]);
                if g.separation(&pa, &pb, 1e9) < 0.3 {
                    small += 1;
                }
            }
        }
        println!("pairs with separation < 0.3 mm: {}", small / 2);
    }
    let markov = std::env::args().nth(2).map(|s| s.parse::<f64>().unwrap());
    let opts = ScroogeOptions {
        markov,
        ..Default::default()
    };
    match scrooge::plan(&g, &p, &v, &opts) {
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
