"""The ``design`` options for frequency-grid synthesis: sampled loop, measured points, Ms.

    motorloop design ... [--ms-max MS] [--disk-margin ALPHA] [--focus WMIN:WMAX]
                         [--sample-time T [--computation-delay S] [--discretisation R]]
                         [--frd FILE... [--freq-unit U] [--amplitude V] [--hf-from W]]

Any of these selects :mod:`motorloop.optimize.loop_design` instead of the closed-form
problem; a model file with ``ci95`` designs over the box's nominal plant and corners.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

from motorloop.errors import EXIT_OK, DataError
from motorloop.validate import DELAY_S, MAX_DELAY_SAMPLES, SAMPLE_TIME_S, Bound

__all__ = [
    "BOUNDS",
    "configure_group",
    "check_flags",
    "wants_frequency_design",
    "run_frequency_design",
]


#: The range of every numeric flag of the group (the sample time is also bounded against
#: the plant, :func:`motorloop.validate.check_sampling`).
BOUNDS = {
    "ms-max": Bound(1.0, 100.0, low_open=True),
    "disk-margin": Bound(0.0, 2.0, low_open=True),
    "sample-time": SAMPLE_TIME_S,
    "computation-delay": DELAY_S,
    "amplitude": Bound(0.0, 1e4, unit="V", low_open=True),
    "hf-from": Bound(1e-9, 1e9, unit="rad/s"),
}


def configure_group(parser: argparse.ArgumentParser) -> None:
    """Add the frequency-design options."""
    g = parser.add_argument_group("frequency-grid synthesis")
    for flag, metavar, text in (
        ("ms-max", "MS", "Ms = max |1/(1+L)| <= MS, in (1, 100]"),
        ("disk-margin", "ALPHA", "balanced disk margin >= ALPHA, in (0, 2]"),
        ("sample-time", "T", "design the sampled loop at T s (also 1e-8 <= T a <= 10)"),
        (
            "computation-delay",
            "S",
            f"controller delay in s (default 0); the loop's delay is at most "
            f"{MAX_DELAY_SAMPLES} samples",
        ),
    ):
        g.add_argument(f"--{flag}", type=BOUNDS[flag].arg(), metavar=metavar, help=text)
    from motorloop.flags import discretisation_choice

    g.add_argument("--discretisation", **{**discretisation_choice(), "default": None})
    g.add_argument("--frd", nargs="+", metavar="FILE", help="design on measured points alone")
    g.add_argument("--freq-unit", help="unit of table frequencies: Hz or rad/s")
    for flag, metavar, text in (
        ("amplitude", "V", "input amplitude in V, if not logged"),
        ("hf-from", "W", "HF barrier start in rad/s"),
    ):
        g.add_argument(f"--{flag}", type=BOUNDS[flag].arg(), metavar=metavar, help=text)
    g.add_argument(
        "--focus", metavar="WMIN:WMAX", help="enforce Ms and the disk margin only in this band"
    )


def check_flags(args: argparse.Namespace) -> None:
    """Refuse a flag that qualifies ``--sample-time`` or ``--frd`` given without it."""
    from motorloop.flags import refuse_without

    sampled = ("--computation-delay", "--discretisation")
    refuse_without(args, "--sample-time", sampled, what="the sampled loop")
    refuse_without(args, "--frd", ("--freq-unit", "--amplitude", "--hf-from"), what="--frd")


def wants_frequency_design(args: argparse.Namespace) -> bool:
    """Whether the options ask for the frequency-grid synthesis."""
    chosen = (args.ms_max, args.disk_margin, args.sample_time, args.frd, args.focus)
    return any(x is not None for x in chosen)


def run_frequency_design(args: argparse.Namespace, specs: Any, question: Any) -> int:
    """Design, print and write ``-o``; return the exit status.

    The continuous design is asked ``question`` (the shared design question: its
    implementation delay is in the loop, and the design file states it, so that ``verify``
    checks the same loop); the sampled and measured loops carry their own.
    """
    from dataclasses import replace

    from motorloop.cli import emit

    if args.objective != "ki" or args.plants:
        raise DataError(
            "the frequency-grid synthesis maximises k1 for one plant (or its ci95 box): "
            "drop --objective/--plants, or drop --ms-max/--disk-margin/--sample-time/--frd"
        )
    specs = replace(specs, ms_max=args.ms_max, disk_margin_min=args.disk_margin)
    continuous = args.sample_time is None and args.frd is None
    impl = question.implementation if continuous else None
    design, plant = _design(args, specs, impl)
    summary = design.summary()
    if impl is not None:
        summary = {**summary, "question": question.describe()}
    if args.output:
        from motorloop.serialize import write_json

        document = design.to_document(plant)
        if impl is not None:
            document["implementation_delay"] = impl.to_dict()
        write_json(args.output, document)
    emit(args, summary, _human(summary))
    return EXIT_OK


def _design(args: argparse.Namespace, specs: Any, impl: Any = None) -> tuple[Any, Any]:
    from motorloop.optimize import loop_design
    from motorloop.verify.focus import parse_focus

    focus = parse_focus(args.focus)
    if args.frd:
        if args.model is not None or args.k0 is not None or args.sample_time is not None:
            raise DataError("--frd designs on the points alone: drop --plant/--k0/--sample-time")
        if focus is not None:
            raise DataError("--focus does not apply to --frd: the band is the measured one")
        from motorloop.verify.margin_report import read_measured

        data = read_measured(args.frd, unit=args.freq_unit, amplitude_v=args.amplitude)
        return loop_design.design_measured(data, specs, hf_from_rad_s=args.hf_from), None
    plant, box = _plant(args)
    if args.sample_time is not None:
        from motorloop.discretisation import Discretisation
        from motorloop.specs import Semantics
        from motorloop.validate import check_sampling

        delay = args.computation_delay or 0.0
        # The widest loop the design evaluates: the box's slowest-sampled corner and,
        # in robust semantics, the tolerated delay on top (bounded before the design).
        tolerated = specs.delay_s if specs.semantics is Semantics.ROBUST else 0.0
        flags = "--dead-time + --computation-delay" + (" + --tolerated-delay" if tolerated else "")
        for p in _corners(plant, box):
            total = p.delay_s + delay + tolerated
            check_sampling(args.sample_time, total, {"a": p.a}, delay_flags=flags)
        design = loop_design.design_sampled(
            plant,
            specs,
            args.sample_time,
            computation_delay_s=delay,
            method=args.discretisation or Discretisation.TUSTIN,
            box=box,
            focus_rad_s=focus,
        )
        return design, plant
    if impl is not None:  # the continuous PI runs sampled: its hold and computation in the loop
        from dataclasses import replace

        plant = impl.in_loop(plant)
        box = None if box is None else replace(box, nominal=impl.in_loop(box.nominal))
    return loop_design.design_continuous(plant, specs, box=box, focus_rad_s=focus), plant


def _plant(args: argparse.Namespace) -> tuple[Any, Any]:
    from motorloop.model import FirstOrderPlant

    if args.model is not None:
        from motorloop.identify.loadmodel import load_model
        from motorloop.optimize.box import PlantBox
        from motorloop.optimize.plants import read_model_file

        model = load_model(args.model)  # the one rule: the plant design would take
        if not isinstance(model.plant, FirstOrderPlant):
            raise DataError(
                f"{args.model}: the model is {model.source}, and --ms-max, --disk-margin and "
                "--sample-time design on a first-order plant only: drop them to design on "
                "this model (GM, PM, HF, delay), or give a first-order model file"
            )
        plant, ci95 = read_model_file(args.model)
        box = None if ci95 is None else PlantBox(plant, tuple(ci95["k0"]), tuple(ci95["a"]))
        return plant, box
    if args.k0 is None or args.a is None:
        raise DataError("give one plant: --model FILE or --k0 K --a A (or --frd FILES)")
    return FirstOrderPlant(args.k0, args.a, args.dead_time), None


def _corners(plant: Any, box: Any) -> list[Any]:
    from motorloop.optimize.loop_design import box_plants

    return list(box_plants(plant, box))


def _fmt(value: Any, unit: str, digits: str = ".4g") -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a" if value is None or math.isnan(value) else f"inf {unit}"
    return f"{value:{digits}} {unit}"


def _human(s: dict[str, Any]) -> str:
    lines = [
        f"PI design on the {s['design_kind']} loop ({s['semantics']} semantics): {s['status']}",
        f"  k1 = {s['k1']:.6g} V/rad   z = {s['z']:.6g} rad/s",
        f"  crossover {_fmt(s['crossover_rad_s'], 'rad/s')}, PM "
        f"{_fmt(s['phase_margin_deg'], 'deg')}, GM {_fmt(s['gain_margin_db'], 'dB')}, "
        f"delay margin {_fmt(s['delay_margin_s'], 's')}, HF {_fmt(s['hf_gain_db'], 'dB')}",
        f"  Ms {_fmt(s['sensitivity_peak'], '')}, disk margin "
        f"{_fmt(s['disk_margin']['alpha'], '')}",
        f"  binding: {', '.join(s['binding']) or 'none'}",
    ]
    other = s.get("model_based")
    if other:
        c = other["controller"]
        lines.append(
            f"  model-based design k1 = {c['k1']:.6g}, z = {c['z']:.6g} on this loop: PM "
            f"{_fmt(other['phase_margin_deg'], 'deg')}, Ms {_fmt(other['sensitivity_peak'], '')}"
            f", delay margin {_fmt(other['delay_margin_s'], 's')}"
        )
    return "\n".join(lines)
