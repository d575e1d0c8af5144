"""A finished run as an MCAP file for Foxglove: ``log.npz`` (+ ``scenario.toml``) -> ``.mcap``.

:func:`export_mcap` writes, at the log's own timestamps (simulated time, ``log_time =
publish_time = round(t * 1e9)`` ns, so the file starts at t = 0, the Unix epoch), with
Foxglove's well-known protobuf schemas (``foxglove_schemas_protobuf``):

========================  ========================  ========================================
topic                     schema                    one message per
========================  ========================  ========================================
``/tf``                   foxglove.FrameTransforms  log row: ``world -> uav<i>``,
                                                    ``uav<i> -> uav<i>/gimbal`` (where pan
                                                    and tilt are logged), ``world -> target``
``/scene``                foxglove.SceneUpdate      log row: vehicles, target, standoff
                                                    circle, trails, target estimate with its
                                                    2-sigma ellipse
``/uav<i>/fix``           foxglove.LocationFix      log row (the map panel)
``/target/fix``           foxglove.LocationFix      log row
``/target/estimate/fix``  foxglove.LocationFix      log row with a finite estimate (ENU
                                                    covariance of the EKF, m^2)
``/uav<i>/standoff``      standoff_mj.Standoff      log row: distance, d - R, height error,
                                                    range (:func:`own_message_classes`)
``/log/<column>``         standoff_mj.LogSample     log row (series) or event (detections)
========================  ========================  ========================================

Frames: ``world`` is the simulation's ENU frame (x east, y north, z up) [m], which Foxglove's
right-handed 3-D panel shows as is; ``uav<i>`` is vehicle i's body frame (FLU, at the centre
of mass); ``uav<i>/gimbal`` the gimbal camera frame of :mod:`standoff_mj.sensing.camera`
(MuJoCo's: x right, y up, looking along -z) at the camera mount, from the logged pan and
tilt (the row is logged before that tick's camera update, as for ``replay``: a capture at t
used the next row's pointing, which ``det_cam_rot`` records); ``target`` the target's body
origin (on the ground), x along its heading. The log holds the attitude of vehicle 0 only
(``uav_quat``): the further vehicles' frames are world-aligned (translation only; their
gimbal frames still point the logged way, the gimbal being stabilised). Geodetic positions
use the same ENU -> WGS-84 transform and origin as the live links
(:func:`standoff_mj.links.geodetic.enu_to_geodetic`, ``--origin``; default KSFO).

``/log/<column>``: every numeric column but ``t`` itself; ``value`` is the column's row
flattened row-major (NaN kept), e.g. ``/log/uav_pos.value[2]`` is the altitude; the
``log_columns`` metadata record gives each column's shape. Events (``detections``,
``det_*``, ``fleet_detections``, ``fleet_det_ground``) are stamped with their capture time.
``scenario.toml`` and ``metrics.json`` are attached; the log's scalars and the origin are
the ``run`` metadata record. Runs store no camera images (the rendered detector searches its
frames and keeps none), so no CompressedImage/ImageAnnotations channel is written:
:attr:`ExportSummary.skipped` says so.
"""

from __future__ import annotations

import functools
import math
import sys
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any, BinaryIO

import numpy as np

from standoff_mj.frames import Quat, Vec3, mat_to_quat, quat_conj, quat_from_yaw, quat_mul
from standoff_mj.links.geodetic import DEFAULT_ORIGIN, GeodeticOrigin, enu_to_geodetic
from standoff_mj.sim.log import EVENTS, Log

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "ExportError",
    "ExportSummary",
    "export_mcap",
    "own_message_classes",
    "quaternion_xyzw",
]

LOG_FILE = "log.npz"  # = standoff_mj.app.outputs.LOG_FILE (links sit below app)
SCENARIO_FILE = "scenario.toml"
METRICS_FILE = "metrics.json"
MCAP_MAGIC = b"\x89MCAP0\r\n"

# Columns the export needs to place the bodies (the rest are optional).
REQUIRED = ("t", "uav_pos", "uav_quat", "target_pos", "target_yaw")
# Event columns (one row per detection, not per log row) and where each one's time is:
# (column giving the time, index of the time in it).
EVENT_TIME = {k: ("detections", 0) for k in EVENTS} | {
    "fleet_detections": ("fleet_detections", 1),
    "fleet_det_ground": ("fleet_detections", 1),
}

