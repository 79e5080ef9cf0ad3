"""``motorloop plan``: frequencies and periods for the frequency-response experiment.

::

    motorloop plan (--a RAD_S | --model model.json) [--count 6] [--periods 5]
                   [--freq-unit Hz|rad/s] [-o table.csv] --json

prints the plan and the guide's Table 1 with the frequencies filled in; ``-o`` writes
the table as a CSV template that ``motorloop identify freq`` reads once filled in.
"""

from __future__ import annotations

import argparse

from motorloop.cli import emit
from motorloop.errors import EXIT_OK
from motorloop.flags import deprecated_alias

__all__ = ["configure", "run"]


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the plan's arguments."""
    from motorloop.model import FirstOrderPlant
    from motorloop.validate import Bound

    prior = parser.add_mutually_exclusive_group(required=True)
    prior.add_argument(
        "--a",
        type=FirstOrderPlant.BOUNDS["a"].arg(),
        metavar="RAD_S",
        help="prior estimate of the pole a, rad/s",
    )
    prior.add_argument(
        "--model", metavar="FILE", help="take a from a model file (e.g. from identify step)"
    )
    parser.add_argument(
        "--count",
        type=Bound(2, 50, integer=True).arg(),
        default=6,
        help="number of frequencies (default 6, as in Table 1)",
    )
    parser.add_argument(
        "--periods",
        type=Bound(1, 1000, integer=True).arg(),
        default=5,
        help="periods to measure at each frequency (default 5)",
    )
    parser.add_argument(
        "--freq-unit",
        default="Hz",
        metavar="UNIT",
        help="unit for Table 1: Hz (the guide's) or rad/s",
    )
    parser.add_argument(
        "-o", "--output", metavar="CSV", help="write Table 1 as a CSV template to fill in"
    )
    deprecated_alias(parser, "--out", "--output", dest="output")


def run(args: argparse.Namespace) -> int:
    """Print the plan and the empty Table 1."""
    from motorloop.fileio import check_output_file, write_text_atomic
    from motorloop.identify.freqdata import FreqUnit
    from motorloop.identify.plan import plan_experiment, table_one, table_one_csv

    if args.output:
        check_output_file(args.output)
    unit = FreqUnit.parse(args.freq_unit) or FreqUnit.HZ  # the default is Hz
    a, which = args.a, ""
    if args.model:
        from motorloop.identify.loadmodel import load_model
        from motorloop.model import FirstOrderPlant, lab_pole_rad_s

        loaded = load_model(args.model)  # the one rule every --model reads by
        a = lab_pole_rad_s(loaded.plant)
        if not isinstance(loaded.plant, FirstOrderPlant):
            which = f" (from {loaded.source}: its first-order reduction's pole)"
    plan = plan_experiment(a, count=args.count, measure_periods=args.periods)
    lines = [
        f"frequency-response plan for a = {plan.a_prior_rad_s:g} rad/s{which} "
        "(range [a/10, 5a], guide 3.4)",
        "",
    ]
    lines += [
        f"  {w:9.4g} rad/s = {f:8.4g} Hz: wait {s} period(s), measure {m}, {d:6.2f} s"
        for w, f, s, m, d in zip(
            plan.frequency_rad_s,
            plan.frequency_hz,
            plan.settle_periods,
            plan.measure_periods,
            plan.duration_s,
            strict=True,
        )
    ]
    lines += [
        f"  total {plan.total_s:.1f} s; sample at >= {plan.sample_rate_hz:.0f} Hz",
        "",
        table_one(plan, unit=unit),
    ]
    payload = plan.to_dict()
    if args.output:
        write_text_atomic(args.output, table_one_csv(plan, unit=unit))
        payload["table_file"] = args.output
        lines.append(
            f"\nwrote {args.output} (fill in output_amplitude, then: "
            f"motorloop identify freq {args.output} --amplitude V)"
        )
    emit(args, payload, "\n".join(lines))
    return EXIT_OK
