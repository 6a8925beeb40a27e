"""A night run as ``fps night`` runs it (``night()``, its table as a DataFrame) and the
gearbox calibration tables of the status database it kept (``calibration_tables()``)."""

import hashlib
import json
import sys

import numpy as np
import pytest

import moons_fps as fps

# One block on the 61 central FPUs with the MOONS error model; the gearbox tables are
# measured at the night's start and stored in its database.
NIGHT = """
seed = 5
fpus = 61
corrections = 1
tables = "measure"

[[block]]
name = "one"
density = 8.0
field = 1
"""


@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    """The night, its folder (night.toml, report/, db/)."""
    d = tmp_path_factory.mktemp("night")
    (d / "night.toml").write_text(NIGHT)
    with pytest.warns(UserWarning, match="a new one is made"):
        n = fps.night(d / "night.toml", report=d / "report", db=d / "db")
    return n, d


def test_a_night_of_one_block_with_measured_tables(measured):
    n, d = measured
    df = n.blocks()
    assert len(df) == 1
    row = df.iloc[0]
    assert row["name"] == "one" and row["kind"] == "targets" and not row["stayed"]
    assert 0 < row["reached"] <= row["planned"]
    assert row["blind_rms_um"] < 20.0, str(n)
    assert row["corrected_rms_um"] < row["blind_rms_um"]
    assert row["contacts"] == 0
    assert row["exposures"] == 1
    assert row["failed"] is None and n.failure is None
    assert list(df.columns[:3]) == ["name", "kind", "stayed"]
    s = n.summary
    assert s["blocks"] == 1 and s["failed"] == 0
    assert s["fpus"] == 61 and s["back_at_datum"] == 61 and s["contacts"] == 0
    assert s["tables"]["measured"] and s["tables"]["fpus"] == 61
    text = str(n)
    assert text.startswith("night of 1 blocks (")
    assert "calibration tables: 61 FPUs measured" in text
    assert "night: 1 blocks (0 failed), 61 of 61 FPUs home" in text
    written = json.loads((d / "report" / "night.json").read_text())
    assert n.report_path == str(d / "report" / "night.json")
    assert written["blocks"][0]["name"] == "one"
    assert n.to_dict()["blocks"][0]["planned"] == row["planned"]
    assert "1 blocks (0 failed)" in repr(n)


def test_blocks_without_pandas_says_to_install_it(measured, monkeypatch):
    n, _ = measured
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError, match="install pandas"):
        n.blocks()


def test_the_nights_database_holds_61_calibration_tables(measured):
    _, d = measured
    data = d / "db" / "data.mdb"
    before = hashlib.sha256(data.read_bytes()).hexdigest()
    tables = fps.calibration_tables(d / "db")
    assert hashlib.sha256(data.read_bytes()).hexdigest() == before, "only read"
    assert len(tables) == 61
    for serial, t in tables.items():
        assert isinstance(t, fps.CalibrationTable) and t.serial == serial
        assert t.version >= 1 and t.format.startswith("moons-fps-gearbox-table/")
        for knots, error in [
            (t.alpha_knots_deg, t.alpha_error_deg),
            (t.beta_knots_deg, t.beta_error_deg),
        ]:
            assert knots.dtype == np.float64 and error.dtype == np.float64
            assert knots.ndim == 1 and knots.shape == error.shape and len(knots) >= 2
            assert np.all(np.diff(knots) > 0) and np.all(np.isfinite(error))
        assert all(r >= 0 for r in t.residual_rms_deg) and min(t.samples) > 0
        assert t.stored_at.year >= 2024
        assert serial in repr(t) and "residual rms" in repr(t)


def test_a_missing_database_raises_and_none_is_made(tmp_path):
    missing = tmp_path / "no-such-db"
    with pytest.raises(FileNotFoundError, match="no-such-db"):
        fps.calibration_tables(missing)
    assert not missing.exists()
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(FileNotFoundError, match="no data.mdb"):
        fps.calibration_tables(str(empty))
    assert list(empty.iterdir()) == []
    plain = tmp_path / "plain"
    plain.write_text("x")
    with pytest.raises(NotADirectoryError, match="not a directory"):
        fps.calibration_tables(plain)


@pytest.mark.parametrize(
    "text, words",
    [
        ('tables = "sometimes"\n[[block]]\ndensity = 2.0\n', ["`tables`", "sometimes"]),
        (
            "[[block]]\ndensity = 2.0\n\n[[block]]\ndensity = 2.0\nexposures = 0\n",
            ["block 2", "`exposures`"],
        ),
        ("[[block]]\ndensity = 2.0\ncolour = 3\n", ["colour"]),
    ],
)
def test_a_bad_night_file_raises_value_error_naming_the_key(tmp_path, text, words):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ValueError) as e:
        fps.night(f)
    for w in words:
        assert w in str(e.value)
    assert "bad.toml" in str(e.value)


def test_a_missing_night_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="absent.toml"):
        fps.night(tmp_path / "absent.toml")
