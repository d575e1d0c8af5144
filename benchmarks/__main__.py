"""Benchmark suite: ``python -m benchmarks`` (or ``make bench``).

Prints a table and appends a dated section to ``BENCHMARKS.md``. Every figure is
the median of several repetitions and every comparison is measured side by side
in the same process, so ratios are meaningful even on a noisy machine.

Options: ``--quick`` (fewer repetitions, shorter runs), ``--no-write`` (print only),
``--skip render,sweep,...`` (sections to skip).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

import standoff_mj  # noqa: F401  (sets MUJOCO_GL before mujoco is imported)
from standoff_mj.config import scenario as sc
from standoff_mj.sim.rollout import build_rollout, run_kinematic
from standoff_mj.world.physics import load_model, scene_path

ROOT = Path(__file__).resolve().parent.parent
STAGES = (
    "target", "wind_observer", "sensor", "estimator", "guidance", "guidance_velocity", "velocity",
    "inner", "log",
    "health", "navigator", "inner_nav",
)  # fmt: skip


def median_time(fn, reps: int) -> float:
    """Median wall time [s] of ``fn()`` over ``reps`` calls."""
    out = []
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return statistics.median(out)


def closed_loop_once(s) -> float:
    """Wall time [s] of one run of scenario ``s`` (fresh Rollout, construction excluded)."""
    ro = build_rollout(s)
    t = time.perf_counter()
    ro.run()
    return time.perf_counter() - t


def closed_loop_comparison(name: str, duration: float, reps: int) -> dict:
    """Bare physics, closed loop on the EKF and on truth, interleaved rep by rep.

    Interleaving matters on a shared VM: throughput drifts by tens of percent over
    a minute, and a ratio of medians taken at different times would carry it.
    """
    base = sc.apply_overrides(sc.load(name), [f"duration={duration}"])
    ekf = sc.apply_overrides(base, ['estimation.source="ekf"'])
    truth = sc.apply_overrides(base, ['estimation.source="truth"'])
    m = load_model()
    steps = int(round(duration / m.opt.timestep))
    d = mujoco.MjData(m)
    key = m.key("hover").id
    out: dict[str, list[float]] = {"bare": [], "ekf": [], "truth": []}
    for _ in range(reps):
        mujoco.mj_resetDataKeyframe(m, d, key)
        t = time.perf_counter()
        mujoco.mj_step(m, d, steps)
        out["bare"].append(time.perf_counter() - t)
        out["ekf"].append(closed_loop_once(ekf))
        out["truth"].append(closed_loop_once(truth))
    med = {k: statistics.median(v) for k, v in out.items()}
    ratio = {k: statistics.median(b / x for b, x in zip(out["bare"], out[k], strict=True))
             for k in ("ekf", "truth")}  # fmt: skip
    return {
        "steps": steps,
        "bare_steps_per_s": steps / med["bare"],
        "ekf_steps_per_s": steps / med["ekf"],
        "truth_steps_per_s": steps / med["truth"],
        "ekf_ratio": ratio["ekf"],
        "truth_ratio": ratio["truth"],
        "ekf_rtf": duration / med["ekf"],
        "truth_rtf": duration / med["truth"],
    }


def closed_loop_lockstep(name: str, duration: float, source: str = "ekf",
                         chunk_s: float = 0.5, overrides: tuple = ()) -> dict:  # fmt: skip
    """Bare physics and the closed loop (``estimation.source`` = ``source``) in lockstep: each
    advanced ``chunk_s`` of simulated time in turn through the whole ``duration``
    (construction excluded), so both see the same phases of this VM, whose speed drifts by
    tens of percent within seconds (a rep-by-rep interleaving of whole 400 s runs carries
    that drift into each ratio). Only the two take turns: a third run between them would
    evict their caches. The rollout must fly its whole duration."""
    sets = [f"duration={duration}", f'estimation.source="{source}"', *overrides]
    s = sc.apply_overrides(sc.load(name), sets)
    m = load_model()
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("hover").id)
    steps = int(round(duration / m.opt.timestep))
    chunk = int(round(chunk_s / m.opt.timestep))
    ro = build_rollout(s)
    ro.start()
    t_bare = t_loop = 0.0
    pc = time.perf_counter
    done = 0
    while done < steps:
        n = min(chunk, steps - done)
        # Bare physics without the rollout's in-step control callback (standoff_mj.sim.instep,
        # process-wide while the rollout is open: ~1 % on a bare step); its next span puts it
        # back, on the rollout's clock.
        mujoco.set_mjcb_control(None)
        t = pc()
        mujoco.mj_step(m, d, n)
        t_bare += pc() - t
        t = pc()
        ro.advance(n)
        t_loop += pc() - t
        done += n
    ro.finish()
    if ro.steps != steps or ro.stopped is not None:
        raise RuntimeError(f"lockstep {source}: the run stopped early ({ro.stopped}, "
                           f"{ro.steps} of {steps} steps)")  # fmt: skip
    return {"bare_us": 1e6 * t_bare / steps, "ratio": t_bare / t_loop, "rtf": duration / t_loop}


FEATURES = (
    ("ideal sensors", "paper-2d-moving", ()),
    ("realistic sensors", "paper-2d-moving-real", ()),
    ("rotor-speed model", "paper-2d-moving", ('rotors.model="speed"',)),
)


def feature_ratios(duration: float, reps: int) -> dict[str, dict]:
    """Closed loop (camera + EKF) / bare ``mj_step(m, d, n)`` on the same model, per feature.

    Each feature's rollout is timed right after a bare run of its own model (the rotor-speed
    model steps ``scene_rotors.xml``, whose bare step costs more), features interleaved rep
    by rep; the ratio is the median of the per-rep ratios. Each run must fly its full
    duration (a benchmark checks that the work it times was done).
    """
    cases = []
    for label, name, ov in FEATURES:
        s = sc.apply_overrides(sc.load(name), [f"duration={duration}", *ov])
        m = load_model(scene_path(s.rotors.model))
        cases.append((label, s, m, mujoco.MjData(m), m.key("hover").id))
    out: dict[str, dict[str, list[float]]] = {c[0]: {"bare": [], "loop": []} for c in cases}
    for _ in range(reps):
        for label, s, m, d, key in cases:
            steps = int(round(duration / m.opt.timestep))
            mujoco.mj_resetDataKeyframe(m, d, key)
            t = time.perf_counter()
            mujoco.mj_step(m, d, steps)
            out[label]["bare"].append(time.perf_counter() - t)
            ro = build_rollout(s)
            t = time.perf_counter()
            res = ro.run()
            out[label]["loop"].append(time.perf_counter() - t)
            if ro.steps != steps or ro.stopped is not None:
                raise RuntimeError(f"{label}: the run stopped early ({ro.stopped}, "
                                   f"{ro.steps} of {steps} steps)")  # fmt: skip
            del res
    return {
        label: {
            "ratio": statistics.median(b / x for b, x in zip(v["bare"], v["loop"], strict=True)),
            "rtf": duration / statistics.median(v["loop"]),
            "bare_us": 1e6 * statistics.median(v["bare"]) * m.opt.timestep / duration,
        }
        for (label, _, m, _, _), v in zip(cases, out.values(), strict=True)
    }


def navigator_update_us(n: int = 2500, reps: int = 5) -> float:
    """One ``InsGnssNavigator.update`` of paper-2d-moving-real (the IMU, magnetometer,
    barometer and GNSS reads and the compiled filter step: strapdown every call, covariance
    1 in 5, mag and baro 1 in 10, a fix 1 in 25) [us], best of ``reps`` blocks of ``n``, on a
    rollout flown 2 s (so it was done: the navigator has fused)."""
    ro = build_rollout(sc.apply_overrides(sc.load("paper-2d-moving-real"), ["duration=60"]))
    ro.start()
    ro.advance(2000)
    nav = ro.navigator
    if nav is None or nav.n_gnss == 0:
        raise RuntimeError("navigator_update_us: no navigator, or it fused no fix in 2 s")
    t0, best = nav.estimate().t, math.inf
    for rep in range(reps):
        t = time.perf_counter()
        for i in range(n):
            nav.update(t0 + (rep * n + i + 1) * 0.004)
        best = min(best, (time.perf_counter() - t) / n * 1e6)
    ro.finish()
    return best


def rendered_cost(duration: float, reps: int, extra: tuple[str, ...] = ()) -> dict:
    """paper-2d-moving on the rendered detector (320x240, llvmpipe here) against the model
    detector, interleaved rep by rep: the ratio of wall times (median of per-rep ratios)
    and the rendered loop's real-time factor. Short runs: a rendered 400 s run takes
    minutes. Each run must fly its whole duration."""
    base = sc.apply_overrides(sc.load("paper-2d-moving"), [f"duration={duration}"])
    rend = sc.apply_overrides(base, ['camera.detector="rendered"', *extra])
    tm, tr = [], []
    for _ in range(reps):
        for s, out in ((base, tm), (rend, tr)):
            ro = build_rollout(s)
            t = time.perf_counter()
            ro.run()
            out.append(time.perf_counter() - t)
            if ro.stopped is not None or abs(ro.sim.data.time - duration) > 1e-6:
                raise RuntimeError(f"rendered_cost: a run stopped early ({ro.stopped})")
            close = getattr(ro.chains[0].sensor, "close", None)
            if close is not None:
                close()  # the rendered camera's GL context
    return {
        "ratio": statistics.median(a / b for a, b in zip(tm, tr, strict=True)),
        "rtf": duration / statistics.median(tr),
    }


def tracking_error(duration: float = 60.0) -> dict:
    """Our tracking errors next to RotorPy's trajectory RMSE: the cascade's command following
    on the comparison's 60 s flight (paper-2d-moving, camera + EKF; RMS of |v - v_cmd| [m/s]
    after the first 10 s) and the orbit's standoff RMS [m] over the final 60 s of the 400 s
    preset (at 60 s the vehicle is still flying to the circle)."""
    s = sc.apply_overrides(sc.load("paper-2d-moving"), [f"duration={duration}"])
    a = build_rollout(s).run().log.arrays
    k = a["t"] >= 10.0
    dv = np.linalg.norm(a["uav_vel"][k] - a["vel_cmd"][k], axis=1)
    full = build_rollout(sc.load("paper-2d-moving")).run()
    return {"vel_rms": float(np.sqrt(np.mean(dv**2))), "standoff_rms": full.metrics.standoff_rms}


def realistic_comparison(duration: float, reps: int) -> dict:
    """paper-2d-moving with ideal and with realistic sensors, interleaved rep by rep."""
    ideal = sc.apply_overrides(sc.load("paper-2d-moving"), [f"duration={duration}"])
    real = sc.apply_overrides(sc.load("paper-2d-moving-real"), [f"duration={duration}"])
    ti, tr = [], []
    for _ in range(reps):
        ti.append(closed_loop_once(ideal))
        tr.append(closed_loop_once(real))
    steps = duration / load_model().opt.timestep
    return {
        "real_steps_per_s": steps / statistics.median(tr),
        "ratio": statistics.median(a / b for a, b in zip(tr, ti, strict=True)),
    }


def stage_profile(name: str, duration: float) -> dict:
    """Share of wall time per stage (each task and the physics), from one instrumented run."""
    s = sc.apply_overrides(sc.load(name), [f"duration={duration}"])
    ro = build_rollout(s)
    acc: dict[str, float] = {}
    pc = time.perf_counter
    for stage in STAGES:
        # World tasks live on the rollout, a vehicle's on its chain (sim/chain.py).
        owner = ro if hasattr(ro, f"_task_{stage}") else ro.chains[0]
        f = getattr(owner, f"_task_{stage}")

        def timed(f=f, stage=stage):
            t = pc()
            f()
            acc[stage] = acc.get(stage, 0.0) + pc() - t

        setattr(owner, f"_task_{stage}", timed)
    # With the in-step path (standoff_mj.sim.instep) the inner loop runs inside mj_step: its
    # cost is in "physics".
    raw_step = mujoco.mj_step

    def timed_step(m, d, n, raw_step=raw_step):
        t = pc()
        raw_step(m, d, n)
        acc["physics"] = acc.get("physics", 0.0) + pc() - t

    mujoco.mj_step = timed_step  # the rollout binds mujoco.mj_step when run() starts
    try:
        t = pc()
        ro.run()
        total = pc() - t
    finally:
        mujoco.mj_step = raw_step
    acc["loop overhead"] = total - sum(acc.values())
    n = ro.n_steps
    return {k: (v / total, v / n * 1e6) for k, v in acc.items() if v > 0}


def fleet_cost(duration: float, reps: int) -> dict[int, float]:
    """Wall time of coop-2d-moving with N = 1..4 vehicles relative to N = 1 (median of the
    per-rep ratios, runs interleaved rep by rep)."""
    ratios: dict[int, list[float]] = {n: [] for n in (2, 3, 4)}
    for _ in range(reps):
        base = sc.load("coop-2d-moving")
        one = closed_loop_once(
            sc.apply_overrides(base, [f"duration={duration}", "vehicles.count=1"])
        )
        for n in (2, 3, 4):
            s = sc.apply_overrides(base, [f"duration={duration}", f"vehicles.count={n}"])
            ratios[n].append(closed_loop_once(s) / one)
    return {n: statistics.median(v) for n, v in ratios.items()}


def kinematic_time(reps: int) -> float:
    s = sc.load("paper-2d-moving")  # 400 s, unicycle at 100 Hz
    return median_time(lambda: run_kinematic(s), reps)


def rss_and_log_size(duration: float) -> tuple[float, float]:
    """Peak RSS [MB] of a fresh process running a full run, and its log.npz size [MB]."""
    with tempfile.TemporaryDirectory() as tmp:
        code = (
            "import resource, sys; import standoff_mj; "
            "from standoff_mj.config import scenario as sc; "
            "from standoff_mj.sim.rollout import run; "
            f"r = run(sc.apply_overrides(sc.load('paper-2d-moving'), ['duration={duration}'])); "
            f"r.log.save_npz(r'{tmp}/log.npz'); "
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)"
        )
        out = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, check=True
        )
        rss_mb = int(out.stdout.strip().splitlines()[-1]) / 1024.0
        size_mb = os.path.getsize(f"{tmp}/log.npz") / 1e6
    return rss_mb, size_mb


def field_eval_time(reps: int) -> float:
    from standoff_mj.guidance.fields import lyapunov_field_3d

    pts = np.random.default_rng(0).uniform(-2000, 2000, (1_000_000, 3))
    return median_time(lambda: lyapunov_field_3d(pts, 300.0, 100.0, 20.0), reps)


def sweep_throughput(duration: float, n_runs: int, reps: int = 3) -> dict | None:
    """Runs per minute of the local sweep backend with 1 and 2 workers (same tasks).

    1- and 2-worker sweeps alternate ``reps`` times; the ratio is the median of the
    per-pair ratios, so a slow minute of the VM does not land on one side only.
    """
    try:
        from standoff_mj.app import sweep
    except ImportError:
        return None
    base = sc.apply_overrides(sc.load("paper-2d-moving"), [f"duration={duration}"])
    spec = sweep.make_spec(base, [], seeds=f"0:{n_runs}")
    rates: dict[int, list[float]] = {1: [], 2: []}
    for _ in range(reps):
        for workers in (1, 2):
            with tempfile.TemporaryDirectory() as tmp:
                t = time.perf_counter()
                sweep.run_sweep(spec, Path(tmp) / "sweep", workers=workers, backend="local")
                rates[workers].append(n_runs / (time.perf_counter() - t) * 60.0)
    ratio = statistics.median(b / a for a, b in zip(rates[1], rates[2], strict=True))
    return {1: statistics.median(rates[1]), 2: statistics.median(rates[2]), "ratio": ratio}


def render_figures(quality: str = "auto") -> dict | None:
    """ms per frame per view and bare ``Renderer.render`` ms at 640x480 (render module's)."""
    try:
        from standoff_mj.viz.render import benchmark_render
    except ImportError:
        return None
    return benchmark_render(width=640, height=480, n=20, quality=quality)


def _vision_one(w: int, h: int, n: int, finder: str = "colour") -> tuple[float, float]:
    import math

    from standoff_mj.sensing.camera import CameraIntrinsics, CameraParams
    from standoff_mj.sensing.rendered import RenderedCamera
    from standoff_mj.world.physics import Simulation

    sim = Simulation()
    intr = CameraIntrinsics.from_model(sim.model)
    mount = tuple(float(v) for v in sim.model.cam_pos[sim.camera_id])
    p = CameraParams(detector="rendered", render_width=w, render_height=h, finder=finder)
    cam = RenderedCamera(intr, p, mount, sim.target_radius, np.random.default_rng(0),
                         sim.model, sim.data)  # fmt: skip
    try:
        sim.reset((300.0, 0.0, 100.0))
        sim.set_target((0.0, 0.0, 0.0), math.radians(30.0))
        pos = (300.0, 0.0, 99.94)
        cam.gimbal.point(pos, (0.0, 0.0, 0.75))
        rot = cam.gimbal.rotation_wc()
        img = cam.frames.render(pos, rot)
        t_r = median_time(lambda: cam.frames.render(pos, rot, out=img), n)
        if cam.detector.detect(img, (w / 2, h / 2), cam.gimbal.tilt) is None:
            raise RuntimeError(f"vision figures: the {finder} finder missed the car at {w}x{h}")
        t_d = median_time(lambda: cam.detector.detect(img, (w / 2, h / 2), cam.gimbal.tilt), n)
    finally:
        cam.close()
    return 1e3 * t_r, 1e3 * t_d


def vision_figures(n: int = 20) -> dict:
    """Rendered camera: median ms per frame to render and to detect, per render size and
    finder (default scene, target at 316 m slant range, as paper-2d-moving's standoff; each
    finder must find it)."""
    return {f"{w}x{h}, {f}": _vision_one(w, h, n, f) for w, h in ((320, 240), (640, 480))
            for f in ("colour", "learned")}  # fmt: skip


def rotorpy_rtf(python: str | None) -> dict | None:
    """RotorPy's 60 s, 5 m circle with its SE3 controller: rotorpy_circle.py's JSON.

    Keys: completed, exit_status, t_sim_s, wall_s, rtf (t_sim_s / wall_s), pos_rmse_m,
    rotorpy_version. RotorPy is not a dependency: it runs in a subprocess with ``python``
    (an interpreter that has it, e.g. another venv), or with this one if it imports.
    """
    import json

    exe = python or sys.executable
    probe = subprocess.run([exe, "-c", "import rotorpy"], capture_output=True)
    if probe.returncode != 0:
        return None
    script = Path(__file__).with_name("rotorpy_circle.py")
    # Exits 1 when the flight did not complete, after printing its JSON.
    out = subprocess.run([exe, str(script)], capture_output=True, text=True)
    try:
        return json.loads(out.stdout.strip().splitlines()[-1])
    except (IndexError, ValueError):
        msg = f"rotorpy_circle.py failed (exit {out.returncode}):\n{out.stderr}"
        raise RuntimeError(msg) from None


def env_steps(name: str, duration: float, reps: int, policy: str, control_dt: float) -> dict | None:
    """Gymnasium env steps per second (velocity mode, camera + EKF) and the bare rollout of
    the same scenario, interleaved rep by rep; None without gymnasium. policy: ``hover``
    (zero action: the env's own cost) or ``guidance`` (our law as a policy with its
    feed-forward: the same flight as the rollout, policy included)."""
    try:
        from standoff_mj.envs.gym_env import StandoffTrackingEnv
        from standoff_mj.envs.policies import GuidancePolicy
    except ImportError:
        return None
    s = sc.apply_overrides(sc.load(name), [f"duration={duration}"])
    ff = policy == "guidance"
    env = StandoffTrackingEnv((s,), control_dt=control_dt, scenario_seed=s.seed,
                              velocity_feedforward=ff)  # fmt: skip
    env_s, ro_s, n = [], [], 0
    for _ in range(reps):
        obs, _ = env.reset(seed=0)
        act = GuidancePolicy.for_env(env) if ff else (lambda o: np.zeros(4))
        n, done = 0, False
        t = time.perf_counter()
        while not done:
            obs, _, term, trunc, _ = env.step(act(obs))
            n += 1
            done = term or trunc
        env_s.append(time.perf_counter() - t)
        ro_s.append(closed_loop_once(s))
    env.close()
    e, r = statistics.median(env_s), statistics.median(ro_s)
    ratio = statistics.median(b / a for a, b in zip(env_s, ro_s, strict=True))
    return {"steps": n, "env_steps_per_s": n / e, "env_rtf": duration / e,
            "rollout_rtf": duration / r, "ratio": ratio}  # fmt: skip


def machine() -> str:
    cpu = platform.processor() or "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import filterpy

    vers = (
        f"Python {platform.python_version()}, mujoco {mujoco.__version__}, numpy {np.__version__}"
    )
    vers += f", filterpy {filterpy.__version__}"
    return f"{os.cpu_count()} cores, {cpu}; {vers}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("--rotorpy-python", default=None, help="an interpreter that has rotorpy")
    ap.add_argument(
        "--skip",
        default="",
        help="comma list: closed,lockstep,features,rendered,realistic,profile,fleet,kinematic,"
        "rss,field,envs,sweep,render,vision,rotorpy",
    )
    a = ap.parse_args(argv)
    skip = set(filter(None, a.skip.split(",")))
    reps = 3 if a.quick else 5
    dur = 100.0 if a.quick else 400.0
    rows: list[tuple[str, str]] = []

    def add(k: str, v: str) -> None:
        rows.append((k, v))
        print(f"{k:62s} {v}", flush=True)

    print(f"machine: {machine()}")
    if "closed" not in skip:
        c = closed_loop_comparison("paper-2d-moving", dur, reps)
        add(
            "bare mj_step, scene.xml, stepped in C [steps/s]",
            f"{c['bare_steps_per_s']:,.0f} ({1e6 / c['bare_steps_per_s']:.2f} us/step)",
        )
        add(
            f"closed loop, paper-2d-moving, camera+EKF, {dur:.0f} s [steps/s]",
            f"{c['ekf_steps_per_s']:,.0f}",
        )
        add("  ratio closed loop / bare (median of per-rep ratios)", f"{c['ekf_ratio']:.3f}")
        add("  real-time factor", f"{c['ekf_rtf']:.0f}")
        add(
            "closed loop, guidance fed truth (no camera/EKF) [steps/s]",
            f"{c['truth_steps_per_s']:,.0f}",
        )
        add("  ratio truth-fed / bare", f"{c['truth_ratio']:.3f}")
        add("  real-time factor", f"{c['truth_rtf']:.0f}")
    if "lockstep" not in skip:
        for _ in range(1 if a.quick else 3):
            c = closed_loop_lockstep("paper-2d-moving", dur)
            tr = closed_loop_lockstep("paper-2d-moving", dur, "truth")
            add(f"lockstep ({dur:.0f} s, 0.5 s chunks): closed loop camera+EKF / bare",
                f"{c['ratio']:.3f} (RTF {c['rtf']:.0f}; bare {c['bare_us']:.2f} us/step); "
                f"truth-fed / bare {tr['ratio']:.3f}")  # fmt: skip
    if "features" not in skip:
        for label, f in feature_ratios(dur, reps).items():
            add(
                f"closed loop / bare mj_step on its model, camera+EKF, {label}, {dur:.0f} s",
                f"{f['ratio']:.3f} (RTF {f['rtf']:.0f}; bare {f['bare_us']:.2f} us/step)",
            )
    if "rendered" not in skip:
        rc = rendered_cost(20.0, 2 if a.quick else 3)
        add("closed loop, rendered detector 320x240 / model detector, paper-2d-moving, 20 s",
            f"{rc['ratio']:.3f} (RTF {rc['rtf']:.1f})")  # fmt: skip
        rw = rendered_cost(20.0, 2 if a.quick else 3, ("camera.window_px=64",))
        add("  the same with a 64 px window (camera.window_px)",
            f"{rw['ratio']:.3f} (RTF {rw['rtf']:.1f})")  # fmt: skip
    if "realistic" not in skip:
        r = realistic_comparison(dur / 4, reps)
        add(
            f"closed loop, paper-2d-moving-real (navigator + pose errors), {dur / 4:.0f} s "
            "[steps/s]",
            f"{r['real_steps_per_s']:,.0f}",
        )
        add("  ratio realistic / ideal sensors (median of per-rep ratios)", f"{r['ratio']:.3f}")
        lr = closed_loop_lockstep("paper-2d-moving-real", dur / 2)
        add(f"lockstep ({dur / 2:.0f} s): paper-2d-moving-real (a real vehicle) / bare",
            f"{lr['ratio']:.3f} (RTF {lr['rtf']:.0f}; "
            f"bare {lr['bare_us']:.2f} us/step)")  # fmt: skip
        add("  one navigator update (sensors + compiled filter step) [us]",
            f"{navigator_update_us():.2f}")  # fmt: skip
    if "profile" not in skip:
        for name in ("paper-2d-moving", "paper-2d-moving-real"):
            prof = stage_profile(name, dur / 4)
            for k, (share, us) in sorted(prof.items(), key=lambda kv: -kv[1][0]):
                add(f"  profile {name}: {k}",
                    f"{100 * share:5.1f} % ({us:.2f} us per physics step)")  # fmt: skip
    if "fleet" not in skip:
        for n, ratio in fleet_cost(dur / 4, reps).items():
            add(f"fleet: coop-2d-moving, {n} vehicles / 1 vehicle, wall time [-]", f"{ratio:.2f}")
    if "kinematic" not in skip:
        add(
            "kinematic unicycle, paper-2d-moving 400 s at 100 Hz [s]", f"{kinematic_time(reps):.3f}"
        )
    if "field" not in skip:
        add("lyapunov_field_3d on 10^6 points, one call [s]", f"{field_eval_time(reps):.3f}")
    if "rss" not in skip:
        rss, size = rss_and_log_size(400.0)
        add("peak RSS of a 400 s run (fresh process) [MB]", f"{rss:.0f}")
        add("log.npz of a 400 s run [MB]", f"{size:.2f}")
    if "envs" not in skip:
        for pol, cdt in (("hover", 0.04), ("guidance", 0.02)):
            ev = env_steps("paper-2d-moving", dur, reps, pol, cdt)
            if ev is None:
                add("environment steps", "skipped (gymnasium not installed)")
                break
            add(f"Gymnasium env, velocity, camera+EKF, {pol} policy, {1e3 * cdt:.0f} ms [steps/s]",
                f"{ev['env_steps_per_s']:,.0f} (RTF {ev['env_rtf']:.0f})")  # fmt: skip
            add("  bare rollout, same scenario, real-time factor", f"{ev['rollout_rtf']:.0f}")
            add("  ratio env / bare rollout (median of per-rep ratios)", f"{ev['ratio']:.3f}")
    if "sweep" not in skip:
        # 12 runs: the two worker processes start once (~1.5 s each); fewer runs would
        # measure mostly that start-up rather than sweep throughput.
        sw = sweep_throughput(100.0 if a.quick else 400.0, 4 if a.quick else 12)
        if sw is None:
            add("sweep throughput", "skipped (standoff_mj.app.sweep unavailable)")
        else:
            add("sweep, 1 worker [runs/min]", f"{sw[1]:.1f}")
            add("sweep, 2 workers [runs/min]", f"{sw[2]:.1f}")
            add("  ratio 2 / 1 workers (median of alternating pairs)", f"{sw['ratio']:.2f}")
    if "render" not in skip:
        rf = render_figures()
        if rf is None:
            add("rendering", "skipped (standoff_mj.viz.render unavailable)")
        else:
            add("render: GL renderer, quality profile", f"{rf['gl_renderer']}, {rf['quality']}")
            full = render_figures(quality="full")
            for label, r in (("", rf), (", full quality", full)):
                for view, ms in r["ms"].items():
                    over = float(r["overhead_pct"][view])
                    add(
                        f"render {r['width']}x{r['height']}{label}: {view} [ms] pipeline / bare",
                        f"{ms:.1f} / {r['bare_ms'][view]:.1f} (+{over:.0f} %)",
                    )
    if "vision" not in skip:
        for size, (t_r, t_d) in vision_figures().items():
            add(f"rendered camera {size}: render / detect [ms per frame]", f"{t_r:.1f} / {t_d:.1f}")
        rend = ('camera.detector="rendered"',)
        for f in ("colour", "learned"):
            lk = closed_loop_lockstep("paper-2d-moving", 20.0,
                                      overrides=(*rend, f'camera.finder="{f}"'))  # fmt: skip
            add(f"lockstep (20 s): paper-2d-moving, rendered 320x240, {f} finder / bare",
                f"{lk['ratio']:.4f} (RTF {lk['rtf']:.1f}; "
                f"bare {lk['bare_us']:.2f} us/step)")  # fmt: skip
    if "rotorpy" not in skip:
        rp = rotorpy_rtf(a.rotorpy_python)
        if rp is None:
            add("RotorPy SE3, 60 s 5 m circle, real-time factor", "not installed")
        elif not rp["completed"]:
            add(
                "RotorPy SE3, 60 s 5 m circle at 100 Hz, real-time factor",
                f"did not complete: {rp['exit_status']} at t = {rp['t_sim_s']:.2f} s",
            )
        else:
            ours = closed_loop_comparison("paper-2d-moving", 60.0, reps)["ekf_rtf"]
            add("RotorPy SE3, 60 s 5 m circle at 100 Hz, real-time factor", f"{rp['rtf']:.1f}")
            add("  RotorPy position tracking RMSE over the circle [m]", f"{rp['pos_rmse_m']:.3f}")
            add("standoff_mj 6-DOF + camera + EKF, 60 s flight, real-time factor", f"{ours:.1f}")
            add("  ours / RotorPy", f"{ours / rp['rtf']:.2f}")
            te = tracking_error(60.0)
            add("  ours: |v - v_cmd| RMS over t = 10-60 s [m/s]", f"{te['vel_rms']:.3f}")
            add("  ours: standoff RMS, final 60 s of the 400 s preset [m]",
                f"{te['standoff_rms']:.3f}")  # fmt: skip
    if not a.no_write:
        path = ROOT / "BENCHMARKS.md"
        head = "" if path.exists() else "# Benchmarks\n\nAppended by `python -m benchmarks`.\n"
        stamp = _dt.datetime.now().strftime("%Y-%m-%d %H:%M")
        lines = [head, f"\n## {stamp}{' (quick)' if a.quick else ''}\n", f"\n{machine()}\n\n"]
        lines += ["| figure | value |\n", "|---|---|\n"]
        lines += [f"| {k.strip()} | {v} |\n" for k, v in rows]
        with path.open("a") as f:
            f.writelines(lines)
        print(f"appended to {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
