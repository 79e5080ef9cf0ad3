"""``motorloop margins``: gain, phase and delay margins of a loop, from the verifier.

motorloop margins (--num "25" --den "1 10 10 10" | --k0 K --a A --k1 K1 --z Z
                   | --k0 K --a A --kp KP --ki KI [--kd KD --tf TF]
                   | --model FILE --design FILE | --frd FILE... [--k1 K1 --z Z])
                  [--dead-time TAU] [--sample-time T [--computation-delay S]
                  [--discretisation tustin|backward_euler|zoh]] [--focus WMIN:WMAX]
                  [--skew SIGMA] [--json]

With ``--sample-time``, ``--num/--den`` are coefficients in z (MATLAB's ``tf(num, den,
T)``), and ``--k0 --a --k1 --z`` is the exact sampled lab loop (ZOH plant, the delays
exact, the device's discrete PI); ``--frd`` reads measured plant points (a table or
raw sine logs) and puts the PI in series, with ``--delay`` (e.g. the implementation
delay) in the loop beside the points.
"""

from __future__ import annotations

import argparse
import math
from typing import TYPE_CHECKING, Any

from motorloop.errors import EXIT_OK, ParameterError
from motorloop.validate import DELAY_S, MAX_DELAY_SAMPLES, SAMPLE_TIME_S, Bound

if TYPE_CHECKING:
    from .rational import RationalLoop

__all__ = ["configure", "run", "loop_from_args", "check_flags", "BOUNDS"]

