"""Layout facts, neighbours and kinematics against the Rust results."""

import numpy as np
import pytest

import moons_fps as fps


def test_generated_grid_facts():
    g = fps.Layout.generated()
    assert len(g) == 1062
    assert g.source == fps.GENERATED_LAYOUT
    ids = g.ids
    assert ids.dtype == np.uint32 and len(np.unique(ids)) == 1062
    assert np.all(np.diff(ids.astype(np.int64)) > 0), "ids in layout order, ascending"
    assert g.centres.shape == (1062, 2)
    assert g.alpha_limits.shape == (1062, 2) and g.beta_limits.shape == (1062, 2)
    lo, hi = g.reach
    assert 0 < lo < hi


def test_driver_ranges_are_inside_the_mechanical_limits(paf_layout):
    mech = paf_layout.within("mechanical")
    assert len(mech) == len(paf_layout) == 1051
    d, m = paf_layout.alpha_limits, mech.alpha_limits
    assert np.all(d[:, 0] >= m[:, 0]) and np.all(d[:, 1] <= m[:, 1])
    assert np.all(d[:, 1] <= 159.0 + 1e-9), "driver default alpha safe range ends at 159°"
    assert "INS.POS" not in "".join(paf_layout.params)  # keys without their prefix
    assert paf_layout.params, "the PAF positioner parameters are there"


def test_neighbours_are_symmetric_and_pairs_match(small):
    pairs = {tuple(sorted(p)) for p in small.neighbour_pairs().tolist()}
    assert pairs, "a 19-FPU patch has neighbours"
    for i in small.ids:
        for j in small.neighbours(int(i)):
            assert int(i) in small.neighbours(int(j)).tolist()
            assert tuple(sorted((int(i), int(j)))) in pairs


def test_central_is_the_nearest_fpus():
    g = fps.Layout.generated()
    c = g.central(7)
    r_all = np.sort(np.hypot(*g.centres.T))
    r7 = np.hypot(*c.centres.T)
    assert len(c) == 7 and np.isclose(r7.max(), r_all[6])


def test_forward_inverse_round_trip(small):
    rng = np.random.default_rng(7)
    n = len(small)
    a_lo, a_hi = small.alpha_limits.T
    b_lo, b_hi = small.beta_limits.T
    for parity, (b0, b1) in (("R", (5.0, b_hi - 1)), ("L", (b_lo + 1, -5.0))):
        alpha = rng.uniform(a_lo + 1, a_hi - 1)
        beta = rng.uniform(np.broadcast_to(b0, n), np.broadcast_to(b1, n))
        xy = small.forward(alpha, beta)
        back = small.inverse(xy[:, 0], xy[:, 1], parity=parity)
        assert np.allclose(small.forward(back[:, 0], back[:, 1]), xy, atol=1e-9)
        assert np.allclose(back, np.column_stack([alpha, beta]), atol=1e-6)


def test_inverse_is_nan_beyond_reach(small):
    far = np.full(len(small), 1e4)
    assert np.isnan(small.inverse(far, far)).all()


def test_kinematics_agree_with_the_planned_end_positions(field_1_plan, paf_layout):
    """The Rust planner put every reached fibre on its target: our forward kinematics of
    its end step counts must land there within the layout's tolerance."""
    p = field_1_plan
    reached = np.array(p.outcomes) == "reached"
    ends = paf_layout.fibres_at(p.end_steps)
    err_um = 1000 * np.hypot(*(ends - p.target_positions)[reached].T)
    tol = paf_layout.params["TOLER"]
    assert reached.sum() == 979
    assert err_um.max() <= tol


def test_steps_degrees_round_trip():
    steps = np.array([[0, 0], [1000, -2000], [12345, 6789]], dtype=np.int32)
    assert (fps.degrees_to_steps(fps.steps_to_degrees(steps)) == steps).all()
    with pytest.raises(ValueError, match="NaN"):
        fps.degrees_to_steps(np.array([[np.nan, 0.0]]))
