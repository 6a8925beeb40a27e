//! `moons_fps._native`: the Python face of the workspace's crates. Every function here
//! calls the library functions the `fps` command line calls (layouts and targets from
//! `focal-plane`, planners and verification from `controller`, observations, nights,
//! scenarios and replays from `fps-app`, the status database's calibration tables from
//! `controller`, the gateways from `gateway-sim`, target assignment from `fps-app`);
//! nothing is implemented twice. The pure-Python part of the package (`moons_fps/`) adds
//! plotting, tables into catalogue columns (`moons_fps.assign`) and the Dask survey on
//! top.

mod arrays;
mod assign;
mod calibration;
mod conflicts;
mod errors;
mod guard;
mod layout;
mod night;
mod options;
mod pathfile;
mod plan;
mod serve;
mod simulate;
mod targets;
mod verification;

use pyo3::prelude::*;

/// The extension module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    errors::register(m)?;
    m.add_class::<layout::Layout>()?;
    m.add_class::<targets::Targets>()?;
    m.add_class::<conflicts::Conflicts>()?;
    m.add_class::<plan::Plan>()?;
    m.add_class::<pathfile::PathFile>()?;
    m.add_class::<verification::Verification>()?;
    m.add_class::<serve::Server>()?;
    m.add_class::<calibration::CalibrationTable>()?;
    m.add_class::<night::Night>()?;
    m.add_class::<assign::Assignment>()?;
    m.add_function(wrap_pyfunction!(plan::plan, m)?)?;
    m.add_function(wrap_pyfunction!(simulate::observe, m)?)?;
    m.add_function(wrap_pyfunction!(simulate::run_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(simulate::replay, m)?)?;
    m.add_function(wrap_pyfunction!(simulate::status, m)?)?;
    m.add_function(wrap_pyfunction!(serve::serve, m)?)?;
    m.add_function(wrap_pyfunction!(night::night, m)?)?;
    m.add_function(wrap_pyfunction!(calibration::calibration_tables, m)?)?;
    m.add_function(wrap_pyfunction!(assign::assign_columns, m)?)?;
    m.add_function(wrap_pyfunction!(assign::catalogue_ids, m)?)?;
    m.add_function(wrap_pyfunction!(layout::steps_to_degrees, m)?)?;
    m.add_function(wrap_pyfunction!(layout::degrees_to_steps, m)?)?;
    m.add(
        "DEFAULT_PLATE_SCALE",
        planner::instrument::DEFAULT_PLATE_SCALE,
    )?;
    m.add("GENERATED_LAYOUT", focal_plane::grid::SOURCE)?;
    m.add("OUTCOME_COLOURS", plan::outcome_colours(m.py())?)?;
    Ok(())
}
