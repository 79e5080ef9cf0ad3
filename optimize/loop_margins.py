"""The achieved figures of a PI loop on a first-order plant, with the exact delay.

Evaluated with NumPy through the derivation's compiled expressions. The phase crossover
(for the gain margin) is found by a scan and bisection on arg L + pi, which needs no
Padé approximation: the delay enters as the exact phase -w tau.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any

from motorloop.controller import PIController
from motorloop.display import RichDisplay
from motorloop.model import FirstOrderPlant
from motorloop.specs import SPEC_NAMES, Specs, delay_margin_s

if TYPE_CHECKING:  # NumPy loads with the first array evaluated: a closed-form design has none
    import numpy as np

__all__ = [
    "LoopFigures",
    "LoopFigureArrays",
    "loop_figures",
    "loop_figure_arrays",
    "phase_crossovers",
    "violated",
    "violation_masks",
]


@dataclass(frozen=True, slots=True)
class LoopFigures(RichDisplay):
    """What a PI loop achieves against the specs.

    Edge cases: with no phase crossover (a first-order plant without delay) the gain
    margin is ``math.inf`` and ``phase_crossover_rad_s`` is ``math.nan``.
    """

    crossover_rad_s: float
    """The (unique) gain crossover w_c in rad/s."""
    phase_margin_deg: float
    """pi + arg L(j w_c) in degrees, with the delay the semantics puts in the loop."""
    gain_margin_db: float
    """-20 log10 |L(j w_180)| in dB at the first phase crossover; inf if there is none."""
    phase_crossover_rad_s: float
    """The first w where arg L = -pi, in rad/s; nan if there is none."""
    delay_margin_s: float
    """The extra delay in s the loop (plant dead time included) tolerates."""
    hf_gain_db: float
    """20 log10 |L(j hf_factor a)| in dB; the maximum over w >= hf_factor a."""
    energy_v2_s: float
    """int (u - u_inf)^2 dt in V^2 s for a unit reference step, delay-free loop."""

    def spec_dict(self) -> dict[str, float]:
        """Return the figures the specs bound, under the keys every design file uses.

        Examples
        --------
        >>> f = LoopFigures(40.0, 80.0, 25.0, 900.0, 0.03, -12.0, 0.5)
        >>> list(f.spec_dict())
        ['crossover_rad_s', 'phase_margin_deg', 'gain_margin_db', 'delay_margin_s', 'hf_gain_db']
        """
        return {
            "crossover_rad_s": self.crossover_rad_s,
            "phase_margin_deg": self.phase_margin_deg,
            "gain_margin_db": self.gain_margin_db,
            "delay_margin_s": self.delay_margin_s,
            "hf_gain_db": self.hf_gain_db,
        }


@dataclass(frozen=True, slots=True)
class LoopFigureArrays:
    """:class:`LoopFigures` of many loops at once, one array per figure (same units)."""

    crossover_rad_s: np.ndarray
    """The gain crossovers w_c in rad/s."""
    phase_margin_deg: np.ndarray
    """pi + arg L(j w_c) in degrees, with the delay the semantics puts in the loop."""
    gain_margin_db: np.ndarray
    """-20 log10 |L(j w_180)| in dB; inf without a phase crossover."""
    phase_crossover_rad_s: np.ndarray
    """The first w where arg L = -pi, in rad/s; nan without one."""
    delay_margin_s: np.ndarray
    """The extra delay in s each loop (plant dead time included) tolerates."""
    hf_gain_db: np.ndarray
    """20 log10 |L| in dB at the HF barrier."""
    energy_v2_s: np.ndarray
    """int (u - u_inf)^2 dt in V^2 s for a unit reference step, delay-free loop."""

    def at(self, i: int = 0) -> LoopFigures:
        """Return loop ``i``'s figures as floats (in the flattened order; 0 for one loop)."""
        values = (getattr(self, name) for name in LoopFigures.__dataclass_fields__)
        return LoopFigures(
            *(float(v if getattr(v, "ndim", 0) == 0 else v.ravel()[i]) for v in values)
        )


def _args(plant: FirstOrderPlant, pi: PIController) -> tuple[float, float, float, float]:
    return plant.k0, plant.a, pi.k1, pi.z


