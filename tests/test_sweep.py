"""Sweeps: rows independent of workers and backend, resume after a kill, failures as rows."""

import csv
import math
import os
import signal
import socket
import subprocess
import sys
import time

import pytest

from standoff_mj.app import cli, guarded
from standoff_mj.app import sweep as sw
from standoff_mj.sim.rollout import Result

# 2 grid values x 4 seeds of 5 s 6-DOF runs on the EKF (~0.1 s each).
BASE = ["paper-2d-moving", "--set", "duration=5"]
GRID = ["--grid", "target.speed=5,10", "--seeds", "0:4"]


@pytest.fixture
def sweep_spec(scenario):
    """``sweep_spec(grid=("target.speed=5,10",), seeds="0:4", duration=5) -> SweepSpec``: a
    sweep of paper-2d-moving's ``duration``-second runs."""

    def make(grid=("target.speed=5,10",), seeds="0:4", duration=5):
        return sw.make_spec(scenario("paper-2d-moving", f"duration={duration}"), list(grid), seeds)

    return make


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _without_wall_time(rows):
    return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in rows]


def test_parse_seeds_and_grid():
    assert sw.parse_seeds("0:4") == (0, 1, 2, 3)
    assert sw.parse_seeds("7") == (7,)
    assert sw.parse_seeds("0:2,10") == (0, 1, 10)
    g = sw.parse_grid("wind.velocity=[0, 5, 0],[1.5, 0, 0]")
    assert g == sw.GridAxis("wind.velocity", ("[0, 5, 0]", "[1.5, 0, 0]"))
    for bad in ("4:2", "a:b", "1:", "-1", "1,1", ""):
        with pytest.raises(sw.SweepError, match="--seeds"):
            sw.parse_seeds(bad)
    for bad in ("target.speed", "=1,2", "target.speed=1,,2", "target..speed=1", "a.b=1,1"):
        with pytest.raises(sw.SweepError, match="--grid"):
            sw.parse_grid(bad)


def test_make_spec_checks_keys(scenario):
    base = scenario("paper-2d-moving")
    with pytest.raises(sw.SweepError, match="guidance.bogus"):
        sw.make_spec(base, ["guidance.bogus=1,2"], "0:2")
    with pytest.raises(sw.SweepError, match="section"):
        sw.make_spec(base, ["guidance=1,2"], "0:2")
    with pytest.raises(sw.SweepError, match="seeds"):
        sw.make_spec(base, ["seed=1,2"], "0:2")
    spec = sw.make_spec(base, ["target.speed=5,10", "guidance.kappa=0.5,1,2"], "0:3")
    tasks = spec.tasks()
    assert len(tasks) == 18 and [t.task_id for t in tasks] == list(range(18))
    assert (
        tasks[4].params == (("target.speed", "5"), ("guidance.kappa", "1")) and tasks[4].seed == 1
    )


BAD = [
    (["--seeds", "3:1"], "--seeds '3:1'"),
    (["--grid", "target.speed"], "--grid 'target.speed'"),
    (["--grid", "bogus.key=1,2"], "bogus.key"),
    (["--workers", "0"], "--workers"),
    (["--metric", "nope"], "--metric 'nope'"),
    (["--vs", "guidance.kappa"], "--vs 'guidance.kappa'"),
    (["--set", "duration=0"], "duration"),
    (["--backend", "slurm"], "--backend"),
]


