"""Every target format we read, generation, JSON round trip, the conflict check."""

import numpy as np

import moons_fps as fps


def test_seven_column_field(field_1, paf_layout):
    assert len(field_1) == 1006
    assert field_1.positions.shape == (1006, 2)
    assert set(field_1.parities) <= {"L", "R"}
    assert set(field_1.fpus.tolist()) <= set(paf_layout.ids.tolist())


def test_six_and_five_column_test_cases(data):
    cases = data / "testcases"
    l19 = fps.Layout.read(str(cases / "config_19fp_cases.cfg"))
    six = fps.Targets.read(str(cases / "targets_19fp_case_0.txt"), l19)
    seven = fps.Targets.read(str(cases / "targets_19fp_case_0_full.txt"), l19)
    assert len(six) == len(seven) > 0
    assert np.allclose(six.positions, seven.positions, atol=1e-3)
    assert six.parities == seven.parities
    l2 = fps.Layout.read(str(cases / "config_2fp_cases.cfg"))
    five = fps.Targets.read(str(cases / "targets_2fp_case_1.txt"), l2)
    assert five.fpus.tolist() == [14, 15] and five.parities == ["R", "R"]


def test_json_round_trip(field_1, paf_layout, tmp_path):
    p = tmp_path / "f1.json"
    field_1.write(str(p))
    back = fps.Targets.read(str(p), paf_layout)
    assert (back.fpus == field_1.fpus).all()
    assert np.array_equal(back.positions, field_1.positions)
    assert back.parities == field_1.parities
    assert back.to_json() == field_1.to_json()


def test_generation_is_seeded(small):
    a = fps.Targets.stare(small, density=20.0, seed=3)
    b = fps.Targets.stare(small, density=20.0, seed=3)
    c = fps.Targets.stare(small, density=20.0, seed=4)
    assert a.to_json() == b.to_json() != c.to_json()
    assert all(p is None for p in a.parities), "STARE leaves parity free"
    x = fps.Targets.xswitch(fps.Layout.generated(), density=2.0, separation=10.0, seed=1)
    pairs = x.pairs
    kept = pairs[pairs >= 0]
    assert len(kept) > 0 and all(np.count_nonzero(pairs == k) == 2 for k in np.unique(kept))


def test_conflict_check_verdicts(field_1):
    c = field_1.check()
    assert (c.clear, c.in_conflict, c.unreachable) == (979, 19, 8)
    verdicts = c.verdicts
    assert len(verdicts) == len(c.ids) == 1051
    assert verdicts.count("unassigned") == 1051 - 1006
    i = verdicts.index("conflict")
    v = c.verdict(int(c.ids[i]))
    assert v["verdict"] == "conflict" and v["with"], "a conflict names the neighbours"
    assert all(w in set(c.pairs.ravel().tolist()) for w in v["with"])
    clear = np.array(verdicts) == "clear"
    assert np.all(c.clearance[clear] > 0) and np.isnan(c.clearance[~clear]).all()
    assert not np.isnan(c.angles[clear]).any()
