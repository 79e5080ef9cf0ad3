"""Helpers that turn motorloop's core types into report records.

They take only the shared core types (:class:`~motorloop.model.FirstOrderPlant`,
:class:`~motorloop.controller.PIController`, :class:`~motorloop.specs.Specs`) and
evaluate curves with the derivation's compiled expressions, so the pipeline can fill
the figures' data in one call each. The margins shown are passed in, as the verifier
computed them, so the figures and the compliance table always agree.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from motorloop.controller import PIController
from motorloop.loop import ControllerKind, PlantKind
from motorloop.model import FirstOrderPlant
from motorloop.reports.content import (
    LoopBodeData,
    NyquistData,
    PlantBodeData,
    StepFitData,
    Table1Row,
)
from motorloop.reports.content_time import LocusData, RunMetrics
from motorloop.specs import Specs

__all__ = [
    "frequency_grid",
    "plant_bode_data",
    "loop_bode_data",
    "nyquist_data",
    "step_fit_data",
    "table1_rows",
    "run_metrics",
    "locus_data",
]


def frequency_grid(a: float, *, points: int = 600) -> np.ndarray:
    """Return a log-spaced grid from a/100 to 1000 a in rad/s, wide enough for every figure."""
    return np.geomspace(a / 100.0, 1000.0 * a, points)


#: Points below a/3 set the measured low-frequency level, points above 3 a its
#: -20 dB/decade line (as ``motorloop.app.facts_model.measured_asymptotes`` reads them).
ASYMPTOTE_FACTOR = 3.0


def measured_asymptotes_db(
    w_rad_s: np.ndarray, gain_db: np.ndarray, model_a: float
) -> tuple[float, float]:
    """Return the (level in dB, corner in rad/s) of the asymptotes through measured points.

    The points below a/3 give the level (their mean gain); those above 3 a give the
    -20 dB/decade line C - 20 log10 w, C the mean of g + 20 log10 w, which meets the
    level at 10^((C - level)/20). ``model_a`` only sorts the points; without a point on
    one side, the lowest (or highest) point stands for it.
    """
    w, g = np.asarray(w_rad_s, dtype=float), np.asarray(gain_db, dtype=float)
    low, high = w <= model_a / ASYMPTOTE_FACTOR, w >= model_a * ASYMPTOTE_FACTOR
    low = low if low.any() else w == w.min()
    high = high if high.any() else w == w.max()
    level = float(np.mean(g[low]))
    c = float(np.mean(g[high] + 20.0 * np.log10(w[high])))
    return level, 10.0 ** ((c - level) / 20.0)


def plant_bode_data(plant: FirstOrderPlant, rows: Sequence[Table1Row]) -> PlantBodeData:
    """Return the Bode-magnitude record of question 3.5: Table 1's points and the fit.

    The asymptotes are the measured points' own (:func:`measured_asymptotes_db`), not
    the fitted ``plant``'s: question 3.5 reads k0 and a off the measured points. With
    fewer than two points there are no two lines to draw, and the fit's asymptotes
    (20 log10 k0 and the corner a) are drawn instead.
    """
    from motorloop.derivation import compiled as c

    w = frequency_grid(plant.a)
    gain = c.plant_magnitude(plant.k0, plant.a, w, m=c.NUMPY)
    points_w = np.array([r.frequency_rad_s for r in rows])
    points_db = np.array([r.gain_db for r in rows])
    level, corner = 20.0 * math.log10(plant.k0), plant.a
    if len(rows) >= 2:
        level, corner = measured_asymptotes_db(points_w, points_db, plant.a)
    return PlantBodeData(
        measured_w_rad_s=points_w,
        measured_gain_db=points_db,
        model_w_rad_s=w,
        model_gain_db=20.0 * np.log10(gain),
        lf_gain_db=level,
        corner_rad_s=corner,
    )


def _loop(
    plant: PlantKind, pi: ControllerKind, w: np.ndarray, delay_s: float | None = None
) -> tuple[np.ndarray, ...]:
    """Return |L(jw)| and its unwrapped phase in rad; ``delay_s`` the loop's (default the plant's).

    The lab's first-order loop by the derivation's compiled expressions; a second-order
    plant from its rational form, the delay's phase -w tau added after unwrapping.
    """
    from motorloop.derivation import compiled as c

    tau = float(getattr(plant, "delay_s", 0.0)) if delay_s is None else delay_s
    if isinstance(plant, FirstOrderPlant) and isinstance(pi, PIController):
        mag = c.loop_magnitude(plant.k0, plant.a, pi.k1, pi.z, w, m=c.NUMPY)
        phase = c.loop_phase(plant.k0, plant.a, pi.k1, pi.z, w, tau, m=c.NUMPY)
        return np.asarray(mag, dtype=float), np.asarray(phase, dtype=float)
    from motorloop.loop import Loop

    num, den = Loop(plant, pi).coefficients()
    value = np.polyval(num, 1j * w) / np.polyval(den, 1j * w)
    return np.abs(value), np.unwrap(np.angle(value)) - w * tau


def loop_bode_data(
    plant: PlantKind,
    pi: ControllerKind,
    specs: Specs,
    *,
    loop_delay_s: float | None = None,
    crossover_rad_s: float,
    phase_margin_deg: float,
    gain_margin_db: float = math.inf,
    phase_crossover_rad_s: float = math.nan,
    implementation_delay_s: float = 0.0,
    implementation_text: str = "",
    delay_free_phase_margin_deg: float = math.nan,
    delay_free_gain_margin_db: float = math.nan,
) -> LoopBodeData:
    """Return the Bode record of K G (question 4.1), with the verifier's margins.

    The barrier of requisite iv is ``specs.hf_gain_db`` above ``specs.hf_factor`` a.
    ``plant`` is the loop's plant: its dead time includes the implementation delay
    ``implementation_delay_s`` (described by ``implementation_text``), and the
    ``delay_free_*`` margins are those of K G without it. A second-order plant (the full
    motor model, or a measured one) is drawn from its rational form; ``loop_delay_s`` is
    then the loop's whole delay when the plant holds none (the motor's constants), and
    a is the guide's pole of the plant (:func:`~motorloop.model.lab_pole_rad_s`).
    """
    from motorloop.model import lab_pole_rad_s

    a = lab_pole_rad_s(plant)
    tau = float(getattr(plant, "delay_s", 0.0)) if loop_delay_s is None else loop_delay_s
    w = frequency_grid(a)
    mag, phase = _loop(plant, pi, w, tau)
    return LoopBodeData(
        w_rad_s=w,
        magnitude_db=20.0 * np.log10(mag),
        phase_deg=np.degrees(phase),
        crossover_rad_s=crossover_rad_s,
        phase_margin_deg=phase_margin_deg,
        gain_margin_db=gain_margin_db,
        phase_crossover_rad_s=phase_crossover_rad_s,
        barrier_w_rad_s=specs.hf_factor * a,
        barrier_db=specs.hf_gain_db,
        plant_dead_time_s=tau - implementation_delay_s,
        implementation_delay_s=implementation_delay_s,
        implementation_text=implementation_text,
        delay_free_phase_margin_deg=delay_free_phase_margin_deg,
        delay_free_gain_margin_db=delay_free_gain_margin_db,
    )


def nyquist_data(
    plant: PlantKind,
    pi: ControllerKind,
    *,
    phase_margin_deg: float = math.nan,
    loop_delay_s: float | None = None,
) -> NyquistData:
    """Return L(jw) for w > 0 on the plant's grid (question 4.1).

    ``loop_delay_s`` as in :func:`loop_bode_data`.
    """
    from motorloop.model import lab_pole_rad_s

    mag, phase = _loop(plant, pi, frequency_grid(lab_pole_rad_s(plant)), loop_delay_s)
    value = mag * np.exp(1j * phase)
    return NyquistData(real=value.real, imag=value.imag, phase_margin_deg=phase_margin_deg)


def step_fit_data(fit: Any) -> StepFitData:
    """Return the step-fit record of question 3.3 from an ``identify`` step fit."""
    return StepFitData(
        fit.time_s,
        fit.measured,
        fit.model,
        step_v=fit.step.amplitude_v,
        k0=fit.plant.k0,
        a=fit.plant.a,
        step_time_s=fit.step.time_s,
        offset_rad_s=fit.offset,
        delay_s=fit.plant.delay_s,
    )


def table1_rows(fit: Any) -> tuple[Table1Row, ...]:
    """Return Table 1 (question 3.4) from a frequency fit: one row per measured point.

    Points measured from sine logs keep their amplitudes; points read from a table of
    gains are given as a 1 V input and the output amplitude of their gain.
    """
    data = fit.data
    if data.sine_fits:
        return tuple(
            Table1Row(s.frequency_rad_s / (2 * math.pi), s.input_amplitude, s.output_amplitude)
            for s in data.sine_fits
        )
    return tuple(
        Table1Row(float(w) / (2 * math.pi), 1.0, 10 ** (float(g) / 20))
        for w, g in zip(data.frequency_rad_s, data.gain_db, strict=True)
    )


def run_metrics(t_s: Any, y: Any, u: Any) -> RunMetrics:
    """Return the step metrics of one closed-loop response (question 4.4)."""
    from motorloop.verify.metrics import step_metrics

    m = step_metrics(t_s, y, control=u)
    return RunMetrics(
        float(m.rise_time_s),
        float(m.settling_time_s),
        float(m.overshoot_percent),
        float(m.u_peak),
        float(m.u_final),
        float(m.final_value),
    )


def locus_data(plant: FirstOrderPlant, pi: Any) -> LocusData:
    """Return the root locus of 1 + K G = 0 for k1 from k1/20 to 5 k1, z fixed.

    With the plant's delay (the loop's, when ``plant`` is the loop plant), also the
    exact locus of 1 + K G e^(-s tau) = 0 near the origin and its axis crossing.
    """
    from motorloop.reports.delay_locus import delay_locus
    from motorloop.verify.studies import root_locus

    gains = pi.k1 * np.geomspace(0.05, 5.0, 200)
    locus = root_locus(plant, pi, gains)
    chosen = root_locus(plant, pi, [pi.k1]).poles[0]
    tau = float(getattr(plant, "delay_s", 0.0) or 0.0)
    exact = None
    if tau > 0:
        from motorloop.verify.fast import pi_loop_margins

        # The box reaches past the phase crossover, where the locus meets the axis.
        w180 = float(pi_loop_margins(plant.k0, plant.a, pi.k1, pi.z, tau).phase_crossover_rad_s)
        reach = max(2.5 * max(pi.z, plant.a, *np.abs(chosen.real)), 1.3 * np.nan_to_num(w180))
        # The crossing may lie beyond 5 k1: the delayed locus runs to 20 k1.
        exact = delay_locus(
            plant.k0, plant.a, pi.z, tau, pi.k1 * np.geomspace(0.05, 20, 160), reach
        )
    return LocusData(
        gains,
        locus.poles.real.reshape(-1),
        locus.poles.imag.reshape(-1),
        locus.open_loop_poles,
        pi.z,
        pi.k1,
        chosen.real,
        chosen.imag,
        delay_s=tau,
        delay_locus=exact,
    )