#: The range of every numeric flag (the plant and PI flags use their types' own BOUNDS;
#: the sample time is also bounded against the loop, ``verify.zoh.check_sampling``).
BOUNDS = {
    "sample-time": SAMPLE_TIME_S,
    "computation-delay": DELAY_S,
    "amplitude": Bound(0.0, 1e4, unit="V", low_open=True),
    "point-error": Bound(0.0, 1.0),
    "skew": Bound(-100.0, 100.0),
}


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the loop options: coefficients, or the lab plant and PI."""
    parser.add_argument("--num", help='numerator coefficients, highest power first: "25"')
    parser.add_argument("--den", help='denominator coefficients: "1 10 10 10"')
    from .loop_files import add_loop_file_flags

    add_loop_file_flags(parser)
    from motorloop.flags import add_controller_flags, deprecated_alias, discretisation_choice
    from motorloop.model import FirstOrderPlant

    for name, text, bound in (
        ("k0", "plant gain (rad/s)/V", FirstOrderPlant.BOUNDS["k0"]),
        ("a", "plant pole rad/s", FirstOrderPlant.BOUNDS["a"]),
    ):
        parser.add_argument(f"--{name}", type=bound.arg(), help=text)
    add_controller_flags(parser, weights=False)  # the loop does not depend on the weights
    parser.add_argument(
        "--dead-time",
        type=DELAY_S.arg(),
        default=0.0,
        metavar="TAU",
        help="dead time in the loop in s (default 0)",
    )
    deprecated_alias(parser, "--delay", "--dead-time", dest="dead_time", type=DELAY_S.arg())
    sampled = parser.add_argument_group("sampled loop")
    for flag, metavar, text in (
        (
            "sample-time",
            "T",
            "sample time in s; with --k0 --a --k1 --z also 1e-8 <= T a, T z <= 10",
        ),
        (
            "computation-delay",
            "S",
            "controller computation delay in s, any fraction of T (lab loop only; default "
            f"0); with --dead-time at most {MAX_DELAY_SAMPLES} samples",
        ),
    ):
        sampled.add_argument(f"--{flag}", type=BOUNDS[flag].arg(), metavar=metavar, help=text)
    sampled.add_argument("--discretisation", **{**discretisation_choice(), "default": None})
    measured = parser.add_argument_group("measured frequency response")
    measured.add_argument("--frd", nargs="+", metavar="FILE", help="plant points: table or logs")
    measured.add_argument("--freq-unit", help="unit of table frequencies: Hz or rad/s")
    for flag, metavar, text in (
        ("amplitude", "V", "input amplitude in V, if not logged"),
        (
            "point-error",
            "EPS",
            "relative error of each table point, in [0, 1] (default 0; logs use 1 - fit%%/100)",
        ),
    ):
        measured.add_argument(f"--{flag}", type=BOUNDS[flag].arg(), metavar=metavar, help=text)
    measured.add_argument(
        "--interpolation",
        choices=("bode", "spline"),  # motorloop.verify.frd.Interpolation (not imported here)
        help="bode: log|G| and phase linear in log w (default); spline: python-control's",
    )
    figures = parser.add_argument_group("figures")
    figures.add_argument("--focus", metavar="WMIN:WMAX", help="only crossovers in this band")
    figures.add_argument(
        "--skew",
        type=BOUNDS["skew"].arg(),
        default=0.0,
        help="disk margin skew in [-100, 100] (0 balanced, 1 S, -1 T)",
    )


#: The flags that only qualify ``--sample-time`` / ``--frd`` (refused without them).
SAMPLED_FLAGS = ("--computation-delay", "--discretisation")
MEASURED_FLAGS = ("--freq-unit", "--amplitude", "--point-error", "--interpolation")


def check_flags(args: argparse.Namespace) -> None:
    """Refuse a qualifying flag without the one it qualifies (it would be ignored)."""
    from motorloop.flags import refuse_without

    refuse_without(args, "--sample-time", SAMPLED_FLAGS, what="the sampled loop")
    refuse_without(args, "--frd", MEASURED_FLAGS, what="measured points")
    from motorloop.flags import PID_FLAGS

    from .loop_files import wants_loop_files

    pid = [f"--{n}" for n in PID_FLAGS if getattr(args, n, None) is not None]
    if pid and (args.frd or args.sample_time is not None):
        raise ParameterError(
            f"{pid[0]}: the PID's margins are the continuous loop's (--k0 --a --kp --ki ...) "
            "or the files' (--model --design); drop --frd/--sample-time"
        )
    if wants_loop_files(args) and args.frd is not None:
        raise ParameterError(
            "--frd is the measured plant, --model the modelled one: give --frd with "
            "--k1 --z (the design's controller), or drop --frd"
        )


def loop_from_args(args: argparse.Namespace) -> RationalLoop:
    """Return the RationalLoop the options describe."""
    from motorloop.controller import PIController
    from motorloop.model import FirstOrderPlant

    from .loop_files import loop_from_files, wants_loop_files
    from .margin_report import parse_coefficients
    from .rational import RationalLoop

    if wants_loop_files(args):
        from .loop_engine import rational_loop

        loop, _ = loop_from_files(args)
        return rational_loop(loop, extra_delay_s=args.dead_time)

    from motorloop.flags import controller_flags_given, controller_from_flags

    lab = [args.k0, args.a, *controller_flags_given(args)]
    if args.num is not None or args.den is not None:
        if args.num is None or args.den is None or any(x is not None for x in lab):
            raise ParameterError(
                "give both --num and --den, or --k0 --a and the controller, not a mix"
            )
        return RationalLoop(
            parse_coefficients("num", args.num), parse_coefficients("den", args.den), args.dead_time
        )
    controller = controller_from_flags(args)
    if args.k0 is None or args.a is None or controller is None:
        raise ParameterError(
            "give --num and --den, or all of --k0 --a and the controller: the PI's --k1 --z "
            "or a PID's --kp --ki [--kd --tf]"
        )
    plant = FirstOrderPlant(args.k0, args.a)
    if isinstance(controller, PIController):
        return RationalLoop.from_pi(controller, plant, extra_delay_s=args.dead_time)
    from motorloop.loop import Loop

    from .loop_engine import rational_loop

    return rational_loop(Loop(plant, controller), extra_delay_s=args.dead_time)


def run(args: argparse.Namespace) -> int:
    """Print the margins, the sensitivity peaks and the disk margin."""
    from motorloop.cli import emit

    from .focus import parse_focus
    from .margin_report import measured_report, rational_report, sampled_report

    check_flags(args)
    band = parse_focus(args.focus)
    if args.frd:
        payload, result = measured_report(args, band)
    elif args.sample_time is not None:
        payload, result = sampled_report(args, band)
    else:
        payload, result = rational_report(loop_from_args(args), band, args.skew)
    lines = _human(result) + _figure_lines(payload)
    emit(args, payload, "\n".join(lines))
    return EXIT_OK


def _figure_lines(payload: dict) -> list[str]:
    disk = payload["disk_margin"]
    lines = [
        f"Ms            {payload['sensitivity_peak']:.5g} at "
        f"{payload['sensitivity_peak_rad_s']:.5g} rad/s (stability margin "
        f"{payload['stability_margin']:.4g}); Mt {payload['complementary_sensitivity_peak']:.5g}",
    ]
    if disk is not None:
        lines.append(
            f"disk margin   alpha {disk['alpha']:.4g}: gain x[{disk['gain_low']:.4g}, "
            f"{disk['gain_high']:.4g}] ({disk['gain_margin_db']:.4g} dB), "
            f"phase +-{disk['phase_margin_deg']:.4g} deg"
        )
    if "uncertainty" in payload:
        u = payload["uncertainty"]
        lines.append(
            f"uncertainty   GM +-{u['gain_margin_db']:.3g} dB, PM +-{u['phase_margin_deg']:.3g} "
            f"deg, DM +-{u['delay_margin_s']:.3g} s, Ms +-{u['sensitivity_peak']:.3g}"
        )
    return lines


def _human(result: Any) -> list[str]:
    from .margin_engine import LISTED_CROSSOVERS

    if math.isinf(result.gain_margin):
        gm = "inf (no phase crossover)"
    else:
        gm = (
            f"{result.gain_margin_db:.4g} dB ({result.gain_margin:.4g}) "
            f"at {result.phase_crossover_rad_s:.5g} rad/s"
        )
    if math.isinf(result.phase_margin_deg):
        pm = "inf (no gain crossover)"
    else:
        pm = f"{result.phase_margin_deg:.4f} deg at {result.gain_crossover_rad_s:.5g} rad/s"
    lines = [
        f"gain margin   {gm}",
        f"phase margin  {pm}",
        f"delay margin  {result.delay_margin_s:.5g} s",
    ]
    stable = getattr(result, "stable", getattr(result, "bode_stable", None))
    lines.append(f"closed loop   {'stable' if stable else 'UNSTABLE'}")
    lines += [
        f"  crossover {c.frequency_rad_s:.5g} rad/s: PM {c.phase_margin_deg:.4f} deg, "
        f"DM {c.delay_margin_s:.5g} s"
        for c in result.gain_crossovers[:LISTED_CROSSOVERS]
    ]
    left = len(result.gain_crossovers) - LISTED_CROSSOVERS
    if left > 0:
        lines.append(f"  ... and {left} more gain crossovers (see --json)")
    return lines
