"""``python -m moons_fps.survey``: plan a folder of fields on a Dask cluster."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import generated_fields, plan_fields


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m moons_fps.survey",
        description="Plan many fields in parallel on a Dask cluster; writes OUT/survey.csv "
        "(one row per field) and, with --write-paths, OUT/paths/FIELD.paths.json.",
    )
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--fields", type=Path, help="folder of target files")
    src.add_argument("--generated", type=int, metavar="N", help="N generated STARE fields")
    p.add_argument("--density", type=float, default=5.0, help="density of generated fields")
    p.add_argument("--layout", type=Path, help="PAF layout (default: the generated grid)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--planner", default="scrooge", choices=["scrooge", "dnf"])
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--ranges", default="driver", choices=["driver", "mechanical"])
    p.add_argument("--scheduler", help="address of a running scheduler (tcp://host:port)")
    p.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes")
    p.add_argument("--write-paths", action="store_true", help="also write every path file")
    a = p.parse_args(argv)
    fields = a.fields if a.fields is not None else generated_fields(a.generated, density=a.density)
    a.out.mkdir(parents=True, exist_ok=True)
    client = None
    if a.scheduler:
        from distributed import Client

        client = Client(a.scheduler)
    try:
        df = plan_fields(
            fields,
            layout=a.layout,
            planner=a.planner,
            seed=a.seed,
            ranges=a.ranges,
            paths=a.out / "paths" if a.write_paths else None,
            client=client,
            n_workers=a.workers,
            progress=True,
        )
    finally:
        if client is not None:
            client.close()
    out = a.out / "survey.csv"
    df.to_csv(out, index=False)
    failed = int(df["error"].notna().sum())
    print(
        f"\n{len(df)} fields, {failed} failed; reached {int(df['reached'].fillna(0).sum())} "
        f"of {int(df['planned'].fillna(0).sum())} planned; wrote {out}"
    )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