@pytest.mark.parametrize(("extra", "needle"), BAD, ids=[n for _, n in BAD])
def test_sweep_bad_input_exits_2(tmp_path, capsys, extra, needle):
    out = tmp_path / "sw"
    argv = ["sweep", *BASE, "--grid", "target.speed=5,10", "--seeds", "0:2", "--out", str(out)]
    assert cli.main([*argv, *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err and "Traceback" not in err
    assert not out.exists()


def test_rows_do_not_depend_on_workers_and_resume_after_truncation(sweep_spec, tmp_path, capsys):
    one, two = tmp_path / "one", tmp_path / "two"
    t0 = time.perf_counter()
    # 5 s runs never converge: every row is not_converged, so the sweep exits 1.
    assert cli.main(["sweep", *BASE, *GRID, "--workers", "1", "--out", str(one)]) == 1
    t1 = time.perf_counter()
    assert cli.main(["sweep", *BASE, *GRID, "--workers", "2", "--out", str(two)]) == 1
    t2 = time.perf_counter()
    print(f"8 runs: 1 worker {t1 - t0:.1f} s, 2 workers {t2 - t1:.1f} s (incl. spawn)")
    rows1, rows2 = _rows(one / sw.RESULTS_FILE), _rows(two / sw.RESULTS_FILE)
    assert len(rows1) == 8 and [r["task_id"] for r in rows1] == [str(i) for i in range(8)]
    assert _without_wall_time(rows1) == _without_wall_time(rows2)
    assert {r["status"] for r in rows1} == {"not_converged"}
    assert all(r["standoff_rms"] and r["ekf_pos_rmse"] for r in rows1)
    for name in (sw.SUMMARY_FILE, sw.DEFINITION_FILE, "standoff_rms_vs_target.speed.png"):
        assert (one / name).is_file()
    summary = _rows(one / sw.SUMMARY_FILE)
    assert [s["target.speed"] for s in summary] == ["5", "10"] and summary[0]["n"] == "4"
    assert "standoff_rms_mean" in capsys.readouterr().out

    # A sweep killed part-way: 3 complete rows and one cut off mid-line.
    lines = (one / sw.RESULTS_FILE).read_text().splitlines(keepends=True)
    (one / sw.RESULTS_FILE).write_text("".join(lines[:4]) + lines[4][:25])
    report = sw.run_sweep(sweep_spec(), one, workers=1)
    assert (report.n_skipped, report.n_run) == (3, 5)
    resumed = _rows(one / sw.RESULTS_FILE)
    assert resumed[:3] == rows1[:3]  # untouched, wall time included: not rerun
    assert _without_wall_time(resumed) == _without_wall_time(rows1)
    # Nothing left to do: a rerun runs nothing.
    again = sw.run_sweep(sweep_spec(), one, workers=2)
    assert (again.n_skipped, again.n_run) == (8, 0)


def test_resume_refuses_a_different_definition(sweep_spec, tmp_path, capsys):
    out = tmp_path / "sw"
    sw.run_sweep(sweep_spec(seeds="0:1", grid=("target.speed=5,10",)), out, workers=1)
    # A value dropped (adding one grows the sweep instead: #24.2).
    argv = ["sweep", *BASE, "--grid", "target.speed=5", "--seeds", "0:1", "--out", str(out)]
    assert cli.main(argv) == 2
    assert "different sweep" in capsys.readouterr().err
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "x.txt").write_text("x")
    with pytest.raises(sw.SweepError, match="not empty"):
        sw.run_sweep(sweep_spec(), tmp_path / "junk", workers=1)


def test_failing_runs_become_rows(sweep_spec, tmp_path, monkeypatch):
    real = guarded.run_guarded

    def flaky(s, progress=None, catch_interrupt=False):
        if s.seed == 1:
            raise RuntimeError("injected failure")
        r = real(s, progress, catch_interrupt)
        if s.seed == 2:
            return Result(r.scenario, r.log, r.metrics, "diverged", "injected divergence", 0.0)
        return r

    monkeypatch.setattr(guarded, "run_guarded", flaky)
    spec = sweep_spec(grid=("target.speed=5,10",), seeds="0:3")
    report = sw.run_sweep(spec, tmp_path, workers=1)
    by = {(r["target.speed"], r["seed"]): r for r in report.rows}
    assert len(by) == 6
    assert by[("5", "0")]["status"] in ("ok", "not_converged")
    assert by[("5", "1")]["status"] == "error" and "injected failure" in by[("5", "1")]["reason"]
    assert by[("5", "2")]["status"] == "diverged"
    # Every row carries the exit code of its status (sim/status.py).
    assert by[("5", "1")]["exit_code"] == "3" and by[("5", "2")]["exit_code"] == "3"
    assert by[("5", "0")]["exit_code"] in ("0", "1")
    summary = sw.summarize(spec, report.rows, "standoff_rms")
    assert [s.n_failed for s in summary] == [2, 2]
    assert report.exit_code == 3
    # Failed rows are final: a rerun does not retry them.
    assert sw.run_sweep(spec, tmp_path, workers=1).n_run == 0


@pytest.mark.slow
def test_killed_sweep_resumes_only_the_missing_runs(sweep_spec, tmp_path):
    out = tmp_path / "sw"
    # Longer runs (~0.5 s each) so the kill lands part-way.
    cmd = [sys.executable, "-m", "standoff_mj.app.cli", "sweep", "paper-2d-moving"]
    cmd += ["--set", "duration=60", *GRID, "--workers", "1", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    results = out / sw.RESULTS_FILE
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        if results.is_file() and len(results.read_text().splitlines()) >= 3:  # header + 2
            break
        time.sleep(0.02)
    assert proc.poll() is None, "the sweep finished before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    done_before = _rows(results)
    assert 2 <= len(done_before) < 8
    assert (out / sw.LOCK_FILE).exists()  # a stale lock from the killed process
    report = sw.run_sweep(sweep_spec(duration=60), out, workers=2)
    assert report.n_skipped == len(done_before) and report.n_run == 8 - len(done_before)
    final = _rows(results)
    assert [r["task_id"] for r in final] == [str(i) for i in range(8)]
    by_id = {r["task_id"]: r for r in final}
    assert all(by_id[r["task_id"]] == r for r in done_before)


@pytest.mark.slow
def test_ray_backend_gives_the_same_rows(sweep_spec, tmp_path):
    ray = pytest.importorskip("ray", reason="ray is not installed (pip install 'standoff_mj[ray]')")
    local = sw.run_sweep(sweep_spec(), tmp_path / "local", workers=1)
    t0 = time.perf_counter()
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    started = time.perf_counter() - t0
    try:
        report = sw.run_sweep(sweep_spec(), tmp_path / "ray", workers=2, backend="ray")
    finally:
        ray.shutdown()
    print(f"ray start {started:.1f} s, 8 runs {time.perf_counter() - t0 - started:.1f} s")
    assert report.n_run == 8
    assert _without_wall_time(report.rows) == _without_wall_time(local.rows)
    assert _without_wall_time(_rows(tmp_path / "ray" / sw.RESULTS_FILE)) == _without_wall_time(
        _rows(tmp_path / "local" / sw.RESULTS_FILE)
    )


# ----------------------------------------------------------------------------- issue #11
def _fake_ray(monkeypatch, init):
    import types

    fake = types.ModuleType("ray")
    fake.is_initialized = lambda: False
    fake.init = init
    fake.shutdown = lambda: None
    monkeypatch.setitem(sys.modules, "ray", fake)


def test_ray_address_without_a_cluster_exits_2_and_writes_nothing(tmp_path, monkeypatch, capsys):
    """#11.3: `--backend ray --address auto` with no cluster: a clear message, nothing written."""

    def init(address=None, **kw):
        raise ConnectionError("Could not find any running Ray instance.")

    _fake_ray(monkeypatch, init)
    out = tmp_path / "big"
    argv = ["sweep", *BASE, "--seeds", "0:2", "--backend", "ray", "--address", "auto"]
    assert cli.main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert "--address auto" in err and "ray start --head" in err and "drop --address" in err
    assert not out.exists() and list(tmp_path.iterdir()) == []
    # --address means nothing without --backend ray.
    assert cli.main(["sweep", *BASE, "--address", "auto", "--out", str(out)]) == 2
    assert "--backend ray" in capsys.readouterr().err and not out.exists()


@pytest.mark.parametrize(
    ("values", "needle"),
    [("5,x", "grid point 1 (target.speed=x)"), ("5,25", "grid point 1 (target.speed=25)")],
)
def test_every_grid_point_is_checked_before_the_first_run(
    tmp_path, monkeypatch, capsys, values, needle
):
    """#11.4: a bad grid value (wrong type, faster than the UAV) exits 2 before any run."""
    ran = []
    monkeypatch.setattr(guarded, "run_guarded", lambda *a, **k: ran.append(1))
    out = tmp_path / "sw"
    argv = ["sweep", *BASE, "--grid", f"target.speed={values}", "--seeds", "0:2"]
    assert cli.main([*argv, "--workers", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err and "target.speed" in err
    assert ran == [] and not out.exists()


def test_sweep_exit_code_follows_the_worst_row(tmp_path, monkeypatch, capsys):
    """#11.4/#11.6: a failed row makes the sweep exit 3 (sim/status.py), not 0."""
    real = guarded.run_guarded

    def flaky(s, progress=None, catch_interrupt=False):
        if s.seed == 1:
            raise RuntimeError("injected failure")
        return real(s, progress, catch_interrupt)

    monkeypatch.setattr(guarded, "run_guarded", flaky)
    argv = ["sweep", *BASE, "--seeds", "0:2", "--workers", "1", "--out", str(tmp_path / "sw")]
    assert cli.main(argv) == 3
    text = capsys.readouterr().out
    assert "failed: task 1 (seed 1): error: RuntimeError: injected failure" in text
    assert text.rstrip().endswith("exit 3")


def test_infeasible_grid_point_warns(tmp_path, capsys):
    """#11.7: a grid point faster than guidance follows is flagged before the runs."""
    argv = ["sweep", "paper-2d-moving", "--model", "kinematic", "--set", "duration=2"]
    argv += ["--grid", "target.speed=5,19", "--workers", "1", "--out", str(tmp_path / "sw")]
    assert cli.main(argv) == 1
    warnings = [ln for ln in capsys.readouterr().err.splitlines() if "warning:" in ln]
    assert len(warnings) == 1 and "grid point 1 (target.speed=19)" in warnings[0]


def test_sweep_refuses_an_unwritable_out(tmp_path, capsys):
    """#11.2 for sweep --out: exit 2 before any run, nothing left behind."""
    if os.geteuid() == 0:
        target = "/proc/standoff-mj-test/sweep"
    else:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        target = str(ro / "sw")
    assert cli.main(["sweep", *BASE, "--seeds", "0:2", "--out", target]) == 2
    err = capsys.readouterr().err
    assert "cannot write" in err and "Traceback" not in err
    assert not any(p.name.startswith(".") for p in tmp_path.iterdir())


def test_sweep_plot_axes_have_units(sweep_spec, tmp_path):
    """#11.10"""
    from standoff_mj.app.sweep.summary import figure_metric
    from standoff_mj.app.sweep.units import axis_label, key_unit, metric_unit

    spec = sweep_spec(seeds="0:2")
    report = sw.run_sweep(spec, tmp_path / "sw", workers=1)
    ax = figure_metric(spec, report.rows, "standoff_rms", "target.speed").axes[0]
    assert ax.get_xlabel() == "target.speed [m/s]" and ax.get_ylabel() == "standoff_rms [m]"
    ax = figure_metric(spec, report.rows, "settling_time", "seed").axes[0]
    assert ax.get_xlabel() == "seed [-]" and ax.get_ylabel() == "settling_time [s]"

    assert axis_label("target.speed", key_unit("target.speed")) == "target.speed [m/s]"
    assert axis_label("standoff_rms", metric_unit("standoff_rms")) == "standoff_rms [m]"
    assert key_unit("camera.latency_s") == "s" and key_unit("seed") == "-"
    assert all(metric_unit(m) for m in sw.spec.SUMMARY_METRICS)


# ----------------------------------------------------------------------------- issue #18
def test_stage_package_ships_the_models_inside(tmp_path):
    """What a cluster node gets: the package with its MJCF at standoff_mj/models, so a
    Python that imports it from there (nothing else on its path) loads the scene."""
    from standoff_mj.app.sweep.backends import stage_package

    stage = stage_package(tmp_path / "ship")
    assert (stage / "standoff_mj" / "models" / "scene.xml").is_file()
    assert (stage / "standoff_mj" / "config" / "presets").is_dir()
    assert not list(stage.rglob("__pycache__")) and not list(stage.rglob("*.pyc"))
    code = (
        "import sys; sys.path.insert(0, sys.argv[1]); import standoff_mj, mujoco; "
        "from standoff_mj.world.physics import models_dir; "
        "m = mujoco.MjModel.from_xml_path(str(models_dir() / 'scene.xml')); "
        "print(standoff_mj.__file__); print(models_dir()); print(m.nu)"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "STANDOFF_MJ_MODELS")}
    out = subprocess.run(
        [sys.executable, "-c", code, str(stage)], env=env, cwd=tmp_path,
        capture_output=True, text=True, check=True,
    ).stdout.split()  # fmt: skip
    assert out[0] == str(stage / "standoff_mj" / "__init__.py")
    assert out[1] == str(stage / "standoff_mj" / "models") and out[2] == "4"


def test_ray_task_lost_with_its_node_gets_no_row_and_is_run_on_resume(
    sweep_spec, tmp_path, monkeypatch
):
    """A Ray task whose worker or node died past the retries is lost, not recorded as
    failed: no row, the sweep exits 3, and rerunning it runs just that task."""
    import types

    from standoff_mj.app.sweep.task import run_task

    class NodeDiedError(Exception):
        pass

    fake = types.ModuleType("ray")
    fake.is_initialized = lambda: True  # a caller's Ray: the sweep neither starts nor stops it
    retries = []

    def remote(num_cpus, max_retries):
        retries.append(max_retries)
        return lambda fn: types.SimpleNamespace(remote=lambda t: t)

    def get(t):
        if t.seed == 1:
            raise NodeDiedError("the node running this task died")
        return run_task(t), "node-a"

    fake.remote = remote
    fake.wait = lambda pending, num_returns: (pending[:1], pending[1:])
    fake.get = get
    monkeypatch.setitem(sys.modules, "ray", fake)
    spec = sweep_spec(seeds="0:3", grid=("target.speed=5",))
    report = sw.run_sweep(spec, tmp_path / "sw", backend="ray")
    assert retries and retries[0] >= 1  # Ray itself reruns a task whose node died
    assert (report.n_run, report.n_lost) == (2, 1) and report.exit_code == 3
    assert "NodeDiedError" in report.lost_reason
    assert report.rows_per_node == (("node-a", 2),)
    assert [r["seed"] for r in _rows(tmp_path / "sw" / sw.RESULTS_FILE)] == ["0", "2"]
    monkeypatch.delitem(sys.modules, "ray")
    again = sw.run_sweep(spec, tmp_path / "sw", workers=1)
    assert (again.n_skipped, again.n_run, again.n_lost) == (2, 1, 0)
    local = sw.run_sweep(spec, tmp_path / "local", workers=1)
    assert _without_wall_time(again.rows) == _without_wall_time(local.rows)


def test_grid_accepts_keys_a_scenario_may_leave_unset(scenario):
    """The same rule as --set (config.scenario.may_be_unset): a key the resolved scenario
    leaves out (rotors.tau_up, ekf.dim, a target profile's field) can still be swept."""
    base = scenario("paper-2d-static", 'rotors.model="speed"')
    spec = sw.make_spec(base, ["rotors.tau_up=0.01,0.02", "target.position=[0.0, 5.0, 0.0]"], "0")
    assert len(spec.points()) == 2
    with pytest.raises(sw.SweepError, match="rotors.bogus"):
        sw.make_spec(base, ["rotors.bogus=1"], "0")


# ----------------------------------------------------------------------------- issue #24
def test_dead_ray_address_exits_2_at_once(tmp_path):
    """#24.1: `--address HOST:PORT` with no cluster there: exit 2 with one line naming the
    address, no Ray log lines, no banner, nothing written (it used to hang for minutes)."""
    pytest.importorskip("ray", reason="ray is not installed (pip install 'standoff_mj[ray]')")
    out = tmp_path / "sw"
    # Token auth as docs/cluster.md sets it up: without a token this Ray refuses before it
    # even tries to connect, which hides the hang of a driver retrying a dead GCS.
    env = {**os.environ, "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": "ab" * 32}
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))  # bound, never listening: a connect to it is refused
        address = f"127.0.0.1:{s.getsockname()[1]}"
        cmd = [sys.executable, "-m", "standoff_mj", "sweep", *BASE, "--seeds", "0:2"]
        cmd += ["--backend", "ray", "--address", address, "--out", str(out)]
        t0 = time.monotonic()
        try:
            # 30 s: importing Ray and the package takes 2-5 s on a loaded 2-core machine;
            # the old code was still retrying after 590 s.
            r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=30)
        except subprocess.TimeoutExpired:
            pytest.fail(f"sweep --address {address} still running after 30 s")
    took = time.monotonic() - t0
    print(f"dead --address: exit {r.returncode} after {took:.1f} s")
    err = r.stderr.strip()
    assert r.returncode == 2, err
    assert len(err.splitlines()) == 1 and f"--address {address}" in err, err
    assert "no Ray cluster answers" in err and "Traceback" not in err
    assert r.stdout == "" and not out.exists()  # no banner for a sweep that never ran (#24.3)


