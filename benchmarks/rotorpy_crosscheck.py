"""Issue 13: cross-simulator check of the rotor-speed vehicle against RotorPy 3.0.0.

Run: ``PYTHONPATH=. python -m benchmarks.rotorpy_crosscheck [ROTORPY_PYTHON]`` (default
``/work/tmp/rotorpy-venv/bin/python``; RotorPy is not a dependency of ours).

1. Ours (``rotors.model = "speed"``, ``thrust_map = "static"`` so that the rotor command is
   a speed command, no wind): the cascade flies, from hover at 100 m, a velocity-setpoint
   sequence: hover 2 s, a 5 m/s step along x (6 s), a 20 m/s step (10 s), a turn at
   0.15 rad/s at 20 m/s (10 s). Every command interval (1/250 s) records the state and the
   rotor-speed commands (clipped to [idle, max], as the actuator applies them).
2. RotorPy (``Multirotor``, ``cmd_motor_speeds``) with the same vehicle parameters, read
   from our MJCF, replays the recorded commands open loop, interval by interval, in windows
   of ``WINDOW`` s, each started from our state at the window's start (position, velocity,
   attitude, body rate, rotor speeds). A quadrotor is open-loop unstable, so a replay of the
   whole 28 s from t = 0 only measures how fast small differences grow; windows measure
   the models' difference. Output: per segment, the largest end-of-window position,
   velocity and attitude difference, for several choices of RotorPy's inflow terms k_z, k_h.

RotorPy's thrust is T = k_eta w^2 - k_z w v_a + k_h v_h^2 (v_a: the rotor's axial airspeed,
positive climbing; v_h: in-plane), a local model of ours, T = kT w^2 f(mu, lambda_c) with
mu = v_h / (w R), lambda_c = v_a / (w R) (docs/rotors-and-air.md). Its two constants are
set per variant:
- ``hover slopes``: ours linearised at hover (the first round; one pair for the flight).
- ``trim``: per segment, at the segment's trim state (w0, v_a0, v_h0: the mean rotor speed
  and rotor airspeed over its last second): k_z = -dT/dv_a / w0 = -kT f_lc / R (the axial
  slope, which is the inflow damping of roll and pitch), and k_h from the thrust at trim,
  k_h = (kT w0^2 (f0 - 1) + k_z w0 v_a0) / v_h0^2, so that RotorPy's thrust equals ours there.
- ``trim slopes``: k_z as above, k_h = dT/dv_h / (2 v_h0) = kT w0 f_mu / (2 R v_h0) (both
  partial derivatives; RotorPy's model has no constant term, so the trim thrust is then off).
- ``trim speed gain``: per segment, k_z so that RotorPy's dT/dw = 2 kT w0 - k_z v_a0 equals
  ours, kT w0 (2 f0 - mu f_mu - lambda_c f_lc) (the roll/pitch control gain of a speed
  difference), and k_h from the thrust at trim as in ``trim``.
- ``envelope fit``: one pair for the flight, least squares of RotorPy's thrust against ours
  over every rotor and command interval of the recorded flight.
- ``no k_z, k_h``.
- ``same thrust (BEMT)``: RotorPy's rotor thrust replaced by ours, ``thrust_ratio`` loaded
  from standoff_mj/world/blade_element.py (``_bemt_multirotor`` says exactly what is
  replaced). The two simulators then differ only by the items BUDGET lists, and this
  variant must be within BUDGET alone in every segment (the script's last-but-one line).
- ``same thrust and lag`` (diagnostic): also our asymmetric motor lag (12.5 ms up, 25 ms
  down) in place of RotorPy's one ``tau_m``: what is left is the rest of BUDGET's list.

Tolerance (fixed before the comparison was run, ``check``): a window passes when its end
differences are within BUDGET + the linearisation residual of the window. BUDGET covers the
known differences that are not the inflow model (RotorPy's one symmetric motor time
constant, no reaction or gyroscopic rotor torque, RK45 vs MuJoCo's semi-implicit Euler at
1 kHz with the rotor wrench held per 4 ms interval, MuJoCo's angular drag of the body): it is
the previous round's hover and 5 m/s agreement (0.03 m, 0.14 m/s, 3.3 deg, where the hover
linearisation is exact to first order) rounded up. The residual is RotorPy's thrust minus
ours, per rotor, along our recorded trajectory, integrated over the window: dv = int |sum
dT_i| / m dt, dx = int dv dt, and for attitude the moment of the dT_i through the inertia
integrated twice, and the velocity also gets our thrust turned by that attitude difference
(first order: it ignores the open-loop growth of the difference). The script names each
failing (variant, segment, component): how many windows fail and the worst one.

``--only VARIANT[,VARIANT]`` runs a subset (an unknown name: exit 2 naming it).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

WINDOW = 0.5  # [s]: a maneuvering quadrotor open loop diverges within ~1 s
# Non-inflow differences at the end of a window: position [m], velocity [m/s], attitude [deg].
BUDGET = (0.05, 0.2, 4.0)
TRIM_S = 1.0  # [s]: the trim state of a segment is the mean over its last second
# The variant in which RotorPy's rotor thrust is replaced by ours (``_bemt_multirotor``), and
# a diagnostic one that also gives RotorPy our asymmetric motor lag (``asymmetric_lag``).
SAME = "same thrust (BEMT)"
SAME_LAG = "same thrust and lag"
VARIANTS = ("hover slopes", "trim", "trim slopes", "trim speed gain", "envelope fit",
            "no k_z, k_h", SAME, SAME_LAG)  # fmt: skip
SEGMENTS = (("hover", 0.0, 2.0), ("5 m/s step", 2.0, 8.0), ("20 m/s step", 8.0, 18.0),
            ("turn at 20 m/s", 18.0, 28.0))  # fmt: skip


def _setpoint(t: float):
    from standoff_mj.signals import VelocitySetpoint

    if t < 2.0:
        return VelocitySetpoint((0.0, 0.0, 0.0))
    if t < 8.0:
        return VelocitySetpoint((5.0, 0.0, 0.0))
    if t < 18.0:
        return VelocitySetpoint((20.0, 0.0, 0.0))
    w = 0.15 * (t - 18.0)  # heading of the velocity [rad]; the turn's centripetal 3 m/s^2
    return VelocitySetpoint((20.0 * math.cos(w), 20.0 * math.sin(w), 0.0),
                            (-3.0 * math.sin(w), 3.0 * math.cos(w), 0.0))  # fmt: skip


def fly_ours(duration: float = 28.0) -> tuple[dict, dict]:
    """Our closed loop; returns (record arrays, RotorPy parameter dict)."""
    from standoff_mj.config import scenario as sc
    from standoff_mj.control.cascade import Cascade
    from standoff_mj.world.physics import Simulation, load_model, scene_path
    from standoff_mj.world.rotors import RotorSpeedModel, thrust_ratio

    sim = Simulation(load_model(scene_path("speed")))
    c = sim.rotors
    casc = Cascade.for_simulation(sc.Scenario().control, sim)
    rm = RotorSpeedModel(sim, casc.inner_rate_hz, thrust_map="static")
    sim.reset((0.0, 0.0, 100.0))
    casc.reset(0.0)
    rm.reset()
    m, d = sim.model, sim.data
    if not np.allclose(m.body_iquat[sim.body_id], (1, 0, 0, 0)):
        raise RuntimeError("body inertia not aligned with the body frame")
    rec = {k: [] for k in ("t", "x", "v", "q", "w", "rotor_speeds", "cmd")}
    a0 = sim.actuator_ids[0]
    for k in range(int(round(duration * casc.inner_rate_hz))):
        st = sim.state()
        if k % (casc.velocity_steps // casc.rate_steps) == 0:
            casc.update_velocity(st, _setpoint(sim.time))
        q, w = sim.attitude()
        sim.set_rotor_thrusts(casc.update_inner(q, w))
        rm.update()
        rec["t"].append(sim.time)
        rec["x"].append(st.position_w)
        rec["v"].append(st.velocity_w)
        rec["q"].append(st.quat_wb)
        rec["w"].append(st.rate_b)
        rec["rotor_speeds"].append(d.act[m.actuator_actadr[a0] : m.actuator_actadr[a0] + 4].copy())
        rec["cmd"].append(np.clip(d.ctrl[a0 : a0 + 4], c.speed_idle, c.speed_max))
        sim.step(casc.rate_steps)
    rec = {k: np.asarray(v, dtype=float) for k, v in rec.items()}

    # RotorPy's linear inflow terms as the BEMT's slopes at hover: dT/dv_z = -k_z w_h and
    # T = ... + k_h v_inplane^2 (its translational lift), from thrust_ratio at mu, lc -> 0.
    w_h = math.sqrt(sim.mass * sim.gravity / 4 / c.thrust_coefficient)
    tip = w_h * c.radius
    s, th, ct0 = 0.5 * c.blade_lift, c.blade_pitch, c.static_ct
    f_lc = thrust_ratio(s, th, ct0, 0.0, 0.0)[2]
    mu = 1e-3
    f_mu2 = (thrust_ratio(s, th, ct0, mu, 0.0)[0] - 1.0) / mu**2  # f ~ 1 + f_mu2 mu^2
    ixx, iyy, izz = sim.inertia_b
    params = {
        "mass": sim.mass, "Ixx": ixx, "Iyy": iyy, "Izz": izz, "Ixy": 0.0, "Iyz": 0.0,
        "Ixz": 0.0, "num_rotors": 4, "rotor_radius": c.radius,
        "rotor_pos": {f"r{i + 1}": list(p) for i, p in enumerate(c.positions_b)},
        "rotor_directions": list(c.spin), "rI": [0.0, 0.0, 0.0],
        # Our body drag is -|v| diag(k_h, k_h, k_v) v_b: the sphere plus the plate.
        "c_Dx": sim.drag_coefficient, "c_Dy": sim.drag_coefficient,
        "c_Dz": sim.drag_coefficient_vertical,
        "k_eta": c.thrust_coefficient, "k_m": c.km * c.thrust_coefficient,
        "k_d": c.drag_coefficient, "k_z": -c.thrust_coefficient * f_lc / c.radius,
        "k_h": c.thrust_coefficient * w_h**2 * f_mu2 / tip**2, "k_flap": 0.0,
        # One symmetric time constant: the mean of ours (12.5 ms up, 25 ms down).
        "tau_m": 0.5 * (c.tau_up + c.tau_down), "tau_up": c.tau_up, "tau_down": c.tau_down,
        "rotor_speed_min": c.speed_idle, "rotor_speed_max": c.speed_max,
        "motor_noise_std": 0.0, "k_w": 1, "k_v": 10, "kp_att": 544, "kd_att": 46.64,
        "dt": 1.0 / casc.inner_rate_hz, "gravity": sim.gravity,
        # Our thrust model for the "same thrust (BEMT)" variant: thrust_ratio's arguments, and
        # the axial airspeed below which ours holds the thrust of 0.5 v_h of descent.
        "bemt": {"s": s, "theta": th, "ct0": ct0, "va_min": -0.5 * rm.v_h},
    }  # fmt: skip
    rec.update(_rotor_airflow(rec, c))
    params["variants"] = _inflow_variants(rec, c, params)
    return rec, params


def _rotor_airflow(rec: dict, c) -> dict:
    """Per rotor and command interval: axial airspeed ``va`` (positive climbing, with w x r),
    in-plane airspeed ``vh`` (with w x r, RotorPy's) and ``vh_cm`` (the centre of mass's,
    ours), [m/s]; ``thrust`` [N]: ours (the exact BEMT at the recorded rotor speed)."""
    qw, qx, qy, qz = rec["q"].T
    r11, r12, r13 = 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)
    r21, r22, r23 = 2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)
    r31, r32, r33 = 2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)
    rot = np.stack([np.stack(row, -1) for row in
                    ((r11, r12, r13), (r21, r22, r23), (r31, r32, r33))], 1)  # fmt: skip
    vb = np.einsum("nji,nj->ni", rot, rec["v"])  # R^T v: no wind
    r = np.asarray(c.positions_b)
    local = vb[:, None, :] + np.cross(rec["w"][:, None, :], r[None, :, :])  # (n, 4, 3)
    va = local[..., 2]
    vh = np.hypot(local[..., 0], local[..., 1])
    vh_cm = np.repeat(np.hypot(vb[:, 0], vb[:, 1])[:, None], 4, 1)
    w = rec["rotor_speeds"]
    thrust = np.vectorize(c.thrust)(w, va, vh_cm)
    return {"va": va, "vh": vh, "vh_cm": vh_cm, "thrust": thrust}


def _inflow_variants(rec: dict, c, params: dict) -> dict:
    """RotorPy's (k_z, k_h) per variant and segment (module docstring)."""
    from standoff_mj.world.rotors import thrust_ratio

    kt, rad = c.thrust_coefficient, c.radius
    s, th, ct0 = 0.5 * c.blade_lift, c.blade_pitch, c.static_ct
    hover = (params["k_z"], params["k_h"])
    trim, slopes, gain, trim_state = {}, {}, {}, {}
    for seg, _a, b in SEGMENTS:
        sel = (rec["t"] >= b - TRIM_S) & (rec["t"] < b)
        w0 = float(rec["rotor_speeds"][sel].mean())
        va0, vh0 = float(rec["va"][sel].mean()), float(rec["vh_cm"][sel].mean())
        tip = w0 * rad
        f0, f_mu, f_lc = thrust_ratio(s, th, ct0, vh0 / tip, va0 / tip)[:3]
        k_z = -kt * f_lc / rad  # -dT/dv_a / w0
        trim_state[seg] = {"w0": w0, "va0": va0, "vh0": vh0, "f0": f0, "f_mu": f_mu, "f_lc": f_lc}
        if vh0 < 0.5:  # hover: no edgewise airspeed, k_h is the curvature (hover slopes)
            trim[seg] = slopes[seg] = gain[seg] = hover
            continue
        trim[seg] = (k_z, (kt * w0**2 * (f0 - 1.0) + k_z * w0 * va0) / vh0**2)
        slopes[seg] = (k_z, kt * w0 * f_mu / (2.0 * rad * vh0))
        # dT/dw = kT w0 (2 f0 - mu f_mu - lc f_lc) = 2 kT w0 - k_z v_a0, and the trim thrust.
        kz_w = kt * w0 * (2.0 - 2.0 * f0 + (vh0 * f_mu + va0 * f_lc) / tip) / va0
        gain[seg] = (kz_w, (kt * w0**2 * (f0 - 1.0) + kz_w * w0 * va0) / vh0**2)
    # Least squares over the flight: kT w^2 - T = k_z (w v_a) - k_h v_h^2.
    w = rec["rotor_speeds"].ravel()
    a_mat = np.stack([w * rec["va"].ravel(), -(rec["vh"].ravel() ** 2)], 1)
    fit = np.linalg.lstsq(a_mat, kt * w**2 - rec["thrust"].ravel(), rcond=None)[0]
    every = lambda kk: {seg: tuple(map(float, kk)) for seg, _, _ in SEGMENTS}  # noqa: E731
    return {
        "hover slopes": every(hover), "trim": trim, "trim slopes": slopes, "trim speed gain": gain,
        "envelope fit": every(fit), "no k_z, k_h": every((0.0, 0.0)),
        SAME: every((0.0, 0.0)), SAME_LAG: every((0.0, 0.0)), "_trim_state": trim_state,
    }  # fmt: skip


