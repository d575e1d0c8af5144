"""Render a run log: chase, onboard (gimbal camera) and overview views, composites and mp4 video.

Rendering only *reads* a :class:`~standoff_mj.sim.log.Log`: each frame replays one log sample into a
private ``MjData`` of a private copy of the model (quadrotor free joint from ``uav_pos`` and
``uav_quat``, target mocap from ``target_pos`` and ``target_yaw``, then ``mj_forward``), so it
can never change a run, and any log (6-DOF, kinematic, loaded from ``log.npz``) renders.

Views, each a function of the log sample index:

* ``chase``: a free camera behind and above the UAV along its velocity heading, low-pass
  filtered over the log samples (time constant ``ViewParams.chase_tau_s``), so a single frame
  renders the same as the same frame of a video.
* ``onboard``: the model's gimbal camera at its intrinsics (fovy, aspect), posed from the logged
  UAV pose, the model's mount offset and the logged gimbal pan/tilt (sensing's
  :class:`~standoff_mj.sensing.Gimbal` maths). On a sample where a capture happened the camera
  pose stored with the detection is used, so the image is exactly what the detector saw. The
  latest detection box (green accepted, red rejected by the EKF gate; held a few frames and
  never smaller than ``ViewParams.min_box_px``) and the EKF estimate (a hollow yellow cross
  whose arms start outside the box) are drawn on it; neither hides the target.
* ``overview``: a high free camera fitted every frame around the UAV, the target and the
  standoff circle, with the circle, a fading UAV trail (relative to the target for a moving
  target, as the paper's target-frame figures; ``ViewParams.trail_frame``) and markers (the
  0.5 m quadrotor and the 4 m car are sub-pixel from a kilometre) added as scene geoms.

The ground plane of the render-only model copy is grown to cover every logged position with a
margin (``ViewParams.ground_margin_m``), so no view sees past the edge of the world.

Backend. MuJoCo reads ``MUJOCO_GL`` once, when ``mujoco`` is first imported
(:mod:`standoff_mj._gl` sets ``egl`` if unset), and a process cannot switch backend afterwards,
so the robust fallback is to *explain*, not to retry in-process: when the import or the OpenGL
context fails, :class:`RenderBackendError` names the MuJoCo error, which GL libraries are
present, which other backend works (each probed in a short subprocess) and how to install the
missing libraries. This module imports ``mujoco`` lazily, so even ``import mujoco`` failing on
a bad ``MUJOCO_GL`` reaches the user as that error rather than an OpenGL traceback.

Quality: ``fast`` (no shadows, reflections or multisampling), ``full`` (the model's settings),
``auto`` (fast on a software rasteriser: llvmpipe, softpipe, swrast; full otherwise).
"""

from standoff_mj.offscreen.backend import (
    QUALITIES,
    SOFTWARE_RENDERERS,
    RenderBackendError,
    check_backend,
    import_mujoco,
    probe_backend,
)
from standoff_mj.viz.render.decorations import UAV_RGBA
from standoff_mj.viz.render.overlay import GREEN, RED, WHITE, YELLOW
from standoff_mj.viz.render.params import (
    GIMBAL_CAMERA,
    TARGET_BODY,
    TARGET_SITE,
    TRAIL_FRAMES,
    VEHICLE_BODY,
    VIEWS,
    ViewParams,
)
from standoff_mj.viz.render.video import (
    DEFAULT_VIDEO_DIR,
    benchmark_render,
    frame_indices,
    render_frame,
    render_video,
)
from standoff_mj.viz.render.views import LogRenderer

__all__ = [
    "VIEWS",
    "QUALITIES",
    "TRAIL_FRAMES",
    "RenderBackendError",
    "ViewParams",
    "LogRenderer",
    "check_backend",
    "probe_backend",
    "import_mujoco",
    "frame_indices",
    "render_frame",
    "render_video",
    "benchmark_render",
    # Model names, defaults and colours, for scripts and tests that inspect frames.
    "SOFTWARE_RENDERERS",
    "DEFAULT_VIDEO_DIR",
    "VEHICLE_BODY",
    "TARGET_BODY",
    "TARGET_SITE",
    "GIMBAL_CAMERA",
    "GREEN",
    "RED",
    "WHITE",
    "YELLOW",
    "UAV_RGBA",
]
