"""The report's appendix of commands and ``reproduce.sh``, which runs them.

Each :class:`Command` is one ``motorloop ...`` invocation on the files saved in the
report's output folder (the logs under ``data/``, ``model.json``, ``design.json``); it
prints one JSON object (``--json``) into ``repro/<name>.json``, and says which table or
figure of the report it reproduces. The same commands are printed in the report's
appendix and written, in order, into the POSIX shell script :func:`reproduce_script`.
"""

from __future__ import annotations

import math
import shlex
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from motorloop.errors import ReportError

__all__ = [
    "Command",
    "LogFile",
    "Appendix",
    "ReproInputs",
    "appendix_commands",
    "reproduce_script",
    "Listing",
    "compact_listing",
    "number",
    "REPRO_FOLDER",
    "SCRIPT",
    "RUN_LOG_COLUMNS",
    "closed_loop_log",
    "sweep_plant_log",
    "STAIRCASE_LOG",
    "run_log_csv",
]

#: The folder (inside the report's output folder) the commands write their JSON into.
REPRO_FOLDER = "repro"
#: The script's name in the output folder.
SCRIPT = "reproduce.sh"
#: The design file of the PID a report recommends (``[design] controller = "pid"``).
PID_DESIGN_FILE = "design_pid.json"
#: The columns of a saved closed-loop log (4.4's bench runs, 4.5's plant runs).
RUN_LOG_COLUMNS = ("time_s", "reference_rad_s", "speed_rad_s", "voltage_v")
#: The bench's staircase (the static map of chapter 3), as the bench wrote it.
STAIRCASE_LOG = "data/staircase.csv"


def closed_loop_log(index: int) -> str:
    """Return where 4.4's bench run ``index`` (its row of ``report.json``'s closed_loop) is."""
    return f"data/closed_loop_{index}.csv"


def sweep_plant_log(index: int) -> str:
    """Return where the 4.5 study's ``index``-th plant row (of ``report.json``'s sweep) is."""
    return f"data/sweep_plant_{index}.csv"


def run_log_csv(time_s: Sequence[float], reference: Sequence[float] | float,
                speed: Sequence[float], voltage: Sequence[float]) -> bytes:  # fmt: skip
    """Return a closed-loop log as CSV (:data:`RUN_LOG_COLUMNS`), every number round-tripping.

    Each value is written with ``repr`` (17 significant digits), so the metrics recomputed
    from the file equal those of the run the report printed.
    """
    n = len(time_s)
    refs = [reference] * n if isinstance(reference, float | int) else list(reference)
    if not (len(refs) == len(speed) == len(voltage) == n):
        raise ReportError(
            f"a run log needs equal columns; got {n} times, {len(refs)} references, "
            f"{len(speed)} speeds and {len(voltage)} voltages"
        )
    lines = [",".join(RUN_LOG_COLUMNS)]
    lines += [
        ",".join(repr(float(x)) for x in row)
        for row in zip(time_s, refs, speed, voltage, strict=True)
    ]
    return ("\n".join(lines) + "\n").encode()


@dataclass(frozen=True, slots=True)
class Command:
    """One ``motorloop`` command of the appendix."""

    name: str
    """Short name; the command's JSON goes to ``repro/<name>.json``."""
    args: tuple[str, ...]
    """The arguments after ``motorloop`` (``--json`` is added by :attr:`argv`)."""
    reproduces: str
    """Which table or figure of the report, and which of its numbers."""
    check: bool = False
    """Whether it is a check whose exit status 1 (a spec violated) still wrote its JSON."""

    def __post_init__(self) -> None:
        if not self.name.isidentifier():
            raise ReportError(f"Command.name must be an identifier; got {self.name!r}")

    @property
    def output(self) -> str:
        """Where the command's JSON goes, relative to the output folder."""
        return f"{REPRO_FOLDER}/{self.name}.json"

    @property
    def argv(self) -> tuple[str, ...]:
        """The full argument vector after ``motorloop``, with ``--json``."""
        return (*self.args, "--json")

    @property
    def line(self) -> str:
        """The command as a shell line, without the output redirection."""
        return shlex.join(("motorloop", *self.argv))


