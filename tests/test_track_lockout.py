"""A track locked out of its own detections is declared lost (``ekf.lost_below_fraction``,
on under ``realism = "real"``): the target EKF whose state has left its target gates out the
target's boxes, and a rare accept kept it coasting for good.

The case is the one that found it: ``paper-3d-real`` without magnetometer errors, seed 0, in
the per-vehicle Dryden field. Its 3-D start takes the range from the box size at 1.1 km and
came out 59 m off; the filter then took 123 of 1421 detections in 60 s and was 3.7 km off at
200 s."""

from __future__ import annotations

import numpy as np
import pytest

import standoff_mj
from standoff_mj.config import scenario as sc
from standoff_mj.viz.nav_figures import SOURCES


def _final_error(*extra: str) -> tuple[float, int]:
    s = standoff_mj.load_scenario(
        "paper-3d-real", ["duration=200", *SOURCES["no magnetometer errors"], *extra]
    )
    log = standoff_mj.run(s).log
    e = np.linalg.norm(np.asarray(log.target_est_pos) - np.asarray(log.target_pos), axis=1)
    d = np.asarray(log.detections)
    return float(e[-1]), int((d[:, 4] > 0.5).sum())


def test_a_locked_out_track_is_restarted_and_tracks_to_the_end():
    # The preset's own setting (0.1 of 50 detections): measured 0.96 m at 200 s, 4659 of
    # 4736 detections taken. 5 m: the 3-D estimate at ~300 m of range on the real navigator
    # (the 30-seed campaign's target RMSE is ~1-2 m).
    err, taken = _final_error()
    assert err < 5.0, err
    # Off: the lock-out (3.7 km off, ~10 % of the detections taken).
    err_off, taken_off = _final_error("ekf.lost_below_fraction=0.0")
    assert err_off > 100.0 and taken_off < 0.2 * taken, (err_off, taken_off, taken)


@pytest.mark.parametrize(
    "item, key",
    [("ekf.lost_below_fraction=1.0", "ekf.lost_below_fraction"),
     ("ekf.lost_below_fraction=-0.1", "ekf.lost_below_fraction"),
     ("ekf.lost_window=0", "ekf.lost_window")],
)  # fmt: skip
def test_bad_lockout_keys_name_the_key(item, key):
    # The [ekf] section names the field (``ekf: EKFParams.<field> ...``, as its other keys).
    with pytest.raises(sc.ScenarioError, match=r"^ekf: .*" + key.split(".")[1]):
        sc.apply_overrides(sc.load("paper-3d-real"), [item])
