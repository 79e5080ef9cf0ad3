"""What the studio accepts from a tab or a URL: every field's type and range, in one place.

A websocket frame is checked here, at the edge, before any handler sees it: it must be a
JSON object with a known ``type``, and only that type's fields, each of its kind (a
number in its range, one of a few words, an object) and none left as a string where a
number belongs. A refusal names the field as the page sends it and its range, e.g.
``duration_s must lie in (0, 300] s; got 1e+06``. The HTTP query parameters of
``/export.csv`` are checked here too (finite, bounded, ordered).

The ranges are what the bench can run in real time without filling its memory: a run
lasts at most :data:`RUN_S` (the bench refuses any longer plan, whoever builds it), a
delay at most :data:`LOOP_DELAY_S`, a sweep has at most 20 frequencies. The specs'
ranges are those of :class:`~motorloop.specs.Specs`, so the page and the command line
agree; the designer's gains span what its plots can draw.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

from motorloop.controller import PIController
from motorloop.errors import ParameterError
from motorloop.model import FirstOrderPlant
from motorloop.pid import PIDController
from motorloop.plant.experiments import ExperimentKind
from motorloop.specs import Semantics, Specs
from motorloop.validate import Bound

__all__ = [
    "Request",
    "RequestError",
    "parse_frame",
    "check_request",
    "check_design",
    "export_window",
    "REQUEST_FIELDS",
    "RUN_S",
    "LOOP_DELAY_S",
    "REFERENCE_RAD_S",
    "FREQUENCY_RAD_S",
    "STEP_TIME_S",
    "SWEEP_POINTS",
    "WINDOW_S",
]

#: Length of one bench run (a step, a sine, a sweep, a loop), s: five minutes at most.
RUN_S = Bound(0.0, 300.0, unit="s", low_open=True)
#: When the step comes after the start of a run, s.
STEP_TIME_S = Bound(0.0, 60.0, unit="s")
#: A single sine's frequency, rad/s (the page's slider spans 1 to 500).
FREQUENCY_RAD_S = Bound(0.1, 1000.0, unit="rad/s")
#: The number of frequencies in a sweep.
SWEEP_POINTS = Bound(2, 20, integer=True)
#: A Table 1 row, counted from 1 as the page numbers them.
TABLE_ROW = Bound(1, 1000, integer=True)
#: The delay switch's delay, s: the model run lasts 1.5 s, so a longer delay means nothing.
LOOP_DELAY_S = Bound(0.0, 1.0, unit="s")
#: A loop's reference step, rad/s (beyond any lab motor's speed).
REFERENCE_RAD_S = Bound(-1e4, 1e4, unit="rad/s")
#: A request's id, echoed in the answer (the designer counts its views).
REQUEST_ID = Bound(0, 2**53, integer=True)
#: The export's window ends, s of device time (a month of streaming is 2.6e6 s).
WINDOW_S = Bound(-1e9, 1e9, unit="s")
#: The designer's gains: its plots (the root locus above all) are drawn for these, a
#: narrower span than the command line's (:attr:`PIController.BOUNDS`, 1e-12 to 1e12).
DESIGN_K1 = Bound(1e-4, 1e4, unit="V/rad")
DESIGN_Z = Bound(1e-3, 1e5, unit="rad/s")
#: A PID's z = ki/kp: no zero at -z is drawn for it (its zeros are N's), and a PID may have kp
#: near 0 (``motorloop design --controller pid`` often puts kp on its lower bound).
DESIGN_PID_Z = Bound(1e-3, 1e12, unit="rad/s")
#: A PID's derivative gain and its filter's time constant in the designer (0: the PI).
DESIGN_KD = Bound(0.0, 1e2, unit="V s^2/rad")
DESIGN_TF = Bound(0.0, 10.0, unit="s")
#: A bound Ms (> 1) or disk margin (> 0) beyond these is a typo.
MS_MAX = Bound(1.0, 100.0, low_open=True)
DISK_MARGIN = Bound(0.0, 2.0, low_open=True)


class RequestError(ParameterError):
    """A frame the studio refuses; ``request`` is its type when it has a known one."""

    def __init__(self, message: str, request: str | None = None) -> None:
        super().__init__(message)
        self.request = request


@dataclass(frozen=True, slots=True)
class Number:
    """A number field: its range (``None``: within the plant's voltage limit) and default."""

    bound: Bound | None
    """The valid range; ``None`` for a voltage, which lies within ± the plant's limit."""
    default: float | None = None
    """Value when the field is missing (``None``: the handler keeps its current value)."""
    nullable: bool = False
    """``null`` is valid and means "none" (an optional spec)."""


@dataclass(frozen=True, slots=True)
class Choice:
    """A field that is one of a few words."""

    options: tuple[str, ...]
    """The valid words."""
    default: str | None = None
    """Value when the field is missing."""


@dataclass(frozen=True, slots=True)
class Fields:
    """A field that is an object with fields of its own (the specs)."""

    fields: Mapping[str, Number | Choice]
    """Its fields; a missing one keeps its current value."""


@dataclass(frozen=True, slots=True)
class Document:
    """A field that is a whole JSON object, checked by its own reader (a design file)."""


Field = Number | Choice | Fields | Document

#: The specs' fields: the ranges of :attr:`Specs.BOUNDS` (the CLI's flags use them too).
SPEC_FIELDS: dict[str, Number | Choice] = {
    **{name: Number(bound) for name, bound in Specs.BOUNDS.items()},
    "semantics": Choice(tuple(str(s) for s in Semantics)),
    "ms_max": Number(MS_MAX, nullable=True),
    "disk_margin_min": Number(DISK_MARGIN, nullable=True),
}
_ID = Number(REQUEST_ID, nullable=True)
#: The experiments the bench page runs (a staircase is the command line's).
BENCH_KINDS = tuple(str(k) for k in ExperimentKind if k is not ExperimentKind.STAIRCASE)

#: Every request type and its fields: the one home of the studio's ranges.
REQUEST_FIELDS: dict[str, dict[str, Field]] = {
    "stop": {},
    "take_over": {},
    "experiment": {
        "kind": Choice(BENCH_KINDS, "step"),
        "amplitude_v": Number(None, 2.0),
        "offset_v": Number(None, 0.0),
        "step_time_s": Number(STEP_TIME_S, 0.1),
        "duration_s": Number(RUN_S, 1.0),
        "frequency_rad_s": Number(FREQUENCY_RAD_S, 40.0),
        "points": Number(SWEEP_POINTS, 6),
    },
    "loop": {
        "delay_s": Number(LOOP_DELAY_S, 0.0),
        "reference_rad_s": Number(REFERENCE_RAD_S, 50.0),
        "duration_s": Number(RUN_S, 1.5),
    },
    "model_run": {
        "delay_s": Number(LOOP_DELAY_S, 0.0),
        "reference_rad_s": Number(REFERENCE_RAD_S, 50.0),
    },
    "identify": {"source": Choice(("step", "table"), "step")},
    "clear_table": {},
    "delete_row": {"row": Number(TABLE_ROW)},
    "view": {
        "id": _ID,
        "k1": Number(DESIGN_K1),
        "z": Number(DESIGN_PID_Z),  # a PI's: DESIGN_Z (check_request)
        "kind": Choice(("pi", "pid"), "pi"),
        "kd": Number(DESIGN_KD, 0.0),
        "tf": Number(DESIGN_TF, 0.0),
        "specs": Fields(SPEC_FIELDS),
        # live: a slider or a drag still moving (the root locus' curve waits for settled)
        "input": Choice(("live", "settled"), "settled"),
    },
    "optimise": {
        "id": _ID,
        "specs": Fields(SPEC_FIELDS),
        "objective": Choice(("ki", "crossover"), "ki"),
        "kind": Choice(("pi", "pid"), "pi"),
    },
    "load": {"id": _ID, "document": Document()},
    # A model the student enters (k0 a/(s + a) e^(-s delay_s)): the ranges of model files.
    "set_model": {
        "k0": Number(FirstOrderPlant.BOUNDS["k0"]),
        "a": Number(FirstOrderPlant.BOUNDS["a"]),
        "delay_s": Number(FirstOrderPlant.BOUNDS["delay_s"], 0.0),
    },
    "to_bench": {},
}


@dataclass(frozen=True, slots=True)
class Request(Mapping[str, Any]):
    """One checked request: its type and its fields (defaults filled in), read as a mapping."""

    type: str
    """The request type, a key of :data:`REQUEST_FIELDS`."""
    fields: Mapping[str, Any] = field(default_factory=dict)
    """Its fields, each in its range; a field without a default is absent when not given."""
    stops_seen: int = 0
    """How many Stops the bench had seen when the request arrived: a run asked for before
    a Stop is refused, not started after it."""

    def __getitem__(self, name: str) -> Any:
        return self.type if name == "type" else self.fields[name]

    def __iter__(self) -> Iterator[str]:
        return iter(("type", *self.fields))

    def __len__(self) -> int:
        return 1 + len(self.fields)


def parse_frame(text: str | bytes | None, *, voltage_limit_v: float) -> Request:
    """Return the request a websocket frame holds, or raise ParameterError saying why not.

    Examples
    --------
    >>> parse_frame('{"type": "stop"}', voltage_limit_v=5.0).type
    'stop'
    >>> parse_frame('[1, 2, 3]', voltage_limit_v=5.0)
    Traceback (most recent call last):
    ...
    motorloop.errors.ParameterError: a request is a JSON object such as {"type": "stop"}; got a list
    """
    if not isinstance(text, str):
        raise ParameterError('a request is a JSON text frame such as {"type": "stop"}')
    try:
        raw = json.loads(text)
    except (ValueError, RecursionError):
        raise ParameterError(
            'a request is JSON such as {"type": "stop"}; this frame does not parse'
        ) from None
    return check_request(raw, voltage_limit_v=voltage_limit_v)


def check_request(raw: object, *, voltage_limit_v: float) -> Request:
    """Return ``raw`` (a decoded frame) as a :class:`Request`, each field in its range.

    Examples
    --------
    >>> check_request({"type": "experiment", "duration_s": 1e6}, voltage_limit_v=5.0)
    Traceback (most recent call last):
    ...
    motorloop.studio.requests.RequestError: duration_s must lie in (0, 300] s; got 1e+06
    """
    if not isinstance(raw, dict):
        raise ParameterError(
            f'a request is a JSON object such as {{"type": "stop"}}; got {_kind(raw)}'
        )
    kind = raw.get("type")
    if not isinstance(kind, str) or kind not in REQUEST_FIELDS:
        raise ParameterError(
            f"unknown request type {_short(kind)}; the types are {', '.join(REQUEST_FIELDS)}"
        )
    values = {k: v for k, v in raw.items() if k != "type"}
    try:
        fields = _check_fields("", REQUEST_FIELDS[kind], values, voltage_limit_v)
    except ParameterError as err:
        raise RequestError(str(err), kind) from None
    if kind == "view" and fields["kind"] == "pi" and "z" in fields:
        try:
            _number("z", DESIGN_Z, fields["z"])  # the PI's root locus is drawn for these
        except ParameterError as err:
            raise RequestError(str(err), kind) from None
    if kind == "set_model" and not {"k0", "a"} <= set(fields):
        raise RequestError("set_model needs k0 and a (the model k0 a/(s + a))", kind)
    if kind == "experiment" and fields["kind"] == "step":
        if fields["step_time_s"] >= fields["duration_s"]:
            raise RequestError(
                f"step_time_s ({fields['step_time_s']:g} s) must come before the "
                f"end of the run (duration_s {fields['duration_s']:g} s)",
                kind,
            )
    return Request(kind, fields)


def _check_fields(
    where: str, schema: Mapping[str, Field], values: Mapping[str, Any], limit_v: float
) -> dict[str, Any]:
    unknown = [k for k in values if k not in schema]
    if unknown:
        known = ", ".join(schema) or "none"
        raise ParameterError(f"{where}unknown field {_short(unknown[0])}; the fields: {known}")
    out: dict[str, Any] = {}
    for name, spec in schema.items():
        if name in values:
            out[name] = _check_value(where, name, spec, values[name], limit_v)
        elif isinstance(spec, Number | Choice) and spec.default is not None:
            out[name] = spec.default
    return out


def _check_value(where: str, name: str, spec: Field, value: Any, limit_v: float) -> Any:
    if isinstance(spec, Document):
        if not isinstance(value, dict):
            raise ParameterError(f"{where}{name} must be a JSON object; got {_kind(value)}")
        return value
    if isinstance(spec, Fields):
        if not isinstance(value, dict):
            raise ParameterError(f"{where}{name} must be a JSON object; got {_kind(value)}")
        return _check_fields(f"{where}{name}: ", spec.fields, value, limit_v)
    if isinstance(spec, Choice):
        if not isinstance(value, str) or value not in spec.options:
            words = _alternatives(spec.options)
            raise ParameterError(f"{where}{name} must be {words}; got {_short(value)}")
        return value
    if value is None and spec.nullable:
        return None
    bound = spec.bound or Bound(-limit_v, limit_v, unit="V")
    return _number(f"{where}{name}", bound, value)


def _number(name: str, bound: Bound, value: Any) -> float | int:
    if isinstance(value, bool) or not isinstance(value, int | float):
        what = "" if bound.integer else "a number "
        raise ParameterError(f"{name} must be {what}{bound.text()}; got {_short(value)}")
    try:
        number = float(value)
    except OverflowError:  # a JSON integer of hundreds of digits
        number = math.inf if value > 0 else -math.inf
    if not math.isfinite(number) or not bound.contains(number):
        ends = math.isfinite(bound.low) and math.isfinite(bound.high)
        verb = "lie" if ends and not bound.integer else "be"
        raise ParameterError(f"{name} must {verb} {bound.text()}; got {number:.6g}")
    return int(number) if bound.integer else number


def check_design(controller: PIController | PIDController) -> PIController | PIDController:
    """Return ``controller`` if the designer can show it (a loaded file's), else raise.

    A PID is shown on the PI's knobs (k1 = ki, z = ki/kp) with kd and tf; its setpoint
    weights must be the defaults (b = 1, c = 0), which the designer has no knobs for.

    Examples
    --------
    >>> check_design(PIController(1e6, 40.0))
    Traceback (most recent call last):
    ...
    motorloop.errors.ParameterError: the design's k1 must lie in [0.0001, 10000] V/rad; got 1e+06
    """
    if isinstance(controller, PIDController):
        knobs = {"k1": controller.ki, "z": controller.ki / controller.kp,
                 "kd": controller.kd, "tf": controller.tf}  # fmt: skip
        if (controller.b, controller.c) != (1.0, 0.0):
            raise ParameterError(
                f"the design's setpoint weights b = {controller.b:g}, c = {controller.c:g} have "
                "no knobs in the designer (it shows b = 1, c = 0); analyse this PID with "
                "`motorloop margins --model MODEL --design FILE` instead"
            )
    else:
        knobs = {"k1": controller.k1, "z": controller.z}
    z = DESIGN_PID_Z if isinstance(controller, PIDController) else DESIGN_Z
    bounds = {"k1": DESIGN_K1, "z": z, "kd": DESIGN_KD, "tf": DESIGN_TF}
    for name, value in knobs.items():
        _number(f"the design's {name}", bounds[name], value)
    return controller


def export_window(params: Mapping[str, str], names: list[str]) -> tuple[float, float]:
    """Return the export's window (t0, t1) from the query, or raise ParameterError.

    Each end must be given once, as a finite number in :data:`WINDOW_S`, and t0 < t1.

    Examples
    --------
    >>> export_window({"t0": "0.5", "t1": "1.5"}, ["token", "t0", "t1"])
    (0.5, 1.5)
    >>> export_window({"t0": "-1e250", "t1": "1e250"}, ["t0", "t1"])
    Traceback (most recent call last):
    ...
    motorloop.errors.ParameterError: t0 must lie in [-1e+09, 1e+09] s; got -1e+250
    """
    for name in names:
        if name not in ("token", "t0", "t1"):
            raise ParameterError(f"export.csv takes token, t0 and t1; got {_short(name)}")
        if names.count(name) > 1:
            raise ParameterError(f"{name} is given {names.count(name)} times; give it once")
    ends = []
    for name in ("t0", "t1"):
        if name not in params:
            raise ParameterError(f"{name} is missing: export.csv?t0=<s>&t1=<s>")
        try:
            number = float(params[name])
        except ValueError:
            raise ParameterError(
                f"{name} must be a number {WINDOW_S.text()}; got {_short(params[name])}"
            ) from None
        ends.append(_number(name, WINDOW_S, number))
    t0, t1 = ends
    if not t0 < t1:
        raise ParameterError(f"t0 ({t0:g} s) must come before t1 ({t1:g} s)")
    return t0, t1


def _alternatives(words: tuple[str, ...]) -> str:
    if len(words) == 2:
        return " or ".join(words)
    return "one of " + ", ".join(words)


def _kind(value: object) -> str:
    names = {list: "a list", str: "a string", bool: "a boolean", type(None): "null",
             int: "a number", float: "a number"}  # fmt: skip
    return names.get(type(value), type(value).__name__)


def _short(value: object) -> str:
    """Return ``value`` as the page sent it, cut to a line (a huge string stays short)."""
    try:
        text = json.dumps(value)
    except (TypeError, ValueError):
        text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."
