"""Shared fixtures: the real MOONS data beside the repository (``../shared/data/moons``
from the repository root, as the Rust tests read it) and a planned real field."""

from __future__ import annotations

from pathlib import Path

import pytest

import moons_fps as fps

REPO = Path(__file__).resolve().parents[2]
DATA = REPO.parent / "shared" / "data" / "moons"
SCENARIOS = REPO / "harness" / "scenarios"


@pytest.fixture(scope="session")
def data() -> Path:
    assert DATA.is_dir(), f"the MOONS data is expected in {DATA}"
    return DATA


@pytest.fixture(scope="session")
def paf_layout(data: Path) -> fps.Layout:
    return fps.Layout.read(str(data / "layout" / "mpmcfgINSfps_2016_07_25.cfg"))


@pytest.fixture(scope="session")
def field_1(data: Path, paf_layout: fps.Layout) -> fps.Targets:
    return fps.Targets.read(str(data / "fields" / "field_1.txt"), paf_layout)


@pytest.fixture(scope="session")
def field_1_plan(field_1: fps.Targets) -> fps.Plan:
    return fps.plan(field_1, planner="scrooge", seed=1)


@pytest.fixture(scope="session")
def small() -> fps.Layout:
    """The 19 central FPUs of the generated grid: quick to plan and simulate."""
    return fps.Layout.generated().central(19)
