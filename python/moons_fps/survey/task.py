"""One field planned on a worker: a row of the survey's table, never an exception.

Runs in the worker process; the layout is read once per process and kept.
"""

from __future__ import annotations

import functools
import math
import resource
import time
from pathlib import Path

#: The columns of a row, in order.
COLUMNS = [
    "field",
    "targets",
    "conflicts",
    "beyond_reach",
    "planned",
    "reached",
    "xswitch_pairs",
    "xswitch_pairs_reached",
    "segments",
    "planning_s",
    "verification_s",
    "verified",
    "path_file",
    "wall_s",
    "error",
]


@functools.lru_cache(maxsize=4)
def _layout(path: str | None, ranges: str):
    import moons_fps

    if path is None:
        return moons_fps.Layout.generated(ranges=ranges)
    return moons_fps.Layout.read(path, ranges=ranges)


def _targets(spec: dict, layout):
    import moons_fps

    g = spec.get("generated")
    if g is None:
        return moons_fps.Targets.read(spec["path"], layout)
    if g["kind"] == "stare":
        return moons_fps.Targets.stare(layout, density=g["density"], seed=g["seed"])
    return moons_fps.Targets.xswitch(
        layout, density=g["density"], separation=g["separation"], seed=g["seed"]
    )


def plan_field(spec: dict, job: dict) -> dict:
    """Plans one field; a failure of any kind is the row's ``error``."""
    row = {c: None for c in COLUMNS}
    row["field"] = spec["field"]
    t0 = time.perf_counter()
    try:
        layout = _layout(job["layout"], job["ranges"])
        targets = _targets(spec, layout)
        row["targets"] = len(targets)
        import moons_fps

        plan = moons_fps.plan(
            targets, planner=job["planner"], seed=job["seed"], options=job["options"]
        )
        s = plan.summary()
        for k in ("conflicts", "beyond_reach", "planned", "reached", "segments"):
            row[k] = s[k]
        row["xswitch_pairs"] = s["pairs"]
        row["xswitch_pairs_reached"] = s["pairs_reached"]
        row["planning_s"] = s["planning_s"]
        row["verification_s"] = s["verification_s"]
        row["verified"] = bool(plan.verify().ok)
        if job.get("paths"):
            out = Path(job["paths"]) / f"{spec['field']}.paths.json"
            plan.write(str(out))
            row["path_file"] = str(out)
    except Exception as e:  # noqa: BLE001 - a failed field is a row, not a lost batch
        row["error"] = f"{type(e).__name__}: {e}"
        if row["planning_s"] is None:
            row["planning_s"] = math.nan
    row["wall_s"] = time.perf_counter() - t0
    return row


def peak_rss_mb() -> float:
    """This process's peak resident memory (MB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
