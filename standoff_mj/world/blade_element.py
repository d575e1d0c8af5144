"""Blade-element + momentum thrust ratio of a fixed-pitch rotor (uniform inflow, Glauert).

Pure Python (``math`` only, no MuJoCo): :mod:`standoff_mj.world.rotors` uses it, and
``benchmarks/rotorpy_crosscheck.py`` loads this file by path into RotorPy's interpreter so
that both simulators can fly the same thrust model. docs/rotors-and-air.md derives it.
"""

from __future__ import annotations

import math

__all__ = ["inflow", "thrust_ratio"]


def inflow(a0: float, hs: float, mu2: float, lc: float, li: float) -> tuple[float, float]:
    """Glauert's uniform induced inflow: solve ``2 li sqrt(mu^2 + (lc + li)^2) = C_T`` with
    ``C_T = a0 - hs (lc + li)`` for ``li`` by Newton from ``li`` (<= 0: hover's start).
    ``a0 = s th (1/3 + mu^2/2)``, ``hs = s / 2``, ``mu2 = mu^2``. Returns ``(li, C_T)``
    (``(0, 0)`` when the inflow alone takes the blades to zero lift; ``C_T <= 0`` means no
    thrust). The one solve of the model: ``rotor_kernel`` compiles it into its kernel.
    """
    if a0 - hs * lc <= 0.0:
        return 0.0, 0.0
    if li <= 0.0:
        li = math.sqrt(0.5 * a0)
    # Stopping under 1e-13 leaves li (0.024-0.086 in paper-2d-moving-turbulent) at its
    # rounding, whatever the start. The rotor kernel's own copy stopped at 1e-6 (up to
    # 3.6e-12 off, and dependent on the warm start); this rule costs it 3.1 steps an interval
    # instead of 2.0, ~25 ns compiled (measured on that run's 15000 intervals, issue #23).
    for _ in range(30):
        lam = lc + li
        sq = math.sqrt(mu2 + lam * lam)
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
    li, ct = inflow(s * theta * (1.0 / 3.0 + 0.5 * mu * mu), 0.5 * s, mu * mu, lc, li)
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