@functools.cache
def _unit_grid(samples: int) -> np.ndarray:
    import numpy as np

    return np.geomspace(1e-6, 1.0, samples)


def phase_crossovers(
    k0: np.ndarray,
    a: np.ndarray,
    k1: np.ndarray,
    z: np.ndarray,
    delay_s: np.ndarray,
    *,
    samples: int = 1000,
) -> np.ndarray:
    """Return the first w > 0 with arg L(jw) = -pi of each loop, for its delay ``delay_s``.

    Without delay the phase of this loop stays above -pi (nan); with delay it is at most
    -w tau, so a crossing lies in (0, pi/tau].

    A log scan finds the first sign change of arg L + pi on (0, pi/tau], then bisection
    polishes it inside that bracket (nan where tau = 0).
    """
    import numpy as np

    from motorloop.derivation import compiled

    ns = compiled.NUMPY
    col = [np.asarray(x, dtype=float)[:, None] for x in (k0, a, k1, z, delay_s)]
    with np.errstate(all="ignore"):
        # A delay so small that pi/tau overflows has no phase crossover in float range.
        top = np.pi / np.where(col[4] > 0.0, col[4], np.inf)
        grid = top * _unit_grid(samples)[None, :]
        residual = compiled.loop_phase(*col[:4], grid, col[4], m=ns) + np.pi
        below = residual <= 0.0
        first = np.argmax(below, axis=1)
        rows = np.arange(grid.shape[0])
        lo = grid[rows, np.maximum(first - 1, 0)]
        hi = grid[rows, first]
        flat = [c[:, 0] for c in col]
        # Safeguarded Newton inside the bracket, with the derivation's phase slope.
        w = np.sqrt(lo * hi)
        for _ in range(50):
            f = compiled.loop_phase(*flat[:4], w, flat[4], m=ns) + np.pi
            lo, hi = np.where(f > 0.0, w, lo), np.where(f > 0.0, hi, w)
            step = w - f / compiled.loop_phase_slope(*flat[:4], w, flat[4], m=ns)
            inside = (step > lo) & (step < hi)
            new = np.where(inside, step, np.sqrt(lo * hi))
            if np.all(np.abs(new - w) <= 1e-15 * w):
                w = new
                break
            w = new
        lo = hi = w
    found = below.any(axis=1) & (flat[4] > 0.0) & np.isfinite(top[:, 0])
    return np.where(found, np.sqrt(lo * hi), np.nan)


