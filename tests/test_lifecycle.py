"""Issue #24: what users and machines do to a run (signals, start-up, wall time, messages).

Each test here failed on the code before the issue: SIGTERM/SIGHUP killed the process with
nothing on disk; an interrupted run wrote ``"metrics": null`` and "fewer than 2 samples";
a Ctrl-C during the imports printed a traceback; ``replay`` of a log without a column
exited 1 with a KeyError; a bad ``MUJOCO_GL`` printed a traceback; the summary's wall
time left out the model's build and kernel compilation.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import standoff_mj
from standoff_mj.app import cli, guarded
from standoff_mj.app.commands.demo import DemoRow, demo_table
from standoff_mj.app.summary import format_summary
from standoff_mj.config import scenario as sc
from standoff_mj.sim.log import Log

ROOT = Path(__file__).resolve().parent.parent
CLI = [sys.executable, "-m", "standoff_mj"]


def _env(**extra: str) -> dict:
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), PYTHONUNBUFFERED="1")
    env.update(extra)
    return env


def _as_from_a_terminal() -> None:
    # pytest-xdist's workers ignore SIGINT and SIGHUP, and a child inherits ignored signals
    # (which the CLI rightly keeps ignored, as under nohup): give it a terminal's defaults.
    for sig in (signal.SIGINT, signal.SIGHUP):
        signal.signal(sig, signal.SIG_DFL)


def _start(argv: list[str], **env: str) -> subprocess.Popen:
    return subprocess.Popen(
        [*CLI, *argv], cwd=ROOT, env=_env(**env), stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True, preexec_fn=_as_from_a_terminal,
    )  # fmt: skip


class _Stderr:
    """Reads a process's stderr in a thread (tqdm writes '\\r' updates, no newlines)."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self.text = ""
        self._t = threading.Thread(target=self._read, args=(proc,), daemon=True)
        self._t.start()

    def _read(self, proc: subprocess.Popen) -> None:
        while ch := proc.stderr.read(1):
            self.text += ch

    def wait_for(self, pattern: str, timeout: float, poll: float = 0.05) -> re.Match | None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if m := re.search(pattern, self.text):
                return m
            time.sleep(poll)
        return None

    def join(self) -> str:
        self._t.join(timeout=10)
        return self.text


# SIGINT is Ctrl-C; SIGTERM is what `timeout` and batch schedulers send; SIGHUP a closed
# terminal. Each must keep the partial log and its metrics and exit 128 + n.
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_a_signal_in_flight_keeps_the_partial_log_metrics_and_exits_128_plus_n(tmp_path, sig):
    out = tmp_path / "run"
    argv = ["run", "paper-2d-static", "--set", "duration=400", "--out", str(out), "--progress"]
    proc = _start(argv)
    err = _Stderr(proc)
    # The progress bar counts simulated seconds: wait until 5 s have flown (cold kernels
    # can take ~15 s on this 2-core machine before the first step).
    seen = err.wait_for(r"\b([5-9]|\d\d+)(\.\d+)?/400", timeout=120)
    assert seen, err.text[-2000:]
    proc.send_signal(sig)
    rc = proc.wait(timeout=60)
    stdout = proc.stdout.read()
    stderr = err.join()
    assert rc == 128 + sig, (rc, stderr[-2000:])
    assert "Traceback" not in stderr
    rec = json.loads((out / "metrics.json").read_text())
    assert rec["status"] == "interrupted" and rec["exit_code"] == 128 + sig
    assert signal.Signals(sig).name in rec["reason"], rec["reason"]
    log = Log.load_npz(out / "log.npz")
    assert 2 <= len(log) and float(log.t[-1]) < 400.0
    # Metrics of what was flown, not null (the old "fewer than 2 samples" with 2446 kept).
    assert rec["metrics"] is not None and np.isfinite(rec["metrics"]["standoff_rms"])
    assert "fewer than 2 samples" not in stdout
    assert re.search(r"not judged: the run stopped at t = \d", stdout), stdout


