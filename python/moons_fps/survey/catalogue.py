"""A catalogue surveyed field after field: each field assigned (``moons_fps.assign``) and
planned on a worker, an object observed in one field (every fibre ended on target) not
offered again in the next unless it needs more visits.

The rule needs the previous field's result, so the fields form a dependency chain on the
Dask cluster: every field is submitted at once, each task taking the one before it
(``client.submit(step, catalogue, previous, …)``), and the scheduler runs them in turn
on whichever worker is free, the catalogue scattered once. With ``n_workers=0`` and no
client the same steps run one after another in this process.
"""

from __future__ import annotations

import functools
import logging
import math
import os
import time
from pathlib import Path
from typing import Any, Mapping, NamedTuple, Sequence

from .. import _assign

#: The columns of the per-field table, in order.
FIELD_COLUMNS = [
    "field",
    "ra_deg",
    "dec_deg",
    "pa_deg",
    "remaining",
    "targets",
    "on_target",
    "observed",
    "new_objects",
    "repeat_visits",
    "repeats_avoided",
    "planned",
    "assign_s",
    "plan_s",
    "wall_s",
    "error",
]


class CatalogueSurvey(NamedTuple):
    """What ``plan_catalogue`` returns: ``fields`` (one row per field, in order) and
    ``objects`` (one row per catalogue object: id, kind, visits asked, observations made,
    fields it was observed in)."""

    fields: Any
    objects: Any


@functools.lru_cache(maxsize=4)
def _layout(path: str | None, ranges: str, fpus: int | None):
    import moons_fps

    layout = (
        moons_fps.Layout.generated(ranges=ranges)
        if path is None
        else moons_fps.Layout.read(path, ranges=ranges)
    )
    return layout if fpus is None else layout.central(fpus)


def catalogue_field(cat: dict, previous: dict | None, spec: dict, job: dict) -> dict:
    """One field of the chain: assigns what still needs visits, returns the observation
    counts after it, the field's row and the ids observed. Never raises: a failed field
    is a row with its ``error``, the counts passed on unchanged."""
    t0 = time.perf_counter()
    count = dict(previous["count"]) if previous else {}
    visits = cat["visits"]
    row = {c: None for c in FIELD_COLUMNS}
    ra, dec, pa = spec["centre"]
    row.update(field=spec["field"], ra_deg=ra, dec_deg=dec, pa_deg=pa)
    observed: list[str] = []
    try:
        done = [i for i, v in visits.items() if count.get(i, 0) >= v]
        row["remaining"] = cat["science"] - sum(1 for i in done if i in cat["is_science"])
        layout = _layout(job["layout"], job["ranges"], job["fpus"])
        a = _assign.assign_columns(
            cat["source"], cat["names"], cat["columns"], layout, mode=job["mode"],
            offset=job["offset"], sky=job["sky"], field=spec["centre"], seed=job["seed"],
            plan=job["plan"], rounds=job["rounds"], exclude=done, **job["options"],
        )
        observed = a.observed
        s = a.summary
        row["targets"] = s["targets"]
        row["on_target"] = s["on_science"]
        row["observed"] = len(observed)
        row["new_objects"] = sum(1 for i in observed if count.get(i, 0) == 0)
        row["repeat_visits"] = len(observed) - row["new_objects"]
        row["repeats_avoided"] = len(a.excluded_on_plate)
        row["planned"] = s["planned"]
        row["assign_s"] = s["assign_s"]
        row["plan_s"] = s["plan_s"]
        for i in observed:
            count[i] = count.get(i, 0) + 1
    except (KeyboardInterrupt, SystemExit):
        raise
    except BaseException as e:  # noqa: BLE001 - a failed field is a row, not a lost chain
        # (BaseException: a panic in the extension is a pyo3 PanicException.)
        row["error"] = f"{type(e).__name__}: {e}"
        observed = []
    row["wall_s"] = time.perf_counter() - t0
    return {"count": count, "row": row, "observed": observed}


def _table(catalogue: Any):
    """A path read as a table (CSV cells as text, as the CSV reader sees them; FITS with
    astropy); anything else as given."""
    if not isinstance(catalogue, (str, os.PathLike)):
        return catalogue
    path = Path(catalogue)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such catalogue file")
    if _assign._is_fits(path):
        return _assign._astropy_table(path)
    import pandas as pd

    return pd.read_csv(path, dtype=str, comment="#", encoding="utf-8-sig",
                       keep_default_na=False, skipinitialspace=True)


def _visits(values: Any, name: str, n: int) -> list[int]:
    if values is None:
        return [1] * n
    out = []
    for row, v in enumerate(list(values)):
        try:
            f = float(v)
        except (TypeError, ValueError):
            f = math.nan
        if not (math.isfinite(f) and f >= 0 and f == int(f)):
            raise ValueError(
                f"row {row}: column `{name}`: {v!r} is not a whole number of visits (0 or more)"
            )
        out.append(int(f))
    return out


def _centres(centres: Sequence[Any], names: Sequence[str] | None) -> list[dict]:
    specs = []
    for k, c in enumerate(centres):
        v = tuple(float(x) for x in c)
        if len(v) == 2:
            v = (*v, 0.0)
        if len(v) != 3:
            raise ValueError(f"centre {c!r}: give (RA, DEC) or (RA, DEC, PA) in degrees")
        specs.append({"centre": v, "field": names[k] if names else f"field-{k + 1}"})
    if names is not None and len(names) != len(specs):
        raise ValueError(f"{len(names)} names for {len(specs)} centres")
    labels = [s["field"] for s in specs]
    if len(set(labels)) != len(labels):
        raise ValueError("fields named twice: names must be unique")
    if not specs:
        raise ValueError("no field centres")
    return specs


