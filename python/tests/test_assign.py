"""moons_fps.assign: catalogues from pandas, astropy and files assigned as ``fps assign``
does; the plan of the result verifies; bad input named by row and column; the survey of
a catalogue over overlapping fields observes no object more often than it asks."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import moons_fps as fps
from moons_fps import survey

REPO = Path(__file__).resolve().parents[2]
ARCSEC_PER_RAD = 180 * 3600 / math.pi
CENTRE = (150.0, 2.0)


@pytest.fixture(scope="module")
def grid() -> fps.Layout:
    """The 37 central FPUs of the generated grid."""
    return fps.Layout.generated().central(37)


def _pitch(layout: fps.Layout) -> np.ndarray:
    """A vector between two neighbouring FPU centres (mm)."""
    c = layout.centres
    i = int(np.argmin(np.hypot(*c.T)))
    d = c - c[i]
    r = np.hypot(*d.T)
    r[i] = np.inf
    return d[int(np.argmin(r))]


def _plate_catalogue(layout: fps.Layout, extra: int = 12, seed: int = 3) -> pd.DataFrame:
    """One object per FPU at mid reach, all in the same direction from their FPU (so
    that every one of them can be taken at once), priority 1; then ``extra`` objects
    at random near the middle, priority 2; two sky positions."""
    lo, hi = layout.reach
    r = 0.5 * (lo + hi)
    c = layout.centres
    xy = c + r * np.array([math.cos(0.7), math.sin(0.7)])
    rng = np.random.default_rng(seed)
    more = rng.uniform(-40, 40, size=(extra, 2))
    sky = np.array([[5.0, -60.0], [-55.0, 10.0]])
    allxy = np.vstack([xy, more, sky])
    n = len(allxy)
    return pd.DataFrame(
        {
            "ID": [f"o{k}" for k in range(len(xy))]
            + [f"e{k}" for k in range(extra)]
            + ["s0", "s1"],
            "x_mm": allxy[:, 0],
            "y_mm": allxy[:, 1],
            "priority": [1] * len(xy) + [2] * extra + [1, 1],
            "kind": ["science"] * (n - 2) + ["sky", "sky"],
            "magnitude": rng.uniform(15, 20, size=n),
        }
    )


def _to_sky(xy: np.ndarray, ra0: float, dec0: float, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Plate (mm, PA 0: north +y, east −x) to RA/Dec (deg): the inverse gnomonic
    projection about (ra0, dec0)."""
    xi = -xy[:, 0] * scale / ARCSEC_PER_RAD
    eta = xy[:, 1] * scale / ARCSEC_PER_RAD
    a0, d0 = math.radians(ra0), math.radians(dec0)
    rho = np.hypot(xi, eta)
    c = np.arctan(rho)
    with np.errstate(invalid="ignore", divide="ignore"):
        dec = np.arcsin(np.cos(c) * math.sin(d0) + np.where(rho > 0, eta * np.sin(c) * math.cos(d0) / rho, 0))
    ra = a0 + np.arctan2(xi * np.sin(c), rho * math.cos(d0) * np.cos(c) - eta * math.sin(d0) * np.sin(c))
    return np.degrees(ra), np.degrees(dec)


