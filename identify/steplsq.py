"""The least-squares core of the step fit, by variable projection.

Model (guide question 3.1, shifted to the step time ``t0`` and delayed by ``theta``)::

    y(t) = offset + g * s(t),   s(t) = 1 - exp(-a (t - t0 - theta))  for t > t0 + theta, else 0

with ``g = k0 A``. The offset and ``g`` enter linearly, so for any ``(a, theta)`` they
are solved exactly by a 2x2 linear least-squares problem; the search runs only over the
nonlinear pair (Golub & Pereyra 1973, "The differentiation of pseudo-inverses and
nonlinear least squares problems whose variables separate", SIAM J. Numer. Anal. 10;
the Gauss-Newton step uses Kaufman's 1975 simplification, which at the linear optimum
equals the Schur complement of the full normal equations). Jacobians are analytic and
only the samples after ``t0 + theta`` are touched, so one iteration costs about one
``exp`` over the data. Levenberg-Marquardt damping keeps the step safe far from the
optimum.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import numpy as np

from motorloop.errors import IdentificationError
from motorloop.identify.sums import SHORT, dot, mean, unit_scale

__all__ = ["CurveSolution", "solve_step_curve", "step_curve"]


@dataclass(frozen=True, slots=True)
class CurveSolution:
    """The solver's raw answer (internal; :func:`~.step.fit_step` wraps it)."""

    offset: float
    gain: float
    a: float
    theta: float
    ssr: float
    jacobian_names: tuple[str, ...]
    normal_matrix: np.ndarray
    iterations: int
    converged: bool
    model: np.ndarray
    """Model output at every sample, from the final iteration's exponentials."""


def step_curve(
    t: np.ndarray, t0: float, offset: float, gain: float, a: float, theta: float
) -> np.ndarray:
    """Evaluate ``offset + gain * (1 - exp(-a (t - t0 - theta)))`` (0 before the delay)."""
    tau = np.maximum(t - t0 - theta, 0.0)
    return offset + gain * -np.expm1(-a * tau)


#: The normal matrices are at most 4x4: plain Python beats NumPy's per-call overhead.
Matrix = list[list[float]]

_SUM = np.add.reduce


class _Data:
    """The data and the sums that do not depend on (a, theta), computed once."""

    def __init__(
        self, t: np.ndarray, y: np.ndarray, t0: float, use_offset: bool, level: float
    ) -> None:
        """Hold ``y - level`` (fitting around the mean keeps the sums' digits)."""
        self.t, self.t0, self.use_offset = t, t0, use_offset
        self.n = t.size
        self.rows: np.ndarray | None = None
        self.rows_at = (math.nan, math.nan)  # the (a, theta) whose e rows 2-3 hold
        self.views_at = -1  # the k of ``views``: (rows, t, e row, tau e row, columns)
        self.views: tuple[np.ndarray, ...] = ()
        self.tail_sum: np.ndarray | None = None
        if self.n < SHORT:
            # rows 1, y, e, tau e: rows 2-3 are rewritten at each (a, theta)
            self.rows = np.empty((4, self.n))
            self.rows[0] = 1.0
            self.y = np.subtract(y, level, out=self.rows[1])
        else:
            self.y = y - level
            # tail_sum[k] = sum(y[k:]), so the sum after the delay is O(1)
            self.tail_sum = np.concatenate([np.cumsum(self.y[::-1])[::-1], [0.0]])
        self.sum_y, self.sum_yy = float(self.y.sum()), dot(self.y, self.y)


@dataclass(slots=True)
class _State:
    """One (a, theta) point: the solved linear parameters and the sums reused later.

    The sums run over the samples after the delay, with e = exp(-a tau) and tau the
    time since the delayed step.
    """

    a: float
    theta: float
    offset: float
    gain: float
    ssr: float
    k: int
    se: float
    see: float
    sye: float
    ste: float
    stee: float
    stte: float
    syte: float


def _linear(
    d: _Data, m: int, sy: float, se: float, see: float, sye: float
) -> tuple[float, float, float]:
    """Solve offset and gain for s = 1 - e on the last m samples; return them and the SSR.

    ``sy`` is the sum of y over those samples, ``se``, ``see``, ``sye`` those of e, e^2, ye.
    """
    s1, ss, ys = m - se, m - 2 * se + see, sy - sye
    if not d.use_offset:
        gain = ys / ss if ss > 0 else 0.0
        return 0.0, gain, max(d.sum_yy - gain * ys, 0.0)
    det = d.n * ss - s1 * s1
    if det <= 0:
        return d.sum_y / d.n, 0.0, max(d.sum_yy - d.sum_y**2 / d.n, 0.0)
    gain = (d.n * ys - s1 * d.sum_y) / det
    offset = (d.sum_y - gain * s1) / d.n
    return offset, gain, max(d.sum_yy - offset * d.sum_y - gain * ys, 0.0)