def _segment(t: float) -> str:
    return next(seg for seg, a, b in SEGMENTS if a <= t < b)


def _residual(rec: dict, params: dict, kz_kh: dict, k0: int, n: int) -> tuple[float, ...]:
    """First-order end-of-window difference from RotorPy's thrust minus ours along our
    trajectory over [k0, k0 + n): position [m], velocity [m/s], attitude [deg]."""
    if kz_kh is None:  # the same thrust model on both sides: no thrust residual
        return 0.0, 0.0, 0.0
    kz, kh = kz_kh
    sl = slice(k0, k0 + n)
    w = rec["rotor_speeds"][sl]
    d_t = params["k_eta"] * w**2 - kz * w * rec["va"][sl] + kh * rec["vh"][sl] ** 2
    d_t -= rec["thrust"][sl]
    dt = params["dt"]
    r = np.array([params["rotor_pos"][f"r{i + 1}"] for i in range(4)])
    # Moment of body-z forces dT_i at r_i: (r_y dT, -r_x dT, 0); through the inertia.
    alpha = np.hypot(d_t @ r[:, 1] / params["Ixx"], d_t @ r[:, 0] / params["Iyy"])
    datt = np.cumsum(np.cumsum(alpha) * dt) * dt  # [rad]
    # Acceleration: the thrust difference, and our thrust turned by the attitude difference.
    acc = (np.abs(d_t.sum(1)) + rec["thrust"][sl].sum(1) * datt) / params["mass"]
    dv = np.cumsum(acc) * dt
    return float(dv.sum() * dt), float(dv[-1]), float(np.degrees(datt[-1]))


