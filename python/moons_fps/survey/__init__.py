"""Survey planning on Dask: many fields planned in parallel on a ``dask.distributed``
cluster — a ``LocalCluster`` by default, or any ``Client`` (dask-jobqueue, dask-kubernetes…).

One row per field in a pandas DataFrame, in the order the fields were given; a field whose
plan fails is a row with its ``error``. The planner is seeded, so every column but the
timings is the same whatever the number of workers.

>>> from moons_fps import survey
>>> df = survey.plan_fields(survey.generated_fields(4), n_workers=2)

``plan_catalogue`` surveys one catalogue over a list of field centres instead: the fields
in turn (a dependency chain on the cluster), an object observed in one field not offered
again in the next unless it needs more visits; a table per field and per object.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Any, Mapping, Sequence

from .catalogue import FIELD_COLUMNS, CatalogueSurvey, plan_catalogue
from .fields import FieldLike, GeneratedField, field_specs, generated_fields
from .task import COLUMNS, peak_rss_mb, plan_field

__all__ = [
    "COLUMNS",
    "FIELD_COLUMNS",
    "CatalogueSurvey",
    "GeneratedField",
    "generated_fields",
    "plan_catalogue",
    "plan_fields",
]


def _rows(client: Any, specs: list[dict], job: dict, progress: bool) -> list[dict]:
    from distributed import wait

    futures = client.map(plan_field, specs, job=job, pure=False)
    if progress:
        from distributed import progress as bar

        bar(futures)
    wait(futures)
    rows = []
    for spec, f in zip(specs, futures):
        if f.status == "finished":
            rows.append(f.result())
        else:
            # The task itself never raises; this is a lost worker or a cancelled task.
            row = {c: None for c in COLUMNS}
            row["field"] = spec["field"]
            row["error"] = f"{type(f.exception()).__name__}: {f.exception()}"
            rows.append(row)
    return rows


def plan_fields(
    fields: FieldLike | Sequence[FieldLike],
    layout: str | os.PathLike | None = None,
    planner: str = "scrooge",
    seed: int = 1,
    options: Mapping[str, Any] | None = None,
    ranges: str = "driver",
    paths: str | os.PathLike | None = None,
    client: Any = None,
    n_workers: int = 2,
    progress: bool = False,
):
    """Plans every field and returns a pandas DataFrame, one row per field.

    ``fields``: a folder of target files, a list of files, or GeneratedField specs.
    ``layout``: a PAF file (default: the generated grid), read once per worker.
    ``planner``, ``seed``, ``options``, ``ranges``: as ``moons_fps.plan``.
    ``paths``: a folder to write each field's path file to (``FIELD.paths.json``).
    ``client``: a ``distributed.Client``; default a LocalCluster of ``n_workers``
    processes with one task each (the cores shared out between their planners' threads),
    closed afterwards. The DataFrame's
    ``attrs["worker_peak_rss_mb"]`` holds each worker's peak memory.
    """
    import pandas as pd

    specs = field_specs(fields)
    if paths is not None:
        Path(paths).mkdir(parents=True, exist_ok=True)
    job = {
        "layout": None if layout is None else str(Path(layout).resolve()),
        "ranges": ranges,
        "planner": planner,
        "seed": int(seed),
        "options": dict(options) if options else None,
        "paths": None if paths is None else str(Path(paths).resolve()),
    }
    own = client is None
    cluster = None
    if own:
        from distributed import Client, LocalCluster

        if n_workers < 1:
            raise ValueError(f"n_workers {n_workers}: at least 1")
        cluster = LocalCluster(
            n_workers=n_workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.WARNING,
            # The planners and the verifier are parallel (rayon): share the cores out
            # between the worker processes instead of oversubscribing them.
            env={"RAYON_NUM_THREADS": str(max(1, (os.cpu_count() or 1) // n_workers))},
        )
        client = Client(cluster)
    try:
        rows = _rows(client, specs, job, progress)
        peaks = client.run(peak_rss_mb)
    finally:
        if own:
            client.close()
            cluster.close()
    df = pd.DataFrame(rows, columns=COLUMNS)
    df.attrs["worker_peak_rss_mb"] = dict(peaks)
    return df