@dataclass(frozen=True, slots=True)
class LogFile:
    """A data file as the CLI reads it: its path in the output folder and its column flags."""

    path: str
    """Path relative to the output folder, e.g. ``"data/step.csv"``."""
    flags: tuple[str, ...] = ()
    """``--time``/``--input``/``--output`` and unit flags the CLI needs for this file."""


@dataclass(frozen=True, slots=True)
class Appendix:
    """The commands that reproduce the report and the files they read (the appendix)."""

    commands: tuple[Command, ...]
    """In the order the script runs them."""
    files: Mapping[str, bytes] = field(default_factory=dict)
    """Relative path -> bytes, written into the output folder (logs, model, design)."""
    loop_delay_s: float = 0.0
    """The loop's whole dead time in ``design.m``: identified plus implementation, s."""
    loop_margins: Mapping[str, float] = field(default_factory=dict)
    """Margins of that loop, as ``design.m`` prints them, keyed as ``motorloop margins``
    keys them (``phase_margin_deg``, ``gain_crossover_rad_s``, ``gain_margin_db``...)."""
    static_map: Mapping[str, float] = field(default_factory=dict)
    """The static map fitted to :data:`STAIRCASE_LOG` as chapter 3 prints it (``gain`` in
    (rad/s)/V, ``dead_zone_v``), empty without a staircase."""
    input_level_v: float = 0.0
    """The input the study's runs start from, V: an incremental model's operating point
    (the report's runs step from it), 0 for runs from rest. The reproduced ``simulate``
    runs are the incremental ones, so their u is the change from this level."""

    def __post_init__(self) -> None:
        names = [c.name for c in self.commands]
        if len(set(names)) != len(names):
            raise ReportError(f"Appendix command names must be unique; got {names}")
        for path in self.files:
            parts = path.split("/")
            if path.startswith("/") or ".." in parts or not all(parts):
                raise ReportError(f"Appendix file {path!r} must be a plain relative path")
        object.__setattr__(self, "files", dict(self.files))
        object.__setattr__(self, "loop_margins", dict(self.loop_margins))
        object.__setattr__(self, "static_map", dict(self.static_map))
        object.__setattr__(self, "commands", tuple(self.commands))


def number(value: float) -> str:
    """Return a float as a flag value that parses back to the same float (``repr``)."""
    if not math.isfinite(value):
        raise ReportError(f"a command's number must be finite; got {value!r}")
    return repr(float(value))


#: The script's one shell function: run a command into ``<json>.tmp``, rename it to
#: ``<json>`` only if the command succeeded (a check may also exit 1: a spec violated, its
#: JSON written), else remove the partial file and stop, naming the command.
_RUN = r"""run() {
    out=$1; tolerated=$2; shift 2
    status=0
    "$@" > "$out.tmp" || status=$?
    if [ "$status" -ne 0 ] && [ "$status" -ne "$tolerated" ]; then
        rm -f "$out.tmp"
        echo "reproduce.sh: failed with exit status $status, $out not written: $*" >&2
        exit "$status"
    fi
    mv "$out.tmp" "$out"
}"""


#: The script's one option, ``--check``; anything else is refused (exit 2).
_ARGS = r"""check=0
for arg in "$@"; do
    case $arg in
        --check) check=1 ;;
        *) echo "reproduce.sh: unknown argument '$arg'; the one option is --check" >&2; exit 2 ;;
    esac
done"""


