"""Planning one field through Python against `fps plan`, side by side.

Runs the two alternately (so that load on the machine hits both alike) and prints the
median of each, end to end (layout and targets read, planned, verified, path file
written) and the planners' own planning + verification seconds, with their ratio:

    python python/benchmarks/plan_vs_cli.py --fps target/debug/fps \
        --layout LAYOUT.cfg --targets FIELD.txt --runs 5
"""

from __future__ import annotations

import argparse
import re
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import moons_fps as fps


def python_run(layout: str, targets: str, out: Path) -> tuple[float, float]:
    t0 = time.perf_counter()
    lay = fps.Layout.read(layout)
    plan = fps.plan(fps.Targets.read(targets, lay), planner="scrooge", seed=1)
    plan.write(str(out))
    return time.perf_counter() - t0, plan.planning_s + plan.verification_s


def cli_run(binary: str, layout: str, targets: str, out: Path) -> tuple[float, float]:
    out.unlink(missing_ok=True)
    t0 = time.perf_counter()
    r = subprocess.run(
        [binary, "plan", "--layout", layout, "--targets", targets, "--out", str(out)],
        capture_output=True, text=True, check=True,
    )
    wall = time.perf_counter() - t0
    m = re.search(r"planning ([0-9.]+) s, verification ([0-9.]+) s", r.stdout)
    if m is None:
        raise RuntimeError(f"unexpected output of fps plan: {r.stdout!r}")
    return wall, float(m.group(1)) + float(m.group(2))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--fps", required=True, help="the fps binary")
    p.add_argument("--layout", required=True)
    p.add_argument("--targets", required=True)
    p.add_argument("--runs", type=int, default=5)
    a = p.parse_args()
    py, cli = [], []
    with tempfile.TemporaryDirectory() as d:
        for _ in range(a.runs):
            cli.append(cli_run(a.fps, a.layout, a.targets, Path(d) / "cli.json"))
            py.append(python_run(a.layout, a.targets, Path(d) / "py.json"))
        same = (Path(d) / "cli.json").read_text() == (Path(d) / "py.json").read_text()
    for k, what in ((0, "end to end"), (1, "planning + verification")):
        c = statistics.median(r[k] for r in cli)
        q = statistics.median(r[k] for r in py)
        print(f"{what}: fps plan {c:.2f} s, Python {q:.2f} s, Python / fps = {q / c:.3f}")
    print(f"runs: {a.runs} each, alternating; identical path files: {same}")


if __name__ == "__main__":
    main()
