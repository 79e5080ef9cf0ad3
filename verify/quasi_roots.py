"""The closed-loop poles of a loop with a delay: the roots of D(s) + g N(s) e^(-s tau).

L = g N(s)/D(s) e^(-s tau) (a :class:`~motorloop.verify.rational.RationalLoop`, ``g`` a
factor on its gain). Without a delay the poles are the roots of D + g N
(:func:`motorloop.verify.stability.closed_loop_poles`). With one, q(s) = D + g N e^(-s tau)
is a quasi-polynomial with infinitely many roots; those in a box around the origin are
found exactly (no Padé): Newton's method on q from a fixed grid of starts in the box's
upper half and from the delay-free roots, the conjugates added. The one home of that
search: the studio's root locus (:mod:`motorloop.studio.locus`) and the report's delayed
locus (:mod:`motorloop.reports.delay_locus`) both read it.
"""

from __future__ import annotations

import math

import numpy as np

from .rational import RationalLoop

__all__ = ["loop_roots", "roots_at", "newton", "NEWTON_STEPS"]

#: Newton iterations from each start.
NEWTON_STEPS = 60


def loop_roots(loop: RationalLoop, gain: float, reach_rad_s: float) -> np.ndarray:
    """Return the distinct roots of D + gain N e^(-s tau) in the box, sorted by real part.

    Examples
    --------
    >>> loop = RationalLoop((1.0,), (1.0, 1.0))  # 1/(s + 1): one root at -1 - gain
    >>> loop_roots(loop, 2.0, 10.0)
    array([-3.+0.j])
    """
    return roots_at(loop, np.array([gain]), reach_rad_s)[0]


def roots_at(loop: RationalLoop, gains: np.ndarray, reach: float) -> list[np.ndarray]:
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
    found = newton(starts, loop, gains[:, None], reach)
    return [_distinct_in_box(np.concatenate([f, np.conj(f)]), reach) for f in found]


def newton(s: np.ndarray, loop: RationalLoop, gain: np.ndarray, reach: float) -> np.ndarray:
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
        for _ in range(NEWTON_STEPS):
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
