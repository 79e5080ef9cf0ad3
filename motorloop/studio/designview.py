"""What the designer page shows, computed by motorloop's engines (the page computes nothing).

One call, :func:`design_view`, turns (plant, controller, specs) into every figure of the
designer: the Bode diagram of K G with the requisite-iv barrier, the margins from the
exact-delay margin engine (:func:`motorloop.verify.margins`), the Nyquist curve, the
closed-loop step of y and u (:func:`motorloop.verify.simulate`), the root locus in k1
with the loop's delay (:func:`motorloop.studio.locus.loop_locus`) and the pass/fail
table of the specs
(:func:`motorloop.verify.verify_design` on the nominal plant, lab or robust semantics).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from motorloop.controller import PIController
from motorloop.model import FirstOrderPlant
from motorloop.pid import PIDController
from motorloop.specs import Semantics, Specs
from motorloop.studio.locus import LoopLocus

__all__ = [
    "DesignView",
    "PageMessage",
    "controller_message",
    "design_view",
    "locus_message",
    "loop_in_view",
    "page_values",
    "series",
    "step_marks",
    "step_window_s",
    "view_locus",
]

#: Bode and Nyquist frequencies per decade span; enough for a smooth curve on screen.
_POINTS = 400


@dataclass(frozen=True, slots=True)
class DesignView:
    """Every figure of the designer page for one design."""

    plant: FirstOrderPlant
    """The model the loop is closed on (its dead time is in the loop)."""
    controller: PIController | PIDController
    """K(s) = (k1/s)(s + z)/z, or a PID kp + ki/s + kd s/(tf s + 1)."""
    specs: Specs
    """The specs and their semantics."""
    margins: Any
    """:class:`motorloop.verify.Margins` of the loop the semantics measures."""
    frequency_rad_s: np.ndarray
    """Bode and Nyquist frequencies."""
    magnitude_db: np.ndarray
    """20 log10 |K G(jw)|."""
    phase_deg: np.ndarray
    """arg K G(jw), unwrapped, deg (the measured delay included)."""
    barrier_rad_s: float
    """Where requisite iv's barrier starts, hf_factor a."""
    step: Any
    """:class:`motorloop.verify.SimulationResult` of a reference step."""
    locus: LoopLocus
    """The root locus in k1 (a PID's k1 = ki, its ratios held), the loop's delay exact."""
    poles: np.ndarray
    """Closed-loop poles of the design (delay-free rational part)."""
    checks: tuple[Any, ...]
    """:class:`motorloop.verify.SpecCheck` per spec on the nominal plant."""

    @property
    def passed(self) -> bool:
        """Whether every spec holds."""
        return all(c.passed for c in self.checks)

    def to_message(self) -> dict[str, Any]:
        """Return the view as plain data for the websocket, in the page's convention.

        Every non-finite number is None (:func:`page_values`), so the message is sent
        as it is (:class:`PageMessage`), without a pass over its thousands of numbers.
        """
        from motorloop.serialize import jsonable

        m, step, locus = self.margins, self.step, self.locus
        response = self._response()
        small = page_values(
            jsonable(
                {
                    "plant": self.plant.to_dict(),
                    "controller": controller_message(self.controller),
                    "specs": self.specs.to_dict(),
                    "margins": {
                        "phase_margin_deg": m.phase_margin_deg,
                        "gain_margin_db": m.gain_margin_db,
                        "gain_crossover_rad_s": m.gain_crossover_rad_s,
                        "phase_crossover_rad_s": m.phase_crossover_rad_s,
                        "delay_margin_s": m.delay_margin_s,
                        "stable": m.stable,
                        "loop_delay_s": m.loop.delay_s,
                    },
                    "step": {
                        "overshoot_percent": step.metrics.overshoot_percent,
                        "settling_time_s": step.metrics.settling_time_s,
                        "stable": step.stable,
                        "metrics": step.metrics.to_dict(),
                    },
                    "checks": [
                        {
                            "name": c.name,
                            "required": c.required,
                            "value": c.worst,
                            "margin": c.worst_margin,
                            "passed": c.passed,
                        }
                        for c in self.checks
                    ],
                    "passed": self.passed,
                }
            )
        )
        small["bode"] = {
            "w": series(self.frequency_rad_s),
            "mag_db": series(self.magnitude_db),
            "phase_deg": series(self.phase_deg),
            "barrier_rad_s": self.barrier_rad_s,
            "barrier_db": self.specs.hf_gain_db,
        }
        small["nyquist"] = {"re": series(_clip(response.real)), "im": series(_clip(response.imag))}
        small["step"].update(
            t=series(step.time_s), y=series(step.output), u=series(step.control_v),
            r=series(step.reference), marks=page_values(step_marks(step)),
        )  # fmt: skip
        small["locus"] = locus_message(locus)
        return small

    def _response(self) -> np.ndarray:
        return np.asarray(self.margins.loop.response(self.frequency_rad_s))


