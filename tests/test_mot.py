"""The target track's MOT scores (standoff_mj/sim/mot.py): a hand-worked sequence, and
motmetrics' own MOTA, MOTP, switches, misses, false positives and IDF1 on random tracks
(the same accumulator a user would build), and a flown run scored."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from standoff_mj.signals import TrackStatus
from standoff_mj.sim.mot import held_episodes, target_mot

T, C, L, S = (TrackStatus.TRACKING.code, TrackStatus.COASTING.code, TrackStatus.LOST.code,
              TrackStatus.SEARCHING.code)  # fmt: skip


class _Still:
    """A target standing at the origin."""

    def state(self, t):
        return SimpleNamespace(position_w=(0.0, 0.0, 0.0))


def _log(status, est_x):
    n = len(status)
    est = np.zeros((n, 3))
    est[:, 0] = est_x
    return SimpleNamespace(t=np.arange(n) * 0.04, target_est_pos=est,
                           track_status=np.array(status, float))  # fmt: skip


def test_a_hand_worked_sequence():
    # searching, a track on the target (2 samples), coasting off by 20 m, lost, a new track
    # on the target (2 samples): 8 ground-truth samples, 5 held.
    status = [S, T, T, C, L, L, T, T]
    x = [0.0, 1.0, 2.0, 20.0, 0.0, 0.0, 3.0, 0.0]
    assert held_episodes(status).tolist() == [0, 1, 1, 1, 0, 0, 2, 2]
    m = target_mot(_log(status, x), _Still(), match_m=10.0)
    assert (m["frames"], m["hypotheses"], m["matches"]) == (8, 5, 4)
    assert (m["misses"], m["false_positives"], m["switches"]) == (4, 1, 1)
    assert m["mota"] == pytest.approx(1.0 - (4 + 1 + 1) / 8)
    assert m["motp_m"] == pytest.approx((1.0 + 2.0 + 3.0 + 0.0) / 4)
    # identity: episode 1 has 2 matches, episode 2 has 2: IDTP 2, IDFP 5 - 2, IDFN 8 - 2
    assert (m["idtp"], m["idfp"], m["idfn"]) == (2, 3, 6)
    assert m["idf1"] == pytest.approx(2 * 2 / (5 + 8))
    with pytest.raises(ValueError, match="match_m"):
        target_mot(_log(status, x), _Still(), match_m=0.0)


@pytest.mark.parametrize("seed", range(6))
def test_the_scores_are_motmetrics_scores(seed):
    mm = pytest.importorskip("motmetrics")
    rng = np.random.default_rng(seed)
    n = 400
    # Runs of each status, the estimate wandering off and back (some beyond match_m).
    status = np.repeat(rng.choice([S, T, C, L], size=40, p=[0.1, 0.5, 0.2, 0.2]), n // 40)
    x = np.abs(np.cumsum(rng.normal(0.0, 2.0, n)))
    log = _log(status, x)
    m = target_mot(log, _Still(), match_m=10.0)
    acc = mm.MOTAccumulator(auto_id=True)
    for e, xi in zip(held_episodes(status), x, strict=True):
        hyp = [int(e)] if e else []
        acc.update([0], hyp, mm.distances.norm2squared_matrix([[0.0, 0.0]],
                   [[xi, 0.0]] if e else np.zeros((0, 2)), max_d2=10.0**2))  # fmt: skip
    names = ["mota", "motp", "num_switches", "num_misses", "num_false_positives", "idf1",
             "idtp", "idfp", "idfn"]  # fmt: skip
    ref = mm.metrics.create().compute(acc, metrics=names, name="run").iloc[0]
    assert m["switches"] == ref["num_switches"] and m["misses"] == ref["num_misses"]
    assert m["false_positives"] == ref["num_false_positives"]
    assert (m["idtp"], m["idfp"], m["idfn"]) == (ref["idtp"], ref["idfp"], ref["idfn"])
    assert m["mota"] == pytest.approx(ref["mota"], abs=1e-12)
    assert m["idf1"] == pytest.approx(ref["idf1"], abs=1e-12)
    # motmetrics' MOTP is the mean squared distance here (norm2squared): ours is metres
    d2 = [xi * xi for e, xi in zip(held_episodes(status), x, strict=True) if e and xi <= 10.0]
    assert ref["motp"] == pytest.approx(np.mean(d2), rel=1e-9)
    assert m["motp_m"] == pytest.approx(
        np.mean([xi for e, xi in zip(held_episodes(status), x, strict=True) if e and xi <= 10.0])
    )


def test_a_flown_street_run_is_scored():
    """occluded-street, 60 s: every sample a frame, a track held most of the time, MOTA and
    IDF1 in [0, 1] with the counts adding up."""
    import standoff_mj

    s = standoff_mj.load_scenario("occluded-street", ["duration=60"])
    r = standoff_mj.run(s)
    m = target_mot(r.log, s.target.build(None, s.duration), match_m=0.05 * s.guidance.radius)
    assert m["frames"] == len(r.log.t) and m["matches"] + m["misses"] == m["frames"]
    assert m["hypotheses"] == m["matches"] + m["false_positives"]
    assert 0.0 <= m["idf1"] <= 1.0 and m["mota"] <= 1.0 and m["identities"] >= 1