def test_a_dataframe_in_stare_and_its_plan_verifies(grid):
    df = _plate_catalogue(grid)
    a = fps.assign(df, grid, seed=1, rounds=1, sky=2)
    assert isinstance(a, fps.Assignment) and a.mode == "stare"
    assert isinstance(a.targets, fps.Targets) and len(a.targets) == len(a) > 30
    assert a.report.startswith(f"DataFrame: {len(df)} objects read; {len(a)} targets for 37 FPUs (STARE)")
    assert "priority  offered" in a.report and str(a) == a.report
    assert repr(a).startswith("Assignment(STARE: 51 objects,")
    rows = a.by_priority()
    assert rows["priority"].tolist() == [1, 2]
    assert rows["offered"].tolist() == [37, 12]
    assert (rows["on_target"] <= rows["reachable"]).all()
    # Most objects at mid reach of their own FPU are on target (all of them are when
    # alone: test_sky_coordinates_need_the_field_centre).
    assert rows["on_target"].iloc[0] >= 30
    t = a.assignment
    assert list(t.columns) == ["object", "fpu", "role", "kind", "priority", "pair",
                               "on_target", "x_mm", "y_mm"]
    assert t["fpu"].is_unique and set(t["fpu"]) <= set(grid.ids.tolist())
    assert set(t["role"]) <= {"science", "sky", "parked"}
    sci = t[t["role"] == "science"]
    assert set(sci["object"]) <= set(df["ID"])
    assert (sci["priority"] == sci["object"].map(df.set_index("ID")["priority"])).all()
    assert (t["pair"] == -1).all()
    assert set(a.observed) == set(sci.loc[sci["on_target"], "object"])
    s = a.summary
    assert s["planned"] and s["sky_asked"] == 2 and s["objects"] == len(df)
    plan = fps.plan(a.targets)
    assert plan.verify().ok
    assert plan.reached == s["on_science"] + s["on_sky"] + s["parked"]
    # Deterministic for a seed.
    again = fps.assign(df, grid, seed=1, rounds=1, sky=2)
    assert again.targets.to_json() == a.targets.to_json()


def test_an_astropy_table_gives_the_same_assignment(grid):
    table = pytest.importorskip("astropy.table")
    df = _plate_catalogue(grid)
    t = table.Table.from_pandas(df)
    a = fps.assign(t, grid, seed=2, plan=False)
    b = fps.assign(df, grid, seed=2, plan=False)
    assert a.report.startswith("astropy Table: ")
    assert a.targets.to_json() == b.targets.to_json()
    pd.testing.assert_frame_equal(a.assignment, b.assignment)
    assert "not planned" in repr(a)
    assert a.by_priority()["on_target"].isna().all()
    # A masked priority is named like a NaN.
    m = table.Table(t, masked=True)
    m["priority"].mask[4] = True
    with pytest.raises(ValueError, match=r"astropy Table: row 4: column `priority`"):
        fps.assign(m, grid, plan=False)


def test_xswitch_pairs(grid):
    df = _plate_catalogue(grid, extra=0)
    a = fps.assign(df, grid, mode="xswitch", offset=(10.0, 45.0), rounds=1)
    assert a.mode == "xswitch" and "XSWITCH, nod 10″ at 45°" in a.report
    t = a.assignment
    pairs = t[t["role"].isin(["object", "nod"])]
    assert len(pairs) > 0 and (pairs["pair"] >= 1).all()
    for _, g in pairs.groupby("pair"):
        assert sorted(g["role"]) == ["nod", "object"] and g["object"].nunique() == 1
    s = a.summary
    assert s["pairs_assigned"] == pairs["pair"].nunique() and s["pairs_complete"] > 0
    # The nod is 10″ from the object.
    for _, g in pairs.groupby("pair"):
        p = g.set_index("role")
        d = math.hypot(p.at["nod", "x_mm"] - p.at["object", "x_mm"],
                       p.at["nod", "y_mm"] - p.at["object", "y_mm"])
        assert d * fps.DEFAULT_PLATE_SCALE == pytest.approx(10.0, rel=1e-6)
    plan = fps.plan(a.targets)
    assert plan.verify().ok
    both, total = plan.pairs
    assert both == s["pairs_complete"] and total == s["pairs_assigned"]
    # Observed: both fibres on target.
    done = pairs.groupby("object")["on_target"].all()
    assert set(a.observed) == set(done[done].index)
    # A number is an offset towards north.
    north = fps.assign(df, grid, mode="XSWITCH", offset=10, plan=False)
    assert "nod 10″ at 0°" in north.report


