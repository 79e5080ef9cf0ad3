"""Synthesis for the second-order motor model with the armature inductance kept.

G(s) = Kn / (J L s^2 + (J R + L b) s + (Ke Kn + R b)) = k0 p1 p2 / ((s + p1)(s + p2)),
the derivation's full model (:meth:`MotorParameters.full_coefficients`). The loop is
the first-order loop with pole p1 times the lag p2/(s + p2): |L| is still strictly
decreasing (a product of decreasing factors), so the crossover is unique and the HF
spec is still one frequency, but the crossover has no closed form. It becomes a
decision variable with the equality |L(j w_c)| = 1, as does the frequency w_g where
|L| = 10^(-gm/20) for the gain margin. Units are normalised by p1, variables are logs.
The HF barrier sits at hf_factor a, with a the lab's first-order pole of the motor.

A complex pole pair (:class:`~motorloop.model.UnderdampedPlant`, or a motor whose L/R is
comparable to J/b) breaks that argument: the resonance can lift |L| back above 1, so
the crossover need not be unique. Such a plant is designed by a search over the zero with
the margin engine, over every crossover, as its constraint (:func:`_design_resonant`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from motorloop.controller import PIController
from motorloop.errors import InfeasibleSpecsError, ParameterError, SolverError
from motorloop.model import (
    FirstOrderPlant,
    MotorParameters,
    SecondOrderPlant,
    UnderdampedPlant,
    natural_form,
)
from motorloop.optimize.encode import Objective
from motorloop.optimize.layout import Layout
from motorloop.optimize.loop_margins import LoopFigures, violated
from motorloop.optimize.result import PIDesign
from motorloop.optimize.solve import ACCEPTED_STATUSES, ACTIVE_TOL, FEASIBILITY_TOL
from motorloop.specs import SPEC_NAMES, Specs, db_to_ln, delay_margin_s

__all__ = ["design_full", "full_figures", "full_poles", "has_complex_poles", "FullPlant"]

_NAMES = SPEC_NAMES


#: The plants this module designs for: the motor's constants, or a second-order model.
FullPlant = MotorParameters | SecondOrderPlant | UnderdampedPlant


def has_complex_poles(motor: FullPlant) -> bool:
    """Whether the plant's two poles are a complex pair (designed by :func:`_design_resonant`)."""
    poles = motor.full_poles_rad_s()
    return len(poles) == 2 and poles[0].imag != 0.0


def full_poles(motor: FullPlant) -> tuple[float, float, float]:
    """Return (k0, p1, p2): the static gain and the two real poles' *speeds*, p1 <= p2, rad/s.

    This module writes G = k0 p1 p2/((s + p1)(s + p2)), so its p1, p2 are the negated
    poles of :meth:`MotorParameters.full_poles_rad_s` (the one home, whose convention is
    the derivation's, G = k0 p1 p2/((s - p1)(s - p2))).

    Raises
    ------
    ParameterError
        If the inductance is zero (use the first-order design) or the poles are complex.
    """
    num, (d2, d1, d0) = motor.full_coefficients()
    if d2 <= 0.0:
        raise ParameterError("the motor has L = 0: its model is first order; use design_pi")
    disc = d1 * d1 - 4.0 * d2 * d0
    poles = motor.full_poles_rad_s()
    if disc <= 0.0 or len(poles) != 2:
        raise ParameterError(
            f"the full motor model has complex poles (discriminant {disc:.3g}); "
            "synthesis supports real poles only"
        )
    return num[0] / d0, -poles[0].real, -poles[1].real


def _mag_log(m: Any, c: Any, kappa: Any, zeta: Any, w: Any, r: Any) -> Any:
    return m.log(c.loop_magnitude(1.0, 1.0, kappa, zeta, w, m=m)) + m.log(
        c.plant_magnitude(1.0, r, w, m=m)
    )


def _phase(m: Any, c: Any, kappa: Any, zeta: Any, w: Any, tau: Any, r: Any) -> Any:
    return c.loop_phase(1.0, 1.0, kappa, zeta, w, tau, m=m) + c.lag_phase(r, w, m=m)


