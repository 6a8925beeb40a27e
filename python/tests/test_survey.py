"""Survey planning on a Dask LocalCluster."""

import subprocess
import sys

import pandas as pd
import pytest

from moons_fps import survey

pytest.importorskip("distributed")

STABLE = [c for c in survey.COLUMNS
          if c not in ("planning_s", "verification_s", "wall_s", "path_file")]


def _stable(df):
    """The columns that do not depend on timing or output folders, as plain values."""
    return [
        {c: (None if pd.isna(v) else v) for c, v in row.items()}
        for row in df[STABLE].to_dict("records")
    ]


def test_four_generated_fields_on_two_processes_and_a_failing_one(tmp_path, data):
    fields = survey.generated_fields(4, density=1.0, seed=11)
    bad = tmp_path / "broken.txt"
    bad.write_text("this is not a target file\n")
    df = survey.plan_fields(fields + [bad], n_workers=2, paths=tmp_path / "paths")
    assert isinstance(df, pd.DataFrame) and list(df.columns) == survey.COLUMNS
    assert df["field"].tolist() == [f.label for f in fields] + ["broken"]
    ok = df.iloc[:4]
    assert ok["error"].isna().all() and ok["verified"].all()
    assert (ok["reached"] > 0).all() and (ok["reached"] <= ok["planned"]).all()
    assert all((tmp_path / "paths" / f"{f.label}.paths.json").is_file() for f in fields)
    failed = df.iloc[4]
    assert failed["error"].startswith("TargetError: ") and "broken.txt" in failed["error"]
    peaks = df.attrs["worker_peak_rss_mb"]
    assert len(peaks) == 2 and all(v > 0 for v in peaks.values())
    one = survey.plan_fields(fields, n_workers=1)
    assert _stable(one) == _stable(ok), "the same rows whatever the number of workers"


def test_command_line(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "moons_fps.survey", "--generated", "2", "--density", "1",
         "--workers", "1", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=600,
    )
    assert r.returncode == 0, r.stderr
    df = pd.read_csv(tmp_path / "survey.csv")
    assert len(df) == 2 and df["verified"].all()
    assert "2 fields, 0 failed" in r.stdout


def test_fields_named_twice(tmp_path):
    with pytest.raises(ValueError, match="named twice"):
        survey.plan_fields([survey.GeneratedField(seed=1)] * 2)


def test_a_folder_is_its_files_in_name_order(tmp_path):
    from moons_fps.survey.fields import field_specs

    for name in ("b.txt", "a.txt", ".hidden", "c.json"):
        (tmp_path / name).write_text("x\n")
    (tmp_path / "sub").mkdir()
    assert [s["field"] for s in field_specs(tmp_path)] == ["a", "b", "c"]
    empty = tmp_path / "sub"
    with pytest.raises(FileNotFoundError, match="no target files"):
        field_specs(empty)
    with pytest.raises(TypeError, match="GeneratedField"):
        field_specs([42])


def test_a_client_of_the_caller_is_used_and_left_open():
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        df = survey.plan_fields([survey.GeneratedField(density=1.0, seed=5)], client=client)
        assert df["verified"].tolist() == [True]
        assert client.status == "running", "the caller's client stays open"
