"""Planning a real field, verification, path files, options, rejected moves."""

import json

import numpy as np
import pytest

import moons_fps as fps


def test_real_field_plan_is_verified(field_1_plan):
    p = field_1_plan
    s = p.summary()
    assert (s["reached"], s["planned"], s["targets"]) == (979, 980, 1006)
    assert (s["conflicts"], s["beyond_reach"]) == (18, 8)
    assert s["verified"] and p.verify().ok
    # A dict that prints as a sentence (the README's `print(plan.summary())`).
    assert isinstance(s, dict)
    assert str(s).startswith(
        "scrooge: 979 of 980 planned FPUs on target (1006 targets: 18 dropped in conflict, 8 beyond reach); 233 segments, verified"
    ), str(s)
    n, k = len(p.ids), p.segments
    assert p.waveforms.shape == (n, k, 2) and p.waveforms.dtype == np.int32
    assert p.trajectories().shape == (n, k + 1, 2)
    assert np.array_equal(p.start_steps + p.waveforms.sum(axis=1), p.end_steps)
    why = dict(zip(p.ids.tolist(), p.why))
    assert any(w and w.startswith("conflict with FPU") for w in why.values())


def test_path_file_round_trip_and_verify(field_1_plan, paf_layout, tmp_path):
    out = tmp_path / "paths.json"
    field_1_plan.write(str(out))
    f = fps.PathFile.read(str(out))
    assert len(f) == 1051 and f.segments == field_1_plan.segments
    assert np.array_equal(f.waveforms, field_1_plan.waveforms)
    assert f.outcomes == field_1_plan.outcomes
    v = f.verify()  # the layout the file names
    assert v.ok and v.segments == f.segments
    assert f.verify(paf_layout).ok


def test_tampered_path_file_is_rejected_naming_fpu_and_segment(field_1_plan, tmp_path):
    doc = json.loads(field_1_plan.path_file().to_json())
    victim = next(f for f in doc["fpus"] if f["outcome"] == "reached")
    victim["segments"][40] = [9000, 0]
    f = fps.PathFile.from_json(json.dumps(doc))
    v = f.verify()
    assert not v.ok
    assert any(r["fpu"] == victim["fpu"] and r["segment"] == 40 for r in v.rule_violations)
    with pytest.raises(fps.PlanRejected, match=f"FPU {victim['fpu']} segment 40") as e:
        v.raise_for_failure()
    assert not e.value.verification.ok


def test_dnf_with_options(small):
    t = fps.Targets.stare(small, density=20.0, seed=2)
    p = fps.plan(t, planner="dnf", options={"tiptoe_segments": 10, "max_segments": 200})
    assert p.planner == "dnf" and p.verify().ok and p.segments <= 200
    q = fps.plan(t, planner="scrooge", seed=5, options={"markov": None, "rounds": 2})
    assert q.verify().ok and q.reached > 0


def test_plans_are_deterministic(small):
    t = fps.Targets.stare(small, density=20.0, seed=2)
    a, b = fps.plan(t, seed=9), fps.plan(t, seed=9)
    assert np.array_equal(a.waveforms, b.waveforms) and a.outcomes == b.outcomes


def test_bad_planner_options(small):
    t = fps.Targets.stare(small, density=20.0, seed=2)
    with pytest.raises(ValueError, match="unknown planner `kaiju`"):
        fps.plan(t, planner="kaiju")
    with pytest.raises(TypeError, match='no option "lambda"'):
        fps.plan(t, options={"lambda": 1.0})
    with pytest.raises(ValueError, match="max_segments 999"):
        fps.plan(t, options={"max_segments": 999})
    with pytest.raises(TypeError, match="planner option rounds"):
        fps.plan(t, options={"rounds": "many"})


def test_svg_pictures(small):
    p = fps.plan(fps.Targets.stare(small, density=20.0, seed=2))
    assert p.svg().startswith("<svg") or "<svg" in p.svg()[:200]
    assert "fibre track" in p.svg("paths")
    with pytest.raises(ValueError, match="svg kind"):
        p.svg("3d")


def test_planning_releases_the_gil(field_1):
    """Another Python thread keeps running while a field is planned and verified."""
    import threading

    done = []
    t = threading.Thread(target=lambda: done.append(fps.plan(field_1).verify().ok))
    ticks = 0
    t.start()
    while t.is_alive():
        ticks += 1
        t.join(timeout=0.001)
    assert done == [True]
    assert ticks > 200, f"the main thread ran only {ticks} times while planning"
