"""Step identification (guide question 3.3): k0, a, and optionally dead time and offset.

``fit_step`` finds the step in the input, starts from the guide's 63 % estimate, fits
y = offset + k0 A (1 - e^(-a (t - t0 - θ))) by least squares (:mod:`.steplsq`), and
reports the covariance, 95 % confidence intervals, the fit % and data caveats.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from motorloop.display import RichPlot
from motorloop.errors import DataError, IdentificationError
from motorloop.identify.covariance import FitContext, checked_covariance
from motorloop.identify.quality import Caveat, check_output_usable, fit_summary, percent_fit
from motorloop.identify.record import Record
from motorloop.identify.startreport import StepStart, describe_start, read_delay, start_caveats
from motorloop.identify.stepevent import StepEvent, TwoPointEstimate, find_step, two_point_estimate
from motorloop.identify.steplsq import CurveSolution, solve_step_curve
from motorloop.identify.stepstart import (
    StartPlan,
    check_initial_output,
    check_moves_away,
    check_not_too_late,
    onset_fallback,
    plan_start,
    start_hint,
)
from motorloop.identify.sums import dot, mean, median
from motorloop.model import FirstOrderPlant

__all__ = ["TimeFit", "StepFit", "fit_step", "fit_percent", "confidence_intervals", "PARAMETERS"]

#: Order of the reported parameters (rows and columns of ``StepFit.covariance``).
PARAMETERS = ("k0", "a", "delay_s", "offset")


@dataclass(frozen=True, slots=True)
class TimeFit(RichPlot):
    """What every time-domain fit reports (the step fit and the output-error fit)."""

    plant: FirstOrderPlant
    """The identified model (k0, a, delay)."""
    offset: float
    """Output level the response starts from (fitted, or 0 if the offset was not fitted)."""
    covariance: np.ndarray
    """4x4 covariance of (k0, a, delay_s, offset); rows of unfitted parameters are 0."""
    ci95: dict[str, tuple[float, float]]
    """95 % confidence intervals (Student t) of the fitted parameters."""
    fit_percent: float
    """100 (1 - ||y - ŷ|| / ||y - mean y||), as MATLAB's ``compare`` reports."""
    residual_rms: float
    """Root mean square of the residuals."""
    time_s: np.ndarray = field(repr=False)
    """Times of the fit window (for plots)."""
    measured: np.ndarray = field(repr=False)
    """Measured output in the window."""
    model: np.ndarray = field(repr=False)
    """Model output in the window."""

    @property
    def residuals(self) -> np.ndarray:
        """Measured minus model output over the fit window."""
        return self.measured - self.model

    @property
    def stderr(self) -> dict[str, float]:
        """Standard errors of the fitted parameters."""
        sd = np.sqrt(np.maximum(np.diag(self.covariance), 0.0))
        return {name: float(sd[i]) for i, name in enumerate(PARAMETERS) if name in self.ci95}


@dataclass(frozen=True, slots=True)
class StepFit(TimeFit):
    """A least-squares step fit and everything that produced it."""

    step: StepEvent
    """The step used: found in the input, given, or the onset read from the output."""
    two_point: TwoPointEstimate
    """The guide's 63 % estimate: the initial guess and the cross-check."""
    caveats: tuple[Caveat, ...]
    """Warnings about the data and the fit."""
    dead_time: bool
    """Whether the dead time was fitted."""
    fit_offset: bool
    """Whether the offset was fitted."""
    iterations: int
    """Solver iterations."""
    start: StepStart
    """The step time used and why, and the output assumed at the step."""
    record: Record = field(repr=False)
    """The record fitted (its provenance goes into the model file)."""
    method: str = "step-lsq"
    """Estimator name, as written in model files."""


def fit_percent(measured: np.ndarray, model: np.ndarray) -> float:
    """Return 100 (1 - ||y - ŷ|| / ||y - mean(y)||), the NRMSE fit of MATLAB's ``compare``.

    Examples
    --------
    >>> import numpy as np
    >>> fit_percent(np.array([0.0, 1.0, 2.0]), np.array([0.0, 1.0, 2.0]))
    100.0
    """
    dev, resid = measured - mean(measured), measured - model
    return percent_fit(dot(resid, resid), dot(dev, dev))


@functools.lru_cache(maxsize=256)
def _t975(dof: int) -> float:
    """Return the Student-t 97.5 % quantile (cached: fits of one length reuse it)."""
    from scipy.special import stdtrit

    return float(stdtrit(dof, 0.975))


