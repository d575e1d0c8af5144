"""Choose MuJoCo's OpenGL backend before anything imports ``mujoco``.

MuJoCo reads ``MUJOCO_GL`` once, at import. With it unset MuJoCo tries GLFW,
which needs a display; on a headless machine EGL (Mesa's llvmpipe or a GPU
driver) is the one that works, so the package sets ``MUJOCO_GL=egl`` when the
user has not chosen. One process cannot switch backends after MuJoCo is
imported: if the chosen backend cannot start, :mod:`standoff_mj.viz.render` raises
one ``RenderBackendError`` that names the missing libraries, probes the other
backend in a subprocess and says which ``MUJOCO_GL`` works here.
"""

from __future__ import annotations

import os
import sys

DEFAULT_BACKEND = "egl"


# The values MuJoCo's gl_context accepts at import (mujoco/rendering/classic/gl_context.py);
# any other raises a RuntimeError deep inside the first render's import.
_VALID = {
    "Linux": ("glx", "egl", "osmesa"),
    "Windows": ("wgl",),
    "Darwin": ("cgl",),
}
_ALWAYS = ("disable", "disabled", "off", "false", "0", "enable", "enabled", "on", "true", "1")


def backend_problem() -> str | None:
    """One line saying why ``MUJOCO_GL`` is not a value MuJoCo accepts here, or None."""
    import platform

    value = os.environ.get("MUJOCO_GL", "").lower().strip()
    valid = ("glfw", "", *_VALID.get(platform.system(), ()))
    if value in valid or value in _ALWAYS:
        return None
    names = ", ".join(v for v in valid if v)
    value = os.environ["MUJOCO_GL"]
    return f"MUJOCO_GL={value!r} is not a backend MuJoCo knows (use one of {names})"


def choose_backend() -> str:
    """Set ``MUJOCO_GL`` (and PyOpenGL's platform) if unset; return the choice."""
    if "mujoco" in sys.modules:
        # Too late to choose: report what MuJoCo was imported with.
        return os.environ.get("MUJOCO_GL", "")
    backend = os.environ.setdefault("MUJOCO_GL", DEFAULT_BACKEND)
    if backend in ("egl", "osmesa"):
        os.environ.setdefault("PYOPENGL_PLATFORM", backend)
    return backend


choose_backend()
