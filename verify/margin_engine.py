"""The margin engine: gain, phase and delay margins of any SISO loop with a dead time.

Independent of the optimiser: it works from the loop's polynomials alone.

- Gain crossovers are the real positive roots of |N(jw)|^2 - |D(jw)|^2 (a polynomial in
  w), polished by Newton's method; no frequency grid can miss one.
- Phase crossovers of a delay-free loop are the real positive roots of
  Im(N(jw) conj D(jw)) with Re L < 0 (exact, no grid). With a dead time they are where
  the unwrapped phase passes an odd multiple of -180 deg: the phase is unwrapped from the
  pole and zero angles, never from samples, and each crossing is bracketed on a grid and
  solved by regula falsi (Illinois). There are infinitely many; they are searched up to
  ``w_max`` (10 times the highest pole, zero or crossover frequency, plus two delay
  periods), past which |L| only falls, so none beyond it can set the gain margin.
- Stability comes from :mod:`motorloop.verify.stability` (exact root-crossing count).

Conventions (those of python-control's ``stability_margins`` and MATLAB's ``margin``):
the phase margin at a crossover is 180 + arg L(j w_c) wrapped to [-180, 180) deg; the
reported one is the smallest in magnitude. The gain margin at a phase crossover is
1/|L(j w_pc)|; the reported one is the closest to 1 (0 dB). The delay margin is the
smallest extra dead time that puts a closed-loop pole on the imaginary axis, the
minimum over crossovers of (PM mod 360 deg)/w_c.

Edge cases (never an exception):
- a finite negative L(0) makes w = 0 a phase crossover (python-control and MATLAB do
  the same);
- no phase crossover (e.g. a first-order plant with a PI, no delay): gain margin
  ``math.inf`` (JSON ``"inf"``), phase crossover ``nan`` (JSON ``null``);
- no gain crossover (|L| < 1 or > 1 everywhere): phase margin ``math.inf``, crossover
  ``nan``, delay margin ``math.inf`` if the loop is stable;
- integrators: handled exactly (their angle is -90 deg each); a phase that stays at -180
  deg over a band (a pure double integrator) is a phase crossover everywhere, and the one
  reported is where |L| is closest to 1;
- improper or biproper loops with |L(j inf)| >= 1: margins as usual, but any positive
  dead time destabilises them, so the delay margin is 0;
- an unstable closed loop: margins as measured (a negative phase margin is reported as
  is), delay margin 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from motorloop.display import RichDisplay, Row, auto_rows
from motorloop.plain import named

from ._poly import add, axis_roots, continuous_phase, jw_parts, roots_of
from .crossovers import dedupe_sorted, gain_crossover_frequencies, polish_roots
from .rational import RationalLoop
from .stability import rhp_pole_count

__all__ = [
    "HeadlineMargins",
    "GainCrossover",
    "PhaseCrossover",
    "Margins",
    "margins",
    "gain_crossover_frequencies",
    "phase_crossovers",
    "loop_phase",
    "MAX_PHASE_CROSSOVERS",
    "phase_crossover_estimate",
    "LISTED_CROSSOVERS",
]


@dataclass(frozen=True, slots=True)
class GainCrossover:
    """One frequency where |L(jw)| = 1."""

    frequency_rad_s: float
    """w_c in rad/s."""
    phase_margin_deg: float
    """180 + arg L(j w_c), wrapped to [-180, 180) deg."""
    delay_margin_s: float
    """(phase margin mod 360 deg)/w_c in s: the extra delay that hits -1 here."""


@dataclass(frozen=True, slots=True)
class PhaseCrossover:
    """One frequency where the phase of L(jw) is an odd multiple of -180 deg."""

    frequency_rad_s: float
    """w_pc in rad/s."""
    gain_margin: float
    """1/|L(j w_pc)| as a ratio."""

    @property
    def gain_margin_db(self) -> float:
        """The gain margin in dB."""
        return _db(self.gain_margin)


#: The headline's JSON keys, the first of every margins payload, in their order.
_HEADLINE_KEYS = (
    "gain_margin",
    "gain_margin_db",
    "phase_margin_deg",
    "gain_crossover_rad_s",
    "phase_crossover_rad_s",
    "delay_margin_s",
)


@dataclass(frozen=True, slots=True)
class HeadlineMargins:
    """The reported margins every engine shares: continuous, sampled and measured loops.

    The one home of these fields, their conventions (module docstring) and their JSON keys;
    :class:`Margins`, :class:`~motorloop.verify.sampled.SampledMargins` and
    :class:`~motorloop.verify.frd.MeasuredMargins` add what is their own.
    """

    gain_margin: float
    """Gain margin as a ratio (``math.inf`` with no phase crossover)."""
    phase_margin_deg: float
    """Phase margin in deg (``math.inf`` with no gain crossover)."""
    gain_crossover_rad_s: float
    """The crossover where the reported phase margin is measured (``nan`` if none)."""
    phase_crossover_rad_s: float
    """The phase crossover where the reported gain margin is measured (``nan`` if none)."""
    delay_margin_s: float
    """Smallest extra dead time that destabilises (0 if unstable, inf if none does)."""

    @property
    def gain_margin_db(self) -> float:
        """The gain margin in dB (``math.inf`` when the ratio is infinite)."""
        return _db(self.gain_margin)

    def headline_dict(self) -> dict[str, Any]:
        """Return the headline's JSON keys, the first of every margins payload."""
        return named(self, *_HEADLINE_KEYS)


