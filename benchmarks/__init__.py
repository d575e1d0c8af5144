"""Benchmark suite (``python -m benchmarks``).

Importing standoff_mj first chooses MuJoCo's GL backend (``MUJOCO_GL=egl`` when
unset) before ``__main__`` imports mujoco; import sorting cannot reorder this.
"""

import standoff_mj  # noqa: F401
