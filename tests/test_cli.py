"""Command line: outputs, bit-exact reruns, failures recorded, bad input -> exit 2."""

import json
import re
import sys
import types

import numpy as np
import pytest

from standoff_mj.app import cli, guarded, outputs
from standoff_mj.config import scenario as sc
from standoff_mj.control.cascade import Cascade
from standoff_mj.guidance.law import GuidanceLaw
from standoff_mj.sim.log import Log
from standoff_mj.sim.rollout import Rollout


def _arrays_identical(a_path, b_path):
    with np.load(a_path) as a, np.load(b_path) as b:
        assert sorted(a.files) == sorted(b.files)
        for k in a.files:
            assert a[k].dtype == b[k].dtype and a[k].shape == b[k].shape, k
            assert a[k].tobytes() == b[k].tobytes(), k  # bit for bit, NaNs included


def _leftovers(root):
    return [p.name for p in root.iterdir() if p.name.startswith(".")]


def test_run_writes_outputs_and_reruns_bit_identically(tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    argv = ["run", "paper-3d", "--set", "duration=10", "--seed", "3", "--out", str(a)]
    assert cli.main(argv) in (0, 1)
    assert {p.name for p in a.iterdir()} == {"scenario.toml", "log.npz", "metrics.json"}
    rec = json.loads((a / "metrics.json").read_text())
    assert rec["seed"] == 3 and rec["scenario"] == "paper-3d" and rec["model"] == "6dof"
    assert rec["status"] in ("ok", "not_converged") and rec["exit_code"] in (0, 1)
    assert set(rec["metrics"]) >= {"converged", "settling_time", "standoff_rms", "height_rms"}
    assert rec["versions"]["mujoco"] and rec["wall_time_s"] > 0
    assert rec["estimate"]["n"] > 0  # the EKF flew: its error against truth is reported
    out = capsys.readouterr().out
    assert "standoff" in out and "EKF horizontal position RMSE" in out and str(a) in out

    # The resolved scenario.toml alone (no --seed, no --set) reproduces the log exactly.
    assert cli.main(["run", str(a / "scenario.toml"), "--out", str(b)]) == rec["exit_code"]
    _arrays_identical(a / "log.npz", b / "log.npz")
    assert (a / "scenario.toml").read_text() == (b / "scenario.toml").read_text()
    assert _leftovers(tmp_path) == []


def test_seed_changes_the_noisy_run(tmp_path):
    for seed in (0, 1):
        out = tmp_path / f"s{seed}"
        argv = ["run", "paper-2d-static", "--set", "duration=5", "--seed", str(seed)]
        cli.main([*argv, "--out", str(out)])
    a, b = Log.load_npz(tmp_path / "s0/log.npz"), Log.load_npz(tmp_path / "s1/log.npz")
    assert not np.array_equal(a.target_est_pos, b.target_est_pos)


def test_default_out_dir_and_kinematic_model(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["run", "paper-2d-static", "--model", "kinematic", "--seed", "4"]) == 0
    out = tmp_path / "runs" / "paper-2d-static-kinematic-seed4"
    assert (out / "log.npz").is_file()
    assert sc.load(out / "scenario.toml").model == "kinematic"
    text = capsys.readouterr().out
    assert "converged   yes" in text and "guidance flew on target truth" in text
    assert json.loads((out / "metrics.json").read_text())["exit_code"] == 0


BAD = [
    (["--set", "guidance.bogus=1"], "guidance.bogus"),
    (["--set", "guidance.radius=-5"], "guidance.radius"),
    (["--set", "guidance.radius=far"], "guidance.radius"),
    (["--set", "target.speed=25"], "target.speed"),
    (["--set", "duration=0"], "duration"),
    (["--set", "guidance.radius"], "guidance.radius"),  # no '='
    (["--set", "=3"], "--set"),
    (["--seed", "-1"], "seed"),
    (["--seed", "x"], "--seed"),
]


@pytest.mark.parametrize(("extra", "key"), BAD, ids=[k for _, k in BAD])
def test_bad_input_exits_2_naming_the_key(tmp_path, capsys, extra, key):
    out = tmp_path / "out"
    assert cli.main(["run", "paper-2d-moving", "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert key in err
    assert not out.exists() and _leftovers(tmp_path) == []


def test_missing_file_exits_2(tmp_path, capsys):
    out = tmp_path / "out"
    assert cli.main(["run", str(tmp_path / "nope.toml"), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "nope.toml" in err and "no such file" in err
    assert not out.exists()


def test_bad_file_content_exits_2(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text("[guidance]\nradius = 'wide'\n")
    assert cli.main(["run", str(f), "--out", str(tmp_path / "out")]) == 2
    assert "guidance.radius" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_failure_mid_run_keeps_the_partial_log(tmp_path, monkeypatch):
    real = GuidanceLaw.update
    calls = []

    def failing(self, uav_pos_w, target_pos_w, target_vel_w):
        calls.append(1)
        if len(calls) > 50:  # guidance runs at 50 Hz: the fault comes at t = 1 s
            raise RuntimeError("injected guidance fault")
        return real(self, uav_pos_w, target_pos_w, target_vel_w)

    monkeypatch.setattr(GuidanceLaw, "update", failing)
    out = tmp_path / "out"
    assert cli.main(["run", "paper-2d-static", "--set", "duration=5", "--out", str(out)]) == 3
    rec = json.loads((out / "metrics.json").read_text())
    assert rec["status"] == "error" and "injected guidance fault" in rec["reason"]
    log = Log.load_npz(out / "log.npz")
    hz = log.meta["log_hz"]
    assert abs(len(log) - hz * 1.0) <= 2 and log.t[-1] <= 1.1  # samples up to the fault at ~1 s
    assert log.meta["status"] == "error"


def test_write_failure_leaves_nothing_behind(tmp_path, monkeypatch):
    s = sc.apply_overrides(sc.load("paper-2d-static"), ["duration=2"])
    result = guarded.run_guarded(s)
    out = tmp_path / "out"
    outputs.write_outputs(result, out)
    before = (out / "metrics.json").read_text()

    def broken(self, path):
        raise OSError("disk full")

    monkeypatch.setattr(Log, "save_npz", broken)
    with pytest.raises(OSError, match="disk full"):
        outputs.write_outputs(result, out)
    assert (out / "metrics.json").read_text() == before  # the old complete dir is untouched
    with pytest.raises(OSError):
        outputs.write_outputs(result, tmp_path / "new")
    assert not (tmp_path / "new").exists() and _leftovers(tmp_path) == []


def test_plots_and_missing_renderer(tmp_path, monkeypatch, capsys):
    fake = types.ModuleType("standoff_mj.viz.plots")

    def plot_run(log, out_dir, name, paper=None):
        (out_dir / f"{name}-track.png").write_bytes(b"png")

    fake.plot_run = plot_run
    monkeypatch.setitem(sys.modules, "standoff_mj.viz.plots", fake)
    monkeypatch.setitem(sys.modules, "standoff_mj.viz.render", None)  # import fails
    out = tmp_path / "out"
    argv = ["run", "paper-2d-static", "--model", "kinematic", "--plots", "--video"]
    assert cli.main([*argv, "--out", str(out)]) == 4  # converged, asked for a video, got none
    assert (out / "paper-2d-static-track.png").is_file() and (out / "log.npz").is_file()
    assert not (out / "video.mp4").exists()
    assert (
        "video skipped: module standoff_mj.viz.render is not available" in capsys.readouterr().out
    )


def test_scenarios_and_help(capsys):
    assert cli.main(["scenarios"]) == 0
    text = capsys.readouterr().out
    for name in sc.list_presets():
        assert name in text
    assert "Paper Fig. 5" in text
    assert cli.main(["--help"]) == 0
    assert cli.main([]) == 2


def test_demo_quick(tmp_path, capsys):
    argv = ["demo", "--out", str(tmp_path), "--no-video", "--no-plots", "--jobs", "1"]
    assert cli.main([*argv, "--set", "duration=4"]) in (0, 1)
    for p in cli.DEMO_PRESETS:
        rec = json.loads((tmp_path / p / "metrics.json").read_text())
        assert rec["model"] == "6dof" and rec["estimate"]["n"] > 0
    text = capsys.readouterr().out
    assert all(p in text for p in cli.DEMO_PRESETS) and "settle [s]" in text


def test_demo_bad_set_exits_2(tmp_path):
    assert cli.main(["demo", "--out", str(tmp_path / "r"), "--set", "duration=0"]) == 2
    assert not (tmp_path / "r").exists()


def test_ctrl_c_writes_the_partial_run_and_exits_130(tmp_path, monkeypatch):
    real = Cascade.update_velocity

    def interrupted(self, state, sp):
        if state.t > 2.0:
            raise KeyboardInterrupt
        return real(self, state, sp)

    monkeypatch.setattr(Cascade, "update_velocity", interrupted)
    out = tmp_path / "out"
    assert cli.main(["run", "paper-2d-static", "--set", "duration=5", "--out", str(out)]) == 130
    rec = json.loads((out / "metrics.json").read_text())
    assert rec["status"] == "interrupted" and "Ctrl-C" in rec["reason"]
    assert 1.9 < rec["simulated_s"] < 2.1


@pytest.mark.slow
def test_run_with_real_video_and_plots(tmp_path):
    pytest.importorskip("standoff_mj.viz.render", reason="standoff_mj.viz.render is not available")
    pytest.importorskip("standoff_mj.viz.plots", reason="standoff_mj.viz.plots is not available")
    out = tmp_path / "out"
    argv = ["run", "paper-3d", "--set", "duration=8", "--video", "--plots", "--out", str(out)]
    assert cli.main(argv) in (0, 1)
    rec = json.loads((out / "metrics.json").read_text())
    assert rec["status"] in ("ok", "not_converged")
    assert (out / cli.VIDEO_FILE).stat().st_size > 1000
    assert len(list(out.glob("*.png"))) >= 4


def test_crash_ends_with_status_reason_and_saved_log(tmp_path, capsys):
    """A run that flies into the ground stops, exits 3 with the reason, and keeps its log."""
    import json

    import numpy as np

    from standoff_mj.app.cli import main

    out = tmp_path / "crash"
    # 2-D guidance holds the altitude it is given: 0.1 m is below the 0.3 m crash height.
    code = main(["run", "paper-2d-static", "--set", "guidance.altitude=0.1", "--set",
                 "duration=60.0", "--out", str(out)])  # fmt: skip
    assert code == 3  # crashed: ended abnormally (sim.status)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "crashed" and "ground" in metrics["reason"]
    with np.load(out / "log.npz") as z:
        t = z["t"]
        assert 1.0 < t[-1] < 60.0  # stopped early, log up to the crash
        assert z["uav_pos"][-1, 2] < 1.0
    assert "crashed" in capsys.readouterr().out


def test_run_never_deletes_a_users_files(tmp_path, capsys):
    """Issue #11.1: --out on a folder of the user's files is refused (exit 2), untouched."""
    out = tmp_path / "mine"
    (out / "sub").mkdir(parents=True)
    (out / "precious.txt").write_text("keep me")
    (out / "sub" / "data.csv").write_text("1,2\n")
    argv = ["run", "paper-2d-static", "--model", "kinematic", "--set", "duration=5"]
    assert cli.main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--overwrite" in err and str(out) in err and "Traceback" not in err
    assert (out / "precious.txt").read_text() == "keep me"
    assert (out / "sub" / "data.csv").read_text() == "1,2\n"
    assert _leftovers(tmp_path) == []
    # An earlier output of run may be replaced (another scenario's, here seed 1, only with
    # --overwrite: #24.1); once the user adds a file it is theirs again.
    run_dir = tmp_path / "run"
    assert cli.main([*argv, "--out", str(run_dir)]) == 1  # 5 s: flew, not converged
    assert cli.main([*argv, "--seed", "1", "--overwrite", "--out", str(run_dir)]) == 1
    assert json.loads((run_dir / "metrics.json").read_text())["seed"] == 1
    (run_dir / "notes.txt").write_text("my notes")
    assert cli.main([*argv, "--out", str(run_dir)]) == 2
    assert (run_dir / "notes.txt").is_file()
    # --overwrite is the explicit consent, but never for the working directory or a parent.
    assert cli.main([*argv, "--overwrite", "--out", str(out)]) == 1
    assert not (out / "precious.txt").exists() and (out / "log.npz").is_file()


def test_run_refuses_the_working_directory_even_with_overwrite(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "precious.txt").write_text("keep me")
    argv = ["run", "paper-2d-static", "--model", "kinematic", "--set", "duration=5"]
    for out in (".", str(tmp_path.parent)):
        assert cli.main([*argv, "--overwrite", "--out", out]) == 2
        assert "working directory" in capsys.readouterr().err
    assert (tmp_path / "precious.txt").read_text() == "keep me"


def test_unwritable_out_fails_before_flying(tmp_path, monkeypatch, capsys):
    """Issue #11.2: an --out that cannot be written exits 2 at once and leaves nothing."""
    import os

    if os.geteuid() == 0:
        # root ignores permission bits: /proc is unwritable for everyone.
        target = "/proc/standoff-mj-test/out"
    else:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        target = str(ro / "out")
    called = []
    monkeypatch.setattr(guarded, "run_guarded", lambda *a, **k: called.append(1))
    argv = ["run", "paper-2d-static", "--set", "duration=5", "--out", target]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert "cannot write" in err and "Traceback" not in err
    assert called == []  # nothing flew
    assert _leftovers(tmp_path) == []


# ----------------------------------------------------------------------------- issue #11
KIN = ["--model", "kinematic"]


def _no_cold_build(err: str) -> str:
    """stderr less the two lines a cold numba cache adds (a fresh clone's first run in a
    process; their own test is in test_lifecycle): what follows must not depend on the cache."""
    keep = [
        ln
        for ln in err.splitlines(keepends=True)
        if "compiling the numba kernels" not in ln and "kernels compiled in" not in ln
    ]
    return "".join(keep)


def test_default_out_dirs_do_not_collide(tmp_path, monkeypatch):
    """#11.5: kinematic and 6-DOF runs of a preset, and a file, each get their own folder
    (named after the effective scenario too, #24.1: duration=3 is not the preset's)."""
    monkeypatch.chdir(tmp_path)
    base = ["run", "paper-2d-static", "--set", "duration=3"]
    assert cli.main([*base, *KIN]) == 1
    assert cli.main(base) == 1
    runs = tmp_path / "runs"
    names = sorted(p.name for p in runs.iterdir())
    assert [n.rsplit("-", 1)[0] for n in names] == [
        "paper-2d-static-6dof-seed0",
        "paper-2d-static-kinematic-seed0",
    ]
    f = tmp_path / "my-exp.toml"
    f.write_text('name = "paper-2d-static"\nduration = 3.0\n')  # the name inside is not used
    assert cli.main(["run", str(f), *KIN]) == 1
    (mine,) = runs.glob("my-exp-kinematic-seed0-*")
    assert (mine / "log.npz").is_file()


def test_exit_code_and_metrics_agree_on_interrupt_and_artifact_failure(
    tmp_path, monkeypatch, capsys
):
    """#11.6: Ctrl-C is 130 in metrics.json too; a failed video on a converged run is 4."""
    real = Cascade.update_velocity

    def interrupted(self, state, sp):
        if state.t > 1.0:
            raise KeyboardInterrupt
        return real(self, state, sp)

    monkeypatch.setattr(Cascade, "update_velocity", interrupted)
    out = tmp_path / "int"
    assert cli.main(["run", "paper-2d-static", "--set", "duration=3", "--out", str(out)]) == 130
    rec = json.loads((out / "metrics.json").read_text())
    assert rec["exit_code"] == 130 and rec["status"] == "interrupted"
    assert "target truth" not in capsys.readouterr().out
    monkeypatch.undo()

    import standoff_mj.viz.render as render

    def broken(*a, **k):
        raise RuntimeError("no GL here")

    monkeypatch.setattr(render, "render_video", broken)
    out = tmp_path / "vid"
    argv = ["run", "paper-2d-static", *KIN, "--video", "--no-plots", "--out", str(out)]
    assert cli.main(argv) == 4
    rec = json.loads((out / "metrics.json").read_text())
    assert rec["status"] == "ok" and rec["exit_code"] == 4
    assert any("video failed" in w for w in rec["warnings"])
    text = capsys.readouterr().out
    assert "video failed: RuntimeError: no GL here" in text and "exit        4" in text


def test_summary_says_what_is_true(tmp_path, monkeypatch, capsys):
    """#11.6: no 'flew on target truth' for an EKF run that failed at t = 0; a short run that
    settled late says so instead of 'converged no, settling time 48 s'."""

    def fail_at_start(self, progress=None):
        raise MemoryError

    monkeypatch.setattr(Rollout, "run", fail_at_start)
    out = tmp_path / "mem"
    assert cli.main(["run", "paper-2d-static", "--set", "duration=3", "--out", str(out)]) == 3
    text = capsys.readouterr().out
    assert "target truth" not in text and "no samples" in text and "MemoryError" in text
    assert "not judged" in text
    monkeypatch.undo()

    # Kinematic paper-2d-static settles at ~48 s; in an 80 s run the window is 40 s.
    out = tmp_path / "short"
    assert (
        cli.main(["run", "paper-2d-static", *KIN, "--set", "duration=80", "--out", str(out)]) == 1
    )
    text = capsys.readouterr().out
    conv = next(ln for ln in text.splitlines() if ln.strip().startswith("converged"))
    assert "settling time" not in conv
    assert "no: inside the ±5 % band only from 4" in conv and "final 40 s" in conv
    assert "window shortened" in conv


def test_crashed_run_is_not_judged(tmp_path, capsys):
    out = tmp_path / "crash"
    argv = ["run", "paper-2d-static", "--set", "guidance.altitude=0.1", "--set", "duration=60"]
    assert cli.main([*argv, "--out", str(out)]) == 3
    text = capsys.readouterr().out
    assert "converged   not judged: the run stopped at t = " in text
    assert "of the flown part" in text and "target truth" not in text


def test_infeasible_target_speed_warns_and_names_the_reason(tmp_path, capsys):
    """#11.7: 19 m/s with a 20 m/s UAV (guidance follows <= 0.9 x 20 = 18 m/s)."""
    out = tmp_path / "fast"
    argv = ["run", "paper-2d-moving", *KIN, "--set", "target.speed=19", "--set", "duration=60"]
    assert cli.main([*argv, "--out", str(out)]) == 1
    cap = capsys.readouterr()
    warnings = [ln for ln in cap.err.splitlines() if "warning:" in ln]
    assert len(warnings) == 1 and "target.speed" in warnings[0] and "18 m/s" in warnings[0]
    rec = json.loads((out / "metrics.json").read_text())
    assert rec["status"] == "not_converged" and "infeasible target speed" in rec["reason"]
    assert rec["warnings"] and "infeasible target speed" in cap.out
    # A followable speed gives no warning.
    argv = ["run", "paper-2d-moving", *KIN, "--set", "target.speed=17", "--set", "duration=5"]
    cli.main([*argv, "--out", str(tmp_path / "ok")])
    assert "warning" not in capsys.readouterr().err


def test_summary_prints_the_real_time_factor(tmp_path, capsys):
    """#11.8"""
    out = tmp_path / "rtf"
    assert cli.main(["run", "paper-2d-static", "--set", "duration=3", "--out", str(out)]) == 1
    head = capsys.readouterr().out.splitlines()[0]
    assert "s wall, real-time factor" in head
    rec = json.loads((out / "metrics.json").read_text())
    assert rec["real_time_factor"] == pytest.approx(rec["simulated_s"] / rec["wall_time_s"])


def test_progress_bars_only_on_a_terminal(tmp_path, capsys):
    """#11.9: stderr redirected (pytest captures it: not a TTY) gets no bar by default."""
    argv = ["run", "paper-2d-static", "--set", "duration=3"]
    cli.main([*argv, "--out", str(tmp_path / "a")])
    assert _no_cold_build(capsys.readouterr().err) == ""
    cli.main([*argv, "--progress", "--out", str(tmp_path / "b")])
    assert "s sim" in capsys.readouterr().err
    sweep = ["sweep", *argv[1:], "--seeds", "0:2", "--workers", "1"]
    cli.main([*sweep, "--out", str(tmp_path / "sw")])
    assert "\r" not in capsys.readouterr().err


def test_estimate_line_uses_the_readme_definition(tmp_path, capsys):
    """#11.12: the README's 'EKF horizontal position RMSE, t >= 20 s', the 3-D whole-run one
    labelled as such, both in metrics.json."""
    out = tmp_path / "ekf"
    assert cli.main(["run", "paper-2d-static", "--set", "duration=25", "--out", str(out)]) == 1
    line = next(ln for ln in capsys.readouterr().out.splitlines() if "estimate" in ln)
    assert "EKF horizontal position RMSE" in line and "(t >= 20 s, 126 samples)" in line
    assert "whole run: 3-D position RMSE" in line
    est = json.loads((out / "metrics.json").read_text())["estimate"]
    assert est["horizontal_from_s"] == 20.0 and 0 < est["n_horizontal"] < est["n"]
    assert 0 < est["horizontal_rmse"] < est["position_rmse"]


def test_help_is_plain_text_and_documents_every_flag(capsys):
    """#11.12: no reStructuredText in --help; --video/--plots/--progress have help texts."""
    assert cli.main(["--help"]) == 0
    top = capsys.readouterr().out
    assert "``" not in top and ":mod:" not in top and "130" in top
    for cmd in ("run", "sweep", "demo"):
        assert cli.main([cmd, "--help"]) == 0
        text = capsys.readouterr().out
        assert "``" not in text and ":mod:" not in text and ":func:" not in text
        if cmd != "sweep":
            assert "--video, --no-video   render" in text
            assert "--plots, --no-plots   write" in text
        if cmd != "demo":
            assert "--progress, --no-progress" in text


def test_gitignore_names_no_missing_file():
    """#11.12: every '!' exception in .gitignore names something that exists."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    for line in (root / ".gitignore").read_text().splitlines():
        if line.startswith("!") and not any(c in line for c in "*?["):
            assert (root / line[1:]).exists(), line


def test_demo_refuses_an_unwritable_out_before_flying(tmp_path, monkeypatch, capsys):
    """#11.2 for demo --out: exit 2 at once, nothing flown, nothing left."""
    import os

    if os.geteuid() == 0:
        target = "/proc/standoff-mj-test/demo"
    else:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        target = str(ro / "demo")
    called = []
    monkeypatch.setattr(guarded, "run_guarded", lambda *a, **k: called.append(1))
    assert cli.main(["demo", "--out", target, "--no-video", "--jobs", "1"]) == 2
    err = capsys.readouterr().err
    assert "cannot write" in err and len(err.strip().splitlines()) == 1
    assert called == [] and _leftovers(tmp_path) == []


def test_demo_never_replaces_a_users_folder(tmp_path, capsys):
    (tmp_path / "paper-3d").mkdir()
    (tmp_path / "paper-3d" / "mine.txt").write_text("keep")
    assert cli.main(["demo", "--out", str(tmp_path), "--no-video", "--set", "duration=2"]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert (tmp_path / "paper-3d" / "mine.txt").read_text() == "keep"
    assert not (tmp_path / "paper-2d-static").exists()


# ----------------------------------------------------------------------------- issue #24
def _names(runs):
    return sorted(p.name for p in runs.iterdir())


def test_default_out_dir_names_the_effective_scenario(tmp_path, monkeypatch, capsys):
    """#24.1: runs that differ by --set, or two files both called scenario.toml, get their
    own folders; rerunning the same scenario replaces its folder and says so."""
    monkeypatch.chdir(tmp_path)
    base = ["run", "paper-2d-static", *KIN, "--set", "duration=3"]
    for r in (150, 250):
        assert cli.main([*base, "--set", f"guidance.radius={r}"]) == 1
    runs = tmp_path / "runs"
    names = _names(runs)
    assert len(names) == 2, names
    for n in names:
        assert re.fullmatch(r"paper-2d-static-kinematic-seed0-[0-9a-f]{6}", n), n
    radii = {sc.load(runs / n / "scenario.toml").guidance.radius for n in names}
    assert radii == {150.0, 250.0}
    capsys.readouterr()
    # The same scenario again (--plots/--video do not make another run): its own folder.
    assert cli.main([*base, "--set", "guidance.radius=150", "--no-plots"]) == 1
    err = _no_cold_build(capsys.readouterr().err).strip()
    assert len(err.splitlines()) == 1 and "replacing the earlier output of the same" in err
    assert _names(runs) == names and _leftovers(runs) == []
    for i, radius in enumerate((150, 250)):
        d = tmp_path / f"exp{i}"
        d.mkdir()
        (d / "scenario.toml").write_text(f"duration = 3.0\n[guidance]\nradius = {radius}.0\n")
        assert cli.main(["run", str(d / "scenario.toml"), *KIN]) == 1
    assert len(list(runs.glob("scenario-kinematic-seed0-*"))) == 2


def test_scenario_id_is_the_same_in_every_process():
    """#24.1: the folder name's id is a content hash, not Python's per-process hash()."""
    import os
    import subprocess

    s = sc.apply_overrides(sc.load("paper-2d-static"), ["guidance.radius=150"])
    code = (
        "from standoff_mj.app.outputs import scenario_id; from standoff_mj.config import "
        "scenario as sc; print(scenario_id(sc.apply_overrides(sc.load('paper-2d-static'), "
        "['guidance.radius=150'])))"
    )
    env = {**os.environ, "PYTHONHASHSEED": "12345"}
    got = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    ).stdout.strip()
    assert got == outputs.scenario_id(s)
    assert outputs.scenario_id(sc.apply_overrides(s, ["output.plots=true"])) == got
    assert outputs.scenario_id(sc.apply_overrides(s, ["guidance.radius=151"])) != got


def test_replacing_another_scenarios_output_needs_overwrite(tmp_path, capsys):
    """#24.1: --out at an earlier output of a different scenario: exit 2, one line naming
    the folder and --overwrite, the folder untouched; --overwrite replaces it."""
    out = tmp_path / "run"
    base = ["run", "paper-2d-static", *KIN, "--set", "duration=3", "--out", str(out)]
    assert cli.main([*base, "--set", "guidance.radius=150"]) == 1
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    capsys.readouterr()
    assert cli.main([*base, "--set", "guidance.radius=250"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert str(out) in err and "--overwrite" in err and "different scenario" in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert _leftovers(tmp_path) == []
    assert cli.main([*base, "--set", "guidance.radius=250", "--overwrite"]) == 1
    assert "different scenario (--overwrite)" in capsys.readouterr().err
    assert sc.load(out / "scenario.toml").guidance.radius == 250.0


def test_out_through_a_symlink_writes_into_its_target(tmp_path, capsys):
    """#24.2: --out at a link to a folder fills the folder; the link stays a link, also
    when a rerun replaces the output; a link to a user's folder is judged by its files."""
    target = tmp_path / "disk" / "real"
    target.mkdir(parents=True)
    (tmp_path / "links").mkdir()
    link = tmp_path / "links" / "out"
    link.symlink_to(target, target_is_directory=True)
    argv = ["run", "paper-2d-static", *KIN, "--set", "duration=3", "--out", str(link)]
    for _ in range(2):
        assert cli.main(argv) == 1
        assert link.is_symlink() and link.resolve() == target.resolve()
        assert {p.name for p in target.iterdir()} == {"scenario.toml", "log.npz", "metrics.json"}
        assert _leftovers(target.parent) == [] and _leftovers(link.parent) == []
    assert str(link) in capsys.readouterr().out  # the summary names the path given
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "precious.txt").write_text("keep me")
    (tmp_path / "links" / "mine").symlink_to(mine, target_is_directory=True)
    assert cli.main([*argv[:-1], str(tmp_path / "links" / "mine")]) == 2
    assert (mine / "precious.txt").read_text() == "keep me"


@pytest.mark.parametrize("model", [[], KIN], ids=["6dof", "kinematic"])
def test_huge_duration_is_refused_before_anything(tmp_path, monkeypatch, capsys, model):
    """#24.3: duration=1e9 exits 2 at once with the estimate, flies nothing, writes nothing
    (it was a MemoryError after writing an output folder, or memory growing until killed)."""
    import time

    monkeypatch.chdir(tmp_path)
    flown = []
    monkeypatch.setattr(guarded, "run_guarded", lambda *a, **k: flown.append(1))
    t0 = time.perf_counter()
    assert cli.main(["run", "paper-2d-static", *model, "--set", "duration=1e9"]) == 2
    elapsed = time.perf_counter() - t0
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert "duration = 1e+09 s" in err and re.search(r"about [\d.]+ [TP]B of memory", err), err
    assert flown == [] and list(tmp_path.iterdir()) == []
    # Arithmetic only (measured ~0.01 s after imports); 5 s is room for a loaded 2-core VM.
    assert elapsed < 5.0


def test_run_too_big_for_the_disk_is_refused(tmp_path, monkeypatch, capsys):
    """#24.3: the log's upper bound must fit in the free space of --out's file system."""
    import shutil

    from standoff_mj.app import feasibility

    real = shutil.disk_usage
    monkeypatch.setattr(feasibility.shutil, "disk_usage", lambda p: real(p)._replace(free=100_000))
    flown = []
    monkeypatch.setattr(guarded, "run_guarded", lambda *a, **k: flown.append(1))
    out = tmp_path / "new" / "out"
    assert cli.main(["run", "paper-2d-static", *KIN, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "log.npz could take up to" in err
    assert "free on" in err and str(tmp_path) in err, err
    assert flown == [] and list(tmp_path.iterdir()) == []
