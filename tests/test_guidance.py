"""Guidance vector fields: properties (hypothesis), analytic references, singular points, errors."""

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from standoff_mj.guidance import (
    GuidanceLaw,
    GuidanceParams,
    corrected_command,
    heading_rate_feedforward,
    lyapunov_2d,
    lyapunov_3d,
    lyapunov_field_2d,
    lyapunov_field_3d,
    ring_field,
    speed_correction,
)

coord = st.floats(-5000, 5000, allow_nan=False)
radius = st.floats(1.0, 2000.0)
speed = st.floats(0.5, 50.0)
direction = st.sampled_from([1, -1])
# Relative tolerance: a handful of float64 operations on values up to 1e7 (r^2): ~1e-12.
RTOL = 1e-9


@settings(max_examples=300, deadline=None)
@given(x=coord, y=coord, R=radius, v=speed, d=direction)
@example(x=5e-324, y=5e-324, R=1.0, v=1.0, d=1)  # subnormal: hypot lost the x/y ratio
def test_field_2d_norm_radial_rate_and_direction(x, y, R, v, d):
    g = lyapunov_field_2d([x, y], R, v, d)
    assert np.all(np.isfinite(g))
    assert np.linalg.norm(g) == pytest.approx(v, rel=RTOL)
    r = math.hypot(x, y)
    if r > 1e-6:
        radial = (g[0] * x + g[1] * y) / r
        assert radial == pytest.approx(
            -v * (r * r - R * R) / (r * r + R * R), rel=1e-7, abs=1e-9 * v
        )
        # Tangential component: sign = direction (counter-clockwise for +1).
        tangential = (x * g[1] - y * g[0]) / r
        assert math.copysign(1, tangential) == d or abs(tangential) < 1e-9 * v
        g2 = lyapunov_field_2d([x, y], R, v, -d)
        assert g2[0] * -y + g2[1] * x == pytest.approx(-(g[0] * -y + g[1] * x), rel=1e-9, abs=1e-9)


@settings(max_examples=300, deadline=None)
@given(x=coord, y=coord, R=radius, v=speed, d=direction)
@example(x=-1.0530246459644458e-15, y=0.0, R=72.0, v=46.0, d=1)  # once used the r=0 convention
def test_lyapunov_2d_never_increases(x, y, R, v, d):
    g = lyapunov_field_2d([x, y], R, v, d)
    r2 = x * x + y * y
    # dV/dt = grad V . g = 4 (r^2 - R^2) (x, y) . g  (eq. 23: <= 0)
    dv = 4 * (r2 - R * R) * (x * g[0] + y * g[1])
    assert dv <= 1e-9 * max(1.0, abs(4 * (r2 - R * R)) * math.sqrt(r2) * v)


@settings(max_examples=300, deadline=None)
@given(x=coord, y=coord, z=st.floats(0.0, 3000.0), R=radius, H=st.floats(1.0, 1000.0),
       v=speed, k=st.floats(0.05, 5.0), d=direction)  # fmt: skip
def test_lyapunov_3d_never_increases_above_target(x, y, z, R, H, v, k, d):
    g = lyapunov_field_3d([x, y, z], R, H, v, k, d)
    assert np.all(np.isfinite(g))
    assert np.linalg.norm(g) >= v * (1 - RTOL)
    r2 = x * x + y * y
    dv = 4 * (r2 - R * R) * (x * g[0] + y * g[1]) + 4 * (z * z - H * H) * z * g[2]
    scale = 4 * v * (abs(r2 - R * R) * math.sqrt(r2) + abs(z * z - H * H) * z) + 1.0
    assert dv <= 1e-9 * scale  # ERRATA #5: negative for z_r > 0


def test_3d_vertical_sign_corrected():
    """ERRATA #4: above H the field descends, below H it climbs (the printed sign: reverse)."""
    assert lyapunov_field_3d([300.0, 0, 150.0], 300, 100, 20)[2] < 0
    assert lyapunov_field_3d([300.0, 0, 50.0], 300, 100, 20)[2] > 0
    assert lyapunov_field_3d([300.0, 0, 100.0], 300, 100, 20)[2] == 0


@settings(max_examples=300, deadline=None)
@given(x=coord, y=coord, z=coord, R=radius, v=speed,
       gamma=st.floats(0.05, 5.0) | st.floats(-5.0, -0.05))  # fmt: skip
def test_ring_field_norm_and_rotation_perpendicular(x, y, z, R, v, gamma):
    g = ring_field([x, y, z], R, v, gamma)
    assert np.all(np.isfinite(g))
    assert np.linalg.norm(g) == pytest.approx(v, rel=RTOL)
    rho = math.hypot(x, y)
    if rho > 1e-6:
        # The rotation term S = gamma R/(alpha rho) (-y, x, 0) is perpendicular to grad V_F
        # (ERRATA #2): removing it leaves a pure attraction along -grad V_F.
        grad = np.array([(rho - R) * x / rho, (rho - R) * y / rho, z])
        alpha = math.sqrt(z * z + (rho - R) ** 2 + R * R * gamma * gamma) / v
        s = gamma * R / (alpha * rho) * np.array([-y, x, 0.0])
        assert float(s @ grad) == pytest.approx(
            0.0, abs=1e-9 * (1 + np.abs(s).max() * np.abs(grad).max())
        )
        np.testing.assert_allclose(g - s, -grad / alpha, rtol=1e-7, atol=1e-9 * v)