def reproduce_script(commands: Sequence[Command], *, version: str) -> str:
    """Return ``reproduce.sh``: every command, its JSON into ``repro/``, ``set -eu``.

    It runs from its own folder, whatever the caller's working directory, with the
    ``motorloop`` on the ``PATH`` (or ``$MOTORLOOP``, e.g. ``"python -m motorloop"``).
    Each command writes ``repro/<name>.json.tmp``, renamed to ``repro/<name>.json`` only
    when it succeeds, so no empty or partial JSON is ever left: a failing command
    stops the script with its exit status and a line naming it. A check command
    (``verify``) exits 1 when a spec is violated; its JSON is still written, so the
    script goes on.
    """
    lines = [
        "#!/bin/sh",
        f"# reproduce.sh - written by motorloop {version}: re-runs the commands of the",
        "# report's appendix on the files of this folder; each writes its JSON into repro/.",
        "# reproduce.sh --check then compares every number with report.json and exits 1",
        "# naming each that differs beyond the printed precision (solver results: 1e-6).",
        "set -eu",
        _ARGS,
        'cd "$(dirname "$0")"',
        'MOTORLOOP="${MOTORLOOP:-motorloop}"',
        _RUN,
        f"mkdir -p {REPRO_FOLDER}",
    ]
    for c in commands:
        lines.append(f"# {c.reproduces}")
        tolerated = 1 if c.check else 0
        lines.append(f"run {shlex.quote(c.output)} {tolerated} $MOTORLOOP {shlex.join(c.argv)}")
    lines.append(f'echo "reproduce.sh: {len(commands)} commands written to {REPRO_FOLDER}/"')
    lines.append('if [ "$check" -eq 1 ]; then $MOTORLOOP report --check .; fi')
    return "\n".join(lines) + "\n"


@dataclass(frozen=True, slots=True)
class ReproInputs:
    """What the appendix's commands need: the saved logs and the run's numbers."""

    step: LogFile | None
    """The step log, if the run has one."""
    sines: tuple[LogFile, ...]
    """The sine logs (or one sweep log), if the run has them."""
    k0: float
    """Static gain of the model the design uses, (rad/s)/V."""
    a: float
    """Pole of that model, rad/s."""
    delay_s: float
    """Its identified dead time, s."""
    k1: float
    """The designed PI gain, V/rad."""
    z: float
    """The designed PI zero, rad/s."""
    design_flags: tuple[str, ...]
    """The ``motorloop design`` flags of the run's specs, safety and objective."""
    sample_period_s: float
    """Sample period T of the controller, s."""
    implementation_delay_s: float
    """The delay the sampled loop adds (ZOH and one sample of computation), s: the loop's
    dead time is :attr:`delay_s` plus this."""
    computation_delay_s: float = 0.0
    """Its computation part (the sampled loop's late sample), s."""
    sweep: tuple[tuple[str, float, float], ...] = ()
    """The k1/z study's controllers: (what the row is, k1, z), one per distinct row."""
    simulation_flags: tuple[str, ...] = ()
    """The ``motorloop simulate`` flags of the study (reference, saturation, duration...)."""
    simulation_delay_s: float = 0.0
    """The loop delay of the study's simulations (dead time and computation), s."""
    measured_design: bool = False
    """Whether the report holds a design on the measured points alone (it may fail)."""
    corners: tuple[tuple[float, float], ...] = ()
    """The uncertainty set's (k0, a) corners, each a plant with the loop's dead time."""
    full_model: str = ""
    """The saved file of the second-order model the design is on (``motor.json``, or
    ``model.json`` with its comparison), or "" for a design on the first order: the
    design, the loop's margins and the verification are then that model's."""
    full_design_flags: tuple[str, ...] = ()
    """Flags the design on :attr:`full_model` adds (a motor file's implementation delay)."""
    pid: bool = False
    """Whether the report recommends a PID (``[design] controller = "pid"``), saved as
    :data:`PID_DESIGN_FILE`: its design, margins and verification are then the PID's, and
    4.5 and 4.6 the PI's (the ``design`` command's)."""


