"""The ``motorloop`` command line.

Each subcommand lives in its own module, named in :data:`COMMANDS`, with two functions:
``configure(parser)`` adds its arguments and ``run(args) -> int`` does the work. Only
the chosen subcommand's module is imported, and none of them imports a heavy library
at module level, so ``motorloop --help`` answers at once.

Exit status: 0 on success, 1 when a check ran and failed (e.g. ``verify``), 2 on bad
input (one line on stderr, no traceback unless ``--debug``), 128 + the signal's number
when a stop signal ends it: 130 on Ctrl-C (SIGINT), 143 on SIGTERM
(:mod:`motorloop.interrupts`, the one rule every command follows).
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import warnings
from collections.abc import Sequence
from typing import Any, NoReturn

from motorloop._version import __version__
from motorloop.errors import (
    EXIT_BAD_INPUT,
    EXIT_FAILED_CHECK,
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_OK,
    MotorloopError,
    SolverError,
)

__all__ = [
    "COMMANDS",
    "main",
    "emit",
    "OneLineParser",
    "common_options",
    "EXIT_OK",
    "EXIT_FAILED_CHECK",
    "EXIT_BAD_INPUT",
    "EXIT_INTERNAL",
    "EXIT_INTERRUPTED",
]

#: name -> (module, one-line help). Keep the modules light at import time.
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("motorloop.app.demo", "run the whole pipeline on the embedded simulated lab motor"),
    "derive": ("motorloop.derivation.cli_derive", "derive the model and the loop formulas"),
    "init": ("motorloop.reports.cli_init", "write a commented motorloop.toml project template"),
    "report": ("motorloop.reports.cli_report", "validate a project file and build its lab report"),
    "identify": ("motorloop.identify.cli_identify", "fit k0, a (dead time) to step or sine data"),
    "plan": ("motorloop.identify.cli_plan", "plan the frequency-response experiment (guide 3.4)"),
    "experiment": ("motorloop.plant.cli_experiment", "run a step, sine or sweep on a plant"),
    "run": ("motorloop.plant.cli_run", "close the loop on a plant (host- or device-side)"),
    "emulator": ("motorloop.plant.cli_emulator", "serve the simulated motor as a serial device"),
    "margins": ("motorloop.verify.cli_margins", "gain, phase and delay margins of a loop"),
    "simulate": ("motorloop.verify.cli_simulate", "simulate the PI loop; print step metrics"),
    "verify": ("motorloop.verify.cli_verify", "check a design's specs over plant uncertainty"),
    "design": ("motorloop.optimize.cli_design", "synthesise the PI's k1, z against the specs"),
    "studio": ("motorloop.studio.cli_studio", "live scope, knobs and loop shaping in a browser"),
    "fleet": ("motorloop.fleet.cli_fleet", "identify, design and verify a fleet of motors on Dask"),
}


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line and exit status 2.

    A deprecated spelling's line (:func:`motorloop.flags.deprecated_alias`) is printed
    once the parse succeeds, so that a refusal (e.g. two spellings with different
    values) is still the one line.
    """

    defers_deprecations = True

    def parse_known_args(  # type: ignore[override]
        self, args: Sequence[str] | None = None, namespace: argparse.Namespace | None = None
    ) -> tuple[argparse.Namespace, list[str]]:
        """Parse; print the deprecation lines, and drop what :mod:`motorloop.flags` noted."""
        from motorloop.flags import (
            SPELLINGS,
            deprecation_notices,
            forget_notices,
            warn_deprecated,
        )

        forget_notices(self)
        parsed, extras = super().parse_known_args(args, namespace)
        parsed.__dict__.pop(SPELLINGS, None)
        for old, new in deprecation_notices(self, parsed):
            warn_deprecated(old, new)
        return parsed, extras

    def error(self, message: str) -> NoReturn:
        """Print one line naming the problem and where to look, then exit 2."""
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def common_options(*, nested: bool = False) -> OneLineParser:
    """Return a parent parser with ``--json`` and ``--debug``.

    Pass ``nested=True`` for a sub-subcommand (``identify step``): its defaults are then
    suppressed, so a flag given before the nested command (``identify --json step``) is
    not overwritten by the nested parser's default.
    """
    common = OneLineParser(add_help=False)
    common.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    common.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    if nested:
        for action in common._actions:
            action.default = argparse.SUPPRESS
    return common


