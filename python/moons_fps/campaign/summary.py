"""The summary of a campaign from its JSON, as ``fps campaign`` prints it
(``harness/src/campaign/summary.rs``): runs, grids, faults injected, operations, move
results, invariant failures by kind, failing seeds, shrunk cases. The first line names the
Dask workers instead of the CLI's threads; every other line is the CLI's.
"""

from __future__ import annotations

#: The fault kinds a campaign injects, by the words its summary uses
#: (``harness::campaign::generate::FAULT_KINDS``), and ``crash``.
FAULT_KINDS = (
    "contact",
    "power-fpu",
    "power-bus",
    "power-gateway",
    "power-grid",
    "stuck",
    "step-loss",
    "frame-loss",
    "corruption",
    "broken-trigger",
    "trigger-delay",
    "can-overflow",
    "tcp-disconnect",
)

#: Invariant kinds in table order (``fps_app::scenario::invariants::Kind::ALL``), which is
#: also the order a run's kinds are shrunk in.
KINDS = (
    "undetected-contact",
    "unstopped-contact",
    "unverified-motion",
    "lost-track",
    "left-moving",
    "no-way-forward",
    "panic",
    "hang",
)

#: Grid sizes the summary counts (inclusive ranges of FPUs).
GRID_BANDS = {"7-37": (1, 37), "38-200": (38, 200), "201-760": (201, 760),
              "larger": (761, float("inf"))}


def kinds(run: dict) -> list[str]:
    """The invariant kinds a run broke, each once, in table order (``RunResult::kinds``)."""
    seen = {v["kind"] for v in run["violations"]}
    return sorted(seen, key=lambda k: (KINDS.index(k) if k in KINDS else len(KINDS), k))


def counts(c: dict) -> dict:
    """The summary's figures from a campaign's JSON (``runs`` sorted by seed)."""
    runs = c["runs"]
    faults = {k: 0 for k in FAULT_KINDS}
    faults["crash"] = 0
    ops: dict[str, int] = {}
    results: dict[str, int] = {}
    for r in runs:
        for f in r["faults"]:
            faults[f] = faults.get(f, 0) + 1
        for op in r["operations"]:
            ops[op] = ops.get(op, 0) + 1
        results[r["result"]] = results.get(r["result"], 0) + 1
    failing = [r for r in runs if r["violations"]]
    wall = c["wall_s"]
    return {
        "runs": len(runs),
        "wall_s": wall,
        "runs_per_s": len(runs) / max(wall, 1e-9),
        "jobs": c["jobs"],
        "virtual_h": sum(r["virtual_s"] for r in runs) / 3600.0,
        "grids": {
            band: sum(1 for r in runs if lo <= r["fpus"] <= hi)
            for band, (lo, hi) in GRID_BANDS.items()
        },
        "faults": dict(sorted(faults.items())),
        "operations": dict(sorted(ops.items())),
        "results": dict(sorted(results.items())),
        "invariant_failures": {k: sum(1 for r in runs if k in kinds(r)) for k in KINDS},
        "failing_seeds": [r["seed"] for r in failing],
        "shrunk": [dict(s) for s in c.get("shrunk", [])],
    }


def _table(lines: list[str], title: str, rows: dict) -> None:
    lines.append(f"{title}:")
    if not rows:
        lines.append("  (none)")
    for k, v in rows.items():
        lines.append(f"  {k:<22} {v:>7}")


def text(c: dict, workers: int | None = None) -> str:
    """The summary table; ``workers`` (Dask workers) in the first line, else the CLI's
    threads."""
    s = counts(c)
    if workers is None:
        on = f"{s['jobs']} threads"
    else:
        on = f"{workers} Dask worker{'s' if workers != 1 else ''}"
        if s["jobs"] != workers:
            on += f" ({s['jobs']} threads)"
    g = s["grids"]
    lines = [
        f"{s['runs']} runs in {s['wall_s']:.1f} s on {on}: {s['runs_per_s']:.2f} runs/s, "
        f"{s['virtual_h']:.1f} h of virtual time",
        f"grids: {g['7-37']} of 7–37 FPUs, {g['38-200']} of 38–200, {g['201-760']} of "
        f"201–760, {g['larger']} larger",
    ]
    _table(lines, "faults injected", s["faults"])
    _table(lines, "operations after the move", s["operations"])
    _table(lines, "move results", s["results"])
    _table(lines, "invariant failures (runs)", s["invariant_failures"])
    bad = s["failing_seeds"]
    if not bad:
        lines.append("no invariant failed")
    else:
        shown = ", ".join(str(x) for x in bad[:20])
        lines.append(
            f"{len(bad)} runs failed; seeds {shown}{', …' if len(bad) > 20 else ''} "
            "(`fps campaign --seed SEED --runs 1` runs one again)"
        )
    for k in s["shrunk"]:
        to = "" if k.get("file") is None else f" → {k['file']}"
        lines.append(
            f"shrunk seed {k['seed']} ({k['kind']}): {k['fpus']} FPUs, {k['faults']} faults "
            f"after {k['tried']} runs{to}"
        )
    return "\n".join(lines) + "\n"
