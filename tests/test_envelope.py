"""#25: the envelope the scenario loader warns with (config/envelope.py) is what the vehicle
flies: each rotor model holds its declared airspeed and climb rate, and does not hold a
figure above it (benchmarks/envelope.py's runs, shortened)."""

from __future__ import annotations

import warnings

import pytest

from benchmarks.envelope import fly
from standoff_mj.config import scenario as sc
from standoff_mj.config.envelope import ENVELOPES

# Above the declared figure, far enough that the 2 % band cannot straddle it: the tilt
# limit's 28.0 / 21.5 m/s against 30 / 23 commanded (7 % short), the power train's 19.3
# against 20 (3.5 %); climbs 14.4 against 16, 8.2 against 8.5.
ABOVE = {"force_lag": (30.0, 18.0), "speed": (23.0, 16.0), "esc": (20.0, 8.5)}
HOLD_S = 20.0  # 10 s to settle after the ramp, 10 s judged (the benchmark: 30 s)


@pytest.mark.parametrize("model", list(ENVELOPES))
def test_each_rotor_model_holds_its_declared_envelope_and_not_more(model):
    env = ENVELOPES[model]
    level = fly(model, (env.airspeed_m_s, 0.0, 0.0), HOLD_S)
    assert level["held"], level
    climb = fly(model, (0.0, 0.0, env.climb_m_s), HOLD_S)
    assert climb["held"], climb
    v_up, c_up = ABOVE[model]
    fast = fly(model, (v_up, 0.0, 0.0), HOLD_S)
    assert not fast["held"], fast
    if model != "force_lag":  # the force-lag vehicle's climb is not bounded below 18 m/s
        steep = fly(model, (0.0, 0.0, c_up), HOLD_S)
        assert not steep["held"], steep


def test_an_orbit_beyond_the_envelope_is_warned_about():
    """guidance.speed plus the mean wind above the rotor model's airspeed: a warning that
    names both; within it, none."""
    # The audit's case: the paper's 20 m/s on the rotor-speed model (inflow map) in 4.2 m/s.
    audit = ["guidance.speed=20.0", "rotors.thrust_map='inflow'", "wind.velocity=[0.0, 0.0, 0.0]"]
    base = sc.apply_overrides(sc.load("paper-2d-moving-real"), audit)
    over = ["rotors.model='speed'", "wind.velocity=[4.2, 0.0, 0.0]"]
    named = r"guidance\.speed: 20\.0 m/s .* 24\.2 m/s.*'speed'"
    with pytest.warns(sc.ScenarioWarning, match=named):
        sc.apply_overrides(base, over)
    with warnings.catch_warnings():
        warnings.simplefilter("error", sc.ScenarioWarning)
        sc.apply_overrides(base, ["rotors.model='speed'"])  # 20 m/s in still air: held
        # The preset itself: 15 m/s plus its 2 m/s wind on the power train (19 m/s): held.
        sc.load("paper-2d-moving-real")
    with pytest.warns(sc.ScenarioWarning, match=r"19\.2 m/s.*'esc'"):
        sc.apply_overrides(sc.load("paper-2d-moving-real"), ["wind.velocity=[4.2, 0.0, 0.0]"])


def test_below_the_tilt_limit_the_speed_is_the_command_not_the_limit():
    """27 m/s commanded on the force-lag model (the tilt limit at 28.0): 27.00 flown. The
    horizontal integrators once froze whenever the tilt saturated, whichever way the error
    pointed, so an integrator wound up on the ramp kept the vehicle at the limit, 28.0 m/s
    (3.7 % over the command)."""
    o = fly("force_lag", (27.0, 0.0, 0.0), HOLD_S)
    assert o["held"] and o["tilt_deg"] < 44.0, o