def confidence_intervals(
    values: dict[str, float], stderr: dict[str, float], dof: int
) -> dict[str, tuple[float, float]]:
    """Return 95 % Student-t intervals ``value ± t(0.975, dof) stderr``."""
    q = _t975(max(int(dof), 1)) if math.isfinite(dof) else 1.959963984540054
    return {k: (float(values[k] - q * stderr[k]), float(values[k] + q * stderr[k])) for k in stderr}


def _sign_check(
    record: Record, rise: float, amplitude: float, sign: str
) -> tuple[Record, list[Caveat]]:
    if rise * amplitude >= 0:
        return record, []
    if sign == "auto":
        note = (
            f"output falls when the input rises (gain {rise / amplitude:.4g}): the tachometer "
            "sign looks inverted; the output was negated (pass --invert to make this explicit)"
        )
        return record.inverted(), [Caveat("sign", note)]
    raise DataError(
        f"{record.provenance.source}: the output falls when the input rises (gain "
        f"{rise / amplitude:.4g}): the tachometer sign looks inverted; pass --invert to negate "
        "the output, or --auto-sign to let motorloop correct and report it"
    )


_RENAME = {"gain": "k0", "a": "a", "theta": "delay_s", "offset": "offset"}


def _covariance(sol, sigma2: float, amplitude: float, ctx: FitContext) -> np.ndarray:
    """Map the solver's (offset, gain, a, theta) covariance to (k0, a, delay_s, offset).

    The covariance is checked first (:func:`~.covariance.checked_covariance`): a fit the
    data do not determine is refused with the reason.
    """
    names = tuple(_RENAME[n] for n in sol.jacobian_names)
    # the solver's gain is k0 A, so k0's Jacobian column is A times gain's: the normal
    # matrix in k0's terms is checked, never gain's variance against k0's value
    normal = np.array(sol.normal_matrix, dtype=float)
    k = names.index("k0")
    normal[k] *= amplitude
    normal[:, k] *= amplitude
    values = {"k0": sol.gain / amplitude, "a": sol.a, "delay_s": sol.theta, "offset": sol.offset}
    inner = checked_covariance(normal, sigma2, names, values, ctx)
    where = [PARAMETERS.index(n) for n in names]
    out = np.zeros((4, 4))
    out[np.array(where)[:, None], where] = inner  # rows of unfitted parameters stay 0
    return out


def _cross_check(
    guess: TwoPointEstimate, values: dict[str, float], stderr: dict[str, float]
) -> list[Caveat]:
    """Warn when the guide's 63 % reading and the fit disagree beyond both's error.

    The 63 % reading has no interval of its own; 20 % covers its graphical error on a
    noisy trace, and three standard errors the fit's.
    """
    out = []
    for name, quick in (("k0", guess.k0), ("a", guess.a)):
        fitted = values[name]
        gap = abs(quick - fitted)
        if gap > max(0.2 * abs(fitted), 3 * stderr.get(name, 0.0)):
            out.append(
                Caveat(
                    "cross-check",
                    f"the 63 % estimate {name} = {quick:.4g} disagrees with the fit "
                    f"{name} = {fitted:.4g} ({100 * gap / abs(fitted):.0f} %): the response is "
                    "not first order, the step was found in the wrong place, or the record "
                    "ends before steady state; look at the plot",
                )
            )
    return out


def _guess_level(plan: StartPlan, y: np.ndarray) -> float | None:
    """Return the output at the step the 63 % reading starts from (None: the rows before)."""
    if plan.onset_fitted and plan.fit_offset:
        return float(y[: plan.rest_rows].mean())
    if (plan.onset_fitted or plan.before_record) and not plan.fit_offset:
        return plan.level_value
    return None


def _solve(window: Record, plan: StartPlan, guess: TwoPointEstimate) -> CurveSolution:
    t, y = window.time_s, window.output
    fixed = plan.level_value
    y = y - fixed if fixed else y
    sol = solve_step_curve(
        t,
        y,
        plan.t0_s,
        a0=guess.a,
        theta0=guess.delay_s,
        fit_theta=plan.fit_theta,
        use_offset=plan.fit_offset,
    )
    if plan.fit_theta and not sol.converged and sol.theta == 0.0:
        sol = _at_zero_shift(t, y, plan, sol.a)
    if not sol.converged or not np.isfinite(sol.a):
        raise IdentificationError(
            f"{window.provenance.source}: step fit did not converge after {sol.iterations} "
            f"iterations (63 % estimate a = {guess.a:.4g} rad/s); check the step and output "
            "columns, and the time unit (pass --time-unit ms if the times are ms)"
        )
    if fixed:
        sol = replace(sol, offset=sol.offset + fixed, model=sol.model + fixed)
    return sol


