//! `fps assign`: a catalogue to a target file — which object each FPU takes, conflict-
//! and path-aware (`fps_app::assign`), with a report by priority.

use std::path::PathBuf;
use std::time::Duration;

use fps_app::assign::{self, Mode, Options, catalogue, projection};
use fps_app::setup::Instrument;
use planner::model::ranges::Ranges;

/// STARE or XSWITCH on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ModeArg {
    /// One fibre per object.
    Stare,
    /// A fibre at the object and one at object + the nod (--offset).
    Xswitch,
}

/// `fps assign`'s options.
#[derive(clap::Args)]
pub struct Args {
    /// The catalogue: CSV with a header naming id, x_mm,y_mm or ra_deg,dec_deg, priority
    /// (1 = highest) and optionally kind (science or sky); or a FITS file (.fits, .fit,
    /// .fts, also gzipped) whose first binary table has those columns.
    pub catalogue: PathBuf,
    /// PAF layout (default: the generated MOONS-like grid).
    #[arg(long)]
    pub layout: Option<PathBuf>,
    /// stare or xswitch.
    #[arg(long, value_enum, default_value = "stare")]
    pub mode: ModeArg,
    /// XSWITCH: the telescope's nod for the whole field, ARCSEC[,PA_DEG] (direction on
    /// the sky, north through east; default north).
    #[arg(long, value_name = "ARCSEC[,PA_DEG]", value_parser = projection::Offset::parse, allow_hyphen_values = true)]
    pub offset: Option<projection::Offset>,
    /// Sky fibres to place, spread over the plate on positions clear of the catalogue's
    /// objects (the catalogue's `sky` rows are tried first).
    #[arg(long, default_value_t = 0, value_name = "N")]
    pub sky: usize,
    /// How far sky positions keep from every science object (arcsec).
    #[arg(long, default_value_t = 5.0, value_name = "ARCSEC")]
    pub sky_clear: f64,
    /// Field centre and position angle for RA/Dec catalogues: RA,DEC,PA (degrees).
    #[arg(long, value_name = "RA,DEC,PA", value_parser = projection::FieldCentre::parse, allow_hyphen_values = true)]
    pub field: Option<projection::FieldCentre>,
    /// Plate scale (arcsec/mm; default: the layout's INS.POS.PSCALE, else 1.718).
    #[arg(long)]
    pub plate_scale: Option<f64>,
    /// Target file to write (the JSON `fps plan` and `fps observe` read).
    #[arg(long)]
    pub out: PathBuf,
    /// Also write what each FPU takes as CSV (fpu,object,role,on_target).
    #[arg(long)]
    pub assignment: Option<PathBuf>,
    /// Seed of the tie-breaks and the planner (as `fps plan --seed`).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Travel ranges plans keep to (driver or mechanical), as `fps plan --ranges`.
    #[arg(long, default_value = "driver")]
    pub ranges: Ranges,
    /// Room kept between zones for the blind move (µm per zone), as `fps plan`.
    #[arg(long, value_name = "UM", value_parser = fps_app::bounds::parse_margin_um)]
    pub margin_um: Option<f64>,
    /// Assign and conflict-check only: no planning, no re-offering.
    #[arg(long)]
    pub no_plan: bool,
    /// Most planning rounds (each re-offers what the last could not bring).
    #[arg(long, default_value_t = 3)]
    pub rounds: usize,
    /// Time the planning rounds may take in all (seconds).
    #[arg(long, default_value_t = 10.0, value_name = "S")]
    pub budget: f64,
}

