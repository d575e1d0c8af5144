"""Traffic as scenario data (``[[traffic]]``, issue #26): bad keys named, a car of a given
colour seen where it is, a moving car where its motion says, no-traffic worlds unchanged,
and the audit's variants (six parked look-alikes, a convoy follower, an overtaking car)
built from scenario data, flown on the rendered camera and seen by the scoring."""

from __future__ import annotations

import colorsys
import math

import mujoco
import numpy as np
import pytest

from standoff_mj.app import cli
from standoff_mj.config import scenario as sc
from standoff_mj.sensing.camera import CameraIntrinsics
from standoff_mj.sim.track_metrics import accepted_look_alikes
from standoff_mj.world.physics import Simulation, models_dir
from standoff_mj.world.scenes import (
    distractors,
    load_world,
    look_alikes,
    scenario_look_alikes,
    scenario_world,
)
from standoff_mj.world.traffic import CarSpec, target_shape

BLUE = (0.1, 0.3, 0.9)


@pytest.fixture
def with_traffic(scenario):
    """``with_traffic(toml, preset="occluded-street", **over) -> Scenario``: the preset with
    ``toml``'s ``[[traffic]]`` tables for its ``traffic = []``, then ``key=value`` overrides."""

    def make(toml: str, preset: str = "occluded-street", **over) -> sc.Scenario:
        s = sc.parse_toml(sc.to_toml(scenario(preset)).replace("traffic = []\n", "") + toml)
        return sc.apply_overrides(s, [f"{k}={v}" for k, v in over.items()])

    return make


BAD = [
    ('[{motion = "parked"}, {velocity = [1.0, 0.0, 0.0]}]', "traffic.1.velocity"),
    ('[{motion = "flying"}]', "traffic.0.motion"),
    ("[{paint = [1.2, 0.0, 0.0]}]", "traffic.0.paint"),
    ("[{glass = [0.1, 0.1]}]", "traffic.0.glass"),
    ("[{size = [4.0, 0.0, 1.5]}]", "traffic.0.size"),
    ("[{colour = [1.0, 0.0, 0.0]}]", "traffic.0.colour"),
    ('[{motion = "constant_velocity"}]', "traffic.0.velocity"),
    ('[{motion = "constant_velocity", velocity = [4.0, 0.0, 1.0]}]', "traffic.0.velocity"),
    ('[{motion = "stop_and_go", velocity = [8.0, 0.0, 0.0], go_duration = 5.0}]',
     "traffic.0.go_duration"),
    ('[{motion = "stop_and_turn", velocity = [8.0, 0.0, 0.0], stop_distance = 2.0}]',
     "traffic.0.stop_distance"),
    ('[{motion = "constant_velocity", velocity = [4.0, 0.0, 0.0], yaw = 1.0}]', "traffic.0.yaw"),
    ('[{lane = "left"}]', "traffic.0.lane"),
]  # fmt: skip


@pytest.mark.parametrize(("value", "key"), BAD, ids=[k for _, k in BAD])
def test_bad_traffic_keys_are_named(value, key):
    with pytest.raises(sc.ScenarioError) as e:
        sc.apply_overrides(sc.load("occluded-street"), [f"traffic={value}"])
    assert str(e.value).startswith(f"{key}:"), str(e.value)