@settings(max_examples=300, deadline=None)
@given(x=coord, y=coord, z=st.floats(0.0, 3000.0), R=radius, v=speed,
       frac=st.floats(0.0, 0.999), ang=st.floats(-math.pi, math.pi), d=direction,
       three=st.booleans())  # fmt: skip
def test_speed_correction_root(x, y, z, R, v, frac, ang, d, three):
    if three:
        g = lyapunov_field_3d([x, y, z], R, 100.0, v, 1.0, d)
        vt = frac * v * np.array([math.cos(ang) * 0.8, math.sin(ang) * 0.8, 0.6])
    else:
        g = lyapunov_field_2d([x, y], R, v, d)
        vt = frac * v * np.array([math.cos(ang), math.sin(ang)])
    a = speed_correction(g, vt, v)
    assert np.isfinite(a) and a > 0
    assert np.linalg.norm(a * g + vt) == pytest.approx(v, rel=1e-9)


def test_speed_correction_is_the_kernels_root_over_arrays():
    """fields.speed_correction (arrays) and command.speed_correction_root (the kernel's eq. 29)
    give the same bits: the same operations in the same order (numpy's sum of 2-3 terms adds
    left to right), in 2-D (gz = vtz = 0, as the kernel passes them) and 3-D, either sign of
    g.v_t."""
    from standoff_mj.guidance.command import speed_correction_root

    rng = np.random.default_rng(29)
    signs = set()
    for dim in (2, 3):
        g = rng.normal(0.0, 20.0, (400, dim))
        vt = rng.normal(0.0, 4.0, (400, dim))
        alpha = speed_correction(g, vt, 20.0)
        for gi, vi, ai in zip(g, vt, alpha, strict=True):
            gz, vz = (gi[2], vi[2]) if dim == 3 else (0.0, 0.0)
            assert speed_correction_root(gi[0], gi[1], gz, vi[0], vi[1], vz, 20.0)[0] == ai
            signs.add(bool(np.dot(gi, vi) > 0))
    assert signs == {True, False}


def test_guidance_modules_import_without_a_cycle_and_write_eq29_once():
    """fields, law and command: no import cycle (TYPE_CHECKING imports count too), no private
    name imported across them, and eq. 29's discriminant in command.py only."""
    import ast
    from pathlib import Path

    import standoff_mj.guidance as pkg

    root = Path(pkg.__file__).parent
    edges = {}
    for path in root.glob("*.py"):
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith(
                "standoff_mj.guidance."
            ):
                deps.add(node.module.rsplit(".", 1)[1])
                private = [a.name for a in node.names if a.name.startswith("_")]
                assert not private, (path.name, node.module, private)
        edges[path.stem] = deps

    def reaches(a, b, seen=()):
        return any(d == b or (d not in seen and reaches(d, b, (*seen, d))) for d in edges[a])

    assert not [m for m in edges if reaches(m, m)], edges
    writes = [p.name for p in root.glob("*.py") if "gb * gb - ga * gc" in p.read_text()]
    assert writes == ["command.py"]


def test_speed_correction_rejects_fast_target():
    g = lyapunov_field_2d([500.0, 0.0], 300, 20)
    with pytest.raises(ValueError, match=r"target speed 20 m/s.*UAV speed 20 m/s"):
        speed_correction(g, [20.0, 0.0], 20.0)
    with pytest.raises(ValueError, match="25"):
        speed_correction(g, [15.0, 20.0], 20.0)


def test_singular_points_are_finite_and_documented():
    np.testing.assert_allclose(lyapunov_field_2d([0.0, 0.0], 200, 20), [20.0, 0.0])
    g3 = lyapunov_field_3d([0.0, 0.0, 0.0], 300, 100, 20, 1.0)
    assert np.all(np.isfinite(g3)) and g3[0] == 20.0 and g3[2] > 0  # climbs from below H
    gr = ring_field([0.0, 0.0, 0.0], 100, 10, 1.0)
    assert np.linalg.norm(gr) == pytest.approx(10.0)
    a = speed_correction(lyapunov_field_2d([0.0, 0.0], 200, 20), [10.0, 0.0], 20.0)
    assert np.isfinite(a) and a > 0
    assert np.isfinite(heading_rate_feedforward(0.0, 200, 20))


def test_vectorised_shapes():
    pts = np.random.default_rng(0).uniform(-1000, 1000, (7, 5, 3))
    assert lyapunov_field_2d(pts[..., :2], 300, 20).shape == (7, 5, 2)
    assert lyapunov_field_3d(pts, 300, 100, 20).shape == (7, 5, 3)
    assert ring_field(pts, 300, 20, 0.5).shape == (7, 5, 3)
    g = lyapunov_field_2d(pts[..., :2], 300, 20)
    assert speed_correction(g, np.array([5.0, 1.0]), 20).shape == (7, 5)


