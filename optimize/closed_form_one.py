"""The certified closed-form max-k1 PI of one plant, in Python floats: NumPy is never imported.

The one-design face of :mod:`motorloop.optimize.closed_form` (the same grid over the
crossover ratio x, the same equations of :mod:`.closed_form_curves` and their bracketed
roots, the same KKT certificate), so a single design, warm or in a cold process, costs
no array set-up and no NumPy import. :func:`closed_form_one` returns the optimum with
its KKT certificate, or None where the closed form does not answer (the NLP does); the
caller then checks the loop's own margins (:mod:`motorloop.optimize.scalar_figures`).
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

from motorloop.model import FirstOrderPlant
from motorloop.optimize.closed_form_curves import (
    INVOLVES,
    N_GRID,
    RESIDUALS,
    SCALAR,
    SPAN,
    ZETA_CAP,
    bounds_at,
    kink,
    kink_crossover,
    log_gain,
    quotient,
)
from motorloop.optimize.encode import LOG_BOUND, plant_row
from motorloop.specs import SPEC_NAMES, Specs, db_to_ln

__all__ = [
    "ACTIVE_TOL", "CLOSED_FORM", "KKT_TOL", "NLP", "POLE_FACTOR", "ClosedFormPoint", "best_one",
    "closed_form_one", "constraints", "kkt_one", "one_problem", "unit_grid",
]  # fmt: skip

#: The values of ``method`` on a design.
CLOSED_FORM, NLP = "closed form", "nlp"

#: |g| <= ACTIVE_TOL max(1, |g|): the constraint binds. KKT_TOL: the KKT residual allowed.
ACTIVE_TOL, KKT_TOL = 1e-9, 1e-6
#: A residual this many times its bracket's larger end value is a pole, not a root.
POLE_FACTOR = 1e3
#: Plain :mod:`math` for the compiled formulas where the grid's branches keep every
#: argument in range (the safe namespace's wrappers cost more than the arithmetic).
_MATH = SimpleNamespace(
    sin=math.sin, cos=math.cos, atan=math.atan, sqrt=math.sqrt, fabs=abs, log=math.log, pi=math.pi
)


@dataclass(frozen=True, slots=True)
class ClosedFormPoint:
    """One design's certified optimum in normalised units (kappa = k0 k1/a, zeta = z/a)."""

    log_kappa: float
    """log of k0 k1/a."""
    log_zeta: float
    """log of z/a."""
    crossover_ratio: float
    """x = w_c/a of the optimum."""
    binding: tuple[str, ...]
    """The specs that bind (SPEC_NAMES order)."""
    multipliers: dict[str, float]
    """The KKT multiplier of each binding spec (>= 0)."""


def one_problem(
    plant: FirstOrderPlant, specs: Specs, *, safety: float, z_min_rad_s: float | None
) -> dict[str, float]:
    """Return the normalised specs and delays of one max-k1 design, as floats.

    The values :func:`motorloop.optimize.closed_form._params` reads from the encoded
    problem (:func:`motorloop.optimize.encode.encode`), computed without its arrays.
    """
    tight = specs.tightened(safety)
    _, _, t_pm, t_gm, t_stab = plant_row(plant, plant, specs, tight)
    log_zeta_min = -LOG_BOUND
    if z_min_rad_s is not None:
        log_zeta_min = max(-LOG_BOUND, math.log(z_min_rad_s / plant.a))
    return {
        "phi": math.radians(tight.pm_deg),
        "eps": math.exp(db_to_ln(tight.hf_gain_db)),
        "h": float(tight.hf_factor),
        "log_gm": db_to_ln(tight.gm_db),
        "t_pm": float(t_pm),
        "t_gm": float(t_gm),
        "t_stab": float(t_stab),
        "zeta_min": math.exp(log_zeta_min),
    }