def locus_message(locus: LoopLocus) -> dict[str, Any]:
    """Return the root locus as the page reads it (its curve None when not computed).

    Examples
    --------
    >>> from motorloop.studio.locus import loop_locus
    >>> from motorloop.verify.rational import RationalLoop
    >>> loop = RationalLoop.from_pi(PIController(3.0, 40.0), FirstOrderPlant(18.52, 40.0))
    >>> locus_message(loop_locus(loop, 3.0, curve=False))["k1"] is None
    True
    """
    drawn = locus.values.size > 0
    return {
        "k1": series(locus.values) if drawn else None,
        "re": series(np.real(locus.poles).T) if drawn else None,  # a row per root: dots
        "im": series(np.imag(locus.poles).T) if drawn else None,
        "open_loop_poles": series(np.real(locus.open_loop_poles)),
        "open_loop_poles_im": series(np.imag(locus.open_loop_poles)),
        "open_loop_zeros": series(np.real(locus.open_loop_zeros)),
        "open_loop_zeros_im": series(np.imag(locus.open_loop_zeros)),
        "poles_re": series(np.real(locus.design_poles)),
        "poles_im": series(np.imag(locus.design_poles)),
        "delay_s": locus.delay_s,
        "reach_rad_s": locus.reach_rad_s,
    }


def controller_message(controller: PIController | PIDController) -> dict[str, Any]:
    """Return the design as the page reads it: its kind, kp, ki and (a PID's) kd, tf, k1 and z."""
    if isinstance(controller, PIDController):
        # The PID's PI part in the page's knobs: k1 = ki, z = ki/kp.
        return {**controller.to_dict(), "k1": controller.ki, "z": controller.ki / controller.kp}
    return {
        "kind": "PIController",
        **controller.to_dict(),
        "kp": controller.kp,
        "ki": controller.ki,
    }


class PageMessage(dict[str, Any]):
    """A message already in the page's convention (:func:`page_values`): sent as it is."""

    __slots__ = ()


def page_values(value: Any) -> Any:
    """Return JSON-ready data in the page's convention: null for every non-finite number.

    :func:`motorloop.serialize.jsonable` writes infinities as ``"inf"``/``"-inf"`` (files
    keep inf apart from nan); the page draws null as a gap and shows it as ∞.

    Examples
    --------
    >>> page_values({"gm_db": "inf", "w": [1.0, float("nan")], "name": "pm"})
    {'gm_db': None, 'w': [1.0, None], 'name': 'pm'}
    """
    if isinstance(value, str):
        return None if value in ("inf", "-inf") else value
    if isinstance(value, list):
        return [page_values(v) for v in value]
    if isinstance(value, dict):
        return {k: page_values(v) for k, v in value.items()}
    return None if isinstance(value, float) and not math.isfinite(value) else value


def series(values: Any) -> list[Any]:
    """Return an array as (nested) lists of floats for JSON, non-finite values as None.

    Examples
    --------
    >>> series(np.array([1.0, np.inf, np.nan]))
    [1.0, None, None]
    """
    x = np.asarray(values, dtype=float)
    finite = np.isfinite(x)
    if finite.all():
        return x.tolist()
    out = x.astype(object)
    out[~finite] = None
    return out.tolist()


def continuous_phase_deg(loop: Any, w_rad_s: np.ndarray) -> np.ndarray:
    """Return arg L(jw) in degrees, continuous in w even for a long delay.

    The rational part's phase varies slowly and is unwrapped on the grid; the delay's
    -w T is added exactly, so a grid coarser than the delay's period never zig-zags.

    Examples
    --------
    >>> from motorloop.verify.rational import RationalLoop
    >>> loop = RationalLoop((1.0,), (1.0, 0.0), delay_s=0.02)
    >>> w = np.geomspace(1.0, 1e4, 50)
    >>> bool(np.all(np.diff(continuous_phase_deg(loop, w)) < 0))
    True
    """
    rational = np.asarray(loop.with_delay(0.0).response(w_rad_s))
    return np.degrees(np.unwrap(np.angle(rational)) - w_rad_s * loop.delay_s)


#: The step's window, s: at least this, at most that (a design slower than 5 s is shown cut).
_SHORTEST_STEP_S, _LONGEST_STEP_S = 0.05, 5.0


