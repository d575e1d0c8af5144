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

from standoff_mj.jit import kernel_set

__all__ = [
    "geom_semiaxes",
    "ellipsoid_fluid_local",
    "compiled",
    "fluid_geoms",
    "body_fluid_qfrc",
    "FleetAir",
]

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


def ellipsoid_fluid_local(
    lvel: np.ndarray,
    density: float,
    viscosity: float,
    size: np.ndarray,
    fluid: np.ndarray,
    out: np.ndarray,
) -> None:
    """MuJoCo's ellipsoid fluid wrench on one geom, in the geom's frame, into ``out``.

    lvel (6,): [angular rad/s, linear m/s] of the geom frame relative to the air, geom axes;
    density [kg/m^3], viscosity [Pa s]; size (3,): the semi-axes [m]; fluid (12,): the
    geom's ``geom_fluid`` row (interaction, blunt, slender, angular drag, Kutta, Magnus,
    virtual mass (3) [m^3], virtual inertia (3) [m^5]). out (6,): [torque N m, force N],
    geom axes (``mj_addedMassForces`` + ``mj_viscousForces`` of MuJoCo's
    ``engine_passive.c``, scaled by the interaction coefficient). Plain floats: a kernel
    (:func:`compiled`).
    """
    wx, wy, wz = lvel[0], lvel[1], lvel[2]
    vx, vy, vz = lvel[3], lvel[4], lvel[5]
    blunt, slender, ang, kutta, magnus = fluid[1], fluid[2], fluid[3], fluid[4], fluid[5]
    s0, s1, s2 = size[0], size[1], size[2]
    # Added mass (potential flow): the fluid carried with the body.
    plx, ply, plz = density * fluid[6] * vx, density * fluid[7] * vy, density * fluid[8] * vz
    pax, pay, paz = density * fluid[9] * wx, density * fluid[10] * wy, density * fluid[11] * wz
    tx = (ply * vz - plz * vy) + (pay * wz - paz * wy)
    ty = (plz * vx - plx * vz) + (paz * wx - pax * wz)
    tz = (plx * vy - ply * vx) + (pax * wy - pay * wx)
    fx = ply * wz - plz * wy
    fy = plz * wx - plx * wz
    fz = plx * wy - ply * wx
    # Lift and drag.
    volume = 4.0 / 3.0 * math.pi * s0 * s1 * s2
    d_max = max(max(s0, s1), s2)
    d_min = min(min(s0, s1), s2)
    d_mid = s0 + s1 + s2 - d_max - d_min
    a_max = math.pi * d_max * d_mid
    mg = magnus * density * volume
    mfx, mfy, mfz = (wy * vz - wz * vy) * mg, (wz * vx - wx * vz) * mg, (wx * vy - wy * vx) * mg
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    inv_speed = 1.0 / speed if speed > _MINVAL else 0.0
    ux, uy, uz = vx * inv_speed, vy * inv_speed, vz * inv_speed
    inv_dmax = 1.0 / d_max if d_max > _MINVAL else 0.0
    n0, n1, n2 = s0 * inv_dmax, s1 * inv_dmax, s2 * inv_dmax
    a_raw = (n1 * n2) * (n1 * n2)
    b_raw = (n2 * n0) * (n2 * n0)
    c_raw = (n0 * n1) * (n0 * n1)
    proj_num = a_raw * ux * ux + b_raw * uy * uy + c_raw * uz * uz
    inv_proj = 1.0 / proj_num if proj_num > _MINVAL else 0.0
    a_, b_, c_ = a_raw * inv_proj, b_raw * inv_proj, c_raw * inv_proj
    proj_denom = a_ * a_ * ux * ux + b_ * b_ * uy * uy + c_ * c_ * uz * uz
    a_proj = math.pi * d_max * d_max * math.sqrt(proj_num * proj_denom)
    nx, ny, nz = a_ * ux, b_ * uy, c_ * uz
    cos_alpha = 1.0 / proj_denom if proj_denom > _MINVAL else 0.0
    kc = kutta * density * cos_alpha * a_proj
    cx, cy, cz = (ny * vz - nz * vy) * kc, (nz * vx - nx * vz) * kc, (nx * vy - ny * vx) * kc
    kfx, kfy, kfz = cy * vz - cz * vy, cz * vx - cx * vz, cx * vy - cy * vx
    eq_d = 2.0 / 3.0 * (s0 + s1 + s2)
    lin_visc_force = 3.0 * math.pi * eq_d
    lin_visc_torque = math.pi * eq_d * eq_d * eq_d
    i_max = 8.0 / 15.0 * math.pi * d_mid * (d_max * d_max) * (d_max * d_max)
    m0 = max(s1, s2)
    m1 = max(s2, s0)
    m2 = max(s0, s1)
    ii0 = 8.0 / 15.0 * math.pi * s0 * (m0 * m0) * (m0 * m0)
    ii1 = 8.0 / 15.0 * math.pi * s1 * (m1 * m1) * (m1 * m1)
    ii2 = 8.0 / 15.0 * math.pi * s2 * (m2 * m2) * (m2 * m2)
    mx = wx * (ang * ii0 + slender * (i_max - ii0))
    my = wy * (ang * ii1 + slender * (i_max - ii1))
    mz = wz * (ang * ii2 + slender * (i_max - ii2))
    drag_lin = viscosity * lin_visc_force + density * speed * (
        a_proj * blunt + slender * (a_max - a_proj)
    )
    drag_ang = viscosity * lin_visc_torque + density * math.sqrt(mx * mx + my * my + mz * mz)
    k = fluid[0]
    out[0] = k * (tx - drag_ang * wx)
    out[1] = k * (ty - drag_ang * wy)
    out[2] = k * (tz - drag_ang * wz)
    out[3] = k * (fx + mfx + kfx - drag_lin * vx)
    out[4] = k * (fy + mfy + kfy - drag_lin * vy)
    out[5] = k * (fz + mfz + kfz - drag_lin * vz)


