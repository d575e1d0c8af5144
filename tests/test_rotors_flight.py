"""Closed loop with the rotor-speed model and turbulence (issue 13; slow: full 400 s runs)."""

import numpy as np
import pytest

import standoff_mj
from standoff_mj.sim.rollout import build_rollout


def _longest_saturation_s(log, w_max, log_hz):
    longest = 0
    for i in range(4):
        run = 0
        for sat in log.arrays["rotor_speed"][:, i] >= w_max * (1 - 1e-6):
            run = run + 1 if sat else 0
            longest = max(longest, run)
    return longest / log_hz


@pytest.fixture(scope="module")
def turbulent(scenario):
    s = scenario("paper-2d-moving-turbulent")
    ro = build_rollout(s)  # the tests read the rollout's rotors
    return s, ro, ro.run()


@pytest.mark.slow
def test_turbulent_preset_converges(turbulent):
    s, ro, r = turbulent
    assert r.status == "ok"
    # The wind the vehicle met has the moderate level's intensity (sigma_u 2.1 m/s at 100 m):
    # the sample std over 400 s is within 50 % (a 13 s correlation time: ~30 samples).
    wind = r.log.arrays["wind"]
    assert 1.0 < np.std(wind[:, 0]) < 3.5


@pytest.mark.slow
def test_turbulent_preset_meets_issue_13_bounds(turbulent):
    s, ro, r = turbulent
    # Issue 13: RMS <= 2 % R; no motor stays at its maximum speed longer than 0.5 s
    # (measured: 0.26 % R, never at maximum; 15 m/s orbit, docs/rotors-and-air.md).
    assert r.metrics.standoff_rms <= 0.02 * s.guidance.radius
    assert _longest_saturation_s(r.log, ro.sim.rotors.speed_max, s.output.log_hz) <= 0.5


# The 7 presets with the rotor-speed model, no turbulence: issue 13 asks RMS <= 1 % R.
# crosswind at 15 m/s, not 20: into its 6 m/s wind 20 m/s of ground speed is 26 m/s of
# airspeed, past this vehicle's ~21.5 m/s at the 45 deg tilt limit (body + rotor drag); at
# 20 m/s it saturates the tilt and does not converge (docs/rotors-and-air.md).
SPEED_PRESETS = {
    "paper-2d-moving": [],
    "paper-2d-static": [],
    "paper-3d": [],
    "circle-target": [],
    "crosswind": ["guidance.speed=15.0"],
    "s-turn-8ms": [],
    "stop-and-go": [],
}


@pytest.mark.slow
@pytest.mark.parametrize("name", list(SPEED_PRESETS))
def test_presets_converge_with_the_speed_model(short_run, name):
    r = short_run(name, 'rotors.model="speed"', *SPEED_PRESETS[name], duration=None)
    s = r.scenario
    assert r.status == "ok"
    assert r.metrics.standoff_rms <= 0.01 * s.guidance.radius
    if name == "paper-3d":
        # It sinks at up to 11.8 m/s (no descent limit by default): the vortex-ring regime,
        # reported as a run warning.
        assert "vortex-ring" in r.log.meta.get("warnings", "")


@pytest.mark.slow
def test_speed_model_run_is_seeded(scenario):
    s = scenario(
        "paper-2d-moving", 'rotors.model="speed"', 'wind.turbulence="light"', "duration=20"
    )
    a = standoff_mj.run(s)  # two runs of their own: that they agree is the test
    b = standoff_mj.run(s)
    for k in a.log.arrays:
        assert np.array_equal(a.log.arrays[k], b.log.arrays[k], equal_nan=True), k
