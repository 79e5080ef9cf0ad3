"""``motorloop identify``: the model from a step log or frequency-response data.

::

    motorloop identify step FILE [--time COL --input COL --speed COL] [--amplitude V]
                                 [--fit-dead-time] [-o model.json] --json
    motorloop identify freq FILE... --freq-unit rad/s|Hz [--amplitude V] [--step LOG]
                                 [-o model.json] --json

Both print one JSON object (with ``--json``) holding at least k0, a, delay_s, offset,
ci95, fit_percent and method, and write the same document to ``-o`` (JSON, or TOML
for a ``.toml`` name). Nothing heavy is imported until a subcommand runs.
"""

from __future__ import annotations

import argparse
from argparse import ArgumentParser, Namespace
from typing import Any

from motorloop.cli import OneLineParser, common_options, emit
from motorloop.errors import EXIT_BAD_INPUT, EXIT_OK
from motorloop.flags import OptionAction, deprecated_alias, warn_deprecated
from motorloop.validate import Bound

#: The range of --amplitude (a step height or sine amplitude, V; 0 identifies nothing).
AMPLITUDE_V = Bound(-1e3, 1e3, unit="V")
#: The range of identify freq's --amplitude: a sine's amplitude is its peak, > 0.
SINE_AMPLITUDE_V = Bound(0.0, 1e3, unit="V", low_open=True)

__all__ = ["configure", "run"]


def _channels(p: argparse.ArgumentParser) -> None:
    p.add_argument("--time", metavar="COL", help="time column: name or 1-based index")
    p.add_argument(
        "--input",
        metavar="COL",
        help="input (voltage) column; for .mat a signal label or 1-based index",
    )
    p.add_argument(
        "--speed",
        metavar="COL",
        help="speed (output) column; for .mat a signal label or 1-based index",
    )
    for channel, example in (("time", "s, ms, us"), ("input", "V, mV"), ("speed", "rad/s, rpm")):
        p.add_argument(
            f"--{channel}-unit",
            metavar="UNIT",
            help=f"unit of the {channel} column ({example}...; default: from its header, else SI)",
        )
    deprecated_alias(p, "--output-unit", "--speed-unit", dest="speed_unit")
    p.add_argument(
        "--counts-per-rev",
        type=float,
        metavar="N",
        help="encoder counts per revolution, for a speed in counts or counts/s",
    )
    sign = p.add_mutually_exclusive_group()
    sign.add_argument(
        "--invert", action="store_true", help="negate the speed (inverted tachometer)"
    )
    sign.add_argument(
        "--auto-sign", action="store_true", help="negate an inverted speed and report it"
    )
    p.add_argument(
        "-o",
        "--output",
        metavar="MODEL",
        action=_OutputOrOldColumn,
        help="write the model file (.json or .toml)",
    )
    deprecated_alias(p, "--out", "--output", dest="output")


class _OutputOrOldColumn(OptionAction):
    """``-o/--output FILE``; ``--output COL`` (no .json/.toml) is the old speed column."""

    def take(self, parser: ArgumentParser, namespace: Namespace, values: Any, option: str) -> None:
        if option == "--output" and not str(values).lower().endswith((".json", ".toml")):
            warn_deprecated("--output COL (the speed column)", "--speed COL")
            namespace.speed = values
        else:
            namespace.output = values


