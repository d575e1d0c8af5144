"""N quadrotors in one MuJoCo world: the scene composed with dm_control's ``mjcf``.

Vehicle 0 is the scene's own ``quadrotor`` (names ``quadrotor``, ``rotor0..3``,
``gimbal``); vehicles 1..N-1 are copies of the scene's vehicle file
(``models/quadrotor.xml``, or ``quadrotor_rotors.xml`` for the rotor-speed model) attached
under the prefix ``uav{i}/``. Any scene works (:func:`standoff_mj.world.scenes.world_path`):
the street's buildings and look-alikes are the world's, shared by every vehicle, and so
are a rotor-speed model's ``<numeric>`` constants (vehicle 0's, the copies' are identical).
``mjcf`` puts an attached model under a frame body, and MuJoCo allows a free joint only on a
top-level body, so the copy's free joint moves to the frame and the copy's body sits at the
frame's origin (:func:`standoff_mj.world.physics.free_joint_of`
finds it there). The scene's ``hover`` keyframe covers one vehicle; it is rebuilt for all
(every free joint at the stored hover pose, every rotor's ctrl and motor state at the stored
hover thrust).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from standoff_mj.world.physics import ROTOR_NAMES, Simulation, load_model
from standoff_mj.world.scenes import vehicle_file, world_path

__all__ = [
    "VehicleNames",
    "vehicle_prefix",
    "vehicle_names",
    "compose_fleet",
    "fleet_mjcf",
    "fleet_simulations",
]


@dataclass(frozen=True)
class VehicleNames:
    """MJCF names of one vehicle: its body, rotor actuators and gimbal camera."""

    body: str
    rotors: tuple[str, str, str, str]
    camera: str


def vehicle_prefix(i: int) -> str:
    """The prefix of vehicle ``i``'s MJCF names (bodies, actuators, sensors) in a world built
    by :func:`compose_fleet`: ``""`` for vehicle 0, ``"uav{i}/"`` for the others."""
    return "" if i == 0 else f"uav{i}/"


def vehicle_names(i: int) -> VehicleNames:
    """Names of vehicle ``i`` in a world built by :func:`compose_fleet`."""
    pre = vehicle_prefix(i)
    rotors = tuple(pre + r for r in ROTOR_NAMES)
    return VehicleNames(pre + "quadrotor", rotors, pre + "gimbal")  # type: ignore[arg-type]


def compose_fleet(n: int, scene: str = "default", rotor_model: str = "force_lag") -> mujoco.MjModel:
    """World ``scene`` (``world.scene``) with ``n`` >= 1 quadrotors of ``rotor_model``
    (``rotors.model``); ``n = 1`` is the world file itself, compiled by :func:`load_model`."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"vehicles.count must be an integer >= 1, got {n!r}")
    path = world_path(scene, rotor_model)
    if n == 1:
        return load_model(path)
    root = fleet_mjcf(n, scene, rotor_model)
    return mujoco.MjModel.from_xml_string(root.to_xml_string(), assets=root.get_assets())


def fleet_mjcf(n: int, scene: str = "default", rotor_model: str = "force_lag"):
    """The dm_control ``mjcf`` root of :func:`compose_fleet`'s world, not compiled (``n`` >= 2;
    :func:`standoff_mj.world.scenes.load_world` adds a scenario's traffic to it)."""
    from dm_control import mjcf  # ~0.5 s to import: only a fleet's world needs it

    path = world_path(scene, rotor_model)
    root = mjcf.from_path(str(path))
    key = root.find("key", "hover")
    qpos0 = np.asarray(key.qpos, dtype=float)  # the one vehicle's hover pose (7)
    ctrl0 = np.asarray(key.ctrl, dtype=float)
    act0 = np.asarray(key.act, dtype=float)
    for i in range(1, n):
        quad = mjcf.from_path(str(vehicle_file(rotor_model)))
        quad.model = f"uav{i}"
        body = quad.find("body", "quadrotor")
        body.freejoint.remove()
        body.pos = [0.0, 0.0, 0.0]
        frame = root.attach(quad)
        frame.add("freejoint", name="root")
    key.qpos = np.tile(qpos0, n)
    key.qvel = np.zeros(6 * n)
    key.ctrl = np.tile(ctrl0, n)
    key.act = np.tile(act0, n)
    return root


def fleet_simulations(n: int, first: Simulation | None = None) -> list[Simulation]:
    """One :class:`Simulation` per vehicle, all over one model and one ``MjData``: those of
    ``first`` (vehicle 0, whose model must hold ``n`` vehicles) or of a new fleet world."""
    if first is None:
        first = Simulation(compose_fleet(n))
    m = first.model
    sims = [first]
    for i in range(1, n):
        nm = vehicle_names(i)
        sims.append(Simulation(m, nm.body, nm.rotors, camera=nm.camera, data=first.data))
    return sims