@dataclass(frozen=True, slots=True)
class Margins(HeadlineMargins, RichDisplay):
    """Stability margins of one loop; see the module docstring for every convention."""

    loop: RationalLoop
    """The loop analysed, its dead time included."""
    stable: bool
    """Closed-loop stability with the loop's dead time included."""
    rhp_poles: float
    """Closed-loop poles in Re s > 0 (``nan`` if one sits on the axis, inf if unbounded)."""
    gain_crossovers: tuple[GainCrossover, ...]
    """Every gain crossover, in increasing frequency."""
    phase_crossovers: tuple[PhaseCrossover, ...]
    """Every phase crossover up to ``w_max_rad_s``, in increasing frequency."""
    w_max_rad_s: float
    """Upper end of the phase-crossover search (inf without delay: the search is exact)."""

    def display_rows(self) -> tuple[Row, ...]:
        """Return the field rows with the gain margin also in dB."""
        rows = auto_rows(self)
        return (*rows, Row("gain_margin_db", self.gain_margin_db, "dB"))

    def to_dict(self) -> dict[str, Any]:
        """Return the CLI's JSON payload (inf and nan become ``None`` when serialised)."""
        return {
            **self.headline_dict(),
            "stable": self.stable,
            "rhp_poles": self.rhp_poles,
            **_listed(
                "gain_crossovers",
                self.gain_crossovers,
                ("frequency_rad_s", "phase_margin_deg", "delay_margin_s"),
            ),
            **_listed(
                "phase_crossovers",
                self.phase_crossovers,
                ("frequency_rad_s", "gain_margin", "gain_margin_db"),
            ),
            "loop": self.loop.to_dict(),
        }


def _listed(name: str, items: tuple[Any, ...], fields: tuple[str, ...]) -> dict[str, Any]:
    """Return ``all_<name>`` (the first :data:`LISTED_CROSSOVERS`) and ``<name>_left_out``."""
    return {
        f"all_{name}": [{f: getattr(c, f) for f in fields} for c in items[:LISTED_CROSSOVERS]],
        f"{name}_left_out": max(0, len(items) - LISTED_CROSSOVERS),
    }


def _db(ratio: float) -> float:
    if ratio == math.inf:
        return math.inf
    if ratio <= 0.0:
        return -math.inf
    return 20.0 * math.log10(ratio)


def loop_phase(loop: RationalLoop, w_rad_s: Any) -> np.ndarray:
    """Return the unwrapped phase of L(jw) in rad, the dead time included (w > 0)."""
    w = np.asarray(w_rad_s, dtype=float)
    return continuous_phase(np.asarray(loop.num), np.asarray(loop.den), w) - w * loop.delay_s


