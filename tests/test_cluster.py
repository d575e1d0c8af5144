"""A sweep on a real two-node Ray cluster: the package shipped, the rows the local ones.

Two nodes are started with ``ray start`` as separate processes on this machine, bound to
127.0.0.1 only, from a Python that cannot import ``standoff_mj`` (a venv that sees the
dependencies' site-packages but not the checkout or its editable finder). A sweep joins
them with ``--address``: its rows must equal the local backend's and come from both nodes,
which only works if the package (models included) reached them. Killing the worker node
while it runs a task must cost no row: Ray reruns the task on the head, and rerunning the
sweep command finds nothing left to do.

Loopback only: Ray turns ``127.0.0.1`` into the machine's network address (and binds to
all interfaces) unless ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``, its single-machine mode,
which ``ray start`` refuses for a second node; ``_LAUNCH_NODE`` lifts that one refusal.
"""

import csv
import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

import pytest

from standoff_mj.app import sweep as sw
from standoff_mj.config import scenario as sc

pytest.importorskip("ray", reason="ray is not installed (pip install 'standoff_mj[ray]')")
pytestmark = pytest.mark.slow

CHECKOUT = Path(__file__).resolve().parent.parent
# 4 seeds of 20 s 6-DOF runs on the EKF (~0.3 s each: long enough to kill one mid-run).
SWEEP = ["sweep", "paper-2d-moving", "--set", "duration=20", "--seeds", "0:4", "--workers", "2"]
START_TIMEOUT_S = 90.0  # a node on a loaded 2-core machine starts in 5-20 s
SWEEP_TIMEOUT_S = 180.0

# `ray start` for a second node when every process resolves addresses to loopback:
# RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0 keeps 127.0.0.1 (instead of the network address) but
# also makes `ray start` refuse a non-head node; only that refusal is lifted.
_LAUNCH_NODE = """\
import types
import ray._private.ray_constants as rc
from ray.scripts import scripts
consts = types.SimpleNamespace(**{k: getattr(rc, k) for k in dir(rc) if not k.startswith("__")})
consts.ENABLE_RAY_CLUSTER = True
scripts.ray_constants = consts
scripts.main()
"""

# The drivers' probe: which Python runs tasks on each node, whether it imports standoff_mj
# without the shipped package, and where it imports it from with it.
_PROBE = """\
import json, os, sys, time
import ray
from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy as On
from standoff_mj.app.sweep.backends import connect_ray

def bare():
    try:
        import standoff_mj
        return standoff_mj.__file__
    except ImportError as exc:
        return f"ImportError: {exc}"

def shipped():
    import mujoco
    import standoff_mj
    from standoff_mj.world.physics import models_dir
    m = mujoco.MjModel.from_xml_path(str(models_dir() / "scene.xml"))
    return [standoff_mj.__file__, str(models_dir()), m.nu, sys.executable]

address, neutral, checkout = sys.argv[1:4]
os.chdir(neutral)  # Ray puts a driver's folder on its workers' sys.path: not the checkout
ray.init(address=address, log_to_driver=False)
deadline = time.monotonic() + 60
while len([n for n in ray.nodes() if n["Alive"]]) < 2 and time.monotonic() < deadline:
    time.sleep(0.2)
nodes = sorted(n["NodeID"] for n in ray.nodes() if n["Alive"])
out = {"nodes": nodes, "bare": {}, "shipped": {}}
f = ray.remote(num_cpus=1)(bare)
for n in nodes:
    out["bare"][n] = ray.get(f.options(scheduling_strategy=On(n, soft=False)).remote())
ray.shutdown()
os.chdir(checkout)  # as a user would run a sweep: shipped, the checkout must not matter
session = connect_ray(address, 1)
g = ray.remote(num_cpus=1)(shipped)
for n in nodes:
    out["shipped"][n] = ray.get(g.options(scheduling_strategy=On(n, soft=False)).remote())
session.close()
print("PROBE " + json.dumps(out))
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _without_wall_time(rows):
    return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in rows]


def _clean_python(root: Path) -> Path:
    """A venv whose sys.path holds this interpreter's site-packages as a plain path.

    A path line in a ``.pth`` file is not a site directory: the ``.pth`` files inside it
    (the editable install's finder) are not run, so ``standoff_mj`` is not importable.
    """
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(root)], check=True)
    py = root / "bin" / "python"
    site = subprocess.run(
        [str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        check=True, capture_output=True, text=True,
    ).stdout.strip()  # fmt: skip
    deps = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    (Path(site) / "deps.pth").write_text("".join(f"{d}\n" for d in sorted(deps)))
    return py


def _node_env(token: str) -> dict[str, str]:
    """The environment of every Ray process here: loopback, a private token, no checkout."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_")}
    for k in ("PYTHONPATH", "STANDOFF_MJ_MODELS", "VIRTUAL_ENV"):
        env.pop(k, None)
    env.update(
        RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER="0",  # resolve 127.0.0.1 to itself: bind loopback
        RAY_AUTH_MODE="token",  # a token of this test's, never ~/.ray/auth_token
        RAY_AUTH_TOKEN=token,
        RAY_USAGE_STATS_ENABLED="0",
        # The head declares a killed node dead after ~1.5 s instead of ~30 s.
        RAY_health_check_period_ms="500",
        RAY_health_check_timeout_ms="500",
        RAY_health_check_failure_threshold="3",
    )
    return env


