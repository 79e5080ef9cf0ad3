"""The exact figures of any controller on any plant, as a design's gate measures them.

Every figure comes from the margin engine on the design's :class:`~motorloop.loop.Loop`
(:func:`motorloop.verify.loop_engine.loop_margins`, every crossover taken), the HF
figure from :func:`~motorloop.verify.loop_engine.hf_gain_db` (the largest |L| beyond the
barrier), Ms and the disk margin from the sensitivity engines, and the step's actuation
energy from a Lyapunov equation. The PID designer's gate, and the comparison with the PI.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from motorloop.loop import ControllerKind, Loop, PlantKind
from motorloop.optimize.loop_margins import LoopFigures, violated
from motorloop.specs import Semantics, Specs

__all__ = [
    "ExactFigures",
    "exact_figures",
    "misses",
    "at_edge",
    "EDGE_SPECS",
    "step_energy_v2_s",
    "control_peak_v",
]


@dataclass(frozen=True, slots=True)
class ExactFigures:
    """A loop's figures against the specs: the four hard specs', then Ms and the disk margin."""

    figures: LoopFigures
    """Crossover, PM, GM, phase crossover, delay margin, HF gain and step energy."""
    stable: bool
    """Whether the closed loop (its own delay in it) is stable."""
    sensitivity_peak: float
    """Ms on the loop the semantics measures (nan when not asked)."""
    disk_alpha: float
    """The balanced disk margin's alpha on that loop (nan when not asked)."""


def exact_figures(
    plant: PlantKind, controller: ControllerKind, specs: Specs, *, barrier_rad_s: float
) -> ExactFigures:
    """Return the figures of ``controller`` on ``plant`` as ``specs`` measures them.

    PM, GM and the crossover are measured with the loop's own delay (and the tolerated
    delay under the robust semantics); the delay margin with its own delay. The HF figure
    is the largest |L| beyond ``barrier_rad_s``.
    """
    from motorloop.verify.disk import disk_margin
    from motorloop.verify.loop_engine import hf_gain_db, loop_margins, rational_loop
    from motorloop.verify.sensitivity import sensitivity_peaks

    loop = Loop(plant, controller)
    extra = specs.delay_s if specs.semantics is Semantics.ROBUST else 0.0
    measured, own = loop_margins(loop, extra_delay_s=extra), loop_margins(loop)
    stable = bool(getattr(own, "stable", own.delay_margin_s > 0.0))
    spec_loop = rational_loop(loop, extra_delay_s=extra)
    ms = math.nan if specs.ms_max is None else sensitivity_peaks(spec_loop).sensitivity_peak
    alpha = math.nan if specs.disk_margin_min is None else disk_margin(spec_loop).alpha
    figures = LoopFigures(
        crossover_rad_s=measured.gain_crossover_rad_s,
        phase_margin_deg=measured.phase_margin_deg,
        gain_margin_db=measured.gain_margin_db,
        phase_crossover_rad_s=measured.phase_crossover_rad_s,
        delay_margin_s=own.delay_margin_s,
        hf_gain_db=hf_gain_db(loop, barrier_rad_s=barrier_rad_s),
        energy_v2_s=step_energy_v2_s(plant, controller),
    )
    return ExactFigures(figures, stable, float(ms), float(alpha))


#: The specs :func:`at_edge` judges, in its order.
EDGE_SPECS = ("pm", "gm", "hf", "delay", "ms", "disk")


def at_edge(exact: ExactFigures, specs: Specs, safety: float) -> tuple[str, ...]:
    """Return the specs (tightened by ``safety``) whose exact figure sits on its bound.

    A solver's multiplier can mark a grid row where the spec itself has room (the big-M
    rows near a crossover); a spec binds when the exact figure is on its bound: within
    1e-3 deg or dB, or 1e-4 relative for the delay, Ms and the disk margin.
    """
    s, f = specs.tightened(safety), exact.figures
    edge = {
        "pm": abs(f.phase_margin_deg - s.pm_deg) < 1e-3,
        "gm": abs(f.gain_margin_db - s.gm_db) < 1e-3,
        "hf": abs(f.hf_gain_db - s.hf_gain_db) < 1e-3,
        "delay": abs(f.delay_margin_s - s.delay_s) <= 1e-4 * s.delay_s,
        "ms": s.ms_max is not None and abs(exact.sensitivity_peak - s.ms_max) < 1e-4 * s.ms_max,
        "disk": s.disk_margin_min is not None
        and abs(exact.disk_alpha - s.disk_margin_min) < 1e-4 * s.disk_margin_min,
    }
    return tuple(name for name in EDGE_SPECS if edge[name])


def misses(exact: ExactFigures, specs: Specs, safety: float, tol: float = 1e-7) -> list[str]:
    """Return the specs (tightened by ``safety``) that ``exact`` misses; "stability" first."""
    out = [] if exact.stable else ["stability"]
    out += violated(exact.figures, specs, safety, tol)
    if specs.ms_max is not None and not exact.sensitivity_peak <= specs.ms_max * (1 + tol):
        out.append("ms")
    if specs.disk_margin_min is not None and not exact.disk_alpha >= specs.disk_margin_min * (
        1 - tol
    ):
        out.append("disk")
    return out