def plan_catalogue(
    catalogue: Any,
    centres: Sequence[Sequence[float]],
    layout: str | os.PathLike | None = None,
    *,
    fpus: int | None = None,
    mode: str = "stare",
    offset: Any = None,
    visits_column: str | None = None,
    sky: int = 0,
    seed: int = 1,
    plan: bool = True,
    rounds: int = 3,
    ranges: str = "driver",
    names: Sequence[str] | None = None,
    options: Mapping[str, Any] | None = None,
    client: Any = None,
    n_workers: int = 2,
) -> CatalogueSurvey:
    """Assigns and plans ``catalogue`` field after field, in the order of ``centres``.

    ``catalogue``: what ``moons_fps.assign`` takes, in RA/Dec (``ra_deg``, ``dec_deg``);
    a CSV path is read with pandas, its cells as text. ``centres``: (RA, DEC) or
    (RA, DEC, PA) in degrees per field; ``names`` names them (default ``field-1``, …).
    ``layout``: a PAF file or None (the generated grid), read once per worker; ``fpus``:
    only its N central FPUs. ``mode``, ``offset``, ``sky``, ``seed``, ``plan``,
    ``rounds`` and ``options`` (``sky_clear``, ``plate_scale``, ``budget``, ``passes``,
    ``margin_um``): as ``moons_fps.assign``.
    ``visits_column``: how many times each object is to be observed (whole numbers from
    0); default the ``visits`` column if there is one, else once each. An object
    observed (every fibre on target) counts one visit; one whose visits are done is not
    offered to later fields (counted there as a repeat avoided when on the plate).
    ``client``: a ``distributed.Client``; default a LocalCluster of ``n_workers``
    processes, closed afterwards; ``n_workers=0`` runs the fields in this process.
    """
    import pandas as pd

    job = {
        "layout": None if layout is None else str(Path(layout).resolve()),
        "ranges": ranges,
        "fpus": None if fpus is None else int(fpus),
        "mode": mode,
        "offset": _assign._offset(offset),
        "sky": int(sky),
        "seed": int(seed),
        "plan": bool(plan),
        "rounds": int(rounds),
        "options": _assign._options(dict(options or {})),
    }
    job["options"].pop("exclude")
    specs = _centres(centres, names)
    wanted = (visits_column or "visits").lower()
    source, names_, columns = _assign.catalogue_columns(_table(catalogue), also=(wanted,))
    if isinstance(catalogue, (str, os.PathLike)):
        source = str(catalogue)
    if not {"ra_deg", "dec_deg"} <= set(columns):
        raise ValueError(
            f"{source}: a survey over field centres needs sky positions (ra_deg, dec_deg)"
        )
    if visits_column is not None and wanted not in columns:
        raise ValueError(f"{source}: no column `{visits_column}` (visits_column)")
    raw_visits = columns.get(wanted) if wanted in _assign.USED else columns.pop(wanted, None)
    ids = _assign._native._catalogue_ids(source, names_, columns)
    visits = _visits(raw_visits, visits_column or "visits", len(ids))
    cat = {
        "source": source,
        "names": names_,
        "columns": columns,
        "visits": {i: v for (i, _), v in zip(ids, visits)},
        "is_science": {i for i, science in ids if science},
        "science": sum(1 for _, science in ids if science),
    }
    steps = _run(cat, specs, job, client, n_workers)
    fields = pd.DataFrame([s["row"] for s in steps], columns=FIELD_COLUMNS)
    where: dict[str, list[str]] = {}
    for spec, s in zip(specs, steps):
        for i in s["observed"]:
            where.setdefault(i, []).append(spec["field"])
    count = steps[-1]["count"]
    objects = pd.DataFrame(
        {
            "id": [i for i, _ in ids],
            "kind": ["science" if sci else "sky" for _, sci in ids],
            "visits": visits,
            "observations": [count.get(i, 0) for i, _ in ids],
            "fields": [where.get(i, []) for i, _ in ids],
        }
    )
    return CatalogueSurvey(fields, objects)


def _run(cat: dict, specs: list[dict], job: dict, client: Any, n_workers: int) -> list[dict]:
    if client is None and n_workers == 0:
        steps, previous = [], None
        for spec in specs:
            previous = catalogue_field(cat, previous, spec, job)
            steps.append(previous)
        return steps
    own = client is None
    cluster = None
    if own:
        from distributed import Client, LocalCluster

        if n_workers < 0:
            raise ValueError(f"n_workers {n_workers}: 0 (this process) or more")
        cluster = LocalCluster(
            n_workers=n_workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.WARNING,
            env={"RAYON_NUM_THREADS": str(max(1, (os.cpu_count() or 1) // n_workers))},
        )
        client = Client(cluster)
    try:
        # A list of one: the catalogue scattered whole (a dict would be scattered by key).
        [shared] = client.scatter([cat])
        futures, previous = [], None
        for spec in specs:
            previous = client.submit(catalogue_field, shared, previous, spec, job, pure=False)
            futures.append(previous)
        return client.gather(futures)
    finally:
        if own:
            client.close()
            cluster.close()
