"""Issue #23: loading a scenario imports no estimator, filterpy, scipy, MuJoCo or numba, and
the CLI's parser (``standoff-mj --help``) none of the simulation: they load when a run
starts. Before, ``import standoff_mj.config.scenario`` pulled filterpy -> scipy.stats
(1.1-3.4 s) for the ``EKFParams`` dataclass alone, and ``--help`` took 1.8 s."""

from __future__ import annotations

import subprocess
import sys

import pytest

_PROBE = """
import sys
import {module}
heavy = ("filterpy", "scipy", "mujoco", "numba", "matplotlib", "dm_control", "ray")
print(" ".join(sorted(m for m in heavy if m in sys.modules)))
"""


def _loaded(module: str) -> set[str]:
    p = subprocess.run([sys.executable, "-c", _PROBE.format(module=module)],
                       capture_output=True, text=True, timeout=120, check=True)  # fmt: skip
    return set(p.stdout.split())


def test_loading_a_scenario_imports_no_estimator_or_simulator():
    assert _loaded("standoff_mj.config.scenario") == set()


@pytest.mark.parametrize("module", ["standoff_mj.app.cli", "standoff_mj.app.entry"])
def test_the_cli_parser_imports_no_simulator(module):
    # scipy.special is still reached through the fleet metrics' ellipse arc (~0.25 s).
    assert _loaded(module) <= {"scipy"}


def test_no_block_imports_upward():
    """The blocks (world -> sensing -> estimation -> guidance -> control) import nothing from
    the layers that run or show them (sim, config, app, viz, envs, links), at module level
    or inside a function. The rendered camera imported viz/render until issue #23; both now
    share the off-screen layer below them (standoff_mj/offscreen)."""
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent / "standoff_mj"
    blocks = {"world", "sensing", "estimation", "guidance", "control"}
    above = {"sim", "config", "app", "viz", "envs", "links"}
    found = []
    for f in sorted(root.rglob("*.py")):
        parts = f.relative_to(root).parts
        if len(parts) < 2 or parts[0] not in blocks:
            continue
        for node in ast.walk(ast.parse(f.read_text())):
            names = [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            names += [a.name for a in node.names] if isinstance(node, ast.Import) else []
            for name in names:
                p = name.split(".")
                if p[0] == "standoff_mj" and len(p) > 1 and p[1] in above:
                    found.append(f"{f.relative_to(root)} imports {name}")
    assert not found, found