def _sums(d: _Data, k: int, a: float, theta: float) -> list[float]:
    """Return sy, se, see, sye, ste, stee, stte, syte over the samples from ``k``."""
    if d.rows is None:
        tau = d.t[k:] - (d.t0 + theta)
        tail = cast(np.ndarray, d.tail_sum)  # set whenever rows is not
        e = np.exp(-a * tau)
        te = tau * e
        y = d.y[k:]
        return [float(tail[k]), float(_SUM(e)), dot(e, e), dot(y, e)] + [
            float(_SUM(te)),
            dot(te, e),
            dot(te, te),
            dot(y, te),
        ]
    if d.views_at != k:  # the search keeps k for most steps: reuse its views
        rows = d.rows[:, k:]
        d.views, d.views_at = (rows, d.t[k:], rows[2], rows[3], rows[1:].T), k
    rows, t, e, te, columns = d.views
    tau = np.subtract(t, d.t0 + theta, out=te)
    np.multiply(tau, -a, out=e)
    np.exp(e, out=e)
    np.multiply(tau, e, out=te)  # tau e, in place of tau
    d.rows_at = (a, theta)
    # one product: rows 1, y, e, tau e against columns y, e, tau e
    (sy, se, ste), (_, sye, syte), (_, see, stee), (_, _, stte) = (rows @ columns).tolist()
    return [sy, se, see, sye, ste, stee, stte, syte]


def _evaluate(d: _Data, a: float, theta: float) -> _State:
    k = int(d.t.searchsorted(d.t0 + theta, side="right"))
    sy, *sums = _sums(d, k, a, theta)
    offset, gain, ssr = _linear(d, d.n - k, sy, *sums[:3])
    return _State(a, theta, offset, gain, ssr, k, *sums)


def _normal_and_gradient(
    d: _Data, st: _State, fit_theta: bool
) -> tuple[Matrix, list[float], tuple[str, ...]]:
    """J^T J over (offset, gain, a, theta) and J^T r over the nonlinear ones, from sums.

    The Jacobian columns are 1, s = 1 - e, g tau e and -g a e; every product of two of
    them is a combination of the state's sums over the samples after the delay. Only the
    rows and columns of the fitted parameters are formed.
    """
    ste, stee, stte, syte = st.ste, st.stee, st.stte, st.syte
    m, se, see, g, a = d.n - st.k, st.se, st.see, st.gain, st.a
    c_g = st.offset + g
    # cols: offset, gain(s), a(g te), theta(-g a e)
    g01, g02, g11, g12 = m - se, g * ste, m - 2 * se + see, g * (ste - stee)
    g22 = g * g * stte
    r_te = syte - c_g * ste + g * stee
    if fit_theta:
        g03, g13 = -g * a * se, -g * a * (se - see)
        g23, g33 = -g * g * a * stee, g * g * a * a * see
        r_e = st.sye - c_g * se + g * see
        grad = [g * r_te, -g * a * r_e]
        if not d.use_offset:
            return [[g11, g12, g13], [g12, g22, g23], [g13, g23, g33]], grad, _NAMES[1:]
        gram = [
            [float(d.n), g01, g02, g03],
            [g01, g11, g12, g13],
            [g02, g12, g22, g23],
            [g03, g13, g23, g33],
        ]
        return gram, grad, _NAMES
    if not d.use_offset:
        return [[g11, g12], [g12, g22]], [g * r_te], _NAMES[1:3]
    return [[float(d.n), g01, g02], [g01, g11, g12], [g02, g12, g22]], [g * r_te], _NAMES[:3]


_NAMES = ("offset", "gain", "a", "theta")


