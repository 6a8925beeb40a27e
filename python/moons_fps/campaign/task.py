"""What a Dask worker runs: the ``fps`` binary on a contiguous chunk of seeds.

The standard library only: the client merges and summarises; a task runs a process.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import tempfile
import time
from pathlib import Path


def _executable(path: str | os.PathLike) -> bool:
    p = Path(path)
    return p.is_file() and os.access(p, os.X_OK)


def worker_binary(fps: str) -> str:
    """The binary on this host: ``fps`` as the client found it, else ``MOONS_FPS_BIN``, else
    ``fps`` on PATH; an error naming what was tried on which host."""
    tried = [f"{fps} (as found on the client)"]
    if _executable(fps):
        return fps
    env = os.environ.get("MOONS_FPS_BIN")
    if env:
        if _executable(env):
            return env
        tried.append(f"MOONS_FPS_BIN={env} (not an executable file)")
    else:
        tried.append("MOONS_FPS_BIN (not set)")
    on_path = shutil.which("fps")
    if on_path:
        return on_path
    tried.append("fps on PATH (none)")
    raise FileNotFoundError(
        f"no fps binary on the Dask worker at {socket.gethostname()}; tried "
        + ", ".join(tried)
    )


def check_binary(fps: str) -> dict:
    """Which binary this worker would run, and its ``--version``."""
    path = worker_binary(fps)
    p = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=60)
    if p.returncode != 0:
        raise RuntimeError(
            f"{path} --version on {socket.gethostname()} failed (exit {p.returncode}): "
            f"{p.stderr.strip()}"
        )
    return {"host": socket.gethostname(), "path": path, "version": p.stdout.strip()}


def run_chunk(fps: str, seed: int, runs: int, args: list[str], shrink_budget: int = 0) -> dict:
    """``fps campaign --seed SEED --runs RUNS --jobs 1 --quiet`` with ``args`` and
    ``--shrink-budget``, its JSON and temporary folder of shrunk failures in a temporary
    directory. Returns the JSON's runs and shrunk cases (each with its scenario TOML as
    ``toml``), the process's wall time and the host.

    ``fps campaign`` exits 1 when a run broke an invariant, after writing its JSON: that
    is a result. An exit without the JSON (a bad option, a crash) raises, with its stderr.
    """
    path = worker_binary(fps)
    host = socket.gethostname()
    with tempfile.TemporaryDirectory(prefix="moons-campaign-") as tmp:
        out_json = Path(tmp) / "campaign.json"
        failures = Path(tmp) / "failures"
        cmd = [
            path, "campaign",
            "--seed", str(seed),
            "--runs", str(runs),
            "--jobs", "1",
            "--quiet",
            "--json", str(out_json),
            "--out", str(failures),
            "--shrink-budget", str(shrink_budget),
            *args,
        ]
        started = time.perf_counter()
        p = subprocess.run(cmd, capture_output=True, text=True, stdin=subprocess.DEVNULL)
        process_s = time.perf_counter() - started
        if not out_json.is_file():
            raise RuntimeError(
                f"fps campaign --seed {seed} --runs {runs} on {host} (exit {p.returncode}) "
                f"wrote no JSON: {p.stderr.strip() or p.stdout.strip()[-2000:]}"
            )
        data = json.loads(out_json.read_text(encoding="utf-8"))
        shrunk = []
        for s in data.get("shrunk", []):
            s = dict(s)
            f = s.get("file")
            s["name"] = None if f is None else Path(f).name
            s["toml"] = None if f is None else Path(f).read_text(encoding="utf-8")
            shrunk.append(s)
    return {
        "seed": seed,
        "count": runs,
        "runs": data["runs"],
        "shrunk": shrunk,
        "wall_s": data["wall_s"],
        "process_s": process_s,
        "host": host,
        "returncode": p.returncode,
    }
