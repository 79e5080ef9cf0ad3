"""``motorloop design --controller pid``: the PID with a filtered derivative from the command line.

The plant is the one ``design`` takes (``--model FILE``, any plant kind: a first-order
fit with its ci95 box, the recommended second-order model, or motor parameters; or
``--k0 --a [--dead-time]``), the specs the same flags, ``--ms-max`` and ``--disk-margin``
as further specs. It prints the design, which specs bind, and what the derivative bought
over the PI optimum on the same specs, and at what cost (|KG| beyond 10a, u's peak).
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from typing import Any

from motorloop.cli import emit
from motorloop.errors import EXIT_OK, DataError
from motorloop.serialize import write_json

__all__ = ["run_pid_design", "PID_REFUSED"]

#: The flags of the PI's other syntheses that the PID designer does not take.
PID_REFUSED = ("plants", "sample_time", "frd", "focus", "discretisation", "computation_delay")


def run_pid_design(
    args: argparse.Namespace, specs: Any, options: dict[str, Any], question: Any
) -> int:
    """Design the PID the flags ask for, on ``question``'s loop; print it, write ``-o``."""
    given = [f"--{n.replace('_', '-')}" for n in PID_REFUSED if getattr(args, n, None)]
    if given:
        raise DataError(
            f"--controller pid designs one continuous loop: drop {', '.join(given)} "
            "(or design a PI without --controller pid)"
        )
    specs = replace(
        specs,
        ms_max=getattr(args, "ms_max", None),
        disk_margin_min=getattr(args, "disk_margin", None),
    )
    plant, box, impl, used = _plant(args, question.implementation)
    from motorloop.optimize.pid_design import design_pid

    design = design_pid(plant, specs, box=box, **options)
    if args.output:
        document = design.to_document(implementation_delay=impl)
        if used:
            document["model_used"] = used
        write_json(args.output, document)
    summary = {**design.summary(), "question": question.describe()}
    if used:
        summary["model_used"] = used
    emit(args, summary, human(summary))
    return EXIT_OK


def _plant(args: argparse.Namespace, impl: Any) -> tuple[Any, Any, Any, str]:
    """Return (plant with the implementation delay, box or None, the delay, model used)."""
    from motorloop.model import FirstOrderPlant

    given = [args.model is not None, args.k0 is not None or args.a is not None]
    if sum(given) != 1:
        raise DataError("give exactly one plant: --model FILE, or --k0 K --a A")
    # ``impl``: the shared design question's (the flag, else the model file's, else the default).
    if args.model is None:
        if args.k0 is None or args.a is None:
            raise DataError("--k0 and --a go together (the plant is k0 a/(s + a))")
        plant: Any = FirstOrderPlant(args.k0, args.a, args.dead_time)
        return _delayed(plant, impl), None, impl, ""
    from motorloop.identify.loadmodel import load_model

    model = load_model(args.model)
    plant = _delayed(model.plant, impl)
    box = None
    if model.box is not None and isinstance(plant, FirstOrderPlant):
        from motorloop.optimize.box import PlantBox

        box = PlantBox(plant, model.box.k0, model.box.a)
    used = model.source if model.plant is not model.first_order else ""
    return plant, box, impl, used


def _delayed(plant: Any, impl: Any) -> Any:
    if impl is None or impl.total_s == 0.0:
        return plant
    from motorloop.model import MotorParameters

    if isinstance(plant, MotorParameters):
        return plant.delayed(impl.total_s)
    return replace(plant, delay_s=plant.delay_s + impl.total_s)


def _gm(value: Any) -> str:
    return "inf" if value is None or value == float("inf") else f"{value:.3f} dB"


def human(s: dict[str, Any]) -> str:
    """Return the design's lines for a reader."""
    lines = [
        f"PID design ({s['semantics']} semantics, objective {s['objective']}): {s['status']}",
        f"  kp = {s['kp']:.6g} V s/rad   ki = {s['ki']:.6g} V/rad   "
        f"kd = {s['kd']:.6g} V s^2/rad   tf = {s['tf']:.6g} s",
        f"  crossover {s['crossover_rad_s']:.6g} rad/s, PM {s['phase_margin_deg']:.3f} deg, "
        f"GM {_gm(s['gain_margin_db'])}, delay margin {s['delay_margin_s']:.6g} s, "
        f"HF {s['hf_gain_db']:.3f} dB (max |L| beyond {s['hf_barrier_rad_s']:.4g} rad/s)",
        f"  binding: {', '.join(s['binding']) or 'none'}",
    ]
    if s["method"] == "pi":
        lines.append("  no PID beats the PI optimum on these specs: it is kept (kd = 0)")
    over = s.get("over_pi")
    if over is not None:
        lines.append(
            f"  over the PI (k1 = {over['pi']['k1']:.6g}, z = {over['pi']['z']:.6g}; binding "
            f"{', '.join(over['pi_binding']) or 'none'}): "
            f"objective x{over['objective_ratio']:.4g}, "
            f"HF {over['hf_gain_cost_db']:+.3f} dB, u peak x{over['control_peak_ratio']:.4g} "
            f"({over['pid_control_peak_v']:.4g} V per unit step)"
        )
    else:
        lines.append(f"  no PI to compare with ({s['no_pi']})")
    if s.get("model_used"):
        lines.append(f"  model: {s['model_used']}")
    return "\n".join(lines)
