"""The SISO disk margin, balanced or skewed, with the exact delay.

The loop L is perturbed to f L with f = (1 + delta (1 - sigma)/2)/(1 - delta (1 + sigma)/2),
|delta| < alpha: a disk of simultaneous gain and phase variations, skewed by sigma
(sigma = 0 balanced, 1 the S-based disk, -1 the T-based one). The disk margin is the
largest alpha for which every such f keeps the loop stable,

    alpha = 1 / max_w |S(jw) + (sigma - 1)/2| = min_w 2 |1 + L| / |(1 + sigma) - (1 - sigma) L|,

the gain interval is [gamma_min, gamma_max] = the real points of the disk,

    gamma_min = (1 - alpha (1 - sigma)/2)/(1 + alpha (1 + sigma)/2),
    gamma_max = (1 + alpha (1 - sigma)/2)/(1 - alpha (1 + sigma)/2),

(gamma_max = inf when alpha (1 + sigma) >= 2),

and the phase variation is arccos((1 + gamma_min gamma_max)/(gamma_min + gamma_max))
(arccos(gamma_min) when gamma_max is infinite). Seiler, Packard & Gahinet, "An
Introduction to Disk Margins", IEEE Control Systems Magazine 40(5), 2020, sections 3-4;
python-control ``disk_margins``, MATLAB ``diskmargin``. The maximum is found as the
sensitivity peaks are (:mod:`.sensitivity`: dense grid, bounded Brent polish), not on a
user-given grid.

An unstable nominal loop has disk margin 0 (no perturbation is needed), as in MATLAB.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from motorloop.plain import named

from .rational import RationalLoop
from .sensitivity import Response, focus_grid, loop_grid, peak_of

__all__ = ["DiskMargin", "disk_margin", "disk_margin_on_grid", "disk_from_alpha", "disk_factor"]


#: The keys of the ``disk_margin`` JSON object, in its order.
_KEYS = (
    "alpha",
    "skew",
    "frequency_rad_s",
    "gain_low",
    "gain_high",
    "gain_margin_db",
    "phase_margin_deg",
)


@dataclass(frozen=True, slots=True)
class DiskMargin:
    """The disk margin of one loop and the gain and phase variation it tolerates."""

    alpha: float
    """The disk size alpha (0 if the nominal loop is unstable, inf if unbounded)."""
    skew: float
    """The skew sigma of the disk (0 balanced)."""
    frequency_rad_s: float
    """The critical frequency w0 in rad/s (``nan`` when alpha is 0 or inf)."""
    gain_low: float
    """gamma_min: the smallest gain factor tolerated (ratio)."""
    gain_high: float
    """gamma_max: the largest gain factor tolerated (ratio, ``math.inf`` if none)."""
    phase_margin_deg: float
    """The phase variation tolerated together with the gain variation, in deg."""

    @property
    def gain_margin_db(self) -> float:
        """Return min(1/gamma_min, gamma_max) in dB (python-control's DGM)."""
        worst = min(1.0 / self.gain_low if self.gain_low > 0 else math.inf, self.gain_high)
        return math.inf if worst == math.inf else 20.0 * math.log10(worst)

    def to_dict(self) -> dict[str, Any]:
        """Return the ``disk_margin`` JSON object."""
        return named(self, *_KEYS)


def disk_factor(delta: complex, skew: float) -> complex:
    """Return the gain-phase factor f(delta) = (1 + delta (1 - s)/2)/(1 - delta (1 + s)/2)."""
    return (1.0 + delta * (1.0 - skew) / 2.0) / (1.0 - delta * (1.0 + skew) / 2.0)


def disk_from_alpha(
    alpha: float, skew: float = 0.0, frequency_rad_s: float = math.nan
) -> DiskMargin:
    """Return the gain interval and phase variation of the disk of size ``alpha``."""
    if alpha == 0.0:
        return DiskMargin(0.0, skew, frequency_rad_s, 1.0, 1.0, 0.0)
    low_den = 1.0 + alpha * (1.0 + skew) / 2.0
    gamma_min = max((1.0 - alpha * (1.0 - skew) / 2.0) / low_den, 0.0)
    high_den = 1.0 - alpha * (1.0 + skew) / 2.0
    gamma_max = math.inf if high_den <= 0 else (1.0 + alpha * (1.0 - skew) / 2.0) / high_den
    if gamma_max == math.inf:
        cosine = gamma_min
    else:
        cosine = (1.0 + gamma_min * gamma_max) / (gamma_min + gamma_max)
    phase = 180.0 if cosine <= -1.0 else math.degrees(math.acos(min(cosine, 1.0)))
    return DiskMargin(alpha, skew, frequency_rad_s, gamma_min, gamma_max, phase)


def _check_skew(skew: float) -> float:
    from motorloop.errors import ParameterError

    if not math.isfinite(skew):
        raise ParameterError(f"disk margin skew must be a finite number; got {skew!r}")
    return float(skew)


def disk_margin_on_grid(
    response: Response,
    grid: np.ndarray,
    *,
    skew: float = 0.0,
    stable: bool = True,
    high_frequency: complex | None = None,
) -> DiskMargin:
    """Return the disk margin of the loop response ``response(w)`` searched on ``grid``."""
    sigma = _check_skew(skew)
    if not stable:
        return disk_from_alpha(0.0, sigma)

    def size(w: np.ndarray) -> np.ndarray:
        value = response(w)
        return np.abs((1.0 + sigma) - (1.0 - sigma) * value) / (2.0 * np.abs(1.0 + value))

    peak = peak_of(size, grid)
    value, where = peak.value, peak.frequency_rad_s
    if high_frequency is not None and np.isfinite(high_frequency):
        limit = abs((1.0 + sigma) - (1.0 - sigma) * high_frequency) / (
            2.0 * abs(1.0 + high_frequency)
        )
        if limit > value:
            value, where = limit, math.inf
    if value == 0.0:
        return disk_from_alpha(math.inf, sigma)
    return disk_from_alpha(1.0 / value, sigma, where)


def disk_margin(
    loop: RationalLoop, *, skew: float = 0.0, focus_rad_s: tuple[float, float] | None = None
) -> DiskMargin:
    """Return the disk margin of a continuous loop with its exact delay.

    Parameters
    ----------
    loop : RationalLoop
        N(s)/D(s) e^(-s tau).
    skew : float
        sigma: 0 balanced (default), 1 the S-based disk, -1 the T-based one.
    focus_rad_s : (float, float), optional
        Search only w in [w_min, w_max].

    Returns
    -------
    DiskMargin
        alpha, the critical frequency, the gain interval and the phase variation.

    Examples
    --------
    >>> d = disk_margin(RationalLoop((25.0,), (1.0, 10.0, 10.0, 10.0)))
    >>> round(d.alpha, 4), round(d.gain_margin_db, 2), round(d.phase_margin_deg, 1)
    (0.4581, 4.05, 25.8)
    """
    from .stability import is_stable

    grid = focus_grid(loop_grid(loop), focus_rad_s)
    limit = None
    if focus_rad_s is None and loop.relative_degree == 0 and loop.delay_s == 0:
        limit = complex(loop.num[0] / loop.den[0])
    return disk_margin_on_grid(
        loop.response, grid, skew=skew, stable=is_stable(loop), high_frequency=limit
    )
