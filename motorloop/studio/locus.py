"""The designer's root locus of any controller: the loop's roots as its gain is scaled.

The locus of the PI is in k1 with z held; a PID's is the same, in k1 = ki with the
ratios kp : ki : kd and tf held. Either way the loop is L = g N(s)/D(s) e^(-s tau),
``g`` the factor on the controller's gains (the Loop's rational open loop,
:func:`motorloop.verify.loop_engine.rational_loop`, the plant's dead time and the
implementation delay in tau), and the closed-loop poles are the roots of

    q(s) = D(s) + g N(s) e^(-s tau),

found by :mod:`motorloop.verify.quasi_roots` (exactly, no Padé), the search the report's
delayed locus uses too.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from motorloop.verify.quasi_roots import loop_roots, roots_at
from motorloop.verify.rational import RationalLoop

__all__ = ["LoopLocus", "loop_locus"]

#: Gains on the locus, log-spaced over three decades around the design's decade.
LOCUS_POINTS = 30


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


def loop_locus(loop: RationalLoop, k1: float, *, curve: bool = True) -> LoopLocus:
    """Return the locus of ``loop`` (the design's, at k1) over k1 in [decade/100, 10 decade].

    It depends on k1 only through its decade, so dragging k1 reuses it; the design's own
    roots are computed apart, exactly. The box reaches 2.5 times past the largest
    open-loop pole or zero and the design's roots. Without ``curve`` only the design's
    roots are found (``values`` and ``poles`` are empty): a knob still moving shows
    them on the curve it last had, which follows once it settles.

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
    if curve:
        values, poles = _cached(shape, decade, reach)
    else:
        values, poles = np.empty(0), np.empty((0, 0), dtype=complex)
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
    rows = roots_at(shape, values, reach)
    width = max((r.size for r in rows), default=0)
    poles = np.full((values.size, width), complex(math.nan, math.nan))
    for i, r in enumerate(rows):
        poles[i, : r.size] = r
    values.flags.writeable = poles.flags.writeable = False  # shared by the cache
    return values, poles