def _fit_dead_time(p: argparse.ArgumentParser, help_text: str) -> None:
    p.add_argument("--fit-dead-time", action="store_true", help=help_text)
    deprecated_alias(p, "--dead-time", "--fit-dead-time", dest="fit_dead_time", flag=True)


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the ``step`` and ``freq`` subcommands."""
    sub = parser.add_subparsers(dest="identify_command", metavar="KIND", parser_class=OneLineParser)
    step = sub.add_parser(
        "step",
        help="fit k0, a (and dead time) to a step log",
        parents=[common_options(nested=True)],
    )
    step.add_argument("file", metavar="FILE", help="CSV/TSV, .mat (Simulink ScopeData) or .npz log")
    _channels(step)
    step.add_argument(
        "--amplitude",
        type=AMPLITUDE_V.arg(),
        metavar="V",
        help="step amplitude, V (default: from the input)",
    )
    step.add_argument(
        "--step-time",
        type=float,
        metavar="S",
        help="step time when the input does not show it; at or before the first row is fine "
        "(the record then starts mid-transient); default: the onset read from the output",
    )
    _fit_dead_time(step, "also fit a dead time")
    level = step.add_mutually_exclusive_group()
    level.add_argument("--no-offset", action="store_true", help="fix the output offset at 0")
    level.add_argument(
        "--fit-offset",
        action="store_true",
        help="fit the output at the step as an offset, also when the record starts after "
        "the step (default: fitted when rows before the step show it, else at rest, 0)",
    )
    level.add_argument(
        "--initial-speed",
        type=Bound(-1e9, 1e9).arg(),  # in the column's unit; checked against the output too
        metavar="W",
        help="the output at the step, in the speed column's unit, when the motor was "
        "already turning (default: at rest, 0)",
    )
    step.add_argument(
        "--method",
        choices=("auto", "step", "oe"),
        default="auto",
        help="step fit, output-error fit (any input), or auto: oe unless the input is one step",
    )
    step.add_argument(
        "--window", metavar="START:END", help="fit only this time range, s (either side optional)"
    )
    step.add_argument(
        "--compare-models",
        action="store_true",
        help="also fit FOPDT and second order, compare by BIC and residual whiteness",
    )
    step.add_argument(
        "--segments", action="store_true", help="also fit each input step on its own (spread)"
    )
    static = sub.add_parser(
        "static",
        help="static map of a staircase log: dead zone, Coulomb friction, small-signal gain",
        parents=[common_options(nested=True)],
    )
    static.add_argument(
        "file", metavar="FILE", help="staircase log (motorloop experiment staircase)"
    )
    _channels(static)
    static.add_argument("--window", metavar="START:END", help="use only this time range, s")
    freq = sub.add_parser(
        "freq",
        help="fit k0, a (and delay) to frequency-response data",
        parents=[common_options(nested=True)],
    )
    freq.add_argument(
        "files", nargs="+", metavar="FILE", help="frequency tables (CSV) and/or sine-response logs"
    )
    freq.add_argument(
        "--freq-unit",
        metavar="UNIT",
        help="unit of table frequencies: Hz or rad/s (mandatory unless a column name says it)",
    )
    _channels(freq)
    freq.add_argument(
        "--amplitude",
        type=SINE_AMPLITUDE_V.arg(),
        metavar="V",
        help="input amplitude when only output amplitudes are known",
    )
    freq.add_argument(
        "--settle", type=float, metavar="S", help="transient to skip in each sine log, s"
    )
    freq.add_argument(
        "--no-phase", action="store_true", help="ignore the phase (fit magnitude only)"
    )
    freq.add_argument(
        "--step", metavar="LOG", help="also fit this step log jointly and compare the estimates"
    )
    _fit_dead_time(freq, "fit a dead time in the --step log")


def run(args: argparse.Namespace) -> int:
    """Run ``identify step`` or ``identify freq``."""
    if args.identify_command is None:
        import sys

        sys.stderr.write(
            "motorloop identify: error: choose step or freq (see motorloop identify --help)\n"
        )
        return EXIT_BAD_INPUT
    if args.output:
        from motorloop.fileio import check_output_file

        check_output_file(args.output)
    if args.identify_command == "static":
        return _static(args)
    extra: dict[str, Any] = {}
    if args.identify_command == "step":
        choice = _step(args)
        fit, extra = choice.fit, {"method_choice": choice.reason}
        step = getattr(choice.fit, "step", None)  # an output-error fit has none
        extra |= _step_extras(args, choice.fit.record, getattr(step, "source", None))
    else:
        fit = _freq(args)
    from motorloop.identify.modelfile import model_document, write_model

    doc = model_document(fit, extra=extra)
    if args.output:
        write_model(fit, args.output, extra=extra)
        doc["model_file"] = str(args.output)
    emit(args, doc, _human(doc))
    return EXIT_OK


def _step_extras(
    args: argparse.Namespace, record, step_source: str | None = None
) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if args.compare_models and step_source not in (None, "input"):
        from motorloop.errors import DataError

        raise DataError(
            f"{record.provenance.source}: --compare-models simulates each candidate from the "
            "input column, which shows no step in this log (the step is --amplitude); drop "
            "--compare-models, or log the input from before the step"
        )
    if args.compare_models:
        from motorloop.identify.adequacy import compare_models

        out["models"] = compare_models(record).to_dict()
    if args.segments:
        from motorloop.identify.segments import fit_segments

        out["segments"] = fit_segments(record, dead_time=args.fit_dead_time).to_dict()
    return out


def _read(args: argparse.Namespace, path: str):
    from motorloop.identify.importers import read_record
    from motorloop.identify.timefit import parse_window, window_record

    record = read_record(
        path, channels=_channel_map(args), invert=args.invert, units=_unit_map(args)
    )
    if getattr(args, "window", None):
        record = window_record(record, parse_window(args.window))
    return record


def _static(args: argparse.Namespace) -> int:
    import json

    from motorloop.fileio import write_text_atomic
    from motorloop.identify.staticmap import fit_static_map
    from motorloop.serialize import jsonable

    smap = fit_static_map(_read(args, args.file))
    doc = jsonable(smap.to_dict())
    lo, hi = smap.ci95["gain"]
    dlo, dhi = smap.ci95["dead_zone_v"]
    lines = [
        f"static map of {args.file}: w = k (u - d sign u) above the dead zone",
        f"  k (small-signal gain) = {smap.gain:.5g} (rad/s)/V   95 % CI [{lo:.4g}, {hi:.4g}]",
        f"  d (dead zone, Coulomb friction) = {smap.dead_zone_v:.4g} V   95 % CI "
        f"[{dlo:.4g}, {dhi:.4g}]",
        f"  a step of 2 V from rest sees k0 = {smap.large_signal_gain(2.0):.5g} (rad/s)/V",
    ]
    lines += [
        f"  {u:8.4g} V -> {w:10.4g} rad/s{'' if m else '  (still)'}"
        for u, w, m in zip(smap.levels_v, smap.speed, smap.moving, strict=True)
    ]
    if args.output:
        write_text_atomic(args.output, json.dumps(doc, indent=2, allow_nan=False) + "\n")
        doc["output_file"] = str(args.output)
        lines.append(f"  wrote {args.output}")
    emit(args, doc, "\n".join(lines))
    return EXIT_OK


def _channel_map(args: argparse.Namespace):
    from motorloop.identify.importers import ChannelMap

    return ChannelMap(time=args.time, input=args.input, output=args.speed)


def _unit_map(args: argparse.Namespace):
    from motorloop.identify.units import UnitMap

    return UnitMap(
        time=args.time_unit,
        input=args.input_unit,
        output=args.speed_unit,
        counts_per_rev=args.counts_per_rev,
    )


def _time_fit(
    args: argparse.Namespace,
    path: str,
    amplitude: float | None,
    step_time: float | None,
    method: str = "step",
):
    from motorloop.identify.timefit import fit_time_record

    record = _read(args, path)
    initial = getattr(args, "initial_speed", None)
    offset = (
        True
        if getattr(args, "fit_offset", False)
        else False
        if getattr(args, "no_offset", False) or initial is not None
        else None
    )
    return fit_time_record(
        record,
        method=method,  # type: ignore[arg-type]
        dead_time=args.fit_dead_time,
        offset=offset,
        initial_output=0.0 if initial is None else _speed_si(args, record, initial),
        amplitude_v=amplitude,
        step_time_s=step_time,
        sign="auto" if args.auto_sign else "strict",
    )


def _speed_si(args: argparse.Namespace, record, value: float) -> float:
    """Convert ``--initial-speed`` from the speed column's unit (as it was read) to SI."""
    import math

    from motorloop.errors import DataError
    from motorloop.identify.units import channel_unit

    if not math.isfinite(value):
        raise DataError(f"--initial-speed {value:g}: give a finite speed")
    column = record.provenance.columns.get("output", "")
    unit = channel_unit("output", column, args.speed_unit, args.counts_per_rev)
    return value * unit.factor  # in the sense of the fitted output (after --invert)


