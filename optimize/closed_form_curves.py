"""The max-k1 design's bounds on the zero along the crossover ratio x, for floats or arrays.

:mod:`motorloop.derivation.pi_closed_form` writes the lab's specs at a crossover x = w_c/a
as bounds on zeta = z/a: the PM and the delay spec (upper), the HF barrier (either), the
zero's own bound (lower). This module evaluates them, the best gain at x, and the
equations whose roots may be the optimum (:data:`RESIDUALS`), on Python floats (one
design, NumPy never imported: :mod:`.closed_form_one`) or on arrays
(:mod:`.closed_form`), with the same arithmetic.
"""

from __future__ import annotations

import functools
import math
from types import SimpleNamespace
from typing import TYPE_CHECKING

from motorloop.optimize.encode import LOG_BOUND

if TYPE_CHECKING:
    import numpy as np

__all__ = [
    "N_GRID", "SPAN", "ZETA_CAP", "SCALAR", "INVOLVES", "RESIDUALS", "bounds_at", "formulas",
    "hf_bounds", "hf_slack", "kink", "kink_crossover", "log_gain", "math_of", "phase_bound",
    "phase_bounds", "phase_zero", "quotient", "vector_math",
]  # fmt: skip

#: The search grid over x: N_GRID log-spaced points on [SPAN x_top, x_top].
N_GRID = 41
SPAN = 1e-4  # the grid covers [SPAN x_top, x_top]
ZETA_CAP = math.exp(LOG_BOUND)  # np.exp's value to the bit


def _math_namespace() -> SimpleNamespace:
    """Python-float math with NumPy's edge values (nan, inf) instead of exceptions."""
    inf, nan = math.inf, math.nan

    def log(v: float) -> float:
        return math.log(v) if v > 0 else (-inf if v == 0 else nan)

    def sqrt(v: float) -> float:
        return math.sqrt(v) if v >= 0 else nan

    def periodic(f):  # noqa: ANN001, ANN202
        return lambda v: f(v) if math.isfinite(v) else nan

    return SimpleNamespace(
        pi=math.pi, inf=inf, log=log, sqrt=sqrt, atan=math.atan, fabs=abs,
        sin=periodic(math.sin), cos=periodic(math.cos),
        where=lambda c, a, b: a if c else b, minimum=min, maximum=max,
        isfinite=math.isfinite,
    )  # fmt: skip


def _numpy_namespace() -> SimpleNamespace:
    import numpy as np

    from motorloop.derivation import compiled

    ns = compiled.NUMPY
    return SimpleNamespace(
        **vars(ns), inf=np.inf, where=np.where, minimum=np.minimum, maximum=np.maximum,
        isfinite=np.isfinite,
    )  # fmt: skip


SCALAR = _math_namespace()


@functools.cache
def formulas():  # noqa: ANN202
    """Return the derivation's compiled functions (no lazy attribute look-up per call)."""
    from motorloop.derivation import compiled

    return compiled.load()


@functools.cache
def vector_math() -> SimpleNamespace:
    """Return the NumPy math (imported on first use)."""
    return _numpy_namespace()


def math_of(x) -> SimpleNamespace:  # noqa: ANN001
    """Return the math of ``x``: Python floats (one design: no NumPy call overhead) or arrays."""
    return SCALAR if isinstance(x, float) else vector_math()


def phase_zero(x, phi, t, m=None):  # noqa: ANN001, ANN202
    """Return the upper bound on zeta of a phase requirement: inf if none, 0 if unmeetable.

    ``m`` is the math of ``x`` (default :func:`math_of`), or :func:`_shared_atan`'s.
    """
    compiled = formulas()
    m = m or math_of(x)
    at = m.atan(x)
    theta = phi - m.pi / 2 + at + x * t
    if m is SCALAR or x.size < 4096:
        zeta = compiled.pi_cf_zero_at_phase(x, phi, t, m=m)
    else:
        zeta = _zero_where_needed(x, phi, t, at, theta)
    return m.where(theta <= 0.0, m.inf, m.where(theta >= m.pi / 2, 0.0, zeta))


