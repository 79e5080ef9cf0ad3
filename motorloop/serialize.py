"""JSON and TOML round trips for the core types, and model files on disk.

A document is a flat table of the type's fields plus ``kind`` (the type's name), so a
file says what it holds. Files are written atomically. Reading checks the kind, rejects
unknown keys and validates values through the type's own constructor.

A controller is any controller kind (:data:`CONTROLLER_KINDS`): :func:`load_controller`
and :func:`controller_from_document` read its ``kind`` and build that class; a
controller table without ``kind`` (the files written before the PID) is the lab's PI.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import MISSING, fields
from pathlib import Path
from typing import Any, TypeVar

from motorloop.controller import PIController
from motorloop.errors import DataError
from motorloop.fileio import write_text_atomic
from motorloop.model import FirstOrderPlant, MotorParameters, SecondOrderPlant, UnderdampedPlant
from motorloop.pid import PIDController
from motorloop.specs import Specs

__all__ = [
    "to_document",
    "from_document",
    "dumps_json",
    "loads_json",
    "dumps_toml",
    "loads_toml",
    "save",
    "write_json",
    "load",
    "read_document",
    "jsonable",
    "from_jsonable",
    "CONTROLLER_KINDS",
    "DESIGN_KINDS",
    "controller_from_document",
    "controller_document",
    "load_controller",
]

T = TypeVar("T")
_KINDS: dict[str, type] = {
    cls.__name__: cls
    for cls in (
        MotorParameters,
        FirstOrderPlant,
        SecondOrderPlant,
        UnderdampedPlant,
        PIController,
        PIDController,
        Specs,
    )
}
#: The controller kinds a file may hold, by the ``kind`` it names them with.
CONTROLLER_KINDS: dict[str, type[PIController] | type[PIDController]] = {
    cls.__name__: cls for cls in (PIController, PIDController)
}
#: The design documents (``motorloop design``'s files), which hold a controller and specs.
DESIGN_KINDS = ("PIDesign", "PIDDesign")


def to_document(obj: Any) -> dict[str, Any]:
    """Return ``{"kind": <type name>, <field>: <value>, ...}`` for a core type."""
    if type(obj).__name__ not in _KINDS:
        raise TypeError(f"cannot serialise {type(obj).__name__}")
    data = {f.name: getattr(obj, f.name) for f in fields(obj)}
    return {"kind": type(obj).__name__, **jsonable(data)}


def from_document(cls: type[T], data: Mapping[str, Any], *, source: str = "document") -> T:
    """Build ``cls`` from a document; the ``kind`` key, if present, must match.

    :class:`MotorParameters` also accepts the guide's symbols (R, L, Ke, Kn, J, b).

    Raises
    ------
    DataError
        On a wrong kind, unknown or missing keys. Bad values raise
        :class:`~motorloop.errors.ParameterError` from the type itself.
    """
    body = dict(data)
    kind = body.pop("kind", cls.__name__)
    if kind != cls.__name__:
        raise DataError(
            f"{source} holds a {kind!r}, not a {cls.__name__}; "
            f"give a {_KIND_HINTS.get(cls.__name__, cls.__name__ + ' file')}"
        )
    names = {f.name for f in fields(cls)}  # type: ignore[arg-type]
    spelled = dict.fromkeys(sorted(names))
    if cls is MotorParameters:
        # The guide's symbols (R, L, ...) and the field names are both documented.
        aliases = {k: f for k, f in MotorParameters.SYMBOLS.items() if k in body}
        body = {aliases.get(k, k): val for k, val in body.items()}
        spelled = {sym: None for sym in MotorParameters.SYMBOLS}
    unknown = sorted(set(body) - names)
    if unknown:
        raise DataError(
            f"{source}: unknown key(s) {', '.join(unknown)} for {cls.__name__}; "
            f"valid keys are {', '.join(spelled)}"
        )
    required = [f.name for f in fields(cls) if f.default is MISSING]  # type: ignore[arg-type]
    missing = [n for n in required if n not in body]
    if missing:
        if cls is MotorParameters:
            back = {f: k for k, f in MotorParameters.SYMBOLS.items()}
            missing = [back[n] for n in missing]
        raise DataError(
            f"{source}: {cls.__name__} is missing {', '.join(missing)}; "
            f"add {'it' if len(missing) == 1 else 'them'} to the file"
        )
    obj = cls(**body)
    for name, bound in getattr(cls, "BOUNDS", {}).items():
        # A file is user input: hold it to the stated range, as a flag is.
        bound.check(f"{source}: {cls.__name__}", name, getattr(obj, name))
    return obj


#: What to give instead, named in a wrong-kind error.
_KIND_HINTS = {
    "FirstOrderPlant": "model file from `motorloop identify` (kind IdentifiedModel)",
    "PIController": "design file from `motorloop design` (kind PIDesign)",
    "PIDController": "design file from `motorloop design --controller pid` (kind PIDDesign)",
    "Specs": "design file from `motorloop design` (kind PIDesign)",
    "MotorParameters": "motor parameter file (kind MotorParameters, keys R, L, Ke, Kn, J, b)",
}


def jsonable(value: Any) -> Any:
    """Convert to JSON-ready data (strict JSON: no NaN or Infinity literals).

    The one encoding of non-finite numbers (``docs/conventions.md``): an infinity
    becomes the string ``"inf"`` or ``"-inf"`` (an absent gain margin: the phase never
    crosses -180 deg), a NaN becomes ``null`` (an undefined value, such as the frequency
    of a crossover that does not exist). Enums become their value; NumPy scalars and
    arrays Python numbers and lists; tuples lists. :func:`from_jsonable` reads it back.

    Examples
    --------
    >>> jsonable({"gm_db": float("inf"), "w180": float("nan"), "low": -float("inf")})
    {'gm_db': 'inf', 'w180': None, 'low': '-inf'}
    """
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if hasattr(value, "tolist") and not isinstance(value, str):
        return jsonable(value.tolist())
    if hasattr(value, "value") and isinstance(value.value, str):
        return value.value
    if isinstance(value, float) and not math.isfinite(value):
        return None if math.isnan(value) else ("inf" if value > 0 else "-inf")
    return value


def from_jsonable(value: Any) -> Any:
    """Undo :func:`jsonable`'s encoding of infinities: ``"inf"``/``"-inf"`` become floats.

    ``null`` stays ``None`` (the reader decides whether it means NaN there).

    Examples
    --------
    >>> from_jsonable({"gm_db": "inf", "k": [1.0, "-inf"]})
    {'gm_db': inf, 'k': [1.0, -inf]}
    """
    if isinstance(value, Mapping):
        return {k: from_jsonable(v) for k, v in value.items()}
    if isinstance(value, list):
        return [from_jsonable(v) for v in value]
    if value == "inf" or value == "-inf":
        return float(value)
    return value


def dumps_json(obj: Any) -> str:
    """Serialise a core type to JSON text."""
    return json.dumps(to_document(obj), indent=2, allow_nan=False) + "\n"


def loads_json(cls: type[T], text: str, *, source: str = "JSON") -> T:
    """Parse JSON text into ``cls``."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise DataError(f"{source} is not valid JSON ({err.msg} at line {err.lineno})") from err
    if not isinstance(data, dict):
        raise DataError(f"{source} must hold a JSON object, not {type(data).__name__}")
    return from_document(cls, from_jsonable(data), source=source)