def _bemt_multirotor(multirotor: type, bemt: dict, asymmetric_lag: bool = False) -> type:
    """RotorPy's ``Multirotor`` with our rotor thrust (the "same thrust (BEMT)" variant).

    What is replaced, and only that: with k_z = k_h = 0 RotorPy's rotor thrust is
    k_eta w_i^2 along body z at rotor i (its ``rotor_drag_matrix`` z entry, the k_z term, and
    its translational lift k_h are then zero). ``compute_body_wrench`` adds
    k_eta w_i^2 (f_i - 1) along body z at rotor i and its moment r_i x (0, 0, dT_i), with
    f_i = ``thrust_ratio`` (standoff_mj/world/blade_element.py, loaded by path: the same
    code ours runs) at mu = |v_xy| / (w_i R) (the centre of mass's in-plane airspeed, as
    ours) and lambda_c = v_z,i / (w_i R) (rotor i's own axial airspeed, with w x r_i, as
    ours), held at ``va_min`` below 0.5 v_h of descent (as ours). Everything else is
    RotorPy's: rotor drag H (k_d), body drag, yaw moments, rotor dynamics, RK45. The
    difference from ours: ours solves f at the mean speed and carries it to each rotor to
    first order (test_per_rotor_expansion_against_the_exact_thrust) and holds it per 4 ms.

    asymmetric_lag (diagnostic): also replace RotorPy's one motor time constant ``tau_m`` by
    ours, ``tau_up`` while a rotor speeds up and ``tau_down`` while it slows down, in the
    rotor-speed derivative of ``_s_dot_fn`` (only used there: RotorPy has no reaction torque).
    """
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "standoff_mj" / "world" / "blade_element.py"
    spec = importlib.util.spec_from_file_location("_blade_element", path)
    be = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(be)
    s, th, ct0, va_min = bemt["s"], bemt["theta"], bemt["ct0"], bemt["va_min"]

    class BemtMultirotor(multirotor):
        def compute_body_wrench(self, body_rates, rotor_speeds, body_airspeed_vector):
            f_b, m_b = super().compute_body_wrench(body_rates, rotor_speeds, body_airspeed_vector)
            vh = math.hypot(body_airspeed_vector[0], body_airspeed_vector[1])
            va = body_airspeed_vector[2] + np.cross(body_rates, self.rotor_geometry)[:, 2]
            f_b, m_b = f_b.copy(), m_b.copy()
            for (px, py, _pz), w, v in zip(self.rotor_geometry, rotor_speeds, va, strict=True):
                tip = w * self.rotor_radius
                f = be.thrust_ratio(s, th, ct0, vh / tip, max(v, va_min) / tip)[0]
                d_t = self.k_eta * w * w * (f - 1.0)
                f_b[2] += d_t
                m_b[0] += py * d_t
                m_b[1] -= px * d_t
            return f_b, m_b

        if asymmetric_lag:

            def _s_dot_fn(self, t, s, cmd_rotor_speeds):
                s_dot = super()._s_dot_fn(t, s, cmd_rotor_speeds)
                e = cmd_rotor_speeds - s[16:]
                s_dot[16:] = e / np.where(e > 0.0, self.tau_up, self.tau_down)
                return s_dot

    return BemtMultirotor


