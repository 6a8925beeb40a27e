"""The MOONS fibre positioner system from Python.

Layouts, target sets, the Scrooge and DNF planners with their independent verification,
path files, the simulated grid driven by the FPS controller, and the gateways served for
external drivers: all of it the workspace's Rust crates, reached through ``_native``
(PyO3).  ``moons_fps.plot`` draws with matplotlib, ``moons_fps.survey`` plans many fields
on a Dask cluster.

>>> import moons_fps as fps
>>> layout = fps.Layout.generated()
>>> plan = fps.plan(fps.Targets.stare(layout, density=5.0, seed=1))
>>> plan.verify().ok
True
"""

from ._native import (
    DEFAULT_PLATE_SCALE,
    GENERATED_LAYOUT,
    OUTCOME_COLOURS,
    Conflicts,
    DriverError,
    FpsError,
    InternalError,
    Layout,
    LayoutError,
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
    degrees_to_steps,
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
    "Conflicts",
    "DriverError",
    "FpsError",
    "InternalError",
    "Layout",
    "LayoutError",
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
    "degrees_to_steps",
    "observe",
    "plan",
    "plot",
    "replay",
    "run_scenario",
    "serve",
    "status",
    "steps_to_degrees",
]