def test_bad_traffic_exits_2_naming_the_key(tmp_path, capsys):
    out = tmp_path / "out"
    bad = 'traffic=[{motion = "parked"}, {}, {motion = "parked", velocity = [1.0, 0.0, 0.0]}]'
    assert cli.main(["run", "occluded-street", "--set", bad, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "traffic.2.velocity:" in err and "Traceback" not in err
    assert not out.exists()
    # traffic needs the MuJoCo world: the kinematic model has none
    with pytest.raises(sc.ScenarioError, match=r"^traffic:"):
        sc.apply_overrides(sc.load("paper-2d-moving"), ['model="kinematic"', "traffic=[{}]"])


def test_traffic_round_trips_through_toml_and_set(with_traffic):
    s = with_traffic(
        '\n[[traffic]]\nmotion = "stop_and_go"\nposition = [0.0, 3.0, 0.0]\n'
        "velocity = [4.0, 0.0, 0.0]\nlane = -6.0\npaint = [0.1, 0.3, 0.9]\n"
    )
    assert sc.parse_toml(sc.to_toml(s)) == s
    s2 = sc.apply_overrides(s, ["traffic.0.stop_duration=3.0", "world.scene_cars=false"])
    assert s2.traffic[0].stop_duration == 3.0 and not s2.world.scene_cars


def _look_at(cam, point):
    """R_wc (row-major 9) of a camera at ``cam`` looking at ``point``: x right, y up, z back."""
    f = np.subtract(point, cam)
    f /= np.linalg.norm(f)
    x = np.cross(f, (0.0, 0.0, 1.0))
    x /= np.linalg.norm(x)
    y = np.cross(x, f)
    return np.column_stack([x, y, -f]).ravel()


def test_a_parked_car_of_a_given_colour_is_rendered_at_its_projected_pixel_in_that_colour():
    rendered = pytest.importorskip("standoff_mj.sensing.rendered")
    # A blue van, longer and taller than the target, parked at 40 deg in the open.
    car = CarSpec(position=(60.0, 25.0, 0.0), yaw=0.7, paint=BLUE, size=(5.5, 2.0, 2.2))
    m = load_world("default", traffic=(car,))
    assert target_shape(m, "traffic0") == pytest.approx((5.5, 2.0, 2.2), abs=1e-9)
    sim = Simulation(m, movers=look_alikes("default", (car,)))
    sim.reset()
    sim.set_target((0.0, 0.0, 0.0), 0.0)
    mujoco.mj_forward(m, sim.data)
    intr = CameraIntrinsics.from_model(m)
    paint_geom = m.body("traffic0").geomadr[0]  # the painted body box (the target's first)
    d = sim.data
    centre = d.geom_xpos[paint_geom]
    # Seen from behind-left and above; the point: the middle of the box's rear face (the
    # cabin on top hides the box's centre), 2 % inside the face.
    rear = centre + d.geom_xmat[paint_geom].reshape(3, 3) @ (-0.98 * m.geom_size[paint_geom][0],
                                                            0.0, 0.0)  # fmt: skip
    cam = (centre[0] - 30.0, centre[1] - 40.0, 35.0)
    R = _look_at(cam, centre)
    fr = rendered.FrameRenderer(m, sim.data, intr.width_px, intr.height_px)
    try:
        img = fr.render(cam, R)
        seg = fr.segmentation(cam, R)
    finally:
        fr.close()
    u, v, _ = intr.project(tuple(rear), cam, tuple(R))
    mask = (seg[..., 0] == paint_geom) & (seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM))
    assert mask.sum() > 2000  # 61 m away on the 2283 px focal length: ~6300 px
    # The picture shows the box where its rear face projects.
    assert mask[int(v), int(u)]
    # The pixel at the projection is the car's paint, lit: the hue of the paint (lighting
    # scales brightness, the white specular desaturates a little): 10 deg, saturation > 0.5.
    px = img[int(v), int(u)] / 255.0
    h, s_, _ = colorsys.rgb_to_hsv(*px)
    h0 = colorsys.rgb_to_hsv(*BLUE)[0]
    assert abs((h - h0 + 0.5) % 1.0 - 0.5) * 360.0 < 10.0 and s_ > 0.5, (px, h * 360)
    med = np.median(img[mask] / 255.0, axis=0)
    assert abs((colorsys.rgb_to_hsv(*med)[0] - h0 + 0.5) % 1.0 - 0.5) * 360.0 < 10.0
    # ... and not there without the car (the ground's green): the test can fail.
    m0 = load_world("default")
    d0 = mujoco.MjData(m0)
    mujoco.mj_forward(m0, d0)
    fr0 = rendered.FrameRenderer(m0, d0, intr.width_px, intr.height_px)
    try:
        px0 = fr0.render(cam, R)[int(v), int(u)] / 255.0
    finally:
        fr0.close()
    assert abs((colorsys.rgb_to_hsv(*px0)[0] - h0 + 0.5) % 1.0 - 0.5) * 360.0 > 60.0


def test_a_moving_car_is_where_its_motion_says_in_a_built_run(with_traffic):
    from standoff_mj.sim.build import build_rollout

    # stop_and_go along the target's start and heading, one lane to the right (lane -6:
    # the oncoming lane, y = -3), cruise 4 m/s, 1 m/s^2 ramps, 30 s cycles.
    s = with_traffic(
        '\n[[traffic]]\nmotion = "stop_and_go"\nposition = [0.0, 3.0, 0.0]\n'
        "velocity = [4.0, 0.0, 0.0]\nlane = -6.0\n",
        duration=6.0,
    )
    ro = build_rollout(s)
    ro.start()
    ro.advance(round(5.3 / ro.sim.dt))
    t = float(ro.sim.data.time)
    assert t == pytest.approx(5.3, abs=1e-9)
    mid = ro.sim.model.body("traffic0").mocapid[0]
    # Closed form: 4 s ramp (8 m), then 4 m/s: s(t) = 8 + 4 (t - 4). The mocap body was
    # moved at the last control tick (the target's rate), so compare against that time.
    pos = ro.sim.data.mocap_pos[mid]
    t_set = 8.0 + 4.0 * (t - 4.0) - pos[0]  # distance it lags the closed form at t [m]
    assert 0.0 <= t_set <= 4.0 * 0.02 + 1e-9  # at most one 50 Hz tick behind
    np.testing.assert_allclose(pos[1:], (-3.0, 0.0), atol=1e-12)
    np.testing.assert_allclose(ro.sim.data.mocap_quat[mid], (1.0, 0.0, 0.0, 0.0), atol=1e-12)
    # The shipped look-alikes are still there, and scoring sees all four.
    assert set(scenario_look_alikes(s)) == {"distractor0", "distractor1", "distractor2",
                                            "traffic0"}  # fmt: skip


def test_without_traffic_the_world_is_the_shipped_file(scenario):
    s = scenario("occluded-street")
    m, m0 = scenario_world(s), mujoco.MjModel.from_xml_path(str(models_dir() / "street.xml"))
    for name in ("body_pos", "body_quat", "geom_size", "geom_rgba", "mat_rgba", "key_mpos"):
        assert np.array_equal(getattr(m, name), getattr(m0, name)), name
    assert scenario_look_alikes(s).keys() == distractors("street").keys()
    from standoff_mj.sim.result import run_meta

    assert "traffic" not in run_meta(s, log_hz=25.0, physics_dt=0.001, model="6dof")
    # scene_cars = false: the shipped look-alikes are gone from the world and the scoring.
    s2 = scenario("occluded-street", "world.scene_cars=false")
    m2 = scenario_world(s2)
    body = mujoco.mjtObj.mjOBJ_BODY
    assert all(mujoco.mj_name2id(m2, body, n) < 0 for n in distractors("street"))
    assert scenario_look_alikes(s2) == {}


def test_a_car_never_in_view_changes_no_log_array(short_run):
    """The short bit-identity check: a world that gains a car 3 km away (built through
    MjSpec, one more mocap body, ray-tested every frame by the model detector) flies the
    same run bit for bit as the shipped one."""
    base = short_run("lost-and-found", duration=3.0)
    far = short_run(
        "lost-and-found", "traffic=[{position = [-3000.0, -3000.0, 0.0]}]", duration=3.0
    )
    a, b = base.log.__dict__["arrays"], far.log.__dict__["arrays"]
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f"), k
    assert len(a["detections"]) > 0  # the run did detect (the arrays are not all empty)


# The audit's variants, as scenario data (docs/vision.md, Traffic).
SIX_PARKED = "".join(
    f'\n[[traffic]]\nposition = [{x:.1f}, {y:.1f}, 0.0]\nyaw = 0.0\n'
    for x, y in ((40.0, 5.5), (95.0, -5.5), (150.0, 5.5), (205.0, -5.5), (260.0, 5.5),
                 (330.0, -5.5))
)  # fmt: skip
CONVOY = '\n[[traffic]]\nmotion = "constant_velocity"\nposition = [-15.0, 3.0, 0.0]\nvelocity = [4.0, 0.0, 0.0]\n'  # noqa: E501
OVERTAKE = (
    '\n[[traffic]]\nmotion = "constant_velocity"\nposition = [-40.0, 0.0, 0.0]\n'
    "velocity = [14.0, 0.0, 0.0]\nlane = 3.5\n"
)  # 40 m behind paper-2d-moving's 10 m/s target, 4 m/s faster, one lane left: level at 10 s

VARIANTS = {
    "six-parked": ("occluded-street", SIX_PARKED, 6),
    "convoy": ("occluded-street", CONVOY, 1),
    "overtake": ("paper-2d-moving", OVERTAKE, 1),
}


@pytest.mark.parametrize("name", VARIANTS)
def test_audit_variants_build_fly_rendered_and_are_scored(with_traffic, name):
    import standoff_mj

    preset, toml, n = VARIANTS[name]
    s = sc.apply_overrides(
        with_traffic(toml, preset), ["duration=2.0", 'camera.detector="rendered"']
    )
    assert len(s.traffic) == n
    r = standoff_mj.run(s)
    assert r.status != "error" and np.isfinite(r.log.uav_pos).all()
    cars = scenario_look_alikes(s)
    new = [f"traffic{i}" for i in range(n)]
    assert set(new) <= set(cars)
    assert r.log.meta["traffic"]  # a video of the log replays them
    # Scoring sees them: an accepted detection on each car counts as a look-alike's.
    target = s.target.build(None, s.duration)
    for k in new:
        t = 1.0
        g = np.asarray(cars[k].state(t).position_w, float)
        log = type("L", (), {"detections": np.array([[t, 0, 0, 0, 1.0, 0]]),
                             "det_ground": g[None, :]})  # fmt: skip
        assert accepted_look_alikes(log, target, cars.values(), math.inf)[0] == 1, k
        shipped = distractors(s.world.scene).values()
        if k != "traffic0" or name != "convoy":
            continue
        # (the old scoring, the shipped cars only, calls the convoy follower the target:
        # 15 m behind it, no shipped car nearer)
        assert accepted_look_alikes(log, target, shipped, math.inf)[0] == 0


TERRACOTTA = (0.78, 0.36, 0.22)  # the audit's repaint: brick of the target's hue family


def test_building_colors_paint_every_building_in_turn_and_round_trip(scenario):
    paint = f"world.building_colors=[{list(TERRACOTTA)}, [0.2, 0.2, 0.2]]"
    s = sc.apply_overrides(scenario("occluded-street"), [paint])
    assert sc.parse_toml(sc.to_toml(s)) == s
    m = scenario_world(s)
    m0 = scenario_world(scenario("occluded-street"))
    # The 30 boxes above a car's roof (24 buildings, the carport's roof, wall and posts)
    # alternate between the two colours; nothing else changes colour.
    painted = [g for g in range(m.ngeom) if m.geom_bodyid[g] == 0
               and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX
               and m.geom_pos[g, 2] + m.geom_size[g, 2] > 3.0]  # fmt: skip
    assert len(painted) == 30
    for k, g in enumerate(painted):
        want = TERRACOTTA if k % 2 == 0 else (0.2, 0.2, 0.2)
        np.testing.assert_allclose(m.mat_rgba[m.geom_matid[g], :3], want, rtol=1e-6)
    others = [g for g in range(m.ngeom) if g not in painted]
    for g in others:
        np.testing.assert_array_equal(m.geom_rgba[g], m0.geom_rgba[g])
    with pytest.raises(sc.ScenarioError, match=r"^world\.building_colors\.1:"):
        sc.apply_overrides(s, ["world.building_colors=[[0.5, 0.5, 0.5], [1.5, 0.0, 0.0]]"])