def _zero_where_needed(x, phi, t, at, theta):  # noqa: ANN001, ANN202
    """Return the derivation's zero on a large array, only where :func:`phase_zero` keeps it.

    Outside 0 < theta < pi/2 the bound is inf or 0 whatever the formula gives, and on a
    search grid that is most points (three in four on a batch's delay bound): its sine,
    cosine and division are skipped there. The kept elements are the same arithmetic on
    the same values (atan(x) passed in), so they match the full evaluation to the bit.
    """
    import numpy as np

    keep = ~((theta <= 0.0) | (theta >= np.pi / 2))  # NaN kept: the formula decides it
    shape = theta.shape
    zeta = np.zeros(shape)

    def kept(v):  # noqa: ANN001, ANN202 - a float broadcasts as it is
        return v if np.ndim(v) == 0 else np.broadcast_to(v, shape)[keep]

    x_k, at_k = kept(x), kept(at)
    m_k = SimpleNamespace(
        **{**vars(vector_math()), "atan": lambda v: at_k if v is x_k else np.arctan(v)}
    )
    zeta[keep] = formulas().pi_cf_zero_at_phase(x_k, kept(phi), kept(t), m=m_k)
    return zeta


def quotient(num: float, den: float) -> float:
    """Return num/den as NumPy divides floats: +-inf, or nan for 0/0, where den is 0."""
    if den != 0.0:
        return num / den
    if num == 0.0 or math.isnan(num):
        return math.nan
    return math.copysign(math.inf, num) * math.copysign(1.0, den)


def hf_bounds(x, eps, h):  # noqa: ANN001, ANN202
    """Return the HF barrier's (upper, lower) bounds on zeta at ``x`` (inf, 0: none)."""
    compiled = formulas()
    m = math_of(x)
    big_a = compiled.pi_cf_hf_a(x, eps, h, m=m)
    big_b = compiled.pi_cf_hf_b(x, eps, h, m=m)
    root = m.sqrt(m.fabs(quotient(big_b, big_a) if m is SCALAR else big_b / big_a))
    upper = m.where(big_a > 0, m.where(big_b >= 0, root, 0.0), m.inf)
    lower = m.where((big_a < 0) & (big_b < 0), root, 0.0)
    return upper, lower


def bounds_at(x, q):  # noqa: ANN001, ANN202
    """Return (uppers, lowers) on zeta at x: [pm, delay, hf], [hf, z_min]."""
    hf_up, hf_lo = hf_bounds(x, q["eps"], q["h"])
    pm, delay = phase_bounds(x, q)
    return [pm, delay, hf_up], [hf_lo, q["zeta_min"]]


def log_gain(x, q, curves=None):  # noqa: ANN001, ANN202
    """Log kappa of the best design at crossover x (-inf where no zeta is feasible).

    ``curves`` are :func:`bounds_at` at ``x`` when the caller has them already.
    """
    compiled = formulas()
    m = math_of(x)
    uppers, lowers = curves if curves is not None else bounds_at(x, q)
    top = m.minimum(m.minimum(m.minimum(uppers[0], uppers[1]), uppers[2]), ZETA_CAP)
    bottom = m.maximum(lowers[0], lowers[1])
    gain = m.log(compiled.pi_cf_gain_at_crossover(x, top, m=m))
    floor = m.maximum(bottom, 1e-300)
    if m is SCALAR:
        ok = (top > 0) & (m.log(top) >= m.log(floor) - 1e-12)
    else:
        ok = (top > 0) & _log_at_least(top, floor)
    return m.where(ok & m.isfinite(gain), gain, -m.inf), top


def _log_at_least(top: np.ndarray, floor: np.ndarray) -> np.ndarray:
    """Return log(top) >= log(floor) - 1e-12, the logs taken only where it is in doubt.

    ``floor`` is positive (or nan). At or above it the answer is yes, below
    floor (1 - 1e-9) no (the log's rounding is far below 1e-12 there); in between, and
    only there, the logs decide as they always did.
    """
    import numpy as np

    if top.size < 4096:  # a design or a few: two logs cost less than the test
        return np.log(top) >= np.log(floor) - 1e-12
    ok = top >= floor
    near = ~ok & (top >= floor * (1.0 - 1e-9))
    if near.any():
        ok[near] = np.log(top[near]) >= np.log(floor[near]) - 1e-12
    return ok


def hf_slack(x, zeta, q):  # noqa: ANN001, ANN202
    """Log eps^2 - log |L(j h)|^2 of the design with crossover x and zero zeta."""
    m = math_of(x)
    x2, h2, z2 = x * x, q["h"] ** 2, zeta * zeta
    ratio = x2 * (x2 + 1) * (h2 + z2) / (h2 * (h2 + 1) * (x2 + z2))
    return 2.0 * m.log(q["eps"]) - m.log(ratio)


