"""One declaration per scenario parameter: its unit and meaning sit on the dataclass field.

``radius: float = field(default=300.0, metadata=key("m", "standoff radius R (horizontal)"))``

:mod:`standoff_mj.config.keys` walks the scenario's dataclasses and reads these back
(``standoff-mj show`` comments, sweep axis units, docs/scenario-keys.md). A class whose
fields serve several quantities (:class:`standoff_mj.sensing.noise.ErrorSpec`) writes
``{unit}`` / ``{sensor}`` in them and sets ``KEY_VARS`` in each subclass.
"""

from __future__ import annotations

import dataclasses
from typing import Any

__all__ = ["key", "declaration"]

_UNIT = "unit"
_MEANING = "meaning"


def key(unit: str, meaning: str) -> dict[str, Any]:
    """Field metadata declaring a parameter: ``unit`` ('' for words and switches, '-' for
    dimensionless numbers) and a one-line ``meaning``."""
    if not isinstance(unit, str) or not isinstance(meaning, str) or not meaning:
        raise ValueError(f"key: needs a unit string and a meaning, got {unit!r}, {meaning!r}")
    return {_UNIT: unit, _MEANING: meaning}


def declaration(cls: type, f: dataclasses.Field) -> tuple[str, str] | None:
    """``(unit, meaning)`` of field ``f`` as seen in ``cls`` (``KEY_VARS`` filled in), or
    ``None`` if the field declares none."""
    meta = f.metadata
    if _UNIT not in meta or _MEANING not in meta:
        return None
    unit, meaning = meta[_UNIT], meta[_MEANING]
    fill = getattr(cls, "KEY_VARS", None)
    if fill:
        unit, meaning = unit.format_map(fill), meaning.format_map(fill)
    return unit, meaning
