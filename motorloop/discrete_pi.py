"""The one discrete PI (and PID): every simulator, host loop, device upload and report runs it.

K(s) = kp + ki/s (guide question 4.1, kp = k1/z, ki = k1) is run at the period T with
one of three rules for the integral term (Astrom & Wittenmark, *Computer Controlled
Systems*, 3rd ed., section 8.2):

- ``tustin``:         I[k+1] = I[k] + ki T (e[k] + e[k-1]) / 2  (trapezoidal);
- ``backward_euler``: I[k+1] = I[k] + ki T e[k];
- ``zoh``:            I[k+1] = I[k] + ki T e[k-1]  (the ZOH equivalent of ki/s, forward Euler).

All three are one update, u[k] = kp e[k] + I[k] + c0 e[k] + c1 e[k-1], with
I += c0 e[k] + c1 e[k-1], which is what the device stores (``SET_GAINS``) and what the
firmware's ``ml_pi_update`` (``plant/firmware/motorloop_plant/protocol.h``) computes in
float. The output is clamped to [u_min, u_max]. Anti-windup:

- ``clamp`` (conditional integration): the integrator holds while the output is
  saturated and its increment would push the output further out. The test is on the
  increment and the side of the limit, so it is right for the ZOH rule (whose increment
  is the previous error) and for asymmetric limits.
- ``back_calculation``: I += c0 e + c1 e_prev + kb (u_sat - u), kb = T/Tt. The default
  tracking time is Tt = sqrt(Ti T), no slower than Ti = kp/ki = 1/z and never faster
  than T: inside the interval Astrom & Hagglund (*Advanced PID Control*, section 3.5)
  recommend (faster than the integral time, no faster than the loop can act). While the
  output saturates, I - I* shrinks by the factor 1 - kb each period, so Tt >= T
  (0 < kb <= 1) is what keeps back-calculation from ringing (1 < kb < 2) or diverging
  (kb >= 2); a tracking time, or a kb, outside it is refused.
- ``none``: the integrator always integrates (the device has no such mode).

A bumpless start seeds I so that the first output equals the voltage already applied.

Three kernels run the same arithmetic: :class:`DiscretePI` (one loop, plain floats,
stateful), :class:`BatchPI` (many loops at once, NumPy arrays) and
:meth:`DiscretePIGains.transfer_function` (the linear controller C(q) as a digital
filter, exact while the output never saturates).

The PID (:class:`~motorloop.pid.PIDController`) runs through the same kernels: its
proportional and integral terms are the PI's, and its derivative
(:func:`derivative_weights`) and setpoint weights enter as an offset on the PI's raw
output, so the clamp, the anti-windup and the bumpless start are the PI's own
(:class:`DiscretePID`, :class:`BatchPID`, :func:`pid_filter`). With kd = 0 and b = 1 it
is the PI, to the bit, so a loop that takes either kind runs :meth:`DiscretePID.of`.

Examples
--------
>>> from motorloop.controller import PIController
>>> gains = discretise(PIController(k1=10.0, z=5.0), 1e-3, method="backward_euler")
>>> pi = DiscretePI(gains)
>>> [round(pi.update(1.0), 6) for _ in range(3)]
[2.01, 2.02, 2.03]
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, overload

import numpy as np

from motorloop import validate as v
from motorloop.controller import PIController
from motorloop.discretisation import AntiWindup, Discretisation
from motorloop.errors import ParameterError
from motorloop.forwarded import Forwarded
from motorloop.limits import clamp_voltage
from motorloop.pid import PIDController
from motorloop.plain import named

__all__ = [
    "Discretisation",
    "AntiWindup",
    "DiscretePIGains",
    "DiscretePI",
    "BatchPI",
    "DiscretePIDGains",
    "DiscretePID",
    "BatchPID",
    "discretise",
    "pi_filter",
    "pid_filter",
    "derivative_weights",
    "integrator_weights",
    "tracking_time_s",
    "effective_delay_s",
    "MAX_KB",
]


#: The largest back-calculation gain kb = T/Tt accepted: Tt >= T (see the module's notes).
MAX_KB = 1.0


def tracking_time_s(integral_time_s: Any, sample_time_s: float) -> Any:
    """Return the default back-calculation tracking time sqrt(Ti T), at most Ti, at least T.

    ``integral_time_s`` (Ti = kp/ki = 1/z, s) may be an array. Where Ti < T the bounds
    cross and T wins (kb = 1): a tracking time below the period would make kb = T/Tt > 1,
    and the integrator ring or diverge while the output saturates.

    Examples
    --------
    >>> tracking_time_s(0.025, 1e-3)
    0.005
    >>> tracking_time_s(0.23e-3, 1e-3)
    0.001
    """
    ti = np.asarray(integral_time_s, dtype=float)
    tt = np.maximum(np.minimum(np.sqrt(ti * sample_time_s), ti), sample_time_s)
    return float(tt) if tt.ndim == 0 else tt


def integrator_weights(ki: Any, sample_time_s: float, method: Discretisation | str) -> tuple:
    """Return (c0, c1), the weights of e[k] and e[k-1] in the integrator's increment.

    ``ki`` may be an array. ``continuous`` is Tustin at the given period.

    Examples
    --------
    >>> integrator_weights(10.0, 1e-3, "tustin")
    (0.005, 0.005)
    """
    rule = Discretisation(method)
    ki_t = ki * sample_time_s
    if rule is Discretisation.BACKWARD_EULER:
        return ki_t, 0.0 * ki_t
    if rule is Discretisation.ZOH:
        return 0.0 * ki_t, ki_t
    return 0.5 * ki_t, 0.5 * ki_t


@dataclass(frozen=True, slots=True)
class DiscretePIGains:
    """The gains the device stores: u = kp e + I + c0 e + c1 e_prev, clamped; I += ..."""

    kp: float
    """Proportional gain in V s/rad."""
    c0: float
    """Integrator weight of the current error, V/(rad/s)."""
    c1: float
    """Integrator weight of the previous error, V/(rad/s)."""
    u_min_v: float
    """Lower output limit in V (may be -inf)."""
    u_max_v: float
    """Upper output limit in V (may be inf)."""
    kb: float
    """Back-calculation gain per sample, T/Tt (0 unless ``anti_windup`` is back-calculation)."""
    sample_time_s: float
    """The loop period T in s these gains were computed for."""
    method: Discretisation = Discretisation.TUSTIN
    """The discretisation rule used."""
    anti_windup: AntiWindup | None = None
    """The anti-windup rule (None: back-calculation if kb > 0, else clamping, as the device)."""

    def __post_init__(self) -> None:
        for name in ("kp", "c0", "c1", "kb"):
            object.__setattr__(self, name, v.finite("DiscretePIGains", name, getattr(self, name)))
        if not self.u_min_v < self.u_max_v:
            raise ParameterError(
                f"the PI's output limits must be ordered: u_min_v={self.u_min_v} must be below "
                f"u_max_v={self.u_max_v}"
            )
        v.positive("DiscretePIGains", "sample_time_s", self.sample_time_s, "s")
        object.__setattr__(self, "method", Discretisation(self.method))
        rule = self.anti_windup
        if rule is None:
            rule = AntiWindup.BACK_CALCULATION if self.kb > 0 else AntiWindup.CLAMP
        rule = AntiWindup(rule)
        if (rule is AntiWindup.BACK_CALCULATION) != (self.kb > 0):
            raise ParameterError(
                f"the PI's back-calculation gain kb={self.kb} but anti_windup={rule.value}; "
                "kb > 0 exactly when the anti-windup is back_calculation"
            )
        if self.kb > MAX_KB:
            raise ParameterError(
                f"the PI's back-calculation gain kb={self.kb:g} is above {MAX_KB:g} (a "
                f"tracking time T/kb below the sample time T): the integrator would ring or "
                f"diverge while the output saturates; give a tracking time >= T"
            )
        object.__setattr__(self, "anti_windup", rule)

    @property
    def feedthrough(self) -> float:
        """The direct gain from e[k] to u[k], kp + c0."""
        return self.kp + self.c0

    def transfer_function(self) -> tuple[np.ndarray, np.ndarray]:
        """Return C(q) = (b0 + b1 q)/(1 - q), q = z^-1, as (num, den) ascending in q.

        Exact while the output never reaches a limit (anti-windup then never acts).
        """
        return pi_filter(self.kp, self.c0, self.c1)

    def to_dict(self) -> dict[str, object]:
        """Return the gains as plain data."""
        gains = named(self, "kp", "c0", "c1", "u_min_v", "u_max_v", "kb", "sample_time_s")
        return {**gains, "method": str(self.method), "anti_windup": str(self.anti_windup)}


def pi_filter(kp: Any, c0: Any, c1: Any) -> tuple[np.ndarray, np.ndarray]:
    """Return the PI's linear filter C(q) = (b0 + b1 q)/(1 - q), q = z^-1, ascending in q.

    b0 = kp + c0 and b1 = c1 - kp: exact while the output never reaches a limit
    (anti-windup then never acts). Arrays of gains stack their numerators on the last
    axis.

    Examples
    --------
    >>> num, den = pi_filter(1.0, 0.5, 0.5)
    >>> num.tolist(), den.tolist()
    ([1.5, -0.5], [1.0, -1.0])
    """
    return np.stack(np.broadcast_arrays(kp + c0, c1 - kp), axis=-1), np.array([1.0, -1.0])


@overload
def discretise(
    controller: PIController,
    sample_time_s: float,
    *,
    method: Discretisation | str = ...,
    voltage_limit_v: float = ...,
    anti_windup: AntiWindup | str = ...,
    tracking_time_s: float | None = ...,
) -> DiscretePIGains: ...


@overload
def discretise(
    controller: PIDController,
    sample_time_s: float,
    *,
    method: Discretisation | str = ...,
    voltage_limit_v: float = ...,
    anti_windup: AntiWindup | str = ...,
    tracking_time_s: float | None = ...,
) -> DiscretePIDGains: ...


def discretise(
    controller: PIController | PIDController,
    sample_time_s: float,
    *,
    method: Discretisation | str = Discretisation.TUSTIN,
    voltage_limit_v: float = 5.0,
    anti_windup: AntiWindup | str = AntiWindup.CLAMP,
    tracking_time_s: float | None = None,
) -> DiscretePIGains | DiscretePIDGains:
    """Return the discrete gains of ``controller`` at period ``sample_time_s``.

    Parameters
    ----------
    controller : PIController or PIDController
        The lab's K(s) = k1 (s + z)/(z s), or a PID (:mod:`motorloop.pid`), whose
        derivative :func:`derivative_weights` discretises (and refuses where the rule
        cannot hold it). A PID's integral and proportional terms are a PI's with its kp
        and ki, its Ti = kp/ki.
    sample_time_s : float
        The period T in s.
    method : Discretisation or str
        The rule for the integral (and a PID's derivative) term.
    voltage_limit_v : float
        The output is clamped to [-limit, limit] in V (``math.inf``: no limit).
    anti_windup : AntiWindup or str
        The anti-windup rule.
    tracking_time_s : float, optional
        Tt of back-calculation in s, at least T (default :func:`tracking_time_s`:
        sqrt(Ti T), at most Ti, at least T).

    Returns
    -------
    DiscretePIGains or DiscretePIDGains

    Raises
    ------
    ParameterError
        For a PID whose derivative the rule cannot hold (:func:`derivative_weights`).

    Examples
    --------
    >>> g = discretise(PIController(k1=10.0, z=5.0), 1e-3, method="backward_euler")
    >>> g.kp, g.c0, g.c1
    (2.0, 0.01, 0.0)
    """
    T = v.positive("the PI's sample time (--sample-time, sample_time_s)", "", sample_time_s, "s")
    limit = float(voltage_limit_v)
    if not limit > 0:
        raise ParameterError(
            f"the PI's output limit (--saturation, voltage_limit_v) must be > 0 V; got {limit:g}"
        )
    rule, aw = Discretisation(method), AntiWindup(anti_windup)
    if isinstance(controller, PIDController):
        # Refused before any gain is built: a sampled derivative the rule cannot hold.
        ad, bd = derivative_weights(controller.kd, controller.tf, T, rule)
        kp, ki, ti = controller.kp, controller.ki, controller.integral_time_s
    else:
        kp, ki, ti = controller.kp, controller.ki, 1.0 / controller.z
    c0, c1 = integrator_weights(ki, T, rule)
    kb = 0.0
    if aw is AntiWindup.BACK_CALCULATION:
        tt = _tracking(ti, T, tracking_time_s, T)
        kb = T / tt
    pi = DiscretePIGains(kp, c0, c1, -limit, limit, kb, T, rule, aw)
    if isinstance(controller, PIDController):
        return DiscretePIDGains(pi, controller.b, controller.c, ad, bd)
    return pi


def _tracking(
    integral_time_s: Any, period_s: float, given_s: float | None, kernel_period_s: float
) -> Any:
    """Return Tt: the default for ``period_s``, or ``given_s``, never below the kernel's T."""
    if given_s is None:
        return tracking_time_s(integral_time_s, period_s)
    tt = v.positive("the anti-windup tracking time (tracking_time_s)", "", given_s, "s")
    if tt < kernel_period_s:
        raise ParameterError(
            f"the anti-windup tracking time (tracking_time_s) {tt:g} s is below the sample "
            f"time {kernel_period_s:g} s: back-calculation would ring or diverge while the "
            f"output saturates; give tracking_time_s >= {kernel_period_s:g} s"
        )
    return tt


def effective_delay_s(sample_time_s: float, computation_delay_s: float = 0.0) -> float:
    """Return the loop delay that sampling and ZOH add: T/2 plus the computation delay.

    (Astrom & Wittenmark, section 7.2; Franklin, Powell & Workman, *Digital Control of
    Dynamic Systems*, section 6.2.)

    Examples
    --------
    >>> effective_delay_s(1e-3, 1e-3)
    0.0015
    """
    return 0.5 * sample_time_s + computation_delay_s


class DiscretePI:
    """One running controller: one :meth:`update` per period (mutable state, by design).

    The firmware runs the same arithmetic in C (``ml_pi_update`` in
    ``plant/firmware/motorloop_plant/protocol.h``). Here it runs on q = I + c1 e[k-1],
    so that an unsaturated period costs one multiply-add for u and one for q (a
    simulator calls it about a million times a second): u = (kp + c0) e + q, then
    q += (c0 + c1) e, or, while clamping holds I, q += c1 (e - e_prev). The state lives in
    the closure that ``update`` is; ``integral`` and ``previous_error`` read and set it.
    """

    __slots__ = ("gains", "update", "_with_offset", "_state")

    def __init__(self, gains: DiscretePIGains) -> None:
        self.gains = gains
        self.update, self._with_offset, self._state = _scalar_kernel(gains)
        """Return the clamped output for the error (reference - speed), one period on."""

    @property
    def integral(self) -> float:
        """The integrator state I, V."""
        q, previous, _ = self._state()
        return q - self.gains.c1 * previous

    @integral.setter
    def integral(self, value: float) -> None:
        self._state(value, self.previous_error)

    @property
    def previous_error(self) -> float:
        """The error of the previous period, rad/s."""
        return self._state()[1]

    @previous_error.setter
    def previous_error(self, value: float) -> None:
        self._state(self.integral, value)

    @property
    def saturated(self) -> bool:
        """Whether the last output was clamped."""
        return self._state()[2]

    def start(self, error: float, applied_v: float, *, offset: float = 0.0) -> None:
        """Bumpless start: seed the integrator so the first output equals ``applied_v``.

        ``offset`` is the term the first :meth:`update_with_offset` will add (the PID's).
        """
        g = self.gains
        held = clamp_voltage(applied_v, g.u_min_v, g.u_max_v)
        self._state(held - offset - (g.kp + g.c0 + g.c1) * error, error)

    def update_with_offset(self, error: float, offset: float) -> float:
        """Return the clamped output of :meth:`update` with ``offset`` added to the raw output.

        The anti-windup sees the offset as it sees the rest of the output (the PID's
        setpoint weight and derivative, :class:`DiscretePID`).
        """
        return self._with_offset(error, offset)


def _scalar_kernel(
    g: DiscretePIGains,
) -> tuple[Callable[[float], float], Callable[[float, float], float], Callable[..., Any]]:
    """Return (update, with_offset, state); ``with_offset`` adds a term to the raw output.

    The offset is the PID's setpoint weight and derivative (:class:`DiscretePID`); the
    PI's own ``update`` does not pay for it. Its unsaturated branch is therefore written
    twice, and the saturated one (the anti-windup rules) once, in ``held``.
    """
    gain, c0, c1, ki_t, lo, hi, kb = g.feedthrough, g.c0, g.c1, g.c0 + g.c1, *_limits(g), g.kb
    mode = _mode(g.anti_windup)
    q = previous = 0.0
    saturated = False

    def update(error: float) -> float:
        nonlocal q, previous, saturated
        raw = gain * error + q
        if raw - raw == 0.0 and lo <= raw <= hi:
            q += ki_t * error
            previous = error
            saturated = False
            return raw
        return held(raw, error)

    def with_offset(error: float, offset: float) -> float:
        nonlocal q, previous, saturated
        raw = gain * error + q + offset
        if raw - raw == 0.0 and lo <= raw <= hi:
            q += ki_t * error
            previous = error
            saturated = False
            return raw
        return held(raw, error)

    def held(raw: float, error: float) -> float:
        # NaN or inf: 0 V within the limits, as clamp_voltage
        nonlocal q, previous, saturated
        out = clamp_voltage(raw, lo, hi) if raw - raw != 0.0 else (hi if raw > hi else lo)
        saturated = True
        if mode == _CLAMP:
            if (raw - out) * (c0 * error + c1 * previous) > 0.0:
                q += c1 * (error - previous)  # I holds
            else:
                q += ki_t * error
        elif mode == _BACK:
            q += ki_t * error + kb * (out - raw)
        else:
            q += ki_t * error
        previous = error
        return out

    def state(
        integral: float | None = None, new_previous: float | None = None
    ) -> tuple[float, float, bool]:
        nonlocal q, previous
        if integral is not None and new_previous is not None:
            previous = float(new_previous)
            q = float(integral) + c1 * previous
        return q, previous, saturated

    return update, with_offset, state


def _limits(g: DiscretePIGains) -> tuple[float, float]:
    return g.u_min_v, g.u_max_v


class BatchPI:
    """Many controllers at once: the arithmetic of :class:`DiscretePI` over arrays.

    Parameters
    ----------
    kp, c0, c1, kb : array_like
        Gains, one per loop (shape (B,)); see :class:`DiscretePIGains`.
    u_min_v, u_max_v : float
        Output limits in V.
    anti_windup : AntiWindup or str
        One rule for the batch.
    """

    __slots__ = (
        "kp",
        "c0",
        "c1",
        "kb",
        "gain",
        "ki_t",
        "u_min_v",
        "u_max_v",
        "mode",
        "q",
        "previous",
    )

    def __init__(
        self,
        kp: Any,
        c0: Any,
        c1: Any,
        kb: Any,
        u_min_v: float,
        u_max_v: float,
        anti_windup: AntiWindup | str,
    ) -> None:
        self.kp, self.c0, self.c1, self.kb = np.broadcast_arrays(
            *(np.asarray(x, dtype=float) for x in (kp, c0, c1, kb))
        )
        if np.any(self.kb < 0.0) or np.any(self.kb > MAX_KB):
            raise ParameterError(
                f"the batch's back-calculation gains kb must lie in [0, {MAX_KB:g}] (a "
                f"tracking time >= T); got {np.min(self.kb):g} to {np.max(self.kb):g}"
            )
        self.gain, self.ki_t = self.kp + self.c0, self.c0 + self.c1
        self.u_min_v, self.u_max_v = u_min_v, u_max_v
        self.mode = _mode(AntiWindup(anti_windup))
        self.q = np.zeros(self.kp.shape)  # I + c1 e_prev, as in DiscretePI
        self.previous = np.zeros(self.kp.shape)

    @classmethod
    def from_controllers(
        cls,
        k1: Any,
        z: Any,
        sample_time_s: float,
        *,
        method: Discretisation | str,
        anti_windup: AntiWindup | str,
        voltage_limit_v: float = math.inf,
        tracking_time_s: float | None = None,
        tracking_period_s: float | None = None,
    ) -> BatchPI:
        """Discretise arrays of k1 (V/rad) and z (rad/s) as :func:`discretise` does.

        ``tracking_period_s`` is the period the default tracking time is computed for
        (default ``sample_time_s``; a simulator's oversampled stand-in for the analogue
        controller keeps the tracking time of its output period).
        """
        k1, z = np.asarray(k1, dtype=float), np.asarray(z, dtype=float)
        timing = (sample_time_s, tracking_time_s, tracking_period_s)
        return cls._parallel(k1 / z, k1, 1.0 / z, timing, method, anti_windup, voltage_limit_v)

    @classmethod
    def _parallel(
        cls,
        kp: Any,
        ki: Any,
        integral_time_s: Any,
        timing: tuple[float, float | None, float | None],
        method: Discretisation | str,
        anti_windup: AntiWindup | str,
        voltage_limit_v: float,
    ) -> BatchPI:
        """Build from parallel gains; ``timing`` is (T, Tt or None, Tt's period or None)."""
        sample_time_s, tracking_time_s, tracking_period_s = timing
        c0, c1 = integrator_weights(ki, sample_time_s, method)
        kb = 0.0 * ki
        if AntiWindup(anti_windup) is AntiWindup.BACK_CALCULATION:
            period = sample_time_s if tracking_period_s is None else tracking_period_s
            kb = sample_time_s / _tracking(integral_time_s, period, tracking_time_s, sample_time_s)
        limit = float(voltage_limit_v)
        return cls(kp, c0, c1, kb, -limit, limit, anti_windup)

    def transfer_functions(self) -> tuple[np.ndarray, np.ndarray]:
        """Return every loop's C(q) as :meth:`DiscretePIGains.transfer_function` does.

        The numerators stack on the last axis (shape (B, 2)); the denominator is shared.
        """
        return pi_filter(self.kp, self.c0, self.c1)

    def update(self, error: np.ndarray, offset: np.ndarray | None = None) -> np.ndarray:
        """Return the clamped outputs for the errors ``error`` (shape (B,)).

        ``offset`` is added to the raw outputs, as :meth:`DiscretePI.update_with_offset`.
        """
        raw = self.gain * error + self.q
        if offset is not None:
            raw = raw + offset
        out = np.clip(raw, self.u_min_v, self.u_max_v)
        increment = self.ki_t * error
        if self.mode != _NONE:
            excess = raw - out  # nonzero exactly where the output is clamped
            if self.mode == _BACK:
                increment -= self.kb * excess
            elif excess.any():
                # I holds where the output is clamped and I's own step pushes it further
                # out; in q = I + c1 e_prev that is q += c1 (e - e_prev) = ki T e - step.
                step = self.c0 * error + self.c1 * self.previous
                increment -= np.where(excess * step > 0.0, step, 0.0)
        self.q = self.q + increment
        self.previous = error
        return out


_NONE, _CLAMP, _BACK = 0, 1, 2


def _mode(rule: AntiWindup | None) -> int:
    return {AntiWindup.NONE: _NONE, AntiWindup.BACK_CALCULATION: _BACK}.get(rule, _CLAMP)  # type: ignore[arg-type]


# The PID: the PI above, with the derivative and the setpoint weights as an offset on its
# raw output, so that clamping, anti-windup and the bumpless start are the PI's own.


def derivative_weights(
    kd: Any, tf: Any, sample_time_s: float, method: Discretisation | str
) -> tuple[Any, Any]:
    """Return (ad, bd) of the sampled derivative D[k] = ad D[k-1] + bd (ed[k] - ed[k-1]).

    kd s/(tf s + 1) with s mapped by the rule (Astrom & Wittenmark, *Computer Controlled
    Systems*, 3rd ed., section 8.3, the discretisation of PID controllers):

    - ``backward_euler``: ad = tf/(tf + T), bd = kd/(tf + T); any tf >= 0, and at tf = 0
      the ideal derivative kd (ed[k] - ed[k-1])/T;
    - ``tustin``: ad = (2 tf - T)/(2 tf + T), bd = 2 kd/(2 tf + T); needs tf >= T/2,
      below which the pole ad is negative and the output rings (at tf = 0 it is z = -1);
    - ``zoh``: ad = e^(-T/tf), bd = kd/tf, the ZOH equivalent; needs tf > 0;
    - ``continuous`` (the simulator's oversampled stand-in for an analogue controller):
      backward Euler at the given period, which holds every tf, the ideal PID's included.

    ``kd`` and ``tf`` may be arrays. kd = 0 gives (0, 0), whatever tf.

    Raises
    ------
    ParameterError
        Where the rule cannot hold the derivative, naming tf and the rule that can.

    Examples
    --------
    >>> derivative_weights(0.1, 0.0, 1e-3, "backward_euler")
    (0.0, 100.0)
    >>> derivative_weights(0.5, 0.5, 1.0, "tustin")
    (0.0, 0.5)
    """
    rule = Discretisation(method)
    T = v.positive("discretise", "sample_time_s", sample_time_s, "s")
    kd, tf = np.broadcast_arrays(np.asarray(kd, dtype=float), np.asarray(tf, dtype=float))
    on = kd > 0.0
    if rule is Discretisation.TUSTIN and np.any(on & (tf < 0.5 * T)):
        bad = float(np.min(tf[on]))
        pole = "z = -1" if bad == 0.0 else f"z = {(2 * bad - T) / (2 * bad + T):.3g} (-1 at tf = 0)"
        raise ParameterError(
            f"tf = {bad:g} s is below half the sample period (T/2 = {0.5 * T:g} s): Tustin "
            f"puts the derivative filter's pole at {pole} and the output rings; give "
            f"tf >= {0.5 * T:g} s, or discretise with backward_euler"
        )
    if rule is Discretisation.ZOH and np.any(on & (tf == 0.0)):
        raise ParameterError(
            "tf = 0 (an ideal derivative) has no ZOH equivalent (its gain kd/tf is "
            "infinite); give tf > 0, or discretise with backward_euler"
        )
    with np.errstate(divide="ignore", invalid="ignore"):
        if rule is Discretisation.TUSTIN:
            ad, bd = (2 * tf - T) / (2 * tf + T), 2 * kd / (2 * tf + T)
        elif rule is Discretisation.ZOH:
            ad, bd = np.exp(-T / tf), kd / tf
        else:
            ad, bd = tf / (tf + T), kd / (tf + T)
    ad, bd = np.where(on, ad, 0.0), np.where(on, bd, 0.0)
    return (float(ad), float(bd)) if ad.ndim == 0 else (ad, bd)


def pid_filter(kp: Any, c0: Any, c1: Any, ad: Any, bd: Any) -> tuple[np.ndarray, np.ndarray]:
    """Return the PID's linear filter C(q) = PI(q) + bd (1 - q)/(1 - ad q), ascending in q.

    PI(q) is :func:`pi_filter`'s; with every bd = 0 the result is exactly it. Exact while
    the output never reaches a limit. Arrays stack numerators and denominators on the
    last axis.

    Examples
    --------
    >>> num, den = pid_filter(1.0, 0.5, 0.5, 0.5, 2.0)
    >>> num.tolist(), den.tolist()
    ([3.5, -5.25, 2.25], [1.0, -1.5, 0.5])
    """
    if not np.any(bd):
        return pi_filter(kp, c0, c1)
    b0, b1 = kp + c0, c1 - kp
    # (b0 + b1 q)(1 - ad q) + bd (1 - q)^2 over (1 - q)(1 - ad q)
    num = np.stack(np.broadcast_arrays(b0 + bd, b1 - ad * b0 - 2 * bd, bd - ad * b1), axis=-1)
    one = np.ones_like(np.asarray(ad, dtype=float))
    den = np.stack(np.broadcast_arrays(one, -(1 + ad) * one, ad * one), axis=-1)
    return num, den


@dataclass(frozen=True, slots=True)
class DiscretePIDGains:
    """The discrete PID: the PI's gains and the derivative, the setpoint weighted.

    u = kp (b r - y) + I + c0 e + c1 e_prev + D, with e = r - y, D = ad D_prev +
    bd (ed - ed_prev) and ed = c r - y; clamped to the PI's limits, its integrator held
    by the PI's anti-windup (the derivative is a filter: nothing in it winds up).
    """

    pi: DiscretePIGains
    """kp, the integrator's weights, the limits, the anti-windup, T and the rule."""
    b: float = 1.0
    """Setpoint weight of the proportional term."""
    c: float = 0.0
    """Setpoint weight of the derivative term (0: derivative on the measurement)."""
    ad: float = 0.0
    """The derivative filter's pole in z (0 <= ad < 1)."""
    bd: float = 0.0
    """The derivative's gain on the difference ed[k] - ed[k-1], V s/rad (>= 0)."""

    def __post_init__(self) -> None:
        owner = "DiscretePIDGains"
        for name in ("b", "c", "bd"):
            object.__setattr__(self, name, v.nonnegative(owner, name, getattr(self, name)))
        ad = v.finite(owner, "ad", self.ad)
        if not 0.0 <= ad < 1.0:
            raise ParameterError(
                f"{owner}: ad={ad} must lie in [0, 1) (a stable filter, no ringing)"
            )
        object.__setattr__(self, "ad", ad)

    sample_time_s = Forwarded[float]("pi", "The loop period T in s.")
    method = Forwarded[Discretisation]("pi", "The discretisation rule used.")

    def transfer_function(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the feedback path's C(q), u = -C(q) y (ascending in q): the loop's.

        Exact while the output never reaches a limit; b and c do not enter it.
        """
        g = self.pi
        return pid_filter(g.kp, g.c0, g.c1, self.ad, self.bd)

    def setpoint_transfer_function(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the setpoint path's F(q), u = F(q) r - C(q) y (ascending in q)."""
        g = self.pi
        return pid_filter(self.b * g.kp, g.c0, g.c1, self.ad, self.c * self.bd)

    def to_dict(self) -> dict[str, object]:
        """Return the gains as plain data (the PI's, then the PID's own)."""
        return {**self.pi.to_dict(), "b": self.b, "c": self.c, "ad": self.ad, "bd": self.bd}


class DiscretePID:
    """One running PID: :class:`DiscretePI`'s kernel, the derivative and weights its offset.

    ``update(reference, measurement)`` returns the clamped output, one period on. With
    kd = 0 and b = 1 it is the PI's ``update(reference - measurement)``, to the bit.
    """

    __slots__ = ("gains", "pi", "update", "_state")

    def __init__(self, gains: DiscretePIDGains) -> None:
        self.gains = gains
        self.pi = DiscretePI(gains.pi)
        """The PI kernel that clamps and holds the integrator."""
        self.update, self._state = _pid_kernel(gains, self.pi)

    @classmethod
    def of(cls, gains: DiscretePIGains | DiscretePIDGains) -> DiscretePID:
        """Return the running loop of a PI's or a PID's gains, one interface for both.

        A PI's gains run as the PID with kd = 0, b = 1 and c = 0, whose ``update`` and
        ``start`` are the PI's own, to the bit: every loop that takes either kind (the
        host loop, the simulated device) calls ``start(r, y, applied)`` and
        ``update(r, y)``, whatever the controller.
        """
        return cls(gains if isinstance(gains, DiscretePIDGains) else DiscretePIDGains(gains))

    integral = Forwarded[float]("pi", "The integrator state I, V.")

    @property
    def derivative(self) -> float:
        """The derivative term's state D, V."""
        return self._state()[0]

    saturated = Forwarded[bool]("pi", "Whether the last output was clamped.")

    def start(self, reference: float, measurement: float, applied_v: float) -> None:
        """Bumpless start: the first output (same reference and measurement) is ``applied_v``.

        The derivative starts at rest (no kick from the measurement already there).
        """
        g = self.gains
        self._state(0.0, g.c * reference - measurement)
        offset = g.pi.kp * (g.b - 1.0) * reference
        self.pi.start(reference - measurement, applied_v, offset=offset)


def _pid_kernel(
    g: DiscretePIDGains, pi: DiscretePI
) -> tuple[Callable[[float, float], float], Callable[..., tuple[float, float]]]:
    plain, with_offset = pi.update, pi._with_offset
    weight_p, c, ad, bd = g.pi.kp * (g.b - 1.0), g.c, g.ad, g.bd
    d = last = 0.0  # D[k-1] and ed[k-1]

    def update(reference: float, measurement: float) -> float:
        nonlocal d, last
        ed = c * reference - measurement
        d = ad * d + bd * (ed - last)
        last = ed
        return with_offset(reference - measurement, weight_p * reference + d)

    def update_pi(reference: float, measurement: float) -> float:
        return plain(reference - measurement)

    def update_weighted_pi(reference: float, measurement: float) -> float:
        return with_offset(reference - measurement, weight_p * reference)

    def state(derivative: float | None = None, previous: float | None = None) -> tuple:
        nonlocal d, last
        if derivative is not None and previous is not None:
            d, last = float(derivative), float(previous)
        return d, last

    if bd == 0.0:
        return (update_pi if weight_p == 0.0 else update_weighted_pi), state
    return update, state


class BatchPID:
    """Many PIDs at once: :class:`BatchPI` with the derivative and weights as its offset.

    Parameters
    ----------
    pi : BatchPI
        The batch's proportional and integral terms, limits and anti-windup.
    b, c, ad, bd : array_like
        Per loop, as :class:`DiscretePIDGains` (shape (B,) or scalars).
    """

    __slots__ = ("pi", "weight_p", "c", "ad", "bd", "d", "last")

    def __init__(self, pi: BatchPI, b: Any, c: Any, ad: Any, bd: Any) -> None:
        self.pi = pi
        shape = pi.kp.shape
        self.c, self.ad, self.bd = (
            np.broadcast_to(np.asarray(x, dtype=float), shape) for x in (c, ad, bd)
        )
        self.weight_p = pi.kp * (np.asarray(b, dtype=float) - 1.0)
        self.d, self.last = np.zeros(shape), np.zeros(shape)

    @classmethod
    def from_controllers(
        cls,
        controllers: Any,
        sample_time_s: float,
        *,
        method: Discretisation | str,
        anti_windup: AntiWindup | str,
        voltage_limit_v: float = math.inf,
        tracking_time_s: float | None = None,
        tracking_period_s: float | None = None,
    ) -> BatchPID:
        """Discretise a sequence of :class:`~motorloop.pid.PIDController` as :func:`discretise`.

        ``tracking_period_s`` as :meth:`BatchPI.from_controllers`.
        """
        kp, ki, kd, tf, b, c = (
            np.array([getattr(k, name) for k in controllers], dtype=float)
            for name in ("kp", "ki", "kd", "tf", "b", "c")
        )
        ad, bd = derivative_weights(kd, tf, sample_time_s, method)
        timing = (sample_time_s, tracking_time_s, tracking_period_s)
        pi = BatchPI._parallel(kp, ki, kp / ki, timing, method, anti_windup, voltage_limit_v)
        return cls(pi, b, c, ad, bd)

    def transfer_functions(self) -> tuple[np.ndarray, np.ndarray]:
        """Return every loop's feedback C(q) (numerators and denominators, shape (B, 3))."""
        p = self.pi
        return pid_filter(p.kp, p.c0, p.c1, self.ad, self.bd)

    def update(self, reference: Any, measurement: np.ndarray) -> np.ndarray:
        """Return the clamped outputs for the references and measurements (shape (B,))."""
        ed = self.c * reference - measurement
        self.d = self.ad * self.d + self.bd * (ed - self.last)
        self.last = ed
        return self.pi.update(reference - measurement, self.weight_p * reference + self.d)
