"""Where sweep tasks run: the local process pool (:mod:`standoff_mj.app.pool`) or Ray.

Ray is connected to (or started) by :func:`connect_ray` before the sweep writes anything,
so a missing package or an unreachable cluster is bad input: one message, nothing on disk.

Joining a cluster (``--address``) ships the package to its nodes: :func:`stage_package`
copies the imported ``standoff_mj`` with its MJCF inside (``standoff_mj/models``, the
layout of an installed wheel, so :func:`standoff_mj.world.physics.models_dir` finds the
models) and Ray uploads that folder as the job's ``runtime_env`` ``working_dir``. A node
then needs only the dependencies (MuJoCo, numpy, filterpy, ..., Ray of the driver's
version), never the package or a checkout, and every node runs the driver's code.
``working_dir`` rather than ``py_modules``: with ``py_modules`` Ray still puts the
driver's current directory ahead of the shipped copy on every worker's ``sys.path``, so a
node that sees the driver's folder (the same machine, a shared filesystem) would import
whatever checkout the driver was started in; with a ``working_dir`` Ray leaves it out. A
wheel in ``py_modules`` is not used either: Ray installs it with ``pip`` on each node,
pulling every dependency from the network.
"""

from __future__ import annotations

import shutil
import socket
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from standoff_mj.app.pool import run_pool
from standoff_mj.app.sweep.spec import Row, SweepError, Task
from standoff_mj.app.sweep.task import run_task
from standoff_mj.app.text import exc_line

__all__ = [
    "PROBE_TIMEOUT_S",
    "RAY_RETRIES",
    "BackendOutcome",
    "RaySession",
    "connect_ray",
    "run_local",
    "run_ray",
    "stage_package",
]

# Ray retries a task whose worker process or node died (run_task itself never raises, so
# only such system failures are retried); after that the task is lost: no row, and a
# rerun of the sweep runs it.
RAY_RETRIES = 3
# A dead --address is refused by a plain TCP connect before ray.init, which would retry a
# GCS that is not there for minutes; a refused port answers at once, this bounds a host
# that drops the packets (a first connect to a live head on a LAN takes milliseconds).
PROBE_TIMEOUT_S = 5.0


@dataclass(frozen=True)
class BackendOutcome:
    """What a backend reports besides the rows it emitted.

    ``lost``: tasks with no row (their worker or node died past the retries);
    ``lost_reason``: why the first of them was lost; ``rows_per_node``: (Ray node id,
    rows) in order of first row, empty for the local pool.
    """

    lost: int = 0
    lost_reason: str = ""
    rows_per_node: tuple[tuple[str, int], ...] = field(default=())


def run_local(tasks: list[Task], workers: int, emit: Callable[[Row], None]) -> BackendOutcome:
    """Run tasks in this process (1 worker) or the local pool."""
    lost = run_pool(run_task, tasks, workers, emit)
    return BackendOutcome(lost, "a pool worker process died" if lost else "")


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise SweepError(
            "--backend ray: the 'ray' package is not installed (pip install 'standoff_mj[ray]')"
        ) from None
    return ray


def stage_package(dest: str | Path) -> Path:
    """Copy the imported ``standoff_mj`` into ``dest/standoff_mj`` with its models inside.

    The models are those this process uses (:func:`~standoff_mj.world.physics.models_dir`:
    ``$STANDOFF_MJ_MODELS``, the installed copy or the checkout's ``models/``), copied to
    ``standoff_mj/models`` where a process without ``$STANDOFF_MJ_MODELS`` finds them.
    Bytecode is left out. Returns ``dest``, ready to be a Ray ``working_dir``.
    """
    import standoff_mj
    from standoff_mj.world.physics import models_dir

    dest = Path(dest)
    pkg = dest / "standoff_mj"
    skip = shutil.ignore_patterns("__pycache__", "*.pyc", "models")
    shutil.copytree(Path(standoff_mj.__file__).resolve().parent, pkg, ignore=skip)
    models = models_dir()
    if not (models / "scene.xml").is_file():
        raise SweepError(f"--address: no scene.xml in {models} to ship to the cluster")
    shutil.copytree(models, pkg / "models", ignore=shutil.ignore_patterns("__pycache__"))
    return dest


