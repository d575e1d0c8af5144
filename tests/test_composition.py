"""#23: every pair of the opt-in features flies together (the composition matrix).

Each pair flies ``paper-2d-moving`` for 2 s of simulated time with both features on: the
run builds (no refusal: a combination stays refused only for a physical reason, and none
of these has one), ends without an error, crash or divergence, and every logged state is
finite. 2 s is 500 inner-loop ticks and 20-60 camera frames per vehicle: enough for each
block to run on the others' outputs (rotor speeds under a turbulent wind, a navigator under
a rendered camera, ...), not a judgement of how well the pair tracks (``make validate``,
``coop-street-real`` on three seeds, does that).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import standoff_mj

FEATURES: dict[str, list[str]] = {
    # Realistic sensors as the *-real presets fly them: the target EKF with the navigator's
    # pose-error states (without them it takes a wrong pose as exact; a load-time warning).
    "real": [
        "sensors.profile=realistic",
        "navigation.source=estimate",
        "ekf.pose_model=navigator",
        "ekf.pose_horizontal_std_m=0.85",
        "ekf.pose_misalignment_std_rad=0.00349",
    ],
    "rotors": ["rotors.model=speed"],
    "air": [
        "wind.velocity=[3.0, 1.0, 0.0]",
        "wind.turbulence=light",
        "wind.shear=log",
        "wind.gust_amplitude=[2.0, 0.0, 0.0]",
        "wind.gust_start=0.5",
    ],
    "fleet": ["vehicles.count=3"],
    "ci": ["vehicles.count=3", "coop.fusion=ci"],
    "central": ["vehicles.count=3", "coop.fusion=central"],
    "rendered": ["camera.detector=rendered"],
    "street": ["world.scene=street"],
    "search": ["search.enabled=true", "initiation.enabled=true"],
    "3d": [
        "guidance.dimension=3",
        "ekf.dim=3",
        "guidance.height=100.0",
        "target.velocity=[10.0, 0.0, 2.0]",
    ],
}
# Pairs that are one feature twice (a fleet is part of fusion) or two values of one key.
SAME = {frozenset(p) for p in (("fleet", "ci"), ("fleet", "central"), ("ci", "central"))}
PAIRS = [p for p in itertools.combinations(FEATURES, 2) if frozenset(p) not in SAME]

# The vehicle's state and the commands: finite in any run that neither crashed nor diverged
# (NaN is a legitimate value elsewhere: no estimate std, no ground hit, no phase yet).
STATE = ("t", "uav_pos", "uav_vel", "uav_quat", "uav_rate", "vel_cmd", "fleet_pos", "fleet_vel")


def _fly(features: tuple[str, ...]):
    sets = ["duration=2"] + [kv for f in features for kv in FEATURES[f]]
    s = standoff_mj.load_scenario("paper-2d-moving", sets)
    return s, standoff_mj.run(s)


@pytest.mark.parametrize("pair", PAIRS, ids=["+".join(p) for p in PAIRS])
def test_every_pair_of_features_flies_together(pair):
    s, r = _fly(pair)
    assert r.status == "not_converged", (r.status, r.reason)  # 2 s: flew, not judged
    log = r.log
    assert abs(log.t[-1] - 2.0) < 1e-9, log.t[-1]  # the whole 2 s were flown
    for name in STATE:
        assert np.all(np.isfinite(log.arrays[name])), name
    n = s.vehicles.count
    assert log.fleet_pos.shape[1:] == (n, 3)
    if "rotors" in pair:
        # Every vehicle's rotor-speed model ran: its speeds near hover (566 rad/s, the
        # model's keyframe), not the 0 of a vehicle whose model never ticked.
        w = log.arrays["fleet_rotor_speed"] if n > 1 else log.rotor_speed[:, None]
        assert w.shape[1:] == (n, 4) and np.all(w[-1] > 300.0), w[-1]
    if n > 1:
        cmd = log.fleet_rotor_cmd  # every vehicle's controller, stacked (sim.fleet_log)
        assert cmd.shape[1:] == (n, 4) and np.array_equal(cmd[:, 0], log.rotor_cmd)


def test_the_first_vehicle_of_a_fleet_column_is_its_own_column():
    """fleet_<name> row 0 is vehicle 0's own column (the first round's name), bit for bit."""
    _, r = _fly(("ci", "rotors", "real"))
    log = r.log
    for name in ("rotor_cmd", "rotor_speed", "gimbal", "nav_pos"):
        stacked = log.arrays[f"fleet_{name}"]
        assert np.array_equal(stacked[:, 0], log.arrays[name]), name
    # The navigators' positions are those the fleet column fleet_nav_pos always had.
    assert np.array_equal(log.fleet_nav_pos[:, 0], log.nav_pos)
