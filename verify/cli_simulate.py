"""``motorloop simulate``: the lab's PI loop on a first-order plant, step metrics out.

motorloop simulate (--k0 K --a A (--k1 K1 --z Z | --kp KP --ki KI [--kd KD --tf TF
                    --setpoint-weight-p B --setpoint-weight-d C]) | --model FILE --design FILE)
    [--dead-time TAU] [--saturation V]
    [--duration S] [--reference R] [--sample-time TS] [-o FILE] [--json]

``--bench`` runs the same loop on the embedded lab bench instead (the full motor with
its inductance, +/-5 V saturation, dead zone, Coulomb friction and a noisy quantised
tachometer, from ``motorloop.plant.dynamics``); ``--k0`` and ``--a`` are then refused.

``stable`` in the output is the margin engine's exact closed-loop stability of the linear
continuous-time loop with every delay in it (for ``--bench``, the full second-order
motor model), never a guess from the record; ``settles`` says whether the simulated
record ends settled (inside the settling band of the reference, and converging) within
``--duration``, ``converging`` only that its error is bounded and not growing.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

from motorloop.discretisation import AntiWindup, Discretisation
from motorloop.errors import EXIT_OK
from motorloop.flags import deprecated_alias, enum_choice
from motorloop.validate import DELAY_S, SAMPLE_TIME_S, Bound

__all__ = ["configure", "run", "BOUNDS"]

#: The range of every numeric flag (the plant and PI flags use their types' own BOUNDS).
BOUNDS = {
    "saturation": Bound(0.0, 1e6, unit="V", low_open=True),
    "duration": Bound(0.0, 1e6, unit="s", low_open=True),
    "reference": Bound(-1e6, 1e6, unit="rad/s"),
    "sample-time": SAMPLE_TIME_S,
    "seed": Bound(0, 2**32 - 1, integer=True),
}


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the plant, controller and run options."""
    from motorloop.flags import add_controller_flags
    from motorloop.model import FirstOrderPlant

    for name, text, bound in (
        ("k0", "plant gain (rad/s)/V", FirstOrderPlant.BOUNDS["k0"]),
        ("a", "plant pole rad/s", FirstOrderPlant.BOUNDS["a"]),
    ):
        parser.add_argument(f"--{name}", type=bound.arg(), help=text)
    add_controller_flags(parser)
    from .loop_files import add_loop_file_flags

    add_loop_file_flags(parser)
    parser.add_argument(
        "--bench", action="store_true", help="simulate the embedded nonlinear lab bench"
    )
    parser.add_argument(
        "--seed", type=BOUNDS["seed"].arg(), default=0, help="noise seed for --bench"
    )
    parser.add_argument(
        "--dead-time", type=DELAY_S.arg(), default=0.0, help="loop dead time in s (default 0)"
    )
    deprecated_alias(parser, "--delay", "--dead-time", dest="dead_time", type=DELAY_S.arg())
    parser.add_argument(
        "--saturation",
        type=BOUNDS["saturation"].arg(),
        default=math.inf,
        metavar="V",
        help="actuator limit in V (default none; the lab uses 5)",
    )
    parser.add_argument(
        "--duration", type=BOUNDS["duration"].arg(), default=1.0, help="run length in s (default 1)"
    )
    parser.add_argument(
        "--reference", type=BOUNDS["reference"].arg(), default=1.0, help="step size in rad/s"
    )
    parser.add_argument(
        "--sample-time",
        type=BOUNDS["sample-time"].arg(),
        default=1e-3,
        metavar="TS",
        help="sample period in s (default 1e-3)",
    )
    parser.add_argument(
        "--discretisation",
        default=Discretisation.TUSTIN,
        help="the discrete PI's integrator rule (continuous: Tustin, oversampled)",
        **enum_choice(Discretisation),
    )
    deprecated_alias(
        parser,
        "--discretization",
        "--discretisation",
        dest="discretisation",
        type=enum_choice(Discretisation)["type"],
    )
    parser.add_argument(
        "--anti-windup",
        default=AntiWindup.CLAMP,
        help="what the integrator does while the output saturates",
        **enum_choice(AntiWindup, aliases=("clamping", "back-calculation")),
    )
    parser.add_argument(
        "--sensor-delay", type=DELAY_S.arg(), default=0.0, help="measurement delay in s (default 0)"
    )
    parser.add_argument(
        "-o", "--output", metavar="FILE", help="write time_s,reference,output,control_v (CSV)"
    )
    deprecated_alias(parser, "--csv", "--output", dest="output")


