"""Every scenario key with its unit and a one-line meaning (``standoff-mj show`` prints them).

``KEYS[path] = (unit, meaning)``, read from the fields' declarations
(:func:`standoff_mj.params.key`) by walking :class:`~standoff_mj.config.scenario.Scenario`;
``[target]`` is flat, so its keys are every profile's fields. :func:`markdown_table` is
docs/scenario-keys.md (``python -m standoff_mj.config.keys`` rewrites it).
"""

from __future__ import annotations

import dataclasses
import sys
import typing
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from standoff_mj.config.scenario import Scenario, _toml_value
from standoff_mj.config.target import TARGET_PROFILES, TargetSpec
from standoff_mj.params import declaration

__all__ = ["KEYS", "DOCS", "comment", "walk", "undeclared", "markdown_table"]

DOCS = Path(__file__).resolve().parents[2] / "docs" / "scenario-keys.md"

_MISSING = object()


class Key(typing.NamedTuple):
    """One scenario key: its path, the class and field declaring it, and its default
    (``{profile: default}`` for a ``[target]`` key)."""

    path: str
    owner: type
    field: dataclasses.Field
    default: Any


def _default(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return _MISSING


def walk(cls: type = Scenario, prefix: str = "", value: Any = _MISSING) -> Iterator[Key]:
    """Every key of the dataclass ``cls`` (``value``: the instance whose values are the
    defaults; ``cls()`` if not given), depth first in field order; a field holding a
    dataclass is a section, walked under its name."""
    if value is _MISSING:
        value = cls()
    if cls is TargetSpec:
        yield from _walk_target(prefix)
        return
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        path = f"{prefix}{f.name}"
        sub = getattr(value, f.name)
        h = hints[f.name]
        if dataclasses.is_dataclass(h):
            yield from walk(type(sub), f"{path}.", sub)
        elif (
            typing.get_origin(h) is tuple
            and typing.get_args(h)[1:] == (...,)
            and (dataclasses.is_dataclass(typing.get_args(h)[0]))
        ):  # a list of tables ([[faults]]): the list, then each entry's keys as path[].key
            yield Key(path, cls, f, sub)
            item = typing.get_args(h)[0]
            yield from walk(item, f"{path}[].", item())
        else:
            yield Key(path, cls, f, sub)


def _walk_target(prefix: str) -> Iterator[Key]:
    own = {f.name: f for f in dataclasses.fields(TargetSpec)}
    yield Key(f"{prefix}profile", TargetSpec, own["profile"], TargetSpec().profile)
    by_name: dict[str, tuple[type, dataclasses.Field, dict[str, Any]]] = {}
    for name, mcls in TARGET_PROFILES.items():
        for f in dataclasses.fields(mcls):
            by_name.setdefault(f.name, (mcls, f, {}))[2][name] = _default(f)
    for name, (mcls, f, defaults) in by_name.items():
        yield Key(f"{prefix}{name}", mcls, f, defaults)
    yield Key(f"{prefix}cue_error", TargetSpec, own["cue_error"], TargetSpec().cue_error)


def undeclared(cls: type = Scenario) -> list[str]:
    """Key paths of ``cls`` whose field declares no unit and meaning, or whose ``[target]``
    profiles declare one key two ways."""
    bad = [k.path for k in walk(cls) if declaration(k.owner, k.field) is None]
    if cls is Scenario:
        for mcls in TARGET_PROFILES.values():
            for f in dataclasses.fields(mcls):
                if declaration(mcls, f) != KEYS.get(f"target.{f.name}"):
                    bad.append(f"target.{f.name} ({mcls.__name__})")
    return bad


def _table() -> dict[str, tuple[str, str]]:
    out = {}
    for k in walk():
        d = declaration(k.owner, k.field)
        if d is not None:
            out[k.path] = d
    return out


KEYS: dict[str, tuple[str, str]] = _table()


def comment(path: str) -> str:
    """``# [unit] meaning`` for a key path, or '' if the key is not documented."""
    unit, text = KEYS.get(path, ("", ""))
    if not text:
        return ""
    return f"# [{unit}] {text}" if unit else f"# {text}"


def _cell(v: Any) -> str:
    if v is None:
        return "unset"
    if v is _MISSING:
        return "required"
    return f"`{_toml_value(list(v) if isinstance(v, tuple) else v)}`"


def _default_cell(k: Key) -> str:
    if not isinstance(k.default, dict):
        return _cell(k.default)
    cells = {p: _cell(v) for p, v in k.default.items()}
    if len(set(cells.values())) == 1 and len(cells) > 1:
        which = "every profile" if len(cells) == len(TARGET_PROFILES) else ", ".join(cells)
        return f"{next(iter(cells.values()))} ({which})"
    return "; ".join(f"{p}: {c}" for p, c in cells.items())


def markdown_table() -> str:
    """docs/scenario-keys.md: every key with its unit, default and meaning."""
    lines = [
        "# Scenario keys",
        "",
        "Every key of a scenario file with its unit, its default and what it means. Generated",
        "from the fields' declarations by `python -m standoff_mj.config.keys`: do not edit",
        "(a test checks that it is current). Defaults are those of a scenario that sets",
        "nothing: `[sensors]` is the `ideal` profile, `ekf.dim` follows `guidance.dimension`.",
        "`[target]` holds one profile's keys, so a target key's default is given per profile.",
        "Unit `-`: dimensionless; none: a word or a switch.",
        "",
        "| key | unit | default | meaning |",
        "| --- | --- | --- | --- |",
    ]
    for k in walk():
        unit, meaning = KEYS[k.path]
        row = [f"`{k.path}`", unit, _default_cell(k), meaning]
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in row) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    DOCS.write_text(markdown_table())
    print(f"wrote {DOCS}", file=sys.stderr)
