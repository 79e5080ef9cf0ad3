"""The figures of one PI loop on a first-order plant, in Python floats (no NumPy).

The scalar face of :func:`motorloop.optimize.loop_margins.loop_figure_arrays` (the
same compiled expressions of the derivation, the same definitions), for the one-design
closed form, whose certificate recomputes every margin from the loop itself.

The phase crossover needs no scan. With s = jw, arg L + pi of (k1/s)(s + z)/z times
k0 a/(s + a) e^(-s tau) is f(w) = pi/2 + atan(w/z) - atan(w/a) - w tau, f(0+) = pi/2 and
f(pi/tau) < 0, and its slope f'(w) = z/(z^2 + w^2) - a/(a^2 + w^2) - tau vanishes where

    tau u^2 - ((z - a) - tau (z^2 + a^2)) u + a z (z - a) + tau a^2 z^2 = 0,   u = w^2,

so f has at most two stationary points: between them it is monotone, and the first
piece whose end has f <= 0 brackets the first phase crossover, which a safeguarded
Newton (the derivation's slope) polishes.
"""

from __future__ import annotations

import math

from motorloop.controller import PIController
from motorloop.model import FirstOrderPlant
from motorloop.optimize.closed_form_curves import SCALAR, formulas
from motorloop.optimize.loop_margins import LoopFigures
from motorloop.specs import Specs

__all__ = [
    "normalised_gain_margin_db",
    "phase_crossover_rad_s",
    "pi_loop_figures",
    "stationary_phase_rad_s",
]


def pi_loop_figures(plant: FirstOrderPlant, pi: PIController, specs: Specs) -> LoopFigures:
    """Return the figures of ``pi`` on ``plant`` as ``specs`` measures them, in floats.

    :func:`motorloop.optimize.loop_margins.loop_figures` without NumPy: gain crossover
    and PM (closed form), GM at the first phase crossover (inf, and a nan crossover,
    without a loop delay), the delay margin with the plant's own dead time, |L| at the
    HF barrier and the step's actuation energy.

    Loops beyond the floats' range (a phase crossover past 1e154 rad/s) are
    evaluated by the array engine instead.

    Examples
    --------
    >>> f = pi_loop_figures(FirstOrderPlant(2.5, 5.0), PIController(10.0, 8.0), Specs())
    >>> round(f.crossover_rad_s, 3), f.gain_margin_db
    (16.607, inf)
    """
    try:
        return _figures(plant, pi, specs)
    except (OverflowError, ZeroDivisionError, ValueError):  # beyond floats' range: arrays
        from motorloop.optimize.loop_margins import loop_figures

        return loop_figures(plant, pi, specs)


def _figures(plant: FirstOrderPlant, pi: PIController, specs: Specs) -> LoopFigures:
    compiled, m = formulas(), SCALAR
    k0, a, k1, z, theta = plant.k0, plant.a, pi.k1, pi.z, plant.delay_s
    in_loop = specs.loop_delay_s(theta)
    wc = compiled.loop_crossover(k0, a, k1, z, m=m)
    pm = math.pi + compiled.loop_phase(k0, a, k1, z, wc, in_loop, m=m)
    own = math.pi + compiled.loop_phase(k0, a, k1, z, wc, theta, m=m)
    w180, gm = math.nan, math.inf
    if in_loop > 0.0 and math.isfinite(k1):
        w180 = phase_crossover_rad_s(k0, a, k1, z, in_loop)
        if math.isfinite(w180):
            gm = -20.0 * math.log10(compiled.loop_magnitude(k0, a, k1, z, w180, m=m))
    return LoopFigures(
        crossover_rad_s=wc,
        phase_margin_deg=math.degrees(pm),
        gain_margin_db=gm,
        phase_crossover_rad_s=w180,
        delay_margin_s=max(own, 0.0) / wc,
        hf_gain_db=compiled.loop_hf_gain_db(k0, a, k1, z, specs.hf_factor, m=m),
        energy_v2_s=compiled.pi_step_energy(k0, a, k1, z, m=m),
    )


def normalised_gain_margin_db(kappa: float, zeta: float, delay: float) -> float:
    """GM in dB of the normalised loop (k0 = a = 1) with gain kappa, zero zeta, delay T."""
    try:
        w180 = phase_crossover_rad_s(1.0, 1.0, kappa, zeta, delay)
        if not math.isfinite(w180):
            return math.inf
        return -20.0 * math.log10(formulas().loop_magnitude(1.0, 1.0, kappa, zeta, w180, m=SCALAR))
    except (OverflowError, ZeroDivisionError, ValueError):  # beyond floats' range: arrays
        from motorloop.optimize.loop_margins import loop_figure_arrays

        loop = loop_figure_arrays(1.0, 1.0, kappa, zeta, delay, Specs(), samples=2000)
        return float(loop.gain_margin_db)


def stationary_phase_rad_s(a: float, z: float, tau: float) -> list[float]:
    """Return the w > 0 where d arg L/dw = 0 (the quadratic in w^2 above), ascending."""
    big_b = (z - a) - tau * (z * z + a * a)
    big_c = a * z * (z - a) + tau * a * a * z * z
    disc = big_b * big_b - 4.0 * tau * big_c
    if tau <= 0.0 or disc < 0.0:
        return []
    q = 0.5 * (big_b + math.copysign(math.sqrt(disc), big_b))
    roots = [q / tau, big_c / q] if q != 0.0 else []
    return sorted(math.sqrt(u) for u in roots if u > 0.0 and math.isfinite(u))


def phase_crossover_rad_s(k0: float, a: float, k1: float, z: float, tau: float) -> float:
    """Return the first w > 0 with arg L(jw) = -pi (nan without a delay: there is none).

    :func:`motorloop.optimize.loop_margins.phase_crossovers` of one loop.
    """
    if not (tau > 0.0 and math.isfinite(math.pi / tau)):
        return math.nan
    compiled, m = formulas(), SCALAR

    def f(w: float) -> float:
        return compiled.loop_phase(k0, a, k1, z, w, tau, m=m) + math.pi

    top = math.pi / tau
    lo = 0.0

    def slope(w: float) -> float:
        return compiled.loop_phase_slope(k0, a, k1, z, w, tau, m=m)

    for end in [*(w for w in stationary_phase_rad_s(a, z, tau) if w < top), top]:
        if f(end) <= 0.0:
            return _newton(f, slope, lo, end)
        lo = end
    return math.nan


def _newton(f, slope, lo: float, hi: float) -> float:  # noqa: ANN001
    """Safeguarded Newton for the root of a monotone ``f`` with f(lo) > 0 >= f(hi)."""
    w = math.sqrt(lo * hi) if lo > 0.0 else 0.5 * hi
    for _ in range(100):
        value = f(w)
        if value == 0.0:
            return w
        lo, hi = (w, hi) if value > 0.0 else (lo, w)
        step = w - value / slope(w)
        new = step if lo < step < hi else (math.sqrt(lo * hi) if lo > 0.0 else 0.5 * hi)
        if abs(new - w) <= 1e-15 * w:
            return new
        w = new
    return w