#: The NLP's decision variables: logs of kappa = k0 k1/p1, zeta = z/p1 and of the two
#: frequencies w_c/p1 (|L| = 1) and w_g/p1 (|L| = 1/gm).
VARIABLES = Layout(("log_kappa", "log_zeta", "log_wc", "log_wg"))
#: Its parameters: the pole ratio p2/p1, the specs (tightened) in solver units, the HF
#: barrier's frequency / p1, the normalised delays of the PM, GM and stability checks, and
#: the objective's weight on the crossover (1 - it on k1).
PARAMETERS = Layout(
    ("r", "pm_req", "log_gm", "log_eps", "w_hf", "t_pm", "t_gm", "t_stab", "w_crossover")
)
#: Its constraints: the four specs (>= 0, SPEC_NAMES order), then the two equalities.
CONSTRAINTS = Layout((*SPEC_NAMES, "crossover", "gain_level"))


@functools.cache
def _solver() -> Any:
    import casadi as ca

    from motorloop.derivation import compiled as c

    m = c.CASADI
    x, v = VARIABLES.symbols("x")
    p, q = PARAMETERS.symbols("p")
    kappa, zeta = ca.exp(v["log_kappa"]), ca.exp(v["log_zeta"])
    wc, wg, r = ca.exp(v["log_wc"]), ca.exp(v["log_wg"]), q["r"]
    g = {
        "pm": _phase(m, c, kappa, zeta, wc, q["t_pm"], r) + ca.pi - q["pm_req"],
        "hf": q["log_eps"] - _mag_log(m, c, kappa, zeta, q["w_hf"], r),
        "delay": _phase(m, c, kappa, zeta, wc, q["t_stab"], r) + ca.pi,
        "gm": _phase(m, c, kappa, zeta, wg, q["t_gm"], r) + ca.pi,
        "crossover": _mag_log(m, c, kappa, zeta, wc, r),
        "gain_level": _mag_log(m, c, kappa, zeta, wg, r) + q["log_gm"],
    }
    w = q["w_crossover"]
    f = -(1.0 - w) * v["log_kappa"] - w * v["log_wc"]
    from motorloop.optimize.problem import _SOLVER_OPTIONS

    nlp = {"x": x, "p": p, "f": f, "g": ca.vertcat(*(g[name] for name in CONSTRAINTS))}
    return ca.nlpsol("pi_design_full", "ipopt", nlp, _ipopt()), ca.nlpsol(
        "pi_design_full_sqp", "sqpmethod", nlp, _SOLVER_OPTIONS
    )


def _ipopt() -> dict[str, Any]:
    from motorloop.optimize.problem import _IPOPT_OPTIONS

    return _IPOPT_OPTIONS


def _crossing(mag_log: Any, lo: float = 1e-9, hi: float = 1e9) -> float:
    for _ in range(200):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if mag_log(mid) > 0 else (lo, mid)
    return math.sqrt(lo * hi)


