"""Scenarios: every preset parses, validates, round-trips through TOML and flies briefly."""

import math
import re
from dataclasses import replace

import numpy as np
import pytest

from standoff_mj.app import cli
from standoff_mj.config import scenario as sc
from standoff_mj.sim.rollout import run

PRESETS = sc.list_presets()


def test_presets_are_shipped():
    assert {"paper-2d-static", "paper-2d-moving", "paper-3d"} <= set(PRESETS)


@pytest.mark.parametrize("name", PRESETS)
def test_preset_parses_and_describes_itself(name):
    s = sc.load(name)
    assert s.name == name
    assert s.description
    assert s.duration > 0


@pytest.mark.parametrize("name", PRESETS)
def test_show_reads_back_identical(name, capsys):
    assert cli.main(["show", name]) == 0
    text = capsys.readouterr().out
    assert sc.parse_toml(text) == sc.load(name)
    assert sc.to_toml(sc.parse_toml(text), comments=True) == text  # and a fixed point


@pytest.mark.parametrize("name", PRESETS)
def test_preset_flies_three_seconds_6dof(name):
    sets = ["duration=3", 'model="6dof"']
    if sc.load(name).faults:  # a fault preset's fault, moved into the 3 s
        sets.insert(0, "faults.0.start=1.0")
    s = sc.apply_overrides(sc.load(name), sets)
    r = run(s)
    assert r.status in ("ok", "not_converged")  # 3 s is too short to converge
    assert len(r.log) == int(round(3 * s.output.log_hz)) + 1
    assert math.isclose(r.log.t[-1], 3.0, abs_tol=1e-6)
    assert np.isfinite(r.log.uav_pos).all()
    assert r.log.uav_pos[:, 2].min() > 0.3  # no crash at the start


@pytest.mark.parametrize("name", PRESETS)
def test_preset_runs_kinematic(name):
    base = sc.load(name)
    sets = ["duration=3", 'model="kinematic"']
    if base.camera.detector == "rendered":
        # The kinematic model has no camera to render (refused, naming camera.detector).
        with pytest.raises(sc.ScenarioError, match="^camera.detector: 'rendered' needs"):
            sc.apply_overrides(base, sets)
        sets.append('camera.detector="model"')
    if base.faults:
        # The kinematic model has no blocks to break (refused, naming the fault).
        with pytest.raises(sc.ScenarioError, match=r"^faults\.0\.(kind|start)"):
            sc.apply_overrides(base, sets)
        sets.append("faults=[]")
    r = run(sc.apply_overrides(base, sets))
    assert r.metrics is not None and np.isfinite(r.log.uav_pos).all()


def test_overrides_keep_unlimited_values_round_tripping():
    s = sc.apply_overrides(sc.load("paper-3d"), ["camera.max_slew_rate_deg_s=inf"])
    assert math.isinf(s.camera.max_slew_rate_deg_s)
    assert sc.parse_toml(sc.to_toml(s)) == s


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("bogus = 1", "bogus"),
        ("[guidance]\nbogus = 1", "guidance.bogus"),
        ("[guidance]\nradius = -5.0", "guidance.radius"),
        ('[guidance]\nradius = "far"', "guidance.radius"),
        ("duration = 0", "duration"),
        ("[target]\nprofile = 'constant_velocity'\nvelocity = [30.0, 0.0, 0.0]", "target.speed"),
        ("[uav]\nposition = [1.0, 2.0]", "uav.position"),
        ("duration = ", "not valid TOML"),
    ],
)
def test_bad_files_name_the_key(text, key):
    with pytest.raises(sc.ScenarioError, match=key.replace(".", r"\.")):
        sc.parse_toml(text)


def test_missing_file_is_a_scenario_error(tmp_path):
    with pytest.raises(sc.ScenarioError, match="no such file"):
        sc.load(tmp_path / "nope.toml")


def test_ekf_dimension_must_match_guidance():
    """A 2-D filter assumes a ground target of known height: it cannot feed 3-D guidance."""
    from standoff_mj.config import scenario as sc

    # ekf.dim follows guidance.dimension unless set ...
    s = sc.apply_overrides(sc.load("paper-2d-moving"), ["guidance.dimension=3"])
    assert s.ekf.dim == 3
    assert "dim" not in sc.to_dict(s)["ekf"]  # ... and keeps following through show/load
    assert sc.parse_toml(sc.to_toml(s)) == s
    # ... and set to something else, it is an error naming both keys.
    with pytest.raises(sc.ScenarioError, match=r"ekf\.dim.*guidance\.dimension \(3\)"):
        sc.apply_overrides(sc.load("paper-2d-moving"), ["guidance.dimension=3", "ekf.dim=2"])


LEGACY = ["paper-2d-moving", "circle-target", "stop-and-go"]


