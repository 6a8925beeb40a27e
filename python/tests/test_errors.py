"""Bad input from Python: named errors of the hierarchy, never a panic."""

import numpy as np
import pytest

import moons_fps as fps


def test_hierarchy():
    for e in (fps.LayoutError, fps.TargetError, fps.PathFileError, fps.PlanRejected,
              fps.ObservationError, fps.ScenarioError, fps.InternalError):
        assert issubclass(e, fps.FpsError)
    assert issubclass(fps.DriverError, fps.ObservationError)


def test_missing_layout_file(tmp_path):
    with pytest.raises(fps.LayoutError, match="nope.cfg"):
        fps.Layout.read(str(tmp_path / "nope.cfg"))


def test_malformed_layout_names_file_and_line(data, tmp_path):
    lines = (data / "layout" / "mpmcfgINSfps_2016_07_25.cfg").read_text().splitlines()
    k = next(i for i, l in enumerate(lines) if "RFOCAL" in l and l.startswith("INS.POS"))
    key = lines[k].split()[0]
    lines[k] = f'{key} "not a number";'
    bad = tmp_path / "bad.cfg"
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(fps.LayoutError) as e:
        fps.Layout.read(str(bad))
    assert e.value.file.endswith("bad.cfg") and e.value.line == k + 1
    assert f"{bad}:{k + 1}" in str(e.value)


def test_malformed_target_line(paf_layout, data, tmp_path):
    lines = (data / "fields" / "field_1.txt").read_text().splitlines()
    k = len(lines) // 2
    lines[k] = "66.8 229.1 banana 214.4 1 0 1"
    bad = tmp_path / "field.txt"
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(fps.TargetError) as e:
        fps.Targets.read(str(bad), paf_layout)
    assert e.value.line == k + 1 and str(e.value).startswith(f"{bad}:{k + 1}:")


def test_targets_for_another_layout(field_1, tmp_path):
    p = tmp_path / "f.json"
    field_1.write(str(p))
    with pytest.raises(fps.TargetError, match="layout"):
        fps.Targets.read(str(p), fps.Layout.generated())


def test_bad_path_files(tmp_path):
    with pytest.raises(fps.PathFileError, match="cannot read"):
        fps.PathFile.read(str(tmp_path / "none.json"))
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "moons-fps-paths", "version": 99}')
    with pytest.raises(fps.PathFileError, match="bad.json"):
        fps.PathFile.read(str(bad))


def test_unknown_fpu_and_bad_arrays(small):
    with pytest.raises(fps.LayoutError, match="FPU 99999"):
        small.neighbours(99999)
    with pytest.raises(fps.LayoutError, match="FPU 99999"):
        small.forward(np.zeros(1), np.zeros(1), fpus=np.array([99999], dtype=np.uint32))
    with pytest.raises(ValueError, match="alpha: 3 values for 19 FPUs"):
        small.forward(np.zeros(3), np.zeros(19))
    with pytest.raises(ValueError, match="parity"):
        small.inverse(np.zeros(19), np.zeros(19), parity="X")
    with pytest.raises(ValueError, match="travel ranges"):
        small.within("loose")
    with pytest.raises(fps.LayoutError, match="give 1..=19"):
        small.central(20)


def test_bad_generation(small):
    with pytest.raises(ValueError, match="density"):
        fps.Targets.stare(small, density=-1.0)
    with pytest.raises(ValueError, match="separation"):
        fps.Targets.xswitch(small, separation=float("nan"))


def test_nothing_to_plan(small, tmp_path):
    empty = fps.Targets.from_json(
        '{"format": "moons-fps-targets", "version": 1, "layout": "%s", "targets": []}'
        % small.source,
        small,
    )
    with pytest.raises(fps.TargetError, match="nothing to observe"):
        fps.plan(empty)