def loop_figure_arrays(
    k0: Any,
    a: Any,
    k1: Any,
    z: Any,
    delay_s: Any,
    specs: Specs,
    *,
    hf_barrier_rad_s: Any = None,
    samples: int = 1000,
) -> LoopFigureArrays:
    """Return the figures of many PI loops at once: the one home of every margin figure.

    Parameters
    ----------
    k0, a, k1, z, delay_s : float or ndarray
        The plants k0 a/(s + a) e^(-s delay_s) and the PIs, one loop per element; they
        broadcast (plain floats are one loop, the fastest way to evaluate one).
        ``delay_s`` is each plant's own dead time; the loop delay is
        :meth:`Specs.loop_delay_s` of it.
    specs : Specs
        How the margins are measured.
    hf_barrier_rad_s : ndarray, optional
        Where the HF barrier starts, in units of each plant's a (default
        ``specs.hf_factor``; a box measures it from its nominal plant).
    samples : int
        The phase-crossover scan's grid (:func:`phase_crossovers`).

    Returns
    -------
    LoopFigureArrays
        wc, PM, GM (inf without a phase crossover), w180 (nan then), the delay margin
        max(PM_own, 0)/wc with the plant's own dead time in the loop, |L| at the HF
        barrier and the step's actuation energy.
    """
    import numpy as np

    from motorloop.derivation import compiled

    ns = compiled.NUMPY
    theta = delay_s
    in_loop = specs.loop_delay_s(theta)
    wc = compiled.loop_crossover(k0, a, k1, z, m=ns)
    if np.ndim(wc) == 0:  # one loop: a float runs the formulas below faster than np.float64
        wc = float(wc)
    pm = np.pi + compiled.loop_phase(k0, a, k1, z, wc, in_loop, m=ns)
    own = np.pi + compiled.loop_phase(k0, a, k1, z, wc, theta, m=ns)
    needs = (in_loop > 0.0) & np.isfinite(k1)
    w180: Any = needs * 0.0 + np.nan  # no phase crossover: nan, and an infinite GM
    gm: Any = needs * 0.0 + np.inf
    if needs.any():
        w180, gm = np.full(np.shape(needs), np.nan), np.full(np.shape(needs), np.inf)
        rows = np.flatnonzero(needs)
        each = [np.broadcast_to(x, w180.shape).ravel()[rows] for x in (k0, a, k1, z, in_loop)]
        w180.ravel()[rows] = phase_crossovers(*each, samples=samples)
        found = np.isfinite(w180)
        gm[found] = -20.0 * np.log10(
            np.broadcast_to(compiled.loop_magnitude(k0, a, k1, z, w180, m=ns), w180.shape)[found]
        )
    barrier = specs.hf_factor if hf_barrier_rad_s is None else hf_barrier_rad_s
    return LoopFigureArrays(
        crossover_rad_s=wc,
        phase_margin_deg=np.degrees(pm),
        gain_margin_db=gm,
        phase_crossover_rad_s=w180,
        delay_margin_s=delay_margin_s(own, wc),
        hf_gain_db=compiled.loop_hf_gain_db(k0, a, k1, z, barrier, m=ns),
        energy_v2_s=compiled.pi_step_energy(k0, a, k1, z, m=ns),
    )


def loop_figures(plant: FirstOrderPlant, pi: PIController, specs: Specs) -> LoopFigures:
    """Return the figures of ``pi`` on ``plant`` as ``specs`` measures them.

    The scalar face of :func:`loop_figure_arrays` (one loop, a finer crossover scan).

    Examples
    --------
    >>> f = loop_figures(FirstOrderPlant(2.5, 5.0), PIController(10.0, 8.0), Specs())
    >>> round(f.crossover_rad_s, 3), f.gain_margin_db
    (16.607, inf)
    """
    k0, a, k1, z = _args(plant, pi)
    return loop_figure_arrays(k0, a, k1, z, plant.delay_s, specs, samples=2000).at()


def violated(figures: LoopFigures, specs: Specs, safety: float, tol: float) -> list[str]:
    """Return the names of the specs, tightened by ``safety``, that ``figures`` miss.

    ``tol`` is the absolute slack on PM (deg), GM and HF (dB), relative on the delay.
    Plain float comparisons (a NaN figure misses its spec), so no NumPy is needed.
    """
    met = _met(figures, specs.tightened(safety), tol)
    return [name for name in SPEC_NAMES if not met[name]]


def violation_masks(
    figures: LoopFigures | LoopFigureArrays, specs: Specs, safety: float, tol: float
) -> dict[str, np.ndarray]:
    """Per spec, where ``figures`` (scalars or arrays) miss it; NaN figures miss every spec.

    The one rule :func:`violated` and the batch's gate apply (tolerances as there).
    """
    import numpy as np

    arrays = SimpleNamespace(**{name: np.asarray(getattr(figures, name)) for name in _CHECKED})
    with np.errstate(invalid="ignore"):
        met = _met(arrays, specs.tightened(safety), tol)
    return {name: ~np.asarray(met[name]) for name in SPEC_NAMES}


#: The figures the specs bound.
_CHECKED = ("gain_margin_db", "phase_margin_deg", "hf_gain_db", "delay_margin_s")


def _met(figures: Any, tight: Specs, tol: float) -> dict[str, Any]:
    """Per spec, whether ``figures`` (floats or arrays) meet ``tight`` within ``tol``."""
    return {
        "gm": figures.gain_margin_db >= tight.gm_db - tol,
        "pm": figures.phase_margin_deg >= tight.pm_deg - tol,
        "hf": figures.hf_gain_db <= tight.hf_gain_db + tol,
        "delay": figures.delay_margin_s >= tight.delay_s * (1 - tol),
    }