/// Runs `fps assign`.
pub fn run(args: Args) -> Result<(), String> {
    fps_app::report::outputs::check_file(&args.out, "--out")?;
    if let Some(p) = &args.assignment {
        fps_app::report::outputs::check_file(p, "--assignment")?;
    }
    let mode = match (args.mode, args.offset) {
        (ModeArg::Stare, None) => Mode::Stare,
        (ModeArg::Stare, Some(_)) => {
            return Err("--offset is for --mode xswitch".into());
        }
        (ModeArg::Xswitch, Some(o)) => Mode::Xswitch(o),
        (ModeArg::Xswitch, None) => {
            return Err("--mode xswitch needs the nod: --offset ARCSEC[,PA_DEG]".into());
        }
    };
    if !(args.budget.is_finite() && args.budget >= 0.0) {
        return Err(format!("--budget {}: give seconds ≥ 0", args.budget));
    }
    if !(args.sky_clear.is_finite() && args.sky_clear >= 0.0) {
        return Err(format!("--sky-clear {}: give arcsec ≥ 0", args.sky_clear));
    }
    let inst = Instrument::load_with(args.layout.as_deref(), args.ranges.clone())?
        .with_margin(args.margin_um.unwrap_or(fps_app::observe::MOONS_MARGIN_UM) / 1000.0)?;
    let plate_scale = match args.plate_scale {
        Some(s) if s.is_finite() && s > 0.0 => s,
        Some(s) => return Err(format!("--plate-scale {s}: give arcsec/mm above 0")),
        None => inst
            .layout
            .params
            .plate_scale
            .unwrap_or(fps_app::setup::DEFAULT_PLATE_SCALE),
    };
    if args.sky > inst.layout.units.len() {
        return Err(format!(
            "--sky {}: the layout has {} FPUs",
            args.sky,
            inst.layout.units.len()
        ));
    }
    let objects = catalogue::read(&args.catalogue).map_err(|e| e.to_string())?;
    if args.field.is_none() && objects.iter().any(|o| o.is_sky_position()) {
        return Err(format!(
            "{}: the catalogue gives sky positions (ra_deg, dec_deg): give the field centre with --field RA,DEC,PA",
            args.catalogue.display()
        ));
    }
    let options = Options {
        sky: args.sky,
        sky_clear_arcsec: args.sky_clear,
        field: args.field,
        plate_scale,
        seed: args.seed,
        plan: !args.no_plan,
        rounds: args.rounds.max(1),
        budget: Duration::from_secs_f64(args.budget),
        ..Options::new(mode)
    };
    let result = assign::assign(&inst, &objects, &options)?;
    println!(
        "{}",
        assign::report::headline(
            &args.catalogue.display().to_string(),
            objects.len(),
            result.set.targets.len(),
            inst.layout.units.len(),
            mode
        )
    );
    println!("{}", result.report);
    fps_app::report::outputs::write(&args.out, &result.set.to_json())?;
    let mut written = vec![args.out.clone()];
    if let Some(p) = &args.assignment {
        fps_app::report::outputs::write(p, &assign::rows_csv(&result.rows))?;
        written.push(p.clone());
    }
    println!("wrote {}", fps_app::report::outputs::listed(&written));
    Ok(())
}

/// `fps observe --catalogue`: the catalogue assigned in STARE with the defaults (no sky
/// fibres, x/y coordinates or RA/Dec refused without a field), not planned here — the
/// observation plans it; the report is printed.
pub fn for_observe(
    inst: &Instrument,
    catalogue: &std::path::Path,
    seed: u64,
) -> Result<focal_plane::targets::TargetSet, String> {
    let objects = catalogue::read(catalogue).map_err(|e| e.to_string())?;
    let options = Options {
        seed,
        plan: false,
        plate_scale: inst
            .layout
            .params
            .plate_scale
            .unwrap_or(fps_app::setup::DEFAULT_PLATE_SCALE),
        ..Options::new(Mode::Stare)
    };
    let result = assign::assign(inst, &objects, &options)?;
    println!(
        "{}: {} objects read, {} targets assigned",
        catalogue.display(),
        objects.len(),
        result.set.targets.len()
    );
    println!("{}", result.report);
    Ok(result.set)
}