def build_parser(selected: str | None = None) -> OneLineParser:
    """Return the parser; only the ``selected`` subcommand's arguments are configured.

    With a command selected, the other commands get no subparser at all: the parse only
    enters the selected one, and building fifteen parsers (each translating its help
    strings through gettext) was a third of a cold ``design``'s own time.
    """
    parser = OneLineParser(
        prog="motorloop",
        description="Design engine for DC-motor speed control: derive, identify, design, "
        "verify, run and report.",
    )
    parser.add_argument("--version", action="version", version=f"motorloop {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    for name, (module, help_text) in COMMANDS.items():
        if selected is not None and name != selected:
            continue
        child = sub.add_parser(
            name, help=help_text, description=help_text, parents=[common_options()]
        )
        if name == selected:
            importlib.import_module(module).configure(child)
    return parser


def emit(args: argparse.Namespace, payload: dict[str, Any], human: str) -> None:
    """Print ``payload`` as one JSON object with ``--json``, else the human text."""
    from motorloop.serialize import jsonable

    if getattr(args, "json", False):
        sys.stdout.write(json.dumps(jsonable(payload), allow_nan=False) + "\n")
    else:
        sys.stdout.write(human.rstrip("\n") + "\n")
    sys.stdout.flush()


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line and return the exit status.

    Bad input (a :class:`MotorloopError`, or the OS refusing a path the user gave) is
    one line on stderr and exit 2, with ``--debug`` too (it only adds the traceback).
    Warnings from libraries never reach the terminal unless ``--debug`` is given.
    """
    arguments = list(sys.argv[1:] if argv is None else argv)
    selected = next((a for a in arguments if not a.startswith("-")), None)
    parser = build_parser(selected if selected in COMMANDS else None)
    args = parser.parse_args(arguments)
    debug = bool(getattr(args, "debug", False)) or "--debug" in arguments
    if args.command is None:
        parser.print_help()
        return EXIT_BAD_INPUT
    from motorloop.interrupts import stop_on_signals

    # A real process (argv None) ignores the rest of a signal storm once stopping.
    with stop_on_signals(keep_after_stop=argv is None):
        return _run(args, debug)


def _run(args: argparse.Namespace, debug: bool) -> int:
    """Run the chosen command; turn what it raises into its one line and exit status."""
    from motorloop.interrupts import exit_status

    try:
        with warnings.catch_warnings():
            if not debug:
                warnings.simplefilter("ignore")
            return int(importlib.import_module(COMMANDS[args.command][0]).run(args) or EXIT_OK)
    except SolverError as err:  # a check ran and failed: not bad input
        return _failed_check(args.command, str(err), debug)
    except MotorloopError as err:
        return _bad_input(args.command, str(err), debug)
    except KeyboardInterrupt as err:
        sys.stderr.write(f"motorloop {args.command}: {err or 'interrupted'}\n")
        return exit_status(err)
    except OSError as err:
        if err.filename is None:
            return _internal(args.command, err, debug)
        return _bad_input(args.command, _path_message(err), debug)
    except Exception as err:
        return _internal(args.command, err, debug)


def _bad_input(command: str, message: str, debug: bool) -> int:
    if debug:
        import traceback

        traceback.print_exc()
    sys.stderr.write(f"motorloop {command}: error: {' '.join(message.split())}\n")
    return EXIT_BAD_INPUT


def _failed_check(command: str, message: str, debug: bool) -> int:
    if debug:
        import traceback

        traceback.print_exc()
    sys.stderr.write(f"motorloop {command}: failed: {' '.join(message.split())}\n")
    return EXIT_FAILED_CHECK


def _path_message(err: OSError) -> str:
    """One line for an OS error on a path the user gave: the path, the reason, the fix."""
    reason = (err.strerror or type(err).__name__).lower()
    return f"{err.filename}: {reason}; check the path"


def _internal(command: str, err: BaseException, debug: bool) -> int:
    if debug:
        raise err
    sys.stderr.write(
        f"motorloop {command}: internal error: {type(err).__name__}: {' '.join(str(err).split())} "
        "(rerun with --debug for a traceback, and please report it)\n"
    )
    return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
