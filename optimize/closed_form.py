"""The certified closed-form optimum of the lab's max-k1 design, vectorised over designs.

:mod:`motorloop.derivation.pi_closed_form` reduces the design to a search over the
crossover ratio x = w_c/a: at each x the best zero is the smallest upper bound that the
PM and the delay spec (and, rarely, the HF barrier) put on zeta, feasible while it is
above the HF barrier's and the zero's lower bounds. The optimum in x is at a crossing of
two upper bounds, a meeting of an upper and a lower bound, or a stationary point along
one upper bound. A log grid over x finds the best region; each of those equations is
solved there by bracketed root finding, and the best feasible root wins.

Every answer is then certified (:mod:`motorloop.optimize.certificate`: KKT, the
vectorised margins, interior to the grid and the bounds) before it is used, and refused
otherwise (the caller falls back to the NLP).

Only the max-k1 objective on one plant is covered (no box, no target crossover).
"""

from __future__ import annotations

import functools

import numpy as np

from motorloop.optimize.certificate import (
    ClosedFormArrays,
    certify,
    certify_one,
    gm_holds,
)
from motorloop.optimize.closed_form_curves import (
    INVOLVES,
    N_GRID,
    RESIDUALS,
    SPAN,
    bounds_at,
    hf_bounds,
    hf_slack,
    kink,
    kink_crossover,
    log_gain,
    phase_zero,
)
from motorloop.optimize.closed_form_one import POLE_FACTOR, best_one

__all__ = ["ClosedFormArrays", "closed_form_optimum", "covered"]


def _roots(points, q):  # noqa: ANN001, ANN202
    """Roots of every residual with a sign change between consecutive ``points``.

    Returns an array (len(points) - 1, len(RESIDUALS), n), nan where no root.
    """
    n = points[0].size
    out = np.full((len(points) - 1, len(RESIDUALS), n), np.nan)
    stacked = np.stack(points)
    uppers, _ = bounds_at(stacked, q)
    relevant = _relevant(uppers)
    for k, residual in enumerate(RESIDUALS):
        # only the designs where this equation can decide are evaluated (element-wise
        # the same numbers as over all of them)
        cols = np.flatnonzero(relevant[k])
        if not cols.size:
            continue
        qk = {key: val[cols] for key, val in q.items()}
        pts = stacked[:, cols]
        with np.errstate(all="ignore"):
            values = _at_points(k, pts, qk, [u[:, cols] for u in uppers[:2]]) + np.zeros_like(pts)
            ok = np.isfinite(values[:-1]) & np.isfinite(values[1:]) & (values[:-1] * values[1:] < 0)
        for j in range(len(points) - 1):
            sel = np.flatnonzero(ok[j])
            if sel.size and residual is kink:  # the derivation's explicit crossing
                out[j, k, cols[sel]] = kink_crossover(qk)[sel]
            elif sel.size:
                out[j, k, cols[sel]] = _illinois(
                    residual, pts[j, sel], pts[j + 1, sel], values[j, sel], values[j + 1, sel],
                    {key: val[sel] for key, val in qk.items()},
                )  # fmt: skip
    return out


#: How each residual follows from the phase bounds (pm, delay) at the same points:
#: the kink from both, the HF barrier or the zero's bound met along one; None: evaluate it.
_FROM_BOUNDS = (("kink", 0), ("hf", 0), ("hf", 1), ("zero", 0), ("zero", 1), None, None, None)


def _at_points(k: int, x: np.ndarray, q: dict, bounds: list[np.ndarray]) -> np.ndarray:
    """Residual ``k`` at the bracket points ``x``, reusing the phase bounds found there.

    The same arithmetic as ``RESIDUALS[k](x, q)``, which would evaluate the bounds again.
    """
    how = _FROM_BOUNDS[k]
    if how is None:
        return RESIDUALS[k](x, q)
    kind, which = how
    if kind == "kink":
        return np.log(bounds[0]) - np.log(bounds[1])
    if kind == "hf":
        return hf_slack(x, bounds[which], q)
    return np.log(bounds[which]) - np.log(q["zeta_min"])


