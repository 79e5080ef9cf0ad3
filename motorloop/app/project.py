"""Project files (``motorloop.toml``): one lab, parsed into a frozen :class:`Project`.

A project gives either the motor's parameters (``[motor]``) or recorded data
(``[data.step]``, ``[[data.sine]]``), the specs, the experiments and the plant URL to
run them on, and the output folder. Every mistake raises one :class:`ProjectError`
naming the file, the key and the fix; unknown keys are rejected (they are typos).
The commented template is ``template.toml`` next to this module (``motorloop init``).
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, fields
from importlib import resources
from pathlib import Path
from typing import Any, Literal, TypeVar

from motorloop.app.project_data import DataFile, column_selector, read_data_file, unit_name
from motorloop.errors import MotorloopError, ProjectError
from motorloop.identify.importers import ChannelMap
from motorloop.identify.units import UNITS, UnitMap
from motorloop.model import MotorParameters
from motorloop.specs import Specs

__all__ = ["CONTROLLER_KINDS", "Experiments", "Project", "load_project", "template_text"]

_TOP = {"project", "report", "plant", "motor", "data", "specs", "experiments", "design"}
#: The controller kinds ``[design] controller`` may ask for.
CONTROLLER_KINDS = ("pi", "pid")
_T = TypeVar("_T")
_URL = re.compile(r"^[a-z][a-z0-9+.-]*://\S*$")


@dataclass(frozen=True, slots=True)
class Experiments:
    """What to run on the plant (guide questions 3.3, 3.4, 4.4 to 4.6)."""

    step_v: float = 1.0
    """Open-loop step amplitude in V (3.3)."""
    sine_amplitude_v: float = 1.0
    """Sine amplitude in V (3.4)."""
    sine_frequencies_rad_s: tuple[float, ...] = ()
    """Sine frequencies in rad/s; empty means planned in [a/10, 5a] from the step."""
    reference_rad_s: float = 10.0
    """Closed-loop speed step in rad/s (4.4)."""
    sample_period_s: float = 0.005
    """Controller sample period in s, for the discrete gains."""
    delays_s: tuple[float, ...] = (0.0, 0.02)
    """Loop delays to run in s (4.6)."""
    sweep_k1_factors: tuple[float, ...] = (0.5, 1.0, 2.0)
    """k1 multiples of the design to run (4.5)."""
    sweep_z_factors: tuple[float, ...] = (0.5, 1.0, 2.0)
    """z multiples of the design to run (4.5)."""


@dataclass(frozen=True, slots=True)
class Project:
    """One lab, as described by a ``motorloop.toml``."""

    path: Path
    """The project file (absolute)."""
    title: str
    """Report title."""
    authors: tuple[str, ...]
    """The report's authors, one per entry ([report] authors, else [project] authors)."""
    output_dir: Path
    """Output folder (absolute)."""
    plant_url: str
    """Where experiments run, e.g. ``sim://lab-motor``."""
    motor: MotorParameters | None
    """Motor constants, when the project gives them."""
    step_data: DataFile | None
    """Recorded step experiment, when the project gives data."""
    sine_data: tuple[DataFile, ...]
    """Recorded sine experiments."""
    specs: Specs
    """The design specs (4.1, 4.6)."""
    experiments: Experiments
    """The experiments to run."""
    group: str = ""
    """The authors' group or lab section ([report] group; empty: none)."""
    controller: Literal["pi", "pid"] = "pi"
    """The controller the report designs and recommends ([design] controller)."""


def template_text() -> str:
    """Return the commented project template that ``motorloop init`` writes."""
    return resources.files("motorloop.reports").joinpath("template.toml").read_text("utf-8")


