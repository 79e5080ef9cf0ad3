"""The guide's studies as data (questions 4.5 and 4.6); ``reports/`` draws them.

- :func:`sweep`: step metrics as k1 or z varies (``parameter=``), next to the
  crossover and the phase margin, so a report can show peak time against 1/w_c and
  overshoot against PM.
- :func:`root_locus`: closed-loop poles, the roots of z s^2 + (z a + k0 a k1) s +
  k0 a k1 z (of D + N), as k1 varies with z fixed, or as z varies with k1 fixed.
- :func:`delay_study`: responses for tau = 0, 0.01, 0.02, ... up to the delay margin,
  with the margin itself.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from motorloop.controller import PIController
from motorloop.errors import ParameterError
from motorloop.model import FirstOrderPlant

from .fast import pi_loop_margins
from .metrics import StepMetrics
from .options import Reference, SimulationOptions
from .simulation import simulate_batch

__all__ = [
    "SweepStudy",
    "RootLocus",
    "DelayStudy",
    "sweep",
    "root_locus",
    "delay_study",
]


@dataclass(frozen=True, slots=True)
class SweepStudy:
    """Step metrics and loop figures as one controller parameter varies."""

    parameter: str
    """``k1`` or ``z``."""
    values: np.ndarray
    """The parameter values, shape (n,)."""
    plant: FirstOrderPlant
    """The plant."""
    fixed: PIController
    """The design whose other parameter is held."""
    metrics: StepMetrics
    """Overshoot, peak time, settling time, peak |u| and energy, arrays of shape (n,)."""
    crossover_rad_s: np.ndarray
    """w_c of each design."""
    phase_margin_deg: np.ndarray
    """PM of each design, with the plant's and the run's delay in the loop."""
    time_s: np.ndarray
    """Sample times of the responses."""
    output: np.ndarray
    """Responses, shape (n, samples)."""
    control_v: np.ndarray
    """Actuation, shape (n, samples)."""

    @property
    def peak_time_crossover_product(self) -> np.ndarray:
        """t_p w_c per design (dimensionless): roughly constant when t_p ~ 1/w_c holds."""
        return self.metrics.peak_time_s * self.crossover_rad_s

    @property
    def overshoot_estimate_percent(self) -> np.ndarray:
        """Overshoot predicted from PM by the second-order rule zeta ~ PM/100 (PM in deg).

        Franklin, Powell and Emami-Naeini, Feedback Control of Dynamic Systems, sec. 6.4;
        0 where the rule gives zeta >= 1.
        """
        zeta = np.clip(self.phase_margin_deg / 100.0, 0.0, 1.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            mp = np.exp(-zeta * np.pi / np.sqrt(1.0 - zeta**2))
        return 100.0 * np.where(zeta < 1.0, mp, 0.0)


@dataclass(frozen=True, slots=True)
class RootLocus:
    """Closed-loop poles as one controller parameter varies."""

    parameter: str
    """``k1`` or ``z``."""
    values: np.ndarray
    """The parameter values, shape (n,)."""
    poles: np.ndarray
    """Complex poles, shape (n, 2)."""
    open_loop_poles: np.ndarray
    """Poles of L (0 and -a)."""
    open_loop_zeros: np.ndarray
    """Zeros of L (-z; the z of the fixed design for a k1 locus)."""


@dataclass(frozen=True, slots=True)
class DelayStudy:
    """Step responses for several loop delays, with the delay margin."""

    delays_s: np.ndarray
    """The delays tau, shape (n,)."""
    delay_margin_s: float
    """The delay margin of the delay-free loop."""
    time_s: np.ndarray
    """Sample times."""
    output: np.ndarray
    """Responses, shape (n, samples)."""
    control_v: np.ndarray
    """Actuation, shape (n, samples)."""
    stable: np.ndarray
    """Whether each response settles."""
    metrics: StepMetrics
    """Step metrics per delay."""


def sweep(
    plant: FirstOrderPlant,
    design: PIController,
    values: Any,
    *,
    parameter: str = "k1",
    options: SimulationOptions | None = None,
    reference: Reference | None = None,
) -> SweepStudy:
    """Return the step metrics for each value of ``parameter`` ("k1" or "z"), the other held.

    As :func:`root_locus`: k1 varies with z held at ``design.z``, or z with k1 held at
    ``design.k1``.
    """
    if parameter not in ("k1", "z"):
        raise ParameterError(f"sweep parameter must be 'k1' or 'z', got {parameter!r}")
    values = np.asarray(values, dtype=float)
    if values.ndim != 1 or values.size == 0 or np.any(~(values > 0)):
        raise ParameterError(f"{parameter} sweep needs a 1-D sequence of values > 0")
    k1 = values if parameter == "k1" else np.full_like(values, design.k1)
    z = values if parameter == "z" else np.full_like(values, design.z)
    opts = options or SimulationOptions()
    run = simulate_batch(
        plant.k0, plant.a, k1, z, opts, delay_s=plant.delay_s + opts.delay_s, reference=reference
    )
    loop = pi_loop_margins(plant.k0, plant.a, k1, z, plant.delay_s + opts.delay_s)
    out, u = run.output.reshape(values.size, -1), run.control_v.reshape(values.size, -1)
    return SweepStudy(
        parameter,
        values,
        plant,
        design,
        run.metrics,
        loop.crossover_rad_s,
        loop.phase_margin_deg,
        run.time_s,
        out,
        u,
    )


def root_locus(
    plant: FirstOrderPlant, design: PIController, values: Any, *, parameter: str = "k1"
) -> RootLocus:
    """Return the closed-loop poles as ``parameter`` (``k1`` or ``z``) takes ``values``."""
    if parameter not in ("k1", "z"):
        raise ParameterError(f"root_locus parameter must be 'k1' or 'z'; got {parameter!r}")
    values = np.asarray(values, dtype=float)
    k1 = values if parameter == "k1" else np.full(values.shape, design.k1)
    z = values if parameter == "z" else np.full(values.shape, design.z)
    poles = _lab_poles(plant.k0, plant.a, k1, z)
    zeros = np.array([-design.z]) if parameter == "k1" else -values
    return RootLocus(parameter, values, poles, np.array([0.0, -plant.a]), zeros)


def _lab_poles(k0: float, a: float, k1: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Roots of z s^2 + (z a + k0 a k1) s + k0 a k1 z (1 + K G = 0 for the lab loop), sorted.

    Without cancellation at any gain or zero: q = -(b + sqrt(b^2 - 4 c2 c0))/2 and the roots
    q/c2 and c0/q (a complex pair when the discriminant is negative). The generic root
    finder lost the leading term at extreme values (z = 1e-12: one root, or a ragged array).
    """
    c2, c1, c0 = z, z * a + k0 * a * k1, k0 * a * k1 * z
    disc = c1 * c1 - 4.0 * c2 * c0
    root = np.sqrt(np.abs(disc))
    q = -0.5 * (c1 + root)
    real = np.stack([q / c2, c0 / q], axis=-1)
    pair = np.stack([-c1 / (2 * c2) - 0.5j * root / c2, -c1 / (2 * c2) + 0.5j * root / c2], -1)
    return np.sort_complex(np.where((disc >= 0)[:, None], real + 0j, pair))


def delay_study(
    plant: FirstOrderPlant,
    design: PIController,
    *,
    delays_s: Any = None,
    step_s: float = 0.01,
    options: SimulationOptions | None = None,
    reference: Reference | None = None,
) -> DelayStudy:
    """Return responses for tau = 0, step_s, 2 step_s, ... up to the delay margin.

    The margin is that of the delay-free loop, on top of the plant's own dead time.
    """
    margin = float(
        pi_loop_margins(plant.k0, plant.a, design.k1, design.z, plant.delay_s).delay_margin_s
    )
    if delays_s is None:
        delays_s = np.arange(0.0, margin + 1e-12, step_s)
    delays = np.asarray(delays_s, dtype=float)
    opts = options or SimulationOptions()
    run = simulate_batch(
        plant.k0,
        plant.a,
        design.k1,
        design.z,
        opts,
        delay_s=plant.delay_s + delays,
        reference=reference,
    )
    out, u = run.output.reshape(delays.size, -1), run.control_v.reshape(delays.size, -1)
    return DelayStudy(delays, margin, run.time_s, out, u, np.atleast_1d(run.stable), run.metrics)