def _identify(r: ReproInputs) -> list[Command]:
    out = []
    if r.step is not None:
        out.append(
            Command(
                "identify_step",
                ("identify", "step", r.step.path, *r.step.flags, "--auto-sign"),
                "Identification table, step row (gain, pole, 95 % intervals, fit); the step "
                "figure.",
            )
        )
    if r.sines:
        paths = tuple(s.path for s in r.sines)
        flags = r.sines[0].flags
        out.append(
            Command(
                "identify_freq",
                ("identify", "freq", *paths, *flags, "--auto-sign"),
                "Table 1 (the gain of every sine) and the identification table's frequency row.",
            )
        )
        dead = "--fit-dead-time"  # a step refitted with its recommended dead time
        step_flags = () if r.step is None else tuple(f for f in r.step.flags if f != dead)
        if r.step is not None and step_flags == flags:
            fit = (dead,) if dead in r.step.flags else ()
            out.append(
                Command(
                    "identify_joint",
                    (
                        "identify",
                        "freq",
                        *paths,
                        *flags,
                        "--step",
                        r.step.path,
                        *fit,
                        "--auto-sign",
                    ),  # fmt: skip
                    "Identification table, joint row: the model the design uses (model.json).",
                )
            )
    return out


def _numbers(values: Mapping[str, float]) -> tuple[str, ...]:
    """Return ``{"--k0": 2.0, ...}`` as flags, each number at full precision."""
    return tuple(s for k, v in values.items() for s in (k, number(v)))


def _loop(r: ReproInputs, delay_s: float, *extra: str) -> tuple[str, ...]:
    values = {"--k0": r.k0, "--a": r.a, "--k1": r.k1, "--z": r.z, "--dead-time": delay_s}
    return ("margins", *_numbers(values), *extra)


def _sweep(r: ReproInputs) -> list[Command]:
    out = []
    for i, (row, k1, z) in enumerate(r.sweep):
        values = {
            "--k0": r.k0,
            "--a": r.a,
            "--k1": k1,
            "--z": z,
            "--dead-time": r.simulation_delay_s,
        }
        args = ("simulate", *_numbers(values))
        csv = f"{REPRO_FOLDER}/sweep_{i}.csv"
        out.append(
            Command(
                f"sweep_{i}",
                (*args, *r.simulation_flags, "--output", csv),
                f"The 4.5 table's row {row}: overshoot, peak time, u max (u min in {csv}); "
                "u is the change from the operating point where the report's runs start at one.",
            )
        )
    return out


def _corners(r: ReproInputs) -> list[Command]:
    out = []
    delay = r.delay_s + r.implementation_delay_s
    for i, (k0, a) in enumerate(r.corners):
        values = {"--k0": k0, "--a": a, "--k1": r.k1, "--z": r.z, "--dead-time": delay}
        out.append(
            Command(
                f"margins_corner_{i}",
                ("margins", *_numbers(values)),
                f"The uncertainty set's corner of gain {k0:.4g} (rad/s)/V and pole {a:.4g} "
                "rad/s: its phase and gain margins and its delay margin.",
            )
        )
    return out


def _measured(r: ReproInputs) -> list[Command]:
    if not r.sines:
        return []
    paths = tuple(s.path for s in r.sines)
    # The points are the plant alone: the implementation delay goes in the loop beside them.
    pi = ("--k1", number(r.k1), "--z", number(r.z), "--dead-time", number(r.implementation_delay_s))
    out = [
        Command(
            "margins_measured",
            ("margins", "--frd", *paths, *pi),
            "Compliance table: this design's phase margin on the measured points, with "
            "the implementation delay in the loop.",
        )
    ]
    if r.measured_design:
        # The design on the points takes the specs, not the model's safety slack; the
        # implementation delay joins the tolerated delay (the points carry none).
        flags = _without(r.design_flags, "--safety")
        i = flags.index("--tolerated-delay") + 1
        tolerated = float(flags[i]) + r.implementation_delay_s
        flags = (*flags[:i], number(tolerated), *flags[i + 1 :])
        out.append(
            Command(
                "design_measured",
                ("design", "--frd", *paths, *flags),
                "Compliance table: the data-driven design on the measured points alone.",
            )
        )
    return out


def _without(flags: tuple[str, ...], name: str) -> tuple[str, ...]:
    """Return ``flags`` without the flag ``name`` and its value."""
    if name not in flags:
        return flags
    i = flags.index(name)
    return flags[:i] + flags[i + 2 :]


