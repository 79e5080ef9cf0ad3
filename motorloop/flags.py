"""The command line's shared flag rules: enum choices and deprecated spellings.

One spelling per idea across commands (``docs/cli-contract.md``). An option whose values
are an enum's takes its choices from the enum (:func:`enum_choice`); a flag that was
renamed keeps its old spelling as a hidden alias (:func:`deprecated_alias`) that still
works but prints one line on stderr, so that existing scripts do not break. Only
``argparse`` is imported, so ``motorloop --help`` stays instant.

Examples
--------
>>> import argparse, enum
>>> class Colour(enum.StrEnum):
...     RED = "red"
>>> parser = argparse.ArgumentParser()
>>> _ = parser.add_argument("--colour", **enum_choice(Colour), default=Colour.RED)
>>> deprecated_alias(parser, "--color", "--colour", dest="colour")
>>> parser.parse_args(["--colour", "red"]).colour is Colour.RED
True
"""

from __future__ import annotations

import argparse
import sys
from argparse import ArgumentParser, Namespace
from collections.abc import Callable, Iterable, Sequence
from enum import Enum
from typing import Any

__all__ = [
    "enum_choice",
    "discretisation_choice",
    "deprecated_alias",
    "warn_deprecated",
    "OptionAction",
    "refuse_without",
    "SPELLINGS",
    "DEPRECATED",
    "deprecation_notices",
    "forget_notices",
    "add_controller_flags",
    "controller_flags_given",
    "controller_from_flags",
    "PI_FLAGS",
    "PID_FLAGS",
]

#: The lab's PI by its gains (dest names), and the PID's gains and setpoint weights.
PI_FLAGS = ("k1", "z")
PID_FLAGS = ("kp", "ki", "kd", "tf", "setpoint_weight_p", "setpoint_weight_d")


def warn_deprecated(old: str, new: str) -> None:
    """Print the one deprecation line for the old spelling ``old`` of ``new``."""
    sys.stderr.write(f"motorloop: {old} is deprecated; use {new}\n")


def enum_choice(
    kind: type[Enum], *, only: Iterable[Enum] | None = None, aliases: Sequence[str] = ()
) -> dict[str, Any]:
    """Return ``add_argument`` keywords whose choices are the enum's values.

    Parameters
    ----------
    kind : Enum subclass
        The enum; a value parses to its member (``kind(text)``).
    only : iterable of members, optional
        The members this option accepts (default: all).
    aliases : sequence of str
        Old spellings the enum also accepts (its ``_missing_``): they still parse, with
        one deprecation line on stderr.

    Returns
    -------
    dict
        ``type`` (the parser, which rejects any other value with the list of choices)
        and ``metavar`` (the choices, for the help).
    """
    members = tuple(kind if only is None else only)
    values = [str(m.value) for m in members]
    old = set(aliases)

    def parse(text: str) -> Enum:
        if text in old:
            member = kind(text)
            # Printed by a OneLineParser once its parse succeeds (see ``deferred``).
            parse.deferred.append((repr(text), repr(str(member.value))))  # type: ignore[attr-defined]
            return member
        if text not in values:
            raise argparse.ArgumentTypeError(
                f"invalid choice {text!r} (choose from {', '.join(values)})"
            )
        return kind(text)

    parse.__name__ = kind.__name__
    parse.deferred = []  # type: ignore[attr-defined]
    return {"type": parse, "metavar": "{" + ",".join(values) + "}"}


def deprecation_notices(parser: argparse.ArgumentParser, namespace: argparse.Namespace) -> list:
    """Return (and forget) the (old, new) spellings a parse used: flags, then values.

    A flag's notice waits in the namespace (:data:`DEPRECATED`), an old enum value's in
    its parser (:func:`enum_choice`); a parser that defers them prints them once its
    parse has succeeded, so that a refusal stays one line.
    """
    notices = list(namespace.__dict__.pop(DEPRECATED, []))
    for action in parser._actions:
        pending = getattr(action.type, "deferred", None)
        if pending:
            notices += pending
            pending.clear()
    return notices


def forget_notices(parser: argparse.ArgumentParser) -> None:
    """Drop the old enum values' notices left by an earlier, failed parse."""
    for action in parser._actions:
        pending = getattr(action.type, "deferred", None)
        if pending:
            pending.clear()


