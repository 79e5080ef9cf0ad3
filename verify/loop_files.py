"""The loop of a model file and a design file: ``--model FILE --design FILE``.

``margins``, ``simulate`` (and ``verify``) read the plant from the model file by the one
rule (:mod:`motorloop.identify.loadmodel`: the recommended model, else the first-order
fit, or the full motor model of a parameter file) and the controller from the design
file, whatever their kinds; the implementation delay is the design file's, else the
model file's.
"""

from __future__ import annotations

import argparse

from motorloop.errors import ParameterError
from motorloop.loop import Loop

__all__ = ["add_loop_file_flags", "loop_from_files", "wants_loop_files"]


def add_loop_file_flags(parser: argparse.ArgumentParser) -> None:
    """Add ``--model FILE`` and ``--design FILE``."""
    files = parser.add_argument_group("the loop from files (instead of the numbers)")
    files.add_argument(
        "--model",
        metavar="FILE",
        help="model file (identify -o, any plant kind) or motor parameters (R, L, Ke, Kn, J, b)",
    )
    files.add_argument("--design", metavar="FILE", help="design file from `motorloop design`")


def wants_loop_files(args: argparse.Namespace) -> bool:
    """Whether a file gives the plant (``--model``) or the controller (``--design``)."""
    return getattr(args, "model", None) is not None or getattr(args, "design", None) is not None


def loop_from_files(args: argparse.Namespace) -> tuple[Loop, str]:
    """Return the loop and, in words, which plant it is.

    The plant is the model file's (``--model``) or the lab plant ``--k0 --a``; the
    controller the design file's (``--design``) or the gain flags' (the PI's ``--k1 --z``,
    a PID's ``--kp --ki ...``). One source each: a flag that a file already gives is
    refused, naming it.
    """
    from motorloop.flags import controller_flags_given, controller_from_flags
    from motorloop.loopdelay import read_implementation_delay

    gains = controller_flags_given(args)
    numbers = [f"--{n}" for n in ("num", "den") if getattr(args, n, None) is not None]
    lab = [f"--{n}" for n in ("k0", "a") if getattr(args, n, None) is not None]
    if numbers:
        raise ParameterError(
            f"--model/--design give the loop, not its coefficients: drop {numbers[0]}"
        )
    if args.model is not None and lab:
        raise ParameterError(f"--model gives the plant: drop {', '.join(lab)}")
    if args.design is not None and gains:
        raise ParameterError(f"--design gives the controller: drop {', '.join(gains)}")
    if args.model is not None:
        from motorloop.identify.loadmodel import load_model

        model = load_model(args.model)
        plant, impl, source = model.plant, model.implementation, model.source
    elif len(lab) == 2:
        from motorloop.model import FirstOrderPlant

        plant, impl, source = FirstOrderPlant(args.k0, args.a), None, "--k0 --a"
    else:
        raise ParameterError("give the plant: --model FILE, or --k0 and --a")
    if args.design is not None:
        from motorloop.serialize import load_controller

        controller = load_controller(args.design)
        impl = read_implementation_delay(args.design) or impl
    else:
        controller = controller_from_flags(args)
        if controller is None:
            raise ParameterError(
                "give the controller: --design FILE, the PI's --k1 --z, "
                "or a PID's --kp --ki [--kd --tf]"
            )
    return Loop(plant, controller, impl), source