def dumps_toml(obj: Any) -> str:
    """Serialise a core type to TOML text (None values are left out)."""
    import tomli_w

    return tomli_w.dumps({k: v for k, v in to_document(obj).items() if v is not None})


def loads_toml(cls: type[T], text: str, *, source: str = "TOML") -> T:
    """Parse TOML text into ``cls``."""
    import tomllib  # here, not at the top: a cold command that reads no TOML skips it

    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise DataError(f"{source} is not valid TOML ({err})") from err
    return from_document(cls, data, source=source)


def save(obj: Any, path: str | Path) -> Path:
    """Write a core type to ``path`` atomically, as TOML for ``.toml`` and JSON otherwise."""
    target = Path(path)
    text = dumps_toml(obj) if target.suffix.lower() == ".toml" else dumps_json(obj)
    return write_text_atomic(target, text)


def write_json(path: str | Path, document: Mapping[str, Any]) -> Path:
    """Write a JSON document atomically (non-finite numbers as :func:`jsonable` encodes them)."""
    text = json.dumps(jsonable(document), indent=2, allow_nan=False) + "\n"
    return write_text_atomic(Path(path), text)


def read_document(path: str | Path) -> dict[str, Any]:
    """Read a JSON or TOML file (by suffix) into a dict, with clear errors."""
    import tomllib

    from motorloop.fileio import read_user_text

    target = Path(path)
    text = read_user_text(target)
    try:
        if target.suffix.lower() == ".toml":
            data: Any = tomllib.loads(text)
        else:
            data = from_jsonable(json.loads(text))
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as err:
        raise DataError(
            f"{target}: not valid {target.suffix.lstrip('.') or 'JSON'} ({err})"
        ) from err
    if not isinstance(data, dict):
        raise DataError(f"{target}: expected a table/object at the top level")
    return data