def design_full(
    motor: FullPlant,
    specs: Specs | None = None,
    *,
    objective: Objective | str = Objective.KI,
    safety: float = 0.0,
    dead_time_s: float = 0.0,
) -> PIDesign:
    """Design the PI controller for the full second-order motor model.

    ``motor`` is a :class:`MotorParameters` (its inductance kept), a measured
    :class:`SecondOrderPlant`, or an :class:`UnderdampedPlant`; each gives its two poles
    and the first-order reduction the HF spec is placed against. Real poles: starts
    from the first-order design of the same motor (the guide's reduction), solves with
    IPOPT then polishes with SQP, and verifies every spec on the full model with the
    exact delay (a dense phase scan for the gain margin). A complex pair: the
    search over the zero with the margin engine as the constraint (:func:`_design_resonant`).

    Raises
    ------
    ParameterError
        For L = 0, or an objective other than ki/crossover (ki only for a complex pair).
    SolverError
        If no start converges to a design that meets every spec.
    """
    from motorloop.optimize.design import design_pi

    specs, objective = specs or Specs(), Objective(objective)
    if objective is Objective.ENERGY:
        raise ParameterError("the energy objective is defined for the first-order model only")
    if has_complex_poles(motor):
        return _design_resonant(motor, specs, objective, safety, dead_time_s)
    k0, p1, p2 = full_poles(motor)
    reduced = motor.first_order()
    first = design_pi(FirstOrderPlant(k0, p1, dead_time_s), specs, safety=safety)
    p = _params(specs, safety, p1, p2, reduced.a, dead_time_s, objective)
    candidates = []
    for shrink in (0.0, 0.5, 1.5, 3.0):
        x0 = _start(
            first.k1 * math.exp(-shrink), first.z, k0, p1, p2, float(p[PARAMETERS["log_gm"]])
        )
        for solver in _solver():
            found = _candidate(solver, x0, p)
            if found is not None:
                candidates.append(found)
                x0 = found.x.tolist()
    for found in sorted(candidates, key=lambda c: c.objective):
        pi = _controller(VARIABLES.unpack(found.x), k0, p1)
        figures = full_figures(motor, pi, specs, dead_time_s)
        if violated(figures, specs, safety, _CHECK_TOL):
            continue  # the solver's optimum fails the independent check: never a design
        slack, mult = CONSTRAINTS.unpack(found.g), CONSTRAINTS.unpack(found.multipliers)
        binding = tuple(n for n in _NAMES if slack[n] <= ACTIVE_TOL)
        return PIDesign(
            plant=motor,
            specs=specs,
            controller=pi,
            objective=objective,
            safety=safety,
            figures=figures,
            binding=binding,
            multipliers={n: mult[n] for n in binding},
            status=found.status,
            iterations=found.iterations,
        )
    raise SolverError(_no_design_message(candidates, motor, specs, safety, dead_time_s, p1, k0))


def _controller(v: dict[str, float], k0: float, p1: float) -> PIController:
    """Return the PI of a solution: k1 = kappa p1/k0, z = zeta p1."""
    return PIController(k1=math.exp(v["log_kappa"]) * p1 / k0, z=math.exp(v["log_zeta"]) * p1)


#: Bounds on the normalised log variables (kappa, zeta, w_c/p1, w_g/p1). e^20 spans any
#: motor's loop by far and keeps every exp finite, so an iterate that runs away stops at
#: a bound and is refused, instead of overflowing into a NaN that looked feasible.
_LOG_BOUND = 20.0
#: The independent check's slack: deg on PM, dB on GM and HF, relative on the delay.
_CHECK_TOL = 1e-6


@dataclass(frozen=True, slots=True)
class _Candidate:
    """A converged, feasible solve in solver units (checked by the margins before use)."""

    objective: float
    x: np.ndarray
    g: np.ndarray
    multipliers: np.ndarray
    status: str
    iterations: int


def _candidate(solver: Any, x0: list[float], p: np.ndarray) -> _Candidate | None:
    """Solve from ``x0``; return the point if it converged and is feasible, else None."""
    out = solver(
        x0=x0,
        p=p,
        lbx=[-_LOG_BOUND] * len(VARIABLES),
        ubx=[_LOG_BOUND] * len(VARIABLES),
        lbg=[0.0] * len(CONSTRAINTS),
        ubg=[np.inf if n in _NAMES else 0.0 for n in CONSTRAINTS],
    )
    stats = solver.stats()
    if not stats["success"] and stats["return_status"] not in ACCEPTED_STATUSES:
        return None
    x = np.asarray(out["x"], dtype=float).ravel()
    g = np.asarray(out["g"], dtype=float).ravel()
    f = float(out["f"])
    finite = np.all(np.isfinite(x)) and np.all(np.isfinite(g)) and math.isfinite(f)
    inside = finite and np.all(np.abs(x) < _LOG_BOUND - 1e-6)
    named = CONSTRAINTS.unpack(g)
    specs_met = all(named[n] >= -FEASIBILITY_TOL for n in _NAMES)
    levels_met = all(abs(named[n]) <= 1e-9 for n in ("crossover", "gain_level"))
    feasible = bool(inside) and specs_met and levels_met
    if not feasible:
        return None
    lam = np.abs(np.asarray(out["lam_g"], dtype=float).ravel())
    return _Candidate(f, x, g, lam, str(stats["return_status"]), int(stats["iter_count"]))


