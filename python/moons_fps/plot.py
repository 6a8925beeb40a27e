"""Pictures of a plan with matplotlib (the optional ``plot`` extra).

The focal plane (every FPU's patrol annulus, coloured by its outcome) with the targets and
every fibre's track over the move, so that a notebook user sees a plan at a glance.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from ._native import Layout, Plan

from ._native import OUTCOME_COLOURS


def _pyplot() -> Any:
    try:
        import matplotlib.pyplot as plt
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(
            "moons_fps.plot needs matplotlib: pip install 'moons-fps[plot]'"
        ) from e
    return plt


def plot(what: "Plan | Layout", ax: Any = None, tracks: bool = True, annuli: bool = True) -> Any:
    """Draws a plan (or a bare layout) on a matplotlib axes and returns the axes.

    A plan is drawn as its layout's patrol annuli coloured by outcome, the fibre tracks
    of the move (``Plan.trajectories``) and the targets; a layout as its annuli alone.
    """
    from matplotlib.collections import LineCollection, PatchCollection
    from matplotlib.patches import Annulus

    plt = _pyplot()
    if ax is None:
        _, ax = plt.subplots(figsize=(9, 9))
    layout = what.layout if hasattr(what, "outcomes") else what
    centres = layout.centres
    lo, hi = layout.reach
    outcomes = list(what.outcomes) if hasattr(what, "outcomes") else ["not_assigned"] * len(layout)
    if annuli:
        width = max(hi - lo, 1e-3)
        patches = [Annulus((x, y), hi, width) for x, y in centres]
        colours = [OUTCOME_COLOURS.get(o, "#9a9a9a") for o in outcomes]
        ax.add_collection(
            PatchCollection(patches, facecolors=colours, edgecolors="none", alpha=0.25)
        )
    if hasattr(what, "outcomes"):
        if tracks:
            paths = what.trajectories()
            moved = np.any(paths != paths[:, :1, :], axis=(1, 2))
            lines = LineCollection(
                [p for p, m in zip(paths, moved) if m],
                colors=[OUTCOME_COLOURS.get(o, "#9a9a9a") for o, m in zip(outcomes, moved) if m],
                linewidths=0.6,
            )
            ax.add_collection(lines)
        t = what.target_positions
        ax.plot(t[:, 0], t[:, 1], "k.", markersize=1.5, label="targets")
        s = what.summary()
        ax.set_title(
            f"{s['planner']}: {s['reached']} of {s['planned']} on target, {s['segments']} segments"
        )
    else:
        ax.set_title(f"{layout.source}: {len(layout)} FPUs")
    pad = hi
    ax.set_xlim(centres[:, 0].min() - pad, centres[:, 0].max() + pad)
    ax.set_ylim(centres[:, 1].min() - pad, centres[:, 1].max() + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    return ax
