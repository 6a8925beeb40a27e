"""Fault campaigns on a Dask cluster: ``fps campaign`` split into chunks of seeds.

Run k of a campaign of seed S has seed S + k, as with ``fps campaign``. Each Dask task runs
the ``fps`` binary on a contiguous chunk of seeds (``fps campaign --seed S+i --runs n --jobs
1 --quiet --json …``); the client merges every run's JSON by seed, so the result is the one
``fps campaign --jobs 1`` gives on the same seeds whatever the number of workers or the
chunk size (only the wall times differ). Failing runs are shrunk as the CLI does — the first
failing run of each invariant kind, with ``shrink_budget`` candidate runs — in tasks of their
own on the workers, and the shrunk scenario TOML files come back as text and are written
into ``out`` on the client.

``scheduler=None`` starts a ``LocalCluster`` of ``workers`` processes (default: the cores)
with one thread each; an address (``tcp://host:port``) connects to a running scheduler,
whose workers need this package (as the client's: the tasks are ``moons_fps.campaign.task``)
and an ``fps`` binary.

>>> from moons_fps import campaign
>>> c = campaign.run(200, seed=300000, workers=2, max_fpus=37)
>>> print(c)                  # the summary table fps campaign prints
>>> c.runs                    # pandas DataFrame, one row per run
>>> c.failures                # [(seed, kind, path of the shrunk TOML or None), …]
"""

from __future__ import annotations

import json as _json
import logging
import math
import os
import shutil
import tempfile
import time
import uuid
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from . import summary as _summary
from . import task as _task

__all__ = ["Campaign", "CampaignError", "find_fps", "run", "OPTIONS"]

#: ``fps campaign`` options a campaign passes through, with their CLI bounds (inclusive)
#: and defaults (``harness/src/campaign/cli.rs``).
OPTIONS = {
    "min_fpus": (7, 1062, 7),
    "max_fpus": (7, 1062, 1062),
    "max_faults": (0, 20, 4),
    "max_steps": (0, 10, 3),
    "shrink_budget": (0, None, 200),
}
#: Options ``run`` sets itself on every task.
_OWN = {"runs", "seed", "jobs", "quiet", "json", "out"}
_U64_MAX = 2**64 - 1
#: Most runs of one task (the CLI's bound on --runs).
MAX_CHUNK = 100_000


class CampaignError(RuntimeError):
    """A campaign that could not run: a task whose ``fps campaign`` failed, a worker
    without the binary."""


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover (not Linux)
        return os.cpu_count() or 1


def _workspace_binary() -> Path | None:
    """``target/release/fps`` of the Cargo workspace this package lies in (the source
    folder ``python/moons_fps``, or a virtual environment under ``target/``)."""
    here = Path(__file__).resolve()
    for parent in here.parents:
        if (parent / "Cargo.toml").is_file() and (parent / "target").is_dir():
            return parent / "target" / "release" / "fps"
    return None