def _step_fit(
    args: argparse.Namespace, path: str, amplitude: float | None, step_time: float | None
):
    return _time_fit(args, path, amplitude, step_time).fit


def _step(args: argparse.Namespace):
    return _time_fit(args, args.file, args.amplitude, args.step_time, args.method)


def _freq(args: argparse.Namespace):
    from motorloop.identify.freqdata import (
        FreqUnit,
        frequency_data_from_logs,
        from_points,
        is_table,
        read_frequency_table,
    )
    from motorloop.identify.freqfit import fit_frequency

    unit = FreqUnit.parse(args.freq_unit)
    tables = [f for f in args.files if is_table(f)]
    logs = [f for f in args.files if f not in tables]
    parts = [
        read_frequency_table(f, unit=unit, amplitude_v=args.amplitude, units=_unit_map(args))
        for f in tables
    ]
    if logs:
        parts.append(
            frequency_data_from_logs(
                logs,
                channels=_channel_map(args),
                amplitude_v=args.amplitude,
                invert=args.invert,
                units=_unit_map(args),
                settle_s=args.settle,
                sign="auto" if args.auto_sign else "strict",
                partial=bool(tables),
            )
        )
    data = parts[0] if len(parts) == 1 else _merge(parts, from_points)
    freq = fit_frequency(data, fit_delay=False if args.no_phase else None)
    if not args.step:
        return freq
    from motorloop.identify.joint import fit_joint

    step = _step_fit(args, args.step, None, None)
    return fit_joint(step, freq)


def _merge(parts, from_points):
    import numpy as np

    phases = [p.phase_deg for p in parts]
    phase = None if any(p is None for p in phases) else np.concatenate(phases)
    return from_points(
        np.concatenate([p.frequency_rad_s for p in parts]),
        np.concatenate([p.gain_db for p in parts]),
        phase,
        sources=tuple(s for p in parts for s in p.sources),
        sha256=tuple(s for p in parts for s in p.sha256),
        sine_fits=tuple(s for p in parts for s in p.sine_fits),
        caveats=tuple(c for p in parts for c in p.caveats),
    )