def _relevant(uppers):  # noqa: ANN001, ANN202
    """Per residual kind, the rows where the bounds it involves decide the design nearby.

    ``uppers`` are the [pm, delay, hf] upper bounds at the bracket's points. The design
    at x follows the smallest upper bound; an equation along a bound that is not the
    smallest at any of the bracket's points cannot give the optimum there.
    """
    which = np.argmin(np.stack(uppers), axis=0)  # 0 pm, 1 delay, 2 hf; per point and row
    on = [np.any(which == u, axis=0) for u in range(3)]
    return np.array([np.all([on[u] for u in bounds], axis=0) for bounds in INVOLVES])


def _illinois(residual, lo, hi, g0, g1, q):  # noqa: ANN001, ANN202
    """Bracketed root of ``residual`` in log x (Illinois), converged rows dropped.

    The brackets' ends are finite, so a secant step that is nan or infinite fails the
    inside test and bisects. Rows leave the arrays only in an iteration where some
    finish (most iterations of the slow tail finish none). A residual past
    :data:`~.closed_form_one.POLE_FACTOR` times its bracket's larger end value is a
    sign change through a pole, no root: nan, as in the one-design search.
    """
    x0, x1 = np.log(lo), np.log(hi)
    result = np.exp(x1)
    active = np.arange(lo.size)
    previous = x0
    limit = POLE_FACTOR * np.maximum(np.abs(g0), np.abs(g1))
    qa = q
    with np.errstate(all="ignore"):
        for _ in range(60):
            x = x1 - g1 * (x1 - x0) / (g1 - g0)
            x = np.where((x > np.minimum(x0, x1)) & (x < np.maximum(x0, x1)), x, 0.5 * (x0 + x1))
            g = residual(np.exp(x), qa)
            same = np.sign(g) == np.sign(g1)
            x0, g0 = np.where(same, x0, x1), np.where(same, 0.5 * g0, g1)
            x1, g1 = x, g
            scale = np.maximum(1.0, np.abs(x))
            done = (np.abs(x - previous) <= 1e-14 * scale) | (g == 0)
            done |= np.abs(x1 - x0) <= 4e-16 * scale
            lost = ~(np.abs(g) <= limit)  # through a pole or a gap (nan, inf): no root
            stop = done | lost
            if not stop.any():
                previous = x
                continue
            result[active[done]] = np.exp(x[done])
            result[active[lost]] = np.nan
            keep = ~stop
            if not keep.any():
                break
            active, x0, x1, g0, g1, previous, limit = (
                v[keep] for v in (active, x0, x1, g0, g1, x, limit)
            )
            qa = {key: val[active] for key, val in q.items()}
        result[active] = np.exp(x1)
    return result


def _params(p: np.ndarray, zeta_min: np.ndarray) -> dict[str, np.ndarray]:
    from motorloop.optimize.problem import N_GLOBAL_PARAMS, PLANT, G

    def row(name: str, plant: bool = False) -> np.ndarray:
        return p[(N_GLOBAL_PARAMS + PLANT[name]) if plant else G[name]]

    out = {
        "phi": row("pm_req"),
        "eps": np.exp(row("log_eps")),
        "h": row("hf_factor"),
        "log_gm": row("log_gm"),
        "t_pm": row("t_pm", True),
        "t_gm": row("t_gm", True),
        "t_stab": row("t_stab", True),
        "zeta_min": zeta_min,
    }
    return {
        key: val if np.shape(val) == p.shape[1:] else np.broadcast_to(val, p.shape[1:]).copy()
        for key, val in out.items()
    }


def closed_form_optimum(
    p: np.ndarray, log_zeta_min: np.ndarray, *, margins: bool = True
) -> ClosedFormArrays:
    """Return the certified max-k1 optimum of one-plant problems given as columns.

    Parameters
    ----------
    p : ndarray, shape (n_params, n)
        The solver parameters of each design (one plant, its own reference: rho = sigma
        = 0), as :func:`motorloop.optimize.encode.encode` lays them out.
    log_zeta_min : ndarray, shape (n,)
        The lower bound on log(z/a).
    margins : bool
        Check the vectorised margins as part of the certificate (default). Only a caller
        that checks the design's figures itself, and takes the NLP where they miss a
        spec or GM binds, passes False (:func:`~motorloop.optimize.design.design_pi`).

    Returns
    -------
    ClosedFormArrays
        Certified where ``certified``; elsewhere the NLP must answer.
    """
    with np.errstate(all="ignore"):
        return _optimum(np.asarray(p, dtype=float), np.asarray(log_zeta_min, dtype=float), margins)


