"""``python -m standoff_mj.app.consistency --save``: the ensemble's NEES and per-state
(e / sigma)^2 time series written to an .npz, consistent with what the tool prints, and a
bad path refused (exit 2, nothing written)."""

from __future__ import annotations

import numpy as np
import pytest

from standoff_mj.app import consistency as mc


def _fake(seed: int, n: int, dof: int):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.04
    tz = rng.chisquare(1, (n, dof))
    tz[:3] = np.nan  # no track yet
    nz = rng.chisquare(1, (n, 9))
    tn = tz.sum(axis=1)
    err = np.sqrt(tz) * np.where(rng.random((n, dof)) < 0.5, -1.0, 1.0)
    h = dof // 2
    z2 = {"target_z2": tz, "nav_z2": nz, "target_err": err,
          "target_pos": tz[:, :h].sum(axis=1), "target_vel": tz[:, h:].sum(axis=1)}  # fmt: skip
    return t, tn, nz.sum(axis=1), dof, ("ok", 0.1, 0.2), z2


def test_save_npz_round_trip_and_shortest_log(tmp_path):
    # Two 3-D runs of different lengths: the file holds the common first 50 samples.
    res = [_fake(0, 50, 6), _fake(1, 60, 6)]
    p = tmp_path / "mc.npz"
    mc.save_npz(str(p), res, [0, 1])
    z = np.load(p)
    assert z["target_nees"].shape == (2, 50) and z["target_z2"].shape == (2, 50, 6)
    assert z["nav_z2"].shape == (2, 50, 9) and z["target_err"].shape == (2, 50, 6)
    assert list(z["target_states"]) == ["x", "y", "z", "vx", "vy", "vz"]
    assert list(z["seeds"]) == [0, 1] and int(z["dof"]) == 6
    # float32 storage: relative rounding 6e-8.
    np.testing.assert_allclose(z["target_z2"][1], res[1][5]["target_z2"][:50], rtol=1e-6)
    assert np.isnan(z["target_nees"][:, :3]).all()
    np.testing.assert_allclose(z["target_band"], mc.band(2, 6))
    assert not (tmp_path / "mc.npz.tmp").exists()


def test_save_from_a_real_run_matches_the_printed_summary(tmp_path, capsys):
    p = tmp_path / "run.npz"
    rc = mc.main(["paper-2d-static-real", "--seeds", "2", "--first-seed", "3", "--duration", "2",
                  "--workers", "1", "--save", str(p)])  # fmt: skip
    out = capsys.readouterr().out
    # 2 s cannot converge: a consistent filter on unconverged runs is no pass.
    assert rc == 1 and "0/2 ok" in out.splitlines()[-1], out
    z = np.load(p)
    assert z["seeds"].tolist() == [3, 4]
    assert z["target_states"].tolist() == ["x", "y", "vx", "vy"]
    # The per-sample ensemble NEES recomputed from the file gives the printed median.
    nees = z["target_nees"].astype(float)
    have = ~np.isnan(nees).any(axis=0)
    med = np.median(nees[:, have].mean(axis=0))
    assert f"median {med:.2f}" in out.splitlines()[0], out
    # (e/sigma)^2 per state and NEES: for a diagonal covariance they would be equal; the
    # full covariance makes them differ, but both are finite where a track exists.
    assert np.isfinite(z["target_z2"][:, have]).all() and np.isfinite(z["nav_z2"]).all()


@pytest.mark.parametrize(
    ("args", "flag"), [(["--seeds", "0"], "--seeds"), (["--first-seed", "-1"], "--first-seed")]
)
def test_bad_seed_range_exits_2_naming_it(capsys, args, flag):
    with pytest.raises(SystemExit) as ex:
        mc.main(["paper-2d-static-real", *args])
    assert ex.value.code == 2 and flag in capsys.readouterr().err


@pytest.mark.parametrize("bad", ["no_suffix", "missing_dir/x.npz"])
def test_bad_save_path_exits_2_naming_it(tmp_path, capsys, bad):
    p = str(tmp_path / bad)
    with pytest.raises(SystemExit) as ex:
        mc.main(["paper-2d-static-real", "--seeds", "1", "--save", p])
    assert ex.value.code == 2
    assert "--save" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_windows_judge_each_10_s_and_find_an_overconfident_one():
    """30 consistent seeds (chi-square samples of the right dof, 25 Hz for 100 s) but an
    excess of 1.5x in 60-70 s: every whole window from 20 s in band except that one,
    named as the worst. The band is the per-sample one (a window's samples are taken as one)."""
    rng = np.random.default_rng(7)
    t = np.arange(2500) * 0.04
    arr = rng.chisquare(4, (30, t.size))
    # Within a window the samples here are independent, so their mean is tighter than the
    # per-sample band: every honest window is inside it.
    bad = (t >= 60.0) & (t < 70.0)
    arr[:, bad] *= 1.5  # 6.0 against the band's top of 4.77 (30 seeds, 4 dof)
    arr[:, :10] = np.nan  # no track in the first samples (before 20 s: not judged)
    w = mc.windows(t, arr, mc.band(30, 4))
    # Whole windows only: 20-30 ... 80-90 s (the log ends at 99.96 s).
    assert w["starts"][0] == 20.0 and len(w["starts"]) == 7
    assert w["high"] == 1 / 7 and w["in_band"] == 6 / 7 and w["low"] == 0.0
    assert w["worst"][0] == 60.0 and 5.5 < w["worst"][1] < 6.5


def test_without_duration_each_preset_flies_its_own(monkeypatch):
    # paper-3d-real's height settles at ~440 s of its 600: judged at a fixed 400 s (the old
    # default) it failed every seed.
    import standoff_mj

    seen = []

    def fake_run(s):
        seen.append(s.duration)
        raise RuntimeError("stop here")

    monkeypatch.setattr(standoff_mj, "run", fake_run)
    for preset, want in (("paper-3d-real", 600.0), ("paper-2d-static-real", 200.0)):
        with pytest.raises(RuntimeError, match="stop here"):
            mc.run_seed((preset, 0, None, ()))
        assert seen[-1] == want
    with pytest.raises(RuntimeError):
        mc.run_seed(("paper-3d-real", 0, 5.0, ()))
    assert seen[-1] == 5.0
