"""The matplotlib picture of a plan."""

import pytest

import moons_fps as fps

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")


def test_plot_plan_and_layout(small, tmp_path):
    p = fps.plan(fps.Targets.stare(small, density=20.0, seed=2))
    ax = fps.plot(p)
    assert "on target" in ax.get_title()
    assert len(ax.collections) == 2, "annuli and fibre tracks"
    out = tmp_path / "plan.png"
    ax.figure.savefig(out)
    assert out.stat().st_size > 1000
    ax2 = fps.plot(small)
    assert "19 FPUs" in ax2.get_title()