def find_fps(fps: str | os.PathLike | None = None) -> str:
    """The ``fps`` binary: ``fps`` if given, else ``$MOONS_FPS_BIN``, else ``fps`` on PATH,
    else the workspace's ``target/release/fps`` (when this package lies in the workspace).
    A ``fps`` or ``MOONS_FPS_BIN`` given but not an executable file is an error, not a
    reason to look further; a FileNotFoundError names everything tried."""

    def ok(p: Path) -> bool:
        return p.is_file() and os.access(p, os.X_OK)

    if fps is not None:
        p = Path(fps).expanduser()
        if not ok(p):
            raise FileNotFoundError(f"fps={str(fps)!r}: not an executable file")
        return str(p.resolve())
    env = os.environ.get("MOONS_FPS_BIN")
    if env:
        p = Path(env).expanduser()
        if not ok(p):
            raise FileNotFoundError(f"MOONS_FPS_BIN={env}: not an executable file")
        return str(p.resolve())
    tried = ["the fps argument (not given)", "MOONS_FPS_BIN (not set)", "fps on PATH (none)"]
    on_path = shutil.which("fps")
    if on_path:
        return str(Path(on_path).resolve())
    ws = _workspace_binary()
    if ws is not None and ok(ws):
        return str(ws)
    tried.append(
        "the workspace's target/release/fps (no workspace above the package)"
        if ws is None
        else f"the workspace's {ws} (not built: cargo build --release -p harness)"
    )
    raise FileNotFoundError("no fps binary found; tried " + ", ".join(tried))


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _whole(name: str, v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise TypeError(f"{name}: a whole number, not {v!r}")
    return v


def _cli_args(options: dict) -> tuple[list[str], int]:
    """The pass-through options as CLI arguments (bounds checked as the CLI does), and the
    shrink budget (given to the shrinking tasks only)."""
    for name in options:
        if name in _OWN:
            raise TypeError(
                f"{name}: set by the campaign itself"
                + (" (each task runs --jobs 1; give workers=)" if name == "jobs" else "")
            )
        if name not in OPTIONS:
            raise TypeError(
                f"unknown fps campaign option {name!r}; known: {', '.join(OPTIONS)}"
            )
    vals = {k: _whole(k, options.get(k, d)) for k, (_, _, d) in OPTIONS.items()}
    for k, (lo, hi, _) in OPTIONS.items():
        v = vals[k]
        if v < lo or (hi is not None and v > hi):
            span = f"{lo}..={hi}" if hi is not None else f"at least {lo}"
            raise ValueError(f"{_flag(k)} {v} is outside {span}")
    if vals["min_fpus"] > vals["max_fpus"]:
        raise ValueError(
            f"--min-fpus {vals['min_fpus']} is more than --max-fpus {vals['max_fpus']}"
        )
    args = []
    for k in OPTIONS:
        if k != "shrink_budget":
            args += [_flag(k), str(vals[k])]
    return args, vals["shrink_budget"]


def _chunks(seed: int, runs: int, chunk: int) -> list[tuple[int, int]]:
    return [(seed + i, min(chunk, runs - i)) for i in range(0, runs, chunk)]


def _shrink_targets(runs: list[dict]) -> list[tuple[int, str]]:
    """The (seed, kind) pairs ``fps campaign`` shrinks: the first failing run of each
    invariant kind, in seed order, then table order; a run lost to a wall-clock hang
    (no grid) is passed over (``shrink_failures`` in ``harness/src/campaign/mod.rs``)."""
    done: set[str] = set()
    out = []
    for r in runs:
        if not r["violations"]:
            continue
        for kind in _summary.kinds(r):
            if kind in done or r["fpus"] == 0:
                continue
            done.add(kind)
            out.append((r["seed"], kind))
    return out


@dataclass
class Campaign:
    """A finished campaign.

    ``json``: the merged result, of the shape ``fps campaign --json`` writes (``runs`` by
    seed, ``shrunk``, ``wall_s`` of the runs, shrinking excluded, ``jobs`` the threads that
    ran them); ``workers``: Dask workers; ``out``: where the shrunk scenarios were written;
    ``elapsed_s``: the whole call (cluster start and shrinking included); ``hosts``: each
    worker's address → its host, the binary it runs and that binary's ``--version``.
    """

    json: dict
    workers: int
    out: Path
    elapsed_s: float
    scheduler: str | None = None
    hosts: dict = field(default_factory=dict)

    @property
    def runs(self):
        """One row per run (by seed): seed, fpus (grid size), faults, operations, result
        (the move's), failed, kinds (invariants broken, table order), violations (the
        JSON's), virtual_s, wall_s."""
        import pandas as pd

        cols = ["seed", "fpus", "faults", "operations", "result", "failed", "kinds",
                "violations", "virtual_s", "wall_s"]
        rows = [
            {**r, "failed": bool(r["violations"]), "kinds": _summary.kinds(r)}
            for r in self.json["runs"]
        ]
        return pd.DataFrame(rows, columns=cols)

    @property
    def failures(self) -> list[tuple[int, str, Path | None]]:
        """Every (seed, kind) a run broke, by seed then table order, with the shrunk
        scenario written for it (None where the CLI's rule shrank another seed of that
        kind, or with ``shrink_budget=0``)."""
        files = {
            (s["seed"], s["kind"]): None if s.get("file") is None else Path(s["file"])
            for s in self.json["shrunk"]
        }
        return [
            (r["seed"], k, files.get((r["seed"], k)))
            for r in self.json["runs"]
            for k in _summary.kinds(r)
        ]

    @property
    def summary(self) -> dict:
        """The summary's figures: runs, wall_s, runs_per_s, jobs, workers, virtual_h,
        grids, faults, operations, results, invariant_failures, failing_seeds, shrunk."""
        s = _summary.counts(self.json)
        s["workers"] = self.workers
        s["elapsed_s"] = self.elapsed_s
        return s

    @property
    def ok(self) -> bool:
        """No run broke an invariant."""
        return not any(r["violations"] for r in self.json["runs"])

    def text(self) -> str:
        """The summary table, as ``fps campaign`` prints it (Dask workers in line one)."""
        return _summary.text(self.json, workers=self.workers)

    def __str__(self) -> str:
        return self.text()

    def __repr__(self) -> str:
        s = self.summary
        return (
            f"<Campaign {s['runs']} runs, {len(s['failing_seeds'])} failing, "
            f"{s['runs_per_s']:.2f} runs/s on {self.workers} workers>"
        )

    def write_json(self, path: str | os.PathLike) -> Path:
        """Writes the merged JSON (as ``fps campaign --json``)."""
        p = Path(path)
        p.write_text(_json.dumps(self.json, indent=2, ensure_ascii=False), encoding="utf-8")
        return p


def _check_out(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        tempfile.NamedTemporaryFile(dir=out).close()
    except OSError as e:
        raise OSError(f"out={str(out)!r}: cannot write into the folder: {e}") from e


def _check_json(path: Path) -> None:
    if path.is_dir():
        raise IsADirectoryError(f"json={str(path)!r}: is a folder, not a file")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise FileNotFoundError(f"json={str(path)!r}: the folder {parent} does not exist")


def _connect(scheduler: str, workers: int | None, timeout: float):
    from distributed import Client

    try:
        client = Client(scheduler, timeout=timeout)
    except (OSError, TimeoutError) as e:
        raise ConnectionError(
            f"scheduler={scheduler!r}: no Dask scheduler reached within {timeout:g} s ({e})"
        ) from e
    want = workers or 1
    try:
        client.wait_for_workers(want, timeout=timeout)
    except (OSError, TimeoutError) as e:
        have = len(client.nthreads())
        client.close()
        raise ConnectionError(
            f"scheduler={scheduler!r}: {have} workers after {timeout:g} s, {want} wanted"
        ) from e
    return client


def run(
    runs: int,
    seed: int = 1,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    chunk: int | None = None,
    out: str | os.PathLike = "campaign-failures",
    json: str | os.PathLike | None = None,
    fps: str | os.PathLike | None = None,
    progress: Callable[[int, int, dict], None] | None = None,
    connect_timeout: float = 10.0,
    **options: int,
) -> Campaign:
    """Runs a campaign of ``runs`` runs from ``seed`` on a Dask cluster.

    ``scheduler``: a scheduler's address, or None for a LocalCluster of ``workers``
    processes (default: the cores), one thread each, closed afterwards (with an address,
    ``workers`` is how many to wait for, at most ``connect_timeout`` s). ``chunk``: runs per
    task (default: about eight tasks per worker, at most 20 runs each); the results do not
    depend on it. ``out``: folder of the shrunk failing runs (scenario TOML). ``json``:
    the merged JSON here too. ``fps``: the binary (see ``find_fps``); the workers run the
    path found here, else their own ``MOONS_FPS_BIN`` or PATH. ``progress(done, of, run)``
    hears of every run as its chunk comes back. ``options``: ``fps campaign``'s
    ``min_fpus``, ``max_fpus``, ``max_faults``, ``max_steps``, ``shrink_budget`` (its
    defaults and bounds).

    Bad input raises before any cluster starts: ValueError / TypeError naming the
    argument, FileNotFoundError for the binary; ConnectionError for a scheduler not
    reached; CampaignError for a task that failed.
    """
    started = time.perf_counter()
    runs = _whole("runs", runs)
    if runs <= 0:
        raise ValueError(f"runs={runs}: at least 1 run")
    seed = _whole("seed", seed)
    if seed < 0:
        raise ValueError(f"seed={seed}: seeds are 0..={_U64_MAX}")
    if seed + runs - 1 > _U64_MAX:
        raise ValueError(
            f"seed={seed} with runs={runs}: the last run's seed would pass {_U64_MAX} "
            "(run k has seed SEED + k); give a smaller seed"
        )
    if workers is not None and (_whole("workers", workers) < 1):
        raise ValueError(f"workers={workers}: at least 1")
    if chunk is not None and not 1 <= _whole("chunk", chunk) <= MAX_CHUNK:
        raise ValueError(f"chunk={chunk}: 1..={MAX_CHUNK} runs per task")
    args, budget = _cli_args(options)
    binary = find_fps(fps)
    out = Path(out)
    _check_out(out)
    json_path = None if json is None else Path(json)
    if json_path is not None:
        _check_json(json_path)

    cluster = None
    if scheduler is None:
        from distributed import Client, LocalCluster

        n = workers or _cores()
        with warnings.catch_warnings():
            # (Without a dashboard the scheduler still serves HTTP, on another port when
            # 8787 is taken, and says so.)
            warnings.filterwarnings("ignore", message="Port 8787 is already in use")
            cluster = LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=logging.WARNING,
                # The planners are parallel (rayon): share the cores out between the
                # workers.
                env={"RAYON_NUM_THREADS": str(max(1, _cores() // n))},
            )
        client = Client(cluster)
    else:
        client = _connect(scheduler, workers, connect_timeout)
    try:
        return _run(client, binary, runs, seed, chunk, args, budget, out, json_path,
                    progress, started, scheduler)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _gather(client, futures, on_done=None) -> list[dict]:
    """Every task's result; the first failed task cancels the rest and raises."""
    from distributed import as_completed

    results = []
    for f in as_completed(futures):
        if f.status != "finished":
            e = f.exception()
            client.cancel(futures)
            raise CampaignError(f"{type(e).__name__}: {e}") from e
        r = f.result()
        results.append(r)
        if on_done is not None:
            on_done(r)
    return results


def _shrink(client, binary, args, budget, targets, out, token) -> list[dict]:
    """Shrinks ``targets`` (seed, kind) in one task per seed (``fps campaign --seed SEED
    --runs 1`` shrinks every kind that run breaks; the ones the CLI's rule picks are kept),
    writes their scenarios into ``out`` and returns the JSON's ``shrunk`` entries. A seed
    that cannot be shrunk is a warning: the campaign's runs stand."""
    from distributed import wait

    seeds = list(dict.fromkeys(s for s, _ in targets))
    futures = {
        s: client.submit(_task.run_chunk, binary, s, 1, args, budget, pure=False,
                         key=f"fps-campaign-{token}-shrink-{s}")
        for s in seeds
    }
    wait(list(futures.values()))
    found = {}
    for s, f in futures.items():
        if f.status != "finished":
            warnings.warn(f"seed {s} could not be shrunk: {f.exception()}", stacklevel=3)
            continue
        for k in f.result()["shrunk"]:
            found[(k["seed"], k["kind"])] = k
    shrunk = []
    for seed, kind in targets:
        k = found.get((seed, kind))
        if k is None:
            if futures[seed].status == "finished":
                warnings.warn(
                    f"seed {seed} broke {kind} in the campaign but not when run again alone "
                    "to be shrunk", stacklevel=3)
            continue
        file = None
        if k["toml"] is not None:
            path = out / k["name"]
            path.write_text(k["toml"], encoding="utf-8")
            file = str(path)
        # (Keys in the CLI's order.)
        shrunk.append({"seed": k["seed"], "kind": k["kind"], "tried": k["tried"],
                       "file": file, "fpus": k["fpus"], "faults": k["faults"]})
    return shrunk


def _run(client, binary, runs, seed, chunk, args, budget, out, json_path, progress,
         started, scheduler) -> Campaign:
    # Every worker has a binary before any run (else the error names the host).
    try:
        hosts = client.run(_task.check_binary, binary)
    except Exception as e:
        raise CampaignError(str(e)) from e
    versions = {h["version"] for h in hosts.values()}
    if len(versions) > 1:
        raise CampaignError(f"the workers run different fps binaries: {sorted(versions)}")
    threads = sum(client.nthreads().values())
    n_workers = len(hosts)
    # (Task keys of this campaign only: a shared scheduler must not take another
    # campaign's chunk of the same seeds for this one's.)
    token = uuid.uuid4().hex[:12]
    if chunk is None:
        chunk = max(1, min(20, math.ceil(runs / (8 * max(threads, 1)))))

    done = 0

    def heard(r):
        nonlocal done
        for run_ in sorted(r["runs"], key=lambda x: x["seed"]):
            done += 1
            if progress is not None:
                progress(done, runs, run_)

    t0 = time.perf_counter()
    futures = [
        client.submit(_task.run_chunk, binary, s, n, args, 0, pure=False,
                      key=f"fps-campaign-{token}-{s}+{n}")
        for s, n in _chunks(seed, runs, chunk)
    ]
    parts = _gather(client, futures, heard)
    wall_s = time.perf_counter() - t0
    merged = sorted((r for p in parts for r in p["runs"]), key=lambda r: r["seed"])
    seeds = [r["seed"] for r in merged]
    if seeds != list(range(seed, seed + runs)):
        raise CampaignError(
            f"the tasks returned {len(seeds)} runs, not seeds {seed}..{seed + runs - 1}"
        )

    result = {"runs": merged, "shrunk": [], "wall_s": wall_s, "jobs": threads}
    if json_path is not None:
        # (Written now too: the runs are kept whatever happens while shrinking.)
        json_path.write_text(_json.dumps(result, indent=2, ensure_ascii=False), encoding="utf-8")
    targets = _shrink_targets(merged) if budget > 0 else []
    if targets:
        result["shrunk"] = _shrink(client, binary, args, budget, targets, out, token)
    c = Campaign(json=result, workers=n_workers, out=out,
                 elapsed_s=time.perf_counter() - started, scheduler=scheduler,
                 hosts=hosts)
    if json_path is not None:
        c.write_json(json_path)
    return c