def _search_grid(loop: RationalLoop, crossovers: np.ndarray) -> np.ndarray:
    roots = np.concatenate((roots_of(np.asarray(loop.num)), roots_of(np.asarray(loop.den))))
    sizes = np.abs(roots[np.abs(roots) > 0])
    marks = np.concatenate((sizes, crossovers))
    if loop.delay_s:
        marks = np.concatenate((marks, [1.0 / loop.delay_s]))
    low = np.min(marks) / 1e3 if marks.size else 1e-3
    high = np.max(np.concatenate((sizes, crossovers, [1.0]))) * 10
    if loop.delay_s:
        high += 4 * np.pi / loop.delay_s
    decades = np.log10(high / low)
    parts = [np.logspace(np.log10(low), np.log10(high), int(200 * decades) + 2)]
    if loop.delay_s:
        step = np.pi / 8 / loop.delay_s
        parts.append(np.arange(1, int(high / step) + 2) * step)
    for r in roots[(roots.imag > 0)]:
        width = max(abs(r.real), 1e-9 * abs(r))
        parts.append(r.imag + width * np.array([-10, -3, -1, -0.3, 0.3, 1, 3, 10]))
    grid = np.unique(np.concatenate(parts))
    return grid[(grid > 0) & (grid <= high)]


#: The most phase crossovers the engine searches: with a dead time tau there are about
#: w_max tau / (2 pi) of them below the search limit w_max, and time and memory grow
#: with that count, so a longer delay is refused with this bound named.
MAX_PHASE_CROSSOVERS = 50_000
#: The shortest dead time searched: below it the search limit 4 pi/tau overflows.
MIN_DELAY_S = 1e-300
#: How many crossovers of each kind the JSON payload lists (the rest are counted).
LISTED_CROSSOVERS = 50


def phase_crossover_estimate(
    loop: RationalLoop, crossovers: np.ndarray | None = None
) -> tuple[float, float]:
    """Return (about how many phase crossovers lie below the search limit, that limit).

    With a dead time tau the phase falls by tau w, so about w_max tau/(2 pi) crossovers
    lie below w_max; without one there are at most a few (the count is 0 here).
    """
    if loop.delay_s == 0.0:
        return 0.0, math.inf
    if crossovers is None:
        crossovers = gain_crossover_frequencies(loop)
    sizes = np.abs(np.concatenate((roots_of(np.asarray(loop.num)), roots_of(np.asarray(loop.den)))))
    top = float(np.max(np.concatenate((sizes, crossovers, [1.0])))) * 10
    return top * loop.delay_s / (2 * np.pi) + 2.0, top + 4 * np.pi / loop.delay_s


def _check_search_cost(loop: RationalLoop, crossovers: np.ndarray) -> None:
    from motorloop.errors import ParameterError

    if loop.delay_s < MIN_DELAY_S:
        raise ParameterError(
            f"a {loop.delay_s:.3g} s dead time is below the {MIN_DELAY_S:g} s the margin "
            "engine resolves; give 0 for no delay"
        )
    count, high = phase_crossover_estimate(loop, crossovers)
    if not count <= MAX_PHASE_CROSSOVERS:
        raise ParameterError(
            f"a {loop.delay_s:.4g} s dead time puts about {count:.3g} phase crossovers below "
            f"the search limit {high:.4g} rad/s; the margin engine searches at most "
            f"{MAX_PHASE_CROSSOVERS:g} (delay <= {MAX_PHASE_CROSSOVERS * 2 * np.pi / high:.4g} s "
            "for this loop); shorten the delay"
        )


