"""The ``margins`` command's payloads: margins, sensitivity peaks and the disk margin together.

One function per kind of loop (continuous with its exact delay, sampled, measured); each
returns the JSON payload and the margins object that the human summary reads. Keys are
documented in ``docs/verify.md``.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

from motorloop.errors import DataError, ParameterError
from motorloop.validate import Bound

from .rational import RationalLoop
from .sampled import DiscreteLoop, SampledMargins
from .sensitivity import SensitivityPeaks

__all__ = [
    "COEFFICIENT",
    "MAX_COEFFICIENTS",
    "parse_coefficients",
    "rational_report",
    "sampled_report",
    "measured_report",
    "sampled_figures",
    "read_measured",
    "nominal_figures",
]

Band = tuple[float, float] | None
#: The range of a polynomial coefficient: beyond it |N(jw)|^2 overflows a float.
COEFFICIENT = Bound(-1e15, 1e15)
#: The most coefficients of --num or --den: the loop's poles cost O(degree^3), so degree
#: 256 bounds the work as the sampled loop's delay does (``MAX_DELAY_SAMPLES``).
MAX_COEFFICIENTS = 257


def parse_coefficients(name: str, text: str) -> tuple[float, ...]:
    """Parse "1 10 10 10" or "1,10,10,10" into floats, with a one-line error."""
    try:
        values = tuple(float(x) for x in text.replace(",", " ").split())
    except ValueError:
        raise ParameterError(
            f'--{name} must be numbers separated by spaces or commas, e.g. "1 10 10 10"; '
            f"got {text!r}"
        ) from None
    if not values:
        raise ParameterError(f"--{name} is empty; give at least one coefficient")
    if len(values) > MAX_COEFFICIENTS:
        raise ParameterError(
            f"--{name} has {len(values)} coefficients; at most {MAX_COEFFICIENTS} "
            f"(degree {MAX_COEFFICIENTS - 1}) are analysed"
        )
    if not all(math.isfinite(x) and COEFFICIENT.contains(x) for x in values):
        raise ParameterError(
            f"--{name}: every coefficient must be a finite number {COEFFICIENT.text()}; "
            f"got {text!r}"
        )
    if values[0] == 0.0:
        raise ParameterError(f"--{name}: the leading coefficient must not be 0; got {text!r}")
    return values


def rational_report(loop: RationalLoop, band: Band, skew: float) -> tuple[dict[str, Any], Any]:
    """Return the payload of a continuous loop, its dead time exact."""
    from .disk import disk_margin
    from .focus import focus_margins
    from .margin_engine import margins
    from .sensitivity import sensitivity_peaks

    result = focus_margins(margins(loop), band)
    payload = {
        **result.to_dict(),
        **sensitivity_peaks(loop, focus_rad_s=band).to_dict(),
        "disk_margin": disk_margin(loop, skew=skew, focus_rad_s=band).to_dict(),
        "focus_rad_s": None if band is None else list(band),
    }
    return payload, result


def sampled_figures(
    loop: DiscreteLoop, band: Band = None, skew: float = 0.0
) -> tuple[SampledMargins, dict[str, Any]]:
    """Return the margins of a sampled loop and its Ms, Mt and disk-margin keys."""
    from .disk import disk_margin_on_grid
    from .sampled import discrete_grid, discrete_margins
    from .sensitivity import focus_grid, peaks_on_grid

    result = discrete_margins(loop, focus_rad_s=band)
    grid = focus_grid(discrete_grid(loop), band)
    peaks = peaks_on_grid(loop.response, grid)
    # Poles cost O(order^3): look for one on the circle only when one can be near it.
    near = result.largest_pole_modulus >= 1.0 - 1e-9
    circle = _unit_circle_poles(loop, band) if near else None
    if circle is not None:  # 1 + L = 0 there: the peaks are infinite
        peaks = SensitivityPeaks(math.inf, circle, math.inf, circle)
    disk = disk_margin_on_grid(loop.response, grid, skew=skew, stable=result.stable)
    return result, {**peaks.to_dict(), "disk_margin": disk.to_dict()}


def _unit_circle_poles(loop: DiscreteLoop, band: Band) -> float | None:
    """Return the frequency of a closed-loop pole on the unit circle, if any."""
    import numpy as np

    poles = loop.closed_loop_poles()
    on = poles[np.abs(np.abs(poles) - 1.0) <= 1e-9]
    w = np.sort(np.abs(np.angle(on))) / loop.sample_time_s
    if band is not None:
        w = w[(w >= band[0]) & (w <= band[1])]
    return float(w[0]) if w.size else None


def sampled_report(args: argparse.Namespace, band: Band) -> tuple[dict[str, Any], Any]:
    """Return the payload of ``--sample-time``: a z-domain loop or the sampled lab loop."""
    t = args.sample_time
    lab = [args.k0, args.a, args.k1, args.z]
    comparison = None
    from .loop_files import wants_loop_files

    if wants_loop_files(args):
        loop, comparison = _files_sampled(args)
    elif args.num is not None or args.den is not None:
        if args.num is None or args.den is None or any(x is not None for x in lab):
            raise ParameterError("give both --num and --den (in z), or --k0 --a --k1 --z")
        if args.dead_time or args.computation_delay:
            raise ParameterError(
                "--dead-time and --computation-delay apply to the sampled lab loop only; "
                "put a z-domain delay into --den as trailing zeros (z^-d)"
            )
        loop = DiscreteLoop(
            parse_coefficients("num", args.num), parse_coefficients("den", args.den), t
        )
    else:
        if any(x is None for x in lab):
            raise ParameterError("give --num and --den (in z), or all of --k0 --a --k1 --z")
        loop, comparison = _lab_sampled(args)
    result, figures = sampled_figures(loop, band, args.skew)
    payload = {**result.to_dict(), **figures, "focus_rad_s": None if band is None else list(band)}
    if comparison is not None:
        payload["continuous_approximation"] = _compare(result, comparison, t)
    return payload, result


def _files_sampled(args: argparse.Namespace) -> tuple[DiscreteLoop, RationalLoop]:
    """Return the sampled loop of ``--model``/``--design`` at ``--sample-time``, any plant kind.

    The hold and ``--computation-delay`` are modelled exactly, so they replace the design
    file's implementation delay (its continuous stand-in: T/2 plus a sample).
    """
    import dataclasses

    from motorloop.loop import Sampling

    from .loop_engine import rational_loop, sampled_loop
    from .loop_files import loop_from_files

    loop, _ = loop_from_files(args)
    sampled = dataclasses.replace(
        loop, implementation=None, sampling=Sampling(args.sample_time, _rule(args))
    )
    delay = args.dead_time + (args.computation_delay or 0.0)
    extra = delay + args.sample_time / 2  # the continuous stand-in: the ZOH as T/2
    return sampled_loop(sampled, extra_delay_s=delay), rational_loop(sampled, extra_delay_s=extra)


def _lab_sampled(args: argparse.Namespace) -> tuple[DiscreteLoop, RationalLoop]:
    from motorloop.controller import PIController
    from motorloop.model import FirstOrderPlant

    from .zoh import sampled_pi_loop

    plant, controller = FirstOrderPlant(args.k0, args.a), PIController(args.k1, args.z)
    delay = args.dead_time + (args.computation_delay or 0.0)
    loop = sampled_pi_loop(
        plant,
        controller,
        args.sample_time,
        computation_delay_s=delay,
        method=_rule(args),
    )
    # The continuous stand-in: the ZOH as half a sample of extra delay.
    extra = delay + args.sample_time / 2
    return loop, RationalLoop.from_pi(controller, plant, extra_delay_s=extra)


def _rule(args: argparse.Namespace) -> Any:
    """Return the discrete PI's rule: ``--discretisation``, default Tustin."""
    from motorloop.discretisation import Discretisation

    return args.discretisation or Discretisation.TUSTIN