def _at_zero_shift(t: np.ndarray, y: np.ndarray, plan: StartPlan, a0: float) -> CurveSolution:
    """Solve with the delay (or onset) held at its bound 0, where the search stalled.

    The search stops short when the data pull the shift below 0: the constrained optimum
    is then the fit with the shift fixed at 0. Its covariance is read at that point
    with the shift free (one Jacobian evaluation, no search step).
    """
    fixed = solve_step_curve(t, y, plan.t0_s, a0=a0, fit_theta=False, use_offset=plan.fit_offset)
    if not fixed.converged:
        return fixed
    at = solve_step_curve(
        t, y, plan.t0_s, a0=fixed.a, fit_theta=True, use_offset=plan.fit_offset, max_iter=0
    )
    return replace(at, converged=True, iterations=fixed.iterations)


def _onset(
    event: StepEvent, plan: StartPlan, sol: CurveSolution, t: np.ndarray, cov: np.ndarray
) -> tuple[StepEvent, np.ndarray, float]:
    """Move a fitted onset into the step time; the covariance then holds no delay row."""
    if not plan.onset_fitted:
        return event, cov, 0.0
    onset = plan.t0_s + sol.theta
    k = PARAMETERS.index("delay_s")
    var = float(cov[k, k])
    cov = cov.copy()
    cov[k, :] = 0.0
    cov[:, k] = 0.0
    index = int(np.searchsorted(t, onset, side="left"))
    return replace(event, time_s=onset, index=index, source=plan.found), cov, var


def _core(
    window: Record, event: StepEvent, plan: StartPlan, guess: TwoPointEstimate
) -> tuple[CurveSolution, np.ndarray, int]:
    """Solve, check the signs and the start, and return the checked covariance and dof."""
    t, src = window.time_s, window.provenance.source
    sol = _solve(window, plan, guess)
    dof = t.size - (2 + int(plan.fit_offset) + int(plan.fit_theta))
    if not (sol.a > 0 and sol.gain / event.amplitude_v > 0):
        raise IdentificationError(
            f"{src}: step fit gave k0 = {sol.gain / event.amplitude_v:.4g}, "
            f"a = {sol.a:.4g}; the data do not look like a first-order step response"
        )
    check_not_too_late(window, plan, plan.t0_s, sol.a, sol.theta)
    ctx = FitContext(src, sol.a, float(t[-1] - event.time_s), functools.partial(_sample_s, t))
    cov = _covariance(sol, sol.ssr / max(dof, 1), event.amplitude_v, ctx)
    return sol, cov, dof


def _sample_s(t: np.ndarray) -> float:
    """Return the median of the first 1000 sample intervals, s.

    Only those: an event log's first gaps are the widest.
    """
    head = t[:1001]
    return median(head[1:] - head[:-1])


def _planned(
    window: Record, event: StepEvent, plan: StartPlan, guess: TwoPointEstimate
) -> tuple[CurveSolution, np.ndarray, int, StepEvent, float]:
    """Fit as planned; return the step used (a fitted onset moved into it) and its variance."""
    try:
        sol, cov, dof = _core(window, event, plan, guess)
    except IdentificationError as err:
        raise IdentificationError(f"{err}{start_hint(window, event, plan)}") from err
    used, cov, onset_var = _onset(event, plan, sol, window.time_s, cov)
    return sol, cov, dof, used, onset_var