def phase_crossovers(
    loop: RationalLoop, crossovers: np.ndarray | None = None
) -> tuple[tuple[PhaseCrossover, ...], float]:
    """Return every phase crossover up to the search limit, and that limit in rad/s."""
    if crossovers is None:
        crossovers = gain_crossover_frequencies(loop)
    at_dc = _dc_crossing(loop)
    if loop.delay_s == 0.0:
        return at_dc + _delay_free_phase_crossovers(loop, crossovers), math.inf
    _check_search_cost(loop, crossovers)
    grid = _search_grid(loop, crossovers)
    phase = loop_phase(loop, grid)
    offset = (phase + np.pi) / (2 * np.pi)
    touch = np.abs(offset - np.round(offset)) <= 1e-10
    lap = np.floor(offset)
    jumps = np.concatenate((axis_roots(np.asarray(loop.num)), axis_roots(np.asarray(loop.den))))
    index = np.flatnonzero((lap[1:] != lap[:-1]) & ~touch[1:] & ~touch[:-1])
    lo, hi = grid[index], grid[index + 1]
    clean = ~np.any((jumps[None, :] >= lo[:, None]) & (jumps[None, :] <= hi[:, None]), axis=1)
    lo, hi, index = lo[clean], hi[clean], index[clean]
    target = 2 * np.pi * np.maximum(lap[index], lap[index + 1]) - np.pi
    found = list(_bracketed_roots(loop, lo, hi, target))
    found.extend(_touch_runs(loop, grid, touch, crossovers))
    w = np.sort(np.asarray(found, dtype=float))
    with np.errstate(divide="ignore"):
        gm = 1.0 / np.abs(loop.response(w)) if w.size else w
    crossings = tuple(PhaseCrossover(float(a), float(b)) for a, b in zip(w, gm, strict=True))
    return at_dc + crossings, float(grid[-1]) if grid.size else 0.0


def _dc_crossing(loop: RationalLoop) -> tuple[PhaseCrossover, ...]:
    """Return w = 0 as a phase crossover when L(0) is finite and negative (as MATLAB does)."""
    n0, d0 = loop.num[-1], loop.den[-1]
    if d0 == 0.0 or n0 / d0 >= 0.0:
        return ()
    return (PhaseCrossover(0.0, abs(d0 / n0)),)


def _delay_free_phase_crossovers(
    loop: RationalLoop, crossovers: np.ndarray
) -> tuple[PhaseCrossover, ...]:
    """Without delay, L(jw) is real where Im(N(jw) conj D(jw)) = 0: a polynomial in w."""
    nr, ni = jw_parts(np.asarray(loop.num))
    dr, di = jw_parts(np.asarray(loop.den))
    imag = add(np.convolve(ni, dr), -np.convolve(nr, di))
    real = add(np.convolve(nr, dr), np.convolve(ni, di))
    scale = np.max(np.abs(imag))
    if scale <= 1e-14 * max(np.max(np.abs(real)), 1e-300):
        # L(jw) is real at every w (e.g. k/s^2): if negative, every w is a phase
        # crossover; report the gain crossovers, where the gain margin is 1.
        negative = [w for w in crossovers if np.polyval(real, w) < 0]
        return tuple(PhaseCrossover(float(w), 1.0) for w in negative)
    roots = np.roots(imag / scale)
    w = roots[np.abs(roots.imag) <= 1e-6 * np.maximum(np.abs(roots), 1.0)].real
    w = dedupe_sorted(np.sort(polish_roots(imag / scale, w[w > 0.0])))
    if w.size == 0:
        return ()
    value = loop.response(w)
    keep = (
        np.isfinite(value) & (np.real(value) < 0) & (np.abs(np.imag(value)) <= 1e-7 * np.abs(value))
    )
    w, value = w[keep], value[keep]
    return tuple(
        PhaseCrossover(float(a), float(1.0 / abs(b))) for a, b in zip(w, value, strict=True)
    )


def _bracketed_roots(
    loop: RationalLoop, lo: np.ndarray, hi: np.ndarray, target: np.ndarray
) -> np.ndarray:
    """Solve phase(w) = target in every bracket at once (Illinois regula falsi)."""
    if lo.size == 0:
        return lo
    f_lo, f_hi = loop_phase(loop, lo) - target, loop_phase(loop, hi) - target
    w = lo
    for _ in range(100):
        w = np.where(f_hi != f_lo, hi - f_hi * (hi - lo) / (f_hi - f_lo), 0.5 * (lo + hi))
        w = np.clip(w, np.minimum(lo, hi), np.maximum(lo, hi))
        f = loop_phase(loop, w) - target
        same = np.sign(f) == np.sign(f_hi)
        lo, f_lo = np.where(same, lo, hi), np.where(same, 0.5 * f_lo, f_hi)
        hi, f_hi = w, f
        if np.all((np.abs(hi - lo) <= 1e-13 * hi) | (f == 0)):
            break
    return w


