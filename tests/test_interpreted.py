"""``NUMBA_DISABLE_JIT=1`` (the documented interpreted debugging mode) flies every preset,
and with the same bits as the compiled kernels; ``STANDOFF_MJ_INSTEP=0`` switches the
in-step inner loop off, with the same bits.

Before issue #23 every default 6-DOF run crashed under ``NUMBA_DISABLE_JIT=1`` in
``sim/instep._build_callback`` (a ``cfunc`` cannot type an interpreted tick).
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

import standoff_mj as s
from standoff_mj.config.scenario import list_presets
from standoff_mj.sim import instep

ROOT = Path(__file__).resolve().parent.parent
DURATION = 1.0  # s: every block has ticked (camera, EKF, guidance at 25-50 Hz) many times

_HASHES = f"""
import hashlib, sys
import numpy as np
import standoff_mj as s
from standoff_mj.config.scenario import list_presets
for p in list_presets():
    # A fault preset's fault moved into the short run (its own start is later).
    sets = (["faults.0.start=0.5"] if s.load_scenario(p).faults else []) + ["duration={DURATION!r}"]
    log = s.run(s.load_scenario(p, sets)).log
    h = hashlib.sha256()
    for k in sorted(log.arrays):
        h.update(k.encode() + np.ascontiguousarray(log.arrays[k]).tobytes())
    print(p, h.hexdigest())
"""


def _hashes(**env: str) -> dict[str, str]:
    p = subprocess.run(
        [sys.executable, "-c", _HASHES], cwd=ROOT, env=dict(os.environ, **env),
        capture_output=True, text=True, timeout=900,
    )  # fmt: skip
    assert p.returncode == 0, p.stderr[-3000:]
    return dict(line.split() for line in p.stdout.splitlines())


def _sets(p: str) -> list[str]:
    """The short run's overrides: a fault preset's fault moved into it."""
    faults = ["faults.0.start=0.5"] if s.load_scenario(p).faults else []
    return [*faults, f"duration={DURATION!r}"]


def _hash(log) -> str:
    h = hashlib.sha256()
    for k in sorted(log.arrays):
        h.update(k.encode() + np.ascontiguousarray(log.arrays[k]).tobytes())
    return h.hexdigest()


def test_every_preset_flies_interpreted_with_the_compiled_bits():
    interpreted = _hashes(NUMBA_DISABLE_JIT="1")
    assert sorted(interpreted) == sorted(list_presets())
    compiled = {p: _hash(s.run(s.load_scenario(p, _sets(p))).log) for p in list_presets()}
    differ = [p for p in compiled if compiled[p] != interpreted[p]]
    assert not differ, f"interpreted != compiled for {differ}"


def test_the_instep_switch_turns_it_off_with_the_same_bits(monkeypatch):
    sc = s.load_scenario("paper-2d-moving", ["duration=2"])
    assert instep.enabled()
    on = s.build_rollout(sc)
    log_on = on.run().log
    assert on.in_step, "paper-2d-moving ticks inside mj_step by default"
    monkeypatch.setenv("STANDOFF_MJ_INSTEP", "0")
    assert not instep.enabled()
    off = s.build_rollout(sc)
    log_off = off.run().log
    assert not off.in_step
    assert _hash(log_off) == _hash(log_on)