def test_sky_coordinates_need_the_field_centre(grid):
    df = _plate_catalogue(grid, extra=0)
    ra, dec = _to_sky(df[["x_mm", "y_mm"]].to_numpy(), *CENTRE, fps.DEFAULT_PLATE_SCALE)
    sky = pd.DataFrame({"id": df["ID"], "ra_deg": ra, "dec_deg": dec,
                        "priority": df["priority"], "kind": df["kind"]})
    a = fps.assign(sky, grid, field=CENTRE, rounds=1)
    b = fps.assign(df, grid, rounds=1)
    # The same ties, the positions as projected (to the rounding of the round trip).
    assert a.targets.fpus.tolist() == b.targets.fpus.tolist()
    assert np.allclose(a.targets.positions, b.targets.positions, atol=1e-9)
    assert a.by_priority()["on_target"].tolist() == [37]
    with pytest.raises(ValueError, match=r"DataFrame: the catalogue gives sky positions \(ra_deg, dec_deg\): give the field centre"):
        fps.assign(sky, grid, plan=False)


def test_bad_input_is_named_by_row_and_column(grid, tmp_path):
    df = _plate_catalogue(grid, extra=0)
    with pytest.raises(ValueError, match=r"DataFrame: column `priority`: missing from the header \(it has: id,x_mm"):
        fps.assign(df.drop(columns=["priority"]), grid)
    bad = df.copy()
    bad.loc[2, "x_mm"] = np.nan
    with pytest.raises(ValueError) as e:
        fps.assign(bad, grid)
    assert str(e.value) == "DataFrame: row 2: column `x_mm`: NaN is not a finite number"
    assert (e.value.row, e.value.column, e.value.file) == (2, "x_mm", "DataFrame")
    bad = df.copy()
    bad.loc[3, "ID"] = "o0"
    with pytest.raises(ValueError, match=r"DataFrame: row 3: column `id`: duplicate id `o0`"):
        fps.assign(bad, grid)
    bad = df.copy()
    bad.loc[1, "kind"] = "galaxy"
    with pytest.raises(ValueError, match=r"row 1: column `kind`: `galaxy`: expected science or sky"):
        fps.assign(bad, grid)
    bad = df.copy()
    bad["priority"] = bad["priority"].astype(float)
    bad.loc[5, "priority"] = 1.5
    with pytest.raises(ValueError, match=r"row 5: column `priority`: 1.5 is not a whole number"):
        fps.assign(bad, grid)
    with pytest.raises(ValueError, match="both x_mm,y_mm and ra_deg,dec_deg"):
        fps.assign(df.assign(ra_deg=1.0, dec_deg=2.0), grid)
    with pytest.raises(ValueError, match="needs the nod"):
        fps.assign(df, grid, mode="xswitch")
    with pytest.raises(ValueError, match="offset is for"):
        fps.assign(df, grid, offset=10)
    with pytest.raises(ValueError, match="at most 600"):
        fps.assign(df, grid, mode="xswitch", offset=700)
    with pytest.raises(ValueError, match="sky 38: the layout has 37 FPUs"):
        fps.assign(df, grid, sky=38)
    with pytest.raises(TypeError, match="no option 'rond'"):
        fps.assign(df, grid, rond=2)
    with pytest.raises(TypeError, match="give a pandas DataFrame"):
        fps.assign(42, grid)
    with pytest.raises(FileNotFoundError):
        fps.assign(tmp_path / "none.csv", grid)
    # A CSV file is read by the reader fps assign uses: errors name its line.
    csv = tmp_path / "cat.csv"
    csv.write_text("id,x_mm,y_mm,priority\na,1,2,1\nb,x,2,1\n")
    with pytest.raises(ValueError, match=r"cat.csv:3: column `x_mm`: `x` is not a finite number") as e:
        fps.assign(csv, grid)
    assert e.value.line == 3 and e.value.row is None


