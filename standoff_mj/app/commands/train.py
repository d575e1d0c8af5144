"""``standoff-mj train-detector``: train the learned car finder on the simulator's own frames.

Renders labelled frames (:mod:`standoff_mj.sensing.car_frames`), trains the heat-map net
(:mod:`standoff_mj.sensing.train_detector`, torch on the CPU: the ``train`` extra) and
writes its ONNX file atomically (nothing half-written on an error or Ctrl-C). Bad
arguments, or torch missing, exit 2 before anything is rendered.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from standoff_mj.sim.status import EXIT_BAD_INPUT

# The shipped weights' recipe (models/detector/README.md): these defaults.
SCENES, FRAMES, STEPS, BATCH, SEED = 200, 40, 8000, 48, 0


def add_parser(sub, common) -> None:
    """The ``train-detector`` subcommand's arguments."""
    del common
    t = sub.add_parser(
        "train-detector",
        help="train the learned car finder (camera.finder = 'learned') on rendered frames",
        description="Render SCENES x FRAMES labelled frames (seed SEED), train the heat-map "
        "car detector on them (torch, CPU: pip install -e .[train]) and write its ONNX file. "
        "The defaults are the shipped weights' recipe (~3 min of frames, ~9 min of training "
        "on 2 cores).",
    )
    t.add_argument("--scenes", type=int, default=SCENES, help=f"random scenes (default {SCENES})")
    t.add_argument("--frames", type=int, default=FRAMES,
                   help=f"frames per scene (default {FRAMES})")  # fmt: skip
    t.add_argument("--steps", type=int, default=STEPS, help=f"batches (default {STEPS})")
    t.add_argument("--batch", type=int, default=BATCH, help=f"crops a batch (default {BATCH})")
    t.add_argument("--seed", type=int, default=SEED, help=f"frames and training (default {SEED})")
    t.add_argument("--threads", type=int, default=2, help="torch threads (default 2)")
    t.add_argument("--out", default="models/detector/cars.onnx",
                   help="the ONNX file to write (default models/detector/cars.onnx)")  # fmt: skip
    t.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    """Train and write; 0 on success, 2 on a bad argument or a missing torch."""
    for name in ("scenes", "frames", "steps", "batch", "threads"):
        v = getattr(args, name)
        if v < 1:
            print(f"standoff-mj train-detector: --{name} must be >= 1, got {v}", file=sys.stderr)
            return EXIT_BAD_INPUT
    out = Path(args.out)
    if out.suffix != ".onnx" or not out.parent.is_dir():
        print(f"standoff-mj train-detector: --out must be a .onnx file in an existing folder, "
              f"got {args.out!r}", file=sys.stderr)  # fmt: skip
        return EXIT_BAD_INPUT
    try:
        import onnx  # noqa: F401  (torch's exporter needs it)
        import torch
    except ImportError as exc:
        print(f"standoff-mj train-detector: needs the 'train' extra (pip install -e .[train]): "
              f"{exc}", file=sys.stderr)  # fmt: skip
        return EXIT_BAD_INPUT
    import numpy as np

    from standoff_mj import atomic
    from standoff_mj.sensing.car_frames import labelled_frames
    from standoff_mj.sensing.train_detector import export_onnx, train

    torch.set_num_threads(args.threads)
    t0 = time.perf_counter()

    def progress(s, n):
        if (s + 1) % 10 == 0 or s + 1 == n:
            print(f"frames: scene {s + 1}/{n}, {time.perf_counter() - t0:.0f} s", flush=True)

    frames = labelled_frames(np.random.default_rng(args.seed), args.scenes, args.frames,
                             progress=progress)  # fmt: skip
    n_cars = sum(len(b) for b in frames.boxes)
    print(f"{len(frames.images)} frames, {n_cars} labelled cars", flush=True)
    net = train(frames, args.steps, args.seed, batch=args.batch,
                log=lambda s: print(s, flush=True))  # fmt: skip
    with atomic.replacing(out) as part:
        export_onnx(net, part)
    print(f"wrote {out} ({out.stat().st_size / 1e3:.0f} kB) in {time.perf_counter() - t0:.0f} s")
    return 0
