"""standoff_mj: multirotor standoff tracking in MuJoCo.

Data flow (one module per concept):
guidance -> control -> physics -> sensing -> estimation -> rollout.
"""

from standoff_mj import _gl  # noqa: F401  (must run before mujoco is imported)

__version__ = "0.1.0"