@dataclass
class RaySession:
    """A Ray connection made for a sweep; ``close()`` shuts down what this sweep started."""

    ray: Any
    started: bool

    def close(self) -> None:
        """Shut Ray down if this sweep started or joined it (a caller's ray.init is kept)."""
        if self.started:
            self.ray.shutdown()


def connect_ray(address: str | None, workers: int) -> RaySession:
    """Join the cluster at ``address`` (``auto``: the local one) or start a local Ray.

    Joining ships the package (:func:`stage_package`) as the job's ``working_dir``; a
    local Ray started here runs workers in this environment and needs nothing shipped. A
    Ray already initialised by the caller is used as it is (with the caller's
    ``runtime_env``). Raises :class:`SweepError` (exit 2) with what to do when no cluster
    answers: at once (:data:`PROBE_TIMEOUT_S` at most) when nothing listens at ``address``.
    """
    ray = _import_ray()
    if ray.is_initialized():
        return RaySession(ray, False)
    ray_error = getattr(getattr(ray, "exceptions", None), "RayError", RuntimeError)
    failures = (ConnectionError, TimeoutError, RuntimeError, ValueError, ray_error)
    if address:
        _probe_address(address)
    try:
        if address:
            # Ray uploads the folder during init (to the cluster's store, content-hashed:
            # an unchanged package is not uploaded again), so it can go right after.
            with tempfile.TemporaryDirectory(prefix="standoff-mj-ship-") as tmp:
                stage = stage_package(tmp)
                ray.init(
                    address=address,
                    runtime_env={"working_dir": str(stage)},
                    log_to_driver=False,
                )
        else:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    except failures as exc:
        if not address:
            raise SweepError(
                f"--backend ray: could not start a local Ray ({exc_line(exc)})"
            ) from None
        raise SweepError(
            f"--address {address}: no Ray cluster answers there ({exc_line(exc)}). Start one "
            "with `ray start --head` (then --address auto), or drop --address to run on a "
            "local Ray started for this sweep"
        ) from None
    return RaySession(ray, True)


def _probe_address(address: str) -> None:
    """Refuse an explicit ``HOST:PORT`` (or ``ray://HOST:PORT``) where nothing accepts a TCP
    connection within :data:`PROBE_TIMEOUT_S` [s]; ``auto`` and ``local`` are Ray's own to
    resolve (it fails fast on those)."""
    if address in ("auto", "local"):
        return
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    host = host.strip("[]")  # an IPv6 literal, [::1]:6379
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise SweepError(
            f"--address {address!r}: expected HOST:PORT of the cluster's head (e.g. "
            "10.0.0.5:6379) or auto"
        )
    try:
        with socket.create_connection((host, int(port)), timeout=PROBE_TIMEOUT_S):
            pass
    except OSError as exc:
        why = "timed out" if isinstance(exc, TimeoutError) else (exc.strerror or str(exc))
        raise SweepError(
            f"--address {address}: no Ray cluster answers there (connecting: {why}). Start "
            "one with `ray start --head` (then --address auto), or drop --address to run on "
            "a local Ray started for this sweep"
        ) from None


def _run_on_ray(task: Task) -> tuple[Row, str]:
    """One task on a Ray worker: its row and the id of the node that ran it."""
    import ray

    return run_task(task), ray.get_runtime_context().get_node_id()


def run_ray(session: RaySession, tasks: list[Task], emit: Callable[[Row], None]) -> BackendOutcome:
    """Run tasks as Ray tasks, writing rows as ``ray.wait`` returns them.

    A task whose worker or node dies is retried (:data:`RAY_RETRIES`) on any live node;
    past that it is lost (no row: a rerun of the sweep runs it), never recorded as failed.
    """
    ray = session.ray
    remote = ray.remote(num_cpus=1, max_retries=RAY_RETRIES)(_run_on_ray)
    pending = [remote.remote(t) for t in tasks]
    lost, reason = 0, ""
    per_node: dict[str, int] = {}
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        for ref in done:
            try:
                row, node = ray.get(ref)
            except Exception as exc:  # the worker or its node died, past the retries
                lost += 1
                reason = reason or f"ray: {exc_line(exc)}"[:500]
                continue
            per_node[node] = per_node.get(node, 0) + 1
            emit(row)
    return BackendOutcome(lost, reason, tuple(per_node.items()))