# Where the signal lands, found from the child's own import log (``-X importtime`` writes a
# line as each module's import ends), not from a delay that a faster or busier machine
# moves into the run (0.3 s and 1 s were: 1 s became the run's kernel load here): in the
# CLI's imports, its handlers installed (after its first module), and just after them
# (between the call of the CLI's main and its own handler, then the parser's set-up and the
# command's lazy imports: the config, MuJoCo, numba's C extensions, where a bare
# KeyboardInterrupt made CPython kill the process with SIGINT at exit, status -2).
@pytest.mark.parametrize("after", ["standoff_mj.app.artifacts", "standoff_mj.app.cli"])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_during_the_imports_is_one_line_not_a_traceback(sig, after, tmp_path):
    proc = subprocess.Popen(
        [sys.executable, "-X", "importtime", "-m", "standoff_mj", "run", "paper-2d-static",
         "--set", "duration=1", "--out", str(tmp_path / "x")],
        cwd=ROOT, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=_as_from_a_terminal,
    )  # fmt: skip
    err = _Stderr(proc)
    assert err.wait_for(rf"\|\s+{re.escape(after)}\n", timeout=60, poll=0.005), err.text[-2000:]
    proc.send_signal(sig)
    rc = proc.wait(timeout=60)
    stderr = "\n".join(x for x in err.join().splitlines() if not x.startswith("import time:"))
    assert rc == 128 + sig, (rc, stderr)
    assert "Traceback" not in stderr and "interrupted" in stderr, stderr
    assert len(stderr.strip().splitlines()) == 1, stderr
    assert not (tmp_path / "x").exists()  # nothing ran: nothing half-written


def test_a_signal_in_native_code_is_delivered_after_it():
    """A signal inside a numba compile (llvmlite's ctypes callbacks swallow what a handler
    raises: a Ctrl-C there was printed as a traceback and lost, the run flew on) is held
    by :class:`standoff_mj.interrupts.native_section` and raised as it ends."""
    code = """
import os, signal
from standoff_mj import interrupts
from standoff_mj.app import entry
from standoff_mj.sim.status import Interrupted
entry.install_signal_handlers()
try:
    with interrupts.native_section():
        os.kill(os.getpid(), signal.SIGTERM)
        print("held", flush=True)
    print("not raised")
except Interrupted as e:
    print("raised after", e)
"""
    p = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=_env(), capture_output=True,
                       text=True, timeout=120)  # fmt: skip
    assert p.stdout.split("\n")[:2] == ["held", "raised after SIGTERM"], (p.stdout, p.stderr)