def _fmt_ci(ci: Any) -> str:
    if not ci or ci[0] is None:
        return "(no CI)"
    return f"[{ci[0]:.4g}, {ci[1]:.4g}]"


def _points_lines(points: dict[str, Any] | None) -> list[str]:
    if not points:
        return []
    fits = points.get("sine_fit_percent") or [None] * len(points["frequency_rad_s"])
    phases = points.get("phase_deg") or [None] * len(fits)
    out = ["  points:   w (rad/s)   gain (dB)   phase (deg)   sine fit %"]
    for w, g, p, f in zip(points["frequency_rad_s"], points["gain_db"], phases, fits, strict=True):
        ph = f"{p:11.2f}" if p is not None else f"{'-':>11}"
        fit = f"{f:10.2f}" if f is not None else f"{'-':>10}"
        out.append(f"          {w:11.4g} {g:11.3f}   {ph}   {fit}")
    return out


def _extras_lines(doc: dict[str, Any]) -> list[str]:
    out = []
    models = doc.get("models")
    if models:
        out.append("  models:   name            fit %      BIC   white residuals")
        for c in models["candidates"]:
            white = "yes" if c["white_residuals"] else f"no ({c['lags_outside_band']}/{c['lags']})"
            out.append(
                f"            {c['name']:<14} {c['fit_percent']:6.2f} {c['bic']:9.1f}   {white}"
            )
        out.append(f"  recommended: {models['reason']}")
    seg = doc.get("segments")
    if seg:
        out.append("  steps:    t (s)    from (V)   to (V)        k0          a")
        for s in seg["steps"]:
            fitted = (
                f"{s['k0']:10.4g} {s['a']:10.4g}" if "k0" in s else f"  refused: {s['refused']}"
            )
            out.append(
                f"          {s['step_time_s']:7.3g} {s['input_before_v']:9.3g} "
                f"{s['input_after_v']:8.3g}  {fitted}"
            )
        k_lo, k_hi = seg["spread"]["k0"]
        verdict = (
            "consistent" if seg["consistent"] else "NOT consistent: operating-point dependence"
        )
        out.append(f"  spread of k0 over the steps: {k_lo:.4g} to {k_hi:.4g} ({verdict})")
    return out


def _start_lines(start: dict[str, Any] | None) -> list[str]:
    """Print the step time used and why, the output assumed at the step, the delay's kind."""
    if not start:
        return []
    ci = start.get("step_time_ci95_s")
    out = [
        f"  step:   {start['reason']}" + (f" (95 % CI {_fmt_ci(ci)} s)" if ci else ""),
        f"  start:  {start['assumption']}",
    ]
    if start["delay_kind"] != "not fitted" or start["found"] in ("onset", "first row"):
        out.append(f"  delay:  {start['delay_note']}")
    return out


def _human(doc: dict[str, Any]) -> str:
    ci = doc["ci95"]
    lines = [
        f"identified ({doc['method']}): G(s) = k0 a/(s + a) e^(-s delay)",
        *([f"  method: {doc['method_choice']}"] if "method_choice" in doc else []),
        *_start_lines(doc.get("step_start")),
        f"  k0      = {doc['k0']:.5g} (rad/s)/V   95 % CI {_fmt_ci(ci.get('k0'))}",
        f"  a       = {doc['a']:.5g} rad/s        95 % CI {_fmt_ci(ci.get('a'))}",
        f"  delay_s = {doc['delay_s']:.4g} s"
        + (f"          95 % CI {_fmt_ci(ci['delay_s'])}" if "delay_s" in ci else " (not fitted)"),
        f"  offset  = {doc['offset']:.5g}",
        f"  fit     = {doc['fit_percent']:.2f} %"
        if doc["fit_percent"] is not None
        else "  fit     = n/a",
    ]
    check = doc.get("cross_check")
    if check:
        lines.append(
            f"  cross-check, {check['method']}: k0 = {check['k0']:.5g}, a = {check['a']:.5g}"
        )
    lines += _points_lines(doc.get("points"))
    for d in doc.get("disagreement", []):
        lines.append(
            f"  step vs frequency {d['parameter']}: {d['step']:.5g} vs {d['frequency']:.5g} "
            f"({100 * d['relative']:+.3g} %)"
        )
    lines += _extras_lines(doc)
    lines += [f"  warning ({c['kind']}): {c['message']}" for c in doc.get("caveats", [])]
    if "model_file" in doc:
        lines.append(f"  wrote {doc['model_file']}")
    return "\n".join(lines)
