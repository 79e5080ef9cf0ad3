"""Step-response metrics of a model or of measured data (guide questions 4.4 and 4.5).

Conventions (those of MATLAB's ``stepinfo``): the response starts at y0 = y[0] when the
step is applied and tends to y_final, the mean of the last ``tail_fraction`` of samples
(or a value you pass). Rise time is 10 % to 90 % of y_final - y0, peak time is when
|y - y0| peaks, overshoot is 100 (y_peak - y_final)/(y_final - y0) clipped at 0, and
settling time is when y enters the band |y - y_final| <= band |y_final - y0| for good.
Crossing instants are linearly interpolated between samples, and the peak instant is
refined by the parabola through the peak sample and its neighbours. Times are measured from
the step. A response that never rises, or never settles, gets ``math.inf``; a flat one
(y_final = y0) gets ``nan`` for every shape metric.

An overshoot below ``overshoot_floor_percent`` (default 0.01 % of the step, far below
what a plot or an encoder resolves) is numerical round-off or a tail's last wiggle, and
is reported as exactly 0; a response without overshoot has no peak, and its peak time is
``nan``. The actuation settles at u_final (the tail's mean, like y_final); because u does
not decay to 0, the integral of u^2 grows with the record's length, so the energy of
the transient, the integral of (u - u_final)^2, is reported beside it (guide 4.2, 4.5).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from motorloop.display import RichDisplay
from motorloop.errors import DataError
from motorloop.plain import named

__all__ = ["StepMetrics", "step_metrics", "check_time_vector"]


#: The keys of a step-metrics payload, in its order (every field; the times first after
#: the overshoot, as the CLI prints them).
_PAYLOAD_KEYS = (
    "overshoot_percent",
    "peak_time_s",
    "rise_time_s",
    "settling_time_s",
    "steady_state_error",
    "final_value",
    "u_peak",
    "u_energy",
    "u_final",
    "u_transient_energy",
    "settling_band",
)


@dataclass(frozen=True, slots=True)
class StepMetrics(RichDisplay):
    """Metrics of one step response (fields are arrays for a batch of responses)."""

    rise_time_s: Any
    """10-90 % rise time in s."""
    peak_time_s: Any
    """Time of the peak, from the step, in s."""
    overshoot_percent: Any
    """Overshoot above the final value, in % of the step (>= 0)."""
    settling_time_s: Any
    """Time to enter the settling band for good, in s (inf if it never does)."""
    steady_state_error: Any
    """reference - y_final, in the output's unit (nan without a reference)."""
    final_value: Any
    """y_final, in the output's unit."""
    u_peak: Any
    """max |u| in V (nan without u)."""
    u_energy: Any
    """Integral of u^2 dt in V^2 s (nan without u); dominated by the steady state."""
    u_final: Any = float("nan")
    """Steady actuation u_final, the mean of the tail of u, in V (nan without u)."""
    u_transient_energy: Any = float("nan")
    """Integral of (u - u_final)^2 dt in V^2 s: the energy of the transient (nan without u)."""
    settling_band: float = 0.02
    """The settling band as a fraction of the step."""

    def to_dict(self) -> dict[str, Any]:
        """Return the metrics as plain data (arrays become lists)."""
        return named(self, *_PAYLOAD_KEYS)


def check_time_vector(time_s: Any, *, minimum: int = 3) -> np.ndarray:
    """Return ``time_s`` as a float array, or raise DataError naming what is wrong."""
    try:
        t = np.asarray(time_s, dtype=float)
    except (TypeError, ValueError) as err:
        raise DataError(f"time vector is not numeric ({err}); pass seconds as numbers") from err
    if t.ndim != 1:
        raise DataError(f"time vector must be 1-D; got shape {t.shape}")
    if t.size < minimum:
        raise DataError(f"time vector has {t.size} samples; need at least {minimum}")
    if not np.all(np.isfinite(t)):
        bad = int(np.flatnonzero(~np.isfinite(t))[0])
        raise DataError(f"time vector has a non-finite value at index {bad}; clean the log")
    steps = np.diff(t)
    if np.any(steps <= 0):
        bad = int(np.flatnonzero(steps <= 0)[0])
        raise DataError(
            f"time vector must increase strictly; t[{bad + 1}] = {t[bad + 1]:g} s follows "
            f"t[{bad}] = {t[bad]:g} s (sort the samples or drop duplicates)"
        )
    return t


