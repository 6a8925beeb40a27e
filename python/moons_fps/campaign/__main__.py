"""``python -m moons_fps.campaign``: ``fps campaign`` on a Dask cluster.

Prints what ``fps campaign`` prints (a line per run, or with --quiet only the failing
ones, then the summary table); exit status 1 if a run broke an invariant, 2 on bad input or
a campaign that could not run.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import OPTIONS, CampaignError, run


def _line(done: int, of: int, r: dict) -> str:
    bad = f" — INVARIANT FAILED: {r['violations'][0]['kind']}: {r['violations'][0]['detail']}" \
        if r["violations"] else ""
    return (
        f"[{done}/{of}] seed {r['seed']}: {r['fpus']} FPUs, faults [{' '.join(r['faults'])}], "
        f"then [{' '.join(r['operations'])}]: move {r['result']}{bad}"
    )


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m moons_fps.campaign",
        description="Randomised fault campaign (fps campaign) on a Dask cluster: run k has "
        "seed SEED + k; chunks of seeds run as fps campaign --jobs 1 on the workers, the "
        "results merged by seed (the same whatever the workers), failing runs shrunk on the "
        "workers and written into --out.",
    )
    p.add_argument("--runs", type=int, default=100, help="runs (default 100)")
    p.add_argument("--seed", type=int, default=1, help="seed of run 0 (default 1)")
    p.add_argument("--scheduler", help="address of a running Dask scheduler (tcp://host:port); "
                   "default: a LocalCluster")
    p.add_argument("--workers", type=int, help="LocalCluster worker processes (default: the "
                   "cores); with --scheduler, workers to wait for")
    p.add_argument("--chunk", type=int, help="runs per task (default: about 8 tasks per "
                   "worker, at most 20 runs each)")
    p.add_argument("--out", type=Path, default=Path("campaign-failures"),
                   help="folder for the shrunk failing runs (default campaign-failures)")
    p.add_argument("--json", type=Path, help="every run's result as JSON here "
                   "(as fps campaign --json)")
    p.add_argument("--fps", help="the fps binary (default: $MOONS_FPS_BIN, PATH, the "
                   "workspace's target/release/fps)")
    p.add_argument("--quiet", action="store_true", help="no line per run")
    p.add_argument("--connect-timeout", type=float, default=10.0,
                   help="seconds to reach the scheduler and its workers (default 10)")
    for name, (lo, hi, default) in OPTIONS.items():
        span = f"{lo}..={hi}" if hi is not None else f"at least {lo}"
        p.add_argument("--" + name.replace("_", "-"), type=int, default=default,
                       help=f"as fps campaign ({span}; default {default})")
    a = p.parse_args(argv)

    def progress(done: int, of: int, r: dict) -> None:
        if not a.quiet or r["violations"]:
            print(_line(done, of, r), flush=True)
        elif done % 100 == 0:
            print(f"[{done}/{of}] …", flush=True)

    try:
        c = run(
            a.runs, a.seed,
            scheduler=a.scheduler, workers=a.workers, chunk=a.chunk, out=a.out,
            json=a.json, fps=a.fps, progress=progress, connect_timeout=a.connect_timeout,
            **{name: getattr(a, name) for name in OPTIONS},
        )
    except (ValueError, TypeError, OSError, CampaignError) as e:
        print(f"{p.prog}: {e}", file=sys.stderr)
        return 2
    print(c, end="")
    failed = len(c.summary["failing_seeds"])
    if failed:
        print(f"{p.prog}: {failed} of {len(c.json['runs'])} runs broke an invariant",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
