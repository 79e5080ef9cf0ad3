"""Find the step in the input channel, and the guide's 63 % estimate (question 3.3).

The step time and amplitude come from the data, never from an assumed 1 V at t = 0.
The 63 % method reads the final value and the time at which the response first reaches
63.2 % of its rise (ω(1/a) = 0.632 k0 A, guide question 3.1); with a dead time it uses
the 28.3 %/63.2 % two-point rule (C. L. Smith, *Digital Computer Process Control*, 1972):
1/a = 1.5 (t63 - t28), θ = t63 - 1/a.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from motorloop.errors import DataError, IdentificationError
from motorloop.identify.record import Record
from motorloop.identify.sums import median

__all__ = [
    "StepEvent",
    "TwoPointEstimate",
    "find_step",
    "two_point_estimate",
    "sample_noise",
    "MIN_SAMPLES_AFTER_STEP",
]

#: Fewest samples after the step that a fit of up to four parameters is trusted with.
MIN_SAMPLES_AFTER_STEP = 20


@dataclass(frozen=True, slots=True)
class StepEvent:
    """The step found in a record."""

    time_s: float
    """Step time, s: the first sample at the new input level, or the time given (which
    may be at or before the first sample: the record then starts mid-transient)."""
    index: int
    """Index of the first sample at or after the step."""
    end_index: int
    """One past the last sample before the input changes again (or the record's end)."""
    amplitude_v: float
    """Input change, V (negative for a step down)."""
    input_before_v: float
    """Input level before the step, V."""
    source: Literal["input", "given", "first row", "onset"]
    """``"input"`` when found in the input channel, ``"given"`` when supplied
    (``--step-time``); with neither, ``"first row"`` (:func:`find_step`'s default) or
    ``"onset"``, read from the output by :func:`~.stepstart.plan_start`."""


@dataclass(frozen=True, slots=True)
class TwoPointEstimate:
    """The guide's graphical estimate: final value and time to 63 %."""

    k0: float
    """Final rise / amplitude, (rad/s)/V."""
    a: float
    """1 / (t63 - t0 - theta), rad/s."""
    delay_s: float
    """Dead time from the 28 %/63 % rule (0 when not asked for)."""
    offset: float
    """Mean output before the step."""
    t63_s: float
    """Time at which the response first reaches 63.2 % of its rise."""


def _noise(u: np.ndarray) -> float:
    """Median absolute sample-to-sample change of an input channel (its first 20 000)."""
    probe = u[: min(u.size, 20_000)]
    return median(np.abs(np.diff(probe))) if u.size > 2 else 0.0


def _noise_bound(u: np.ndarray) -> float:
    """Return an upper bound on :func:`_noise` without its partition: twice the mean change.

    At least half of the changes are at or above the upper median, so their sum is at
    least half the count times it; the factor above 2 covers the sum's rounding. A step
    that clears ten times the bound clears ten times the median too.
    """
    if u.size <= 2:
        return 0.0
    probe = u[: min(u.size, 20_000)]
    return 2.000001 * float(np.abs(np.diff(probe)).sum()) / (probe.size - 1)


def sample_noise(x: np.ndarray) -> float:
    """Noise sigma of a channel from its successive differences, robust to steps and rises.

    For white noise the median of |x[k+1] - x[k]| is 0.6745 sqrt(2) sigma; a smooth signal
    moves the median little.

    Examples
    --------
    >>> import numpy as np
    >>> round(sample_noise(np.random.default_rng(0).normal(0, 2.0, 20_000)), 1)
    2.0
    """
    return _noise(x) / (0.6744897501960817 * 1.4142135623730951)


def _probe(x: np.ndarray) -> np.ndarray:
    """At most ~10 000 evenly spaced samples: enough for the median of a flat level."""
    return x[:: max(1, x.size // 10_000)]


def _first_change(u: np.ndarray, start: int, level: float, threshold: float) -> int:
    moved = np.abs(u[start:] - level) > threshold
    j = int(moved.argmax()) if moved.size else 0
    return start + j if moved.size and moved[j] else u.size


def find_step(
    record: Record, *, amplitude_v: float | None = None, step_time_s: float | None = None
) -> StepEvent:
    """Locate the (first) step in the record's input.

    Parameters
    ----------
    record
        The log.
    amplitude_v
        Step size in V, needed when the record has no input channel or a constant one
        (a step at or before the first sample).
    step_time_s
        Step time in s when there is no usable input; it may be at or before the first
        sample. Default: the first sample, marked ``"first row"`` so that
        :func:`~.stepstart.plan_start` reads the onset from the output.

    Raises
    ------
    DataError
        If the input has no step and no amplitude was given, or too few samples follow.
    """
    t, u = record.time_s, record.input
    src = record.provenance.source
    _check_flags(src, t, amplitude_v, step_time_s)
    top, bottom = (float(u.max()), float(u.min())) if u is not None else (0.0, 0.0)
    scale = max(abs(top), abs(bottom))
    if u is None or top - bottom <= 1e-9 * max(1.0, scale):
        if amplitude_v is None:
            listed = ", ".join(record.provenance.all_columns)
            what = (
                f"no input column was recognised among {listed or 'its columns'}"
                if u is None
                else f"the input is constant at {u[0]:g} V"
            )
            raise DataError(
                f"{src}: no step in the input ({what}); pass --input COL for the voltage column, "
                "or --amplitude V if the step happened at the first sample"
            )
        given = step_time_s is not None
        t0 = float(step_time_s) if given else float(t[0])  # type: ignore[arg-type]
        index = int(np.searchsorted(t, t0, side="left"))
        # a constant input column is the level after the step
        before = 0.0 if u is None else float(u[0]) - float(amplitude_v)
        return _checked(
            StepEvent(
                t0,
                index,
                t.size,
                float(amplitude_v),
                before,
                "given" if given else "first row",
            ),
            src,
        )
    first = float(u[0])
    jump = max(top - first, first - bottom)
    floor = 1e-9 * (scale or 1.0)
    if jump <= max(10 * _noise_bound(u), floor) and jump <= max(10 * _noise(u), floor):
        raise DataError(
            f"{src}: no step in the input (it varies by {jump:g} V only); check the --input column"
        )
    k = _first_change(u, 0, first, 0.5 * jump)
    before = median(_probe(u[:k]))
    after_guess = float(u[k])
    end = _first_change(u, k, after_guess, 0.5 * abs(after_guess - before))
    after = median(_probe(u[k:end]))
    amplitude = after - before
    _agrees(src, "--amplitude", amplitude_v, amplitude, 0.02 * abs(amplitude), "V")
    near = t[max(k - 5, 0) : k + 5]
    h = float(near[-1] - near[0]) / max(near.size - 1, 1)
    _agrees(src, "--step-time", step_time_s, float(t[k]), 1.5 * h, "s")
    return _checked(StepEvent(float(t[k]), k, end, amplitude, before, "input"), src)


def _check_flags(
    src: str, t: np.ndarray, amplitude_v: float | None, step_time_s: float | None
) -> None:
    """Refuse flag values that would be clamped or ignored without a word."""
    if amplitude_v is not None and not (np.isfinite(amplitude_v) and amplitude_v != 0):
        raise DataError(
            f"--amplitude {amplitude_v:g}: the step amplitude must be a finite, nonzero V"
        )
    if step_time_s is not None and not (np.isfinite(step_time_s) and step_time_s < t[-1]):
        raise DataError(
            f"{src}: --step-time {step_time_s:g} s is outside the record; valid: step time "
            f"< {t[-1]:g} s (at or before the first row, {t[0]:g} s, is fine: the record then "
            "starts mid-transient)"
        )


def _agrees(src: str, flag: str, given: float | None, found: float, tol: float, unit: str) -> None:
    """Refuse a flag that the input channel contradicts (never override it silently)."""
    if given is not None and abs(given - found) > tol:
        raise DataError(
            f"{src}: {flag} {given:g} {unit} disagrees with the input channel's step "
            f"({found:.6g} {unit}); drop {flag}, or pick another --input column"
        )


def _checked(event: StepEvent, src: str) -> StepEvent:
    after = event.end_index - event.index
    if after < MIN_SAMPLES_AFTER_STEP:
        raise DataError(
            f"{src}: {after} sample(s) after the step at t={event.time_s:.4g} s; need at least "
            f"{MIN_SAMPLES_AFTER_STEP}: log longer after the step or sample faster"
        )
    if event.amplitude_v == 0:
        raise DataError(f"{src}: step amplitude is 0 V; pass a nonzero --amplitude")
    return event


def _block_mean(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Average blocks of ~0.5 % of the samples: a light low-pass for the 63 % reading.

    Only the initial guess and the cross-check read it; the fit uses every sample.
    """
    width = max(1, y.size // 200)
    if width == 1:
        return t, y
    m = (y.size // width) * width
    blocks = (t[:m].reshape(-1, width), y[:m].reshape(-1, width))
    return blocks[0].sum(axis=1) / width, blocks[1].sum(axis=1) / width


def _crossing(t: np.ndarray, y: np.ndarray, level: float, rising: bool) -> float:
    above = y >= level if rising else y <= level
    j = int(above.argmax())
    if not above[j]:
        raise IdentificationError("response never reaches 63 % of its final value; log longer")
    if j == 0:
        return float(t[0])
    frac = (level - y[j - 1]) / (y[j] - y[j - 1]) if y[j] != y[j - 1] else 0.0
    return float(t[j - 1] + frac * (t[j] - t[j - 1]))


def two_point_estimate(
    record: Record,
    event: StepEvent,
    *,
    dead_time: bool = False,
    start_level: float | None = None,
) -> TwoPointEstimate:
    """Return the guide's 63 % estimate for the step in ``record`` (also the fit's start).

    ``start_level`` is the output at the step; by default the mean before the step (the
    first sample when the step is at or before it). A record that starts after the step
    needs it: its first sample is already part of the rise.

    Raises
    ------
    IdentificationError
        If the response never reaches 63 % of its final value.
    """
    t, y = record.time_s[: event.end_index], record.output[: event.end_index]
    if start_level is not None:
        offset = float(start_level)
    elif event.index > 0:
        offset = float(y[: event.index].sum()) / event.index
    else:
        offset = float(y[0])
    post_t, post_y = _block_mean(t[event.index :], y[event.index :])
    tail = max(3, post_y.size // 10)
    final_part = y[event.index :][-tail:]
    final = float(final_part.sum()) / final_part.size
    rise = final - offset
    rising = rise > 0
    t63 = _crossing(post_t, post_y, offset + 0.632 * rise, rising)
    delay = 0.0
    span = max(t63 - event.time_s, post_t[1] - post_t[0])
    if dead_time:
        t28 = _crossing(post_t, post_y, offset + 0.283 * rise, rising)
        tc = 1.5 * (t63 - t28)
        if tc > 0:
            delay = max(t63 - tc - event.time_s, 0.0)
            span = tc
    return TwoPointEstimate(rise / event.amplitude_v, 1.0 / span, delay, offset, t63)