def _touch_runs(
    loop: RationalLoop, grid: np.ndarray, touch: np.ndarray, crossovers: np.ndarray
) -> list[float]:
    """One crossover per run of grid points sitting on -180 deg: where |L| is closest to 1."""
    found = []
    edges = np.diff(np.concatenate(([0], touch.astype(int), [0])))
    for start, stop in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
        w = grid[start:stop]
        inside = crossovers[(crossovers >= w[0]) & (crossovers <= w[-1])]
        if inside.size:
            found.append(float(inside[0]))
            continue
        with np.errstate(divide="ignore"):
            distance = np.abs(np.log(np.abs(loop.response(w))))
        found.append(float(w[np.argmin(distance)]))
    return found


def _gain_crossover_records(loop: RationalLoop, w: np.ndarray) -> tuple[GainCrossover, ...]:
    records = []
    for wc in w:
        pm = float(np.mod(np.degrees(np.angle(loop.response(wc))), 360.0) - 180.0)
        records.append(GainCrossover(float(wc), pm, float(np.radians(np.mod(pm, 360.0)) / wc)))
    return tuple(records)


def margins(loop: RationalLoop) -> Margins:
    """Return the gain, phase and delay margins and the stability of ``loop``.

    Parameters
    ----------
    loop : RationalLoop
        N(s)/D(s) e^(-s tau), any order, proper or not.

    Returns
    -------
    Margins
        See the module docstring for the conventions and every edge case.

    References
    ----------
    MATLAB ``allmargin`` documentation (the L = 25/(s^3 + 10 s^2 + 10 s + 10) example);
    python-control ``stability_margins``.

    Examples
    --------
    >>> m = margins(RationalLoop((25.0,), (1.0, 10.0, 10.0, 10.0)))
    >>> round(m.gain_margin, 4), round(m.phase_margin_deg, 4), round(m.delay_margin_s, 4)
    (3.6, 29.1104, 0.2847)
    """
    wc = gain_crossover_frequencies(loop)
    crossings = _gain_crossover_records(loop, wc)
    phase_x, w_max = phase_crossovers(loop, wc)
    rhp = rhp_pole_count(loop, crossovers=wc)
    stable = rhp == 0
    gm, wpc = _pick_gain_margin(phase_x)
    pm, wpm = _pick_phase_margin(crossings)
    return Margins(
        loop=loop,
        gain_margin=gm,
        phase_margin_deg=pm,
        gain_crossover_rad_s=wpm,
        phase_crossover_rad_s=wpc,
        delay_margin_s=_delay_margin(loop, crossings, stable),
        stable=stable,
        rhp_poles=rhp,
        gain_crossovers=crossings,
        phase_crossovers=phase_x,
        w_max_rad_s=w_max,
    )


def _pick_gain_margin(crossings: tuple[PhaseCrossover, ...]) -> tuple[float, float]:
    finite = [c for c in crossings if 0.0 < c.gain_margin < math.inf]
    if not finite:
        return math.inf, math.nan
    best = min(finite, key=lambda c: abs(math.log(c.gain_margin)))
    return best.gain_margin, best.frequency_rad_s


def _pick_phase_margin(crossings: tuple[GainCrossover, ...]) -> tuple[float, float]:
    if not crossings:
        return math.inf, math.nan
    best = min(crossings, key=lambda c: abs(c.phase_margin_deg))
    return best.phase_margin_deg, best.frequency_rad_s


def _delay_margin(loop: RationalLoop, crossings: tuple[GainCrossover, ...], stable: bool) -> float:
    if not stable or loop.high_frequency_gain >= 1.0:
        return 0.0
    return min((c.delay_margin_s for c in crossings), default=math.inf)
