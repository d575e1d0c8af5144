"""The street's buildings drawn from a seed (``[world.street]``): a scene generator, so a
sweep varies the geometry the camera looks through, not only the noise (issue #26).

The shipped street (``models/street_scenery.xml``) has one fixed layout: 40 m blocks with
25 m gaps, 16-24 m tall, 18 m deep, their fronts 9 m from the centreline, the south side
offset by half a period. With ``world.street.seed >= 0`` those 24 buildings (``bn*``,
``bs*``) are replaced by blocks drawn along each side of the street from
``numpy.random.default_rng(seed)``: each block's length, the gap before it, its height, depth
and setback uniform in their ranges, from ``x_range_m[0]`` until the next block would pass
``x_range_m[1]``; brick or concrete at random. The road, the carport and the cars stay. Every
block is a world-body box of the scene's ``building`` class (no contacts: the flight physics
is the same), so the line-of-sight test (``mj_ray``), the rendered camera, the street score
(:func:`standoff_mj.world.scenes.building_footprints`) and the videos see it as they see the
shipped ones.

Frame: world ENU, the street along +x with its centreline at y = 0 and its asphalt 6 m
either side (a block's front may not stand on it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from standoff_mj.params import key

__all__ = ["Building", "StreetLayout", "StreetLayoutError", "ROAD_HALF_WIDTH_M", "SHIPPED_PREFIXES",
           "build_street", "draw_buildings"]  # fmt: skip

ROAD_HALF_WIDTH_M = 6.0  # the street's asphalt: 12 m wide (models/street_scenery.xml)
SHIPPED_PREFIXES = ("bn", "bs")  # the shipped buildings' names: north and south side


class StreetLayoutError(ValueError):
    """A bad ``[world.street]`` key: ``key`` names it, ``msg`` says why (the scenario loader
    reports ``world.street.<key>: <msg>``)."""

    def __init__(self, key: str, msg: str) -> None:
        super().__init__(f"StreetLayout.{key} {msg}")
        self.key, self.msg = key, msg


def _finite(c) -> bool:
    return isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c)


def _range(name: str, v, low: float, what: str) -> None:
    ok = len(v) == 2 and all(_finite(c) for c in v)
    if not ok or not (low <= v[0] <= v[1]):
        raise StreetLayoutError(name, f"must be [min, max] with {what} <= min <= max, got "
                                    f"{list(v)!r}")  # fmt: skip


@dataclass(frozen=True)
class StreetLayout:
    """How the street's buildings are drawn (``[world.street]``; ranges are [min, max])."""

    seed: int = field(
        default=-1,
        metadata=key("", "draw the street's buildings from this seed (-1: the shipped ones)"),
    )
    x_range_m: tuple[float, float] = field(
        default=(0.0, 800.0),
        metadata=key("m, world x", "where the blocks stand along the street [start, end]"),
    )
    length_m: tuple[float, float] = field(
        default=(20.0, 70.0), metadata=key("m", "a block's length along the street")
    )
    gap_m: tuple[float, float] = field(
        default=(5.0, 40.0), metadata=key("m", "the gap before each block")
    )
    height_m: tuple[float, float] = field(
        default=(8.0, 30.0), metadata=key("m", "a block's height above the ground")
    )
    depth_m: tuple[float, float] = field(
        default=(10.0, 24.0), metadata=key("m", "a block's depth across the street")
    )
    setback_m: tuple[float, float] = field(
        default=(8.0, 14.0),
        metadata=key("m", "a block's front from the centreline (the asphalt ends at 6 m)"),
    )

    def __post_init__(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < -1:
            raise StreetLayoutError("seed", "must be an integer >= 0 (or -1: the shipped "
                                          f"buildings), got {self.seed!r}")  # fmt: skip
        x = self.x_range_m
        if not (len(x) == 2 and all(_finite(c) for c in x) and x[1] > x[0]):
            raise StreetLayoutError("x_range_m", f"must be [start, end] with end > start, got "
                                               f"{list(x)!r}")  # fmt: skip
        _range("length_m", self.length_m, 1.0, "1 m")
        _range("gap_m", self.gap_m, 0.0, "0 m")
        # Taller than a car's roof, or it hides nothing and the street score does not count
        # it as a building (scenes.OCCLUDER_TOP_M).
        _range("height_m", self.height_m, 3.5, "3.5 m")
        _range("depth_m", self.depth_m, 1.0, "1 m")
        _range("setback_m", self.setback_m, ROAD_HALF_WIDTH_M,
               f"the road's half width {ROAD_HALF_WIDTH_M:g} m")  # fmt: skip

    @property
    def active(self) -> bool:
        """Whether the street's buildings are drawn (seed >= 0) instead of shipped."""
        return self.seed >= 0


@dataclass(frozen=True)
class Building:
    """One drawn building: a box from ``x_min`` to ``x_max`` [m, world x] on the north
    (``side`` +1) or south (-1) of the street, its front ``setback`` [m] from the centreline,
    ``depth`` [m] deep and ``height`` [m] tall; ``brick``: its material (else concrete)."""

    name: str
    x_min: float
    x_max: float
    side: int
    setback: float
    depth: float
    height: float
    brick: bool

    def box(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """(centre, half sizes) of the box [m, world ENU]."""
        y = self.side * (self.setback + 0.5 * self.depth)
        cx = 0.5 * (self.x_min + self.x_max)
        half = (0.5 * (self.x_max - self.x_min), 0.5 * self.depth, 0.5 * self.height)
        return (cx, y, half[2]), half


def draw_buildings(spec: StreetLayout, rng: np.random.Generator) -> list[Building]:
    """The blocks of both sides of the street, drawn from ``rng`` (north side first; per
    block: gap, length, height, depth, setback, material, in that order)."""
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"draw_buildings: rng must be a numpy.random.Generator, got {rng!r}")
    out = []
    for side, prefix in ((1, "blk_n"), (-1, "blk_s")):
        x = float(spec.x_range_m[0])
        k = 0
        while True:
            gap = float(rng.uniform(*spec.gap_m))
            length = float(rng.uniform(*spec.length_m))
            height = float(rng.uniform(*spec.height_m))
            depth = float(rng.uniform(*spec.depth_m))
            setback = float(rng.uniform(*spec.setback_m))
            brick = bool(rng.random() < 0.5)
            x0 = x + gap if k else x + gap * float(rng.random())  # the first: a part gap
            if x0 + length > spec.x_range_m[1]:
                break
            out.append(Building(f"{prefix}{k:02d}", x0, x0 + length, side, setback, depth, height,
                             brick))  # fmt: skip
            x = x0 + length
            k += 1
    return out


def build_street(mjspec, spec: StreetLayout) -> list[Building]:
    """Replace the shipped buildings of a street ``mujoco.MjSpec`` by the blocks of
    ``spec`` (its own generator, ``default_rng(spec.seed)``); returns them. ValueError if
    the spec holds no shipped building to replace (not the street scene)."""
    import mujoco

    shipped = [g for g in mjspec.worldbody.geoms
               if g.name[:2] in SHIPPED_PREFIXES and g.name[2:].isdigit()]  # fmt: skip
    if not shipped:
        raise ValueError("world.street: the scene has no street buildings to replace "
                         "(world.scene must be 'street')")  # fmt: skip
    for g in shipped:
        mjspec.delete(g)
    cls = mjspec.find_default("building")
    blocks = draw_buildings(spec, np.random.default_rng(spec.seed))
    for b in blocks:
        pos, half = b.box()
        mjspec.worldbody.add_geom(cls, name=b.name, type=mujoco.mjtGeom.mjGEOM_BOX,
                                  pos=list(pos), size=list(half),
                                  material="brick" if b.brick else "concrete")  # fmt: skip
    return blocks
