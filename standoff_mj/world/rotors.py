"""Rotor-speed dynamics and rotor aerodynamics (``models/quadrotor_rotors.xml``).

MuJoCo integrates each rotor's speed: the actuator's activation ``act = omega`` [rad/s] is a
first-order filter (``filterexact``, ``actearly``) towards ``ctrl`` = the commanded speed,
and its force is ``gain * act`` along the rotor axis with the reaction torque ``km`` times
it (the gear). Between two motor commands ``ctrl`` is held, so the filter moves one way
only; :class:`RotorSpeedModel` then sets, once per command interval of ``n`` physics
steps:

* with ``thrust_map = "inflow"``, the speed command to the one that gives the commanded
  thrust at the rotor's current airspeed;
* ``dynprm`` to the spin-up or spin-down time constant that applies (exact asymmetric
  first-order dynamics);
* ``gain = kT * mean(omega)`` over the interval, from the filter's exact discrete solution,
  so that the static thrust impulse ``kT sum(omega_k^2) dt`` of the interval is exact up to
  the variance of omega within it (zero at a steady speed);
* on the body (``xfrc_applied``, world frame, at the centre of mass): the change of thrust
  with the airflow through the rotor, ``kT omega_i^2 (f_i - 1)`` along body z at rotor i,
  with ``f`` the thrust ratio of blade-element + momentum theory (:func:`thrust_ratio`:
  uniform inflow, Glauert's induced velocity in forward flight); rotor drag in the rotor
  plane ``-kd omega_i v_air_i,xy`` (body FLU, ``v_air_i`` the airspeed at rotor i including
  ``w_b x r_i``; RotorPy's and PX4's form); their moments about the centre of mass; the
  reaction torque of rotor acceleration ``s_i J_r d(omega_i)/dt`` about body z; the rotors'
  gyroscopic torque ``-w_b x H``, ``H = sum(-s_i J_r omega_i) z_b``; and the airframe's
  flat-plate drag normal to body z, ``-k_plate |v_air| v_air_z z_b`` (the vertical part of
  the anisotropic body drag; MuJoCo's sphere gives the isotropic part per step).

The thrust ratio is solved once per interval at the rotors' mean speed and the vehicle's
airspeed (Newton, warm-started), and carried to each rotor to first order: in its speed
(``f ~ (omega / omega_mean)^p``) and in its own axial airspeed (the rotor's
``(w_b x r_i)_z``: the inflow damping of roll and pitch). docs/rotors-and-air.md derives
it and states the error of the expansion.

Every constant is read from the MJCF's ``<custom>`` numerics and actuators
(:class:`RotorConstants`). Commands stay in newtons: :meth:`RotorConstants.speed_for_thrust`
is the static thrust-to-speed map that :class:`standoff_mj.world.physics.Simulation`
applies to the mixer's output.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from standoff_mj.control.throttle import battery_scale
from standoff_mj.world import rotor_kernel as rk
from standoff_mj.world.blade_element import thrust_ratio
from standoff_mj.world.power import PowerConstants, fit_thrust_curve, px4_soc
from standoff_mj.world.rotor_constants import RotorConstants, has_rotor_speed_model

__all__ = [
    "RotorConstants",
    "RotorSpeedModel",
    "has_rotor_speed_model",
    "thrust_ratio",
]

THRUST_MAPS = ("inflow", "static", "esc")

# The power train's log columns (thrust_map = "esc"): throttle [0-1] and mean motor current
# [A] per rotor over the command interval, the pack's terminal voltage [V] and current [A],
# its true state of charge and the flight controller's estimate [0-1].
_POWER_COLUMNS = {"throttle": (4,), "motor_current": (4,), "battery_voltage": (),
                  "battery_current": (), "battery_soc": (), "battery_soc_est": ()}  # fmt: skip


class RotorSpeedModel:
    """World block: the rotor-speed model's per-interval update (module docstring).

    sim: a :class:`standoff_mj.world.physics.Simulation` of a rotor-speed model; rate_hz:
    the motor-command rate (the controller's inner rate: every command must be followed by
    an update at the same step); tau_up, tau_down [s]: overrides of the model's time
    constants (``None``: the model's); thrust_map: ``inflow`` (the motor controller turns a
    thrust command into the speed that gives it at the rotor's current airspeed, as a
    thrust-controlled drive would), ``static`` (speed = sqrt(T / kT), still-air map: the
    thrust then changes with the airflow and the cascade must make it up) or ``esc`` (the
    power train of :mod:`standoff_mj.world.power`: PX4's thrust-to-throttle map, ESC, motor,
    battery; the time constants then come from the motor, not ``tau_up`` / ``tau_down``);
    battery_soc: the pack's start charge [0-1] and thrust_model_factor: PX4's THR_MDL_FAC
    (``None``: the thrust-stand fit), both for ``esc`` only. With ``esc`` the log also has
    the power train's columns (``_POWER_COLUMNS``). wind_w: a live (3,) array of the
    vehicle's own wind [m/s, world ENU] (a fleet's :class:`standoff_mj.world.air.FleetAir`
    ``wind_w[i]``; ``None``: ``option/wind``). Runs after the controller in the tick.
    Log columns: ``rotor_speed`` [rad/s] (4,), ``vortex_ring`` (1.0 while descending faster
    than 0.5 v_h along world z with less than v_h of horizontal airspeed, v_h the hover
    induced velocity: the vortex-ring regime the thrust model cannot represent; there the
    thrust ratio holds the value of an axial descent at 0.5 v_h). ``vortex_ring_time`` [s]
    counts the time spent in it (a run's warning).
    """

    log_columns = {"rotor_speed": (4,), "vortex_ring": ()}

    def __init__(
        self,
        sim,
        rate_hz: float,
        tau_up: float | None = None,
        tau_down: float | None = None,
        thrust_map: str = "inflow",
        battery_soc: float = 1.0,
        thrust_model_factor: float | None = None,
        wind_w: np.ndarray | None = None,
    ):
        c = sim.rotors
        if c is None:
            raise ValueError("RotorSpeedModel needs a model with the rotor-speed constants")
        self.sim, self.constants = sim, c
        if thrust_map not in THRUST_MAPS:
            raise ValueError(
                f"rotors.thrust_map: must be one of {', '.join(THRUST_MAPS)}, got {thrust_map!r}"
            )
        self.thrust_map = thrust_map
        self.power: PowerConstants | None = None
        if thrust_map == "esc":
            self.power = PowerConstants.from_model(sim.model)
            if not (math.isfinite(battery_soc) and 0.0 < battery_soc <= 1.0):
                raise ValueError(f"rotors.battery_soc: must be in (0, 1], got {battery_soc!r}")
            self.log_columns = {**type(self).log_columns, **_POWER_COLUMNS}
        self.battery_soc0 = float(battery_soc)
        self.rate_hz = float(rate_hz)
        self.tau_up = c.tau_up if tau_up is None else float(tau_up)
        self.tau_down = c.tau_down if tau_down is None else float(tau_down)
        for name, v in (("tau_up", self.tau_up), ("tau_down", self.tau_down)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"rotors.{name}: must be > 0 s, got {v!r}")
        dt = sim.dt
        n = max(1, int(round(1.0 / (self.rate_hz * dt))))
        self.n_steps, self.h = n, n * dt

        def factors(tau: float) -> tuple[float, float, float]:
            e1 = math.exp(-dt / tau)
            en = e1**n
            # Mean of act_1..act_n (actearly: step k's force uses act_{k+1}) relative to
            # the distance from the command: e1 (1 - e1^n) / (n (1 - e1)).
            return tau, en, e1 * (1.0 - en) / (n * (1.0 - e1))

        self._up, self._down = factors(self.tau_up), factors(self.tau_down)
        m, d = sim.model, sim.data
        a0 = sim._ctrl_slice.start
        ad = [int(m.actuator_actadr[a]) for a in sim.actuator_ids]
        if ad != list(range(ad[0], ad[0] + 4)):
            raise ValueError(f"rotor activations must be consecutive, got addresses {ad}")
        # Views into MuJoCo's arrays, fetched once: the kernel reads and writes them in place.
        self._act_v = d.act[ad[0] : ad[0] + 4]
        self._ctrl_v = d.ctrl[a0 : a0 + 4]
        self._dyn_v = m.actuator_dynprm[a0 : a0 + 4, 0]
        self._gain_v = m.actuator_gainprm[a0 : a0 + 4, 0]
        self._xfrc = d.xfrc_applied[sim.body_id]
        self._xmat = d.xmat[sim.body_id]
        j = sim._vadr
        self._qvel_v = d.qvel[j : j + 6]
        self._wind = m.opt.wind if wind_w is None else wind_w
        if self._wind.shape != (3,) or self._wind.dtype != np.float64:
            raise ValueError(f"wind_w must be a (3,) float64 array, got {self._wind!r}")
        w_h = c.speed_for_thrust(sim.mass * sim.gravity / 4.0)
        self.v_h = c.induced_velocity(c.thrust_coefficient * w_h**2, float(m.opt.density))
        # The kernel's constants (rotor_kernel.K, generated from RotorConstants and
        # PowerConstants) and state (rotor_kernel.ST).
        self.thrust_ref, self.thrust_model_factor = 0.0, 0.0
        esc: dict = {"power": None}
        if self.power is not None:
            pw = self.power
            t_ref, fac = fit_thrust_curve(pw, c.thrust_coefficient, c.km, c.speed_max)
            if thrust_model_factor is not None:
                fac = float(thrust_model_factor)
            self.thrust_ref, self.thrust_model_factor = t_ref, fac
            if len(pw.ocv) != rk.N_OCV:
                raise ValueError(f"battery_ocv must hold {rk.N_OCV} values, got {len(pw.ocv)}")
            esc = dict(
                power=pw, torque_constant=pw.torque_constant, charge_as=3600.0 * pw.capacity_ah,
                rc_decay=math.exp(-self.h / (pw.r1 * pw.c1)) if pw.r1 > 0 else 0.0,
                filter_alpha=1.0 - math.exp(-self.h / pw.filter_s), ocv=pw.ocv, esc=1.0,
                dt=dt, substeps=float(n), kq=c.km * c.thrust_coefficient, thrust_ref=t_ref,
                thrust_factor=fac,
            )  # fmt: skip
        k = rk.K.pack(
            rotor=c, up=self._up, down=self._down,
            st=0.5 * c.blade_lift * c.blade_pitch, hs=0.25 * c.blade_lift, ct0=c.static_ct,
            jr_h=c.inertia / self.h, vh=self.v_h, vax_min=-0.5 * self.v_h, h=self.h,
            inflow=1.0 if thrust_map == "inflow" and self.power is None else 0.0, **esc,
        )  # fmt: skip
        self._k = k
        self._rot = np.array(
            [(*r, s) for r, s in zip(c.positions_b, c.spin, strict=True)], dtype=float
        )
        self._st = rk.ST.zeros()
        # The kernel bound to its arrays once: a tick is one call, no attribute lookups.
        self._call = functools.partial(
            rk.compiled().interval_update, self._ctrl_v, self._act_v, self._xmat,
            self._qvel_v, self._wind, self._dyn_v, self._gain_v, self._xfrc, self._k,
            self._rot, self._st,
        )  # fmt: skip
        self.reset()

    def reset(self) -> None:
        """Clear the applied aerodynamic wrench, the inflow state and the vortex-ring flag."""
        self._xfrc[:] = 0.0
        st = self._st
        st[:] = 0.0
        st[rk.S_W : rk.S_W + 4] = self._act_v  # mean speeds: the state's until the first update
        st[rk.S_F] = 1.0  # S_LI = 0: the first interval starts the inflow from hover's
        if self.power is not None:
            self._reset_battery(self.battery_soc0)

    def _reset_battery(self, soc: float) -> None:
        """The pack at ``soc`` settled at the hover current (the vehicle starts in hover):
        the RC pair charged, the flight controller's filters at the measured values."""
        pw, k, st = self.power, self._k, self._st
        kt, kq = pw.torque_constant, k[rk.K_KQ]
        w = float(np.mean(self._act_v))
        i_m = (kq * w * w / kt) + pw.noload_current  # the torque current of a held speed
        vb = pw.open_circuit_voltage(soc)
        for _ in range(20):  # fixed point: the pack current depends on its voltage
            thr = min(1.0, (kt * w + pw.resistance * i_m) / vb)
            ib = 4.0 * thr * i_m + pw.aux_current
            vb = pw.open_circuit_voltage(soc) - (pw.r0 + pw.r1) * ib
        st[rk.S_U : rk.S_U + 4] = thr
        st[rk.S_I : rk.S_I + 4] = i_m
        st[rk.S_SOC], st[rk.S_IB], st[rk.S_VB] = soc, ib, vb
        st[rk.S_V1] = pw.r1 * ib
        st[rk.S_VF], st[rk.S_IF] = vb, ib
        vc = (vb + ib * pw.r_internal) / pw.cells
        st[rk.S_SOCE] = px4_soc(vc, pw.v_empty, pw.v_charged)
        st[rk.S_SCALE] = battery_scale(vc, pw.v_empty, pw.v_charged)

    def set_state_of_charge(self, soc: float) -> None:
        """Set the pack's state of charge [0-1] now (a fault: the charge is gone; the RC
        pair and the flight controller's filters carry on)."""
        if self.power is None:
            raise ValueError("set_state_of_charge needs rotors.thrust_map = 'esc'")
        self._st[rk.S_SOC] = float(soc)

    @property
    def battery(self) -> dict[str, float] | None:
        """The pack now: ``voltage`` [V], ``current`` [A], ``soc`` (true) and ``soc_estimate``
        (the flight controller's) [0-1], ``scale`` (PX4's thrust scale); None without the
        power train."""
        if self.power is None:
            return None
        st = self._st
        return {"voltage": float(st[rk.S_VB]), "current": float(st[rk.S_IB]),
                "soc": float(st[rk.S_SOC]), "soc_estimate": float(st[rk.S_SOCE]),
                "scale": float(st[rk.S_SCALE])}  # fmt: skip

    @property
    def warning(self) -> str | None:
        """A line for the run's warnings once the vortex-ring regime was entered, else None."""
        if self.vortex_ring_time <= 0.0:
            return None
        return (
            f"vortex-ring regime entered for {self.vortex_ring_time:.2f} s (descent faster than "
            f"{0.5 * self.v_h:.2f} m/s with under {self.v_h:.2f} m/s of horizontal airspeed): "
            "the rotor thrust model does not represent it (control.velocity.descent_rate_max)"
        )

    def log_row(self, t: float) -> tuple:
        w = self._act_v.tolist()
        st = self._st
        if self.power is None:
            return (w[0], w[1], w[2], w[3], float(st[rk.S_VR]))
        return (w[0], w[1], w[2], w[3], float(st[rk.S_VR]),
                *st[rk.S_U : rk.S_U + 8].tolist(), *st[rk.S_VB : rk.S_VB + 1].tolist(),
                float(st[rk.S_IB]), float(st[rk.S_SOC]), float(st[rk.S_SOCE]))  # fmt: skip

    def update(self, t: float | None = None) -> None:
        """Set the filters, gains and the aerodynamic wrench for the next command interval
        (:func:`standoff_mj.world.rotor_kernel.interval_update`, compiled)."""
        self._call()

    @property
    def kernel_constants(self) -> np.ndarray:
        """The kernel's constant vector (:data:`~standoff_mj.world.rotor_kernel.K` layout),
        live: read it, do not write it."""
        return self._k

    @property
    def kernel_rotors(self) -> np.ndarray:
        """The kernel's rotor table (4, 4): per rotor its position [m, body FLU, from the
        centre of mass] and spin (``RotorConstants.spin``), live: read it, do not write it."""
        return self._rot

    @property
    def kernel_state(self) -> np.ndarray:
        """The kernel's state vector (:data:`~standoff_mj.world.rotor_kernel.ST` layout), live
        (the next update writes it): read it, do not write it."""
        return self._st

    @property
    def speed(self) -> tuple[float, float, float, float]:
        """Mean rotor speeds of the current command interval [rad/s] (the act at reset)."""
        return tuple(self._st[rk.S_W : rk.S_W + 4].tolist())

    @property
    def motor_current(self) -> float:
        """Total current of the four motors [A], each its mean over the current command
        interval (the log's ``motor_current`` summed); ``thrust_map = "esc"`` only
        (``ValueError`` otherwise: no power train, no currents)."""
        if self.power is None:
            raise ValueError('motor currents need the power train: rotors.thrust_map = "esc"')
        return float(self._st[rk.S_I : rk.S_I + 4].sum())

    @property
    def thrust_ratio(self) -> float:
        """Thrust ratio f at the rotors' mean speed and the vehicle's airspeed [-] (1 at reset)."""
        return float(self._st[rk.S_F])

    @property
    def vortex_ring(self) -> bool:
        """True while in the vortex-ring regime (class docstring)."""
        return bool(self._st[rk.S_VR])

    @property
    def vortex_ring_time(self) -> float:
        """Time spent in the vortex-ring regime since reset [s]."""
        return float(self._st[rk.S_VR_TIME])