def test_csv_and_fits_files(grid, tmp_path):
    df = _plate_catalogue(grid)
    csv = tmp_path / "cat.csv"
    df.to_csv(csv, index=False)
    a = fps.assign(csv, grid, plan=False)
    b = fps.assign(df, grid, plan=False)
    assert a.report.startswith(f"{csv}: 51 objects read")
    assert a.targets.to_json() == b.targets.to_json()
    table = pytest.importorskip("astropy.table")
    fits = tmp_path / "cat.fits"
    table.Table.from_pandas(df).write(fits)
    c = fps.assign(fits, grid, plan=False)
    assert c.report.startswith(f"{fits}: 51 objects read")
    assert c.targets.to_json() == b.targets.to_json()


def test_fits_without_astropy_is_a_clear_import_error(grid, tmp_path, monkeypatch):
    fits = tmp_path / "cat.fits"
    fits.write_bytes(b"SIMPLE  =                    T" + b" " * 2850)
    monkeypatch.setitem(sys.modules, "astropy", None)
    monkeypatch.setitem(sys.modules, "astropy.table", None)
    with pytest.raises(ImportError, match="read with astropy from Python: install it"):
        fps.assign(fits, grid)


def test_fps_assign_reads_the_fits_file_astropy_wrote(tmp_path):
    """The command line's own FITS reader and astropy's writer agree: the same target
    file from `fps assign cat.fits` as from moons_fps.assign on the table."""
    exe = REPO / "target" / "debug" / ("fps.exe" if os.name == "nt" else "fps")
    if not exe.is_file():
        pytest.skip("target/debug/fps is not built (cargo build -p harness)")
    table = pytest.importorskip("astropy.table")
    layout = fps.Layout.generated()
    df = _plate_catalogue(layout.central(91), extra=40)
    df["ID"] = np.arange(len(df), dtype=np.int64) * 1_000_000_007 + 2**40
    t = table.Table.from_pandas(df)
    t["kind"] = t["kind"].astype("S8")
    fits = tmp_path / "cat.fits"
    t.write(fits)
    out = tmp_path / "t.json"
    r = subprocess.run([str(exe), "assign", str(fits), "--no-plan", "--seed", "4", "--out", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert f"{fits}: {len(df)} objects read" in r.stdout
    a = fps.assign(df, None, seed=4, plan=False)
    assert out.read_text() == a.targets.to_json()
    assert set(a.assignment["object"]) & {str(v) for v in df["ID"]}


def _survey_catalogue(layout: fps.Layout) -> tuple[pd.DataFrame, np.ndarray]:
    df = _plate_catalogue(layout, extra=0)
    df = df[df["kind"] == "science"].reset_index(drop=True)
    ra, dec = _to_sky(df[["x_mm", "y_mm"]].to_numpy(), *CENTRE, fps.DEFAULT_PLATE_SCALE)
    visits = np.where(np.arange(len(df)) % 4 == 0, 2, 1)
    cat = pd.DataFrame({"id": df["ID"], "ra_deg": ra, "dec_deg": dec,
                        "priority": 1, "visits": visits})
    return cat, _pitch(layout)


def _centres(pitch: np.ndarray) -> list[tuple[float, float, float]]:
    """Three fields: the catalogue's centre; one FPU pitch away (most objects on both
    plates, each on its own FPU again); the centre again."""
    east = -pitch[0] * fps.DEFAULT_PLATE_SCALE / 3600.0
    north = pitch[1] * fps.DEFAULT_PLATE_SCALE / 3600.0
    moved = (CENTRE[0] + east / math.cos(math.radians(CENTRE[1])), CENTRE[1] + north, 0.0)
    return [(*CENTRE, 0.0), moved, (*CENTRE, 0.0)]


def _check_no_repeats(result):
    fields, objects = result
    assert list(fields.columns) == survey.FIELD_COLUMNS
    assert fields["error"].isna().all(), fields["error"].tolist()
    assert fields["field"].tolist() == ["a", "b", "c"]
    once = objects[objects["visits"] == 1]
    twice = objects[objects["visits"] == 2]
    # No object asked once is observed twice, though all three fields overlap.
    assert (once["observations"] <= 1).all()
    assert (once["observations"] == 1).mean() > 0.9
    # An object asked twice is observed twice when it is reachable again: every one
    # observed in the first field is on the third plate, as it was on the first.
    first = twice[twice["fields"].map(lambda f: "a" in f)]
    assert len(first) > 5 and (first["observations"] == 2).all()
    assert (objects["observations"] <= objects["visits"]).all()
    # The fields' counts add up to the objects'.
    assert fields["observed"].sum() == objects["observations"].sum()
    assert fields["new_objects"].sum() == (objects["observations"] > 0).sum()
    assert fields.at[0, "repeats_avoided"] == 0 and fields.at[0, "repeat_visits"] == 0
    assert fields.at[1, "repeats_avoided"] > 0 and fields.at[2, "repeats_avoided"] > 0
    assert fields.at[2, "new_objects"] == 0
    assert fields["remaining"].iloc[0] == len(objects)
    assert fields["remaining"].is_monotonic_decreasing
    return fields, objects


def test_a_catalogue_surveyed_over_overlapping_fields_observes_nothing_twice_unasked(grid, tmp_path):
    layout = fps.Layout.generated()
    cat, pitch = _survey_catalogue(layout.central(37))
    centres = _centres(pitch)
    local = survey.plan_catalogue(cat, centres, fpus=37, names=["a", "b", "c"], rounds=1,
                                  n_workers=0)
    fields, objects = _check_no_repeats(local)
    # On a Dask cluster, the fields a dependency chain: the same result.
    pytest.importorskip("distributed")
    on_dask = survey.plan_catalogue(cat, centres, fpus=37, names=["a", "b", "c"], rounds=1,
                                    n_workers=1)
    stable = [c for c in survey.FIELD_COLUMNS if not c.endswith("_s")]
    pd.testing.assert_frame_equal(on_dask.fields[stable], fields[stable])
    pd.testing.assert_frame_equal(on_dask.objects, objects)
    # Without the visits column, everything is asked once.
    plain = survey.plan_catalogue(cat.drop(columns=["visits"]), centres, fpus=37,
                                  names=["a", "b", "c"], rounds=1, n_workers=0)
    assert (plain.objects["observations"] <= 1).all() and (plain.objects["visits"] == 1).all()
    # From a CSV file, the visits in a column of another name.
    path = tmp_path / "cat.csv"
    cat.rename(columns={"visits": "n_visits"}).to_csv(path, index=False)
    from_csv = survey.plan_catalogue(path, centres, fpus=37, names=["a", "b", "c"], rounds=1,
                                     n_workers=0, visits_column="n_visits")
    pd.testing.assert_frame_equal(from_csv.objects, objects)


def test_survey_refuses_what_it_cannot_survey(grid):
    layout = fps.Layout.generated().central(37)
    df = _plate_catalogue(layout, extra=0)
    with pytest.raises(ValueError, match="needs sky positions"):
        survey.plan_catalogue(df, [CENTRE], fpus=37, n_workers=0)
    cat, pitch = _survey_catalogue(layout)
    bad = cat.copy()
    bad.loc[3, "visits"] = -1
    with pytest.raises(ValueError, match=r"row 3: column `visits`"):
        survey.plan_catalogue(bad, [CENTRE], fpus=37, n_workers=0)
    bad = cat.copy()
    bad.loc[4, "ra_deg"] = np.nan
    with pytest.raises(ValueError, match=r"DataFrame: row 4: column `ra_deg`"):
        survey.plan_catalogue(bad, [CENTRE], fpus=37, n_workers=0)
    with pytest.raises(ValueError, match="no column `nope`"):
        survey.plan_catalogue(cat, [CENTRE], fpus=37, n_workers=0, visits_column="nope")
    with pytest.raises(ValueError, match="named twice"):
        survey.plan_catalogue(cat, [CENTRE, CENTRE], names=["x", "x"], fpus=37, n_workers=0)