def deprecated_alias(
    parser: Any,
    old: str,
    new: str,
    *,
    dest: str,
    flag: bool = False,
    type: Callable[[str], Any] | None = None,  # noqa: A002 - argparse's own keyword
) -> None:
    """Accept ``old`` as a hidden spelling of ``new``, storing into ``dest``.

    Parameters
    ----------
    parser : ArgumentParser or argument group
        Where ``new`` was added (add ``new`` first: its default wins).
    old, new : str
        The old and the current option strings.
    dest : str
        The destination both share.
    flag : bool
        ``old`` takes no value (``store_true``).
    type : callable, optional
        The value's parser (that of ``new``).

    Giving both spellings with different values is a conflict, refused in one line
    naming both (``--delay 0.1 and --dead-time 0.2 are two spellings of --dead-time``);
    with the same value it is accepted, with the deprecation line.
    """
    _track_spellings(parser, new)
    parser.add_argument(
        old,
        dest=dest,
        nargs=0 if flag else None,
        type=None if flag else type,
        default=argparse.SUPPRESS,
        help=argparse.SUPPRESS,
        action=_Deprecated,
        new=new,
    )


def refuse_without(
    args: argparse.Namespace, anchor: str, dependents: Sequence[str], *, what: str
) -> None:
    """Refuse a flag given without the flag it qualifies, in one line naming both.

    ``dependents`` are flags whose default is None (so "given" is "not None"), e.g.
    ``--computation-delay`` qualifies ``--sample-time``: without it, it would be
    silently ignored.

    Raises
    ------
    ParameterError
        ``--computation-delay applies to the sampled loop: give --sample-time T, or drop
        --computation-delay``.
    """
    from motorloop.errors import ParameterError

    if _value(args, anchor) is not None:
        return
    for flag in dependents:
        if _value(args, flag) is not None:
            raise ParameterError(f"{flag} applies to {what}: give {anchor} with it, or drop {flag}")


def _value(args: argparse.Namespace, flag: str) -> Any:
    return getattr(args, flag.lstrip("-").replace("-", "_"), None)


def discretisation_choice() -> dict[str, Any]:
    """Return ``add_argument`` keywords of a loop's ``--discretisation`` (default tustin).

    The rules a loop that runs in real time can run (``Discretisation`` but the
    simulator's ``continuous``); ``backward`` is the old spelling of ``backward_euler``.
    """
    from motorloop.discretisation import Discretisation

    rules = (Discretisation.TUSTIN, Discretisation.BACKWARD_EULER, Discretisation.ZOH)
    return {
        "default": Discretisation.TUSTIN,
        "help": "the discrete PI's integrator rule (default tustin)",
        **enum_choice(Discretisation, only=rules, aliases=("backward",)),
    }


#: Namespace attribute (removed after parsing): dest -> {option string: value stored}.
SPELLINGS = "_motorloop_spellings"
#: Namespace attribute (removed after parsing): the (old, new) spellings used, for a parser
#: with ``defers_deprecations`` to print once the parse succeeds.
DEPRECATED = "_motorloop_deprecated"


def _note_spelling(
    parser: argparse.ArgumentParser, namespace: argparse.Namespace, dest: str, option: str
) -> None:
    """Record the value ``option`` stored in ``dest``; refuse another spelling's other value."""
    value = getattr(namespace, dest, None)
    given: dict[str, dict[str, Any]] = namespace.__dict__.setdefault(SPELLINGS, {})
    seen = given.setdefault(dest, {})
    for other, before in seen.items():
        if other != option and before != value:
            parser.error(
                f"{other} {_shown(before)} and {option} {_shown(value)} are two spellings of "
                f"one flag with different values; give it once"
            )
    seen[option] = value


def _shown(value: Any) -> str:
    if isinstance(value, Enum):
        return str(value.value)
    return "" if value is True else str(value)


class OptionAction(argparse.Action):
    """An argparse action told the spelling it was given as: a subclass writes :meth:`take`."""

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: Any,
        option_string: str | None = None,
    ) -> None:
        """Call :meth:`take` with the spelling used."""
        self.take(parser, namespace, values, option_string or self.option_strings[0])

    def take(self, parser: ArgumentParser, namespace: Namespace, values: Any, option: str) -> None:
        """Act on ``values`` given as ``option`` (the spelling used, or the first).

        By default: what the next action class in the MRO does (an argparse action this
        is mixed into ahead of, as :func:`_track_spellings` does).
        """
        super().__call__(parser, namespace, values, option)


class _Spelled(OptionAction):
    """Mixin of the current spelling's action: record its value (see ``_note_spelling``).

    A command's own action class may store elsewhere (``identify --output COL`` is the
    old speed column): its value is recorded only when it replaced the one in ``dest``.
    """

    def take(self, parser: ArgumentParser, namespace: Namespace, values: Any, option: str) -> None:
        before = getattr(namespace, self.dest, None)
        super().take(parser, namespace, values, option)
        own = type(self).__bases__[1].__module__ == "argparse"
        if own or getattr(namespace, self.dest, None) is not before:
            _note_spelling(parser, namespace, self.dest, option)


