"""Blade-element + momentum thrust ratio of a fixed-pitch rotor (uniform inflow, Glauert).

Pure Python (``math`` only, no MuJoCo): :mod:`standoff_mj.world.rotors` uses it, and
``benchmarks/rotorpy_crosscheck.py`` loads this file by path into RotorPy's interpreter so
that both simulators can fly the same thrust model. docs/rotors-and-air.md derives it.
"""

from __future__ import annotations

import math

__all__ = ["thrust_ratio"]


def _inflow(s: float, th: float, mu: float, lc: float, li: float) -> tuple[float, float]:
    """Glauert's uniform induced inflow: solve ``2 li sqrt(mu^2 + (lc + li)^2) = C_T`` with
    ``C_T = s (th (1/3 + mu^2/2) - (lc + li)/2)`` for ``li`` by Newton from ``li``.
    Returns ``(li, C_T)`` (C_T >= 0; ``li`` = 0 when the rotor gives no thrust)."""
    a0 = s * th * (1.0 / 3.0 + 0.5 * mu * mu)
    hs = 0.5 * s
    if a0 - hs * lc <= 0.0:  # the inflow alone takes the blades to zero lift
        return 0.0, 0.0
    if li <= 0.0:
        li = math.sqrt(0.5 * a0)
    for _ in range(30):
        lam = lc + li
        sq = math.sqrt(mu * mu + lam * lam)
        h = 2.0 * li * sq - a0 + hs * lam
        step = h / (2.0 * sq + 2.0 * li * lam / sq + hs)
        li -= step
        if li <= 0.0:
            li = 1e-9
        if abs(step) < 1e-13:
            break
    return li, a0 - hs * (lc + li)


def thrust_ratio(
    s: float, theta: float, ct0: float, mu: float, lc: float, li: float = 0.0
) -> tuple[float, float, float, float, float]:
    """Blade-element + momentum thrust of a fixed-pitch rotor over its static thrust at the
    same speed (uniform inflow; Glauert's induced velocity in forward flight).

    s = sigma a / 2 [-]; theta: the blade pitch at 0.75 R [rad]; ct0: the static thrust
    coefficient ``T / (rho pi R^4 omega^2)`` (``theta`` = 3 (ct0 / s + sqrt(ct0 / 2) / 2));
    mu: in-plane airspeed over the tip speed, lc: axial airspeed (along the rotor axis,
    positive climbing: air entering from above) over the tip speed; li: a start value of
    the induced inflow (0: hover's). Returns ``(f, f_mu, f_lc, li, ct)``: the ratio, its
    partial derivatives in mu and lc, the induced inflow and C_T. ``f = 1`` at mu = lc = 0.
    """
    li, ct = _inflow(s, theta, mu, lc, li)
    if ct <= 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0
    lam = lc + li
    sq = math.sqrt(mu * mu + lam * lam)
    hs = 0.5 * s
    # Implicit derivatives of h(li; mu, lc) = 2 li sq - s th (1/3 + mu^2/2) + hs lam = 0.
    h_li = 2.0 * sq + 2.0 * li * lam / sq + hs
    h_lc = 2.0 * li * lam / sq + hs
    h_mu = 2.0 * li * mu / sq - s * theta * mu
    dli_lc, dli_mu = -h_lc / h_li, -h_mu / h_li
    c_lc = -hs * (1.0 + dli_lc)
    c_mu = s * theta * mu - hs * dli_mu
    return ct / ct0, c_mu / ct0, c_lc / ct0, li, ct
