"""The street's buildings drawn from a seed (``[world.street]``, issue #26's scene generator):
the same seed the same street, within its ranges and off the road; the world holds the drawn
blocks in place of the shipped ones, they hide the car (``mj_ray``), the street score and the
videos see them; bad keys are named and exit 2 with nothing written."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from standoff_mj.app import cli
from standoff_mj.config import scenario as sc
from standoff_mj.world.scenes import building_footprints, load_world, scenario_world
from standoff_mj.world.street_layout import ROAD_HALF_WIDTH_M, StreetLayout, draw_buildings


def _names(model) -> list[str]:
    return [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in
            range(model.ngeom)]  # fmt: skip


@pytest.mark.parametrize("seed", [0, 1, 7])
def test_blocks_are_drawn_within_their_ranges_off_the_road_and_reproducibly(seed):
    spec = StreetLayout(seed=seed)
    a = draw_buildings(spec, np.random.default_rng(seed))
    assert a == draw_buildings(spec, np.random.default_rng(seed))  # same seed, same street
    assert a != draw_buildings(spec, np.random.default_rng(seed + 100))
    for side in (1, -1):
        row = sorted((b for b in a if b.side == side), key=lambda b: b.x_min)
        # 800 m of street, blocks 20-70 m long with 5-40 m gaps: at least 800 / 110 per side
        assert len(row) >= 7
        for b in row:
            assert spec.x_range_m[0] <= b.x_min < b.x_max <= spec.x_range_m[1]
            assert spec.length_m[0] <= b.x_max - b.x_min <= spec.length_m[1]
            assert spec.height_m[0] <= b.height <= spec.height_m[1]
            assert spec.depth_m[0] <= b.depth <= spec.depth_m[1]
            assert spec.setback_m[0] <= b.setback <= spec.setback_m[1]
            assert b.setback > ROAD_HALF_WIDTH_M
        for u, v in zip(row, row[1:], strict=False):  # no overlap, gaps as drawn
            assert spec.gap_m[0] - 1e-9 <= v.x_min - u.x_max <= spec.gap_m[1] + 1e-9


def test_the_world_holds_the_drawn_blocks_and_they_hide_the_car():
    """Seed 3: the shipped bn*/bs* are gone, each drawn block is a box where it was drawn,
    the street score's footprints are the blocks (and the carport), and a ray from across
    the street through a block's face is stopped by it."""
    spec = StreetLayout(seed=3)
    blocks = draw_buildings(spec, np.random.default_rng(3))
    m = load_world("street", street=spec)
    names = _names(m)
    assert not any(n[:2] in ("bn", "bs") and n[2:].isdigit() for n in names)
    shipped = building_footprints(load_world("street"))
    fp = building_footprints(m)
    carport = len([n for n in names if n.startswith("carport")])
    assert len(fp) == len(blocks) + carport and len(shipped) == 24 + carport
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    for b in blocks:
        g = names.index(b.name)
        (cx, cy, cz), half = b.box()
        np.testing.assert_allclose(m.geom_pos[g], (cx, cy, cz))
        np.testing.assert_allclose(m.geom_size[g], half)
        assert m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0  # no flight physics
        # From the centreline, 1 m up, towards a car behind the block's middle: the first
        # geom hit is the block (the carport's wall stands between at x = 300-330).
        if 299.0 < cx < 331.0:
            continue
        start = np.array([cx, 0.0, 1.0])
        car = np.array([cx, b.side * (b.setback + b.depth + 2.0), 1.0])
        gid = np.array([-1], dtype=np.int32)
        dist = mujoco.mj_ray(m, d, start, car - start, None, 1, -1, gid)
        assert gid[0] == g and dist < 1.0  # dist: in units of the ray's length


def test_a_scenario_flies_in_the_drawn_street_and_its_video_rebuilds_it():
    s = sc.apply_overrides(sc.load("occluded-street"), ["world.street.seed=5", "duration=1"])
    from standoff_mj import run
    from standoff_mj.viz.render.views import LogRenderer

    r = run(s)
    assert r.log.t[-1] >= 0.95  # it flew its whole second (the log at 25 Hz)
    model = scenario_world(s)
    lr = LogRenderer(r.log)
    # The replay's world is the flown one (the ground aside: the video extends it).
    assert lr.model.ngeom == model.ngeom
    np.testing.assert_array_equal(lr.model.geom_pos, model.geom_pos)
    np.testing.assert_array_equal(lr.model.geom_size[1:], model.geom_size[1:])


BAD = [
    ("world.street.seed=-2", "world.street.seed"),
    ("world.street.seed=1.5", "world.street.seed"),
    ("world.street.gap_m=[5, 1]", "world.street.gap_m"),
    ("world.street.setback_m=[3, 10]", "world.street.setback_m"),
    ("world.street.height_m=[2, 10]", "world.street.height_m"),
    ("world.street.x_range_m=[10, 5]", "world.street.x_range_m"),
    ("world.street.length_m=[10]", "world.street.length_m"),
    ("world.street.nope=1", "world.street.nope"),
]


@pytest.mark.parametrize(("override", "key"), BAD, ids=[k for _, k in BAD])
def test_bad_block_keys_are_named(override, key):
    with pytest.raises(sc.ScenarioError) as e:
        sc.apply_overrides(sc.load("occluded-street"), [override])
    assert str(e.value).startswith(f"{key}:"), str(e.value)


def test_blocks_need_the_street_and_a_bad_key_exits_2_with_nothing_written(tmp_path, capsys):
    with pytest.raises(sc.ScenarioError, match=r"^world.street.seed: .*'street'"):
        sc.apply_overrides(sc.load("paper-2d-moving"), ["world.street.seed=1"])
    out = tmp_path / "out"
    assert cli.main(["run", "occluded-street", "--set", "world.street.gap_m=[9, 2]",
                     "--out", str(out)]) == 2  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert "world.street.gap_m:" in err and "[9.0, 2.0]" in err and "Traceback" not in err
    assert not out.exists()


def test_the_shipped_street_is_unchanged_without_a_seed():
    """seed -1 (the default): the file's world, compiled as before (the same geoms)."""
    a, b = load_world("street"), load_world("street", street=StreetLayout())
    assert _names(a) == _names(b)
    np.testing.assert_array_equal(a.geom_size, b.geom_size)
    assert math.isclose(float(building_footprints(a)[:, 3].max()), 27.0)  # bn*: 9 + 18 m deep