def _optimum(p: np.ndarray, log_zeta_min: np.ndarray, margins: bool) -> ClosedFormArrays:
    n = p.shape[1]
    q = _params(p, np.exp(log_zeta_min))
    # No crossover past pi/T meets a phase spec. The HF barrier at crossover x is met by
    # some zeta only up to the larger of its two limits: zeta -> inf (x^2 (x^2 + 1) <=
    # eps^2 h^2 (h^2 + 1)) and zeta -> 0 (x^2 + 1 <= eps^2 (h^2 + 1), past h if eps > 1).
    delay = np.maximum(q["t_stab"], q["t_pm"])
    big_e = (q["eps"] * q["h"]) ** 2 * (q["h"] ** 2 + 1)
    x_hf = np.sqrt(2 * big_e / (1 + np.sqrt(1 + 4 * big_e)))
    x_hf = np.maximum(x_hf, np.sqrt(np.maximum(q["eps"] ** 2 * (q["h"] ** 2 + 1) - 1, 0.0)))
    x_top = 1.01 * np.minimum(np.pi / delay, x_hf)
    j, peak = _grid_search(x_top, q)
    inside = (j > 0) & (j < N_GRID - 1) & np.isfinite(peak)
    jj = np.clip(j, 1, N_GRID - 2)
    unit = _unit_grid()
    if np.any(q["t_pm"] > 0):  # a finite GM: screen it at the grid's best point
        best_gain, best_zeta = log_gain(x_top * unit[j], q)
        inside &= gm_holds(best_gain, np.log(best_zeta), q)
    lo, mid, hi = x_top * unit[jj - 1], x_top * unit[jj], x_top * unit[jj + 1]
    if n == 1 and inside[0]:
        one = {key: float(val[0]) for key, val in q.items()}
        point = best_one(float(lo[0]), float(mid[0]), float(hi[0]), one)
        return certify_one(point[1], point[2], point[0], q, one, margins=margins)
    log_kappa, log_zeta, x_best = np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan)
    idx = np.flatnonzero(inside)
    if idx.size:
        sub = {key: val[idx] for key, val in q.items()}
        roots = _roots([lo[idx], mid[idx], hi[idx]], sub).reshape(-1, idx.size)
        xs = np.concatenate([mid[None, idx], roots], axis=0)
        values, tops = _candidate_gains(xs, sub)
        best = np.argmax(values, axis=0)
        cols = np.arange(idx.size)
        x_best[idx], log_kappa[idx] = xs[best, cols], values[best, cols]
        log_zeta[idx] = np.log(tops[best, cols])
    return certify(log_kappa, log_zeta, x_best, q, inside, margins=margins)


#: Designs per block of the grid search: a block's arrays (41 points a design) stay
#: below the allocator's mmap threshold (128 kB), so they are reused from the heap rather
#: than page-faulted in afresh for every one of the ~40 temporaries (which cost more than
#: the arithmetic at 1e5 points).
_GRID_BLOCK = 256


def _grid_search(x_top: np.ndarray, q: dict) -> tuple[np.ndarray, np.ndarray]:
    """Return each design's best grid index over x_top * unit grid, and the log gain there."""
    n, unit = x_top.size, _unit_grid()[None, :]
    j, peak = np.empty(n, dtype=np.intp), np.empty(n)
    groups = _shared_groups(x_top, q)
    for lo in range(0, n, _GRID_BLOCK):
        block = slice(lo, lo + _GRID_BLOCK)
        grid = x_top[block, None] * unit
        qb = {key: np.asarray(val)[block, None] for key, val in q.items()}
        curves = None if groups is None else _shared_curves(grid, qb, x_top, q, groups, block)
        gain, _ = log_gain(grid, qb, curves)
        j[block] = np.argmax(gain, axis=1)
        peak[block] = gain[np.arange(grid.shape[0]), j[block]]
    return j, peak