class _Reader:
    """Walks one TOML table, naming the file and key in every error."""

    def __init__(self, path: Path, table: dict[str, Any], prefix: str) -> None:
        self.path, self.table, self.prefix = path, table, prefix

    def error(self, key: str, what: str, fix: str) -> ProjectError:
        where = f"{self.prefix}.{key}" if self.prefix else key
        return ProjectError(f"{self.path}: {where} {what}; {fix}")

    def only(self, allowed: set[str]) -> None:
        unknown = sorted(set(self.table) - allowed)
        if unknown:
            raise self.error(
                unknown[0],
                "is not a known key",
                f"valid keys here are {', '.join(sorted(allowed))}",
            )

    def sub(self, key: str, *, required: bool = False) -> _Reader | None:
        value = self.table.get(key)
        if value is None:
            if required:
                raise self.error(key, "is missing", f"add a [{self._join(key)}] table")
            return None
        if not isinstance(value, dict):
            raise self.error(key, "must be a table", f"write it as [{self._join(key)}]")
        return _Reader(self.path, value, self._join(key))

    def need(self, key: str) -> _Reader:
        """Return the sub-table ``key``, raising if it is absent."""
        table = self.sub(key, required=True)
        if table is None:  # unreachable: sub(required=True) raises instead
            raise self.error(key, "is missing", f"add a [{self._join(key)}] table")
        return table

    def _join(self, key: str) -> str:
        return f"{self.prefix}.{key}" if self.prefix else key

    def text(self, key: str, default: str) -> str:
        value = self.table.get(key, default)
        if not isinstance(value, str) or not value.strip():
            raise self.error(key, f"must be a non-empty string, got {value!r}", 'write "..."')
        return value

    def number(self, key: str, default: float, *, positive: bool = False) -> float:
        value = self.table.get(key, default)
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        if not ok or not math.isfinite(value) or (positive and value <= 0) or value < 0:
            need = "a number > 0" if positive else "a number >= 0"
            raise self.error(key, f"must be {need}, got {value!r}", f"write e.g. {key} = {default}")
        return float(value)

    def numbers(
        self,
        key: str,
        default: tuple[float, ...],
        *,
        positive: bool = False,
        required: bool = False,
    ) -> tuple[float, ...]:
        """Read a list of finite numbers >= 0 (> 0 if ``positive``; non-empty if ``required``)."""
        value = self.table.get(key, list(default))
        ok = isinstance(value, list) and all(
            isinstance(x, int | float)
            and not isinstance(x, bool)
            and math.isfinite(x)
            and (x > 0 if positive else x >= 0)
            for x in value
        )
        if not ok or (required and not value):
            need = "numbers > 0" if positive else "numbers >= 0"
            if required:
                need = f"a non-empty list of {need}"
            else:
                need = f"a list of {need}"
            raise self.error(
                key, f"must be {need}, got {value!r}", f"write e.g. {key} = {list(default)}"
            )
        return tuple(float(x) for x in value)


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ProjectError(
            f"{path}: no such project file; create one with `motorloop init {path.name}`"
        ) from None
    except (OSError, UnicodeDecodeError) as err:
        raise ProjectError(f"{path}: cannot read the project file ({err})") from err
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ProjectError(f"{path}: not valid TOML ({err}); fix the syntax there") from err


def _channel(reader: _Reader, name: str) -> tuple[str | None, str | None, float | None]:
    """Return (column, unit, counts per rev) of one channel table; absent parts are None."""
    table = reader.sub(name)
    if table is None:
        return None, None, None
    keys = {"column", "unit"} | ({"counts_per_rev"} if name == "output" else set())
    table.only(keys)
    where = f"{reader.path}: {table.prefix}"
    column = table.table.get("column")
    selector = None if column is None else column_selector(column, f"{where}.column")
    unit = table.table.get("unit")
    unit = None if unit is None else unit_name(unit, name, f"{where}.unit")
    cpr = table.table.get("counts_per_rev")
    counts = None if cpr is None else table.number("counts_per_rev", 1024.0, positive=True)
    return selector, unit, counts


def _rad_s_per_unit(table: _Reader) -> float:
    """Return the rad/s of one of a frequency table's ``unit``, which is mandatory."""
    unit = table.table.get("unit")
    if unit not in UNITS["frequency"]:
        raise table.error(
            "unit",
            f"= {unit!r} is missing or unknown",
            "the frequency unit is mandatory: use Hz or rad/s",
        )
    return UNITS["frequency"][str(unit)]


def _data_file(reader: _Reader, base: Path, *, sine: bool) -> DataFile:
    allowed = {"file", "time", "input", "output"} | ({"frequency"} if sine else set())
    reader.only(allowed)
    file = reader.text("file", "")
    frequency = None
    if sine:
        freq = reader.need("frequency")
        freq.only({"value", "unit"})
        frequency = freq.number("value", 1.0, positive=True) * _rad_s_per_unit(freq)
    (t, t_unit, _), (u, u_unit, _), (y, y_unit, cpr) = (
        _channel(reader, name) for name in ("time", "input", "output")
    )
    data = DataFile(
        reader.prefix,
        (base / file).resolve(),
        ChannelMap(t, u, y),
        UnitMap(t_unit, u_unit, y_unit, cpr),
        frequency,
    )
    return read_data_file(data)


def _data(root: _Reader, base: Path) -> tuple[DataFile | None, tuple[DataFile, ...]]:
    data = root.sub("data")
    if data is None:
        return None, ()
    data.only({"step", "sine"})
    step_reader = data.sub("step")
    step = _data_file(step_reader, base, sine=False) if step_reader else None
    sines = data.table.get("sine", [])
    if not isinstance(sines, list) or not all(isinstance(s, dict) for s in sines):
        raise data.error("sine", "must be an array of tables", "write each as [[data.sine]]")
    readers = [_Reader(root.path, s, f"data.sine[{i}]") for i, s in enumerate(sines)]
    return step, tuple(_data_file(r, base, sine=True) for r in readers)


def _record(root: _Reader, name: str, keys: set[str], build: Callable[..., _T]) -> _T | None:
    """Return ``build(**[name])``, its keys checked, or None when the table is absent."""
    table = root.sub(name)
    if table is None:
        return None
    table.only(keys)
    try:
        return build(**table.table)
    except MotorloopError as err:
        raise ProjectError(f"{root.path}: [{name}] {err}; fix the value there") from err


def _motor(root: _Reader) -> MotorParameters | None:
    return _record(root, "motor", set(MotorParameters.SYMBOLS), MotorParameters.from_symbols)