def _no_design_message(candidates, motor, specs, safety, theta, p1, k0) -> str:  # noqa: ANN001
    if not candidates:
        return (
            "no start converged to a design meeting every spec on the full model "
            "(a solver failure: relax the specs or report it)"
        )
    best = min(candidates, key=lambda c: c.objective)
    pi = _controller(VARIABLES.unpack(best.x), k0, p1)
    missed = violated(full_figures(motor, pi, specs, theta), specs, safety, _CHECK_TOL)
    return (
        f"the solver's best design on the full model misses {', '.join(missed)} "
        "when its figures are recomputed (a solver failure, not a design: please report it)"
    )


def _params(specs, safety, p1, p2, a_lab, theta, objective) -> np.ndarray:  # noqa: ANN001
    tight = specs.tightened(safety)
    in_loop = specs.loop_delay_s(theta)
    return PARAMETERS.pack(
        r=p2 / p1,
        pm_req=math.radians(tight.pm_deg),
        log_gm=db_to_ln(tight.gm_db),
        log_eps=db_to_ln(tight.hf_gain_db),
        w_hf=specs.hf_factor * a_lab / p1,
        t_pm=p1 * in_loop,
        t_gm=p1 * in_loop,
        t_stab=p1 * (theta + tight.delay_s),
        w_crossover=1.0 if objective is Objective.CROSSOVER else 0.0,
    )


def _start(k1, z, k0, p1, p2, log_gm) -> list[float]:  # noqa: ANN001
    from motorloop.derivation import compiled as c

    ns, r = c.NUMPY, p2 / p1
    kappa, zeta = k0 * k1 / p1, z / p1

    def mag(w: float, scale: float) -> float:
        return float(_mag_log(ns, c, kappa * scale, zeta, w, r))

    wc = _crossing(lambda w: mag(w, 1.0))
    wg = _crossing(lambda w: mag(w, math.exp(log_gm)))
    logs = {"log_kappa": kappa, "log_zeta": zeta, "log_wc": wc, "log_wg": wg}
    return VARIABLES.pack(**{k: math.log(x) for k, x in logs.items()}).tolist()


def full_figures(
    motor: FullPlant,
    pi: PIController,
    specs: Specs,
    dead_time_s: float = 0.0,
) -> LoopFigures:
    """Figures of ``pi`` on the full model, with complex arithmetic and the exact delay."""
    num, den = motor.full_coefficients()
    in_loop = specs.loop_delay_s(dead_time_s)

    def loop(w: Any, tau: float) -> Any:
        s = 1j * np.asarray(w, dtype=float)
        return (pi.kp + pi.k1 / s) * num[0] / np.polyval(den, s) * np.exp(-s * tau)

    def phase(w: Any, tau: float) -> Any:
        return np.unwrap(np.angle(loop(w, 0.0))) - np.asarray(w) * tau

    wc = _crossing(lambda w: math.log(abs(loop(w, 0.0))))
    grid = np.geomspace(wc * 1e-6, wc * 1e6, 200001)
    ph = phase(grid, in_loop)
    below = np.flatnonzero(ph <= -math.pi)
    w180 = math.nan
    if below.size:
        lo, hi = float(grid[max(below[0] - 1, 0)]), float(grid[below[0]])
        for _ in range(100):
            mid = math.sqrt(lo * hi)
            inner = np.geomspace(wc * 1e-6, mid, 4001)
            lo, hi = (mid, hi) if phase(inner, in_loop)[-1] > -math.pi else (lo, mid)
        w180 = math.sqrt(lo * hi)
    gm = -20 * math.log10(abs(loop(w180, 0.0))) if below.size else math.inf
    pm = math.pi + float(np.interp(wc, grid, ph))
    own = math.pi + float(np.interp(wc, grid, phase(grid, dead_time_s)))
    hf = 20 * math.log10(abs(loop(specs.hf_factor * motor.first_order().a, 0.0)))
    return LoopFigures(wc, math.degrees(pm), gm, w180, delay_margin_s(own, wc), hf, math.nan)


