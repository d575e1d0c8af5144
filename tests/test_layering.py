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