@pytest.mark.parametrize("preset", LEGACY)
def test_old_show_output_loads_and_means_the_same_run(preset):
    """Files the first round's `show` wrote (every field of every profile, speed = -1.0)
    load with a warning naming the dropped keys, and equal the preset."""
    from pathlib import Path

    from standoff_mj.config import scenario as sc

    path = Path(__file__).parent / "data" / f"legacy-show-{preset}.toml"
    with pytest.warns(sc.ScenarioWarning, match=r"target: ignored .*heading"):
        old = sc.load(path)
    new = sc.load(preset)
    # The old files spell out the EKF's 1 px noise that the preset now leaves to the
    # detector (the model detector's 1 px): the same filter, so the same run.
    assert old.ekf.pixel_noise_px == 1.0 and new.ekf.pixel_noise_px is None
    assert replace(old, ekf=old.ekf_params()) == replace(new, ekf=new.ekf_params())


def test_target_table_holds_one_profiles_fields_only():
    from standoff_mj.config import scenario as sc

    s = sc.load("circle-target")
    table = sc.to_dict(s)["target"]
    assert set(table) == {"profile", "position", "turn_radius", "speed", "turn_direction",
                          "cue_error"}  # fmt: skip
    with pytest.raises(sc.ScenarioError, match=r"target\.velocity: not a field of profile "
                       r"'circle'.*belongs to constant_velocity"):  # fmt: skip
        sc.parse_toml('[target]\nprofile = "circle"\nspeed = 5.0\nvelocity = [1.0, 0.0, 0.0]\n')
    with pytest.raises(sc.ScenarioError, match=r"target\.speed: required for profile 'circle'"):
        sc.parse_toml('[target]\nprofile = "circle"\n')
    with pytest.raises(sc.ScenarioError, match=r"target\.wings: unknown key"):
        sc.parse_toml("[target]\nwings = 2\n")
    # --set target.speed rescales a constant velocity; --set target.profile switches cleanly.
    m = sc.apply_overrides(sc.load("paper-2d-moving"), ["target.speed=15"])
    assert m.target.velocity == (15.0, 0.0, 0.0) and "speed" not in sc.to_dict(m)["target"]
    c = sc.apply_overrides(sc.load("paper-2d-moving"), ['target.profile="circle"',
                                                        "target.speed=5"])  # fmt: skip
    assert c.target.profile == "circle" and c.target.speed == 5.0


def test_random_acceleration_target_is_reachable_and_seeded():
    from standoff_mj.config import scenario as sc
    from standoff_mj.sim.rollout import build_rollout

    s = sc.apply_overrides(sc.load("paper-2d-static"), [
        'target.profile="random_acceleration"', "target.velocity=[2.0, 0.0, 0.0]",
        "target.intensity=0.05", "duration=20.0",
    ])  # fmt: skip
    assert sc.parse_toml(sc.to_toml(s)) == s
    a = build_rollout(s).target.state(15.0)
    b = build_rollout(s).target.state(15.0)
    c = build_rollout(sc.apply_overrides(s, ["seed=1"])).target.state(15.0)
    assert a == b and a != c  # one realisation per seed


def test_show_comments_every_key_with_its_unit_and_reads_back():
    import dataclasses

    from standoff_mj.config import keys
    from standoff_mj.config import scenario as sc
    from standoff_mj.config.target import TARGET_PROFILES

    for name in sc.list_presets():
        s = sc.load(name)
        text = sc.to_toml(s, comments=True)
        assert sc.parse_toml(text) == s
        for line in text.splitlines():
            if "=" in line and not line.startswith(("[", "#")):
                assert "  # " in line, f"{name}: no comment on {line!r}"
    flat = []

    def walk(d, p=""):
        for k, v in d.items():
            walk(v, f"{p}{k}.") if isinstance(v, dict) else flat.append(p + k)

    walk(sc.to_dict(sc.Scenario()))
    flat += [f"target.{f.name}" for c in TARGET_PROFILES.values() for f in dataclasses.fields(c)]
    assert not [k for k in flat if k not in keys.KEYS], "keys without a unit/meaning"
    assert "[m] standoff radius" in sc.to_toml(sc.load("paper-3d"), comments=True)


def test_every_section_field_declares_its_unit_and_meaning():
    # Issue #23: a key's unit and meaning are its field's declaration, nowhere else.
    from dataclasses import dataclass, field

    from standoff_mj.config import keys
    from standoff_mj.params import key

    assert keys.undeclared() == []
    assert keys.KEYS["sensors.accel.noise_density"] == (
        "m/s^2/sqrt(Hz)", "accelerometer white noise density"
    )  # fmt: skip

    @dataclass(frozen=True)
    class Section:
        declared: float = field(default=1.0, metadata=key("m", "a declared key"))
        bare: float = 2.0  # a new field without a declaration

    @dataclass(frozen=True)
    class Root:
        section: Section = field(default_factory=Section)

    assert keys.undeclared(Root) == ["section.bare"]


