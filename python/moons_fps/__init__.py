"""The MOONS fibre positioner system from Python.

Layouts, target sets, the Scrooge and DNF planners with their independent verification,
path files, the simulated grid driven by the FPS controller, nights of observation blocks
(``night``, its per-block table a pandas DataFrame), the gearbox calibration tables of a
status database as numpy arrays (``calibration_tables``), catalogues (DataFrames, astropy
Tables, CSV and FITS files) assigned to the FPUs as ``fps assign`` does (``assign``), and
the gateways served for external drivers: all of it the workspace's Rust crates, reached
through ``_native`` (PyO3).  ``moons_fps.plot`` draws with matplotlib,
``moons_fps.survey`` plans many fields on a Dask cluster, and a catalogue field after
field.

>>> import moons_fps as fps
>>> layout = fps.Layout.generated()
>>> plan = fps.plan(fps.Targets.stare(layout, density=5.0, seed=1))
>>> plan.verify().ok
True
"""

from ._assign import assign
from ._native import (
    DEFAULT_PLATE_SCALE,
    GENERATED_LAYOUT,
    OUTCOME_COLOURS,
    Assignment,
    CalibrationTable,
    Conflicts,
    DriverError,
    FpsError,
    InternalError,
    Layout,
    LayoutError,
    Night,
    ObservationError,
    PathFile,
    PathFileError,
    Plan,
    PlanRejected,
    ScenarioError,
    Server,
    TargetError,
    Targets,
    Verification,
    calibration_tables,
    degrees_to_steps,
    night,
    observe,
    plan,
    replay,
    run_scenario,
    serve,
    status,
    steps_to_degrees,
)
from .plot import plot

__all__ = [
    "DEFAULT_PLATE_SCALE",
    "GENERATED_LAYOUT",
    "OUTCOME_COLOURS",
    "Assignment",
    "CalibrationTable",
    "Conflicts",
    "DriverError",
    "FpsError",
    "InternalError",
    "Layout",
    "LayoutError",
    "Night",
    "ObservationError",
    "PathFile",
    "PathFileError",
    "Plan",
    "PlanRejected",
    "ScenarioError",
    "Server",
    "TargetError",
    "Targets",
    "Verification",
    "assign",
    "calibration_tables",
    "degrees_to_steps",
    "night",
    "observe",
    "plan",
    "plot",
    "replay",
    "run_scenario",
    "serve",
    "status",
    "steps_to_degrees",
]
