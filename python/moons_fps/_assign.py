"""``moons_fps.assign``: a catalogue (a pandas DataFrame, an astropy Table, a CSV or FITS
file) assigned to the FPUs of a layout as ``fps assign`` does.

The table's columns are handed to the extension as numpy arrays and lists of text (no
temporary file); the catalogue's checks, the assignment and the planning rounds are the
Rust ones (``fps_app::assign``), run with the GIL released. astropy is imported only
when a FITS file is given.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from . import _native

#: The columns the catalogue reader uses (compared in lower case); others are ignored.
USED = ("id", "x_mm", "y_mm", "ra_deg", "dec_deg", "priority", "kind")

#: Further keyword options of ``assign`` and their defaults (those of ``fps assign``).
OPTIONS: dict[str, Any] = {
    "sky_clear": 5.0,
    "plate_scale": None,
    "budget": 10.0,
    "passes": 3,
    "margin_um": 100.0,
    "exclude": None,
}

FITS_SUFFIXES = (".fits", ".fit", ".fts", ".fits.gz", ".fit.gz", ".fts.gz")


def _is_fits(path: Path) -> bool:
    if path.name.lower().endswith(FITS_SUFFIXES):
        return True
    try:
        with open(path, "rb") as f:
            return f.read(9) == b"SIMPLE  ="
    except OSError:
        return False


def _astropy_table(path: Path):
    try:
        from astropy.table import Table
    except ImportError as e:
        raise ImportError(
            f"{path}: FITS catalogues are read with astropy from Python: install it "
            "(`pip install astropy`), or run `fps assign` on the file, which reads FITS itself"
        ) from e
    return Table.read(str(path), format="fits")


def _missing(v: Any) -> bool:
    if v is None:
        return True
    if isinstance(v, float) and math.isnan(v):
        return True
    # pandas.NA and NaT without importing pandas.
    return type(v).__name__ in ("NAType", "NaTType")


def _text(v: Any) -> str:
    if _missing(v):
        return ""
    if isinstance(v, bytes):
        return v.decode("utf-8", "replace").strip()
    if isinstance(v, (float, np.floating)) and float(v).is_integer() and abs(v) < 1e15:
        return str(int(v))
    return str(v).strip()


def _cells(name: str, values: Any) -> np.ndarray | list[str]:
    """One column as the extension takes it: int64 or float64 array, or a list of str."""
    mask = None
    if np.ma.isMaskedArray(values):  # astropy's MaskedColumn among them
        mask = np.ma.getmaskarray(values)
        if not mask.any():
            mask = None
        values = np.ma.getdata(values)
    if hasattr(values, "to_numpy"):  # a pandas Series (nullable dtypes become objects)
        values = values.to_numpy()
    a = np.asarray(values)
    if a.ndim != 1:
        raise ValueError(f"column `{name}`: {a.ndim}-dimensional cells: give one value per row")
    kind = a.dtype.kind
    if kind == "O":
        # Objects (pandas' nullable columns among them): numbers if every cell given is
        # one, else text.
        cells = a.tolist()
        given = [v for v in cells if not _missing(v)]
        if given and all(isinstance(v, (int, float, np.integer, np.floating))
                         and not isinstance(v, (bool, np.bool_)) for v in given):
            whole = len(given) == len(cells) and all(
                isinstance(v, (int, np.integer)) and -(2**63) <= int(v) < 2**63 for v in given)
            if whole:
                a = np.asarray(cells, dtype=np.int64)
            else:
                a = np.asarray([math.nan if _missing(v) else float(v) for v in cells])
            kind = a.dtype.kind
    if kind in "iu" and mask is None:
        if kind == "u" and a.size and int(a.max()) > np.iinfo(np.int64).max:
            return [str(int(v)) for v in a]
        return a.astype(np.int64)
    if kind in "iuf":
        f = a.astype(np.float64)
        if mask is not None:
            if name == "id":
                return ["" if m else _text(v) for v, m in zip(a.tolist(), mask)]
            f = np.where(mask, math.nan, f)
        return f
    if mask is None:
        return [_text(v) for v in a.tolist()]
    return ["" if m else _text(v) for v, m in zip(a.tolist(), mask)]


def catalogue_columns(
    table: Any, also: tuple[str, ...] = ()
) -> tuple[str, list[str] | None, dict[str, Any] | None]:
    """``(source, names, columns)`` of a catalogue for the extension: every column's name
    and the used ones (and those named in ``also``, lower case) converted; for a CSV
    path, names and columns are None (the Rust reader reads the file, as ``fps assign``
    does)."""
    if isinstance(table, (str, os.PathLike)):
        path = Path(table)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no such catalogue file")
        if not _is_fits(path):
            return str(path), None, None
        source, table = str(path), _astropy_table(path)
    else:
        source = None
    module = type(table).__module__
    if hasattr(table, "colnames"):  # astropy Table
        source = source or "astropy Table"
        names = [str(n) for n in table.colnames]
        get = lambda i: table[table.colnames[i]]  # noqa: E731
    elif module.startswith("pandas") and hasattr(table, "columns") and hasattr(table, "iloc"):
        source = "DataFrame"
        names = [str(n) for n in table.columns]
        get = lambda i: table.iloc[:, i]  # noqa: E731
    elif getattr(getattr(table, "dtype", None), "names", None):  # numpy structured array
        source = "structured array"
        names = list(table.dtype.names)
        get = lambda i: table[names[i]]  # noqa: E731
    elif isinstance(table, Mapping):
        source = "mapping"
        keys = list(table.keys())
        names = [str(k) for k in keys]
        get = lambda i: table[keys[i]]  # noqa: E731
    else:
        raise TypeError(
            f"catalogue {type(table).__name__}: give a pandas DataFrame, an astropy Table, "
            "a mapping of columns, or a CSV or FITS file"
        )
    lower = [n.lower() for n in names]
    columns = {}
    for i, n in enumerate(lower):
        if (n in USED or n in also) and n not in columns:
            columns[n] = _cells(n, get(i))
    return source, names, columns


def _layout(layout: Any):
    if layout is None or isinstance(layout, _native.Layout):
        return layout
    if isinstance(layout, (str, os.PathLike)):
        return _native.Layout.read(str(layout))
    raise TypeError(f"layout {layout!r}: a moons_fps.Layout, a PAF file, or None (the generated grid)")


def _offset(offset: Any) -> tuple[float, float] | None:
    if offset is None:
        return None
    if isinstance(offset, (int, float, np.integer, np.floating)):
        return (float(offset), 0.0)
    v = tuple(float(x) for x in offset)
    if len(v) != 2:
        raise ValueError(f"offset {offset!r}: give ARCSEC or (ARCSEC, PA_DEG)")
    return v


def _field(field: Any) -> tuple[float, float, float] | None:
    if field is None:
        return None
    v = tuple(float(x) for x in field)
    if len(v) == 2:
        v = (*v, 0.0)
    if len(v) != 3:
        raise ValueError(f"field {field!r}: give (RA, DEC) or (RA, DEC, PA) in degrees")
    return v


def _options(options: Mapping[str, Any]) -> dict[str, Any]:
    unknown = sorted(set(options) - set(OPTIONS))
    if unknown:
        raise TypeError(
            f"assign() has no option {', '.join(map(repr, unknown))}; its options are "
            f"mode, offset, sky, field, seed, plan, rounds, {', '.join(OPTIONS)}"
        )
    o = {**OPTIONS, **options}
    if o["exclude"] is not None:
        o["exclude"] = [_text(v) for v in o["exclude"]]
    return o


def assign_columns(source, names, columns, layout=None, *, mode="stare", offset=None, sky=0,
                   field=None, seed=1, plan=True, rounds=3, **options):
    """``assign`` on what ``catalogue_columns`` made (the survey ships these to workers)."""
    o = _options(options)
    return _native._assign_columns(
        source, names, columns, _layout(layout), str(mode), _offset(offset), int(sky),
        float(o["sky_clear"]), _field(field),
        None if o["plate_scale"] is None else float(o["plate_scale"]), int(seed), bool(plan),
        int(rounds), float(o["budget"]), int(o["passes"]), float(o["margin_um"]), o["exclude"],
    )


def assign(table, layout=None, *, mode="stare", offset=None, sky=0, field=None, seed=1,
           plan=True, rounds=3, **options) -> _native.Assignment:
    """Assigns a catalogue to the FPUs of ``layout`` as ``fps assign`` does.

    ``table``: a pandas DataFrame, an astropy Table (or a mapping of columns), or a path
    to a CSV file (read by the same reader as ``fps assign``) or a FITS file (read with
    astropy), with columns ``id``, ``x_mm``/``y_mm`` or ``ra_deg``/``dec_deg``,
    ``priority`` (1 = highest) and optionally ``kind`` (science or sky); names in any
    case, other columns ignored. Bad input raises ValueError naming the row (from 0 in a
    table, as ``iloc``; the line in a CSV file; from 1 in a FITS file) and column, with
    attributes ``row``, ``line`` and ``column``.
    ``layout``: a ``Layout``, a PAF file, or None (the generated grid).
    ``mode``: "stare" or "xswitch" (which needs ``offset``: the nod, ARCSEC or
    (ARCSEC, PA_DEG), direction on the sky north through east). ``sky``: sky fibres to
    place. ``field``: (RA, DEC) or (RA, DEC, PA) in degrees, for RA/Dec catalogues.
    ``seed``, ``plan`` (plan with Scrooge and offer again what did not arrive) and
    ``rounds``: as ``fps assign --seed``, ``--no-plan``, ``--rounds``.
    Options: ``sky_clear`` (arcsec kept from every science object), ``plate_scale``
    (arcsec/mm; default the layout's), ``budget`` (seconds the rounds may take),
    ``passes`` (improvement passes), ``margin_um`` (room kept between zones, default
    100 µm as ``fps assign``), ``exclude`` (ids not to offer: already observed; ids not
    in the catalogue are ignored).
    """
    source, names, columns = catalogue_columns(table)
    return assign_columns(source, names, columns, layout, mode=mode, offset=offset, sky=sky,
                          field=field, seed=seed, plan=plan, rounds=rounds, **options)