def _reference_to_u(plant: PlantKind, controller: ControllerKind) -> tuple[np.ndarray, np.ndarray]:
    """Return (num, den) of u/r = F/(1 + K G), delay-free, the integrators' s cancelled.

    F is the controller's setpoint path (the PI's K; a PID's b kp + ki/s + c kd s/(tf s + 1)).
    """
    from motorloop.loop import plant_coefficients

    gn, gd = (np.asarray(c, dtype=float) for c in plant_coefficients(plant))
    kn, kd_ = (np.asarray(c, dtype=float) for c in controller.coefficients())
    fn, fd = _setpoint(controller)
    # F/(1 + KG) = fn kd gd / (fd (kd gd + kn gn))
    closed = np.polyadd(np.polymul(kd_, gd), np.polymul(kn, gn))
    num = np.polymul(np.polymul(fn, kd_), gd)
    den = np.polymul(fd, closed)
    while num.size > 1 and den.size > 1 and num[-1] == 0.0 and den[-1] == 0.0:
        num, den = num[:-1], den[:-1]
    return np.trim_zeros(num, "f"), np.trim_zeros(den, "f")


def _stable(den: np.ndarray) -> bool:
    return bool(np.all(np.roots(den).real < 0.0))


def step_energy_v2_s(plant: PlantKind, controller: ControllerKind) -> float:
    """Return int (u - u_inf)^2 dt in V^2 s of a unit reference step, delay-free loop.

    The integral is the H2 norm of E(s) = (u/r - 1/G(0))/s, u/r = F/(1 + K G)
    (:func:`_reference_to_u`), by the controllability Gramian. ``inf`` when the closed
    loop is unstable or E is not strictly proper (c kd > 0 with tf = 0).
    """
    from scipy import linalg

    from motorloop.loop import plant_coefficients

    gn, gd = plant_coefficients(plant)
    num, den = _reference_to_u(plant, controller)
    num = np.trim_zeros(np.polysub(num, den * (gd[-1] / gn[-1])), "f")
    # E = num/(den s): num has a root at 0 (u settles at 1/G(0)); remove it with the s.
    if num.size == 0:
        return 0.0
    num = num[:-1] if abs(num[-1]) <= 1e-9 * np.max(np.abs(num)) else num
    if num.size >= den.size or not _stable(den):
        return math.inf
    a, b, c = _companion(num / den[0], den / den[0])
    gram = linalg.solve_continuous_lyapunov(a, -b @ b.T)
    return float((c @ gram @ c.T).item())


def control_peak_v(plant: PlantKind, controller: ControllerKind, crossover_rad_s: float) -> float:
    """Return max |u| in V of a unit reference step, unsaturated, delay-free loop.

    The exact step response of u/r = F/(1 + K G), its jump at t = 0+ included, on 4000
    points over 20/w_c (at least 10 time constants of the slowest closed-loop pole).
    ``inf`` for an unstable loop or an improper u/r (c kd > 0 with tf = 0: an impulse).
    """
    from scipy import linalg

    num, den = _reference_to_u(plant, controller)
    if num.size > den.size or not _stable(den):
        return math.inf
    num, den = num / den[0], den / den[0]
    direct = num[0] if num.size == den.size else 0.0
    rest = np.trim_zeros(np.polysub(num, direct * den), "f") if direct else num
    if den.size == 1 or rest.size == 0:
        return abs(float(direct))
    a, b, c = _companion(rest, den)
    slowest = float(np.min(np.abs(np.roots(den).real)))
    w = crossover_rad_s if math.isfinite(crossover_rad_s) and crossover_rad_s > 0 else slowest
    span = max(20.0 / w, 10.0 / slowest)
    phi = linalg.expm(a * (span / 4000))
    gamma = np.linalg.solve(a, (phi - np.eye(a.shape[0])) @ b)
    x, peak = np.zeros((a.shape[0], 1)), abs(float(direct))
    for _ in range(4000):
        x = phi @ x + gamma
        peak = max(peak, abs(float((c @ x).item() + direct)))
    return peak


def _companion(num: np.ndarray, den: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (A, B, C) of the strictly proper num/den (den monic), controllable form."""
    n = den.size - 1
    a = np.zeros((n, n))
    a[:-1, 1:] = np.eye(n - 1)
    a[-1, :] = -den[:0:-1]
    b = np.zeros((n, 1))
    b[-1, 0] = 1.0
    c = np.zeros((1, n))
    c[0, : num.size] = num[::-1]
    return a, b, c


def _setpoint(controller: ControllerKind) -> tuple[np.ndarray, np.ndarray]:
    from motorloop.pid import PIDController

    coefficients = (
        controller.setpoint_coefficients()
        if isinstance(controller, PIDController)
        else controller.coefficients()
    )
    return tuple(np.asarray(c, dtype=float) for c in coefficients)  # type: ignore[return-value]