# Display sizes [m] (the scene's primitives only; nothing here is physics): the quadrotor's
# collision box (models/quadrotor.xml, 0.44 x 0.44 x 0.1) and the car's body and cabin boxes
# (models/world.xml: centre height, full size).
VEHICLE_BOX = (0.44, 0.44, 0.10)
TARGET_BOXES = (((0.0, 0.0, 0.55), (4.2, 1.8, 0.7)), ((-0.3, 0.0, 1.15), (2.2, 1.6, 0.6)))
GIMBAL_ARROW_M = 15.0  # length of the arrow along the camera's optical axis [m]
ESTIMATE_MARK_M = 3.0  # diameter of the target-estimate sphere [m]
CIRCLE_POINTS = 96
ELLIPSE_POINTS = 48
ELLIPSE_SIGMA = 2.0
PALETTE = (
    (0.12, 0.47, 0.71),
    (1.0, 0.50, 0.05),
    (0.17, 0.63, 0.17),
    (0.58, 0.40, 0.74),
    (0.55, 0.34, 0.29),
    (0.89, 0.47, 0.76),
    (0.50, 0.50, 0.50),
    (0.74, 0.74, 0.13),
)
TARGET_RGB = (0.84, 0.15, 0.16)
ESTIMATE_RGB = (0.1, 0.8, 0.2)
# Track status (log code) -> colour of the estimate: searching, tracking, coasting, lost, truth.
STATUS_RGB = {
    0: (0.6, 0.6, 0.6),
    1: (0.1, 0.8, 0.2),
    2: (1.0, 0.8, 0.0),
    3: (1.0, 0.2, 0.2),
    -1: (0.2, 0.5, 1.0),
}


class ExportError(ValueError):
    """The run folder or the output path cannot be exported/written (the message names it)."""


@dataclass(frozen=True)
class ExportSummary:
    """What :func:`export_mcap` wrote.

    path: the MCAP file. rows: log samples. duration_s: simulated time of the last row [s].
    vehicles: the vehicle frame names (``uav0`` ...). origin: the geodetic origin used.
    channels: topic -> number of messages. schemas: topic -> schema name. skipped: what was
    not exported and why, one line each (e.g. camera frames: none stored).
    """

    path: Path
    rows: int
    duration_s: float
    vehicles: tuple[str, ...]
    origin: GeodeticOrigin
    channels: Mapping[str, int]
    schemas: Mapping[str, str]
    skipped: tuple[str, ...] = ()

    @property
    def messages(self) -> int:
        """Messages written, all channels together."""
        return sum(self.channels.values())

    def text(self) -> str:
        """One line for the command line."""
        return (
            f"{self.path}: {len(self.channels)} channels, {self.messages} messages, "
            f"{self.rows} rows over {self.duration_s:g} s, {len(self.vehicles)} vehicle(s)"
        )


# ----------------------------------------------------------------------------- protobuf
@functools.cache
def _fg():
    """The Foxglove schema classes (imported on first use: ``standoff-mj --help`` stays light)."""
    from foxglove_schemas_protobuf import (
        ArrowPrimitive_pb2,
        Color_pb2,
        CubePrimitive_pb2,
        FrameTransform_pb2,
        FrameTransforms_pb2,
        LinePrimitive_pb2,
        LocationFix_pb2,
        Point3_pb2,
        Pose_pb2,
        Quaternion_pb2,
        SceneEntity_pb2,
        SceneUpdate_pb2,
        SpherePrimitive_pb2,
        TextPrimitive_pb2,
        Vector3_pb2,
    )

    class Fg:
        Arrow = ArrowPrimitive_pb2.ArrowPrimitive
        Color = Color_pb2.Color
        Cube = CubePrimitive_pb2.CubePrimitive
        FrameTransform = FrameTransform_pb2.FrameTransform
        FrameTransforms = FrameTransforms_pb2.FrameTransforms
        Line = LinePrimitive_pb2.LinePrimitive
        LocationFix = LocationFix_pb2.LocationFix
        Point3 = Point3_pb2.Point3
        Pose = Pose_pb2.Pose
        Quaternion = Quaternion_pb2.Quaternion
        SceneEntity = SceneEntity_pb2.SceneEntity
        SceneUpdate = SceneUpdate_pb2.SceneUpdate
        Sphere = SpherePrimitive_pb2.SpherePrimitive
        Text = TextPrimitive_pb2.TextPrimitive
        Vector3 = Vector3_pb2.Vector3

    return Fg


# The two messages of our own (the rest are Foxglove's): name -> [(field, number, repeated)],
# every field a double.
OWN_MESSAGES = {
    "LogSample": [("t", 1, False), ("value", 2, True)],
    "Standoff": [("t", 1, False), ("distance_m", 2, False), ("error_m", 3, False),
                 ("height_error_m", 4, False), ("range_m", 5, False)],
}  # fmt: skip