def replay_rotorpy() -> None:
    """RotorPy side (run with RotorPy's interpreter): argv = [npz, params json, out json]."""
    from rotorpy.vehicles.multirotor import Multirotor
    from scipy.spatial.transform import Rotation

    rec = dict(np.load(sys.argv[2]))
    params = json.loads(Path(sys.argv[3]).read_text())
    variants = {k: v for k, v in params.pop("variants").items() if not k.startswith("_")}
    bemt = params.pop("bemt")
    classes = {SAME: _bemt_multirotor(Multirotor, bemt),
               SAME_LAG: _bemt_multirotor(Multirotor, bemt, asymmetric_lag=True)}  # fmt: skip
    params["rotor_pos"] = {k: np.array(v) for k, v in params["rotor_pos"].items()}
    params["rotor_directions"] = np.array(params["rotor_directions"])
    params["rI"] = np.zeros(3)
    dt, n = params["dt"], int(round(WINDOW / params["dt"]))
    out = {}
    for name, per_seg in variants.items():
        vehs = {}
        for seg, (kz, kh) in per_seg.items():
            cls = classes.get(name, Multirotor)
            vehs[seg] = cls({**params, "k_z": kz, "k_h": kh},
                            control_abstraction="cmd_motor_speeds")  # fmt: skip
            vehs[seg].rotor_radius = params["rotor_radius"]
            vehs[seg].tau_up, vehs[seg].tau_down = params["tau_up"], params["tau_down"]
            vehs[seg].g = params["gravity"]
            vehs[seg].weight = np.array([0.0, 0.0, -vehs[seg].mass * vehs[seg].g])
        rows = []
        for k0 in range(0, len(rec["t"]) - n, n // 2):
            veh = vehs[_segment(float(rec["t"][k0]))]
            q = rec["q"][k0]
            state = {"x": rec["x"][k0].copy(), "v": rec["v"][k0].copy(),
                     "q": np.array([q[1], q[2], q[3], q[0]]), "w": rec["w"][k0].copy(),
                     "wind": np.zeros(3),
                     "rotor_speeds": rec["rotor_speeds"][k0].copy()}  # fmt: skip
            for k in range(k0, k0 + n):
                state = veh.step(state, {"cmd_motor_speeds": rec["cmd"][k]}, dt)
            k1 = k0 + n
            q1 = rec["q"][k1]
            r_ours = Rotation.from_quat([q1[1], q1[2], q1[3], q1[0]])
            r_py = Rotation.from_quat(state["q"])
            rows.append({"t0": float(rec["t"][k0]), "k0": k0,
                         "dx": float(np.linalg.norm(state["x"] - rec["x"][k1])),
                         "dv": float(np.linalg.norm(state["v"] - rec["v"][k1])),
                         "datt_deg": float(np.degrees((r_ours.inv() * r_py).magnitude())),
                         "dw_rad": float(np.linalg.norm(state["rotor_speeds"]
                                                        - rec["rotor_speeds"][k1]))})  # fmt: skip
        out[name] = rows
    Path(sys.argv[4]).write_text(json.dumps(out))


COMPONENTS = ("position", "velocity", "attitude")


def _failures(name: str, seg: str, rs: list, diff: list, res: list, with_res: bool) -> list:
    """One line per failing component of a (variant, segment): how many windows fail it and
    the worst window (its start, difference, budget, residual)."""
    lines = []
    for j, comp in enumerate(COMPONENTS):
        lim = [BUDGET[j] + (e[j] if with_res else 0.0) for e in res]
        bad = [i for i, (dd, li) in enumerate(zip(diff, lim, strict=True)) if dd[j] > li]
        if not bad:
            continue
        i = max(bad, key=lambda i: diff[i][j] - lim[i])
        lines.append(f"  {name}, {seg}: {comp} fails in {len(bad)} of {len(rs)} windows; worst "
                     f"t0 = {rs[i]['t0']:.2f} s: {diff[i][j]:.3f} > {BUDGET[j]}"
                     + (f" + residual {res[i][j]:.3f}" if with_res else ""))  # fmt: skip
    return lines


def main(argv: list[str]) -> None:
    """argv: ``[ROTORPY_PYTHON] [--only VARIANT[,VARIANT...]]``."""
    only = None
    if "--only" in argv:
        i = argv.index("--only")
        only = argv[i + 1].split(",") if i + 1 < len(argv) else []
        argv = argv[:i] + argv[i + 2 :]
    py = argv[0] if argv else "/work/tmp/rotorpy-venv/bin/python"
    if only is not None:
        unknown = [o for o in only if o not in VARIANTS]
        if unknown or not only:
            print(f"--only: unknown variant {unknown or only!r}; one of {list(VARIANTS)}",
                  file=sys.stderr)  # fmt: skip
            raise SystemExit(2)
    rec, params = fly_ours()
    assert tuple(k for k in params["variants"] if not k.startswith("_")) == VARIANTS
    if only is not None:
        params["variants"] = {k: v for k, v in params["variants"].items()
                              if k in only or k.startswith("_")}  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        npz, pj, oj = (Path(tmp) / n for n in ("rec.npz", "params.json", "out.json"))
        np.savez(npz, **rec)
        pj.write_text(json.dumps(params))
        subprocess.run([py, __file__, "--rotorpy", str(npz), str(pj), str(oj)], check=True)
        out = json.loads(oj.read_text())
    variants = params.pop("variants")
    print(json.dumps({k: v for k, v in params.items() if k not in ("rotor_pos",)}))
    print("\nTrim states (last second of each segment): w0 [rad/s], v_a0, v_h0 [m/s], f0, f_mu, "
          "f_lc")  # fmt: skip
    for seg, ts in variants.pop("_trim_state").items():
        print(f"  {seg}: " + ", ".join(f"{k} {v:.4g}" for k, v in ts.items()))
    print("\nk_z [N/(rad/s)/(m/s)], k_h [N/(m/s)^2] per variant and segment:")
    for name, per_seg in variants.items():
        if name in (SAME, SAME_LAG):
            print(f"  {name}: 0, 0 with RotorPy's thrust replaced by ours (_bemt_multirotor)")
            continue
        print(f"  {name}: " + "; ".join(f"{seg} {kz:.3e}, {kh:.3e}"
                                         for seg, (kz, kh) in per_seg.items()))  # fmt: skip
    print(f"\nEnd-of-window differences, {WINDOW:.1f} s open-loop windows every {WINDOW / 2} s "
          "(max over the segment's windows): position [m], velocity [m/s], attitude [deg]; "
          f"PASS: every window within BUDGET {BUDGET} + its linearisation residual; "
          f"(B): also within BUDGET alone ({SAME}: no residual, so PASS = (B))\n")  # fmt: skip
    print("| segment | speed [m/s] | " + " | ".join(out) + " |")
    print("|---|---|" + "---|" * len(out))
    n = int(round(WINDOW / params["dt"]))
    ok = same_ok = True
    res_rows, why_not, why_not_b = [], [], []
    for seg, a, b in SEGMENTS:
        sel = (rec["t"] >= a) & (rec["t"] < b)
        vmax = float(np.max(np.linalg.norm(rec["v"][sel], axis=1)))
        cells, res_cells = [], []
        for name, rows in out.items():
            rs = [r for r in rows if a <= r["t0"] < b]
            kk = None if name in (SAME, SAME_LAG) else variants[name][seg]
            res = [_residual(rec, params, kk, r["k0"], n) for r in rs]
            diff = [(r["dx"], r["dv"], r["datt_deg"]) for r in rs]
            fails = _failures(name, seg, rs, diff, res, True)
            fails_b = _failures(name, seg, rs, diff, res, False)
            passed, within = not fails, not fails_b
            if name == SAME:
                same_ok &= within
            elif name not in ("no k_z, k_h", SAME_LAG):
                ok &= passed
            why_not += fails
            best = (SAME, SAME_LAG, "trim speed gain", "envelope fit")
            why_not_b += fails_b if name in best else []
            mx = np.max(diff, 0)
            cells.append(f"{mx[0]:.3f}, {mx[1]:.3f}, {mx[2]:.2f} "
                         f"{'PASS' if passed else 'FAIL'}{' (B)' if within else ''}")  # fmt: skip
            mr = np.max(res, 0)
            res_cells.append(f"{mr[0]:.3f}, {mr[1]:.3f}, {mr[2]:.2f}")
        print(f"| {seg} | {vmax:.1f} | " + " | ".join(cells) + " |")
        res_rows.append(f"| {seg} | {vmax:.1f} | " + " | ".join(res_cells) + " |")
    print("\nLinearisation residual (RotorPy's thrust minus ours along our trajectory, first "
          "order, max over the windows):\n")  # fmt: skip
    print("| segment | speed [m/s] | " + " | ".join(out) + " |")
    print("|---|---|" + "---|" * len(out))
    print("\n".join(res_rows))
    print("\nNot explained (difference > BUDGET + residual):")
    print("\n".join(why_not) or "  none")
    print(f"\nOutside BUDGET alone ({SAME}, {SAME_LAG}, trim speed gain, envelope fit):")
    print("\n".join(why_not_b) or "  none")
    if SAME in out:
        print(f"\n{SAME} within BUDGET in every segment: {'PASS' if same_ok else 'FAIL'}")
    if any(k not in (SAME, SAME_LAG, "no k_z, k_h") for k in out):
        print(f"all linearised variants within tolerance: {'PASS' if ok else 'FAIL'}")


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--rotorpy":
        replay_rotorpy()
    else:
        main(sys.argv[1:])
