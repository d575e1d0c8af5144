"""OpenGL backend for MuJoCo's off-screen renderer: checks, probes and one clear error."""

from __future__ import annotations

import ctypes.util
import functools
import gc
import os
import subprocess
import sys
from typing import Any

import numpy as np

QUALITIES = ("auto", "fast", "full")
SOFTWARE_RENDERERS = ("llvmpipe", "softpipe", "swrast")
_INSTALL_HINT = (
    "Install the libraries (Debian/Ubuntu): EGL: `sudo apt-get install libegl1 libgl1 libgles2 "
    "libegl-mesa0 libgl1-mesa-dri`; OSMesa: `sudo apt-get install libosmesa6`. MuJoCo reads "
    "MUJOCO_GL once, at import: set it before Python starts, e.g. `MUJOCO_GL=egl standoff-mj ...`."
)


class RenderBackendError(RuntimeError):
    """MuJoCo cannot render here: the message says why and how to fix it."""


# ----------------------------------------------------------------------------- backend
def import_mujoco() -> Any:
    """``import mujoco``, turning a backend failure (bad ``MUJOCO_GL``) into RenderBackendError."""
    if "mujoco" in sys.modules:
        return sys.modules["mujoco"]
    try:
        import mujoco
    except Exception as exc:  # noqa: BLE001 - any failure here is a backend problem to explain
        raise _backend_error(exc) from None
    return mujoco


def _library_report() -> str:
    found = []
    for lib in ("EGL", "GL", "OSMesa"):
        path = ctypes.util.find_library(lib)
        found.append(f"lib{lib}: {path or 'MISSING'}")
    return ", ".join(found)


_PROBE = (
    "import mujoco; c = mujoco.GLContext(8, 8); c.make_current(); "
    "from OpenGL import GL; print(GL.glGetString(GL.GL_RENDERER).decode()); c.free()"
)


def probe_backend(backend: str, timeout_s: float = 60.0) -> tuple[bool, str]:
    """Try ``MUJOCO_GL=backend`` in a subprocess: (works, GL renderer name or last error line)."""
    env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
    if backend not in ("egl", "osmesa"):
        env.pop("PYOPENGL_PLATFORM")
    try:
        p = subprocess.run(
            [sys.executable, "-c", _PROBE],
            env=env,
            capture_output=True,
            text=True,
            timeout=timeout_s,
        )
    except (OSError, subprocess.TimeoutExpired) as exc:
        return False, f"probe failed: {exc}"
    if p.returncode == 0:
        return True, p.stdout.strip()
    lines = [ln for ln in p.stderr.strip().splitlines() if ln.strip()]
    return False, lines[-1] if lines else f"exit code {p.returncode}"


def _backend_error(exc: BaseException) -> RenderBackendError:
    current = os.environ.get("MUJOCO_GL", "")
    first = str(exc).strip().splitlines()
    cause = f"{type(exc).__name__}: {first[0] if first else ''}"
    needs = {"egl": "EGL", "osmesa": "OSMesa"}.get(current)
    if needs and ctypes.util.find_library(needs) is None:
        cause = f"lib{needs} is not installed; PyOpenGL/MuJoCo said {cause}"
    parts = [
        f"MuJoCo cannot render with MUJOCO_GL={current or '(unset: glfw, needs a display)'} "
        f"({cause}).",
        f"GL libraries found: {_library_report()}.",
    ]
    working = []
    for alt in ("egl", "osmesa"):
        if alt == current:
            continue
        lib = "EGL" if alt == "egl" else "OSMesa"
        if ctypes.util.find_library(lib) is None:
            continue  # no point probing a backend whose library is absent
        ok, info = probe_backend(alt)
        if ok:
            working.append(f"MUJOCO_GL={alt} works here ({info})")
    if working:
        parts.append("; ".join(working) + ": set it before starting Python.")
    else:
        parts.append("No other backend (egl, osmesa) works here either.")
    parts.append(_INSTALL_HINT)
    return RenderBackendError(" ".join(parts))


@functools.cache
def check_backend() -> str:
    """The OpenGL renderer string (e.g. ``llvmpipe (LLVM 15...)``); RenderBackendError if none.

    Makes (and frees) a tiny context of the backend MuJoCo was imported with; cached.
    """
    mujoco = import_mujoco()
    failure = None
    try:
        ctx = mujoco.GLContext(8, 8)
        ctx.make_current()
        from OpenGL import GL

        name = GL.glGetString(GL.GL_RENDERER)
        ctx.free()
    except Exception as exc:  # noqa: BLE001 - GLFW/EGL/OSMesa each fail differently
        failure = exc
    if failure is not None:
        err = _backend_error(failure)
        _drop_half_made_context(failure)
        raise err from None
    return name.decode() if isinstance(name, bytes) else str(name)


def _drop_half_made_context(exc: BaseException) -> None:
    """Free the GLContext whose ``__init__`` raised, here and quietly.

    MuJoCo 4.1's OSMesa ``GLContext.__del__`` on an object whose ``__init__`` failed raises
    ``AttributeError: '_context'``; Python prints it as "Exception ignored", a deep traceback
    after our one clear error. The half-made object lives in the traceback's frames: dropping
    them frees it now, with only that ``__del__``'s report silenced.
    """
    hook = sys.unraisablehook

    def quiet(u: Any) -> None:
        if getattr(u.object, "__qualname__", "") != "GLContext.__del__":
            hook(u)

    sys.unraisablehook = quiet
    try:
        exc.__traceback__ = None
        exc.__context__ = exc.__cause__ = None
        gc.collect()
    finally:
        sys.unraisablehook = hook


def _resolve_quality(quality: str) -> str:
    if quality not in QUALITIES:
        raise ValueError(f"quality must be one of {QUALITIES}, got {quality!r}")
    if quality != "auto":
        return quality
    name = check_backend().lower()
    return "fast" if any(s in name for s in SOFTWARE_RENDERERS) else "full"


def check_size(width: int, height: int, even: bool) -> None:
    """ValueError unless both are positive ints (and even, for H.264)."""
    for name, v in (("width", width), ("height", height)):
        if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v <= 0:
            raise ValueError(f"{name} must be a positive int [px], got {v!r}")
        if even and v % 2:
            raise ValueError(f"{name} must be even for H.264 video [px], got {v!r}")