def closed_form_one(q: dict[str, float]) -> ClosedFormPoint | None:
    """Return the KKT-certified max-k1 optimum of the problem ``q``, or None.

    None where the grid's best point is at its edge or misses GM by more than the
    screen, or where the answer fails its KKT check or leaves the NLP's bounds: the NLP
    answers then. The loop's margins are the caller's to check.
    """
    bracket = _grid_bracket(q)
    if bracket is None:
        return None
    x, log_kappa, log_zeta = best_one(*bracket, q)
    if not math.isfinite(x):
        return None
    certified, active, mu = kkt_one(log_kappa, log_zeta, q)
    if not certified:
        return None
    names = tuple(name for j, name in enumerate(SPEC_NAMES) if active[j])
    return ClosedFormPoint(
        log_kappa=log_kappa,
        log_zeta=log_zeta,
        crossover_ratio=x,
        binding=names,
        multipliers={n: abs(mu[SPEC_NAMES.index(n)]) for n in names},
    )


def _x_top(q: dict[str, float]) -> float:
    """Return the grid's top: no crossover past pi/T meets a phase spec, nor past the HF limits."""
    delay = max(q["t_stab"], q["t_pm"])
    eps, h = q["eps"], q["h"]
    big_e = (eps * h) ** 2 * (h**2 + 1)
    x_hf = math.sqrt(2 * big_e / (1 + math.sqrt(1 + 4 * big_e)))
    x_hf = max(x_hf, math.sqrt(max(eps**2 * (h**2 + 1) - 1, 0.0)))
    return 1.01 * min(math.pi / delay if delay > 0 else math.inf, x_hf)


def unit_grid() -> list[float]:
    """``numpy.geomspace(SPAN, 1, N_GRID)`` in floats (its values: 10 ** linspace, ends exact)."""
    start, stop = math.log10(SPAN), math.log10(1.0)
    step = (stop - start) / (N_GRID - 1)
    return [SPAN, *(10.0 ** (start + step * i) for i in range(1, N_GRID - 1)), 1.0]


_UNIT = unit_grid()


def _grid_bracket(q: dict[str, float]) -> tuple[float, float, float] | None:
    """Return (lo, mid, hi) around the grid's best point, or None where it is no answer."""
    x_top = _x_top(q)
    if not math.isfinite(x_top):
        return None
    gains = _grid_gains([x_top * u for u in _UNIT], q)
    peak = max(gains)
    j = gains.index(peak)  # the first maximum, as numpy.argmax
    if not (0 < j < N_GRID - 1 and math.isfinite(peak)):
        return None
    if q["t_pm"] > 0:  # a finite GM: screen it at the grid's best point
        from motorloop.optimize.scalar_figures import normalised_gain_margin_db

        best, top = log_gain(x_top * _UNIT[j], q)
        gm = normalised_gain_margin_db(math.exp(best), top, q["t_pm"])
        if not gm >= 20.0 * q["log_gm"] / math.log(10.0) - 1.0:  # _GM_SCREEN_DB
            return None
    return x_top * _UNIT[j - 1], x_top * _UNIT[j], x_top * _UNIT[j + 1]