@functools.cache
def own_message_classes() -> Mapping[str, Any]:
    """Our protobuf classes, by short name (one ``standoff_mj/export.proto``, package
    ``standoff_mj``; every field a double):

    * ``LogSample``: ``t`` simulated time [s]; ``value`` one log row of a column,
      flattened row-major (NaN kept).
    * ``Standoff``: ``t`` [s]; ``distance_m`` horizontal vehicle-target distance d [m] and
      ``error_m`` = d - R [m] (as :func:`standoff_mj.sim.metrics.compute_metrics`);
      ``height_error_m`` height above the target minus H [m] (3-D; NaN in 2-D);
      ``range_m`` 3-D distance from the vehicle to the target's body origin [m].
    """
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    f = descriptor_pb2.FieldDescriptorProto
    fdp = descriptor_pb2.FileDescriptorProto(
        name="standoff_mj/export.proto", package="standoff_mj", syntax="proto3"
    )
    for name, fields in OWN_MESSAGES.items():
        m = fdp.message_type.add(name=name)
        for field, number, repeated in fields:
            label = f.LABEL_REPEATED if repeated else f.LABEL_OPTIONAL
            m.field.add(name=field, number=number, type=f.TYPE_DOUBLE, label=label)
    pool = descriptor_pool.DescriptorPool()
    pool.Add(fdp)
    return MappingProxyType(
        {
            n: message_factory.GetMessageClass(pool.FindMessageTypeByName(f"standoff_mj.{n}"))
            for n in OWN_MESSAGES
        }
    )


def quaternion_xyzw(q_wxyz) -> Any:
    """Our ``wxyz`` quaternion (scalar first, :mod:`standoff_mj.frames`) -> a
    ``foxglove.Quaternion`` (fields x, y, z, w). The one place the export reorders."""
    return _fg().Quaternion(
        x=float(q_wxyz[1]), y=float(q_wxyz[2]), z=float(q_wxyz[3]), w=float(q_wxyz[0])
    )


def _vec(v) -> Any:
    return _fg().Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _pose(p=(0.0, 0.0, 0.0), q: Quat = (1.0, 0.0, 0.0, 0.0)) -> Any:
    return _fg().Pose(position=_vec(p), orientation=quaternion_xyzw(q))


def _color(rgb, a: float = 1.0) -> Any:
    return _fg().Color(r=rgb[0], g=rgb[1], b=rgb[2], a=a)


def _label(text: str, height: float, rgb) -> Any:
    """A billboard text ``height`` [m] above its entity's frame origin."""
    fg = _fg()
    return fg.Text(pose=_pose((0.0, 0.0, height)), billboard=True, font_size=14.0,
                   scale_invariant=True, color=_color(rgb), text=text)  # fmt: skip


def _points(xyz: np.ndarray) -> list:
    P = _fg().Point3
    return [P(x=x, y=y, z=z) for x, y, z in xyz.tolist()]


def _finite(v) -> bool:
    return bool(np.all(np.isfinite(v)))


# ----------------------------------------------------------------------------- the run
@dataclass(frozen=True)
class _Run:
    """A run folder read back: the log, the few scenario keys the scene needs, the files."""

    log: Log
    log_path: Path
    names: tuple[str, ...]
    pos: np.ndarray  # (N, V, 3) vehicle positions [m, world]
    quat: np.ndarray  # (N, V, 4) wxyz, body -> world (identity where not logged)
    gimbal: np.ndarray | None  # (N, V, 2) pan, tilt [rad] (NaN where not logged)
    circle_z: np.ndarray  # (N,) height of the standoff circle [m, world]
    radius: float  # standoff radius R [m]
    height: float  # standoff height H above the target [m] (3-D)
    dimension: int  # 2 or 3
    scenario: dict
    scenario_text: str | None
    metrics_text: str | None


def _read_run(run_dir: Path) -> _Run:
    from standoff_mj.sim.log import load_run_log

    try:
        log = load_run_log(run_dir, "export", REQUIRED)
    except ValueError as exc:
        raise ExportError(str(exc)) from None
    path = Path(run_dir)
    path = path / LOG_FILE if path.is_dir() else path
    folder = path.parent
    scenario: dict = {}
    scenario_text = _read_text(folder / SCENARIO_FILE)
    if scenario_text is not None:
        try:
            scenario = tomllib.loads(scenario_text)
        except tomllib.TOMLDecodeError as exc:
            raise ExportError(
                f"export: cannot read {str(folder / SCENARIO_FILE)!r} ({exc})"
            ) from None

    a, n = log.arrays, len(log)
    fleet = a.get("fleet_pos")
    v = fleet.shape[1] if fleet is not None and fleet.ndim == 3 and len(fleet) == n else 1
    pos = np.empty((n, v, 3))
    pos[:, 0] = a["uav_pos"]
    if v > 1:
        pos[:, 1:] = fleet[:, 1:]
    quat = np.zeros((n, v, 4))
    quat[..., 0] = 1.0
    quat[:, 0] = a["uav_quat"]
    gim = a.get("fleet_gimbal")
    if gim is not None and gim.shape == (n, v, 2):
        gimbal = np.array(gim, dtype=float)
    elif "gimbal" in a:
        gimbal = np.full((n, v, 2), np.nan)
        gimbal[:, 0] = a["gimbal"]
    else:
        gimbal = None
    if gimbal is not None and not np.isfinite(gimbal).any():
        gimbal = None

    meta, guidance = log.meta, scenario.get("guidance", {})
    radius = float(meta.get("radius", guidance.get("radius", math.nan)))
    height = float(meta.get("height", guidance.get("height", math.nan)))
    dimension = int(meta.get("dimension", guidance.get("dimension", 2)))
    if dimension == 3:
        circle_z = a["target_pos"][:, 2] + height  # 3-D: H above the target
    else:  # 2-D: the altitude held (the first vehicle's; a fleet steps up from it)
        circle_z = np.full(n, float(guidance.get("altitude", height)))
    return _Run(
        log,
        path,
        tuple(f"uav{i}" for i in range(v)),
        pos,
        quat,
        gimbal,
        circle_z,
        radius,
        height,
        dimension,
        scenario,
        scenario_text,
        _read_text(folder / METRICS_FILE),
    )