class _Node:
    """One ``ray start --block`` in its own process group (its raylet and workers too)."""

    def __init__(self, name, argv, env, cwd, log):
        self.name, self.log = name, log
        self._seen: set[int] = set()  # every process of this node seen so far
        with open(log, "wb") as f:
            self.proc = subprocess.Popen(
                argv, env=env, cwd=cwd, stdout=f, stderr=subprocess.STDOUT,
                start_new_session=True,
            )  # fmt: skip

    def wait_started(self, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if "Ray runtime started" in self.log.read_text(errors="replace"):
                return
            if self.proc.poll() is not None:
                break
            time.sleep(0.2)
        tail = self.log.read_text(errors="replace")[-3000:]
        pytest.fail(f"ray node {self.name} did not start (rc {self.proc.poll()}):\n{tail}")

    def pids(self) -> list[int]:
        """Live (not zombie) processes of this node: its process group and their children.

        The raylet starts its workers in sessions of their own, so they are found as its
        children (while it lives).
        """
        table = {}  # pid -> (ppid, pgrp)
        for d in Path("/proc").iterdir():
            if d.name.isdigit():
                try:
                    fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
                except OSError:
                    continue
                if fields[0] != "Z":  # state ppid pgrp ...
                    table[int(d.name)] = (int(fields[1]), int(fields[2]))
        mine = {p for p, (_, pgrp) in table.items() if pgrp == self.proc.pid}
        grew = True
        while grew:
            kids = {p for p, (ppid, _) in table.items() if ppid in mine} - mine
            mine |= kids
            grew = bool(kids)
        self._seen = self._seen | mine
        return sorted(mine)

    def titles(self) -> set[str]:
        """Process titles of this node's Ray processes (a worker running a task: ``ray::f``)."""
        out = set()
        for pid in self.pids():
            try:
                cmd = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")[0].decode()
            except (OSError, UnicodeDecodeError):
                continue
            if cmd.startswith("ray::"):
                out.add(cmd.split()[0])
        return out

    def kill(self) -> None:
        """SIGKILL every process of this node, by id (``ray stop`` would stop every Ray
        on this machine, other users' too), and wait until they are gone."""
        for pid in self.pids():
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        self.proc.wait(timeout=30)
        deadline = time.monotonic() + 30
        while self.alive() and time.monotonic() < deadline:
            time.sleep(0.1)

    def alive(self) -> list[int]:
        """Processes of this node still running (those seen at the last :meth:`pids`)."""
        return [p for p in self._seen if Path(f"/proc/{p}").exists() and _state(p) != "Z"]


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return "gone"


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    root = tmp_path_factory.mktemp("cluster")
    # Ray's unix sockets live in --temp-dir/session_<date>_<time>_<pid>/sockets/plasma_store
    # (64 bytes after --temp-dir): a path over 107 bytes cannot be bound, so a long pytest
    # base dir gets a short one under /tmp.
    temp = root / "ray"
    if len(str(temp)) + 64 > 107:
        temp = Path(tempfile.mkdtemp(prefix="smjray-"))
    temp.mkdir(exist_ok=True)
    py = _clean_python(root / "venv")
    token = secrets.token_hex(32)
    env = _node_env(token)
    launch = root / "launch_node.py"
    launch.write_text(_LAUNCH_NODE)
    gcs = _free_port()
    common = ["--node-ip-address=127.0.0.1", "--num-cpus=1", "--disable-usage-stats",
              "--object-store-memory=80000000", "--block"]  # fmt: skip
    nodes = []
    try:
        head = _Node(
            "head",
            [str(py), "-m", "ray.scripts.scripts", "start", "--head", f"--port={gcs}",
             f"--temp-dir={temp}", "--include-dashboard=false",
             f"--dashboard-port={_free_port()}", f"--dashboard-agent-listen-port={_free_port()}",
             f"--metrics-export-port={_free_port()}", *common],
            env, root, root / "head.log",
        )  # fmt: skip
        nodes.append(head)
        head.wait_started(START_TIMEOUT_S)
        worker = _Node(
            "worker",
            [str(py), str(launch), "start", f"--address=127.0.0.1:{gcs}",
             f"--dashboard-agent-listen-port={_free_port()}",
             f"--metrics-export-port={_free_port()}", *common],
            env, root, root / "worker.log",
        )  # fmt: skip
        nodes.append(worker)
        worker.wait_started(START_TIMEOUT_S)
        driver_env = {**env, "PYTHONPATH": str(CHECKOUT)}  # drivers run the checkout
        yield {
            "address": f"127.0.0.1:{gcs}", "head": head, "worker": worker, "python": py,
            "env": env, "driver_env": driver_env, "root": root,
        }  # fmt: skip
    finally:
        for node in reversed(nodes):
            node.kill()
        # Nothing of this cluster may outlive the test.
        left = [p for n in nodes for p in n.alive()]
        shutil.rmtree(temp, ignore_errors=True)
        assert not left, f"ray processes left running: {left}"


def _listening(pids) -> list[str]:
    """Local addresses the given processes listen on (TCP), from /proc/net/tcp{,6}."""
    inodes = set()
    for pid in pids:
        try:
            for fd in Path(f"/proc/{pid}/fd").iterdir():
                link = os.readlink(fd)
                if link.startswith("socket:["):
                    inodes.add(link[8:-1])
        except OSError:
            pass
    out = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            cells = line.split()
            if cells[3] == "0A" and cells[9] in inodes:  # 0A: LISTEN
                out.append(cells[1])
    return out


def _is_loopback(hex_addr: str) -> bool:
    host = hex_addr.split(":")[0]
    if len(host) == 8:  # IPv4, little-endian: 127.x.x.x ends in 7F
        return host.endswith("7F")
    # IPv6: ::1 or an IPv4-mapped 127.x.x.x (::ffff:7F..)
    return host in ("00000000000000000000000001000000",) or (
        host.startswith("0000000000000000FFFF0000") and host.endswith("7F")
    )


def test_nodes_cannot_import_the_package_and_listen_on_loopback_only(cluster):
    env, py = cluster["env"], cluster["python"]
    r = subprocess.run(
        [str(py), "-c", "import standoff_mj"], env=env, cwd=cluster["root"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert r.returncode != 0 and "No module named 'standoff_mj'" in r.stderr, r.stderr
    r = subprocess.run([str(py), "-c", "import ray, mujoco, filterpy"], env=env, check=False)
    assert r.returncode == 0, "the nodes' Python must see the dependencies"
    for node in (cluster["head"], cluster["worker"]):
        addrs = _listening(node.pids())
        assert addrs, f"{node.name}: no listening socket found"
        assert all(_is_loopback(a) for a in addrs), f"{node.name} listens beyond loopback: {addrs}"


def test_shipped_package_reaches_both_nodes(cluster):
    # The shipped part of the probe runs its driver in the checkout's root, as a user would:
    # with py_modules Ray would put that folder ahead of the shipped copy on sys.path.
    argv = [sys.executable, "-c", _PROBE, cluster["address"], str(cluster["root"]), str(CHECKOUT)]
    r = subprocess.run(
        argv, env=cluster["driver_env"], cwd=CHECKOUT, capture_output=True, text=True,
        timeout=SWEEP_TIMEOUT_S,
    )  # fmt: skip
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("PROBE ")]
    assert r.returncode == 0 and line, r.stdout[-2000:] + r.stderr[-4000:]
    probe = json.loads(line[0][6:])
    assert len(probe["nodes"]) == 2
    for node in probe["nodes"]:
        # Without the shipped package a node's worker cannot import it ...
        assert probe["bare"][node].startswith("ImportError"), probe["bare"][node]
        # ... with it, the copy Ray unpacked on that node, models inside, the nodes' Python.
        file, models, nu, exe = probe["shipped"][node]
        assert "runtime_resources" in file and not file.startswith(str(CHECKOUT)), file
        assert models == str(Path(file).parent / "models"), models
        assert nu == 4 and exe == str(cluster["python"])


def _local_rows(tmp_path):
    base = sc.apply_overrides(sc.load("paper-2d-moving"), ["duration=20"])
    report = sw.run_sweep(sw.make_spec(base, [], "0:4"), tmp_path / "local", workers=1)
    return _without_wall_time(report.rows)


def _sweep(cluster, out, **kw):
    argv = [sys.executable, "-m", "standoff_mj.app.cli", *SWEEP, "--backend", "ray"]
    argv += ["--address", cluster["address"], "--out", str(out), "--no-progress"]
    return subprocess.Popen(
        argv, env=cluster["driver_env"], cwd=CHECKOUT, stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True, **kw,
    )  # fmt: skip


# 34 s: in make validate; make test keeps test_shipped_package_reaches_both_nodes.
@pytest.mark.validate
def test_sweep_over_both_nodes_gives_the_local_rows_and_a_killed_node_costs_none(cluster, tmp_path):
    t0 = time.perf_counter()
    local = _local_rows(tmp_path)
    t1 = time.perf_counter()

    # 1. Both nodes alive: the local rows, from both nodes.
    proc = _sweep(cluster, tmp_path / "ray")
    text, _ = proc.communicate(timeout=SWEEP_TIMEOUT_S)
    t2 = time.perf_counter()
    # 20 s runs never converge: every row is not_converged, so the sweep exits 1.
    assert proc.returncode == 1, text
    assert "4 run(s) now, 0 already" in text and "(2 node(s))" in text, text
    assert _without_wall_time(_rows(tmp_path / "ray" / sw.RESULTS_FILE)) == local

    # 2. The worker node killed while it runs a task.
    out = tmp_path / "killed"
    proc = _sweep(cluster, out)
    worker, title = cluster["worker"], "ray::_run_on_ray"
    seen, killed = set(), False
    deadline = time.monotonic() + SWEEP_TIMEOUT_S
    while proc.poll() is None and time.monotonic() < deadline:
        titles = worker.titles()
        seen |= titles
        if title in titles:
            worker.kill()
            killed = True
            break
        time.sleep(0.01)
    t3 = time.perf_counter()
    text, _ = proc.communicate(timeout=SWEEP_TIMEOUT_S)
    t4 = time.perf_counter()
    assert killed, f"no task seen on the worker node (process titles {sorted(seen)}):\n{text}"
    assert proc.returncode == 1, text
    # Every row is there: the killed task was rerun on the head, none lost.
    assert "4 run(s) now, 0 already" in text and "lost" not in text, text
    assert _without_wall_time(_rows(out / sw.RESULTS_FILE)) == local
    # Rerunning the command resumes: nothing is left to run, the rows stay.
    proc = _sweep(cluster, out)
    text, _ = proc.communicate(timeout=SWEEP_TIMEOUT_S)
    t5 = time.perf_counter()
    assert proc.returncode == 1 and "0 run(s) now, 4 already" in text, text
    assert _without_wall_time(_rows(out / sw.RESULTS_FILE)) == local
    print(
        f"local {t1 - t0:.1f} s, 2-node sweep {t2 - t1:.1f} s, kill after {t3 - t2:.1f} s, "
        f"finish {t4 - t3:.1f} s, resume {t5 - t4:.1f} s"
    )