def fit_step(
    record: Record,
    *,
    dead_time: bool = False,
    offset: bool | None = None,
    initial_output: float = 0.0,
    amplitude_v: float | None = None,
    step_time_s: float | None = None,
    sign: Literal["strict", "auto"] = "strict",
) -> StepFit:
    """Fit the first-order step response to a record.

    Parameters
    ----------
    record
        The step log (see :func:`~motorloop.identify.importers.read_record`).
    dead_time
        Also fit a dead time θ >= 0.
    offset
        Fit the output at the step (True), fix it at ``initial_output`` (False), or
        decide (None): fitted when rows before the step show it, else at rest.
    initial_output
        The output at the step when it is not fitted (``--initial-speed``; default 0).
    amplitude_v
        Step amplitude in V; overrides the amplitude found in the input.
    step_time_s
        Step time when the record has no usable input channel; it may be at or before
        the first sample. Without it, the onset is read from the output.
    sign
        ``"strict"`` raises on an inverted output; ``"auto"`` negates and reports it.

    Returns
    -------
    StepFit
        With ``start`` saying which step time was used and why.

    Raises
    ------
    DataError
        No step, too few samples, a constant or saturated output, an inverted sign, a
        start the data cannot identify (:func:`~.stepstart.plan_start`).
    IdentificationError
        If the fit is singular or does not converge.

    Examples
    --------
    >>> import numpy as np
    >>> from motorloop.identify.record import make_record
    >>> t = np.linspace(0, 1, 501)
    >>> u = np.where(t >= 0.1, 2.0, 0.0)
    >>> y = np.where(t >= 0.1, 18.5 * 2.0 * (1 - np.exp(-40 * (t - 0.1))), 0.0)
    >>> fit = fit_step(make_record(t, u, y))
    >>> round(fit.plant.k0, 3), round(fit.plant.a, 3)
    (18.5, 40.0)
    """
    event = find_step(record, amplitude_v=amplitude_v, step_time_s=step_time_s)
    window = record
    if event.end_index < record.n_samples:
        window = record.segment(np.arange(record.n_samples) < event.end_index)
    check_output_usable(window.output, record.provenance.source, after=event.index)
    check_initial_output(window, offset, initial_output)
    first_level = initial_output if event.index == 0 and offset is not True else None
    guess = two_point_estimate(window, event, dead_time=dead_time, start_level=first_level)
    if first_level is not None and event.time_s < window.time_s[0]:
        check_moves_away(window, first_level, event.amplitude_v)
    rise = guess.k0 * event.amplitude_v
    window, caveats = _sign_check(window, rise, event.amplitude_v, sign)
    plan = plan_start(
        window, event, dead_time=dead_time, offset=offset, initial_output=initial_output
    )
    level = _guess_level(plan, window.output)
    if caveats or plan.onset_fitted or level != first_level:
        guess = two_point_estimate(window, event, dead_time=plan.fit_theta, start_level=level)
    t, y = window.time_s, window.output
    sol, cov, dof, used, onset_var = _planned(window, event, plan, guess)
    retry = onset_fallback(window, plan, used.index)
    if retry is not None:  # too few rows rest before the onset: fix the level at rest
        plan = retry
        guess = two_point_estimate(window, event, dead_time=True, start_level=plan.level_value)
        sol, cov, dof, used, onset_var = _planned(window, event, plan, guess)
    event = used
    delay = 0.0 if plan.onset_fitted else sol.theta
    model = sol.model
    values = {
        "k0": sol.gain / event.amplitude_v,
        "a": sol.a,
        "delay_s": delay,
        "offset": sol.offset,
    }
    fitted = [
        p
        for p in PARAMETERS
        if (p != "delay_s" or dead_time) and (p != "offset" or plan.fit_offset)
    ]
    variances = cov.diagonal().tolist()
    stderr = {p: math.sqrt(max(variances[PARAMETERS.index(p)], 0.0)) for p in fitted}
    if plan.onset_fitted or plan.before_record:  # the 63 % reading at the same step time
        guess = two_point_estimate(window, event, dead_time=dead_time, start_level=sol.offset)
    summary = fit_summary(y, model)
    caveats += summary.caveats + _cross_check(guess, values, stderr)
    caveats += start_caveats(window, event, plan, model, sol.gain)
    ci95 = confidence_intervals(values, stderr, dof)
    onset_ci = None
    if plan.onset_fitted:
        lo, hi = confidence_intervals(
            {"t": event.time_s}, {"t": math.sqrt(max(onset_var, 0.0))}, dof
        )["t"]
        onset_ci = (lo, hi)
    reading = read_delay(plan, event, delay, ci95.get("delay_s"), sol.offset, sol.gain)
    return StepFit(
        plant=FirstOrderPlant(values["k0"], values["a"], max(delay, 0.0)),
        offset=values["offset"],
        covariance=cov,
        ci95=ci95,
        fit_percent=summary.fit_percent,
        residual_rms=summary.residual_rms,
        time_s=t,
        measured=y,
        model=model,
        step=event,
        two_point=guess,
        caveats=tuple(caveats),
        dead_time=dead_time,
        fit_offset=plan.fit_offset,
        iterations=sol.iterations,
        start=describe_start(window, event, plan, sol.offset, onset_ci, reading),
        record=window,
    )