def run(args: argparse.Namespace) -> int:
    """Simulate and print the step metrics."""
    from motorloop.cli import emit
    from motorloop.controller import PIController
    from motorloop.errors import ParameterError
    from motorloop.fileio import check_output_file, write_text_atomic
    from motorloop.flags import controller_from_flags
    from motorloop.model import FirstOrderPlant

    from .loop_files import loop_from_files, wants_loop_files
    from .options import Reference, SimulationOptions
    from .simulation import simulate

    if args.bench and (args.k0 is not None or args.a is not None):
        raise ParameterError("--bench simulates the lab motor: drop --k0 and --a, or --bench")
    if args.output:
        check_output_file(args.output, flag="--output")
    options = SimulationOptions(
        duration_s=args.duration,
        sample_time_s=args.sample_time,
        delay_s=args.dead_time,
        sensor_delay_s=args.sensor_delay,
        saturation_v=args.saturation,
        discretisation=args.discretisation,
        anti_windup=args.anti_windup,
        seed=args.seed,
    )
    reference = Reference.step(args.reference)
    if wants_loop_files(args):
        if args.bench:
            raise ParameterError(
                "--bench simulates the lab motor: drop --bench, or --model/--design"
            )
        from .loop_engine import rational_loop, simulate_loop
        from .margin_engine import margins

        loop, _ = loop_from_files(args)
        exact = margins(rational_loop(loop, extra_delay_s=args.dead_time + args.sensor_delay))
        result = simulate_loop(loop, options, reference=reference)
    else:
        controller = controller_from_flags(args)
        if controller is None:
            raise ParameterError(
                "give the controller: the PI as --k1 --z, a PID as --kp --ki [--kd --tf], "
                "or --model and --design"
            )
        plant: Any
        if args.bench:
            from motorloop.plant.dynamics import LAB_MOTOR_SIM

            plant = LAB_MOTOR_SIM
        elif args.k0 is None or args.a is None:
            raise ParameterError("give the plant: --k0 and --a, --model and --design, or --bench")
        else:
            plant = FirstOrderPlant(args.k0, args.a)
        exact = _exact_margins(plant, controller, args.dead_time + args.sensor_delay)
        if isinstance(controller, PIController):
            result = simulate(plant, controller, options, reference=reference)
        elif args.bench:
            raise ParameterError(
                "--bench runs the lab's PI: give --k1 --z, or simulate the PID on a model "
                "(--k0 --a, or --model --design)"
            )
        else:
            from motorloop.loop import Loop

            from .loop_engine import simulate_loop

            result = simulate_loop(Loop(plant, controller), options, reference=reference)
    if args.output:
        write_text_atomic(args.output, result.to_csv())
    m = result.metrics
    settled = _settled(result, args.reference)
    end_s = float(result.time_s[-1])
    peak = "none (monotone)" if math.isnan(m.peak_time_s) else f"{m.peak_time_s:.4g} s"
    if not math.isnan(m.peak_time_s) and m.peak_time_s >= end_s:
        peak += " (the end of the record, not a peak inside it)"
    human = "\n".join(
        [
            f"overshoot      {m.overshoot_percent:.4g} %",
            f"peak time      {peak}",
            f"rise time      {m.rise_time_s:.4g} s (10-90 %)",
            f"settling time  {m.settling_time_s:.4g} s ({100 * m.settling_band:g} %)",
            f"steady error   {m.steady_state_error:.4g}",
            f"peak |u|       {m.u_peak:.4g} V, steady u {m.u_final:.4g} V, transient energy "
            f"int (u - u_final)^2 dt {m.u_transient_energy:.4g} V^2 s",
            f"closed loop    {'stable' if exact.stable else 'UNSTABLE'} (margin engine, "
            f"delay margin {exact.delay_margin_s:.4g} s); "
            + (
                f"the record settles within its {args.duration:g} s"
                if settled
                else f"the record has NOT settled by its end ({args.duration:g} s): the "
                "metrics describe a transient still under way; give a longer --duration"
            ),
        ]
    )
    payload = {
        **result.to_dict(),
        "stable": exact.stable,
        "settles": settled,
        "converging": result.stable,
        "delay_margin_s": exact.delay_margin_s,
    }
    emit(args, payload, human)
    return EXIT_OK


def _exact_margins(plant: Any, controller: Any, extra_delay_s: float) -> Any:
    """Margins of the linear loop: a FirstOrderPlant, or the bench's full motor model."""
    from motorloop.controller import PIController
    from motorloop.model import FirstOrderPlant

    from .margin_engine import margins
    from .rational import RationalLoop

    if isinstance(plant, FirstOrderPlant) and not isinstance(controller, PIController):
        from motorloop.loop import Loop

        from .loop_engine import rational_loop

        loop = rational_loop(Loop(plant, controller), extra_delay_s=extra_delay_s)
    elif isinstance(plant, FirstOrderPlant):
        loop = RationalLoop.from_pi(controller, plant, extra_delay_s=extra_delay_s)
    else:
        loop = RationalLoop.series(
            controller.coefficients(), plant.motor.full_coefficients(), delay_s=extra_delay_s
        )
    return margins(loop)


def _settled(result: Any, step_v: float) -> bool:
    """Whether the record ends inside the settling band around the reference, converging.

    ``result.stable`` (:func:`~motorloop.verify.simulation.settles`) says the error is
    bounded and not growing; a slow loop, or one whose delay has not acted yet, passes it
    far from the reference. Settled also asks |r - y| at the end within the band.
    """
    m = result.metrics
    band = m.settling_band * max(abs(step_v), 1e-12)
    return bool(result.stable) and bool(abs(m.steady_state_error) <= band)
