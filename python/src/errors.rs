//! The exception hierarchy: every error of the crates becomes one of these, with the
//! file, line, FPU or segment in its message and as attributes where the crate gives
//! them.

use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;

create_exception!(
    moons_fps,
    FpsError,
    PyException,
    "Base class of every error moons_fps raises."
);
create_exception!(
    moons_fps,
    LayoutError,
    FpsError,
    "A layout (PAF file) that cannot be used, or an FPU id the layout does not have."
);
create_exception!(
    moons_fps,
    TargetError,
    FpsError,
    "A target file or target set that cannot be used (attributes file, line)."
);
create_exception!(
    moons_fps,
    PathFileError,
    FpsError,
    "A path file that cannot be read or does not fit its layout."
);
create_exception!(
    moons_fps,
    PlanRejected,
    FpsError,
    "A move that failed the independent verification (attribute verification)."
);
create_exception!(
    moons_fps,
    ObservationError,
    FpsError,
    "An observation or scenario that stopped before its end."
);
create_exception!(
    moons_fps,
    DriverError,
    ObservationError,
    "The grid driver failed (attributes code: the MOONS driver's result code, fpus: driver ids)."
);
create_exception!(
    moons_fps,
    ScenarioError,
    FpsError,
    "A scenario file or recording that cannot be used."
);
create_exception!(
    moons_fps,
    InternalError,
    FpsError,
    "A bug in moons_fps itself (a Rust panic, caught before it reached Python)."
);

/// Adds the exceptions to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("FpsError", py.get_type::<FpsError>())?;
    m.add("LayoutError", py.get_type::<LayoutError>())?;
    m.add("TargetError", py.get_type::<TargetError>())?;
    m.add("PathFileError", py.get_type::<PathFileError>())?;
    m.add("PlanRejected", py.get_type::<PlanRejected>())?;
    m.add("ObservationError", py.get_type::<ObservationError>())?;
    m.add("DriverError", py.get_type::<DriverError>())?;
    m.add("ScenarioError", py.get_type::<ScenarioError>())?;
    m.add("InternalError", py.get_type::<InternalError>())?;
    Ok(())
}

/// An exception of type `E` with `message`, its attributes set by `attrs` (an error
/// setting them is raised instead: it cannot happen for the plain values given here).
pub fn with_attrs<E: pyo3::PyTypeInfo>(
    py: Python<'_>,
    message: String,
    attrs: impl FnOnce(&Bound<'_, PyAny>) -> PyResult<()>,
) -> PyErr {
    let err = PyErr::new::<E, _>(message);
    match attrs(err.value(py).as_any()) {
        Ok(()) => err,
        Err(e) => e,
    }
}

/// A layout error of the PAF reader, with file, line and keyword.
pub fn paf(py: Python<'_>, e: &focal_plane::paf::PafError) -> PyErr {
    with_attrs::<LayoutError>(py, e.to_string(), |v| {
        v.setattr("file", &e.file)?;
        v.setattr("line", e.line)?;
        v.setattr("keyword", e.keyword.as_deref())
    })
}

/// A target error of the readers, with file and line.
pub fn target(py: Python<'_>, e: &focal_plane::targets::TargetError) -> PyErr {
    with_attrs::<TargetError>(py, e.to_string(), |v| {
        v.setattr("file", &e.file)?;
        v.setattr("line", e.line)
    })
}

/// The error of a failed observation: a [`DriverError`] with the MOONS code and FPUs when
/// the driver failed, else an [`ObservationError`].
pub fn observation(py: Python<'_>, e: &fps_app::observe::ObserveError) -> PyErr {
    match &e.driver {
        Some(d) => with_attrs::<DriverError>(py, e.message.clone(), |v| {
            v.setattr("code", d.code())?;
            v.setattr("fpus", d.fpus())
        }),
        None => ObservationError::new_err(e.message.clone()),
    }
}
