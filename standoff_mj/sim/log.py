"""The run log: preallocated time series at the log rate, saved as ``log.npz``.

Fields (N samples at ``log_hz``; world ENU metres, seconds, radians):

==================  =========  =====================================================
``t``               (N,)       simulation time [s]
``uav_pos``         (N, 3)     UAV centre of mass [m]
``uav_vel``         (N, 3)     UAV velocity [m/s]
``uav_quat``        (N, 4)     UAV attitude, wxyz, body FLU -> world
``uav_rate``        (N, 3)     body rates, FLU [rad/s]
``rotor_cmd``       (N, 4)     rotor thrust commands [N] (rotor order of the model)
``vel_cmd``         (N, 3)     guidance velocity command [m/s]
``target_pos``      (N, 3)     true target position (body origin, on the ground) [m]
``target_vel``      (N, 3)     true target velocity [m/s]
``target_yaw``      (N,)       true target heading [rad]
``target_est_pos``  (N, 3)     target position guidance flies on [m] (EKF or truth)
``target_est_vel``  (N, 3)     target velocity guidance flies on [m/s]
``target_est_std``  (N, 6)     EKF 1-sigma of position (3) and velocity (3); NaN if none
``track_status``    (N,)       0 searching, 1 tracking, 2 coasting, 3 lost, -1 truth-fed
``gimbal``          (N, 2)     gimbal pan (azimuth) and tilt (elevation) [rad]
``detections``      (M, 6)     one row per camera frame with a detection:
                               t_capture [s], u [px], v [px], size [px],
                               accepted by the EKF gate (0/1), false detection (0/1)
``det_cam_pos``     (M, 3)     camera position at capture [m]
``det_cam_rot``     (M, 9)     camera rotation R_wc at capture, row-major
``det_ground``      (M, 3)     detection back-projected onto the target's plane [m]
                               (the paper's raw position measurement; NaN if no hit)
``fleet_pos``       (N, V, 3)  every vehicle's position (V = vehicles.count; 0 = uav_pos)
``fleet_vel``       (N, V, 3)  every vehicle's velocity [m/s]
``fleet_phase``     (N, V)     orbit phase psi around the true target [rad, 0..2 pi)
                               (standoff_mj.guidance.coordination.orbit_phase)
``fleet_speed``     (N, V)     each vehicle's guidance speed v_i [m/s]
``fleet_est_pos``   (N, V, 3)  each vehicle's own target estimate [m] (its EKF; the
                               shared one, if any, is ``target_est_pos``)
==================  =========  =====================================================

Columns a block declares beyond these (:class:`standoff_mj.interfaces.LogSource`, e.g.
``search_phase``, ``target_los``, ``init_confirmed``, ``init_rejected``, ``init_tentative``
with the loss handling of :mod:`standoff_mj.sim.loss`) are saved and loaded too.

Scalars: ``log_hz``, ``physics_dt``, ``radius``, ``height``, ``dimension``,
``status`` and ``reason`` (strings).
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from standoff_mj.atomic import write_bytes
from standoff_mj.signals import TrackStatus

SERIES = {
    "t": (),
    "uav_pos": (3,),
    "uav_vel": (3,),
    "uav_quat": (4,),
    "uav_rate": (3,),
    "rotor_cmd": (4,),
    "vel_cmd": (3,),
    "target_pos": (3,),
    "target_vel": (3,),
    "target_yaw": (),
    "target_est_pos": (3,),
    "target_est_vel": (3,),
    "target_est_std": (6,),
    "track_status": (),
    "gimbal": (2,),
}
# The fleet's columns: their vehicle axis has the run's vehicle count (declared per run).
FLEET = ("fleet_pos", "fleet_vel", "fleet_phase", "fleet_speed", "fleet_est_pos")
EVENTS = {"detections": (6,), "det_cam_pos": (3,), "det_cam_rot": (9,), "det_ground": (3,)}
# Track status name -> log code, derived from the one table in signals.TrackStatus.
STATUS_CODES = {s.value: s.code for s in TrackStatus}


@dataclass
class Log:
    """Arrays of one run (see module docstring); ``n`` rows of the series are filled."""

    arrays: dict[str, np.ndarray]
    meta: dict = field(default_factory=dict)

    def __getattr__(self, name: str) -> np.ndarray:
        try:
            return self.__dict__["arrays"][name]
        except KeyError:
            raise AttributeError(name) from None

    def __len__(self) -> int:
        return len(self.arrays["t"])

    def save_npz(self, path: str | os.PathLike) -> Path:
        """Write ``log.npz`` (compressed) atomically: a partial file is never left behind."""
        payload = dict(self.arrays)
        for k, v in self.meta.items():
            payload[k] = np.asarray(v)
        buf = io.BytesIO()
        np.savez_compressed(buf, **payload)
        return write_bytes(path, buf.getvalue())

    @classmethod
    def load_npz(cls, path: str | os.PathLike) -> Log:
        """Read a log written by :meth:`save_npz`."""
        with np.load(path, allow_pickle=False) as z:
            # The documented columns, and any a block declared (arrays; the metadata are 0-d).
            arrays = {k: z[k] for k in z.files if k in SERIES or k in EVENTS or z[k].ndim > 0}
            meta = {k: z[k].item() for k in z.files if k not in arrays}
        return cls(arrays, meta)


class LogBuffer:
    """Preallocated buffers filled row by row in the loop, trimmed by :meth:`finish`.

    ``series``: the sampled columns ``{name: shape}`` in the order the loop writes them
    (declared by the blocks that fill them; default :data:`SERIES`). They live in one
    ``(N, columns)`` array, so the loop writes a whole sample with a single assignment
    ``rows[i] = values`` (one numpy call instead of one per field); :meth:`finish`
    splits the columns, and adds every column of :data:`SERIES` that no block filled as
    NaN, so a log always has the documented fields. Named per-field views
    (``buf.uav_pos`` ...) are available for bulk writes.
    """

    def __init__(
        self, n_samples: int, n_events: int, series: dict[str, tuple] | None = None
    ) -> None:
        series = dict(SERIES if series is None else series)
        widths = [int(np.prod(s)) for s in series.values()]
        self.rows = np.full((n_samples, sum(widths)), np.nan)
        self.columns: dict[str, tuple[slice, tuple]] = {}
        c = 0
        for (k, shape), w in zip(series.items(), widths, strict=True):
            self.columns[k] = (slice(c, c + w), tuple(shape))
            view = self.rows[:, c : c + w]
            setattr(self, k, view.reshape(n_samples, *shape) if shape else view[:, 0])
            c += w
        self.width = c
        # Events (one row per detection) likewise share one array, in EVENTS order.
        ew = [int(np.prod(s)) for s in EVENTS.values()]
        self.event_rows = np.full((n_events, sum(ew)), np.nan)
        self.events = {}
        c = 0
        for k, w in zip(EVENTS, ew, strict=True):
            self.events[k] = self.event_rows[:, c : c + w]
            setattr(self, k, self.events[k])
            c += w
        self.n = 0
        self.m = 0
        self.capacity = n_samples
        self.event_capacity = n_events

    def finish(self, meta: dict) -> Log:
        """A :class:`Log` of the rows written so far (copies, so the buffer can be dropped)."""
        n = self.n
        arrays = {}
        for k, (sl, shape) in self.columns.items():
            block = self.rows[:n, sl]
            arrays[k] = block.reshape(n, *shape).copy() if shape else block[:, 0].copy()
        for k, shape in SERIES.items():
            if k not in arrays:  # no block filled it
                arrays[k] = np.full((n, *shape), np.nan)
        arrays.update({k: v[: self.m].copy() for k, v in self.events.items()})
        return Log(arrays, meta)


def load_run_log(path, who: str, required: tuple[str, ...] = ()) -> Log:
    """The log of a run's output folder (its ``log.npz``) or of that file itself;
    ``ValueError`` naming what is wrong (``who``: the command, e.g. "replay"): no such
    folder or file, no log in the folder, unreadable, empty, or without the ``required``
    columns."""

    p = Path(path)
    if p.is_dir():
        if not (p / "log.npz").is_file():
            where = f"{str(p)!r}" + (f" ({p.resolve()})" if not p.is_absolute() else "")
            raise ValueError(f"{who}: no log.npz in the folder {where}")
        p = p / "log.npz"
    if not p.is_file():
        raise ValueError(f"{who}: no such run folder or file {str(p)!r}")
    try:
        log = Log.load_npz(p)
    except (OSError, ValueError, KeyError) as exc:
        raise ValueError(f"{who}: cannot read {str(p)!r} ({exc})") from None
    if len(log) == 0:
        raise ValueError(f"{who}: {str(p)!r} holds no samples")
    missing = [c for c in required if c not in log.arrays]
    if missing:
        raise ValueError(f"{who}: {str(p)!r} lacks the column(s) {', '.join(missing)} "
                         "(not a log of `standoff-mj run`, or an older format)")  # fmt: skip
    return log
