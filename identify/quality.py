"""Data-quality checks: clipping, quantisation, saturation, and unusable outputs.

A :class:`Caveat` is reported beside a fit, never silently swallowed; the checks that
make a fit meaningless (a constant or fully saturated output) raise instead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from motorloop.errors import DataError
from motorloop.identify.sums import dot, mean

__all__ = [
    "Caveat",
    "check_output_usable",
    "output_caveats",
    "fit_caveats",
    "residual_caveats",
    "interval_widening",
    "FitSummary",
    "fit_summary",
    "percent_fit",
]


@dataclass(frozen=True, slots=True)
class Caveat:
    """One warning about the data or the fit."""

    kind: str
    """``clipping``, ``quantisation``, ``saturation``, ``sign``, ``disagreement``..."""
    message: str
    """One sentence naming what was seen and what to do."""

    def to_dict(self) -> dict[str, str]:
        """Return plain data."""
        return {"kind": self.kind, "message": self.message}


def check_output_usable(y: np.ndarray, source: str, *, after: int) -> None:
    """Raise if the output is constant, or pinned at one value after the step.

    Parameters
    ----------
    y
        Output samples of the fit window.
    source
        File name for the message.
    after
        Index of the first sample after the step.

    Raises
    ------
    DataError
        On a constant or fully saturated output.
    """
    top, bottom = float(y.max()), float(y.min())
    scale = max(abs(top), abs(bottom), 1e-300)
    if top - bottom <= 1e-12 * scale:
        raise DataError(
            f"{source}: the output is constant at {y[0]:g}; check the --speed column and that "
            "the motor was powered"
        )
    post = y[after:]
    top = _edge_fraction(post)
    if top >= 0.9:
        raise DataError(
            f"{source}: the output is saturated: {100 * top:.0f} % of the samples after the step "
            f"sit at one rail ({_rail(post):g}); use a smaller step or a wider sensor range"
        )


def _rail(y: np.ndarray) -> float:
    hi, lo = float(np.max(y)), float(np.min(y))
    return hi if np.count_nonzero(y == hi) >= np.count_nonzero(y == lo) else lo


def _edge_fraction(y: np.ndarray) -> float:
    if y.size == 0:
        return 0.0
    return max(np.count_nonzero(y == y.max()), np.count_nonzero(y == y.min())) / y.size


def _quantum(levels: np.ndarray) -> float:
    """Grid step of sorted distinct values, or 0 when they are not on a grid."""
    if levels.size < 3:
        return 0.0
    gaps = np.diff(levels)
    q = float(np.min(gaps))
    if not q > 0 or not np.isfinite(gaps).all():
        return 0.0
    # on a grid every gap is a whole number of quanta (a denormal q overflows: no grid)
    with np.errstate(over="ignore", invalid="ignore"):
        ratio = gaps / q
        on_grid = bool(np.all(np.abs(ratio - np.round(ratio)) < 1e-3))
    if on_grid:
        return q
    return 0.0


def output_caveats(
    y: np.ndarray, residual_rms: float, model: np.ndarray | None = None
) -> list[Caveat]:
    """Warn about coarse quantisation and about clipping at a sensor or ADC rail.

    See :func:`_clipped` for what counts as clipping: a flat run at the record's extreme
    while the model, driven by the input, goes on beyond it. Without a model nothing is
    called clipping. The quantisation grid is looked for in at most 20 000 evenly spaced
    samples: a warning heuristic, not part of the fit.
    """
    caveats = []
    stride = max(1, y.size // 20_000)
    ordered = np.sort(y[::stride])
    new = ordered[1:] != ordered[:-1]
    levels = int(np.count_nonzero(new)) + 1
    # a grid is only worth a warning with repeated levels: skip the search otherwise
    repeated = levels < 0.5 * ordered.size
    q = _quantum(ordered[np.concatenate(([True], new))]) if repeated else 0.0
    if q > 0 and repeated and q > 0.5 * residual_rms:
        caveats.append(
            Caveat(
                "quantisation",
                f"the output is quantised in steps of {q:.4g} ({levels} levels), comparable to the "
                f"fit residual {residual_rms:.3g}; use a finer ADC range or average several runs",
            )
        )
    if model is None or (stride == 1 and levels == ordered.size):
        return caveats  # no model, or every sample distinct: no flat run to look at
    for extreme, beyond in ((float(y.max()), 1.0), (float(y.min()), -1.0)):
        why = _clipped(y, extreme, beyond, q, residual_rms, model)
        if why:
            caveats.append(
                Caveat(
                    "clipping",
                    f"{int(np.count_nonzero(y == extreme))} samples sit exactly at "
                    f"{extreme:.6g} {why}: the signal looks clipped at the sensor or ADC range; "
                    "reduce the step or widen the range",
                )
            )
    return caveats


#: The shortest run of equal samples that can be a rail.
_MIN_RUN = 3


def _flat_runs(at: np.ndarray) -> np.ndarray:
    """Mask of the samples in runs of at least :data:`_MIN_RUN` consecutive ``at`` samples."""
    edges = np.flatnonzero(np.diff(np.concatenate(([0], at.view(np.int8), [0]))))
    out = np.zeros(at.size, dtype=bool)
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        if stop - start >= _MIN_RUN:
            out[start:stop] = True
    return out


def _clipped(
    y: np.ndarray, extreme: float, beyond: float, q: float, rms: float, model: np.ndarray
) -> str:
    """Say why the samples at ``extreme`` are a rail ("" when they are the signal there).

    Clipping is a flat run at the record's extreme while the input drives the signal
    beyond it. Either the signal arrives at the extreme and stays there, exactly flat,
    while the model (which the input drives) crosses past it by more than the noise and
    half a quantum; or an unquantised, noisy signal keeps returning to exactly the same
    extreme value (its noise is cut there).

    Not clipping: a motor at rest, in its dead zone or before a dead time (a run from
    the record's start, where the model stays on the extreme or moves *into* the record),
    and a steady state on a quantisation level (the model sits on it, within a quantum).
    """
    at = y == extreme
    count = int(np.count_nonzero(at))
    if count < max(_MIN_RUN, 0.01 * y.size):
        return ""
    flat = _flat_runs(at)
    entered = flat.copy()
    entered[: int(np.argmin(flat)) if flat[0] else 0] = False  # a run from the start: rest
    if entered.any():
        moving = ~flat
        dy = np.diff(y[moving]) if np.count_nonzero(moving) > 2 else np.zeros(1)
        noise = math.sqrt(dot(dy, dy) / (2 * dy.size))
        tol = 0.5 * q + noise + 1e-9 * float(np.ptp(y))
        if float(np.max(beyond * (model[entered] - extreme))) > tol:
            return "while the model goes on beyond it"
    if q == 0 and _cut_noise(y, at, extreme, beyond, rms):
        return "again and again, the edge of otherwise continuous noise"
    return ""


def _cut_noise(y: np.ndarray, at: np.ndarray, extreme: float, beyond: float, rms: float) -> bool:
    """Whether a noisy signal keeps touching ``extreme`` in short visits (noise cut off).

    A rest is one long run; a cut noise peak lasts a sample or two, and just inside the
    edge the signal takes many distinct values (noise, not a few quantisation levels).
    """
    runs = int(np.count_nonzero(np.diff(np.concatenate(([0], at.view(np.int8)))) == 1))
    if np.count_nonzero(at) > _MIN_RUN * runs:
        return False  # the visits are long: the signal rests there
    inside = y[(beyond * (extreme - y) > 0) & (beyond * (extreme - y) <= 2 * rms)]
    return np.unique(inside).size >= 10


def fit_caveats(y: np.ndarray, model: np.ndarray, fit_pct: float) -> list[Caveat]:
    """Warn when the model leaves much more error than the measurement noise explains.

    The noise is estimated from successive differences (von Neumann, 1941: for white
    noise E[(y[k+1]-y[k])^2] = 2 sigma^2; a smooth signal adds little at fast sampling).
    A fit below 90 % whose residual rms exceeds twice that noise is the model's fault,
    not the sensor's.
    """
    resid = y - model
    rms = math.sqrt(dot(resid, resid) / resid.size)
    return _poor_fit(y, rms, fit_pct)


def _poor_fit(y: np.ndarray, rms: float, fit_pct: float) -> list[Caveat]:
    """:func:`fit_caveats` with the residual rms already known."""
    if not np.isfinite(fit_pct) or fit_pct >= 90.0:
        return []
    dy = y[1:] - y[:-1]
    noise = math.sqrt(dot(dy, dy) / (2 * dy.size)) if y.size > 2 else 0.0
    if rms <= 2 * noise:
        return []
    return [
        Caveat(
            "poor-fit",
            f"fit {fit_pct:.1f} %: the model misses the data by {rms:.3g} rms against a noise "
            f"of about {noise:.3g}; check the columns and their units, the --window, or try "
            "--fit-dead-time / another model",
        )
    ]


def interval_widening(residuals: np.ndarray, scale: float = 0.0) -> tuple[float, float] | None:
    """Return (lag-1 autocorrelation, interval widening factor) when the factor exceeds 3.

    The factor is sqrt((1 + rho)/(1 - rho)) (see :func:`residual_caveats`); None when the
    residuals are too few, at rounding level of ``scale``, or the factor is at most 3.
    """
    r = residuals - mean(residuals)
    n = r.size
    denom = dot(r, r)
    # residuals at rounding level (noise-free data) carry no statistical meaning
    if n < 20 or denom <= (1e-9 * scale) ** 2 * n:
        return None
    rho = float(dot(r[1:], r[:-1]) / denom)
    if rho <= 0:
        return None
    factor = float(np.sqrt((1 + rho) / max(1 - rho, 1e-12)))
    return (rho, factor) if factor > 3.0 else None


def residual_caveats(residuals: np.ndarray, scale: float = 0.0) -> list[Caveat]:
    """Warn when correlated residuals make the confidence intervals much too narrow.

    For residuals with lag-1 autocorrelation rho the variance of a mean grows by about
    (1 + rho)/(1 - rho) (an AR(1) model of the noise; Box, Jenkins & Reinsel, *Time
    Series Analysis*, section 2.1): when that makes the intervals more than 3x too
    narrow, say so with the factor. Filtered sensor noise is common and harmless to
    the estimates, so a smaller correlation stays silent, as do residuals below 1e-9 of
    ``scale`` (the signal's range): rounding, not noise.
    """
    found = interval_widening(residuals, scale)
    if found is None:
        return []
    rho, factor = found
    return [
        Caveat(
            "correlated-residuals",
            f"the residuals are correlated (lag-1 autocorrelation {rho:.3f}), so the "
            f"confidence intervals are about {min(factor, 1e3):.0f}x too narrow: unmodelled "
            "dynamics, a nonlinearity or filtered noise; compare models or widen the intervals",
        )
    ]


def percent_fit(ssr: float, sst: float) -> float:
    """Return 100 (1 - sqrt(ssr / sst)), the NRMSE fit, from the two sums of squares.

    ``ssr`` is the residuals' and ``sst`` the measured output's about its mean; a
    constant output (sst = 0) gives NaN.
    """
    if sst == 0:
        return float("nan")
    return 100.0 * (1.0 - math.sqrt(ssr / sst))


@dataclass(frozen=True, slots=True)
class FitSummary:
    """What every time-domain fit reports beside its parameters."""

    fit_percent: float
    """NRMSE fit %, as MATLAB's ``compare`` reports."""
    residual_rms: float
    """Root mean square of the residuals."""
    caveats: list[Caveat]
    """Quantisation, clipping, poor-fit and correlated-residual warnings."""


def fit_summary(y: np.ndarray, model: np.ndarray) -> FitSummary:
    """Fit %, residual rms and the data caveats of a time-domain fit, residuals formed once.

    The same as :func:`~.step.fit_percent`, :func:`output_caveats`, :func:`fit_caveats`
    and :func:`residual_caveats` called in turn.
    """
    resid = y - model
    ssr = dot(resid, resid)
    dev = y - mean(y)
    rms = math.sqrt(ssr / y.size)
    fit_pct = percent_fit(ssr, dot(dev, dev))
    caveats = (
        output_caveats(y, rms, model)
        + _poor_fit(y, rms, fit_pct)
        + residual_caveats(resid, float(y.max() - y.min()))
    )
    return FitSummary(fit_pct, rms, caveats)
