"""Survey throughput: fields per minute on LocalClusters of 1 and 2 worker processes,
and each worker's peak memory.

    python python/benchmarks/survey_scaling.py --fields FIELDS_DIR --layout LAYOUT.cfg
"""

from __future__ import annotations

import argparse
import statistics
import time

from moons_fps import survey


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--fields", required=True, help="folder of target files")
    p.add_argument("--layout", help="PAF layout (default: the generated grid)")
    p.add_argument("--workers", type=int, nargs="+", default=[1, 2],
                   help="worker counts, run in this order (repeat them to alternate)")
    a = p.parse_args()
    rates: dict[int, list[float]] = {}
    for n in a.workers:
        t0 = time.perf_counter()
        df = survey.plan_fields(a.fields, layout=a.layout, n_workers=n)
        wall = time.perf_counter() - t0
        failed = int(df["error"].notna().sum())
        rate = len(df) / wall * 60
        rates.setdefault(n, []).append(rate)
        peaks = ", ".join(f"{v:.0f}" for v in df.attrs["worker_peak_rss_mb"].values())
        print(
            f"{n} worker(s): {len(df)} fields in {wall:.1f} s = {rate:.2f} fields/min "
            f"({failed} failed; reached {int(df['reached'].sum())} of "
            f"{int(df['planned'].sum())}); peak RSS per worker {peaks} MB"
        )
    med = {n: statistics.median(r) for n, r in rates.items()}
    for n, m in sorted(med.items()):
        print(f"{n} worker(s): median {m:.2f} fields/min over {len(rates[n])} runs")
    if 1 in med and 2 in med:
        print(f"scaling 2 / 1 workers (medians): {med[2] / med[1]:.2f}")


if __name__ == "__main__":
    main()