def phase_bounds(x, q):  # noqa: ANN001, ANN202
    """Return the PM and the delay spec's upper bounds on zeta at ``x``."""
    m = _shared_atan(x)
    return phase_zero(x, q["phi"], q["t_pm"], m), phase_zero(x, 0.0, q["t_stab"], m)


def _shared_atan(x) -> SimpleNamespace:  # noqa: ANN001
    """Return the math of ``x`` with atan(x) computed once for an array ``x``.

    Both phase bounds, and the derivation's zero formula inside each, take atan of the
    same crossovers: four passes of the slowest ufunc over the search grid become one,
    and every other argument still goes to arctan (the same values, to the bit).
    """
    m = math_of(x)
    if m is SCALAR or x.size < 4096:  # one design's grid: not worth a namespace
        return m
    import numpy as np

    at = np.arctan(x)
    return SimpleNamespace(**{**vars(m), "atan": lambda v: at if v is x else np.arctan(v)})


def phase_bound(which: int, x, q):  # noqa: ANN001, ANN202
    """Return the PM's (``which`` 0) or the delay spec's (1) upper bound on zeta at ``x``."""
    if which == 0:
        return phase_zero(x, q["phi"], q["t_pm"])
    return phase_zero(x, 0.0, q["t_stab"])


def kink(x, q):  # noqa: ANN001, ANN202
    """Return log(PM bound) - log(delay bound): zero where both bind."""
    m = math_of(x)
    pm, delay = phase_bounds(x, q)
    return m.log(pm) - m.log(delay)


def kink_crossover(q):  # noqa: ANN001, ANN202
    """Return the x where the PM and the delay spec bind together (floats raise on 0/0)."""
    compiled = formulas()
    if isinstance(q["phi"], float):
        return compiled.pi_cf_pm_delay_crossover(q["phi"], q["t_pm"], q["t_stab"], m=SCALAR)
    import numpy as np

    with np.errstate(all="ignore"):
        return compiled.pi_cf_pm_delay_crossover(q["phi"], q["t_pm"], q["t_stab"], m=vector_math())


def _meets_hf(which: int):  # noqa: ANN202
    def residual(x, q):  # noqa: ANN001, ANN202
        return hf_slack(x, phase_bound(which, x, q), q)

    return residual


def _meets_zero_bound(which: int):  # noqa: ANN202
    def residual(x, q):  # noqa: ANN001, ANN202
        m = math_of(x)
        return m.log(phase_bound(which, x, q)) - m.log(q["zeta_min"])

    return residual


def _stationary_pm(x, q):  # noqa: ANN001, ANN202
    compiled = formulas()
    return compiled.pi_cf_phase_gain_slope(x, q["phi"], q["t_pm"], m=math_of(x))


def _stationary_delay(x, q):  # noqa: ANN001, ANN202
    compiled = formulas()
    return compiled.pi_cf_phase_gain_slope(x, 0.0, q["t_stab"], m=math_of(x))


def _stationary_hf(x, q):  # noqa: ANN001, ANN202
    compiled = formulas()
    # Only an upper bound (A > 0) can be the one binding spec: kappa grows with zeta.
    m = math_of(x)
    if m is SCALAR and not compiled.pi_cf_hf_a(x, q["eps"], q["h"], m=m) > 0:
        return math.nan
    upper = compiled.pi_cf_hf_a(x, q["eps"], q["h"], m=m) > 0
    return m.where(upper, compiled.pi_cf_hf_gain_slope(x, q["eps"], q["h"], m=m), math.nan)


#: Every equation whose root may be the optimum: the PM/delay crossing; the HF barrier
#: and the zero's bound met along the PM and the delay bounds; the stationary points
#: along the PM, delay and HF bounds.
RESIDUALS = (
    kink,
    _meets_hf(0),
    _meets_hf(1),
    _meets_zero_bound(0),
    _meets_zero_bound(1),
    _stationary_pm,
    _stationary_delay,
    _stationary_hf,
)
#: The upper bounds (0 pm, 1 delay, 2 hf) each residual follows, in RESIDUALS' order.
INVOLVES = ((0, 1), (0,), (1,), (0,), (1,), (0,), (1,), (2,))
