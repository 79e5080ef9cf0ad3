"""The designer's root locus of any controller: the loop's roots as its gain is scaled.

The locus of the PI is in k1 with z held; a PID's is the same, in k1 = ki with the
ratios kp : ki : kd and tf held. Either way the loop is L = g N(s)/D(s) e^(-s tau),
``g`` the factor on the controller's gains (the Loop's rational open loop,
:func:`motorloop.verify.loop_engine.rational_loop`, the plant's dead time and the
implementation delay in tau), and the closed-loop poles are the roots of

    q(s) = D(s) + g N(s) e^(-s tau).

Without a delay they are the roots of D + g N
(:func:`motorloop.verify.stability.closed_loop_poles`). With one, q is a quasi-polynomial
with infinitely many roots; those in a box around the origin are found as
:mod:`motorloop.reports.delay_locus` finds the PI's (exactly, no Padé): Newton's method
on q from a fixed grid of starts in the box's upper half and from the delay-free roots,
the conjugates added. A test holds the PI's roots here to that module's.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from motorloop.verify.rational import RationalLoop

__all__ = ["LoopLocus", "loop_locus", "loop_roots"]

#: Gains on the locus, log-spaced over three decades around the design's decade.
LOCUS_POINTS = 30
#: Newton iterations from each start.
_NEWTON_STEPS = 60


@dataclass(frozen=True, slots=True, eq=False)
class LoopLocus:
    """The closed-loop roots in a box, gain by gain, and the design's own."""

    values: np.ndarray
    """k1 of each gain (V/rad), shape (m,): the design's k1 scaled (a PID's k1 is ki)."""
    poles: np.ndarray
    """The roots at each gain, shape (m, n), complex, nan where a gain has fewer than n."""
    open_loop_poles: np.ndarray
    """The roots of D (complex)."""
    open_loop_zeros: np.ndarray
    """The roots of N (complex)."""
    design_poles: np.ndarray
    """The roots at the design's own gain (g = 1), in the box (complex)."""
    reach_rad_s: float
    """The box: -reach <= Re s <= reach/5 and |Im s| <= reach, rad/s."""
    delay_s: float
    """tau, s (0: the locus of D + g N, every root)."""


def loop_roots(loop: RationalLoop, gain: float, reach_rad_s: float) -> np.ndarray:
    """Return the distinct roots of D + gain N e^(-s tau) in the box, sorted by real part.

    Examples
    --------
    >>> loop = RationalLoop((1.0,), (1.0, 1.0))  # 1/(s + 1): one root at -1 - gain
    >>> loop_roots(loop, 2.0, 10.0)
    array([-3.+0.j])
    """
    return _roots(loop, np.array([gain]), reach_rad_s)[0]


def _roots(loop: RationalLoop, gains: np.ndarray, reach: float) -> list[np.ndarray]:
    """Return the roots in the box at each gain (every gain's Newton runs at once)."""
    from motorloop.verify.stability import closed_loop_poles

    scaled = [RationalLoop(tuple(g * c for c in loop.num), loop.den) for g in gains]
    rational = [closed_loop_poles(r).astype(complex) for r in scaled]
    if loop.delay_s == 0.0:
        return [np.sort_complex(r) for r in rational]
    # The delay's roots come every ~2 pi/tau up the box: two starts per period at least.
    rows = int(np.clip(np.ceil(reach * loop.delay_s / np.pi) + 1, 9, 41))
    re = np.linspace(-reach, 0.2 * reach, 13)
    im = np.linspace(0.0, reach, rows)
    grid = (re[:, None] + 1j * im[None, :]).ravel()
    width = max(r.size for r in rational)
    seeds = np.full((gains.size, width), complex(math.nan, math.nan))
    for i, r in enumerate(rational):
        seeds[i, : r.size] = r
    starts = np.concatenate([np.broadcast_to(grid, (gains.size, grid.size)), seeds], axis=1)
    found = _newton(starts, loop, gains[:, None], reach)
    return [_distinct_in_box(np.concatenate([f, np.conj(f)]), reach) for f in found]