def _compare(sampled: SampledMargins, continuous: RationalLoop, t: float) -> dict[str, Any]:
    from .margin_engine import margins

    m = margins(continuous)
    return {
        "equivalent_delay_s": continuous.delay_s,
        "phase_margin_deg": m.phase_margin_deg,
        "gain_margin_db": m.gain_margin_db,
        "delay_margin_s": m.delay_margin_s,
        "phase_margin_difference_deg": sampled.phase_margin_deg - m.phase_margin_deg,
        "gain_margin_difference_db": sampled.gain_margin_db - m.gain_margin_db,
        "delay_margin_difference_s": sampled.delay_margin_s - m.delay_margin_s,
        "sample_time_s": t,
    }


def read_measured(paths: list[str], *, unit: str | None, amplitude_v: float | None = None) -> Any:
    """Read measured plant points: one frequency table, or raw sine logs (not both)."""
    from motorloop.identify.freqdata import (
        FreqUnit,
        frequency_data_from_logs,
        is_table,
        read_frequency_table,
    )

    tables = [p for p in paths if is_table(p)]
    if tables and len(tables) != len(paths) or len(tables) > 1:
        raise DataError(
            "--frd takes one frequency table, or sine logs only; merge tables first "
            "(motorloop identify freq reads mixed sets)"
        )
    if tables:
        return read_frequency_table(tables[0], unit=FreqUnit.parse(unit), amplitude_v=amplitude_v)
    return frequency_data_from_logs(list(paths), amplitude_v=amplitude_v)


