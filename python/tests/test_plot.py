"""The matplotlib picture of a plan: a legend that names every outcome drawn (with the
one failure, an FPU that stopped short, apart from the targets dropped in conflict), and
patrol areas that stay apart rather than blur into one mass."""

import pytest

import moons_fps as fps
from moons_fps.plot import KINDS, colour, kinds

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")


def legend_texts(ax):
    legend = ax.get_legend()
    assert legend is not None, "the picture has no legend"
    return [t.get_text() for t in legend.get_texts()]


def test_plot_plan_and_layout(small, tmp_path):
    p = fps.plan(fps.Targets.stare(small, density=20.0, seed=2))
    ax = fps.plot(p)
    assert "on target" in ax.get_title()
    kinds_drawn = set(kinds(p))
    # One collection of patrol areas per kind of FPU drawn, and the fibre tracks.
    assert len(ax.collections) == len(kinds_drawn) + 1
    texts = legend_texts(ax)
    for k in kinds_drawn:
        n = kinds(p).count(k)
        assert f"{KINDS[k]} ({n})" in texts, (k, texts)
    assert "fibre track" in texts and "target" in texts
    out = tmp_path / "plan.png"
    ax.figure.savefig(out)
    assert out.stat().st_size > 1000
    ax2 = fps.plot(small)
    assert "19 FPUs" in ax2.get_title()
    assert legend_texts(ax2) == ["patrol area (19 FPUs)"]
    matplotlib.pyplot.close("all")


class OneStoppedShort:
    """A plan as `fps.plot` reads it, with one FPU on target made to have stopped short:
    the failure drawn whatever the planner of the day brings."""

    def __init__(self, plan):
        self._plan = plan
        self.short = plan.outcomes.index("reached")

    def __getattr__(self, name):
        return getattr(self._plan, name)

    @property
    def outcomes(self):
        o = list(self._plan.outcomes)
        o[self.short] = "stopped"
        return o

    @property
    def why(self):
        w = list(self._plan.why)
        w[self.short] = "stopped short: no collision-free way to the target found"
        return w


def rgb(c):
    return tuple(round(x, 3) for x in matplotlib.colors.to_rgb(c))


def test_stopped_short_is_told_apart_from_conflict(field_1_plan):
    """On the real field the plan drops targets in conflict (outcome "stopped", like an
    FPU that stops short); the picture gives each its own colour and legend entry, draws
    the failure on top with a thick ring and names it, and outlines the patrol areas of
    the FPUs on target without filling them."""
    p = OneStoppedShort(field_1_plan)
    k = kinds(p)
    assert "conflict" in k, "the field drops targets in conflict"
    assert k.count("stopped") >= 1
    assert colour("stopped") != colour("conflict")
    ax = fps.plot(p)
    texts = legend_texts(ax)
    for kind in ("stopped", "conflict", "reached"):
        assert f"{KINDS[kind]} ({k.count(kind)})" in texts, texts
    areas = {rgb(c.get_edgecolor()[0]): c for c in ax.collections[:-1]}
    assert len(areas) == len(set(k)), "a colour of its own for each kind"
    reached, short = areas[rgb(colour("reached"))], areas[rgb(colour("stopped"))]
    assert reached.get_facecolor()[0][3] == 0.0, "areas on target are outlines, not fills"
    assert reached.get_linewidths()[0] < 0.5, "thin outlines"
    assert short.get_linewidths()[0] > 2 * reached.get_linewidths()[0]
    assert short.get_zorder() > max(c.get_zorder() for c in areas.values() if c is not short)
    ids = [str(i) for i, kk in zip(p.ids, k) if kk == "stopped"]
    names = [t.get_text() for t in ax.texts]
    assert all(f"FPU {i}" in names for i in ids), (ids, names)
    assert "stopped short" in ax.get_title()
    matplotlib.pyplot.close("all")