@kernel_set
def compiled(numba) -> dict:
    """:func:`ellipsoid_fluid_local` compiled by numba, once per process, where a
    :class:`FleetAir` is built (:mod:`standoff_mj.jit`)."""
    f, v = numba.float64, numba.float64[::1]
    return {ellipsoid_fluid_local: numba.void(v, f, f, v, v, v)}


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
    wind_ref_w=None,
    fn=None,
) -> np.ndarray:
    """Add the fluid model's generalized force on ``body_id`` [N, N m] at wind ``wind_w``
    [m/s, world ENU] into ``out`` (nv,), from the positions and velocities in ``data``
    (after ``mj_forward`` or a step): what MuJoCo's ``qfrc_fluid`` holds for the body when
    option/wind is ``wind_w``. With ``wind_ref_w``: the force at ``wind_w`` minus the force
    at ``wind_ref_w`` (one ``mj_applyFT`` of the difference: it is linear in the wrench).
    fn: the kernel (:func:`ellipsoid_fluid_local` or its compiled twin; default the
    interpreted one)."""
    fn = ellipsoid_fluid_local if fn is None else fn
    lvel, lv2 = np.zeros(6), np.zeros(6)
    lf, lf2 = np.zeros(6), np.zeros(6)
    wind = np.asarray(wind_w, dtype=float)
    rho, mu = float(model.opt.density), float(model.opt.viscosity)
    for g in geoms:
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_GEOM, g, lvel, 1)
        rot = data.geom_xmat[g].reshape(3, 3)
        size = np.array(geom_semiaxes(int(model.geom_type[g]), model.geom_size[g]))
        fl = np.ascontiguousarray(model.geom_fluid[g])
        if wind_ref_w is not None:
            lv2[:] = lvel
            lv2[3:] -= rot.T @ np.asarray(wind_ref_w, dtype=float)
            fn(lv2, rho, mu, size, fl, lf2)
        lvel[3:] -= rot.T @ wind  # the wind in geom axes (a pure translation)
        fn(lvel, rho, mu, size, fl, lf)
        if wind_ref_w is not None:
            lf -= lf2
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
        self._fn = compiled().ellipsoid_fluid_local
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
            q = self._scratch
            q[dofs] = 0.0
            body_fluid_qfrc(m, d, s.body_id, self._geoms[i], wi, q, w0, self._fn)
            d.qfrc_applied[dofs] = q[dofs]