def step_window_s(crossover_rad_s: float, poles: np.ndarray) -> float:
    """Return how long the designer's step runs, s: until the closed loop has settled.

    Ten crossover periods (10/wc) show a fast loop's transient; a slow closed-loop
    pole (a PI's zero well below the crossover leaves one near it) settles to 2 % in
    ln(50)/sigma, so the window runs 1.5 times that past the step. An unstable loop
    keeps 10/wc. Clipped to [0.05, 5] s.

    Examples
    --------
    >>> step_window_s(55.0, np.array([-55.0, -40.0]))  # 10/wc: the poles settle sooner
    0.18181818181818182
    >>> round(step_window_s(60.0, np.array([-110.0, -3.3])), 3)  # the slow pole's 1.5 ln(50)/3.3
    1.778
    """
    window = 10.0 / crossover_rad_s
    sigma = -np.real(np.asarray(poles, dtype=complex))
    if sigma.size and np.all(sigma > 0):
        window = max(window, 1.5 * math.log(50.0) / float(sigma.min()))
    return float(np.clip(window, _SHORTEST_STEP_S, _LONGEST_STEP_S))


def step_marks(step: Any) -> dict[str, float]:
    """Return where the step's characteristics are drawn (sisotool's characteristics).

    On r -> y: the peak (its time and y, the overshoot's point), the 10 % and 90 %
    crossings that bound the rise time, the settling time and the settling band around
    the final value; on r -> u: u's peak (its time and value). Times from the step, s;
    a characteristic the step does not have (no overshoot) is nan.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> from motorloop.verify.metrics import step_metrics
    >>> t = np.linspace(0.0, 5.0, 5001)
    >>> y, u = 1.0 - np.exp(-t), 2.0 * np.exp(-t)
    >>> run = SimpleNamespace(time_s=t, output=y, control_v=u,
    ...                       metrics=step_metrics(t, y, control=u, final_value=1.0))
    >>> marks = step_marks(run)
    >>> round(marks["t90_s"] - marks["t10_s"], 3), marks["u_peak_time_s"], marks["u_peak_v"]
    (2.197, 0.0, 2.0)
    """
    t, y = np.asarray(step.time_s, dtype=float), np.asarray(step.output, dtype=float)
    u, m = np.asarray(step.control_v, dtype=float), step.metrics
    y0, yf = float(y[0]), float(m.final_value)
    peak_s = float(m.peak_time_s)
    k = int(np.argmax(np.abs(u)))
    band = m.settling_band * abs(yf - y0)
    return {
        "t10_s": _first_crossing_s(t, y, y0 + 0.1 * (yf - y0)),
        "t90_s": _first_crossing_s(t, y, y0 + 0.9 * (yf - y0)),
        "y10": y0 + 0.1 * (yf - y0),
        "y90": y0 + 0.9 * (yf - y0),
        "peak_time_s": peak_s,
        # The overshoot's own point: the peak that overshoot_percent measures (its samples' max).
        "peak_y": y0 + (1.0 + float(m.overshoot_percent) / 100.0) * (yf - y0)
        if math.isfinite(peak_s)
        else math.nan,
        "settling_time_s": float(m.settling_time_s),
        "final": yf,
        "band_lo": yf - band,
        "band_hi": yf + band,
        "u_peak_time_s": float(t[k]),
        "u_peak_v": float(u[k]),
    }


def _first_crossing_s(t: np.ndarray, y: np.ndarray, level: float) -> float:
    """Return when y first reaches ``level`` from its start, interpolated (nan: never)."""
    rising = level >= y[0]
    hit = np.flatnonzero(y >= level if rising else y <= level)
    if hit.size == 0:
        return math.nan
    i = int(hit[0])
    if i == 0:
        return float(t[0])
    frac = (level - y[i - 1]) / (y[i] - y[i - 1])
    return float(t[i - 1] + frac * (t[i] - t[i - 1]))


