"""Refresh the README's committed images from what ``make demo`` wrote under ``renders/``.

``make demo`` writes each preset into ``renders/<preset>/`` (``<name>_<figure>.png`` and
``video.mp4``; those folders are not committed). The README shows small committed copies
at the top of ``renders/``; this maps each one to its source, so the README's images are
the demo's files. Run: ``make readme-images`` (after ``make demo``).
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RENDERS = ROOT / "renders"

# README copy -> (preset folder, file written there by make demo)
FIGURES = {
    "fig_distance_2d_moving.png": ("paper-2d-moving", "paper-2d-moving_distance.png"),
    "fig_relative_2d_moving.png": ("paper-2d-moving", "paper-2d-moving_relative.png"),
    "fig10_3d.png": ("paper-3d", "paper-3d_3d.png"),
    "fig_ekf_3d.png": ("paper-3d", "paper-3d_ekf.png"),
}
# README still -> (preset folder, time into video.mp4 [s of video])
FRAMES = {"paper-2d-moving.png": ("paper-2d-moving", 20.0), "paper-3d.png": ("paper-3d", 20.0)}


def main() -> int:
    missing = [f"renders/{d}/{f}" for d, f in FIGURES.values() if not (RENDERS / d / f).is_file()]
    missing += [f"renders/{d}/video.mp4" for d, _ in FRAMES.values()
                if not (RENDERS / d / "video.mp4").is_file()]  # fmt: skip
    if missing:
        print(f"readme-images: run `make demo` first (missing {', '.join(missing)})",
              file=sys.stderr)  # fmt: skip
        return 2
    for copy, (d, f) in FIGURES.items():
        shutil.copyfile(RENDERS / d / f, RENDERS / copy)
        print(f"renders/{copy} <- renders/{d}/{f}")
    import imageio_ffmpeg  # the ffmpeg our videos are made with (mediapy's reader needs -vsync)
    import mediapy
    import numpy as np

    for copy, (d, at) in FRAMES.items():
        frames = imageio_ffmpeg.read_frames(str(RENDERS / d / "video.mp4"))
        meta = next(frames)
        w, h = meta["size"]
        k = int(at * meta["fps"])
        for i, raw in enumerate(frames):
            frame = raw
            if i >= k:
                break
        mediapy.write_image(RENDERS / copy, np.frombuffer(frame, np.uint8).reshape(h, w, 3))
        frames.close()
        print(f"renders/{copy} <- renders/{d}/video.mp4 at {i / meta['fps']:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