def _files(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_refused_sweep_prints_no_banner_and_writes_nothing(tmp_path, monkeypatch, capsys):
    """#24.3: a refusal found only at --out or the Ray connection comes before the
    "sweep ...: N runs -> DIR/" banner, and leaves the folder as it was."""
    out = tmp_path / "sw"
    argv = ["sweep", *BASE, "--seeds", "0:1", "--workers", "1", "--out", str(out)]
    assert cli.main(argv) in (0, 1)
    capsys.readouterr()
    before = _files(out)
    refused = [
        (["sweep", "paper-2d-moving", "--set", "duration=6", "--seeds", "0:1"], "differs in"),
        (["sweep", *BASE, "--seeds", "0:1", "--backend", "ray", "--address", "auto"], "auto"),
    ]
    _fake_ray(monkeypatch, lambda address=None, **kw: (_ for _ in ()).throw(ConnectionError()))
    for args, needle in refused:
        assert cli.main([*args, "--workers", "1", "--out", str(out)]) == 2
        cap = capsys.readouterr()
        assert cap.out == "" and needle in cap.err and len(cap.err.splitlines()) == 1
        assert _files(out) == before
    (tmp_path / "file").write_text("x")
    assert cli.main(["sweep", *BASE, "--out", str(tmp_path / "file")]) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and "not a directory" in cap.err


# Kinematic 2 s runs: the cheapest rows there are (~0.05 s each).
KIN = ["paper-2d-moving", "--model", "kinematic", "--set", "duration=2", "--workers", "1"]


def test_sweep_grows_by_seeds_and_grid_values_running_only_the_new_tasks(
    tmp_path, monkeypatch, capsys
):
    """#24.2: more seeds, or more values on a grid axis, over a finished sweep run only the
    new tasks; the rows (old ones reused as they were) and the summary cover all of them.
    Any other change is still refused."""
    ran = []
    real = guarded.run_guarded

    def counting(s, progress=None, catch_interrupt=False):
        ran.append((math.hypot(*s.target.motion.velocity), s.seed))  # target.speed [m/s]
        return real(s, progress, catch_interrupt)

    monkeypatch.setattr(guarded, "run_guarded", counting)  # --workers 1: runs in-process
    out = tmp_path / "sw"
    results = out / sw.RESULTS_FILE

    def sweep(*args):
        ran.clear()
        code = cli.main(["sweep", *KIN, *args, "--out", str(out)])
        return code, capsys.readouterr()

    code, _ = sweep("--grid", "target.speed=5", "--seeds", "0:2")
    assert code in (0, 1) and len(ran) == 2
    first = _rows(results)

    code, cap = sweep("--grid", "target.speed=5", "--seeds", "0:3")
    assert code in (0, 1) and cap.err == ""
    assert [s for _, s in ran] == [2] and "1 run(s) now, 2 already in" in cap.out
    grown = _rows(results)
    assert grown[:2] == first  # reused as they were, wall time included
    assert [r["seed"] for r in grown] == ["0", "1", "2"]
    assert _rows(out / sw.SUMMARY_FILE)[0]["n"] == "3"

    # A value ahead of the old one: the old rows become point 1, renumbered, not rerun.
    code, cap = sweep("--grid", "target.speed=3,5", "--seeds", "0:3")
    assert code in (0, 1) and cap.err == ""
    assert sorted(ran) == [(3.0, 0), (3.0, 1), (3.0, 2)]
    rows = _rows(results)
    assert [r["task_id"] for r in rows] == [str(i) for i in range(6)]
    assert [(r["target.speed"], r["seed"]) for r in rows] == [
        (v, s) for v in ("3", "5") for s in ("0", "1", "2")
    ]
    moved = {k: v for k, v in grown[0].items() if k not in ("task_id", "point")}
    assert {k: v for k, v in rows[3].items() if k not in ("task_id", "point")} == moved
    assert rows[3]["task_id"] == "3" and rows[3]["point"] == "1"
    summary = _rows(out / sw.SUMMARY_FILE)
    assert [(s["target.speed"], s["n"]) for s in summary] == [("3", "3"), ("5", "3")]
    assert sweep("--grid", "target.speed=3,5", "--seeds", "0:3")[1].out.count("0 run(s) now")

    # Anything else is refused as before, and leaves the folder as it was.
    before = _files(out)
    for args, what in [
        (["--set", "duration=3", "--grid", "target.speed=3,5", "--seeds", "0:3"], "scenario"),
        (["--grid", "target.speed=3,5", "--seeds", "0:2"], "seeds"),  # a seed dropped
        (["--grid", "target.speed=5", "--seeds", "0:3"], "grid"),  # a value dropped
        (["--grid", "target.speed=3,5", "--grid", "guidance.kappa=1", "--seeds", "0:3"], "grid"),
    ]:
        code, cap = sweep(*args)
        assert code == 2 and f"differs in: {what})" in cap.err and cap.out == "" and not ran
        assert _files(out) == before


def test_results_are_in_task_order_however_the_sweep_stops(sweep_spec, tmp_path, monkeypatch):
    """#24.4: rows finished out of order (a pool, Ray) are written in task order even when
    the sweep is interrupted, not left in completion order."""
    from standoff_mj.app.sweep.task import run_task

    def backwards_then_ctrl_c(todo, workers, emit):
        for t in reversed(todo[1:]):
            emit(run_task(t))
        raise KeyboardInterrupt

    monkeypatch.setattr(sw, "run_local", backwards_then_ctrl_c)
    spec = sweep_spec(seeds="0:2")
    with pytest.raises(KeyboardInterrupt):
        sw.run_sweep(spec, tmp_path, workers=2)
    assert [r["task_id"] for r in _rows(tmp_path / sw.RESULTS_FILE)] == ["1", "2", "3"]
    monkeypatch.undo()
    report = sw.run_sweep(spec, tmp_path, workers=1)
    assert (report.n_skipped, report.n_run) == (3, 1)
    assert [r["task_id"] for r in _rows(tmp_path / sw.RESULTS_FILE)] == ["0", "1", "2", "3"]
