"""What the user asked for: the scenario (preset or file, ``--set``, ``--seed``, ``--model``),
its load-time warnings and the default output folder."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from standoff_mj.app.feasibility import scenario_warnings
from standoff_mj.app.outputs import scenario_id
from standoff_mj.config.scenario import Scenario, apply_overrides, list_presets, load

__all__ = [
    "PROG",
    "build_scenario",
    "output_flags",
    "preset_name",
    "run_stem",
    "default_run_dir",
    "warn",
]

PROG = "standoff-mj"


def _number(text: str, low_ok: bool) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(v) or v < 0 or (v == 0 and not low_ok):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number "
                                         f"{'>=' if low_ok else '>'} 0")  # fmt: skip
    return v


def positive_number(text: str) -> float:
    """An argparse type: a finite number > 0 (a usage error naming the text otherwise)."""
    return _number(text, False)


def nonnegative_number(text: str) -> float:
    """An argparse type: a finite number >= 0 (a usage error naming the text otherwise)."""
    return _number(text, True)


def build_scenario(
    name_or_path: str,
    sets: list[str] | None = None,
    seed: int | None = None,
    model: str | None = None,
    extra: list[str] | None = None,
) -> Scenario:
    """Load a preset or file, then apply ``--set`` overrides, ``--seed`` and ``--model``."""
    overrides = list(sets or [])
    if seed is not None:
        overrides.append(f"seed={seed}")
    if model is not None:
        overrides.append(f'model="{model}"')
    overrides += extra or []
    return apply_overrides(load(name_or_path), overrides, label="--set")


def output_flags(video: bool | None, plots: bool | None) -> list[str]:
    """``--video/--no-video`` and ``--plots/--no-plots`` as ``output.*`` overrides."""
    out = []
    if video is not None:
        out.append(f"output.video={'true' if video else 'false'}")
    if plots is not None:
        out.append(f"output.plots={'true' if plots else 'false'}")
    return out


def preset_name(name_or_path: str) -> str | None:
    """The shipped preset ``name_or_path`` names, or None for a scenario file."""
    p = Path(name_or_path)
    return name_or_path if not p.suffix and name_or_path in list_presets() else None


def run_stem(name_or_path: str) -> str:
    """The preset name, or the file's stem (not the ``name`` inside the file)."""
    return preset_name(name_or_path) or Path(name_or_path).stem


def default_run_dir(name_or_path: str, s: Scenario) -> Path:
    """``runs/<preset or file stem>-<model>-seed<N>[-<id>]``: kinematic and 6-DOF runs, files
    and presets of the same name, and different scenarios never share a folder.

    ``<id>`` is :func:`standoff_mj.app.outputs.scenario_id` of ``s``; it is left out for a
    shipped preset run as shipped (only ``--seed``, ``--model``, ``--plots``/``--video``,
    which the name or the files show), so those names stay readable.
    """
    stem = f"{run_stem(name_or_path)}-{s.model}-seed{s.seed}"
    preset = preset_name(name_or_path)
    if preset is not None:
        shipped = build_scenario(preset, seed=s.seed, model=s.model)
        if scenario_id(shipped) == scenario_id(s):
            return Path("runs") / stem
    return Path("runs") / f"{stem}-{scenario_id(s)}"


def warn(s: Scenario) -> list[str]:
    """Print the scenario's load-time warnings to stderr (one line each); return them."""
    ws = scenario_warnings(s)
    for w in ws:
        print(f"{PROG}: warning: {w}", file=sys.stderr)
    return ws
