"""Read a model file and design for what it holds: a plant, or a plant with a ci95 box.

A ``MotorParameters`` file (R, L, Ke, Kn, J, b) is designed on the full second-order
model with its inductance. A model file (from ``motorloop identify``) holds a ``FirstOrderPlant``
at the top level or under ``"plant"``. An optional ``"ci95": {"k0": [lo, hi], "a": [lo,
hi]}`` (top level or inside the plant table) asks for robust synthesis over that box; an
``"uncertainty"`` table of the same form (the report's uncertainty set: the hull of
several fits' intervals) takes precedence over it. An optional
``"implementation_delay"`` table (:class:`~motorloop.loopdelay.ImplementationDelay`,
written by the report) is the sampled controller's delay: the design adds it to the
plant's dead time, unless ``implementation_delay_s`` says otherwise.

A model file written with ``--compare-models`` also holds the model the data support
(``models.recommended_plant``). When that is FOPDT or second order, the design uses it:
the FOPDT dead time as plant delay, a :class:`~motorloop.model.SecondOrderPlant` through
the second-order synthesis of :mod:`.full`. The design's ``model_used`` says which.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from motorloop.model import FirstOrderPlant, MotorParameters, SecondOrderPlant, UnderdampedPlant
from motorloop.optimize.result import PIDesign
from motorloop.specs import Specs

__all__ = ["read_model_file", "design_from_model_file", "design_second_order"]


def read_model_file(path: str | Path) -> tuple[FirstOrderPlant, dict[str, Any] | None]:
    """Return the first-order plant of a model file and its box (None if absent).

    The box is the file's uncertainty set, else its ci95 intervals
    (:func:`motorloop.identify.loadmodel.first_order_of`, the one rule).

    Raises
    ------
    DataError
        If the file holds no first-order plant or the ci95 table is malformed.
    """
    from motorloop.identify.loadmodel import first_order_of
    from motorloop.serialize import read_document

    plant, box = first_order_of(path, read_document(path))
    return plant, None if box is None else {k: list(v) for k, v in box.items()}


def design_from_model_file(
    path: str | Path,
    specs: Specs,
    *,
    implementation: Any = None,
    **options: Any,
) -> PIDesign:
    """Design for a model file: robust over its uncertainty box when it has one.

    When the file's model comparison recommends FOPDT or second order, that model is
    designed for instead (nominally: the box belongs to the first-order fit).

    The loop's plant is the file's plant with the implementation delay added to its dead
    time: ``implementation`` (an :class:`~motorloop.loopdelay.ImplementationDelay`) when
    given, else the file's ``implementation_delay`` table, else none. A
    ``MotorParameters`` file is designed on the full model, with it as the loop's dead time.

    Parameters
    ----------
    path : str or Path
        The model file.
    specs : Specs
        The specs to meet.
    implementation : ImplementationDelay, optional
        The sampled PI's delay; default: the file's ``implementation_delay``, else none.
    **options
        Passed to :func:`~motorloop.optimize.design_pi` or
        :func:`~motorloop.optimize.design_box` (objective, safety...).

    Returns
    -------
    PIDesign
        The design, on the loop's plant.
    """
    from dataclasses import replace

    from motorloop.identify.loadmodel import load_model
    from motorloop.optimize.design import design_pi

    model = load_model(path)
    impl = implementation if implementation is not None else model.implementation
    plant, recommended = model.plant, model.plant is not model.first_order
    if isinstance(plant, MotorParameters):
        return design_second_order(plant, specs, implementation=impl, **options)
    if isinstance(plant, SecondOrderPlant | UnderdampedPlant):
        design = design_second_order(plant, specs, implementation=impl, **options)
        return replace(design, model_used=model.source) if recommended else design
    if impl is not None:
        plant = replace(plant, delay_s=plant.delay_s + impl.total_s)
    if model.box is None:
        design = design_pi(plant, specs, **options)
    else:
        from motorloop.optimize.box import PlantBox, design_box

        box = PlantBox(plant, model.box.k0, model.box.a)
        design = design_box(box, specs, **options)
    return replace(design, model_used=model.source) if recommended else design


def design_second_order(
    plant: MotorParameters | SecondOrderPlant | UnderdampedPlant,
    specs: Specs,
    *,
    implementation: Any = None,
    **options: Any,
) -> PIDesign:
    """Design the PI on a second-order plant: the full motor model or a measured one.

    The one path of ``motorloop design --model FILE`` for a second-order model, which
    the report's pipeline takes too: :func:`~motorloop.optimize.full.design_full` with
    the loop's dead time the plant's own (a ``SecondOrderPlant``'s or ``UnderdampedPlant``'s
    ``delay_s``; none for the motor's constants) plus the implementation delay. Of ``options`` only
    ``objective`` and ``safety`` apply (the second-order synthesis has no z bound or
    target crossover).
    """
    from dataclasses import replace

    from motorloop.optimize.full import design_full

    allowed = {k: v for k, v in options.items() if k in ("objective", "safety")}
    extra = 0.0 if implementation is None else implementation.total_s
    if isinstance(plant, MotorParameters):
        return design_full(plant, specs, dead_time_s=extra, **allowed)
    # The design's plant is the loop's: its dead time with the implementation delay.
    plant = replace(plant, delay_s=plant.delay_s + extra)
    return design_full(plant, specs, dead_time_s=plant.delay_s, **allowed)
