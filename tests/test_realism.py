"""The scenario's ``realism`` switch (issue #25, config/realism.py): ``"real"`` turns on every
real-vehicle model for the keys a scenario does not set itself; ``"paper"`` (the default)
leaves every scenario as written."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import standoff_mj
from standoff_mj.config import scenario as sc
from standoff_mj.config.realism import REAL


def _get(s, key: str):
    node = s
    for part in key.split("."):
        node = getattr(node, part)
    return node


def test_the_default_is_paper_and_every_preset_but_those_that_ask_stays_so():
    assert sc.Scenario().realism == "paper"
    for name in sc.list_presets():
        s = sc.load(name)
        text = (sc.SCENARIO_DIR / f"{name}.toml").read_text()
        assert s.realism == ("real" if 'realism = "real"' in text else "paper"), name


def test_real_sets_every_key_the_file_leaves_out_and_keeps_those_it_names():
    s = sc.parse_toml('realism = "real"\n')
    for key, (value, why) in REAL.items():
        assert _get(s, key) == value, key
        assert why  # every key says why
    own = sc.parse_toml('realism = "real"\n[wind]\nturbulence = "none"\n'
                        '[control.velocity]\ndescent_rate_max = 2.0\n')  # fmt: skip
    assert own.wind.turbulence == "none" and own.control.velocity.descent_rate_max == 2.0
    assert own.rotors.thrust_map == "esc"  # the rest still from the switch
    # The sensors' figures are the realistic profile's, and a named figure still wins.
    g = sc.parse_toml('realism = "real"\n[sensors.gnss]\nrate_hz = 5.0\n').sensors
    assert g.profile == "realistic" and g.gnss.rate_hz == 5.0
    assert g.gyro == sc.parse_toml('[sensors]\nprofile = "realistic"\n').sensors.gyro


def test_set_realism_switches_a_loaded_scenario_both_ways_later_sets_win():
    paper = sc.load("paper-2d-moving")
    real = sc.apply_overrides(paper, ['realism="real"', 'rotors.thrust_map="inflow"'])
    assert real.rotors.model == "speed" and real.rotors.thrust_map == "inflow"
    assert real.navigation.source == "estimate" and real.sensors.profile == "realistic"
    back = sc.apply_overrides(real, ['realism="paper"'])
    assert sc.to_dict(back) == sc.to_dict(paper)
    # Round trip: a real scenario written out reads back the same.
    assert sc.to_dict(sc.parse_toml(sc.to_toml(real))) == sc.to_dict(real)


@pytest.mark.parametrize(
    "bad, msg",
    [('"realistic"', "must be one of 'paper', 'real'"), ('"Real"', "must be one of 'paper'"),
     ("1", "must be a string")],
)  # fmt: skip
def test_a_bad_realism_names_itself(bad, msg):
    with pytest.raises(sc.ScenarioError, match=f"realism: {msg}"):
        sc.apply_overrides(sc.load("paper-2d-moving"), [f"realism={bad}"])


def test_a_bad_realism_from_the_cli_exits_2_and_writes_nothing(tmp_path):
    out = tmp_path / "o"
    p = subprocess.run(
        [sys.executable, "-m", "standoff_mj", "run", "paper-2d-moving", "--set",
         'realism="ideal"', "--out", str(out)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert p.returncode == 2, p.stderr
    assert "realism" in p.stderr and "'ideal'" in p.stderr
    assert not out.exists()


def test_a_real_flight_flies_the_actuator_chain_and_the_air():
    """Two seconds of paper-2d-moving at 15 m/s with realism = "real": the power train's
    columns (throttle, battery sagging under the motors' current), the navigator's, a
    turbulent wind."""
    s = standoff_mj.load_scenario(
        "paper-2d-moving", ['realism="real"', "guidance.speed=15.0", "duration=2.0"]
    )
    log = standoff_mj.run(s).log.arrays
    v = np.asarray(log["battery_voltage"])
    assert np.all(np.asarray(log["throttle"])[10:] > 0.2)  # hover needs ~0.4-0.5
    assert v[-1] < v[0]  # sag under load (and drain)
    assert "nav_pos" in log
    w = np.asarray(log["wind"])
    assert np.ptp(w[:, 0]) > 0.0  # Dryden turbulence moves it
