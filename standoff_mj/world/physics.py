"""Thin wrapper around the MuJoCo scene: load, resolve names once, read state, write rotors.

The MJCF is the source of truth: mass, inertia, rotor geometry and gears, thrust
limits, motor time constant and the drag coefficient are all read from the
compiled ``MjModel`` here, never restated in Python.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import mujoco
import numpy as np

from standoff_mj.frames import Quat, Vec3, quat_from_yaw
from standoff_mj.signals import VehicleConstants, VehicleState
from standoff_mj.world.rotors import RotorConstants, has_rotor_speed_model
from standoff_mj.world.scenes import models_dir, world_path

ROTOR_NAMES = ("rotor0", "rotor1", "rotor2", "rotor3")


def load_model(path: str | os.PathLike | None = None) -> mujoco.MjModel:
    """Compile the scene MJCF at ``path`` (default ``models/scene.xml``)."""
    p = Path(path) if path is not None else models_dir() / "scene.xml"
    if not p.is_file():
        raise FileNotFoundError(f"model file not found: {p}")
    try:
        return mujoco.MjModel.from_xml_path(str(p))
    except ValueError as exc:  # MuJoCo's compile errors arrive as ValueError
        raise ValueError(f"model {p} failed to compile: {exc}") from exc


def scene_path(rotor_model: str = "force_lag") -> Path:
    """The default scene's file for a rotor model: ``force_lag`` (thrust actuators with a
    30 ms lag, ``scene.xml``) or ``speed`` (rotor-speed dynamics, ``scene_rotors.xml``);
    :func:`standoff_mj.world.scenes.world_path` for any scene."""
    return world_path("default", rotor_model)


def compose_scene(target_xml: str | os.PathLike | None = None) -> mujoco.MjModel:
    """Build the scene with dm_control's ``mjcf``, optionally swapping in another target.

    ``target_xml`` is an MJCF file whose worldbody holds the target's geoms; they
    are attached (namespaced by dm_control) to the scene's ``target`` mocap body
    in place of the default car's geoms. The scene's ``target_center`` site (the
    detector's aim point and bounding radius) stays. Without ``target_xml`` this equals
    :func:`load_model`.
    """
    from dm_control import mjcf

    scene = mjcf.from_path(str(models_dir() / "scene.xml"))
    if target_xml is not None:
        target = scene.find("body", "target")
        for geom in list(target.find_all("geom")):
            geom.remove()
        # mjcf attaches models at a site: the new geoms ride on a welded frame.
        mount = target.add("site", name="target_mount", pos=[0, 0, 0], size=[0.01], group=5)
        mount.attach(mjcf.from_path(str(target_xml)))
    # Export with assets so the compiled model is identical to loading the file.
    return mujoco.MjModel.from_xml_string(scene.to_xml_string(), assets=scene.get_assets())


def allocation_matrix(model: mujoco.MjModel, actuator_ids, body_id: int) -> np.ndarray:
    """Wrench allocation ``[T, tau_x, tau_y, tau_z]^T = B f`` for rotor thrusts ``f`` [N].

    Built from each actuator's site pose in the body frame and its gear: the force
    gear (site frame) gives the thrust direction, the torque gear the reaction
    torque; moments are taken about the body's centre of mass.
    """
    b = np.zeros((4, len(actuator_ids)))
    com_b = model.body_ipos[body_id]
    for col, a in enumerate(actuator_ids):
        if int(model.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_SITE):
            raise ValueError(f"actuator {a} does not act on a site")
        s = model.actuator_trnid[a, 0]
        if model.site_bodyid[s] != body_id:
            raise ValueError(f"actuator {a}'s site is not on the vehicle body")
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, model.site_quat[s])
        rot = rot.reshape(3, 3)
        gear = model.actuator_gear[a]
        f_b = rot @ gear[:3]
        tau_b = np.cross(model.site_pos[s] - com_b, f_b) + rot @ gear[3:]
        b[0, col] = f_b[2]
        b[1:, col] = tau_b
    return b


def free_joint_of(model: mujoco.MjModel, body_id: int) -> int:
    """The free joint that moves ``body_id``: its own, or (a vehicle attached by ``mjcf``)
    that of the nearest ancestor rigidly holding it at the identity pose; -1 if none."""
    b = body_id
    while b > 0:
        jnt = int(model.body_jntadr[b])
        if jnt >= 0:
            ok = model.jnt_type[jnt] == mujoco.mjtJoint.mjJNT_FREE and model.body_jntnum[b] == 1
            return jnt if ok else -1
        # A welded child must sit at its parent's origin, unrotated: the joint's qpos and
        # qvel are then the child's pose and twist.
        if np.any(model.body_pos[b] != 0.0) or np.any(model.body_quat[b] != (1, 0, 0, 0)):
            return -1
        b = int(model.body_parentid[b])
    return -1


def measure_drag_coefficient(
    model: mujoco.MjModel, body_id: int, speed: float = 20.0, axis: int = 0
) -> float:
    """Quadratic drag coefficient k [N/(m/s)^2] of the body, probed from MuJoCo's fluid model.

    Sets the body (level, at its model attitude) moving at ``speed`` along world ``axis``
    (0: x, horizontal; 2: z, vertical) in still air on a scratch ``MjData`` and reads the
    fluid force: k = |F| / speed^2.
    """
    d = mujoco.MjData(model)
    jnt = free_joint_of(model, body_id)
    dof = model.jnt_dofadr[jnt]
    qadr = model.jnt_qposadr[jnt]
    d.qpos[qadr + 2] = 100.0
    d.qvel[dof + axis] = speed
    saved_wind = model.opt.wind.copy()
    model.opt.wind[:] = 0.0
    try:
        mujoco.mj_forward(model, d)
    finally:
        model.opt.wind[:] = saved_wind
    return float(abs(d.qfrc_fluid[dof + axis]) / speed**2)


class Simulation:
    """One quadrotor of the scene: state in named fields, rotor commands in newtons, target
    moves.

    Several vehicles of one world (:func:`standoff_mj.world.fleet.compose_fleet`) share one
    ``MjData``: pass ``data=`` and each vehicle's names (``vehicle_body="uav1/quadrotor"``,
    ``rotor_names``, ``camera``). :meth:`reset` = :meth:`reset_world` (the keyframe, once
    per world) + :meth:`place` (this vehicle) + ``mj_forward``.

    movers: ``{mocap body name: motion with state(t)}`` moved with the target (a scene's
    look-alike cars, :mod:`standoff_mj.world.scenes`); none by default.

    Attributes read from the model: ``dt`` [s], ``mass`` [kg], ``inertia_b`` [kg m^2],
    ``gravity`` [m/s^2], ``rotor_thrust_max`` [N per rotor], ``motor_tau`` [s],
    ``allocation`` (4x4), ``drag_coefficient`` [N/(m/s)^2] (horizontal),
    ``drag_coefficient_vertical`` [N/(m/s)^2], ``rotors``: the
    :class:`standoff_mj.world.rotors.RotorConstants` of a rotor-speed model (``ctrl`` and
    ``act`` in rad/s; :meth:`set_rotor_thrusts` maps newtons to speed), else ``None``.
    """

    def __init__(
        self,
        model: mujoco.MjModel | None = None,
        vehicle_body: str = "quadrotor",
        rotor_names: tuple[str, ...] = ROTOR_NAMES,
        target_body: str = "target",
        target_site: str = "target_center",
        camera: str = "gimbal",
        movers: dict | None = None,
        data: mujoco.MjData | None = None,
    ) -> None:
        self.model = m = model if model is not None else load_model()
        self.data = d = data if data is not None else mujoco.MjData(m)
        self.vehicle_body = vehicle_body

        def _id(kind: mujoco.mjtObj, name: str, what: str) -> int:
            i = mujoco.mj_name2id(m, kind, name)
            if i < 0:
                raise ValueError(f"model has no {what} named {name!r}")
            return i

        self.body_id = _id(mujoco.mjtObj.mjOBJ_BODY, vehicle_body, "body")
        jnt = free_joint_of(m, self.body_id)
        if jnt < 0:
            raise ValueError(f"body {vehicle_body!r} has no free joint")
        self._qadr = int(m.jnt_qposadr[jnt])
        self._vadr = int(m.jnt_dofadr[jnt])
        if len(rotor_names) != 4:
            raise ValueError(f"expected 4 rotor actuators, got {len(rotor_names)}: {rotor_names}")
        self.actuator_ids = tuple(
            _id(mujoco.mjtObj.mjOBJ_ACTUATOR, n, "rotor actuator") for n in rotor_names
        )
        lo = m.actuator_ctrlrange[list(self.actuator_ids), 0]
        hi = m.actuator_ctrlrange[list(self.actuator_ids), 1]
        speed_model = has_rotor_speed_model(m)
        if speed_model:
            lo = lo * 0.0  # the speed range is checked by RotorConstants
        if not np.all(m.actuator_ctrllimited[list(self.actuator_ids)]) or np.any(lo != 0.0):
            raise ValueError(f"rotor actuators must have ctrlrange [0, max], got {lo} .. {hi}")
        if not np.allclose(hi, hi[0]):
            raise ValueError(f"rotors must share one thrust limit, got {hi}")
        self._ctrl_slice = slice(min(self.actuator_ids), max(self.actuator_ids) + 1)
        if sorted(self.actuator_ids) != list(range(self._ctrl_slice.start, self._ctrl_slice.stop)):
            raise ValueError("rotor actuators must be consecutive in the model")

        tb = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, target_body)
        self.target_mocap = int(m.body_mocapid[tb]) if tb >= 0 else -1
        ts = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, target_site)
        self.target_center_offset = (
            tuple(float(v) for v in m.site_pos[ts]) if ts >= 0 else (0.0,) * 3
        )
        self.target_radius = float(m.site_size[ts, 0]) if ts >= 0 else 1.0
        self.camera_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, camera)

        self.dt = float(m.opt.timestep)
        self.mass = float(m.body_subtreemass[self.body_id])
        self.inertia_b = tuple(float(v) for v in m.body_inertia[self.body_id])
        self.gravity = float(-m.opt.gravity[2])
        self.rotors = (
            RotorConstants.from_model(m, self.actuator_ids, self.body_id) if speed_model else None
        )
        self.rotor_thrust_max = float(hi[0]) if self.rotors is None else self.rotors.thrust_max
        dyn = int(m.actuator_dyntype[self.actuator_ids[0]])
        filters = (int(mujoco.mjtDyn.mjDYN_FILTER), int(mujoco.mjtDyn.mjDYN_FILTEREXACT))
        self.motor_tau = (
            float(m.actuator_dynprm[self.actuator_ids[0], 0]) if dyn in filters else 0.0
        )
        self.allocation = allocation_matrix(m, self.actuator_ids, self.body_id)
        self.drag_coefficient = measure_drag_coefficient(m, self.body_id)
        self.drag_coefficient_vertical = measure_drag_coefficient(m, self.body_id, axis=2) + (
            self.rotors.plate_drag if self.rotors is not None else 0.0
        )
        self._key_hover = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "hover")

        # Views into MjData, fetched once: attribute access costs ~0.15 us per call.
        self._qpos = d.qpos
        self._qvel = d.qvel
        self._ctrl = d.ctrl
        self._mocap_pos = d.mocap_pos
        self._mocap_quat = d.mocap_quat
        self._a0 = self._ctrl_slice.start
        # Other mocap bodies with their own motion (``state(t)``; the look-alike cars of a
        # scene), moved with the target: (mocap id, motion).
        self._movers = []
        for name, motion in (movers or {}).items():
            b = _id(mujoco.mjtObj.mjOBJ_BODY, name, "body")
            if m.body_mocapid[b] < 0:
                raise ValueError(f"body {name!r} is not a mocap body")
            self._movers.append((int(m.body_mocapid[b]), motion))
        if self.rotors is not None:
            self._kt = self.rotors.thrust_coefficient
            self.set_rotor_thrusts = self._set_rotor_speeds  # the thrust-to-speed map

    # --- set-up -----------------------------------------------------------------
    def vehicle_constants(self) -> VehicleConstants:
        """Mass, gravity, total thrust limit and drag coefficient for the velocity loop."""
        r = self.rotors
        return VehicleConstants(
            mass=self.mass,
            gravity=self.gravity,
            thrust_max=4.0 * self.rotor_thrust_max,
            drag_coefficient=self.drag_coefficient,
            rotor_drag=0.0 if r is None else r.rotor_drag_hover(self.mass, self.gravity),
        )

    def reset(
        self,
        position_w: Vec3 = (0.0, 0.0, 10.0),
        yaw: float = 0.0,
        velocity_w: Vec3 = (0.0, 0.0, 0.0),
    ) -> None:
        """Reset to the hover keyframe (rotors at m g / 4, motors settled), then move it."""
        self.reset_world()
        self.place(position_w, yaw, velocity_w)
        mujoco.mj_forward(self.model, self.data)

    def reset_world(self) -> None:
        """The whole world (every vehicle sharing the data) to the hover keyframe."""
        m, d = self.model, self.data
        if self._key_hover >= 0:
            mujoco.mj_resetDataKeyframe(m, d, self._key_hover)
        else:
            mujoco.mj_resetData(m, d)

    def place(
        self,
        position_w: Vec3 = (0.0, 0.0, 10.0),
        yaw: float = 0.0,
        velocity_w: Vec3 = (0.0, 0.0, 0.0),
    ) -> None:
        """Put this vehicle at ``position_w`` [m], level facing ``yaw`` [rad], moving at
        ``velocity_w`` [m/s] (world ENU); call ``mj_forward`` after the last one."""
        d = self.data
        q, v = self._qadr, self._vadr
        d.qpos[q : q + 3] = position_w
        d.qpos[q + 3 : q + 7] = quat_from_yaw(yaw)
        d.qvel[v : v + 3] = velocity_w
        d.qvel[v + 3 : v + 6] = 0.0

    def set_wind(self, wind_w: Vec3) -> None:
        """Steady wind, world ENU [m/s]; drag acts on velocity relative to it."""
        self.model.opt.wind[:] = wind_w

    # --- hot path ---------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulation time [s]."""
        return self.data.time

    def attitude(self) -> tuple[Quat, Vec3]:
        """(quat_wb wxyz, rate_b [rad/s] FLU), the inner loops' inputs."""
        q = self._qpos[self._qadr + 3 : self._qadr + 7].tolist()
        w = self._qvel[self._vadr + 3 : self._vadr + 6].tolist()
        return (q[0], q[1], q[2], q[3]), (w[0], w[1], w[2])

    def attitude_views(self) -> tuple[np.ndarray, np.ndarray]:
        """Live views of (quat_wb wxyz, rate_b [rad/s] FLU) in ``data``: what
        :meth:`attitude` copies, for a loop that reads them every inner tick (their
        ``tolist()`` skips the slicing)."""
        a, v = self._qadr, self._vadr
        return self._qpos[a + 3 : a + 7], self._qvel[v + 3 : v + 6]

    def state(self) -> VehicleState:
        """Full rigid-body state (free joint: linear velocity world, angular body)."""
        q = self._qpos[self._qadr : self._qadr + 7].tolist()
        v = self._qvel[self._vadr : self._vadr + 6].tolist()
        return VehicleState(
            self.data.time,
            (q[0], q[1], q[2]),
            (v[0], v[1], v[2]),
            (q[3], q[4], q[5], q[6]),
            (v[3], v[4], v[5]),
        )

    def rotor_ctrl_view(self) -> tuple[np.ndarray, float]:
        """A live view of the rotors' ``ctrl`` entries and the thrust coefficient kT
        [N/(rad/s)^2] of the thrust-to-command map :meth:`set_rotor_thrusts` applies: 0 for
        thrust commands [N] (the force-lag model), kT for speed commands sqrt(T / kT)
        [rad/s] (a rotor-speed model); for a compiled inner loop to write in place."""
        return self._ctrl[self._ctrl_slice], (self._kt if self.rotors is not None else 0.0)

    def set_rotor_thrusts(self, f: tuple[float, float, float, float]) -> None:
        """Rotor thrust commands [N], in rotor order; the motor lag acts on them."""
        c, a = self._ctrl, self._a0
        c[a] = f[0]
        c[a + 1] = f[1]
        c[a + 2] = f[2]
        c[a + 3] = f[3]

    def _set_rotor_speeds(self, f: tuple[float, float, float, float]) -> None:
        """Rotor-speed model: thrust commands [N] -> speed commands sqrt(T / kT) [rad/s]
        (static map; MuJoCo clips them to [idle, max])."""
        c, a, kt = self._ctrl, self._a0, self._kt
        c[a] = math.sqrt(f[0] / kt) if f[0] > 0.0 else 0.0
        c[a + 1] = math.sqrt(f[1] / kt) if f[1] > 0.0 else 0.0
        c[a + 2] = math.sqrt(f[2] / kt) if f[2] > 0.0 else 0.0
        c[a + 3] = math.sqrt(f[3] / kt) if f[3] > 0.0 else 0.0

    def rotor_commands(self) -> np.ndarray:
        """Current rotor commands [N] (copy; a rotor-speed model's as static thrust kT u^2)."""
        u = self._ctrl[self._ctrl_slice].copy()
        if self.rotors is not None:
            u = self._kt * np.clip(u, self.rotors.speed_idle, self.rotors.speed_max) ** 2
        return u

    def set_target(self, position_w: Vec3, yaw: float) -> None:
        """Move the kinematic target body (mocap) to ``position_w`` facing ``yaw``."""
        if self.target_mocap < 0:
            return
        p = self._mocap_pos[self.target_mocap]
        p[0], p[1], p[2] = position_w
        qq = self._mocap_quat[self.target_mocap]
        qq[0], _, _, qq[3] = quat_from_yaw(yaw)
        if self._movers:
            t = self.data.time
            for mid, motion in self._movers:
                st = motion.state(t)
                self._mocap_pos[mid] = st.position_w
                self._mocap_quat[mid] = quat_from_yaw(st.yaw)

    def step(self, nstep: int = 1) -> None:
        """Advance the physics by ``nstep`` steps in C."""
        mujoco.mj_step(self.model, self.data, nstep)

    def diverged(self) -> str | None:
        """A reason string if MuJoCo flagged instability or the state is not finite."""
        d = self.data
        bad = int(d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number)
        if bad:
            return f"MuJoCo reported unstable accelerations (mjWARN_BADQACC x{bad})"
        if not (np.isfinite(self._qpos).all() and np.isfinite(self._qvel).all()):
            return "state is not finite"
        return None
