"""Pictures of a plan with matplotlib (the optional ``plot`` extra).

The focal plane (every FPU's patrol area, coloured by what became of it) with the targets
and every fibre's track over the move, and a legend naming each outcome with its count,
so that a notebook user sees a plan at a glance — and the one FPU that stopped short of
its target among a thousand.

The colours are the report pictures' (``focal-plane.svg``): an FPU that stopped short
(the only failure of the move) in red, drawn on top with a thick ring and its id; a
target dropped in conflict before planning (the conflict check's choice, many on a dense
field) in violet; reached ones as thin green outlines, so that a thousand overlapping
patrol areas do not blur into one green mass.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from ._native import Layout, Plan

from ._native import OUTCOME_COLOURS

#: What each kind of FPU is called in the legend, in the legend's order (the words of
#: the report pictures' legends). "conflict" is an FPU whose target was dropped in
#: conflict before planning: its outcome is "stopped" too, but it is no failure of the
#: move.
KINDS: dict[str, str] = {
    "stopped": "stopped short of its target",
    "conflict": "target dropped in conflict",
    "unreachable": "target beyond reach",
    "fixed": "locked or broken (fixed)",
    "not_assigned": "no target",
    "reached": "on target",
}

#: The colour of a target dropped in conflict (``Shown::Conflict`` of the report
#: pictures); the outcomes' colours are ``OUTCOME_COLOURS``.
CONFLICT_COLOUR = "#8c7ab8"

# How each kind is drawn: fill opacity, outline width (points), drawing order.
_STYLE: dict[str, tuple[float, float, int]] = {
    "reached": (0.0, 0.35, 0),
    "not_assigned": (0.10, 0.5, 1),
    "conflict": (0.22, 0.6, 2),
    "unreachable": (0.30, 0.8, 3),
    "fixed": (0.35, 0.8, 4),
    "stopped": (0.45, 2.5, 6),
}


def _pyplot() -> Any:
    try:
        import matplotlib.pyplot as plt
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(
            "moons_fps.plot needs matplotlib: pip install 'moons-fps[plot]'"
        ) from e
    return plt


def kinds(plan: "Plan") -> list[str]:
    """What each FPU of ``plan`` is drawn as: its outcome, with a target dropped in
    conflict ("conflict") told apart from an FPU that stopped short ("stopped")."""
    return [
        "conflict" if o == "stopped" and (w or "").startswith("conflict") else o
        for o, w in zip(plan.outcomes, plan.why)
    ]


def colour(kind: str) -> str:
    """The colour of a kind of FPU (see :data:`KINDS`)."""
    if kind == "conflict":
        return CONFLICT_COLOUR
    return OUTCOME_COLOURS.get(kind, "#909090")


def plot(what: "Plan | Layout", ax: Any = None, tracks: bool = True, annuli: bool = True) -> Any:
    """Draws a plan (or a bare layout) on a matplotlib axes and returns the axes.

    A plan is drawn as its layout's patrol areas coloured by what became of each FPU
    (thin outlines for those on target, light fills for the others, a thick red ring and
    the FPU's id for one that stopped short), the fibre tracks of the move
    (``Plan.trajectories``), the targets and a legend with the count of each kind; a
    layout as its patrol areas alone.
    """
    from matplotlib.collections import LineCollection, PatchCollection
    from matplotlib.colors import to_rgba
    from matplotlib.lines import Line2D
    from matplotlib.patches import Annulus, Patch

    plt = _pyplot()
    # A figure of its own has room for the legend beside the plane; on an axes the
    # caller gives, the legend goes inside it (a corner of the hexagonal grid is empty).
    outside = ax is None
    if ax is None:
        fig, ax = plt.subplots(figsize=(13, 9.5))
        fig.subplots_adjust(left=0.07, right=0.70, top=0.94, bottom=0.07)
    is_plan = hasattr(what, "outcomes")
    layout = what.layout if is_plan else what
    centres = layout.centres
    lo, hi = layout.reach
    kind = kinds(what) if is_plan else ["not_assigned"] * len(layout)
    counts = {k: kind.count(k) for k in KINDS}
    handles: list[Any] = []
    if annuli:
        width = max(hi - lo, 1e-3)
        for k, (alpha, lw, z) in sorted(_STYLE.items(), key=lambda s: s[1][2]):
            at = [c for c, kk in zip(centres, kind) if kk == k]
            if not at:
                continue
            c = colour(k)
            ax.add_collection(
                PatchCollection(
                    [Annulus((x, y), hi, width) for x, y in at],
                    facecolors=[to_rgba(c, alpha)],
                    edgecolors=[to_rgba(c, 0.9 if k != "reached" else 0.55)],
                    linewidths=lw,
                    zorder=1 + z * 0.1,
                    label=f"_{k}",
                )
            )
    if is_plan:
        for k, meaning in KINDS.items():
            if counts[k]:
                alpha, lw, _ = _STYLE[k]
                c = colour(k)
                handles.append(
                    Patch(
                        facecolor=to_rgba(c, max(alpha, 0.08)),
                        edgecolor=c,
                        linewidth=max(lw, 1.0),
                        label=f"{meaning} ({counts[k]})",
                    )
                )
        if tracks:
            paths = what.trajectories()
            moved = np.any(paths != paths[:, :1, :], axis=(1, 2))
            lines = LineCollection(
                [p for p, m in zip(paths, moved) if m],
                colors=[colour(k) for k, m in zip(kind, moved) if m],
                linewidths=0.6,
                zorder=2,
            )
            ax.add_collection(lines)
            if moved.any():
                handles.append(Line2D([], [], color=colour("reached"), lw=1.2, label="fibre track"))
        t = what.target_positions
        ax.plot(t[:, 0], t[:, 1], "k.", markersize=1.5, zorder=3)
        handles.append(
            Line2D([], [], color="k", marker=".", ls="none", markersize=5, label="target")
        )
        # The failure named where it is: each FPU that stopped short, by id.
        ids = what.ids
        for i, k in enumerate(kind):
            if k == "stopped":
                x, y = centres[i]
                ax.annotate(
                    f"FPU {ids[i]}",
                    (x, y),
                    xytext=(x + hi * 0.8, y + hi * 1.2),
                    color=colour("stopped"),
                    fontsize=9,
                    fontweight="bold",
                    arrowprops={"arrowstyle": "-", "color": colour("stopped"), "lw": 1},
                    bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": colour("stopped")},
                    zorder=5,
                )
        s = what.summary()
        short = counts["stopped"]
        ax.set_title(
            f"{s['planner']}: {s['reached']} of {s['planned']} on target, {s['segments']} segments"
            + (f" — {short} stopped short" if short else "")
        )
    else:
        handles.append(
            Patch(
                facecolor=to_rgba(colour("not_assigned"), 0.10),
                edgecolor=colour("not_assigned"),
                label=f"patrol area ({len(layout)} FPUs)",
            )
        )
        ax.set_title(f"{layout.source}: {len(layout)} FPUs")
    pad = hi
    ax.set_xlim(centres[:, 0].min() - pad, centres[:, 0].max() + pad)
    ax.set_ylim(centres[:, 1].min() - pad, centres[:, 1].max() + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    where = (
        {"loc": "upper left", "bbox_to_anchor": (1.02, 1.0), "borderaxespad": 0.0, "frameon": False}
        if outside
        else {"loc": "upper right", "framealpha": 0.85}
    )
    ax.legend(
        handles=handles, fontsize=9 if outside else 8, title="FPUs" if is_plan else None, **where
    )
    return ax