def _solve(a: Matrix, b: Matrix) -> Matrix:
    """Solve a x = b (b with several columns) by Gauss-Jordan with partial pivoting."""
    n = len(a)
    if n == 1:
        if a[0][0] == 0.0 or not math.isfinite(a[0][0]):
            raise np.linalg.LinAlgError("singular matrix")
        return [[v / a[0][0] for v in b[0]]]
    if n == 2:
        det = a[0][0] * a[1][1] - a[0][1] * a[1][0]
        if det == 0.0 or not math.isfinite(det):
            raise np.linalg.LinAlgError("singular matrix")
        return [
            [(a[1][1] * p - a[0][1] * q) / det for p, q in zip(b[0], b[1], strict=True)],
            [(a[0][0] * q - a[1][0] * p) / det for p, q in zip(b[0], b[1], strict=True)],
        ]
    m = [row[:] + rhs[:] for row, rhs in zip(a, b, strict=True)]
    for col in range(n):
        piv = max(range(col, n), key=lambda r: abs(m[r][col]))
        if m[piv][col] == 0.0 or not math.isfinite(m[piv][col]):
            raise np.linalg.LinAlgError("singular matrix")
        m[col], m[piv] = m[piv], m[col]
        inv = 1.0 / m[col][col]
        m[col] = [v * inv for v in m[col]]
        for r in range(n):
            if r != col and m[r][col] != 0.0:
                f = m[r][col]
                m[r] = [vr - f * vc for vr, vc in zip(m[r], m[col], strict=True)]
    return [row[n:] for row in m]


def _solve_vector(a: Matrix, b: list[float], damping: float = 0.0) -> list[float]:
    """Solve (a + damping diag(a)) x = b for the 1x1 or 2x2 systems of the search."""
    if len(a) == 2:
        p, q = a[0][0] * (1.0 + damping), a[0][1]
        r = a[1][1] * (1.0 + damping)
        det = p * r - q * a[1][0]
        if det == 0.0 or not math.isfinite(det):
            raise np.linalg.LinAlgError("singular matrix")
        return [(r * b[0] - q * b[1]) / det, (p * b[1] - a[1][0] * b[0]) / det]
    damped = [
        [v * (1.0 + damping) if i == j else v for j, v in enumerate(row)] for i, row in enumerate(a)
    ]
    return [row[0] for row in _solve(damped, [[v] for v in b])]


def _reduced(full: Matrix, n_linear: int) -> Matrix:
    """Schur complement of the linear block: the normal matrix of the projected Jacobian."""
    if n_linear == 2:  # the usual case (offset and gain), written out: no solve needed
        (p, q), r = full[0][:2], full[1][1]
        det = p * r - q * q
        if not (det > 0.0 and math.isfinite(det)):
            raise np.linalg.LinAlgError("singular matrix")
        c0, c1 = full[0][2:], full[1][2:]
        if len(c0) == 1:
            (u0,), (v0,) = c0, c1
            return [[full[2][2] - (r * u0 * u0 - q * (u0 * v0 + v0 * u0) + p * v0 * v0) / det]]
        (u0, u1), (v0, v1) = c0, c1
        # each entry as the general formula forms it (the two off-diagonal ones too)
        off = full[2][3] - (r * u0 * u1 - q * (u0 * v1 + v0 * u1) + p * v0 * v1) / det
        return [
            [full[2][2] - (r * u0 * u0 - q * (u0 * v0 + v0 * u0) + p * v0 * v0) / det, off],
            [
                full[3][2] - (r * u1 * u0 - q * (u1 * v0 + v1 * u0) + p * v1 * v0) / det,
                full[3][3] - (r * u1 * u1 - q * (u1 * v1 + v1 * u1) + p * v1 * v1) / det,
            ],
        ]
    lin = [row[:n_linear] for row in full[:n_linear]]
    cross = [row[n_linear:] for row in full[:n_linear]]
    x = _solve(lin, cross)
    k = len(full) - n_linear
    return [
        [
            full[n_linear + i][n_linear + j] - sum(cross[r][i] * x[r][j] for r in range(n_linear))
            for j in range(k)
        ]
        for i in range(k)
    ]


def solve_step_curve(
    t: np.ndarray,
    y: np.ndarray,
    t0: float,
    *,
    a0: float,
    theta0: float = 0.0,
    fit_theta: bool = False,
    use_offset: bool = True,
    max_iter: int = 60,
    rtol: float = 1e-8,
) -> CurveSolution:
    """Minimise the sum of squared residuals of the step model over ``(a, theta)``.

    Raises
    ------
    IdentificationError
        If the curvature is singular (the data do not determine a or theta).
    """
    # The output is divided by a power of two near its size (exact): the search sees
    # numbers of order 1 in any unit, and the answer scales back exactly.
    unit = unit_scale(y)
    return _solve_scaled(t, y / unit, t0, (a0, theta0), fit_theta, use_offset, max_iter, rtol, unit)