def test_scenario_keys_doc_is_the_generated_table():
    from standoff_mj.config import keys

    text = keys.DOCS.read_text()
    assert text == keys.markdown_table(), "stale: run python -m standoff_mj.config.keys"
    rows = [line.split(" | ")[0] for line in text.splitlines() if line.startswith("| `")]
    assert rows == [f"| `{k}`" for k in keys.KEYS]  # every key, once
    assert "| `guidance.radius` | m | `300.0` | standoff radius R (horizontal) |" in text


SELF_CHECKS = [
    ("RotorsSpec", {"model": "jet"}, "rotors.model"),
    ("RotorsSpec", {"thrust_map": "ideal"}, "rotors.thrust_map"),
    ("RotorsSpec", {"model": "speed", "tau_up": -0.01}, "rotors.tau_up"),
    ("RotorsSpec", {"tau_down": 0.02}, "rotors.tau_down"),  # speed model only
    ("KinematicSpec", {"model": "bicycle"}, "kinematic.model"),
    ("KinematicSpec", {"dt": 0.0}, "kinematic.dt"),
    ("OutputSpec", {"log_hz": -1.0}, "output.log_hz"),
    ("OutputSpec", {"video_width": 961}, "output.video_width"),
    ("VehicleSpec", {"count": 0}, "vehicles.count"),
    ("VehicleSpec", {"count": 2, "drop_index": 2}, "vehicles.drop_index"),
    ("VehicleSpec", {"drop_time": 0.0}, "vehicles.drop_time"),
    ("CoopSpec", {"spacing": "tight"}, "coop.spacing"),
    ("CoopSpec", {"speed_band": 1.0}, "coop.speed_band"),
    ("CoopSpec", {"fusion": "kalman"}, "coop.fusion"),
    ("CoopSpec", {"loss_probability": 1.0}, "coop.loss_probability"),
    ("WindSpec", {"turbulence": "extreme"}, "wind.turbulence"),
    ("WindSpec", {"turbulence_altitude": -5.0}, "wind.turbulence_altitude"),
    ("WindParams", {"gust_duration": 5.0, "gust_period": 2.0}, "wind.gust_duration"),
    ("WindParams", {"shear_reference_height": 0.01}, "wind.shear_reference_height"),
    ("EstimationSpec", {"source": "oracle"}, "estimation.source"),
    ("WorldSpec", {"scene": "moon"}, "world.scene"),
    ("NavigationSpec", {"source": "gps"}, "navigation.source"),
]


@pytest.mark.parametrize(("cls", "kwargs", "key"), SELF_CHECKS, ids=[k for *_, k in SELF_CHECKS])
def test_a_section_built_from_python_checks_its_own_fields(cls, kwargs, key):
    # Issue #23: these were checked only when a whole Scenario was built.
    from standoff_mj.world import wind_params

    section = getattr(wind_params if cls == "WindParams" else sc, cls)
    section()  # the defaults pass
    with pytest.raises(ValueError, match=rf"^{re.escape(key)}: "):
        section(**kwargs)


def test_a_section_error_names_the_key_path_from_a_file():
    with pytest.raises(sc.ScenarioError, match=r"^wind\.turbulence: must be one of none, light"):
        sc.parse_toml('[wind]\nturbulence = "extreme"\n')
    with pytest.raises(sc.ScenarioError, match=r"^coop\.spacing: must be > 0 rad, got -1\.0$"):
        sc.parse_toml("[coop]\nspacing = -1.0\n")


def test_a_filter_that_takes_a_wrong_pose_as_exact_is_warned_about():
    """Realistic sensors (a navigator's pose, a misaligned gimbal) with a target EKF that has
    no pose states: a ScenarioWarning naming the keys. No preset flies that combination."""
    import warnings

    zero = ["ekf.pose_model='gauss_markov'"] + [
        f"ekf.{k}=0.0"
        for k in ("pose_horizontal_std_m", "pose_vertical_std_m", "pose_tilt_std_rad",
                  "pose_yaw_std_rad", "pose_misalignment_std_rad")
    ]  # fmt: skip
    named = r"navigation\.source = .estimate.*misalignment_rad.*every ekf\.pose_\* is 0"
    with pytest.warns(sc.ScenarioWarning, match=named):
        sc.apply_overrides(sc.load("paper-2d-moving-real"), zero)
    # No preset warns (this one nor the envelope's, config/envelope.py).
    with warnings.catch_warnings():
        warnings.simplefilter("error", sc.ScenarioWarning)
        for name in sc.list_presets():
            sc.load(name)