#: Where each type sits inside a larger document (an identified model, a design).
_NESTED_KEYS: dict[type, str] = {
    FirstOrderPlant: "plant",
    PIController: "controller",
    PIDController: "controller",
    Specs: "specs",
}


#: The documents that may hold each type under its table name.
_CONTAINERS: dict[type, tuple[str, ...]] = {
    FirstOrderPlant: ("IdentifiedModel",),
    PIController: DESIGN_KINDS,
    PIDController: DESIGN_KINDS,
    Specs: DESIGN_KINDS,
}


def load(cls: type[T], path: str | Path) -> T:
    """Read ``cls`` from a JSON or TOML file.

    A larger document holding the type under its table name is accepted too: a model
    file from ``motorloop identify`` (``plant``), a design file from ``motorloop design``
    (``plant``, ``controller``, ``specs``).
    """
    data = read_document(path)
    nested = _NESTED_KEYS.get(cls)
    if nested and isinstance(data.get(nested), dict):
        kind = data.get("kind")
        holders = _CONTAINERS[cls]
        if kind is not None and kind not in holders:
            raise DataError(f"{path} holds a {kind!r}; give a {_KIND_HINTS[cls.__name__]}")
        data = data[nested]
    return from_document(cls, data, source=str(path))


def controller_document(controller: PIController | PIDController) -> dict[str, Any]:
    """Return a controller's table as design files and ``design --json`` carry it, kind first.

    Examples
    --------
    >>> controller_document(PIController(k1=10.0, z=5.0))
    {'kind': 'PIController', 'k1': 10.0, 'z': 5.0}
    """
    return {"kind": type(controller).__name__, **controller.to_dict()}


def controller_from_document(
    data: Mapping[str, Any], *, source: str = "document"
) -> PIController | PIDController:
    """Build the controller a table names by its ``kind``; without one, the lab's PI.

    Examples
    --------
    >>> controller_from_document({"k1": 10.0, "z": 5.0})
    PIController(k1=10.0, z=5.0)
    >>> controller_from_document({"kind": "PIDController", "kp": 2.0, "ki": 10.0, "kd": 0.1})
    PIDController(kp=2.0, ki=10.0, kd=0.1, tf=0.0, b=1.0, c=0.0)

    Raises
    ------
    DataError
        On a kind that is no controller's, or the keys :func:`from_document` refuses.
    """
    kind = data.get("kind", PIController.__name__)
    cls = CONTROLLER_KINDS.get(kind) if isinstance(kind, str) else None
    if cls is None:
        raise DataError(
            f"{source}: the controller's kind {kind!r} is not one motorloop runs; "
            f"give one of {', '.join(CONTROLLER_KINDS)} (or no kind, for the lab's PI)"
        )
    return from_document(cls, data, source=source)


def load_controller(path: str | Path) -> PIController | PIDController:
    """Read the controller of a controller file or a design file, whatever its kind.

    A design file (:data:`DESIGN_KINDS`, or any document with a ``controller`` table)
    gives its ``controller``; a file without a ``kind`` in the controller is the PI.
    """
    data = read_document(path)
    nested, kind = data.get("controller"), data.get("kind")
    if isinstance(nested, dict):
        if kind is not None and kind not in DESIGN_KINDS:
            raise DataError(f"{path} holds a {kind!r}; give a {_KIND_HINTS['PIController']}")
        data = nested
    elif kind in DESIGN_KINDS:
        raise DataError(f"{path}: the {kind} has no controller table; write the design again")
    elif kind is not None and kind not in CONTROLLER_KINDS:
        raise DataError(f"{path} holds a {kind!r}; give a {_KIND_HINTS['PIController']}")
    return controller_from_document(data, source=str(path))