def _rescaled_normal(full: Matrix, names: tuple[str, ...], unit: float) -> np.ndarray:
    """Return the normal matrix for the output multiplied by ``unit``.

    The Jacobian columns of a and theta carry the gain, so their rows and columns of
    the normal matrix scale with the output (the others do not).
    """
    if unit == 1.0:
        return np.array(full)
    # powers of two: every product is exact, in any order
    carry = np.array([unit if n in ("a", "theta") else 1.0 for n in names])
    return np.array(full) * np.multiply.outer(carry, carry)


def _solve_scaled(
    t: np.ndarray,
    y: np.ndarray,
    t0: float,
    start: tuple[float, float],
    fit_theta: bool,
    use_offset: bool,
    max_iter: int,
    rtol: float,
    unit: float,
) -> CurveSolution:
    """:func:`solve_step_curve` on an output of order 1, the answer scaled by ``unit``.

    ``unit`` is a power of two, so scaling the answer back is exact: the offset, gain
    and model scale with the output, the SSR with its square.
    """
    a0, theta0 = start
    # With a free offset, fit around the mean: the sums-based SSR then keeps its digits
    # even when the offset dwarfs the rise (a tachometer riding on 10 V).
    level = mean(y) if use_offset else 0.0
    d = _Data(t, y, t0, use_offset, level)
    n_linear = 2 if use_offset else 1
    n_params = n_linear + 1 + int(fit_theta)
    st = _evaluate(d, a0, theta0 if fit_theta else 0.0)
    lam, converged, it = 1e-3, False, 0
    for it in range(1, max_iter + 1):  # noqa: B007 - the count is reported
        full, grad, names = _normal_and_gradient(d, st, fit_theta)
        try:
            red = _reduced(full, n_linear)
            gn = _solve_vector(red, grad)
        except np.linalg.LinAlgError as err:
            raise IdentificationError(
                "step data do not determine the model (singular fit)"
            ) from err
        # Gauss-Newton's predicted SSR decrease: stop when it is a negligible fraction of
        # the noise variance (the remaining step is ~sqrt(rtol) standard errors)
        predicted = grad[0] * gn[0] + (grad[1] * gn[1] if fit_theta else 0.0)
        sigma2 = st.ssr / max(d.n - n_params, 1)
        if predicted <= rtol * sigma2 or abs(gn[0]) <= 1e-13 * st.a:
            converged = True
            break
        trial = _damped_step(d, st, red, grad, lam, fit_theta)
        if trial is None:
            converged = True  # no descent direction left: at a (local) minimum
            break
        new, lam = trial[0], max(trial[1] / 10.0, 1e-9)
        small = abs(new.a - st.a) <= 1e-10 * st.a and abs(new.theta - st.theta) <= 1e-10 * max(
            st.theta, 1.0 / st.a
        )
        st = new
        if small:  # below what the SSR's rounding can resolve
            converged = True
            full, _, names = _normal_and_gradient(d, st, fit_theta)
            break
    else:
        full, _, names = _normal_and_gradient(d, st, fit_theta)
    offset, gain = (st.offset + level) * unit, st.gain * unit
    model = np.full(d.n, offset)
    if d.rows is not None and d.rows_at == (st.a, st.theta):  # e of the final point is kept
        model[st.k :] -= gain * (d.rows[2, st.k :] - 1.0)
    else:
        model[st.k :] -= gain * np.expm1(-st.a * (d.t[st.k :] - (d.t0 + st.theta)))
    return CurveSolution(
        offset,
        gain,
        st.a,
        st.theta,
        st.ssr * unit * unit,
        names,
        _rescaled_normal(full, names, unit),
        it,
        converged,
        model,
    )


def _damped_step(
    d: _Data, st: _State, red: Matrix, grad: list[float], lam: float, fit_theta: bool
) -> tuple[_State, float] | None:
    """Levenberg-Marquardt: raise the damping until the SSR does not increase."""
    while lam < 1e12:
        try:
            step = _solve_vector(red, grad, lam)
        except np.linalg.LinAlgError:
            return None
        a_new = st.a + step[0] if st.a + step[0] > 0 else st.a / 4
        th_new = max(st.theta + step[1], 0.0) if fit_theta else 0.0
        trial = _evaluate(d, a_new, th_new)
        if trial.ssr <= st.ssr:
            return trial, lam
        lam *= 10.0
    return None