def appendix_commands(r: ReproInputs) -> tuple[Command, ...]:
    """Return the commands that reproduce every table's and figure's numbers, in order.

    Parameters
    ----------
    r : ReproInputs
        The saved logs and the run's model, design and sample period.

    Returns
    -------
    tuple of Command
        Identification from the logs, the design from ``model.json`` (its model, its
        uncertainty set and its implementation delay), the margins of the designed loop
        (continuous with the whole loop delay, and sampled), and the verification with
        the design file over the model's uncertainty set.
    """
    t = r.sample_period_s
    commands = _identify(r)
    if r.pid:
        return (*commands, *_pid(r))
    if r.full_model:
        return (*commands, *_full(r))
    commands += [
        Command(
            "design",
            ("design", "--model", "model.json", *r.design_flags),
            "The controller's gain and zero, from model.json's model, uncertainty set and "
            "implementation delay.",
        ),
        Command(
            "margins",
            _loop(r, r.delay_s + r.implementation_delay_s),
            "The summary, the loop's Bode and Nyquist diagrams and design.m: phase and gain "
            "margins and the crossover of the loop with the identified dead time and the "
            "implementation delay; the delay study's delay margin beyond them.",
        ),
        Command(
            "margins_plant",
            _loop(r, r.delay_s),
            "The summary's margins without the implementation delay: K G with the "
            "identified dead time alone.",
        ),
        Command(
            "margins_sampled",
            _loop(
                r,
                r.delay_s,
                "--sample-time",
                number(t),
                "--computation-delay",
                number(r.computation_delay_s),
            ),
            "Compliance table: phase and delay margins of the sampled loop (Tustin, one "
            "sample late).",
        ),
        *_corners(r),
        *_sweep(r),
        *_measured(r),
        Command(
            "verify",
            (
                "verify",
                "--model",
                "model.json",
                "--design",
                "design.json",
                "--uncertainty",
                "model.json",
            ),
            "Compliance table: the worst value of every spec over the uncertainty set, "
            "with the design file's implementation delay.",
            check=True,
        ),
    ]
    return tuple(commands)


def _full(r: ReproInputs) -> list[Command]:
    """Return the design, margin and verification commands of a design on the full model.

    ``design --model`` on the saved second-order model (the path the report's design
    took), the loop's margins from the model and design files (their implementation
    delay), the sampled loop's, the verification on the nominal model (no box: the
    report states none for it); then the 4.5 and 4.6 studies, on the first-order model.
    """
    model, design = r.full_model, "design.json"
    t = r.sample_period_s
    files = ("--model", model, "--design", design)
    return [
        Command(
            "design",
            ("design", "--model", model, *r.design_flags, *r.full_design_flags),
            f"The controller's gain and zero, designed on the second-order model of {model}.",
        ),
        Command(
            "margins",
            ("margins", *files),
            "The summary, the loop's Bode and Nyquist diagrams: phase and gain margins and "
            "the crossover of the loop on the second-order model with the implementation delay.",
        ),
        Command(
            "margins_sampled",
            (
                "margins",
                *files,
                "--sample-time",
                number(t),
                "--computation-delay",
                number(r.computation_delay_s),
            ),  # fmt: skip
            "Compliance table: phase and delay margins of the sampled loop on the "
            "second-order model (Tustin, one sample late).",
        ),
        Command(
            "margins_first_order",
            _loop(r, r.delay_s + r.implementation_delay_s),
            "4.6's delay study: the delay margin of this controller on the identified "
            "first-order model, with the implementation delay.",
        ),
        *_sweep(r),
        *_measured(r),
        Command(
            "verify",
            ("verify", *files),
            "Compliance table: every spec of the design on the nominal second-order model, "
            "with the design file's implementation delay.",
            check=True,
        ),
    ]