def step_metrics(
    time_s: Any,
    output: Any,
    *,
    control: Any = None,
    reference: float | None = None,
    step_time_s: float | None = None,
    settling_band: float = 0.02,
    final_value: Any = None,
    tail_fraction: float = 0.02,
    overshoot_floor_percent: float = 0.01,
) -> StepMetrics:
    """Return the step metrics of ``output`` (shape (..., n)) sampled at ``time_s`` (n,).

    Parameters
    ----------
    time_s : array_like
        Sample times in s, strictly increasing.
    output : array_like
        The response; leading axes are a batch of responses.
    control : array_like, optional
        The actuation u (same shape), for the peak |u| and the energy integral u^2 dt
        (trapezoidal, over the whole record).
    reference : float, optional
        The commanded final value, for the steady-state error.
    step_time_s : float, optional
        When the step is applied (default: the first sample); samples before it are
        ignored for the shape metrics.
    settling_band : float
        The settling band as a fraction of the step (default 0.02, i.e. 2 %).
    final_value : float or array, optional
        y_final; by default the mean of the last ``tail_fraction`` of the samples.
    tail_fraction : float
        The fraction of the record, at its end, whose mean is y_final (and u_final).
    overshoot_floor_percent : float
        Overshoots below this (in % of the step, >= 0) are reported as 0, and their
        peak time as ``nan`` (no peak).

    Raises
    ------
    DataError
        If the time vector is not 1-D, strictly increasing and finite, or the shapes
        disagree.

    Examples
    --------
    >>> t = np.linspace(0.0, 10.0, 10001)
    >>> m = step_metrics(t, 1.0 - np.exp(-t), reference=1.0, final_value=1.0)
    >>> round(float(m.rise_time_s), 3), float(m.overshoot_percent)
    (2.197, 0.0)
    """
    t = check_time_vector(time_s)
    y = _signal("output", output, t.size)
    if not 0.0 < settling_band < 1.0:
        raise DataError(f"settling band must lie in (0, 1); got {settling_band:g}")
    start = t[0] if step_time_s is None else float(step_time_s)
    after = t >= start
    if after.sum() < 3:
        raise DataError(f"fewer than 3 samples after the step at t = {start:g} s")
    t, y_after = t[after] - start, y[..., after]
    y0 = y_after[..., 0]
    tail = max(1, int(round(tail_fraction * t.size)))
    yf = np.mean(y_after[..., -tail:], axis=-1) if final_value is None else final_value
    yf = np.broadcast_to(np.asarray(yf, dtype=float), y0.shape)
    if not overshoot_floor_percent >= 0.0:
        raise DataError(f"overshoot floor must be >= 0 %; got {overshoot_floor_percent:g}")
    u_peak, u_energy, u_final, u_transient = _actuation(
        np.asarray(time_s, dtype=float), control, y.shape, tail_fraction
    )
    with np.errstate(invalid="ignore", divide="ignore"):
        rise, peak, overshoot, settling = _shape_metrics(t, y_after, y0, yf, settling_band)
    overshoot = np.where(overshoot < overshoot_floor_percent, 0.0, overshoot)
    peak = np.where(overshoot > 0.0, peak, np.nan)
    sse = np.nan if reference is None else float(reference) - yf
    return StepMetrics(
        rise_time_s=_scalar(rise),
        peak_time_s=_scalar(peak),
        overshoot_percent=_scalar(overshoot),
        settling_time_s=_scalar(settling),
        steady_state_error=_scalar(sse),
        final_value=_scalar(yf),
        u_peak=_scalar(u_peak),
        u_energy=_scalar(u_energy),
        u_final=_scalar(u_final),
        u_transient_energy=_scalar(u_transient),
        settling_band=settling_band,
    )