def _read_text(path: Path) -> str | None:
    try:
        return path.read_text()
    except (OSError, UnicodeDecodeError):
        return None


def _mount_offset(run: _Run) -> tuple[Vec3 | None, str | None]:
    """The gimbal camera's mount in the body frame [m] (FLU), from the run's MuJoCo model;
    (None, why) if it cannot be loaded."""
    try:
        import mujoco

        from standoff_mj.sensing.camera import mount_offset_from_model
        from standoff_mj.world.scenes import world_path

        scene = str(
            run.scenario.get("world", {}).get("scene", run.log.meta.get("scene", "default"))
        )
        rotors = str(run.scenario.get("rotors", {}).get("model", "force_lag"))
        model = mujoco.MjModel.from_xml_path(str(world_path(scene, rotors)))
        return mount_offset_from_model(model), None
    except Exception as exc:  # any failure only costs the gimbal frames (reported)
        return None, f"gimbal frames: the camera mount is unknown ({exc})"


# ----------------------------------------------------------------------------- messages
def _ns(t: float) -> int:
    return int(round(float(t) * 1e9))


def _stamp(ns: int) -> Any:
    from google.protobuf.timestamp_pb2 import Timestamp

    ts = Timestamp()
    ts.FromNanoseconds(ns)
    return ts


def _transforms(run: _Run, i: int, ns: int, mount: Vec3 | None) -> Any:
    """``/tf`` of row ``i``: world -> each vehicle (-> its gimbal camera), world -> target."""
    from standoff_mj.sensing.camera import rotation_pan_tilt

    fg = _fg()
    stamp = _stamp(ns)
    out = []
    for k, name in enumerate(run.names):
        p, q = run.pos[i, k], run.quat[i, k]
        if not (_finite(p) and _finite(q)):
            continue
        out.append(
            fg.FrameTransform(
                timestamp=stamp,
                parent_frame_id="world",
                child_frame_id=name,
                translation=_vec(p),
                rotation=quaternion_xyzw(q),
            )
        )
        if mount is None or run.gimbal is None or not _finite(run.gimbal[i, k]):
            continue
        # The gimbal is stabilised: its world orientation is R(pan, tilt); in the body frame
        # q_bc = q_wb^-1 q_wc.
        q_wc = mat_to_quat(
            rotation_pan_tilt(float(run.gimbal[i, k, 0]), float(run.gimbal[i, k, 1]))
        )
        q_bc = quat_mul(quat_conj(tuple(q)), q_wc)
        out.append(
            fg.FrameTransform(
                timestamp=stamp,
                parent_frame_id=name,
                child_frame_id=f"{name}/gimbal",
                translation=_vec(mount),
                rotation=quaternion_xyzw(q_bc),
            )
        )
    a = run.log.arrays
    tp, yaw = a["target_pos"][i], float(a["target_yaw"][i])
    if _finite(tp) and math.isfinite(yaw):
        out.append(
            fg.FrameTransform(
                timestamp=stamp,
                parent_frame_id="world",
                child_frame_id="target",
                translation=_vec(tp),
                rotation=quaternion_xyzw(quat_from_yaw(yaw)),
            )
        )
    return fg.FrameTransforms(transforms=out)


