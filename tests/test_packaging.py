"""Packaging: every package is listed, and a built wheel runs a preset from anywhere."""

import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest
import tomllib

ROOT = Path(__file__).resolve().parent.parent


def test_every_package_is_listed_in_pyproject():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
                 ["packages"])  # fmt: skip
    found = {
        ".".join(p.parent.relative_to(ROOT).parts)
        for p in (ROOT / "standoff_mj").rglob("__init__.py")
    }
    assert found <= listed, f"missing from pyproject packages: {sorted(found - listed)}"
    assert "standoff_mj.models" in listed  # the top-level models/ ships inside the wheel


@pytest.mark.slow
def test_wheel_installs_into_a_fresh_venv_and_runs_a_6dof_preset(tmp_path):
    """A non-editable install must find its MJCF and presets from any working directory
    (the first round's wheel failed with 'model file not found: .../site-packages/models')."""
    dist = tmp_path / "dist"
    built = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
         "-w", str(dist), str(ROOT)],
        check=True, capture_output=True, text=True,
    )  # fmt: skip
    # Issue #24: the build used to warn (license table deprecated; the presets folder absent
    # from the package list).
    assert "Warning" not in built.stderr, built.stderr
    wheel = next(dist.glob("standoff_mj-*.whl"))
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    py = venv / "bin" / "python"
    site = Path(
        subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                       check=True, capture_output=True, text=True).stdout.strip()
    )  # fmt: skip
    # The dependencies come from this environment (no network needed), the package from
    # the wheel alone: the checkout is not on the path and the editable finder is not loaded.
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-index",
         "--target", str(site), str(wheel)],
        check=True, capture_output=True,
    )  # fmt: skip
    (site / "_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "STANDOFF_MJ_MODELS")}
    env["MUJOCO_GL"] = "egl"
    probe = subprocess.run(
        [str(py), "-c", "import standoff_mj, standoff_mj.world.physics as p; "
         "import standoff_mj.sensing.learned as L; "
         "print(standoff_mj.__file__); print(p.models_dir()); print(L.default_weights()); "
         "assert L.default_weights().is_file()"],
        cwd=elsewhere, env=env, check=True, capture_output=True, text=True,
    ).stdout.split()  # fmt: skip
    # The wheel's copy, not ROOT, of the package, the MJCF and the learned finder's weights.
    assert len(probe) == 3 and all(str(site) in line for line in probe), probe
    out = elsewhere / "run"
    res = subprocess.run(
        [str(py), "-m", "standoff_mj", "run", "paper-2d-static", "--set", "duration=3",
         "--out", str(out)],
        cwd=elsewhere, env=env, capture_output=True, text=True,
    )  # fmt: skip
    assert res.returncode == 1, res.stderr  # 3 s: flew (not converged), no error
    assert (out / "log.npz").is_file() and (out / "metrics.json").is_file()


def test_the_readme_images_are_copies_of_make_demo_files():
    """Each image the README shows under renders/ names the make-demo file it copies
    (tools/readme_images.py), and that file is one the demo writes: <preset>/<name>_<figure>.png
    of viz.plots.plot_run, or a frame of <preset>/video.mp4."""
    import re

    from standoff_mj.app.commands.demo import DEMO_PRESETS
    from standoff_mj.config import scenario as sc

    sys.path.insert(0, str(ROOT / "tools"))
    try:
        import readme_images
    finally:
        sys.path.pop(0)
    shown = set(re.findall(r"\(renders/([\w.-]+\.png)\)", (ROOT / "README.md").read_text()))
    # nav_* are the navigator figures of docs/sensors-and-navigation.md (not make demo's).
    demo_images = {f for f in shown if not f.startswith("nav_")}
    mapped = set(readme_images.FIGURES) | set(readme_images.FRAMES)
    assert demo_images <= mapped, demo_images - mapped
    assert all((ROOT / "renders" / f).is_file() for f in mapped)  # committed copies
    figures = {"distance", "relative", "earth", "3d", "height_error", "ekf", "rotors"}
    for preset, name in readme_images.FIGURES.values():
        assert preset in DEMO_PRESETS
        stem = sc.load(preset).name
        assert name.startswith(stem + "_") and name[len(stem) + 1 : -4] in figures, name
    assert all(p in DEMO_PRESETS for p, _ in readme_images.FRAMES.values())