def _settled(step: Any, band: float = 0.02) -> bool:
    """Whether the step's last third stays within ``band`` of its reference."""
    y, r = np.asarray(step.output, dtype=float), np.asarray(step.reference, dtype=float)
    tail = slice(2 * y.size // 3, None)
    height = float(np.max(np.abs(r))) or 1.0
    return bool(np.all(np.abs(y[tail] - r[tail]) <= band * height))


def _clip(x: np.ndarray, limit: float = 1e3) -> np.ndarray:
    """Keep the Nyquist curve drawable: the integrator sends it to infinity at w -> 0."""
    return np.clip(x, -limit, limit)


def loop_in_view(plant: FirstOrderPlant, controller: PIController, specs: Specs) -> Any:
    """Return the :class:`~motorloop.verify.RationalLoop` whose margins the page shows.

    The plant's dead time is always in it; ``robust`` semantics adds the spec's delay.
    """
    from motorloop.verify.rational import RationalLoop

    extra = specs.delay_s if specs.semantics is Semantics.ROBUST else 0.0
    return RationalLoop.from_pi(controller, plant, extra_delay_s=extra)


def view_locus(
    plant: FirstOrderPlant, controller: PIController | PIDController, *, curve: bool = True
) -> LoopLocus:
    """Return the designer's root locus: the loop as it runs, in k1 (a PID's k1 = ki).

    The plant's dead time and the implementation delay in ``plant`` are the locus'
    delay (:func:`motorloop.studio.locus.loop_locus`, ``curve`` as there).
    """
    from motorloop.loop import Loop
    from motorloop.studio.locus import loop_locus
    from motorloop.verify.loop_engine import rational_loop

    return loop_locus(rational_loop(Loop(plant, controller)), controller.ki, curve=curve)


def design_view(
    plant: FirstOrderPlant,
    controller: PIController | PIDController,
    specs: Specs,
    *,
    reference_rad_s: float = 1.0,
    voltage_limit_v: float = math.inf,
    locus_curve: bool = True,
) -> DesignView:
    """Compute every figure of the designer page.

    Parameters
    ----------
    plant : FirstOrderPlant
        The model G(s) = k0 a/(s + a) e^(-s delay_s).
    controller : PIController or PIDController
        The design. A PID's figures come from the Loop engine (exact delays); the root
        locus of either is :func:`motorloop.studio.locus.loop_locus`'s (exact delays).
    specs : Specs
        The specs; their semantics say where the margins are measured.
    reference_rad_s : float
        Height of the simulated reference step, rad/s.
    voltage_limit_v : float
        Actuator saturation of the simulated step, V (inf: linear).
    locus_curve : bool
        Whether the root locus' curve is computed (False: the design's roots only, for
        a knob still moving; :func:`motorloop.studio.locus.loop_locus`).

    Returns
    -------
    DesignView

    Examples
    --------
    >>> view = design_view(FirstOrderPlant(18.52, 40.0), PIController(3.0, 40.0), Specs())
    >>> view.passed, round(view.margins.phase_margin_deg, 1)
    (True, 90.0)
    """
    from motorloop.loop import Loop
    from motorloop.verify.loop_box import verify_loop
    from motorloop.verify.loop_engine import rational_loop, simulate_loop
    from motorloop.verify.margin_engine import margins
    from motorloop.verify.options import Reference, SimulationOptions
    from motorloop.verify.simulation import simulate
    from motorloop.verify.stability import closed_loop_poles
    from motorloop.verify.verification import verify_design

    # A PI takes the first-order fast paths; a PID the Loop engine (exact delays).
    pi = controller if isinstance(controller, PIController) else None
    design = Loop(plant, controller)
    if pi is not None:
        loop = loop_in_view(plant, pi, specs)
        extra_s = loop.delay_s - plant.delay_s
    else:
        extra_s = specs.delay_s if specs.semantics is Semantics.ROBUST else 0.0
        loop = rational_loop(design, extra_delay_s=extra_s)
    found = margins(loop)
    w = np.geomspace(plant.a / 100.0, plant.a * 1000.0, _POINTS)
    response = loop.response(w)
    wc = found.gain_crossover_rad_s if math.isfinite(found.gain_crossover_rad_s) else plant.a
    poles = closed_loop_poles(loop.with_delay(0.0))
    reference = Reference.step(reference_rad_s)

    def run(duration_s: float) -> Any:
        options = SimulationOptions(
            duration_s=duration_s, sample_time_s=1e-3, delay_s=extra_s, saturation_v=voltage_limit_v
        )
        if pi is not None:
            return simulate(plant, pi, options, reference=reference)
        return simulate_loop(design, options, reference=reference)

    window_s = step_window_s(wc, poles)
    step = run(window_s)
    for _ in range(3):  # the delay or the saturation slowed it: a longer window, up to 5 s
        if _settled(step) or window_s >= _LONGEST_STEP_S:
            break
        window_s = min(2.0 * window_s, _LONGEST_STEP_S)
        step = run(window_s)
    checks: tuple[Any, ...]
    if pi is not None:
        checks = verify_design(plant, pi, specs, examples=0, grid_points=2).checks
    else:
        checks = verify_loop(design, specs, grid_points=2).checks
    # The locus of the loop as it runs (its dead time and implementation delay), in k1.
    locus = view_locus(plant, controller, curve=locus_curve)
    return DesignView(
        plant=plant,
        controller=controller,
        specs=specs,
        margins=found,
        frequency_rad_s=w,
        magnitude_db=20.0 * np.log10(np.abs(response)),
        phase_deg=continuous_phase_deg(loop, w),
        barrier_rad_s=specs.hf_factor * plant.a,
        step=step,
        locus=locus,
        poles=poles,
        checks=checks,
    )