#: The inputs of the PM bound and the HF barrier on a design's grid (the delay spec's
#: bound also reads t_stab, which differs from plant to plant).
_SHARED_KEYS = ("phi", "t_pm", "eps", "h")


def _shared_groups(x_top: np.ndarray, q: dict) -> tuple[np.ndarray, np.ndarray] | None:
    """Return the groups of designs whose PM and HF bounds on the grid are the same.

    Delay-free plants under one spec set share them whenever their grids coincide (the
    HF barrier, not pi/T_stab, ends the grid): their inputs are equal to the bit, so a
    group's bounds are its first member's. Returns (group of each design, first member
    of each group), or None where few designs share.
    """
    n = x_top.size
    if n < 64:  # one design or a few: grouping costs more than it could save
        return None
    keys = [x_top, *(np.broadcast_to(np.asarray(q[k], dtype=float), (n,)) for k in _SHARED_KEYS)]
    order = np.lexsort(keys)
    bits = np.stack([k[order] for k in keys]).view(np.int64)  # -0.0 and 0.0 kept apart
    first = np.ones(n, bool)
    first[1:] = np.any(bits[:, 1:] != bits[:, :-1], axis=0)
    if 2 * int(np.count_nonzero(first)) > n:
        return None
    group = np.empty(n, dtype=np.intp)
    group[order] = np.cumsum(first) - 1
    return group, order[first]


def _shared_curves(grid, qb, x_top, q, groups, block):  # noqa: ANN001, ANN202
    """:func:`bounds_at` on a block's grid, the PM and HF bounds once per group in it.

    Only the groups present in the block are evaluated (memory stays one block's), and
    None is returned where the block's designs share too little to gain.
    """
    present, local = np.unique(groups[0][block], return_inverse=True)
    if 2 * present.size > local.size:
        return None
    rep = groups[1][present]
    rows = x_top[rep, None] * _unit_grid()[None, :]
    qr = {key: np.asarray(q[key])[rep, None] for key in _SHARED_KEYS}
    pm = phase_zero(rows, qr["phi"], qr["t_pm"])[local]
    hf_up, hf_lo = (v[local] for v in hf_bounds(rows, qr["eps"], qr["h"]))
    delay = phase_zero(grid, 0.0, qb["t_stab"])
    return [pm, delay, hf_up], [hf_lo, qb["zeta_min"]]


def _candidate_gains(xs: np.ndarray, q: dict) -> tuple[np.ndarray, np.ndarray]:
    """:func:`log_gain` at the finite candidates ``xs`` (one column per design), -inf elsewhere.

    Most equations have no root in a design's bracket (nan): only the roots found and the
    grid's best point (row 0, always finite) are evaluated, element by element as before.
    """
    at = np.nonzero(np.isfinite(xs))
    values = np.full(xs.shape, -np.inf)
    tops = np.full(xs.shape, np.nan)
    values[at], tops[at] = log_gain(xs[at], {key: val[at[1]] for key, val in q.items()})
    return values, tops


@functools.cache
def _unit_grid() -> np.ndarray:
    return np.geomspace(SPAN, 1.0, N_GRID)


def covered(p: np.ndarray, lbg_last: np.ndarray, n_plants: int = 1) -> np.ndarray:
    """Where the closed form applies: one plant, max k1, no target crossover, one margins' delay.

    ``p`` holds one design per column (as :func:`closed_form_optimum`), ``lbg_last`` the
    lower bound of each design's crossover row (-inf without a target).
    """
    from motorloop.optimize.problem import N_GLOBAL_PARAMS, PLANT, G
    from motorloop.specs import SPEC_NAMES

    p = np.asarray(p, dtype=float)
    weights = [G[name] for name in ("w_crossover", "w_energy", *(f"w_{s}" for s in SPEC_NAMES))]
    only_ki = (p[G["w_ki"]] == 1.0) & np.all(p[weights] == 0.0, axis=0)
    same_delay = p[N_GLOBAL_PARAMS + PLANT["t_gm"]] == p[N_GLOBAL_PARAMS + PLANT["t_pm"]]
    no_target = ~np.isfinite(np.asarray(lbg_last, dtype=float))
    return only_ki & same_delay & no_target & (n_plants == 1)
