"""The parameter covariance of a least-squares fit, checked before anyone trusts it.

``sigma^2 (J^T J)^-1`` is only meaningful when ``J^T J`` is well conditioned: a record
shorter than one time constant, a time constant shorter than the sample interval or an
input that never moves leaves directions the data do not determine, and the inverse
then holds huge or negative "variances" (zero-width or absurd intervals). The matrix is
equilibrated (unit diagonal) before its condition number is read, so parameters of
different units compare fairly (Seber & Wild, *Nonlinear Regression*, 1989, section 3.4).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from motorloop.errors import IdentificationError

__all__ = ["FitContext", "checked_covariance", "MAX_CONDITION"]

#: Largest condition number of the equilibrated normal matrix accepted (1/sqrt(eps)-ish:
#: beyond it the covariance has lost most of its digits).
MAX_CONDITION = 1e10

#: A fit whose relative standard error of k0 or a exceeds this is not an identification.
MAX_RELATIVE_STDERR = 0.5

#: The same limit for a record shorter than one time constant.
MAX_RELATIVE_STDERR_SHORT = 0.1


@dataclass(frozen=True, slots=True)
class FitContext:
    """What a refusal message needs to say why the data do not determine the model."""

    source: str
    """The file name."""
    a: float
    """The fitted pole, rad/s."""
    span_s: float
    """Duration of the data that carry information (after the step, or the whole record), s."""
    sample_interval: Callable[[], float]
    """Return the median sample interval, s: called only to explain a refusal (a median
    per fit costs more than the rest of the check on a short record)."""


def _reason(ctx: FitContext) -> str:
    tc = 1.0 / ctx.a if ctx.a > 0 else float("inf")
    if ctx.span_s < tc:
        return (
            f"the record is shorter than one time constant ({ctx.span_s:.3g} s of data, "
            f"1/a = {tc:.3g} s): record longer or fix a"
        )
    sample_s = ctx.sample_interval()
    if tc < sample_s:
        return (
            f"the time constant 1/a = {tc:.3g} s is shorter than the sample interval "
            f"{sample_s:.3g} s: sample faster (or check the time unit)"
        )
    return (
        "the input does not excite the model enough to tell its parameters apart: use a "
        "larger step or a richer input, or fit fewer parameters (no dead time / --no-offset)"
    )


@functools.cache
def _lapack_eigh() -> Callable[..., Any]:
    from scipy.linalg.lapack import dsyev

    return dsyev


def _eigh(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (ascending) and eigenvectors of a small symmetric matrix.

    LAPACK's ``dsyev`` directly: the matrices here are at most 5x5, where the
    validation in ``numpy.linalg.eigh`` costs several times the decomposition.
    """
    lam, vec, info = _lapack_eigh()(matrix)
    if info != 0:
        raise np.linalg.LinAlgError(f"dsyev did not converge (info {info})")
    return lam, vec


def checked_covariance(
    normal: np.ndarray,
    sigma2: float,
    names: tuple[str, ...],
    values: dict[str, float],
    ctx: FitContext,
) -> np.ndarray:
    """Return ``sigma2 * inv(normal)``, symmetric, or refuse a non-identifiable fit.

    Parameters
    ----------
    normal
        ``J^T J`` over ``names``.
    sigma2
        Residual variance.
    names
        Parameter names of the rows.
    values
        Fitted values by name (for the relative standard errors of ``k0`` and ``a``).
    ctx
        What the refusal message reports.

    Raises
    ------
    IdentificationError
        If the normal matrix is singular, ill-conditioned, the covariance is not positive
        semi-definite, or k0 or a has a relative standard error above 50 % (10 % on a
        record shorter than one time constant).
    """
    # at most 5x5: plain floats beat NumPy's per-call cost everywhere but the eigensolver
    rows = np.asarray(normal, dtype=float).tolist()
    size = range(len(rows))
    scale = [math.sqrt(abs(rows[i][i])) for i in size]
    if not all(math.isfinite(v) for row in rows for v in row) or 0.0 in scale:
        raise IdentificationError(f"{ctx.source}: the fit is singular; {_reason(ctx)}")
    equil = [[0.5 * (rows[i][j] + rows[j][i]) / (scale[i] * scale[j]) for j in size] for i in size]
    # one symmetric eigendecomposition gives the condition number, the definiteness and
    # the inverse (a J^T J is PSD in exact arithmetic; a negative eigenvalue is rounding
    # swamping a direction the data do not determine)
    try:
        lam, vec = _eigh(np.array(equil))
    except np.linalg.LinAlgError:
        raise IdentificationError(f"{ctx.source}: the fit is singular; {_reason(ctx)}") from None
    low, high = float(lam[0]), float(lam[-1])
    if not (math.isfinite(low) and math.isfinite(high)) or low <= 0:
        raise IdentificationError(
            f"{ctx.source}: the covariance is not positive definite; " + _reason(ctx)
        )
    cond = high / low
    if cond > MAX_CONDITION:
        raise IdentificationError(
            f"{ctx.source}: the fit is not identifiable (condition number {cond:.2g}); "
            + _reason(ctx)
        )
    inv = ((vec * (sigma2 / lam)) @ vec.T).tolist()
    cov = [[0.5 * (inv[i][j] + inv[j][i]) / (scale[i] * scale[j]) for j in size] for i in size]
    # shorter than one time constant, k0 is an extrapolation of the initial slope: only
    # a tight interval makes it an identification
    short = ctx.span_s * ctx.a < 1.0
    limit = MAX_RELATIVE_STDERR_SHORT if short else MAX_RELATIVE_STDERR
    for name in ("k0", "a"):
        if name in names and values[name] != 0:
            k = names.index(name)
            rel = math.sqrt(max(cov[k][k], 0.0)) / abs(values[name])
            if rel > limit:
                raise IdentificationError(
                    f"{ctx.source}: {name} = {values[name]:.4g} has a standard error of "
                    f"{100 * rel:.0f} % of itself, so the data do not determine it; " + _reason(ctx)
                )
    return np.array(cov)