def _pid(r: ReproInputs) -> list[Command]:
    """Return the commands of a report that recommends a PID.

    The PI (``design``: 4.5's and 4.6's controller), the PID by ``design --controller
    pid`` on the same model and flags, the PID loop's margins from the model file and
    :data:`PID_DESIGN_FILE` (continuous with the implementation delay, and sampled), the
    PI's delay margin for 4.6, the studies, and the PID's verification over the box.
    """
    model = r.full_model or "model.json"
    flags = (*r.design_flags, *r.full_design_flags)
    files = ("--model", model, "--design", PID_DESIGN_FILE)
    sampled = ("--sample-time", number(r.sample_period_s),
               "--computation-delay", number(r.computation_delay_s))  # fmt: skip
    box = () if r.full_model else ("--uncertainty", "model.json")
    return [
        Command("design", ("design", "--model", model, *flags),
                f"The lab's PI (4.5 and 4.6 study it), from {model}."),
        Command("design_pid", ("design", "--model", model, "--controller", "pid", *flags),
                "The PID the report recommends, with the PI optimum it is compared with: "
                "the controller section's gains and table."),
        Command("margins", ("margins", *files),
                "The summary, the loop's Bode and Nyquist diagrams: the PID loop's phase and "
                "gain margins and crossover, with the implementation delay."),
        Command("margins_sampled", ("margins", *files, *sampled),
                "Compliance table: phase and delay margins of the sampled PID loop "
                "(Tustin, one sample late)."),
        Command("margins_first_order", _loop(r, r.delay_s + r.implementation_delay_s),
                "4.6's delay study and design.m: the lab's PI on the first-order model, "
                "with the implementation delay."),
        *_sweep(r),
        Command("verify", ("verify", *files, *box),
                "Compliance table: every spec of the PID, worst over the uncertainty set, "
                "with the design file's implementation delay.", check=True),
    ]  # fmt: skip


#: The flags whose long numbers repeat between commands: named once in the listing.
_NAMED_FLAGS = {"--k0": "K0", "--a": "A", "--k1": "K1", "--z": "Z", "--dead-time": "TAU"}


@dataclass(frozen=True, slots=True)
class Listing:
    """The appendix's commands as printed: repeated numbers named once, ``--json`` implied."""

    variables: tuple[tuple[str, str], ...]
    """(name, value): each number that more than one command passes, at full precision."""
    lines: tuple[tuple[str, str], ...]
    """(command name, the command with ``$NAME`` for those numbers, without ``--json``)."""

    def expanded(self, line: str) -> str:
        """Return ``line`` with its ``$NAME`` replaced by the numbers (longest names first)."""
        for name, value in sorted(self.variables, key=lambda v: -len(v[0])):
            line = line.replace(f"${name}", value)
        return line


def compact_listing(commands: Sequence[Command]) -> Listing:
    """Return the commands as the appendix prints them, compactly.

    A number that two or more commands pass to the same flag (``--k0``, ``--a``, ``--k1``,
    ``--z``, ``--dead-time``) is printed once, as ``K0=16.59...``, and the commands say
    ``--k0 $K0``; a second value of the same flag is ``K0_2``, and so on. ``--json``, which
    every command takes, is left out. :meth:`Listing.expanded` gives back each command.
    """
    seen: dict[tuple[str, str], int] = {}
    for c in commands:
        for flag, value in zip(c.args, c.args[1:], strict=False):
            if flag in _NAMED_FLAGS:
                seen[(flag, value)] = seen.get((flag, value), 0) + 1
    names: dict[tuple[str, str], str] = {}
    for (flag, value), count in seen.items():
        if count < 2:
            continue
        base = _NAMED_FLAGS[flag]
        n = sum(1 for f, _ in names if f == flag)
        names[(flag, value)] = base if n == 0 else f"{base}_{n + 1}"
    lines = []
    for c in commands:
        args = list(c.args)
        for i in range(len(args) - 1):
            name = names.get((args[i], args[i + 1]))
            if name is not None:
                args[i + 1] = f"${name}"
        lines.append((c.name, _join(args)))
    variables = tuple((name, value) for (_, value), name in names.items())
    return Listing(variables, tuple(lines))


def _join(args: Sequence[str]) -> str:
    """Return ``motorloop args...`` quoted for the shell, a ``$NAME`` left unquoted."""
    return " ".join(
        ["motorloop", *(a if a.startswith("$") and a[1:].replace("_", "").isalnum()
                        else shlex.quote(a) for a in args)]
    )  # fmt: skip