@pytest.mark.parametrize(
    "call,match",
    [
        (lambda: lyapunov_field_2d([1.0, 2.0], -5, 20), "radius must be .* got -5"),
        (lambda: lyapunov_field_2d([1.0, 2.0], 100, 0.0), "speed must be .* got 0.0"),
        (lambda: lyapunov_field_2d([1.0, 2.0], 100, 20, direction=2), "direction .* got 2"),
        (lambda: lyapunov_field_3d([1.0, 2, 3], 100, -1.0, 20), "height must be .* got -1.0"),
        (
            lambda: lyapunov_field_3d([1.0, 2, 3], 100, 50, 20, kappa=0.0),
            "kappa must be .* got 0.0",
        ),
        (lambda: lyapunov_field_2d([np.nan, 2.0], 100, 20), "rel_xy must be finite"),
        (lambda: lyapunov_field_3d([1.0, np.inf, 2], 100, 50, 20), "rel_xyz must be finite"),
        (lambda: ring_field([1.0, 2, 3], 100, 20, 0.0), "gamma must be"),
        (lambda: GuidanceParams(radius=0.0), "guidance.radius .* got 0.0"),
        (lambda: GuidanceParams(kappa=-1.0), "guidance.kappa .* got -1.0"),
    ],
)
def test_bad_input_names_value(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_heading_rate_feedforward_matches_field_flow():
    """Eq. (25) equals the heading rate of the 2-D field along its own flow (ERRATA #3)."""
    R, v = 200.0, 20.0
    for r in (50.0, 150.0, 200.0, 400.0, 1000.0):
        p = np.array([r, 0.0])
        h = 1e-3
        g0 = lyapunov_field_2d(p, R, v)
        g1 = lyapunov_field_2d(p + h * g0, R, v)
        gm = lyapunov_field_2d(p - h * g0, R, v)
        rate = (math.atan2(g1[1], g1[0]) - math.atan2(gm[1], gm[0])) / (2 * h)
        # Central difference: O(h^2 v^2 / R^2) ~ 1e-8 relative.
        assert rate == pytest.approx(float(heading_rate_feedforward(r, R, v)), rel=1e-6)
    assert float(heading_rate_feedforward(R, R, v)) == pytest.approx(v / R)


def test_guidance_law_matches_vectorised_functions():
    rng = np.random.default_rng(1)
    for dim in (2, 3):
        p = GuidanceParams(radius=300, height=100, speed=20, dimension=dim, kappa=1.5, direction=-1)
        law = GuidanceLaw(p)
        for _ in range(50):
            rel = rng.uniform(-1500, 1500, 3)
            rel[2] = abs(rel[2])
            vt = rng.uniform(-7, 7, 3)
            c = law.command(*rel, *(vt if dim == 3 else (vt[0], vt[1], 0.0)))
            ref = corrected_command(rel, vt, p)
            np.testing.assert_allclose(c[:dim], ref, rtol=1e-12, atol=1e-12)


def test_guidance_law_feedforward_is_command_derivative():
    """The acceleration feed-forward equals d/dt of the command along the relative flow."""
    p = GuidanceParams(radius=300, speed=20, dimension=2)
    law = GuidanceLaw(p)
    tgt = np.array([0.0, 0.0, 0.0])
    vt = (10.0, 0.0, 0.0)
    uav = np.array([420.0, 130.0, 100.0])
    sp = law.update(uav, tgt, vt)
    dt = 1e-4
    rel_v = np.array(sp.velocity_w) - np.array(vt)
    rel_v[2] = 0.0
    c1 = np.array(law.command(*(uav - tgt + dt * rel_v), *vt))
    c0 = np.array(law.command(*(uav - tgt - dt * rel_v), *vt))
    # Forward difference over 20 ms vs a fine central one: h w / 2 ~ 0.1 % at w ~ 0.1 rad/s.
    np.testing.assert_allclose(sp.accel_ff_w[:2], ((c1 - c0) / (2 * dt))[:2], rtol=3e-3)
    # Yaw faces the target, yaw-rate = bearing rate of the line of sight.
    assert sp.yaw == pytest.approx(math.atan2(-130.0, -420.0))


def test_guidance_law_clamps_fast_target_estimate():
    law = GuidanceLaw(GuidanceParams(speed=20))
    sp = law.update((500.0, 0.0, 100.0), (0.0, 0.0, 0.0), (30.0, 0.0, 0.0))  # noisy estimate
    assert all(math.isfinite(c) for c in sp.velocity_w)
    assert math.hypot(*sp.velocity_w[:2]) == pytest.approx(20.0)


def test_lyapunov_functions():
    assert lyapunov_2d([300.0, 0.0], 300) == 0
    assert lyapunov_3d([0.0, 300.0, 100.0], 300, 100) == 0
    assert lyapunov_3d([0.0, 0.0, 0.0], 300, 100) == pytest.approx(300**4 + 100**4)