def _track_spellings(parser: Any, new: str) -> None:
    """Make the action of ``new`` record what it stores, for :func:`_note_spelling`."""
    action = parser._option_string_actions.get(new)
    if action is None or isinstance(action, _Spelled):
        return
    action.__class__ = type(f"Spelled{type(action).__name__}", (_Spelled, type(action)), {})


class _Deprecated(OptionAction):
    """Store the value (or True) and print one deprecation line."""

    def __init__(self, option_strings: Sequence[str], dest: str, new: str, **kwargs: Any):
        super().__init__(option_strings, dest, **kwargs)
        self.new = new

    def take(self, parser: ArgumentParser, namespace: Namespace, values: Any, option: str) -> None:
        setattr(namespace, self.dest, True if self.nargs == 0 else values)
        _note_spelling(parser, namespace, self.dest, option)
        if getattr(parser, "defers_deprecations", False):
            # Printed once the parse succeeds: a refusal stays one line.
            namespace.__dict__.setdefault(DEPRECATED, []).append((option, self.new))
        else:
            warn_deprecated(option, self.new)


def add_controller_flags(parser: Any, *, weights: bool = True) -> None:
    """Add the controller's gains: ``--k1 --z`` (the lab's PI) or ``--kp --ki --kd --tf``.

    ``weights`` adds the PID's setpoint weights ``--setpoint-weight-p`` (b) and
    ``--setpoint-weight-d`` (c), for the commands that simulate the reference path.
    Each flag's range is its field's (``PIController.BOUNDS``, ``PIDController.BOUNDS``).
    """
    from motorloop.controller import PIController
    from motorloop.pid import PIDController

    pi, pid = PIController.BOUNDS, PIDController.BOUNDS
    group = parser.add_argument_group("controller (the lab's PI, or a PID)")
    group.add_argument("--k1", type=pi["k1"].arg(), help="PI integral gain V/rad")
    group.add_argument("--z", type=pi["z"].arg(), help="PI zero rad/s")
    for name, text in (
        ("kp", "PID proportional gain V s/rad"),
        ("ki", "PID integral gain V/rad"),
        ("kd", "PID derivative gain V s^2/rad (default 0)"),
        ("tf", "PID derivative filter time constant s (default 0: ideal)"),
    ):
        group.add_argument(f"--{name}", type=pid[name].arg(), help=text)
    if weights:
        for flag, field, text in (
            ("p", "b", "PID setpoint weight b on kp, 0 to 1 (default 1)"),
            ("d", "c", "PID setpoint weight c on kd, 0 to 1 (default 0: on the measurement)"),
        ):
            group.add_argument(f"--setpoint-weight-{flag}", type=pid[field].arg(), help=text)


def controller_flags_given(args: argparse.Namespace) -> list[str]:
    """Return the controller flags given, as the user spelled them."""
    names = [n for n in (*PI_FLAGS, *PID_FLAGS) if getattr(args, n, None) is not None]
    return [f"--{n.replace('_', '-')}" for n in names]


def controller_from_flags(args: argparse.Namespace) -> Any:
    """Return the controller the gain flags give (None when none is given).

    Raises
    ------
    ParameterError
        On a mix of the PI's and the PID's flags, or a controller given in part.
    """
    from motorloop.errors import ParameterError

    pi = [n for n in PI_FLAGS if getattr(args, n, None) is not None]
    pid = [n for n in PID_FLAGS if getattr(args, n, None) is not None]
    if pi and pid:
        raise ParameterError(
            "give one controller: the PI as --k1 --z, or the PID as --kp --ki [--kd --tf], not both"
        )
    if pi:
        if len(pi) != 2:
            raise ParameterError("--k1 and --z go together (the lab's PI)")
        from motorloop.controller import PIController

        return PIController(args.k1, args.z)
    if not pid:
        return None
    if args.kp is None or args.ki is None:
        raise ParameterError("a PID needs --kp and --ki (--kd, --tf and the weights are optional)")
    from motorloop.pid import PIDController

    b, c = getattr(args, "setpoint_weight_p", None), getattr(args, "setpoint_weight_d", None)
    return PIDController(
        kp=args.kp,
        ki=args.ki,
        kd=0.0 if args.kd is None else args.kd,
        tf=0.0 if args.tf is None else args.tf,
        b=1.0 if b is None else b,
        c=0.0 if c is None else c,
    )