def _signal(name: str, values: Any, n: int) -> np.ndarray:
    try:
        y = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as err:
        raise DataError(f"{name} is not numeric ({err})") from err
    if y.ndim == 0 or y.shape[-1] != n:
        raise DataError(f"{name} has shape {y.shape}; its last axis must match the {n} times")
    return y


def _actuation(
    t: np.ndarray, control: Any, shape: tuple[int, ...], tail_fraction: float
) -> tuple[Any, ...]:
    """Return peak |u|, the integral of u^2, u_final and the integral of (u - u_final)^2."""
    if control is None:
        return tuple(np.full(shape[:-1], np.nan) for _ in range(4))
    u = _signal("control", control, t.size)
    tail = max(1, int(round(tail_fraction * t.size)))
    u_final = np.mean(u[..., -tail:], axis=-1)
    deviation = u - u_final[..., None]
    return np.max(np.abs(u), axis=-1), _integral(t, u**2), u_final, _integral(t, deviation**2)


def _integral(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Trapezoidal integral of x (..., n) over t (n,)."""
    return np.sum(0.5 * (x[..., 1:] + x[..., :-1]) * np.diff(t), axis=-1)


def _crossing_time(t: np.ndarray, x: np.ndarray, level: float) -> np.ndarray:
    """First time the normalised response x (..., n) reaches ``level`` (inf if never)."""
    hit = x >= level
    first = np.argmax(hit, axis=-1)
    ever = np.any(hit, axis=-1)
    k = np.maximum(first, 1)
    x0, x1 = (
        np.take_along_axis(x, (k - 1)[..., None], -1)[..., 0],
        np.take_along_axis(x, k[..., None], -1)[..., 0],
    )
    frac = np.clip((level - x0) / np.where(x1 != x0, x1 - x0, 1.0), 0.0, 1.0)
    when = np.where(first == 0, t[0], t[k - 1] + frac * (t[k] - t[k - 1]))
    return np.where(ever, when, np.inf)


def _shape_metrics(
    t: np.ndarray, y: np.ndarray, y0: np.ndarray, yf: np.ndarray, band: float
) -> tuple[np.ndarray, ...]:
    step = yf - y0
    flat = ~(np.abs(step) > 0)
    x = (y - y0[..., None]) / np.where(flat, 1.0, step)[..., None]  # 0 -> 1 normalised
    x = np.where(np.isfinite(x), x, np.inf)
    rise = _crossing_time(t, x, 0.9) - _crossing_time(t, x, 0.1)
    peak_index = np.argmax(x, axis=-1)
    peak = np.take_along_axis(x, peak_index[..., None], -1)[..., 0]
    overshoot = 100.0 * np.maximum(peak - 1.0, 0.0)
    outside = np.abs(x - 1.0) > band
    last_out = x.shape[-1] - 1 - np.argmax(outside[..., ::-1], axis=-1)
    settled = np.where(
        ~np.any(outside, axis=-1),
        t[0],
        np.where(last_out >= x.shape[-1] - 1, np.inf, t[np.minimum(last_out + 1, t.size - 1)]),
    )
    metrics = (rise, _peak_time(t, x, peak_index), overshoot, settled)
    return tuple(np.where(flat, np.nan, m) for m in metrics)


def _peak_time(t: np.ndarray, x: np.ndarray, k: np.ndarray) -> np.ndarray:
    """Refine the sampled peak with the parabola through its neighbours (half a step at most)."""
    inner = np.clip(k, 1, t.size - 2)
    left, mid, right = (
        np.take_along_axis(x, (inner + d)[..., None], -1)[..., 0] for d in (-1, 0, 1)
    )
    curvature = left - 2 * mid + right
    with np.errstate(invalid="ignore", divide="ignore"):
        delta = np.where(curvature < 0, 0.5 * (left - right) / curvature, 0.0)
    delta = np.where((k == inner) & np.isfinite(delta), np.clip(delta, -0.5, 0.5), 0.0)
    return t[k] + delta * 0.5 * (t[inner + 1] - t[inner - 1])


def _scalar(x: Any) -> Any:
    array = np.asarray(x, dtype=float)
    return float(array) if array.ndim == 0 else array