class _Scene:
    """Builds the ``/scene`` SceneUpdate of each row (module docstring); trails keep the
    last ``trail_s`` seconds, one point per ``trail_dt_s`` plus the current position."""

    def __init__(self, run: _Run, trail_s: float, trail_dt_s: float, gimbal: bool) -> None:
        fg = _fg()
        self.run, self.gimbal = run, gimbal
        a = run.log.arrays
        t = a["t"]
        hz = float(run.log.meta.get("log_hz", 0.0)) or (
            (len(t) - 1) / (t[-1] - t[0]) if len(t) > 1 and t[-1] > t[0] else 1.0
        )
        self.window = max(0, int(round(trail_s * hz)))
        self.stride = max(1, int(round(trail_dt_s * hz)))
        phi = np.linspace(0.0, 2.0 * math.pi, CIRCLE_POINTS, endpoint=False)
        unit = np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], axis=1)
        self.circle = _points(unit * run.radius) if math.isfinite(run.radius) else None
        phi = np.linspace(0.0, 2.0 * math.pi, ELLIPSE_POINTS, endpoint=False)
        self.unit_ellipse = np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], axis=1)
        self.cov = a.get("target_est_cov")
        if self.cov is not None and self.cov.shape[1:] != (6, 6):
            self.cov = None
        # The frame-locked bodies are the same every row: built once, stamped per row.
        self.bodies = []
        for k, name in enumerate(run.names):
            rgb = PALETTE[k % len(PALETTE)]
            e = fg.SceneEntity(frame_id=name, id=name, frame_locked=True)
            e.cubes.append(fg.Cube(pose=_pose(), size=_vec(VEHICLE_BOX), color=_color(rgb)))
            e.texts.append(_label(name, 3.0, rgb))
            self.bodies.append(e)
            if gimbal:
                g = fg.SceneEntity(
                    frame_id=f"{name}/gimbal", id=f"{name}/gimbal", frame_locked=True
                )
                # Arrows point along their pose's +x; the optical axis is the camera's -z.
                aim = (math.sqrt(0.5), 0.0, math.sqrt(0.5), 0.0)  # +90 deg about y: x -> -z
                g.arrows.append(
                    fg.Arrow(
                        pose=_pose(q=aim),
                        shaft_length=0.8 * GIMBAL_ARROW_M,
                        shaft_diameter=0.3,
                        head_length=0.2 * GIMBAL_ARROW_M,
                        head_diameter=1.0,
                        color=_color(rgb, 0.8),
                    )
                )
                self.bodies.append(g)
        e = fg.SceneEntity(frame_id="target", id="target", frame_locked=True)
        for c, size in TARGET_BOXES:
            e.cubes.append(fg.Cube(pose=_pose(c), size=_vec(size), color=_color(TARGET_RGB)))
        e.texts.append(_label("target", 4.0, TARGET_RGB))
        self.bodies.append(e)

    def _trail(self, xyz: np.ndarray, i: int) -> np.ndarray:
        """Trail points of rows (i - window .. i], on a fixed grid of rows (so the points do
        not move from row to row) plus row i; non-finite rows dropped."""
        start = -(-max(0, i - self.window) // self.stride) * self.stride
        idx = list(range(start, i, self.stride)) + [i]
        pts = xyz[idx]
        return pts[np.isfinite(pts).all(axis=1)]

    def update(self, i: int, ns: int) -> Any:
        fg = _fg()
        run, a = self.run, self.run.log.arrays
        stamp = _stamp(ns)
        ents = []
        for b in self.bodies:
            e = fg.SceneEntity()
            e.CopyFrom(b)
            e.timestamp.CopyFrom(stamp)
            ents.append(e)
        tp = a["target_pos"][i]
        if self.circle is not None and _finite(tp) and math.isfinite(run.circle_z[i]):
            e = fg.SceneEntity(timestamp=stamp, frame_id="world", id="standoff_circle")
            e.lines.append(
                fg.Line(
                    type=fg.Line.LINE_LOOP,
                    pose=_pose((tp[0], tp[1], run.circle_z[i])),
                    thickness=2.0,
                    scale_invariant=True,
                    points=self.circle,
                    color=_color((0.9, 0.9, 0.9), 0.8),
                )
            )
            ents.append(e)
        trails = [
            (f"trail/{n}", run.pos[:, k], PALETTE[k % len(PALETTE)])
            for k, n in enumerate(run.names)
        ]
        trails.append(("trail/target", a["target_pos"], TARGET_RGB))
        for eid, xyz, rgb in trails:
            pts = self._trail(xyz, i)
            if len(pts) < 2:
                continue
            e = fg.SceneEntity(timestamp=stamp, frame_id="world", id=eid)
            e.lines.append(
                fg.Line(
                    type=fg.Line.LINE_STRIP,
                    pose=_pose(),
                    thickness=1.5,
                    scale_invariant=True,
                    points=_points(pts),
                    color=_color(rgb, 0.7),
                )
            )
            ents.append(e)
        ents.extend(self._estimates(i, stamp))
        return fg.SceneUpdate(entities=ents)

    def _estimates(self, i: int, stamp) -> list:
        from standoff_mj.signals import TrackStatus

        fg = _fg()
        a = self.run.log.arrays
        out = []
        p = a.get("target_est_pos")
        if p is not None and _finite(p[i]):
            code = a["track_status"][i] if "track_status" in a else math.nan
            code = int(code) if math.isfinite(code) else -1
            rgb = STATUS_RGB.get(code, (1.0, 1.0, 1.0))
            try:
                label = TrackStatus.from_code(code).value
            except (ValueError, KeyError):
                label = str(code)
            e = fg.SceneEntity(timestamp=stamp, frame_id="world", id="target_estimate")
            e.spheres.append(
                fg.Sphere(
                    pose=_pose(p[i]), size=_vec((ESTIMATE_MARK_M,) * 3), color=_color(rgb, 0.6)
                )
            )
            e.texts.append(
                fg.Text(
                    pose=_pose(p[i] + np.array([0.0, 0.0, 6.0])),
                    billboard=True,
                    font_size=12.0,
                    scale_invariant=True,
                    color=_color(rgb),
                    text=f"estimate ({label})",
                )
            )
            axes = self._ellipse(i)
            if axes is not None:
                (sa, sb), yaw = axes
                pts = self.unit_ellipse * np.array([ELLIPSE_SIGMA * sa, ELLIPSE_SIGMA * sb, 0.0])
                e.lines.append(
                    fg.Line(
                        type=fg.Line.LINE_LOOP,
                        pose=_pose(p[i], quat_from_yaw(yaw)),
                        thickness=2.0,
                        scale_invariant=True,
                        points=_points(pts),
                        color=_color(rgb),
                    )
                )
            out.append(e)
        own = a.get("fleet_est_pos")
        if own is not None and own.ndim == 3 and own.shape[1] > 1:
            for k, name in enumerate(self.run.names):
                if k < own.shape[1] and _finite(own[i, k]):
                    e = fg.SceneEntity(timestamp=stamp, frame_id="world", id=f"{name}/estimate")
                    e.spheres.append(
                        fg.Sphere(
                            pose=_pose(own[i, k]),
                            size=_vec((1.5, 1.5, 1.5)),
                            color=_color(PALETTE[k % len(PALETTE)], 0.8),
                        )
                    )
                    out.append(e)
        return out

    def _ellipse(self, i: int) -> tuple[tuple[float, float], float] | None:
        """Horizontal 1-sigma semi-axes [m] and the major axis's yaw [rad] of the estimate:
        from the logged covariance's x-y block if logged, else the logged sigmas (axis-aligned)."""
        a = self.run.log.arrays
        if self.cov is not None and _finite(self.cov[i, :2, :2]):
            w, vec = np.linalg.eigh(self.cov[i, :2, :2])
            w = np.sqrt(np.maximum(w, 0.0))
            return (float(w[1]), float(w[0])), float(math.atan2(vec[1, 1], vec[0, 1]))
        std = a.get("target_est_std")
        if std is not None and _finite(std[i, :2]):
            return (float(std[i, 0]), float(std[i, 1])), 0.0
        return None


_Fix = tuple[str, np.ndarray, np.ndarray, "np.ndarray | None"]


def _fixes(run: _Run, origin: GeodeticOrigin) -> dict[str, _Fix]:
    """topic -> (frame id, (N, 3) of lat [deg], lon [deg], height [m], (N, 3) ENU position
    [m], (N, 9) ENU covariance [m^2] or None) for every body and the estimate."""
    a = run.log.arrays
    bodies = [(f"/{n}/fix", n, run.pos[:, k], None) for k, n in enumerate(run.names)]
    bodies.append(("/target/fix", "target", a["target_pos"], None))
    if "target_est_pos" in a:
        n = len(run.log)
        cov = np.full((n, 9), np.nan)
        full = a.get("target_est_cov")
        if full is not None and full.shape[1:] == (6, 6):
            cov[:] = full[:, :3, :3].reshape(n, 9)
        elif "target_est_std" in a:
            var = a["target_est_std"][:, :3] ** 2
            cov[:] = 0.0
            cov[:, [0, 4, 8]] = var
        bodies.append(("/target/estimate/fix", "target_estimate", a["target_est_pos"], cov))
    out = {}
    for topic, frame, p, cov in bodies:
        lat, lon, h = enu_to_geodetic(origin, np.asarray(p, dtype=float))
        out[topic] = (frame, np.stack([lat, lon, h], axis=1), p, cov)
    return out


def _standoff(run: _Run) -> np.ndarray:
    """(N, V, 4): per row and vehicle, horizontal distance d to the target [m], d - R [m],
    height above the target minus H [m] (NaN in 2-D), 3-D range [m] (see ``Standoff``)."""
    rel = run.pos - run.log.arrays["target_pos"][:, None, :]
    d = np.hypot(rel[..., 0], rel[..., 1])
    eh = rel[..., 2] - run.height if run.dimension == 3 else np.full_like(d, np.nan)
    return np.stack([d, d - run.radius, eh, np.linalg.norm(rel, axis=-1)], axis=-1)


def _fix_message(frame: str, llh, cov, ns: int, rgb) -> Any:
    fg = _fg()
    msg = fg.LocationFix(
        timestamp=_stamp(ns),
        frame_id=frame,
        latitude=float(llh[0]),
        longitude=float(llh[1]),
        altitude=float(llh[2]),
        color=_color(rgb),
    )
    if cov is not None and _finite(cov):
        msg.position_covariance.extend(float(c) for c in cov)
        diag = not np.any(cov[[1, 2, 3, 5, 6, 7]])
        t = fg.LocationFix.PositionCovarianceType
        msg.position_covariance_type = t.Value("DIAGONAL_KNOWN" if diag else "KNOWN")
    else:
        msg.position_covariance.extend([0.0] * 9)
    return msg


def _columns(
    log: Log,
) -> tuple[dict[str, np.ndarray], dict[str, tuple[np.ndarray, np.ndarray]], list[str]]:
    """The numeric columns: series (one row per log row; not ``t``, the time axis itself),
    events ``{name: (times [s], rows)}`` (time-sorted), and the columns left out (why)."""
    a, n = log.arrays, len(log)
    series, events, skipped = {}, {}, []
    for name, arr in a.items():
        if name == "t" or not np.issubdtype(arr.dtype, np.number) or arr.ndim == 0:
            continue
        if name in EVENT_TIME:
            src, col = EVENT_TIME[name]
            times = a.get(src)
            if times is None or len(times) != len(arr) or times.ndim != 2:
                skipped.append(f"/log/{name}: no event times ({src} missing or of another length)")
                continue
            order = np.argsort(times[:, col], kind="stable")
            events[name] = (times[order, col], arr[order])
        elif len(arr) == n:
            series[name] = arr
        else:
            skipped.append(
                f"/log/{name}: {len(arr)} rows, neither the log's {n} nor an event column"
            )
    return series, events, skipped


# ----------------------------------------------------------------------------- writing
def check_out(out: Path) -> None:
    """Raise :class:`ExportError` unless ``out`` can be written (its folder exists; it is
    no folder, and no file but an MCAP one to replace): checked before a run flies."""
    if out.is_dir():
        raise ExportError(f"export: the output {str(out)!r} is a folder, not an .mcap file")
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise ExportError(
            f"export: the folder {str(parent)!r} of the output {str(out)!r} does not exist"
        )
    if out.exists():
        try:
            with out.open("rb") as f:
                head = f.read(len(MCAP_MAGIC))
        except OSError as exc:
            raise ExportError(
                f"export: cannot read the existing output {str(out)!r} ({exc})"
            ) from None
        if head != MCAP_MAGIC:
            raise ExportError(
                f"export: {str(out)!r} exists and is not an MCAP file; not replacing it"
            )


def export_mcap(
    run_dir: Path,
    out: Path,
    origin: GeodeticOrigin = DEFAULT_ORIGIN,
    trail_s: float = 30.0,
    trail_dt_s: float = 0.5,
) -> ExportSummary:
    """Export the run in ``run_dir`` (a ``standoff-mj run`` output folder, or its
    ``log.npz``) to the MCAP file ``out`` (module docstring: channels, frames, times).

    origin: WGS-84 position of the world origin for the LocationFix channels (use the live
    run's ``--origin``). trail_s: trail length [s] >= 0; trail_dt_s: spacing of trail
    points [s] > 0. ``out`` is written to a sibling ``*.part.mcap`` and renamed at the end,
    so it is complete or untouched; an existing ``out`` is replaced only if it is an MCAP
    file. Raises :class:`ExportError` naming the bad folder, file or value.
    """
    if not (isinstance(trail_s, (int, float)) and math.isfinite(trail_s) and trail_s >= 0):
        raise ExportError(f"export: trail_s must be a finite number >= 0 [s], got {trail_s!r}")
    if not (isinstance(trail_dt_s, (int, float)) and math.isfinite(trail_dt_s) and trail_dt_s > 0):
        raise ExportError(f"export: trail_dt_s must be a finite number > 0 [s], got {trail_dt_s!r}")
    out = Path(out)
    run = _read_run(Path(run_dir))
    check_out(out)
    from standoff_mj.atomic import replacing

    try:
        with replacing(out) as tmp, tmp.open("wb") as stream:
            summary = _write(run, stream, out, origin, trail_s, trail_dt_s)
    except OSError as exc:
        raise ExportError(f"export: cannot write {str(out)!r} ({exc})") from None
    return summary


def _write(
    run: _Run,
    stream: BinaryIO,
    out: Path,
    origin: GeodeticOrigin,
    trail_s: float,
    trail_dt_s: float,
) -> ExportSummary:
    from mcap_protobuf.writer import Writer

    log, a = run.log, run.log.arrays
    skipped = [
        "camera frames: the run folder holds no camera images (runs store none), "
        "so no CompressedImage/ImageAnnotations channel"
    ]
    mount = None
    if run.gimbal is not None:
        mount, why = _mount_offset(run)
        if why:
            skipped.append(why)
    else:
        skipped.append("gimbal frames: no pan/tilt logged")
    if not math.isfinite(run.radius):
        skipped.append("standoff circle: no radius in the log or scenario")
    series, events, left_out = _columns(log)
    skipped += left_out
    fixes = _fixes(run, origin)
    fix_rgb = {f"/{n}/fix": PALETTE[k % len(PALETTE)] for k, n in enumerate(run.names)}
    fix_rgb["/target/estimate/fix"] = ESTIMATE_RGB
    scene = _Scene(run, trail_s, trail_dt_s, mount is not None)
    own = own_message_classes()
    Sample, Standoff = own["LogSample"], own["Standoff"]
    standoff = _standoff(run)
    counts: dict[str, int] = {}
    schemas: dict[str, str] = {}

    writer = Writer(stream)

    def put(topic: str, msg: Any, ns: int) -> None:
        writer.write_message(topic, msg, log_time=ns, publish_time=ns)
        counts[topic] = counts.get(topic, 0) + 1
        schemas.setdefault(topic, type(msg).DESCRIPTOR.full_name)

    pending = _event_stream(events)
    nxt = next(pending, None)
    t = a["t"]
    for i in range(len(log)):
        ns = _ns(t[i])
        while nxt is not None and nxt[0] <= ns:
            e_ns, name, tv, row = nxt
            put(f"/log/{name}", Sample(t=tv, value=row), e_ns)
            nxt = next(pending, None)
        put("/tf", _transforms(run, i, ns, mount), ns)
        put("/scene", scene.update(i, ns), ns)
        for k, name in enumerate(run.names):
            if np.isfinite(standoff[i, k, [0, 3]]).all():
                d, e, eh, rng = standoff[i, k].tolist()
                msg = Standoff(
                    t=float(t[i]), distance_m=d, error_m=e, height_error_m=eh, range_m=rng
                )
                put(f"/{name}/standoff", msg, ns)
        for topic, (frame, llh, p, cov) in fixes.items():
            if _finite(p[i]):
                put(
                    topic,
                    _fix_message(
                        frame,
                        llh[i],
                        None if cov is None else cov[i],
                        ns,
                        fix_rgb.get(topic, TARGET_RGB),
                    ),
                    ns,
                )
        ti = float(t[i])
        for name, arr in series.items():
            put(f"/log/{name}", Sample(t=ti, value=np.ravel(arr[i]).tolist()), ns)
    while nxt is not None:
        e_ns, name, tv, row = nxt
        put(f"/log/{name}", Sample(t=tv, value=row), e_ns)
        nxt = next(pending, None)

    shapes = {k: "x".join(str(d) for d in v.shape[1:]) or "1" for k, v in series.items()}
    shapes |= {k: "x".join(str(d) for d in v[1].shape[1:]) or "1" for k, v in events.items()}
    writer.add_metadata("log_columns", shapes)
    meta = {k: str(v) for k, v in log.meta.items()}
    meta |= {"origin": str(origin), "vehicles": ",".join(run.names), "source": str(run.log_path)}
    writer.add_metadata("run", meta)
    for name, text, media in (
        (SCENARIO_FILE, run.scenario_text, "application/toml"),
        (METRICS_FILE, run.metrics_text, "application/json"),
    ):
        if text is not None:
            writer.add_attachment(0, 0, name, media, text.encode())
    writer.finish()
    return ExportSummary(
        path=out,
        rows=len(log),
        duration_s=float(t[-1]),
        vehicles=run.names,
        origin=origin,
        channels=MappingProxyType(dict(sorted(counts.items()))),
        schemas=MappingProxyType(dict(sorted(schemas.items()))),
        skipped=tuple(skipped),
    )


def _event_stream(events: dict[str, tuple[np.ndarray, np.ndarray]]) -> Iterator[tuple]:
    """All event rows in time order: (log time [ns], column, t [s], flattened row)."""
    items = []
    for name, (times, rows) in events.items():
        for tv, row in zip(times.tolist(), rows, strict=True):
            if math.isfinite(tv):
                items.append((_ns(tv), name, tv, np.ravel(row).tolist()))
    items.sort(key=lambda x: x[0])
    yield from items
