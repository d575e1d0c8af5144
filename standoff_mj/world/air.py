"""Each vehicle's own air: the wind it flies in and the drag that wind gives it.

MuJoCo has one wind (``option/wind``) for the whole world; its fluid model integrates each
body's drag against it every physics step. In a fleet each vehicle has its own wind
(turbulence correlated by separation, shear at its own height,
:class:`standoff_mj.world.wind.WindField`). :class:`FleetAir` carries it:

* ``option/wind`` is vehicle 0's wind, so vehicle 0's drag is MuJoCo's, every step;
* vehicle i >= 1 flies in ``wind_w[i]`` = option/wind + ``offset_w[i]``: MuJoCo's fluid model
  gives its drag against option/wind every step, and FleetAir adds, at its rate, the
  difference F(v - wind_w[i]) - F(v - option/wind) as a generalized force
  (``qfrc_applied``, which nothing else writes), held until its next update. The
  difference is what separates two vehicles' winds (a fraction of the turbulence, not the
  drag), so holding it for one wind interval costs a second-order error;
* each vehicle's rotor block reads ``wind_w[i]`` (:class:`standoff_mj.world.rotors.
  RotorSpeedModel`'s ``wind_w``).

F is MuJoCo's ellipsoid fluid model (``fluidshape="ellipsoid"`` geoms: added mass, blunt
and slender drag, angular drag, Kutta and Magnus lift, Stokes viscous terms), replicated
in :func:`ellipsoid_fluid_local` from MuJoCo's ``engine_passive.c`` and tested against
``qfrc_fluid`` (tests/test_air.py). Writers of the wind (the wind field, a gust fault)
write option/wind and the offsets; FleetAir runs after them in the tick.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

__all__ = ["geom_semiaxes", "ellipsoid_fluid_local", "fluid_geoms", "body_fluid_qfrc", "FleetAir"]

_MINVAL = 1e-15  # MuJoCo's mjMINVAL


def geom_semiaxes(geom_type: int, size) -> tuple[float, float, float]:
    """The semi-axes [m] of the ellipsoid MuJoCo's fluid model puts in a geom
    (``mju_geomSemiAxes``)."""
    g = mujoco.mjtGeom
    if geom_type == g.mjGEOM_SPHERE:
        return (size[0], size[0], size[0])
    if geom_type == g.mjGEOM_CAPSULE:
        return (size[0], size[0], size[1] + size[0])
    if geom_type == g.mjGEOM_CYLINDER:
        return (size[0], size[0], size[1])
    return (size[0], size[1], size[2])


def ellipsoid_fluid_local(lvel, density: float, viscosity: float, semiaxes, fluid) -> np.ndarray:
    """MuJoCo's ellipsoid fluid wrench on one geom, in the geom's frame.

    lvel (6,): [angular rad/s, linear m/s] of the geom frame relative to the air, geom axes;
    density [kg/m^3], viscosity [Pa s]; semiaxes (3,) [m]; fluid (12,): the geom's
    ``geom_fluid`` row (interaction, blunt, slender, angular drag, Kutta, Magnus, virtual
    mass (3) [m^3], virtual inertia (3) [m^5]). Returns [torque N m, force N] (6,), geom
    axes (``mj_addedMassForces`` + ``mj_viscousForces``, scaled by the interaction
    coefficient).
    """
    w = np.asarray(lvel[:3], dtype=float)
    v = np.asarray(lvel[3:], dtype=float)
    interaction, blunt, slender, ang, kutta, magnus = (float(x) for x in fluid[:6])
    vmass = np.asarray(fluid[6:9], dtype=float)
    vinertia = np.asarray(fluid[9:12], dtype=float)
    size = np.asarray(semiaxes, dtype=float)
    out = np.zeros(6)
    # Added mass (potential flow): the fluid carried with the body.
    p_lin = density * vmass * v
    p_ang = density * vinertia * w
    out[:3] += np.cross(p_lin, v) + np.cross(p_ang, w)
    out[3:] += np.cross(p_lin, w)
    # Lift and drag.
    volume = 4.0 / 3.0 * math.pi * size[0] * size[1] * size[2]
    d_max, d_min = float(size.max()), float(size.min())
    d_mid = float(size.sum()) - d_max - d_min
    a_max = math.pi * d_max * d_mid
    magnus_force = np.cross(w, v) * (magnus * density * volume)
    speed = float(np.linalg.norm(v))
    vu = v * (1.0 / speed if speed > _MINVAL else 0.0)
    s = size * (1.0 / d_max if d_max > _MINVAL else 0.0)
    raw = np.array([(s[1] * s[2]) ** 2, (s[2] * s[0]) ** 2, (s[0] * s[1]) ** 2])
    proj_num = float(raw @ (vu * vu))
    abc = raw * (1.0 / proj_num if proj_num > _MINVAL else 0.0)
    proj_denom = float((abc * abc) @ (vu * vu))
    a_proj = math.pi * d_max * d_max * math.sqrt(proj_num * proj_denom)
    norm = abc * vu
    cos_alpha = 1.0 / proj_denom if proj_denom > _MINVAL else 0.0
    circ = np.cross(norm, v) * (kutta * density * cos_alpha * a_proj)
    kutta_force = np.cross(circ, v)
    eq_d = 2.0 / 3.0 * float(size.sum())
    lin_visc_force = 3.0 * math.pi * eq_d
    lin_visc_torque = math.pi * eq_d**3
    i_max = 8.0 / 15.0 * math.pi * d_mid * d_max**4
    ii = np.array(
        [8.0 / 15.0 * math.pi * size[j] * max(size[(j + 1) % 3], size[(j + 2) % 3]) ** 4
         for j in range(3)]
    )  # fmt: skip
    mom = w * (ang * ii + slender * (i_max - ii))
    drag_lin = viscosity * lin_visc_force + density * speed * (
        a_proj * blunt + slender * (a_max - a_proj)
    )
    drag_ang = viscosity * lin_visc_torque + density * float(np.linalg.norm(mom))
    out[:3] -= drag_ang * w
    out[3:] += magnus_force + kutta_force - drag_lin * v
    return interaction * out


def fluid_geoms(model: mujoco.MjModel, body_id: int) -> tuple[int, ...]:
    """The body's geoms in MuJoCo's ellipsoid fluid model (``geom_fluid[:, 0] > 0``);
    ``ValueError`` if it has none (MuJoCo would give it the inertia-box model instead)."""
    a, n = int(model.body_geomadr[body_id]), int(model.body_geomnum[body_id])
    out = tuple(g for g in range(a, a + n) if model.geom_fluid[g, 0] > 0)
    if not out:
        raise ValueError(
            f"body {model.body(body_id).name!r} has no fluidshape='ellipsoid' geom: per-vehicle "
            "air replicates MuJoCo's ellipsoid fluid model only"
        )
    return out


def body_fluid_qfrc(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    body_id: int,
    geoms: Sequence[int],
    wind_w,
    out: np.ndarray,
) -> np.ndarray:
    """Add the fluid model's generalized force on ``body_id`` [N, N m] at wind ``wind_w``
    [m/s, world ENU] into ``out`` (nv,), from the positions and velocities in ``data``
    (after ``mj_forward`` or a step); what MuJoCo's ``qfrc_fluid`` holds for the body when
    option/wind is ``wind_w``."""
    lvel = np.zeros(6)
    wind = np.asarray(wind_w, dtype=float)
    for g in geoms:
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_GEOM, g, lvel, 1)
        rot = data.geom_xmat[g].reshape(3, 3)
        lvel[3:] -= rot.T @ wind  # the wind in geom axes (a pure translation)
        size = geom_semiaxes(int(model.geom_type[g]), model.geom_size[g])
        lf = ellipsoid_fluid_local(
            lvel, float(model.opt.density), float(model.opt.viscosity), size, model.geom_fluid[g]
        )
        mujoco.mj_applyFT(model, data, rot @ lf[3:], rot @ lf[:3], data.geom_xpos[g], body_id,
                          out)  # fmt: skip
    return out


class FleetAir:
    """World block: every vehicle's own wind reaches its drag and its rotors (module
    docstring).

    sims: one :class:`standoff_mj.world.physics.Simulation` per vehicle, sharing a world;
    rate_hz [Hz]: the update rate of the held drag difference (the wind field's).
    ``offset_w`` (N, 3) [m/s, world ENU]: vehicle i's wind minus option/wind (row 0 stays
    zero), written by the wind field; ``wind_w[i]`` (3,): vehicle i's wind, live (vehicle
    0's is option/wind itself).
    """

    def __init__(self, sims: Sequence, rate_hz: float) -> None:
        if len(sims) < 2:
            raise ValueError(f"FleetAir needs a fleet (2 or more vehicles), got {len(sims)}")
        self.sims = tuple(sims)
        self.rate_hz = float(rate_hz)
        m = self.model = sims[0].model
        self.data = sims[0].data
        self.offset_w = np.zeros((len(sims), 3))
        self.wind_w = [m.opt.wind] + [m.opt.wind.copy() for _ in sims[1:]]
        self._geoms = [fluid_geoms(m, s.body_id) for s in sims]
        self._scratch = np.zeros(m.nv)
        self._tmp = np.zeros(m.nv)
        self.reset()

    def reset(self) -> None:
        self.offset_w[:] = 0.0
        for i in range(1, len(self.sims)):
            self.wind_w[i][:] = self.model.opt.wind
            s = self.sims[i]
            self.data.qfrc_applied[s._vadr : s._vadr + 6] = 0.0

    def update(self, t: float | None = None) -> None:
        m, d = self.model, self.data
        w0 = m.opt.wind
        for i in range(1, len(self.sims)):
            s = self.sims[i]
            wi = self.wind_w[i]
            wi[:] = w0 + self.offset_w[i]
            dofs = slice(s._vadr, s._vadr + 6)
            if not self.offset_w[i].any():
                d.qfrc_applied[dofs] = 0.0
                continue
            own, ref = self._scratch, self._tmp
            own[dofs] = 0.0
            ref[dofs] = 0.0
            body_fluid_qfrc(m, d, s.body_id, self._geoms[i], wi, own)
            body_fluid_qfrc(m, d, s.body_id, self._geoms[i], w0, ref)
            d.qfrc_applied[dofs] = own[dofs] - ref[dofs]
