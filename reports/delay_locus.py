"""The exact root locus of the PI loop with its delay: 1 + k1 L(s) e^(-s tau) = 0.

With K G = k1 k0 a (s + z)/(z s (s + a)) and the loop's delay tau (the plant's dead
time and the implementation delay), the closed-loop poles are the roots of the
quasi-polynomial

    q(s) = z s (s + a) + k1 k0 a (s + z) e^(-s tau),

which has infinitely many roots; the locus shows those in a box around the origin.
They are found without Padé, by the one search of :mod:`motorloop.verify.quasi_roots`
(Newton's method on q from a grid of starts and the delay-free roots), for every gain.
The gain where the rightmost root reaches the imaginary axis is then solved to machine precision by
the secant method on Re s(k1), s(k1) followed by Newton: it is the loop's gain margin
times the design's k1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from motorloop.verify.quasi_roots import loop_roots, newton
from motorloop.verify.rational import RationalLoop

__all__ = ["DelayLocus", "delay_locus", "quasi_roots", "crossing_gain"]


@dataclass(frozen=True, slots=True, eq=False)
class DelayLocus:
    """The roots of 1 + K G e^(-s tau) = 0 in a box, gain by gain."""

    k1: np.ndarray
    """The gain of each root, V/rad, shape (m,) (a gain repeats once per root)."""
    poles: np.ndarray
    """The roots, rad/s, complex, shape (m,)."""
    reach_rad_s: float
    """The box: -reach <= Re s <= reach/5 and |Im s| <= reach, rad/s."""
    crossing_k1: float
    """The smallest gain whose rightmost root is on the imaginary axis (nan: none)."""
    crossing_omega_rad_s: float
    """|Im s| of that root, rad/s (nan: none)."""


def _loop(k1: float, k0: float, a: float, z: float, tau: float) -> RationalLoop:
    """Return L = k1 k0 a (s + z)/(z s (s + a)) e^(-s tau): q is z times its D + N e^(-s tau)."""
    return RationalLoop((k1 * k0 * a / z, k1 * k0 * a), (1.0, a, 0.0), tau)


def quasi_roots(
    k1: float, k0: float, a: float, z: float, tau: float, reach_rad_s: float
) -> np.ndarray:
    """Return the distinct roots of q in the box (both halves), sorted by real part.

    The search is :func:`motorloop.verify.quasi_roots.loop_roots`'s (the studio's too).
    """
    roots = loop_roots(_loop(k1, k0, a, z, tau), 1.0, reach_rad_s)
    return roots[np.argsort(roots.real, kind="stable")]


def _rightmost(k1: float, k0: float, a: float, z: float, tau: float, reach: float) -> complex:
    roots = quasi_roots(k1, k0, a, z, tau, reach)
    return complex(roots[np.argmax(roots.real)]) if roots.size else complex(math.nan)


def crossing_gain(
    k_low: float, k_high: float, k0: float, a: float, z: float, tau: float, reach: float
) -> tuple[float, float]:
    """Return (k1, omega) where the rightmost root crosses Re s = 0 between two gains."""
    s_low = _rightmost(k_low, k0, a, z, tau, reach)
    s_high = _rightmost(k_high, k0, a, z, tau, reach)
    lo, hi, f_lo, f_hi = k_low, k_high, s_low.real, s_high.real
    s = s_high
    for _ in range(100):  # Illinois (a safeguarded secant) on Re s(k1)
        k = hi - f_hi * (hi - lo) / (f_hi - f_lo)
        s = complex(newton(np.array([s]), _loop(k, k0, a, z, tau), np.ones((1, 1)), reach)[0, 0])
        if not np.isfinite(s):
            s = _rightmost(k, k0, a, z, tau, reach)
        f = s.real
        if f * f_hi < 0:
            lo, f_lo = hi, f_hi
        else:
            f_lo *= 0.5
        hi, f_hi = k, f
        if abs(hi - lo) <= 1e-13 * abs(hi) or f == 0.0:
            break
    return hi, abs(s.imag)


def delay_locus(
    k0: float, a: float, z: float, tau: float, gains: np.ndarray, reach_rad_s: float
) -> DelayLocus:
    """Return the roots in the box for every gain, and the imaginary-axis crossing.

    Examples
    --------
    >>> loc = delay_locus(16.6, 41.6, 40.0, 0.01, np.geomspace(0.1, 20, 40), 300.0)
    >>> bool(loc.crossing_k1 > 0), bool(np.all(loc.poles.real[loc.k1 < loc.crossing_k1] < 0))
    (True, True)
    """
    gains = np.asarray(gains, dtype=float)
    ks, poles, right = [], [], []
    for k in gains:
        roots = quasi_roots(float(k), k0, a, z, tau, reach_rad_s)
        ks.append(np.full(roots.size, k))
        poles.append(roots)
        right.append(roots.real.max() if roots.size else -math.inf)
    crossing, omega = math.nan, math.nan
    if tau > 0:
        signs = np.flatnonzero((np.array(right[:-1]) < 0) & (np.array(right[1:]) >= 0))
        if signs.size:
            i = int(signs[0])
            crossing, omega = crossing_gain(
                float(gains[i]), float(gains[i + 1]), k0, a, z, tau, reach_rad_s
            )
    return DelayLocus(
        np.concatenate(ks) if ks else np.zeros(0),
        np.concatenate(poles) if poles else np.zeros(0, complex),
        float(reach_rad_s),
        crossing,
        omega,
    )
