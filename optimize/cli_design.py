"""``motorloop design``: synthesise the lab's PI controller from the command line.

One plant (``--model model.json`` or ``--k0 K --a A [--dead-time s]``) prints one JSON
object with ``--json``; a CSV of plants (``--plants plants.csv``) designs them all with
one reused solver. Infeasible specs exit 2 with the conflict named.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from motorloop.cli import emit
from motorloop.errors import EXIT_OK, DataError
from motorloop.serialize import write_json

__all__ = [
    "configure",
    "run",
    "add_specs_options",
    "specs_from_args",
    "SPEC_FLAGS",
    "design_question_of",
    "FREQUENCY_GRID_SPECS",
]


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the ``design`` arguments (numeric flags parse through their fields' BOUNDS)."""
    from motorloop.model import FirstOrderPlant

    plant = FirstOrderPlant.BOUNDS
    source = parser.add_argument_group("plant (one of)")
    source.add_argument(
        "--model",
        metavar="FILE",
        help="model file (identify -o, may hold ci95) or motor parameters (R, L, Ke, Kn, J, b)",
    )
    from motorloop.flags import deprecated_alias

    deprecated_alias(source, "--plant", "--model", dest="model")
    source.add_argument("--plants", metavar="CSV", help="CSV with columns k0,a[,delay_s]")
    source.add_argument("--k0", type=plant["k0"].arg(), help="static gain k0 in (rad/s)/V")
    source.add_argument("--a", type=plant["a"].arg(), help="plant pole a in rad/s")
    source.add_argument(
        "--dead-time", type=plant["delay_s"].arg(), default=0.0, help="plant dead time in s"
    )
    source.add_argument(
        "--implementation-delay",
        type=plant["delay_s"].arg(),
        metavar="S",
        help="the sampled PI's own delay in s, carried in the loop besides the plant's dead "
        "time: T/2 (ZOH) + T (one sample of computation) = 1.5 T; 0 for a continuous PI "
        "(default: the model file's implementation_delay, else 0.0015: T = 1 ms)",
    )
    add_specs_options(parser)
    parser.add_argument(
        "--controller",
        choices=("pi", "pid"),
        default="pi",
        help="pi: the lab's PI (default); pid: kp, ki, kd and the derivative filter tf, "
        "started from the PI optimum and never worse than it",
    )
    parser.add_argument("-o", "--output", metavar="FILE", help="write the design file here")
    from motorloop.optimize.cli_design_frequency import configure_group

    configure_group(parser)


#: Specs field -> (flag, help): the shared spec group, one flag per field, its default the
#: field's. The fields Ms and disk margin belong to the frequency-grid group
#: (:mod:`motorloop.optimize.cli_design_frequency`), which selects that synthesis.
SPEC_FLAGS: dict[str, tuple[str, str]] = {
    "gm_db": ("--gm", "gain margin >= GM dB"),
    "pm_deg": ("--pm", "phase margin >= PM deg"),
    "hf_gain_db": ("--hf-db", "|L| <= HF dB beyond ..."),
    "hf_factor": ("--hf-factor", "... w >= HF_FACTOR a"),
    "delay_s": ("--tolerated-delay", "loop delay in s that must not destabilise (guide 4.6)"),
    "semantics": ("--semantics", "where the margins are measured"),
}
FREQUENCY_GRID_SPECS = ("ms_max", "disk_margin_min")


def add_specs_options(parser: argparse.ArgumentParser) -> None:
    """Add the specs (built from the ``Specs`` fields) and objective flags.

    Shared by ``design`` and ``fleet``. ``--delay``, the old spelling of
    ``--tolerated-delay``, still works with a deprecation line.
    """
    from dataclasses import fields

    from motorloop.flags import deprecated_alias, enum_choice
    from motorloop.optimize.encode import Objective
    from motorloop.specs import Semantics, Specs
    from motorloop.validate import SI_POSITIVE, Bound

    specs = parser.add_argument_group("specs (guide question 4.1 defaults)")
    for field in fields(Specs):
        if field.name in FREQUENCY_GRID_SPECS:
            continue
        flag, text = SPEC_FLAGS[field.name]
        kind = (
            enum_choice(Semantics)
            if field.name == "semantics"
            else {"type": Specs.BOUNDS[field.name].arg(), "metavar": flag[2:].upper()}
        )
        specs.add_argument(flag, dest=field.name, default=field.default, help=text, **kind)
    deprecated_alias(
        specs, "--delay", "--tolerated-delay", dest="delay_s", type=Specs.BOUNDS["delay_s"].arg()
    )
    opt = parser.add_argument_group("objective")
    opt.add_argument("--objective", default=Objective.KI, **enum_choice(Objective))
    opt.add_argument(
        "--z-min", type=SI_POSITIVE.arg(), help="lower bound on z in rad/s (crossover)"
    )
    opt.add_argument(
        "--target-crossover", type=SI_POSITIVE.arg(), help="crossover in rad/s (energy)"
    )
    from motorloop.defaults import DESIGN_SAFETY

    opt.add_argument(
        "--safety",
        type=Bound(0.0, 1.0, high_open=True).arg(),
        default=DESIGN_SAFETY,
        help=f"relative slack on every spec, in [0, 1) (default {DESIGN_SAFETY:g})",
    )


def specs_from_args(args: argparse.Namespace) -> tuple[Any, dict[str, Any]]:
    """Return (Specs, design options) from the flags of :func:`add_specs_options`."""
    from motorloop.specs import Specs

    specs = Specs(**{name: getattr(args, name) for name in SPEC_FLAGS})
    options = {
        "objective": args.objective,
        "safety": args.safety,
        "z_min_rad_s": args.z_min,
        "target_crossover_rad_s": args.target_crossover,
    }
    return specs, options