def _newton(s: np.ndarray, loop: RationalLoop, gain: np.ndarray, reach: float) -> np.ndarray:
    """Polish starts ``s`` (gain by row) towards roots of q; the ones that fail are nan.

    Each start stops once it has settled or left the box for good (far out, non-finite);
    only the others take a further step.
    """
    d, n = np.asarray(loop.den), np.asarray(loop.num)
    dd, dn, tau = np.polyder(d), np.polyder(n), loop.delay_s
    s = s.astype(complex).ravel()
    g = np.broadcast_to(gain, (gain.shape[0], s.size // gain.shape[0])).ravel()
    live = np.flatnonzero(np.isfinite(s))
    with np.errstate(all="ignore"):
        for _ in range(_NEWTON_STEPS):
            x, e = s[live], g[live] * np.exp(-s[live] * tau)
            nx = np.polyval(n, x)
            step = (np.polyval(d, x) + nx * e) / (
                np.polyval(dd, x) + e * (np.polyval(dn, x) - tau * nx)
            )
            s[live] = x = x - step
            live = live[(np.abs(step) > 1e-13 * np.abs(x)) & (np.abs(x) < 10.0 * reach)]
            if not live.size:
                break
        e = g * np.exp(-s * tau)
        q = np.polyval(d, s) + np.polyval(n, s) * e
        # The size of q's terms, not of its two parts (both vanish at a cancelled pole).
        r = np.abs(s)
        scale = np.polyval(np.abs(d), r) + np.polyval(np.abs(n), r) * np.abs(e) + 1e-300
        ok = np.isfinite(s) & (np.abs(q) <= 1e-10 * scale)
    return np.where(ok, s, np.nan).reshape(gain.shape[0], -1)


def _distinct_in_box(roots: np.ndarray, reach: float) -> np.ndarray:
    roots = roots[np.isfinite(roots)]
    inside = (roots.real >= -reach) & (roots.real <= 0.2 * reach) & (np.abs(roots.imag) <= reach)
    tol = 1e-7 * reach
    roots = roots[inside]
    _, first = np.unique(np.round(roots / tol), return_index=True)  # Newton's copies, once
    distinct: list[complex] = []
    for s in np.sort_complex(roots[first]):
        if all(abs(s - d) > 2 * tol for d in distinct):
            distinct.append(complex(s.real, 0.0 if abs(s.imag) <= 2 * tol else s.imag))
    return np.array(distinct, dtype=complex)


def loop_locus(loop: RationalLoop, k1: float) -> LoopLocus:
    """Return the locus of ``loop`` (the design's, at k1) over k1 in [decade/100, 10 decade].

    It depends on k1 only through its decade, so dragging k1 reuses it; the design's own
    roots are computed apart, exactly. The box reaches 2.5 times past the largest
    open-loop pole or zero and the design's roots.

    Examples
    --------
    >>> from motorloop.controller import PIController
    >>> from motorloop.model import FirstOrderPlant
    >>> loop = RationalLoop.from_pi(PIController(3.0, 40.0), FirstOrderPlant(18.52, 40.0))
    >>> locus = loop_locus(loop, 3.0)
    >>> locus.poles.shape, bool(np.all(locus.poles.real < 0))
    ((30, 2), True)
    """
    decade = 10.0 ** round(math.log10(k1))
    # The loop at k1 = 1, to 12 digits: the same shape at another k1 is the same cache key.
    shape = RationalLoop(tuple(float(f"{c / k1:.12g}") for c in loop.num), loop.den, loop.delay_s)
    reach = _reach(shape, decade)
    values, poles = _cached(shape, decade, reach)
    return LoopLocus(
        values=values,
        poles=poles,
        open_loop_poles=np.roots(shape.den).astype(complex),
        open_loop_zeros=np.roots(shape.num).astype(complex),
        design_poles=loop_roots(loop, 1.0, reach),
        reach_rad_s=reach,
        delay_s=shape.delay_s,
    )


def _reach(shape: RationalLoop, decade: float) -> float:
    """Return the box's half-size, rad/s, to two significant digits.

    2.5 times the largest open-loop pole or zero and delay-free root at the decade's
    gain: it depends on k1 only through its decade, so a k1 drag keeps the cached locus.
    """
    from motorloop.verify.stability import closed_loop_poles

    at_decade = RationalLoop(tuple(decade * c for c in shape.num), shape.den)
    roots = np.concatenate([np.roots(shape.den), np.roots(shape.num), closed_loop_poles(at_decade)])
    largest = float(np.abs(roots[np.isfinite(roots)]).max(initial=1.0))
    return float(f"{2.5 * largest:.2g}")


@functools.lru_cache(maxsize=64)
def _cached(shape: RationalLoop, decade: float, reach: float) -> tuple[np.ndarray, np.ndarray]:
    values = decade * np.geomspace(1e-2, 10.0, LOCUS_POINTS)
    rows = _roots(shape, values, reach)
    width = max((r.size for r in rows), default=0)
    poles = np.full((values.size, width), complex(math.nan, math.nan))
    for i, r in enumerate(rows):
        poles[i, : r.size] = r
    values.flags.writeable = poles.flags.writeable = False  # shared by the cache
    return values, poles
