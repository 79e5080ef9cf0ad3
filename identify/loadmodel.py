"""Read any model file as the loop's plant, by one rule (docs/conventions.md, "The model").

Every command that reads a model file (``design``, ``verify``, ``margins``, ``simulate``,
``plan``, with ``--model FILE``) takes the same plant, box and implementation delay from it:

1. **The plant.** A motor-parameter file (R, L, Ke, Kn, J, b, as ``derive --params``
   reads) is the full second-order motor model; a ``SecondOrderPlant`` (k0, p1, p2) or
   ``UnderdampedPlant`` (k0, wn_rad_s, zeta) file is that plant. A model file
   (``identify -o``) is the model its comparison recommended
   (``models.recommended_plant``: first order with dead time, or second order) when it
   recommended one other than first order, else its first-order plant (top level or
   ``plant``).
2. **The box.** The file's ``uncertainty`` table (the report's uncertainty set) when
   present, else its ``ci95`` intervals of k0 and a. It belongs to the first-order fit:
   a loop on a recommended other model has none.
3. **The implementation delay.** The file's ``implementation_delay`` table, else none.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from motorloop.errors import DataError
from motorloop.loop import PlantKind
from motorloop.loopdelay import ImplementationDelay, read_implementation_delay
from motorloop.model import FirstOrderPlant, MotorParameters, SecondOrderPlant, UnderdampedPlant
from motorloop.uncertainty_box import UncertaintyBox

__all__ = ["LoadedModel", "load_model", "first_order_of", "MOTOR_KEYS"]

#: The keys of a motor-parameter file.
MOTOR_KEYS = frozenset({"R", "L", "Ke", "Kn", "J", "b"})
#: The second-order plant kinds a file may hold, by its ``kind``.
_SECOND_ORDER_KINDS: dict[str, type[SecondOrderPlant] | type[UnderdampedPlant]] = {
    cls.__name__: cls for cls in (SecondOrderPlant, UnderdampedPlant)
}


@dataclass(frozen=True, slots=True)
class LoadedModel:
    """A model file read by the rule: the plant, its box and its implementation delay."""

    plant: PlantKind
    """The loop's plant (its own dead time included)."""
    first_order: FirstOrderPlant | None
    """The file's first-order fit (what the box belongs to), None for a motor file."""
    box: UncertaintyBox | None
    """The k0 and a intervals when the plant is the first-order fit and the file has an
    uncertainty set or ci95 intervals; else None."""
    implementation: ImplementationDelay | None
    """The file's implementation delay, or None."""
    source: str
    """Which plant of the file this is, in words (printed by the commands)."""


def load_model(path: str | Path) -> LoadedModel:
    """Return the plant, box and implementation delay of any model file.

    Raises
    ------
    DataError
        If the file holds no plant, or its tables are malformed (naming the file).
    """
    from motorloop.serialize import from_document, read_document

    doc = read_document(path)
    impl = read_implementation_delay(path)
    if doc.get("kind") == "MotorParameters" or MOTOR_KEYS <= set(doc):
        motor = from_document(MotorParameters, doc, source=str(path))
        return LoadedModel(motor, None, None, impl, "the motor's parameters (full model)")
    second = _SECOND_ORDER_KINDS.get(str(doc.get("kind")))
    if second is not None:
        held = from_document(second, doc, source=str(path))
        return LoadedModel(held, None, None, impl, f"the file's {doc['kind']}")
    first, box = first_order_of(path, doc)
    recommended = _recommended(path, doc)
    if recommended is not None:
        plant, note = recommended
        return LoadedModel(plant, first, None, impl, note)
    ubox = None if box is None else UncertaintyBox(box["k0"], box["a"])
    return LoadedModel(first, first, ubox, impl, "the first-order fit")


def first_order_of(
    path: str | Path, doc: dict[str, Any]
) -> tuple[FirstOrderPlant, dict[str, tuple[float, float]] | None]:
    """Return a model file's first-order plant and its box (uncertainty, else ci95)."""
    from motorloop.identify.modelfile import check_intervals_hold
    from motorloop.serialize import from_document

    if doc.get("kind", "IdentifiedModel") not in ("IdentifiedModel", "FirstOrderPlant"):
        raise DataError(
            f"{path}: holds a {doc['kind']!r}; --model needs a model file (kind "
            "IdentifiedModel or FirstOrderPlant: k0, a, delay_s, as `motorloop identify -o` "
            "writes) or a motor-parameter file (R, L, Ke, Kn, J, b)"
        )
    nested = isinstance(doc.get("plant"), dict)
    body = dict(doc["plant"]) if nested else dict(doc)
    ci95 = body.pop("ci95", None) or doc.get("ci95")
    if not nested:  # the plant's keys at the top level of the model file
        body = {k: v for k, v in body.items() if k in ("k0", "a", "delay_s")}
    if body.get("kind", "FirstOrderPlant") != "FirstOrderPlant":
        raise DataError(
            f"{path}: holds a {body['kind']}; --model needs a FirstOrderPlant model "
            "(k0, a, delay_s), e.g. from `motorloop identify`"
        )
    plant = from_document(FirstOrderPlant, body, source=str(path))
    if isinstance(doc.get("uncertainty"), dict):
        ci95 = {k: doc["uncertainty"].get(k) for k in ("k0", "a")}
    if ci95 is None:
        return plant, None
    ok = isinstance(ci95, dict) and all(
        isinstance(ci95.get(k), list | tuple) and len(ci95[k]) == 2 for k in ("k0", "a")
    )
    if not ok:
        raise DataError(f'{path}: ci95 must be {{"k0": [lo, hi], "a": [lo, hi]}}; got {ci95!r}')
    check_intervals_hold(path, plant, ci95)
    return plant, {k: (float(ci95[k][0]), float(ci95[k][1])) for k in ("k0", "a")}


def _recommended(path: str | Path, doc: dict[str, Any]) -> tuple[PlantKind, str] | None:
    """Return the model comparison's recommended plant and a note, unless first order."""
    from motorloop.serialize import from_document

    models = doc.get("models")
    if not isinstance(models, dict) or models.get("recommended") in (None, "first-order"):
        return None
    table = models.get("recommended_plant")
    if not isinstance(table, dict):
        raise DataError(
            f"{path}: models.recommended is {models['recommended']!r} but the file holds no "
            "recommended_plant; re-identify with --compare-models"
        )
    where = f"{path} models.recommended_plant"
    second = _SECOND_ORDER_KINDS.get(str(table.get("kind")))
    plant: FirstOrderPlant | SecondOrderPlant | UnderdampedPlant = (
        from_document(FirstOrderPlant, table, source=where)
        if second is None
        else from_document(second, table, source=where)
    )
    values = ", ".join(f"{k} = {v:.6g}" for k, v in plant.to_dict().items())
    note = (
        f"{models['recommended']} ({values}), recommended by the model comparison: "
        f"{models.get('reason', 'no reason recorded')}"
    )
    return plant, note
