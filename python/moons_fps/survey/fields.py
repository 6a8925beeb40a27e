"""What a survey plans: target files, or fields generated on the workers from a seed."""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Iterable, Sequence, Union


@dataclass(frozen=True)
class GeneratedField:
    """A field generated where it is planned: STARE or XSWITCH at a density, from a seed.

    Generation is deterministic, so the same spec gives the same targets on any worker.
    """

    kind: str = "stare"
    density: float = 5.0
    seed: int = 1
    separation: float = 10.0
    name: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in ("stare", "xswitch"):
            raise ValueError(f"field kind {self.kind!r}: 'stare' or 'xswitch'")

    @property
    def label(self) -> str:
        """The field's name in the results."""
        return self.name or f"{self.kind}-d{self.density:g}-s{self.seed}"


FieldLike = Union[str, os.PathLike, GeneratedField]


def generated_fields(
    n: int, kind: str = "stare", density: float = 5.0, seed: int = 1
) -> list[GeneratedField]:
    """``n`` generated fields with seeds ``seed``, ``seed + 1``, …"""
    if n < 1:
        raise ValueError(f"{n} fields: give at least 1")
    return [GeneratedField(kind=kind, density=density, seed=seed + k) for k in range(n)]


def field_specs(fields: Union[FieldLike, Sequence[FieldLike], Iterable[FieldLike]]) -> list[dict]:
    """Plain (picklable) specs of the fields, in a fixed order.

    A folder stands for every file in it (sorted by name, hidden files left out); a
    file or a GeneratedField for itself.
    """
    if isinstance(fields, (str, os.PathLike)):
        p = Path(fields)
        if p.is_dir():
            files = sorted(f for f in p.iterdir() if f.is_file() and not f.name.startswith("."))
            if not files:
                raise FileNotFoundError(f"{p}: no target files in the folder")
            fields = files
        else:
            fields = [p]
    specs = []
    for f in fields:
        if isinstance(f, GeneratedField):
            specs.append({"field": f.label, "generated": asdict(f)})
        elif isinstance(f, (str, os.PathLike)):
            path = Path(f)
            specs.append({"field": path.stem, "path": str(path.resolve())})
        else:
            raise TypeError(f"field {f!r}: give a target file, a folder or a GeneratedField")
    names = [s["field"] for s in specs]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise ValueError(f"fields named twice: {', '.join(dup)} (names must be unique)")
    return specs