def _grid_gains(xs: list[float], q: dict[str, float]) -> list[float]:
    """:func:`log_gain` at each grid point, its formulas unrolled (the same float operations).

    The derivation's pi_cf_zero_at_phase, pi_cf_hf_a/b and pi_cf_gain_at_crossover,
    written out in their printed order of operations (a test holds this to
    :func:`log_gain` bit for bit): 41 points of calls through the math namespace cost
    more than the whole rest of a design.
    """
    phi, t_pm, t_stab, eps, h = q["phi"], q["t_pm"], q["t_stab"], q["eps"], q["h"]
    e2, h2 = eps**2, h**2
    hf_const, h2e2 = -e2 * h**4 - e2 * h**2, h2 * e2
    zeta_min = q["zeta_min"]
    half, inf, log, atan, sin, cos, sqrt = math.pi / 2, math.inf, math.log, *_TRIG
    out = []
    for x in xs:
        try:
            at = atan(x)
            theta = phi - half + at + x * t_pm
            if theta <= 0.0:
                pm = inf
            elif theta >= half:
                pm = 0.0
            else:
                c = phi + t_pm * x + at
                pm = -x * sin(c) / cos(c)
            theta = 0.0 - half + at + x * t_stab
            if theta <= 0.0:
                delay = inf
            elif theta >= half:
                delay = 0.0
            else:
                c = 0.0 + t_stab * x + at
                delay = -x * sin(c) / cos(c)
            x2 = x**2
            big_a = hf_const + x**4 + x2
            big_b = h2 * x2 * (h2e2 - x2 + e2 - 1)
            root = sqrt(abs(big_b / big_a if big_a != 0.0 else quotient(big_b, big_a)))
            upper = (root if big_b >= 0 else 0.0) if big_a > 0 else inf
            lower = root if (big_a < 0 and big_b < 0) else 0.0
            # min and max as the builtins (the first argument unless the second is past it)
            top = delay if delay < pm else pm
            top = upper if upper < top else top
            top = ZETA_CAP if ZETA_CAP < top else top
            bottom = zeta_min if zeta_min > lower else lower
            floor = 1e-300 if 1e-300 > bottom else bottom
            if top > 0 and log(top) >= log(floor) - 1e-12:
                gain = log(x * top * sqrt(x2 + 1) / sqrt(x2 + top**2))
            else:
                gain = -inf
        except (ZeroDivisionError, OverflowError, ValueError):
            gain = -inf
        out.append(gain if math.isfinite(gain) else -inf)
    return out


_TRIG = (math.atan, math.sin, math.cos, math.sqrt)


def _safe(f: Any, x: float, q: dict) -> float:
    """``f(x, q)`` in Python floats, nan where the float arithmetic itself gives up."""
    try:
        return float(f(x, q))
    except (ZeroDivisionError, OverflowError, ValueError):
        return math.nan


def best_one(lo: float, mid: float, hi: float, q: dict) -> tuple[float, float, float]:
    """One design's roots and choice in [lo, hi] in Python floats: (x, log kappa, log zeta).

    :func:`motorloop.optimize.closed_form._roots` and the choice after it, for one design.
    """
    candidates = [mid]
    points = (lo, mid, hi)
    try:
        uppers = [bounds_at(x, q)[0] for x in points]
    except (ZeroDivisionError, OverflowError, ValueError):
        return math.nan, math.nan, math.nan
    which = {up.index(min(up)) for up in uppers}
    relevant = [all(u in which for u in bounds) for bounds in INVOLVES]
    for residual, wanted in zip(RESIDUALS, relevant, strict=True):
        if not wanted:
            continue
        values = [_safe(residual, x, q) for x in points]
        for j in range(2):
            f0, f1 = values[j], values[j + 1]
            if not (math.isfinite(f0) and math.isfinite(f1) and f0 * f1 < 0):
                continue
            if residual is kink:
                candidates.append(_safe(lambda _x, q: kink_crossover(q), 0.0, q))
            else:
                candidates.append(_illinois_one(residual, points[j], points[j + 1], f0, f1, q))
    best = (-math.inf, math.nan, math.nan)
    for x in candidates:
        if not (math.isfinite(x) and points[0] <= x <= points[2]):
            continue
        try:
            gain, top = log_gain(x, q)
        except (ZeroDivisionError, OverflowError, ValueError):
            continue
        if gain > best[0]:
            best = (gain, x, top)
    gain, x, top = best
    return x, gain, SCALAR.log(top) if math.isfinite(x) else math.nan


def _illinois_one(residual: Any, lo: float, hi: float, g0: float, g1: float, q: dict) -> float:
    """:func:`motorloop.optimize.closed_form._illinois` for one root in Python floats.

    A sign change through a pole (a bound's formula blowing up inside the bracket) is no
    root: once the residual exceeds 1e3 times its larger end value it is given up (nan)
    rather than bisected for 60 steps onto the pole.
    """
    x0, x1 = math.log(lo), math.log(hi)
    previous = x0
    limit = POLE_FACTOR * max(abs(g0), abs(g1))
    for _ in range(60):
        x = x1 - g1 * (x1 - x0) / (g1 - g0)
        if not (math.isfinite(x) and min(x0, x1) < x < max(x0, x1)):
            x = 0.5 * (x0 + x1)
        g = _safe(residual, math.exp(x), q)
        if not (math.isfinite(g) and abs(g) <= limit):
            return math.nan
        if (g > 0) == (g1 > 0):
            g0 *= 0.5
        else:
            x0, g0 = x1, g1
        x1, g1 = x, g
        if abs(x - previous) <= 1e-14 * max(1.0, abs(x)) or g == 0:
            break
        previous = x
    return math.exp(x1)