def measured_report(args: argparse.Namespace, band: Band) -> tuple[dict[str, Any], Any]:
    """Return the payload of ``--frd``: margins of the measured points with their errors."""
    import numpy as np

    from .disk import disk_margin_on_grid
    from .frd import MeasuredLoop, frd_margins, refuse_unknown_margins

    if band is not None:
        raise ParameterError("--focus does not apply to --frd: the band is the measured one")
    if args.num is not None or args.den is not None or args.k0 is not None or args.a is not None:
        raise ParameterError("--frd replaces the plant: give only --k1 --z (or nothing)")
    controller = _controller(args)
    data = read_measured(args.frd, unit=args.freq_unit, amplitude_v=args.amplitude)
    loop = MeasuredLoop.from_frequency_data(
        data,
        controller=controller,
        relative_error=args.point_error,
        interpolation=args.interpolation or "bode",
    )
    result = frd_margins(loop)
    refuse_unknown_margins(result)
    disk = disk_margin_on_grid(
        loop.response, loop.grid(), skew=args.skew, stable=result.bode_stable
    )
    payload = {
        **result.to_dict(),
        "disk_margin": disk.to_dict(),
        "points": int(np.size(loop.frequency_rad_s)),
    }
    return payload, result


def _controller(args: argparse.Namespace) -> Any:
    import numpy as np

    from motorloop.controller import PIController

    # --dead-time (+ --computation-delay): the loop's delay beyond the points (e.g. the
    # implementation delay), exact as e^(-jw delay): no state, so no bound in samples.
    delay = args.dead_time + (args.computation_delay or 0.0)
    if args.k1 is None and args.z is None:
        if args.sample_time is not None:
            raise ParameterError(
                "--sample-time with --frd discretises the PI in series with the points: "
                "give --k1 and --z too, or drop --sample-time"
            )
        return lambda w: np.exp(-1j * np.asarray(w, dtype=float) * delay)
    if args.k1 is None or args.z is None:
        raise ParameterError("--k1 and --z go together (the PI in series with the points)")
    pi = PIController(args.k1, args.z)
    if args.sample_time is None:

        def continuous(w: Any) -> Any:
            jw = 1j * np.asarray(w)
            return pi.k1 * (jw + pi.z) / (pi.z * jw) * np.exp(-jw * delay)

        return continuous
    from motorloop.validate import check_sampling

    from .zoh import discrete_pi

    t = check_sampling(args.sample_time, 0.0, {"z": pi.z})
    (b0, b1), _ = discrete_pi(pi, t, method=_rule(args))

    def sampled(w: Any) -> Any:
        wt = np.asarray(w, dtype=float) * t
        z = np.exp(1j * wt)
        return (b0 * z + b1) / (z - 1.0) * np.exp(-1j * wt * delay / t)

    return sampled


def nominal_figures(plant: Any, controller: Any, specs: Any, semantics: Any) -> dict[str, Any]:
    """Return Ms, Mt and the disk margin of the nominal loop, for ``verify``'s payload.

    The loop has the plant's dead time, plus ``specs.delay_s`` in robust semantics (the
    loop the semantics measures margins on); exact delay, the continuous engine.
    """
    from motorloop.specs import Semantics

    from .disk import disk_margin
    from .sensitivity import sensitivity_peaks

    extra = specs.delay_s if Semantics(semantics) is Semantics.ROBUST else 0.0
    loop = RationalLoop.from_pi(controller, plant, extra_delay_s=extra)
    return {
        **sensitivity_peaks(loop).to_dict(),
        "disk_margin": disk_margin(loop).to_dict(),
        "figures_delay_s": loop.delay_s,
    }