def _design_resonant(
    motor: FullPlant, specs: Specs, objective: Objective, safety: float, dead_time_s: float
) -> PIDesign:
    """Design on a complex pole pair with the margin engine itself as the constraint.

    The loop's plant is the motor's full model with ``dead_time_s`` (an
    :class:`UnderdampedPlant`). At a fixed zero z every spec holds for small k1 and is
    lost, one after another, as k1 grows, so ki = k1 has a largest feasible value
    k1_max(z), found by bisection in ln k1 with the exact figures (every crossover,
    :func:`~motorloop.optimize.pid_figures.exact_figures`). The design maximises
    k1_max over ln z: a scan of 13 points over [min(wn, a)/100, 100 max(wn, a)], then
    SciPy's bounded Brent search between the best point's neighbours, then k1 to a
    relative 1e-9. Every controller it returns was found feasible by the exact engine.
    (A frequency-grid NLP is conservative here: its GM rows near a sharp resonance hold
    points that are not phase crossovers, and it settled on z 50 times too large.)
    """
    from scipy.optimize import minimize_scalar

    from motorloop.optimize.pid_figures import at_edge, exact_figures, misses

    if objective is not Objective.KI:
        raise ParameterError(
            f"the {objective.value} objective needs real poles; this plant has a complex "
            "pair: use the ki objective"
        )
    plant = (
        motor.delayed(dead_time_s)
        if isinstance(motor, MotorParameters)
        else replace(motor, delay_s=dead_time_s)
    )
    reduced = motor.first_order()  # the guide's a: where the barrier is, as lab_pole_rad_s
    barrier = specs.hf_factor * reduced.a
    wn, _ = natural_form(plant)

    def feasible(k1: float, z: float) -> bool:  # strictly: every bound met with no slack
        exact = exact_figures(plant, PIController(k1, z), specs, barrier_rad_s=barrier)
        return not misses(exact, specs, safety, 0.0)

    guess = 0.1 * reduced.a / reduced.k0

    def k1_max(z: float, rel: float) -> float:
        lo = guess
        while not feasible(lo, z):
            lo /= 8.0
            if lo < guess * 1e-12:
                return 0.0
        hi = 8.0 * lo
        while feasible(hi, z):
            lo, hi = hi, 8.0 * hi
            if hi > guess * 1e12:
                return lo
        while hi / lo > 1.0 + rel:
            mid = math.sqrt(lo * hi)
            lo, hi = (mid, hi) if feasible(mid, z) else (lo, mid)
        return lo

    log_z = np.linspace(math.log(min(wn, reduced.a) / 100), math.log(100 * max(wn, reduced.a)), 13)
    scan = [k1_max(math.exp(lz), 1e-2) for lz in log_z]
    best = int(np.argmax(scan))
    if scan[best] <= 0.0:
        raise InfeasibleSpecsError(
            "no PI meets the specs on this plant's complex pole pair "
            f"(wn = {wn:.4g} rad/s) at any zero: relax them",
            conflicting=("pm",),
        )
    bounds = (log_z[max(best - 1, 0)], log_z[min(best + 1, len(log_z) - 1)])
    found = minimize_scalar(
        lambda lz: -k1_max(math.exp(lz), 1e-6), bounds=bounds, method="bounded",
        options={"xatol": 1e-4},
    )  # fmt: skip
    z = math.exp(found.x) if -found.fun >= scan[best] else math.exp(log_z[best])
    pi = PIController(k1_max(z, 1e-9), z)
    exact = exact_figures(plant, pi, specs, barrier_rad_s=barrier)
    if misses(exact, specs, safety, 0.0):  # bisection returns feasible points only
        raise SolverError("the exact search returned a PI that misses a spec: please report it")
    return PIDesign(
        plant=motor,
        specs=specs,
        controller=pi,
        objective=objective,
        safety=safety,
        figures=exact.figures,
        binding=tuple(n for n in _NAMES if n in at_edge(exact, specs, safety)),
        multipliers={},
        status="Search_Converged",
        iterations=int(found.nfev),
        method="exact search (complex poles)",
    )
