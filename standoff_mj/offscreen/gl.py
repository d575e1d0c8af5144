"""GL resources of a renderer: one ``mujoco.Renderer`` (and its image buffer) per image size."""

from __future__ import annotations

from typing import Any

import numpy as np

from standoff_mj.offscreen.backend import _backend_error, check_size

__all__ = ["GLResources"]


class GLResources:
    """Renderers and buffers made on first use for a size, then reused; :meth:`close` frees them.

    mj: the mujoco module; model: the render-only model copy (its offscreen buffer is grown
    to fit); fast: no shadows or reflections (the ``fast`` quality profile).
    """

    def __init__(self, mj: Any, model: Any, fast: bool) -> None:
        self._mj, self._model, self._fast = mj, model, fast
        self._renderers: dict[tuple[int, int], Any] = {}
        self._buffers: dict[tuple[int, int], np.ndarray] = {}
        self._panels: dict[tuple[int, int], np.ndarray] = {}

    def renderer(self, width: int, height: int) -> Any:
        """The ``mujoco.Renderer`` for this image size."""
        key = (width, height)
        r = self._renderers.get(key)
        if r is not None:
            return r
        check_size(width, height, even=False)
        mj, g = self._mj, self._model.vis.global_
        g.offwidth = max(int(g.offwidth), width)
        g.offheight = max(int(g.offheight), height)
        try:
            r = mj.Renderer(self._model, height=height, width=width)
        except Exception as exc:  # noqa: BLE001 - explain the backend failure once, clearly
            raise _backend_error(exc) from None
        if self._fast:
            r.scene.flags[mj.mjtRndFlag.mjRND_SHADOW] = 0
            r.scene.flags[mj.mjtRndFlag.mjRND_REFLECTION] = 0
        self._renderers[key] = r
        self._buffers[key] = np.empty((height, width, 3), np.uint8)
        return r

    def buffer(self, width: int, height: int) -> np.ndarray:
        """The (height, width, 3) image buffer of the renderer of that size."""
        self.renderer(width, height)
        return self._buffers[(width, height)]

    def panel(self, width: int, height: int) -> np.ndarray:
        """A reusable (height, width, 3) buffer for a composite panel of that size."""
        b = self._panels.get((width, height))
        if b is None:
            b = self._panels[(width, height)] = np.empty((height, width, 3), np.uint8)
        return b

    def close(self) -> None:
        """Free the GL contexts and buffers."""
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()
        self._buffers.clear()
        self._panels.clear()