def test_a_signal_inside_a_c_extension_import_is_an_interruption(monkeypatch, tmp_path, capsys):
    """A clean clone's CI run: SIGINT 1 s in landed while MuJoCo's C extension initialised,
    and CPython turned our exception into ``ImportError: initialization failed`` (context:
    ours); the run printed a traceback and exited 1. Both the CLI and a guarded run see the
    interruption behind it."""
    from standoff_mj.sim import rollout
    from standoff_mj.sim.status import Interrupted

    def import_fails(*_a, **_k):
        try:
            raise Interrupted(signal.SIGTERM)
        except Interrupted:
            raise ImportError("initialization failed") from None  # context kept, as CPython

    monkeypatch.setattr(rollout, "build_rollout", import_fails)
    s = standoff_mj.load_scenario("paper-2d-static", ["duration=1"])
    res = guarded.run_guarded(s, catch_interrupt=True)
    assert res.status == "interrupted" and "SIGTERM" in res.reason, res.reason
    with pytest.raises(KeyboardInterrupt):  # not caught: raised as the interruption it is
        guarded.run_guarded(s, catch_interrupt=False)
    monkeypatch.setattr(guarded, "run_guarded", import_fails)
    rc = cli.main(["run", "paper-2d-static", "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert rc == 128 + signal.SIGTERM and "Traceback" not in err and "SIGTERM" in err, err

    # An ImportError of its own stays an ImportError.
    def plain(*_a, **_k):
        raise ImportError("no module named foo")

    monkeypatch.setattr(guarded, "run_guarded", plain)
    with pytest.raises(ImportError):
        cli.main(["run", "paper-2d-static", "--out", str(tmp_path / "y")])


def test_a_bad_mujoco_gl_is_one_line_and_exit_2(tmp_path):
    out = tmp_path / "run"
    argv = ["run", "paper-2d-static", "--set", "duration=1", "--out", str(out), "--video"]
    p = subprocess.run([*CLI, *argv], cwd=ROOT, env=_env(MUJOCO_GL="vulkan-please"),
                       capture_output=True, text=True, timeout=120)  # fmt: skip
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "vulkan-please" in lines[0] and "egl" in lines[0], p.stderr
    assert not out.exists()


def test_usage_errors_name_the_command_once(capsys):
    assert cli.main(["run"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("standoff-mj run: error:"), err
    assert err.count("standoff-mj") == 1, err  # was "standoff-mj: error: standoff-mj run: ..."


def test_overrides_from_python_are_not_called_set(tmp_path):
    with pytest.raises(sc.ScenarioError) as e:
        sc.apply_overrides(sc.load("paper-2d-static"), ["guidance.radiu=3"])
    assert "--set" not in str(e.value) and "guidance.radiu" in str(e.value)


@pytest.fixture(scope="module")
def cli_run_20s(tmp_path_factory):
    """A 20 s run's output folder, its stdout and its exit code."""
    out = tmp_path_factory.mktemp("short") / "run"
    p = subprocess.run(
        [*CLI, "run", "paper-2d-static", "--set", "duration=20", "--out", str(out)],
        cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    return out, p.stdout, p.returncode


def test_a_20_s_run_gives_no_rmse_of_one_sample(cli_run_20s):
    _, stdout, rc = cli_run_20s
    assert rc in (0, 1), stdout
    line = next(x for x in stdout.splitlines() if x.strip().startswith("estimate"))
    # The horizontal RMSE counts from t >= 20 s: a 20 s run has one sample there.
    assert " 1 samples" not in line and "RMSE - (it counts from t >= 20 s" in line, line


def test_replay_of_a_log_without_a_column_is_bad_input(cli_run_20s, tmp_path, capsys):
    out, _, _ = cli_run_20s
    with np.load(out / "log.npz") as z:
        arrays = {k: z[k] for k in z.files if k != "uav_quat"}
    bad = tmp_path / "bad"
    bad.mkdir()
    np.savez(bad / "log.npz", **arrays)
    assert cli.main(["replay", str(bad), "--mavlink", "127.0.0.1:1"]) == 2
    err = capsys.readouterr().err.strip()
    assert "uav_quat" in err and len(err.splitlines()) == 1, err


def test_replay_of_a_folder_without_a_log_names_the_folder(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["replay", ".", "--mavlink", "127.0.0.1:1"]) == 2
    err = capsys.readouterr().err
    assert "in the folder '.'" in err and str(tmp_path) in err, err


def test_the_run_wall_time_includes_the_build(monkeypatch):
    """One wall time: the whole run's, the model's build (and kernel compilation) included."""
    from standoff_mj.sim import rollout

    real = rollout.build_rollout

    def slow_build(*a, **k):
        time.sleep(0.5)  # stands in for a cold kernel build
        return real(*a, **k)

    monkeypatch.setattr(rollout, "build_rollout", slow_build)
    res = guarded.run_guarded(sc.apply_overrides(sc.load("paper-2d-static"), ["duration=0.2"]))
    assert res.wall_time >= 0.5, res.wall_time  # was the loop's alone (~0.05 s)
    text = format_summary(res, Path("/x"), {}, [], res.exit_code)
    assert f"in {res.wall_time:.2f} s wall" in text


def test_demo_table_rtf_and_wall_are_the_same_definition():
    row = DemoRow("p", "ok", 0, 1.0, 1.0, 1.0, 1.0, simulated_s=400.0, wall_time=20.0,
                  outputs_s=140.0, out_dir="/x", files=(), notes=())  # fmt: skip
    table = demo_table([row])
    head, body = table.splitlines()
    cols = re.split(r"\s{2,}", head.strip())
    vals = re.split(r"\s{2,}", body.strip())
    cells = dict(zip(cols, vals, strict=True))
    assert cells["RTF"] == "20" and cells["wall [s]"] == "20.0"  # 400 s / 20 s, not /160
    assert cells["outputs [s]"] == "140"


@pytest.mark.slow
def test_a_cold_start_says_it_compiles_and_for_how_long(tmp_path):
    # An empty numba cache stands for a fresh clone (the kernels' ~8-12 s first build).
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    argv = ["run", "paper-2d-static", "--set", "duration=0.5", "--out", str(tmp_path / "a")]
    cold = subprocess.run([*CLI, *argv], cwd=ROOT, env=_env(**env), capture_output=True,
                          text=True, timeout=600)  # fmt: skip
    assert cold.returncode in (0, 1), cold.stderr
    assert "compiling the numba kernels (once" in cold.stderr, cold.stderr
    m = re.search(r"kernels compiled in ([\d.]+) s", cold.stderr)
    assert m, cold.stderr
    wall = float(re.search(r"in ([\d.]+) s wall", cold.stdout).group(1))
    assert wall >= float(m.group(1)), cold.stdout  # the summary's wall holds the build
    argv[-1] = str(tmp_path / "b")
    warm = subprocess.run([*CLI, *argv], cwd=ROOT, env=_env(**env), capture_output=True,
                          text=True, timeout=600)  # fmt: skip
    assert "compiling" not in warm.stderr and "kernels compiled" not in warm.stderr, warm.stderr


_SIGNAL_WHILE_WRITING = """
import os, signal, sys
from standoff_mj.app import entry
entry.install_signal_handlers()
from standoff_mj.app import cli
from standoff_mj.sim.log import Log
import standoff_mj.viz.plots as plots

def kill_self(real):
    def f(*a, **k):
        os.kill(os.getpid(), signal.SIGTERM)  # lands while the run's files are written
        return real(*a, **k)
    return f

if sys.argv[1] == "log":
    Log.save_npz = kill_self(Log.save_npz)
else:
    plots.plot_run = kill_self(plots.plot_run)
sys.exit(cli.main(["run", "paper-2d-static", "--set", "duration=5", "--out", sys.argv[2],
                   "--plots"]))
"""


@pytest.mark.parametrize("when", ["log", "plots"])
def test_a_signal_while_the_files_are_written_keeps_them_whole(tmp_path, when):
    """A finished run is not lost to a signal that lands as it is saved: the core files are
    finished first (held), plots and video stop at once (minutes of optional work)."""
    out = tmp_path / "run"
    p = subprocess.run([sys.executable, "-c", _SIGNAL_WHILE_WRITING, when, str(out)], cwd=ROOT,
                       env=_env(), capture_output=True, text=True, timeout=300)  # fmt: skip
    assert p.returncode == 143, p.stderr
    assert "while writing" in p.stderr and "Traceback" not in p.stderr, p.stderr
    rec = json.loads((out / "metrics.json").read_text())
    assert rec["status"] in ("ok", "not_converged")  # the run itself finished
    assert len(Log.load_npz(out / "log.npz")) > 2
    if when == "plots":
        assert any("interrupted by SIGTERM" in w for w in rec["warnings"]), rec["warnings"]


def test_a_signal_a_library_swallows_during_the_imports_still_stops_the_run(monkeypatch, capsys):
    # A signal inside a C extension's initialisation reaches Python as an ImportError, and
    # a library probing an optional module (`try: import x except ImportError`) swallows
    # it: the run used to fly on and exit 1 (seen once on a clean clone under load). The
    # entry point remembers the signal and stops before the CLI.
    from standoff_mj.app import entry

    def probe_swallowing_the_signal():
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1.0)  # the handler raises here
        except KeyboardInterrupt:
            pass  # what `except ImportError` around a C extension's init does to it
        return None

    old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    monkeypatch.setattr(entry, "backend_problem", probe_swallowing_the_signal)
    monkeypatch.setattr(entry, "_raised", None)
    try:
        code = entry.main(["scenarios"])
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    assert code == 128 + signal.SIGTERM
    err = capsys.readouterr().err
    assert "interrupted (SIGTERM) while starting" in err


def test_a_signal_swallowed_while_the_rollout_is_built_stops_it(monkeypatch):
    # The run's own lazy imports (MuJoCo, numba, filterpy) come after the CLI's: a signal
    # swallowed there stops the run as interrupted too, with the signal's exit code.
    from standoff_mj.app import entry

    monkeypatch.setattr(entry, "_raised", int(signal.SIGTERM))
    s = sc.apply_overrides(sc.load("paper-2d-static"), ["duration=1"])
    r = guarded.run_guarded(s, catch_interrupt=True)
    assert str(getattr(r.status, "value", r.status)) == "interrupted"
    assert r.exit_code == 128 + signal.SIGTERM