def constraints(log_kappa: Any, log_zeta: Any, q: Any, m: Any) -> list[Any]:
    """(pm, hf, delay, z_min) constraint values g >= 0 (complex-step safe).

    ``m`` is NumPy for arrays or :mod:`cmath` for one complex design.
    """
    kappa2, zeta = m.exp(2 * log_kappa), m.exp(log_zeta)
    zeta2 = zeta * zeta
    b = kappa2 - zeta2
    x = m.sqrt((b + m.sqrt(b * b + 4 * kappa2 * zeta2 * zeta2)) / (2 * zeta2))
    atan = m.atan if m is cmath else m.arctan
    phase = m.pi / 2 + atan(x / zeta) - atan(x)
    h2 = q["h"] ** 2
    hf2 = kappa2 * (h2 + zeta2) / (zeta2 * h2 * (h2 + 1))
    return [
        phase - x * q["t_pm"] - q["phi"],
        m.log(q["eps"]) - 0.5 * m.log(hf2),
        phase - x * q["t_stab"],
        log_zeta - m.log(q["zeta_min"]),
    ]


def kkt_one(log_kappa: float, log_zeta: float, q: dict) -> tuple[bool, list[bool], list[float]]:
    """Return the KKT certificate of one design: (certified, active per constraint, multipliers).

    KKT for max log kappa with g >= 0: (1, 0) = sum mu_i v_i, v_i = -grad g_i over the one
    or two active constraints (complex-step gradients), mu_i >= 0; feasible, inside the
    NLP's bounds. :func:`motorloop.optimize.certificate.certify` for one design.
    """
    try:
        g = [c.real for c in constraints(complex(log_kappa), complex(log_zeta), q, cmath)]
        step = 1e-30
        grad = [
            [c.imag / step for c in constraints(log_kappa + 1j * dk, log_zeta + 1j * dz, q, cmath)]
            for dk, dz in ((step, 0.0), (0.0, step))
        ]
    except (ValueError, ZeroDivisionError, OverflowError):
        return False, [False] * 4, [0.0] * 4
    scale = [max(1.0, abs(v)) for v in g]
    active = [abs(v) <= ACTIVE_TOL * s for v, s in zip(g, scale, strict=True)]
    on = [i for i in range(4) if active[i]]
    mu = [0.0] * 4
    kkt = False
    if len(on) == 1:
        va = (-grad[0][on[0]], -grad[1][on[0]])
        norm = va[0] ** 2 + va[1] ** 2
        if norm > 0:
            mu[on[0]] = va[0] / norm
            miss = max(abs(1.0 - mu[on[0]] * va[0]), abs(mu[on[0]] * va[1]))
            kkt = miss <= KKT_TOL and mu[on[0]] >= -KKT_TOL
    elif len(on) == 2:
        (i, k) = on
        va, vb = (-grad[0][i], -grad[1][i]), (-grad[0][k], -grad[1][k])
        det = va[0] * vb[1] - va[1] * vb[0]
        if det != 0 and math.isfinite(det):
            mu[i], mu[k] = vb[1] / det, -va[1] / det
            kkt = mu[i] >= -KKT_TOL and mu[k] >= -KKT_TOL
    feasible = all(v >= -1e-10 * s for v, s in zip(g, scale, strict=True))
    bounded = abs(log_kappa) < LOG_BOUND - 1e-6 and abs(log_zeta) < LOG_BOUND - 1e-6
    # The zero's bound (row 3) is no spec: it is reported neither active nor priced.
    spec_active = [active[0], active[1], active[2], False]
    spec_mu = [mu[j] if spec_active[j] else 0.0 for j in range(4)]
    return kkt and feasible and bounded, spec_active, spec_mu