def run(args: argparse.Namespace) -> int:
    """Design and print; write ``-o`` atomically."""
    from motorloop.fileio import check_output_file
    from motorloop.optimize.cli_design_frequency import (
        check_flags,
        run_frequency_design,
        wants_frequency_design,
    )

    check_flags(args)
    if args.output:
        check_output_file(args.output)
    specs, options = specs_from_args(args)
    if args.controller == "pid":
        from motorloop.optimize.cli_design_pid import run_pid_design

        return run_pid_design(args, specs, options, design_question_of(args))
    if args.implementation_delay is not None and (args.sample_time is not None or args.frd):
        raise DataError(
            "--implementation-delay is for the continuous design; with --sample-time the "
            "sampled loop carries its own hold and --computation-delay, and --frd's points "
            "are the measured loop"
        )
    if wants_frequency_design(args):
        return run_frequency_design(args, specs, design_question_of(args))
    question = design_question_of(args)
    if args.plants:
        return _run_batch(args, specs, options, question)
    design = _design_one(args, specs, options, question)
    if args.output:
        write_json(args.output, design.to_document(implementation_delay=question.implementation))
    summary = {**design.summary(), "question": question.describe()}
    emit(args, summary, _human(summary))
    return EXIT_OK


def design_question_of(args: argparse.Namespace) -> Any:
    """Return the :class:`~motorloop.defaults.DesignQuestion` the flags ask.

    The implementation delay is ``--implementation-delay``, else the model file's, else
    the default (docs/conventions.md, "The design question"); the safety is ``--safety``.
    """
    from motorloop.defaults import design_question
    from motorloop.loopdelay import ImplementationDelay, read_implementation_delay

    flag = args.implementation_delay
    impl = None if flag is None else ImplementationDelay.of_total(flag)
    if impl is None and args.model is not None:
        impl = read_implementation_delay(args.model)
    return design_question(implementation=impl, safety=args.safety)


def _design_one(
    args: argparse.Namespace, specs: Any, options: dict[str, Any], question: Any
) -> Any:
    """Return the design of the one plant the flags give, on the question's loop."""
    from motorloop.model import FirstOrderPlant
    from motorloop.optimize.design import design_pi

    given = [args.model is not None, args.k0 is not None or args.a is not None]
    if sum(given) != 1:
        raise DataError("give exactly one plant: --model FILE, --plants CSV, or --k0 K --a A")
    impl = question.implementation
    if args.model is not None:
        from motorloop.optimize.plants import design_from_model_file

        return design_from_model_file(args.model, specs, implementation=impl, **options)
    if args.k0 is None or args.a is None:
        raise DataError("--k0 and --a go together (the plant is k0 a/(s + a))")
    plant = impl.in_loop(FirstOrderPlant(args.k0, args.a, args.dead_time))
    return design_pi(plant, specs, **options)


def _run_batch(args: argparse.Namespace, specs: Any, options: dict[str, Any], question: Any) -> int:
    from motorloop.optimize.batch import design_many, read_plants_csv

    plants = [question.implementation.in_loop(p) for p in read_plants_csv(args.plants)]
    batch = design_many(plants, specs, **options)
    rows = batch.rows()
    if args.output:
        if Path(args.output).suffix.lower() == ".csv":
            from motorloop.fileio import write_text_atomic

            write_text_atomic(Path(args.output), batch.to_csv())
        else:
            write_json(args.output, {"kind": "PIDesignBatch", "designs": rows})
    human = "\n".join(
        f"{r['k0']:.6g} {r['a']:.6g}: k1={r['k1']:.6g} z={r['z']:.6g} {r['status']}" for r in rows
    )
    human += f"\nquestion: {question.describe()}"
    emit(args, {"count": len(rows), "designs": rows, "question": question.describe()}, human)
    return EXIT_OK


def _human(s: dict[str, Any]) -> str:
    gm = "inf" if s["gain_margin_db"] is None else f"{s['gain_margin_db']:.3f} dB"
    return "\n".join(
        [
            f"PI design ({s['semantics']} semantics, objective {s['objective']}): {s['status']}",
            f"  k1 = {s['k1']:.6g} V/rad   z = {s['z']:.6g} rad/s   "
            f"(kp = {s['kp']:.6g}, ki = {s['ki']:.6g})",
            f"  crossover {s['crossover_rad_s']:.6g} rad/s, PM {s['phase_margin_deg']:.3f} deg, "
            f"GM {gm}, delay margin {s['delay_margin_s']:.6g} s, HF {s['hf_gain_db']:.3f} dB "
            f"(beyond {s['hf_barrier_rad_s']:.4g} rad/s)",
            *([f"  {s['lab_pole']}"] if "lab_pole" in s else []),
            f"  binding: {', '.join(s['binding']) or 'none'}",
            *_edge_warning(s),
            *([f"  model: {s['model_used']}"] if s.get("model_used") else []),
            f"  question: {s['question']}",
        ]
    )


def _edge_warning(s: dict[str, Any]) -> list[str]:
    """Say when a binding spec is met with equality: the design sits at its edge."""
    if not s["binding"] or s.get("safety", 0.0) > 0.0:
        return []
    edge = ", ".join(s["binding"])
    hint = (
        "a delay margin of exactly the tolerated delay is marginally stable with that delay"
        if "delay" in s["binding"]
        else "the loop has no slack on them"
    )
    warning = f"{edge} met with equality, at the spec's edge ({hint})"
    return [f"  warning: {warning}; --safety S keeps a margin"]
