"""Output-error identification from any input: staircases, APRBS, pulses, steps.

The model k0 a/(s + a) e^(-s theta) (+ offset) is simulated from the *measured* input
sequence, exactly discretised on the sample grid (:mod:`.zoh`), and its parameters
minimise the squared output error, as MATLAB's ``procest``/``tfest`` do (Ljung,
*System Identification*, 2nd ed., 1999, section 4.2, the output-error model). A step is
the special case of an input with one change. k0 and the offset enter linearly, so they
are solved exactly for each (a, theta) and the search runs over log a and theta
(variable projection, Golub & Pereyra 1973, with Kaufman's Jacobian) with
Levenberg-Marquardt damping. The record may start in a transient (a window cut from a
longer run): the initial deviation from steady state, decaying as e^(-a t), is a third
linear parameter, as ``tfest``'s estimated initial condition is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from motorloop.errors import DataError, IdentificationError
from motorloop.identify.covariance import FitContext, checked_covariance
from motorloop.identify.quality import Caveat, fit_summary
from motorloop.identify.record import Record
from motorloop.identify.step import PARAMETERS, TimeFit, confidence_intervals
from motorloop.identify.sums import dot, unit_scale
from motorloop.identify.zoh import held_input, zoh_response, zoh_responses
from motorloop.model import FirstOrderPlant

__all__ = ["OutputErrorFit", "fit_output_error", "input_changes", "change_indices"]

#: Convergence: the Gauss-Newton step would lower the SSR by less than this times sigma^2
#: (the remaining step is then ~3e-5 standard errors).
_RTOL = 1e-9

#: From this many samples the start is refined on the decimated record first (below it a
#: step on every sample costs about what one on the decimated record does).
_REFINE_FROM = 50_000


@dataclass(frozen=True, slots=True)
class OutputErrorFit(TimeFit):
    """An output-error fit of the first-order model to a record with any input."""

    caveats: tuple[Caveat, ...]
    """Warnings about the data and the fit."""
    dead_time: bool
    """Whether the dead time was fitted."""
    fit_offset: bool
    """Whether the offset was fitted."""
    iterations: int
    """Solver iterations."""
    input_changes: int
    """Number of input level changes in the record."""
    initial_deviation: float
    """Output at the first sample minus its steady-state value (a transient in progress)."""
    record: Record = field(repr=False)
    """The record fitted."""
    method: str = "oe-lsq"
    """Estimator name, as written in model files."""


def input_changes(u: np.ndarray) -> int:
    """Count the level changes of a (held) input: jumps above 5 % of its range and noise.

    Consecutive jumping samples count once, so a measured, slightly smeared edge is one
    change.

    Examples
    --------
    >>> import numpy as np
    >>> input_changes(np.array([0, 0, 1, 1, 2, 2, 0.5, 0.5]))
    3
    """
    return int(change_indices(u).size)


def change_indices(u: np.ndarray) -> np.ndarray:
    """Return the index of the first sample at each new input level (see input_changes)."""
    if u.size < 2:
        return np.zeros(0, dtype=np.intp)
    du = np.abs(np.diff(u))
    noise = float(np.median(du))
    moved = du > max(10 * noise, 0.05 * float(np.ptp(u)), 1e-12)
    first = moved & ~np.concatenate([[False], moved[:-1]])
    return np.flatnonzero(first) + 1


class _State:
    """One evaluation of the model at (a, theta): the workspace rows and their Gram matrix.

    ``rows`` holds, per sample: the forced response s, the initial transient e^(-a t),
    [the offset's ones,] the data y, then (with the sensitivities) ds/da, t e^(-a t) and
    ds/dtheta; every inner product the fit needs comes from their one Gram matrix.
    """

    __slots__ = ("a", "theta", "rows", "resid", "gram", "coef", "ssr", "raw_dot_resid")

    def __init__(self, n: int, lin: int) -> None:
        self.rows = np.empty((lin + 4, n))
        self.resid = np.empty(n)
        self.a = self.theta = self.ssr = math.nan
        self.gram: np.ndarray = np.zeros(0)
        self.coef: np.ndarray = np.zeros(0)
        self.raw_dot_resid: np.ndarray = np.zeros(0)


class _Problem:
    """The data, and the workspaces that evaluate the model on them.

    ``every`` > 1 fits every ``every``-th output sample only (a coarse start), with the
    model still driven exactly by the whole held input.
    """

    def __init__(self, t, u, y, use_offset: bool, every: int = 1) -> None:
        self.input_t, self.u, self.use_offset = t, u, use_offset
        self.t, self.y = t[::every], y[::every]
        self.held = held_input(t, u, None if every == 1 else self.t)
        self.n = self.t.size
        self.elapsed = self.t - t[0]
        self.lin = 3 if use_offset else 2  # linear regressors: s, the transient[, ones]
        self._spare: _State | None = None

    def state(self) -> _State:
        """Return a workspace (one allocation per problem, reused by every evaluation)."""
        if self._spare is not None:
            st, self._spare = self._spare, None
            return st
        st = _State(self.n, self.lin)
        if self.use_offset:
            st.rows[2] = 1.0
        st.rows[self.lin] = self.y
        return st

    def release(self, st: _State) -> None:
        """Give back a workspace no longer needed."""
        self._spare = st

    def evaluate(self, a: float, theta: float, sensitivity: bool, st: _State) -> _State:
        """Simulate at (a, theta) into ``st``; solve the linear coefficients; the SSR."""
        k, rows = self.lin, st.rows
        out = (rows[0], rows[k + 1], rows[k + 3])
        zoh_response(
            self.input_t, self.u, a, theta, sensitivity=sensitivity, out=out, held=self.held
        )
        np.multiply(self.elapsed, -a, out=rows[1])
        np.exp(rows[1], out=rows[1])
        used = k + 1
        if sensitivity:
            np.multiply(self.elapsed, rows[1], out=rows[k + 2])
            used = k + 4
        gram = rows[:used] @ rows[:used].T
        try:
            coef = np.linalg.solve(gram[:k, :k], gram[:k, k])
        except np.linalg.LinAlgError:
            coef = np.linalg.lstsq(rows[:k].T, self.y, rcond=None)[0]
        np.matmul(coef, rows[:k], out=st.resid)
        np.subtract(self.y, st.resid, out=st.resid)  # not yy - coef.rhs: that cancels
        st.a, st.theta, st.gram, st.coef = a, theta, gram, coef
        st.ssr = dot(st.resid, st.resid)
        st.raw_dot_resid = rows[:used] @ st.resid if sensitivity else np.zeros(0)
        return st

    def ssr(self, a: float, theta: float) -> float:
        st = self.state()
        value = self.evaluate(a, theta, False, st).ssr
        self.release(st)
        return value

    def ssrs(self, a: np.ndarray | float, theta: np.ndarray | float) -> np.ndarray:
        """Return the SSR of many (a, theta) candidates, simulated and solved together."""
        a, theta = np.broadcast_arrays(np.asarray(a, dtype=float), np.asarray(theta, dtype=float))
        k = self.lin
        cols = np.empty((k, a.size, self.n))
        cols[0] = zoh_responses(self.held, a, theta)
        np.exp(np.multiply.outer(-a, self.elapsed), out=cols[1])
        if self.use_offset:
            cols[2] = 1.0
        gram = np.empty((a.size, k, k))
        for i in range(k):
            for j in range(i, k):
                gram[:, i, j] = gram[:, j, i] = np.einsum("mn,mn->m", cols[i], cols[j])
        rhs = cols @ self.y  # (k, m)
        try:
            coef = np.linalg.solve(gram, rhs.T[:, :, None])[:, :, 0].T
        except np.linalg.LinAlgError:  # a singular candidate: each by least squares
            coef = np.stack(
                [np.linalg.lstsq(cols[:, i].T, self.y, rcond=None)[0] for i in range(a.size)],
                axis=1,
            )
        resid = self.y - np.einsum("km,kmn->mn", coef, cols)  # not yy - coef.rhs
        return np.einsum("mn,mn->m", resid, resid)


def _initial(p: _Problem, fit_theta: bool, coarse: _Problem | None = None) -> tuple[float, float]:
    """Coarse search of a (then theta, then a again) on a decimated record.

    The output is decimated to ~2 000-4 000 samples, but never below 5 samples per
    shortest input hold (so every transient keeps samples that show it), while the model
    is still driven by the whole held input, so the decimated problem is exact.
    ``coarse`` is :func:`_coarse` of ``p``, when the caller has it.
    """
    coarse = coarse or _coarse(p)
    span = float(p.t[-1] - p.t[0])
    h = float(np.median(np.diff(p.t)))
    m = p.n // coarse.n
    grid_a = np.geomspace(0.3 / span, 3.0 / (h * m), 28)
    a = float(grid_a[_best(coarse.ssrs(grid_a, 0.0))])
    if not fit_theta:
        return a, 0.0
    grid_t = np.concatenate([[0.0], np.geomspace(h, min(0.3 * span, 3.0 / a), 12)])
    theta = float(grid_t[_best(coarse.ssrs(a, grid_t))])
    near = a * np.geomspace(0.5, 2.0, 9)
    return float(near[_best(coarse.ssrs(near, theta))]), theta


def _best(ssr: np.ndarray) -> int:
    """Return the first candidate of least SSR (a nan never wins, as with ``min``)."""
    return int(np.argmin(np.where(np.isnan(ssr), np.inf, ssr)))


def _coarse(p: _Problem) -> _Problem:
    """Return the decimated problem of :func:`_initial` (``p`` itself for a short record)."""
    changes = change_indices(p.u)
    hold = int(np.min(np.diff(changes))) if changes.size > 1 else p.n
    m = max(1, min(p.n // 2_000, hold // 5))
    return _Problem(p.input_t, p.u, p.y, p.use_offset, every=m) if m > 1 else p


def _start(p: _Problem, fit_theta: bool) -> tuple[float, float]:
    """Return the coarse search's start, refined by Gauss-Newton on the decimated record.

    The refined point is a few standard errors from the optimum on every sample, so the
    fit there converges in two or three steps, each on the whole record.
    """
    coarse = _coarse(p)
    a, theta = _initial(p, fit_theta, coarse)
    if coarse is p or p.n < _REFINE_FROM:  # a short record: the full fit is as cheap
        return a, theta
    st = _solve(coarse, a, theta, fit_theta)[0]
    return st.a, st.theta


def _mix(st: _State, fit_theta: bool) -> np.ndarray:
    """Columns over the rows that give the nonlinear Jacobian columns of log a (and theta).

    With the linear coefficients held: d/dlog a = a (k0 ds/da - dev t e^(-a t)) and
    d/dtheta = k0 ds/dtheta.
    """
    k = len(st.coef)
    mix = np.zeros((k + 4, 2 if fit_theta else 1))
    k0, dev = float(st.coef[0]), float(st.coef[1])
    mix[k + 1, 0], mix[k + 2, 0] = st.a * k0, -st.a * dev
    if fit_theta:
        mix[k + 3, 1] = k0
    return mix


def _reduced(st: _State, fit_theta: bool) -> tuple[np.ndarray, np.ndarray]:
    """Kaufman's normal matrix and gradient: the linear span projected out.

    Both come from the rows' Gram matrix (the Schur complement of the linear block) and
    from the rows' products with the residual, so no n-long column is formed.
    """
    k, mix = len(st.coef), _mix(st, fit_theta)
    g = st.gram
    nn, nb = mix.T @ g @ mix, mix.T @ g[:, :k]
    proj = np.linalg.lstsq(g[:k, :k], nb.T, rcond=None)[0]
    normal = nn - nb @ proj
    grad = mix.T @ st.raw_dot_resid - proj.T @ st.raw_dot_resid[:k]
    return 0.5 * (normal + normal.T), grad


def _solve(p: _Problem, a: float, theta: float, fit_theta: bool) -> tuple[_State, int, bool]:
    """Levenberg-Marquardt on (log a, theta); every accepted trial is the next iterate."""
    lam, it, converged = 1e-3, 0, False
    st = p.evaluate(a, theta, True, p.state())
    trial_st = p.state()
    for it in range(1, 101):  # noqa: B007 - the count is returned
        normal, grad = _reduced(st, fit_theta)
        sigma2 = st.ssr / max(p.n - 5, 1)
        try:
            gn = np.linalg.solve(normal, grad)
        except np.linalg.LinAlgError:
            break
        if float(grad @ gn) <= _RTOL * sigma2:
            converged = True
            break
        accepted = False
        while lam < 1e12:
            step = np.linalg.solve(normal + lam * np.diag(np.diag(normal)), grad)
            a_new = st.a * math.exp(float(np.clip(step[0], -3.0, 3.0)))
            th_new = max(st.theta + float(step[1]), 0.0) if fit_theta else 0.0
            p.evaluate(a_new, th_new, True, trial_st)
            if trial_st.ssr <= st.ssr:
                accepted = True
                lam = max(lam / 10.0, 1e-9)
                break
            lam *= 10.0
        if not accepted:
            converged = True  # no descent left: a (local) minimum
            break
        a, theta = st.a, st.theta
        st, trial_st = trial_st, st
        small = abs(st.a - a) <= 1e-10 * a and abs(st.theta - theta) <= 1e-10 / a
        if small:  # below what the SSR's rounding resolves (noise-free data end here)
            converged = True
            break
    p.release(trial_st)
    return st, it, converged


def _context(record: Record, a: float) -> FitContext:
    t = record.time_s
    return FitContext(
        record.provenance.source, a, float(t[-1] - t[0]), lambda: record.sample_time_s
    )


def fit_output_error(
    record: Record,
    *,
    dead_time: bool = False,
    offset: bool = True,
    sign: Literal["strict", "auto"] = "strict",
) -> OutputErrorFit:
    """Fit k0, a (and dead time and offset) to a record with any measured input.

    Parameters
    ----------
    record
        The log; its input channel drives the model.
    dead_time
        Also fit a dead time θ >= 0.
    offset
        Fit the output offset (else it is fixed at 0).
    sign
        ``"strict"`` raises on a negative gain (an inverted output); ``"auto"`` negates
        the output and reports it.

    Returns
    -------
    OutputErrorFit

    Raises
    ------
    DataError
        No input channel, a constant input, or an inverted sign with ``sign="strict"``.
    IdentificationError
        If the data do not determine the model (see :mod:`.covariance`).

    Examples
    --------
    >>> import numpy as np
    >>> from motorloop.identify.record import make_record
    >>> from motorloop.identify.zoh import held_input, zoh_response, zoh_responses
    >>> t = np.arange(0, 2, 1e-3)
    >>> u = np.repeat([0.0, 1.0, 3.0, 2.0], 500)
    >>> y = 18.5 * zoh_response(t, u, 40.0)[0]
    >>> fit = fit_output_error(make_record(t, u, y))
    >>> round(fit.plant.k0, 3), round(fit.plant.a, 3)
    (18.5, 40.0)
    """
    src = record.provenance.source
    u = record.input
    if u is None or np.ptp(u) <= 1e-9 * max(1.0, float(np.max(np.abs(u)))):
        raise DataError(
            f"{src}: the output-error fit needs a varying input channel; pass --input COL"
        )
    # input and output divided by powers of two near their sizes (exact): the search
    # sees numbers of order 1 whatever the units, and k0 scales back by their ratio
    units = (unit_scale(u), unit_scale(record.output))
    p = _Problem(record.time_s, u / units[0], record.output / units[1], offset)
    a, theta = _start(p, dead_time)
    st, iterations, converged = _solve(p, a, theta, dead_time)
    k0 = float(st.coef[0]) * units[1] / units[0]
    if k0 < 0:
        if sign != "auto":
            raise DataError(
                f"{src}: the output falls when the input rises (gain {k0:.4g}): the "
                "tachometer sign looks inverted; pass --invert, or --auto-sign"
            )
        flipped = fit_output_error(record.inverted(), dead_time=dead_time, offset=offset)
        note = Caveat("sign", "the output fell when the input rose; it was negated")
        return _with_caveat(flipped, note)
    if not converged:
        raise IdentificationError(
            f"{src}: the output-error fit did not converge in {iterations} iterations; "
            "check the input and output columns and their units"
        )
    return _result(record, p, st, iterations, dead_time, units)


def _with_caveat(fit: OutputErrorFit, caveat: Caveat) -> OutputErrorFit:
    from dataclasses import replace

    return replace(fit, caveats=(caveat, *fit.caveats))


def _result(record, p, st: _State, iterations, dead_time, units) -> OutputErrorFit:
    """Return the fit in the record's units, from the solution on the scaled data."""
    a, theta, coef, ssr, k = st.a, st.theta, st.coef, st.ssr, p.lin
    k0, dev = float(coef[0]), float(coef[1])
    off = float(coef[2]) if p.use_offset else 0.0
    # each parameter's Jacobian column as a combination of the workspace rows
    cols = {name: np.zeros(k + 4) for name in (*PARAMETERS, "initial")}
    cols["k0"][0] = 1.0
    cols["a"][k + 1], cols["a"][k + 2] = k0, -dev
    cols["delay_s"][k + 3] = k0
    cols["initial"][1] = 1.0
    if p.use_offset:
        cols["offset"][2] = 1.0
    names = tuple(
        n
        for n in (*PARAMETERS, "initial")
        if (n != "delay_s" or dead_time) and (n != "offset" or p.use_offset)
    )
    mix = np.stack([cols[n] for n in names], axis=1)
    dof = p.n - len(names)
    sigma2 = ssr / max(dof, 1)
    u_unit, y_unit = units
    # each parameter in the record's units is the scaled one times this factor
    factor = {"k0": y_unit / u_unit, "a": 1.0, "delay_s": 1.0, "offset": y_unit, "initial": y_unit}
    values = {"k0": k0 * factor["k0"], "a": a, "delay_s": theta, "offset": off * y_unit}
    scaled = {"k0": k0, "a": a, "delay_s": theta, "offset": off}
    inner = checked_covariance(mix.T @ st.gram @ mix, sigma2, names, scaled, _context(record, a))
    f = np.array([factor[n] for n in names])
    inner = inner * np.outer(f, f)
    cov = np.zeros((4, 4))
    kept = [i for i, n in enumerate(names) if n in PARAMETERS]
    idx = [PARAMETERS.index(names[i]) for i in kept]
    cov[np.ix_(idx, idx)] = inner[np.ix_(kept, kept)]
    stderr = {names[i]: float(math.sqrt(max(inner[i, i], 0.0))) for i in kept}
    model = np.subtract(p.y, st.resid, out=st.resid)  # off + k0 s + dev e^(-a t)
    model *= y_unit
    summary = fit_summary(record.output, model)
    return OutputErrorFit(
        plant=FirstOrderPlant(values["k0"], a, theta),
        offset=values["offset"],
        covariance=cov,
        ci95=confidence_intervals(values, stderr, dof),
        fit_percent=summary.fit_percent,
        residual_rms=summary.residual_rms,
        time_s=p.t,
        measured=record.output,
        model=model,
        caveats=tuple(summary.caveats),
        dead_time=dead_time,
        fit_offset=p.use_offset,
        iterations=iterations,
        input_changes=input_changes(p.u),
        record=record,
        initial_deviation=dev * y_unit,
    )