def _specs(root: _Reader) -> Specs:
    specs = _record(root, "specs", {f.name for f in fields(Specs)}, Specs)
    return Specs() if specs is None else specs


def _experiments(root: _Reader) -> Experiments:
    exp = root.sub("experiments")
    if exp is None:
        return Experiments()
    d = Experiments()
    exp.only(
        {
            "step_v",
            "sine_amplitude_v",
            "sine_frequencies",
            "reference_rad_s",
            "sample_period_s",
            "delays_s",
            "sweep_k1_factors",
            "sweep_z_factors",
        }
    )
    freqs: tuple[float, ...] = ()
    table = exp.sub("sine_frequencies")
    if table is not None:
        table.only({"values", "unit"})
        scale = _rad_s_per_unit(table)
        freqs = tuple(f * scale for f in table.numbers("values", ()))
    return Experiments(
        step_v=exp.number("step_v", d.step_v, positive=True),
        sine_amplitude_v=exp.number("sine_amplitude_v", d.sine_amplitude_v, positive=True),
        sine_frequencies_rad_s=freqs,
        reference_rad_s=exp.number("reference_rad_s", d.reference_rad_s, positive=True),
        sample_period_s=exp.number("sample_period_s", d.sample_period_s, positive=True),
        delays_s=exp.numbers("delays_s", d.delays_s, required=True),
        sweep_k1_factors=exp.numbers(
            "sweep_k1_factors", d.sweep_k1_factors, positive=True, required=True
        ),
        sweep_z_factors=exp.numbers(
            "sweep_z_factors", d.sweep_z_factors, positive=True, required=True
        ),
    )


def _controller(root: _Reader) -> Literal["pi", "pid"]:
    """Return ``[design] controller``: "pi" (the lab's, the default) or "pid"."""
    design = root.sub("design")
    if design is None:
        return "pi"
    design.only({"controller"})
    kind = design.table.get("controller", "pi")
    if kind == "pid":
        return "pid"
    if kind != "pi":
        allowed = " or ".join(f'"{k}"' for k in CONTROLLER_KINDS)
        raise design.error("controller", f"= {kind!r} is not a controller kind", f"use {allowed}")
    return "pi"


def _check_plant_url(plant: _Reader, url: str) -> None:
    """Check the URL as ``experiment --plant`` does: scheme, options, voltage limit."""
    from motorloop.errors import ParameterError
    from motorloop.plant.urls import parse_plant_url

    try:
        parse_plant_url(url)
    except ParameterError as err:
        raise plant.error("url", f"is refused ({err})", "fix the URL") from err


def _authors(table: _Reader, value: Any) -> list[str]:
    """Return an ``authors`` key's names: a list of non-empty strings."""
    if not isinstance(value, list) or not all(isinstance(a, str) and a.strip() for a in value):
        raise table.error(
            "authors",
            f"must be a list of non-empty strings, got {value!r}",
            'write authors = ["Ada Lovelace", "Alan Turing"]',
        )
    return [a.strip() for a in value]


def load_project(path: str | Path) -> Project:
    """Read and validate a project file.

    Parameters
    ----------
    path : path
        The ``motorloop.toml``. Relative paths inside it start at its folder.

    Returns
    -------
    Project
        The validated project; data files have been opened and their columns checked.

    Raises
    ------
    ProjectError
        On any problem, naming the file, the key and the fix.
    """
    file = Path(path).resolve()
    root = _Reader(file, _read_toml(file), "")
    root.only(_TOP)
    head = root.sub("project") or _Reader(file, {}, "project")
    head.only({"title", "authors", "output"})
    authors = _authors(head, head.table.get("authors", []))
    report = root.sub("report") or _Reader(file, {}, "report")
    report.only({"authors", "group"})
    if "authors" in report.table:
        authors = _authors(report, report.table["authors"])
    group = report.text("group", "-") if "group" in report.table else ""
    plant = root.sub("plant") or _Reader(file, {}, "plant")
    plant.only({"url"})
    url = plant.text("url", "sim://lab-motor")
    if not _URL.match(url):
        raise plant.error(
            "url",
            f"= {url!r} is not a plant URL",
            'write e.g. url = "sim://lab-motor" or "serial:///dev/ttyACM0"',
        )
    _check_plant_url(plant, url)
    specs, experiments, controller = _specs(root), _experiments(root), _controller(root)
    motor = _motor(root)
    step, sines = _data(root, file.parent)
    if motor is None and step is None and not sines:
        raise ProjectError(
            f"{file}: the project has neither [motor] nor [data]; "
            "give the motor's parameters or point [data.step] at a log"
        )
    if motor is not None and (step is not None or sines):
        raise ProjectError(
            f"{file}: the project has both [motor] and [data]; "
            "keep one (parameters for a simulated lab, data for your own)"
        )
    return Project(
        path=file,
        title=head.text("title", "Speed control of a DC motor"),
        authors=tuple(authors),
        output_dir=(file.parent / head.text("output", "out")).resolve(),
        plant_url=url,
        motor=motor,
        step_data=step,
        sine_data=sines,
        specs=specs,
        experiments=experiments,
        group=group.strip(),
        controller=controller,
    )
