"""Target estimation: detections -> target estimate (EKF), or the truth as an estimator.

The names below load on first use, so importing a parameter module (``ekf_params``,
``nav_params``, ``initiation_params``) from the config does not pull in filterpy or scipy.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = ["EKFParams", "TargetEKF", "chi2_ppf"]

_LAZY = {
    "EKFParams": "standoff_mj.estimation.ekf_params",
    "TargetEKF": "standoff_mj.estimation.ekf",
    "chi2_ppf": "standoff_mj.estimation.ekf",
}


def __getattr__(name: str) -> Any:
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module 'standoff_mj.estimation' has no attribute {name!r}")
    value = getattr(importlib.import_module(mod), name)
    globals()[name] = value
    return value
