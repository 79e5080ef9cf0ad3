"""``reproduce.sh --check``: every number of ``report.json`` against the recomputed ``repro/``.

After ``reproduce.sh`` has rerun the appendix's commands, :func:`compare` pairs each
number the report states (``report.json``) with the same number recomputed from the
saved files (``repro/<command>.json``, and the simulated rows' CSV), and names every
pair that differs beyond its tolerance:

- a number the report prints: half a unit of its last printed digit, i.e. a relative
  ``0.5·10^(1−d)`` for ``d`` significant digits (4, or 3 where the tables print 3: fit,
  overshoot, peak time, u);
- a solver result (the designed k1 and z, the data-driven design's k1): a relative
  :data:`SOLVER_RTOL`, the square root of IPOPT's ``tol`` (1e-12), which is how far an
  optimum's variables may move when its KKT error moves by the tolerance.

An absolute :data:`ATOL` keeps a zero (an overshoot of 0 %) from failing on 1e-15.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from motorloop.errors import ReportError
from motorloop.reports.reproduce import REPRO_FOLDER

__all__ = ["Pair", "compare", "check_folder", "printed_rtol", "SOLVER_RTOL", "ATOL"]

#: Relative tolerance of a solver result: sqrt of IPOPT's tol (1e-12).
SOLVER_RTOL = 1e-6
#: Absolute floor of every tolerance, in the number's own unit.
ATOL = 1e-9


def printed_rtol(digits: int) -> float:
    """Return half a unit of the last of ``digits`` significant digits, relatively."""
    return 0.5 * 10.0 ** (1 - digits)


@dataclass(frozen=True, slots=True)
class Pair:
    """One number as the report states it and as the appendix's command recomputed it."""

    name: str
    """Where it is in ``report.json``, e.g. ``"margins.phase_margin_deg"``."""
    source: str
    """Where the recomputed value is, e.g. ``"repro/margins.json gain_crossover_rad_s"``."""
    reported: float | None
    """The report's value (``None``: no peak, no value)."""
    recomputed: float | None
    """The command's value."""
    rtol: float
    """Relative tolerance (see the module's docstring)."""

    @property
    def agrees(self) -> bool:
        """Whether the two are equal within the tolerance (both ``None`` agree)."""
        a, b = self.reported, self.recomputed
        if a is None or b is None:
            return a is None and b is None
        if math.isinf(a) or math.isinf(b):
            return a == b
        return abs(a - b) <= max(self.rtol * abs(a), ATOL)

    def line(self) -> str:
        """Return the one line that names the differing number."""
        return (
            f"report.json {self.name} = {self.reported!r} but {self.source} = "
            f"{self.recomputed!r} (tolerance: relative {self.rtol:g})"
        )


_P4, _P3 = printed_rtol(4), printed_rtol(3)
Repro = Mapping[str, Any]


def _pairs_identification(report: Repro, ran: Repro) -> Iterator[Pair]:
    commands = {"step": "identify_step", "frequency": "identify_freq", "joint": "identify_joint"}
    for i, row in enumerate(report.get("identification") or ()):
        name = commands.get(row["method"])
        if name is None or name not in ran:
            continue
        doc, at = ran[name], f"identification[{i}]"
        src = f"{REPRO_FOLDER}/{name}.json"
        yield Pair(f"{at}.k0", f"{src} k0", row["k0"], doc["k0"], _P4)
        yield Pair(f"{at}.a", f"{src} a", row["a"], doc["a"], _P4)
        for key in ("k0", "a"):
            for j in (0, 1):
                yield Pair(f"{at}.{key}_ci95[{j}]", f"{src} ci95.{key}[{j}]",
                           row[f"{key}_ci95"][j], doc["ci95"][key][j], _P4)  # fmt: skip
        yield Pair(f"{at}.fit_percent", f"{src} fit_percent", row["fit_percent"],
                   doc["fit_percent"], _P3)  # fmt: skip


def _pairs_table1(report: Repro, ran: Repro) -> Iterator[Pair]:
    if "identify_freq" not in ran:
        return
    points = ran["identify_freq"]["points"]
    for i, row in enumerate(report.get("table1") or ()):
        for key in ("frequency_rad_s", "gain_db"):
            yield Pair(f"table1[{i}].{key}", f"{REPRO_FOLDER}/identify_freq.json points.{key}[{i}]",
                       row[key], points[key][i], _P4)  # fmt: skip


def _pairs_pid(k: Repro, ran: Repro) -> Iterator[Pair]:
    """Pair the PID's gains, its PI and the objectives with ``design --controller pid``'s."""
    pid, src = ran["design_pid"], f"{REPRO_FOLDER}/design_pid.json"
    for key in ("kp", "ki", "kd", "tf"):
        yield Pair(f"controller.{key}", f"{src} {key}", k[key], pid[key], SOLVER_RTOL)
    over = pid.get("over_pi")
    if over is None:
        return
    for key in ("k1", "z"):
        yield Pair(f"controller.pi.{key}", f"{src} over_pi.pi.{key}", k["pi"][key],
                   over["pi"][key], SOLVER_RTOL)  # fmt: skip
    rows = k.get("comparison") or {}
    for side, key in (("pi", "pi_objective"), ("pid", "pid_objective")):
        if "objective" in rows:
            yield Pair(f"controller.comparison.objective.{side}", f"{src} over_pi.{key}",
                       rows["objective"][side], over[key], SOLVER_RTOL)  # fmt: skip
    for side, key in (("pi", "pi_hf_gain_db"), ("pid", "pid_hf_gain_db")):
        if "hf_gain_db" in rows:
            yield Pair(f"controller.comparison.hf_gain_db.{side}", f"{src} over_pi.{key}",
                       rows["hf_gain_db"][side], over[key], _P4)  # fmt: skip
    for side, key in (("pi", "pi_control_peak_v"), ("pid", "pid_control_peak_v")):
        if "control_peak_v" in rows:
            yield Pair(f"controller.comparison.control_peak_v.{side}", f"{src} over_pi.{key}",
                       rows["control_peak_v"][side], over[key], _P4)  # fmt: skip


def _pairs_loop(report: Repro, ran: Repro) -> Iterator[Pair]:
    k = report.get("controller")
    if k is not None and k.get("kind") == "PIDController" and "design_pid" in ran:
        yield from _pairs_pid(k, ran)
    elif k is not None and "design" in ran:
        for key in ("k1", "z"):
            yield Pair(f"controller.{key}", f"{REPRO_FOLDER}/design.json {key}", k[key],
                       ran["design"][key], SOLVER_RTOL)  # fmt: skip
    m, cli = report.get("margins"), ran.get("margins")
    if m is not None and cli is not None:
        src = f"{REPRO_FOLDER}/margins.json"
        keys = {"phase_margin_deg": "phase_margin_deg", "crossover_rad_s": "gain_crossover_rad_s",
                "gain_margin_db": "gain_margin_db",
                "phase_crossover_rad_s": "phase_crossover_rad_s"}  # fmt: skip
        for ours, theirs in keys.items():
            yield Pair(f"margins.{ours}", f"{src} {theirs}", m[ours], cli[theirs], _P4)
        free = ran.get("margins_plant")
        if free is not None:
            for key in ("phase_margin_deg", "gain_margin_db"):
                yield Pair(f"margins.delay_free_{key}", f"{REPRO_FOLDER}/margins_plant.json {key}",
                           m[f"delay_free_{key}"], free[key], _P4)  # fmt: skip
        d = report.get("delay")
        # A design on the full model: 4.6's study is the first-order model's loop.
        first = "margins_first_order" if "margins_first_order" in ran else "margins"
        if d is not None:
            yield Pair("delay.delay_margin_s", f"{REPRO_FOLDER}/{first}.json delay_margin_s",
                       d["delay_margin_s"], ran[first]["delay_margin_s"], _P4)  # fmt: skip
        ap, rebuilt = report.get("appendix") or {}, ran[first]  # design.m: the first order's
        for key, value in (ap.get("loop_margins") or {}).items():
            if key in rebuilt:
                yield Pair(f"appendix.loop_margins.{key}", f"{REPRO_FOLDER}/{first}.json {key}",
                           value, rebuilt[key], _P4)  # fmt: skip


def _pairs_corners(report: Repro, ran: Repro) -> Iterator[Pair]:
    u = report.get("uncertainty")
    keys = {"pm": "phase_margin_deg", "gm": "gain_margin_db", "delay": "delay_margin_s"}
    for i, corner in enumerate((u or {}).get("corners") or ()):
        name = f"margins_corner_{i}"
        if name not in ran:
            continue
        for ours, theirs in keys.items():
            yield Pair(f"uncertainty.corners[{i}].{ours}", f"{REPRO_FOLDER}/{name}.json {theirs}",
                       corner[ours], ran[name][theirs], _P4)  # fmt: skip


def _sweep_commands(report: Repro) -> Iterator[tuple[str, float, float]]:
    import shlex

    for c in (report.get("appendix") or {}).get("commands") or ():
        if c["name"].startswith("sweep_"):
            args = shlex.split(c["command"])
            yield c["name"], float(args[args.index("--k1") + 1]), float(args[args.index("--z") + 1])


def _pairs_sweep(report: Repro, ran: Repro, folder: Path | None) -> Iterator[Pair]:
    rows = [r for r in report.get("sweep") or () if r.get("source") == "model"]
    level = float((report.get("appendix") or {}).get("input_level_v") or 0.0)
    for name, k1, z in _sweep_commands(report):
        sim, src = ran.get(name), f"{REPRO_FOLDER}/{name}.json"
        for row in rows:
            if sim is None or (row["k1"], row["z"]) != (k1, z):
                continue
            at = f"sweep[k1={k1:.6g}, z={z:.6g}]"
            yield Pair(f"{at}.overshoot_percent", f"{src} overshoot_percent",
                       row["overshoot_percent"], sim["overshoot_percent"], _P3)  # fmt: skip
            if row["overshoot_percent"] > _P3 * 100:  # a peak time only where there is a peak
                yield Pair(f"{at}.peak_time_s", f"{src} peak_time_s", row["peak_time_s"],
                           sim["peak_time_s"], _P3)  # fmt: skip
            if not level:  # from rest: the run's own energy; else from its CSV, moved
                yield Pair(f"{at}.u_energy_v2_s", f"{src} u_energy", row["u_energy_v2_s"],
                           sim["u_energy"], _P3)  # fmt: skip
            yield from _pairs_sweep_csv(at, row, folder, name, level)


def _pairs_sweep_csv(
    at: str, row: Repro, folder: Path | None, name: str, level: float
) -> Iterator[Pair]:
    """Yield u's extremes (and, at an operating point, its energy) from the run's CSV.

    The reproduced run is incremental; the report's starts at the operating point's input
    ``level``, so u + level is compared, and its energy integral (u + level)^2 dt by the
    trapezoid rule, as :func:`~motorloop.verify.metrics.step_metrics` integrates it.
    """
    csv = None if folder is None else folder / REPRO_FOLDER / f"{name}.csv"
    if csv is None or not csv.is_file():
        return
    import numpy as np

    t, u = np.loadtxt(csv, delimiter=",", skiprows=1, usecols=(0, 3), unpack=True)
    u = u + level
    src = f"{REPRO_FOLDER}/{name}.csv" + (
        f" + the operating point's {level:.6g} V" if level else ""
    )
    yield Pair(f"{at}.u_max_v", f"{src} max(u)", row["u_max_v"], float(u.max()), _P3)
    yield Pair(f"{at}.u_min_v", f"{src} min(u)", row["u_min_v"], float(u.min()), _P3)
    if level:
        energy = float(np.trapezoid(u * u, t))
        yield Pair(f"{at}.u_energy_v2_s", f"{src} int u^2 dt", row["u_energy_v2_s"], energy, _P3)


def _check(ran: Repro, name: str) -> float:
    checks = ran["verify"]["checks"]
    if isinstance(checks, list):  # the Loop engine's verification (a second-order model)
        checks = {c["name"]: c for c in checks}
    return float(checks[name]["worst"])


#: A compliance row (by a phrase of its spec) -> where its value was recomputed, and the
#: tolerance: the verifier's checks, its sensitivity peak and disk margin, the sampled
#: loop's margins and the measured points' figures.
_COMPLIANCE: tuple[tuple[str, str, Callable[[Repro], float], float], ...] = (
    ("gain margin (worst", "verify checks.gm.worst", lambda r: _check(r, "gm"), _P4),
    ("phase margin (worst", "verify checks.pm.worst", lambda r: _check(r, "pm"), _P4),
    ("|KG|", "verify checks.hf.worst", lambda r: _check(r, "hf"), _P4),
    ("delay margin (w", "verify checks.delay.worst", lambda r: _check(r, "delay"), _P4),
    ("gain margin (nominal", "verify checks.gm.worst", lambda r: _check(r, "gm"), _P4),
    ("phase margin (nominal", "verify checks.pm.worst", lambda r: _check(r, "pm"), _P4),
    ("delay margin (nominal", "verify checks.delay.worst", lambda r: _check(r, "delay"), _P4),
    ("sensitivity peak", "verify sensitivity_peak", lambda r: r["verify"]["sensitivity_peak"], _P4),
    ("disk margin", "verify disk_margin.alpha", lambda r: r["verify"]["disk_margin"]["alpha"], _P4),
    ("phase margin of the sampled loop", "margins_sampled phase_margin_deg",
     lambda r: r["margins_sampled"]["phase_margin_deg"], _P4),
    ("delay margin of the sampled loop", "margins_sampled delay_margin_s",
     lambda r: r["margins_sampled"]["delay_margin_s"], _P4),
    ("on the measured points, this design", "margins_measured phase_margin_deg",
     lambda r: r["margins_measured"]["phase_margin_deg"], _P4),
    ("k1 of the data-driven design", "design_measured k1", lambda r: r["design_measured"]["k1"],
     SOLVER_RTOL),
)  # fmt: skip


def _pairs_compliance(report: Repro, ran: Repro) -> Iterator[Pair]:
    rows = report.get("compliance") or ()
    for phrase, source, value, rtol in _COMPLIANCE:
        # The rows of a design not used (counted false) are not the saved design's.
        found = [
            (i, r) for i, r in enumerate(rows) if phrase in r["spec"] and r.get("counted", True)
        ]
        try:
            recomputed = value(ran)
        except KeyError:
            continue  # that command is not in this report's appendix
        command, _, key = source.partition(" ")
        for i, row in found:
            yield Pair(f"compliance[{i}].achieved ({row['spec']})",
                       f"{REPRO_FOLDER}/{command}.json {key}", row["achieved"], recomputed,
                       rtol)  # fmt: skip


def _read_run_log(path: Path) -> Any:
    import numpy as np

    from motorloop.reports.reproduce import RUN_LOG_COLUMNS

    header = path.read_text().split("\n", 1)[0].split(",")
    if tuple(header) != RUN_LOG_COLUMNS:
        raise ReportError(
            f"{path}: has columns {header}; a run log has {', '.join(RUN_LOG_COLUMNS)}"
        )
    return np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2).T


#: 4.4's metrics as report.json keys them, and their printed digits (Table 4: 3).
_RUN_METRICS = ("rise_time_s", "settling_time_s", "overshoot_percent", "u_peak_v", "u_final_v")


def _pairs_closed_loop(report: Repro, folder: Path | None) -> Iterator[Pair]:
    """4.4's plant metrics against the metrics recomputed from the saved bench logs."""
    from motorloop.reports.adapters import run_metrics

    for i, row in enumerate(report.get("closed_loop") or ()):
        path = None if folder is None else folder / row["log"]
        if path is None or not path.is_file():
            yield Pair(f"closed_loop[{i}]", f"{row['log']} (missing)", 1.0, None, _P3)
            continue
        t, _, y, u = _read_run_log(path)
        m = run_metrics(t, y, u)
        for key in _RUN_METRICS:
            yield Pair(f"closed_loop[{i}].plant.{key} ({row['label']})", f"{row['log']} {key}",
                       row["plant"][key], getattr(m, key), _P3)  # fmt: skip


def _pairs_plant_sweep(report: Repro, folder: Path | None) -> Iterator[Pair]:
    """4.5's plant rows against the metrics recomputed from their saved logs."""
    from motorloop.reports.reproduce import sweep_plant_log
    from motorloop.verify.metrics import step_metrics

    rows = [r for r in report.get("sweep") or () if r.get("source") == "plant"]
    for i, row in enumerate(rows):
        log = sweep_plant_log(i)
        path = None if folder is None else folder / log
        at = f"sweep[plant, k1={row['k1']:.6g}, z={row['z']:.6g}]"
        if path is None or not path.is_file():
            yield Pair(at, f"{log} (missing)", 1.0, None, _P3)
            continue
        t, _, y, u = _read_run_log(path)
        m = step_metrics(t, y, control=u)
        recomputed = {
            "overshoot_percent": float(m.overshoot_percent),
            "u_max_v": float(u.max()),
            "u_min_v": float(u.min()),
            "u_final_v": float(m.u_final),
            "u_transient_energy_v2_s": float(m.u_transient_energy),
        }
        if row["overshoot_percent"] > _P3 * 100:  # a peak time only where there is a peak
            recomputed["peak_time_s"] = float(m.peak_time_s)
        for key, value in recomputed.items():
            yield Pair(f"{at}.{key}", f"{log} {key}", row[key], value, _P3)


def _pairs_static_map(report: Repro, folder: Path | None) -> Iterator[Pair]:
    """Chapter 3's static map against the fit of the saved staircase (gain 4, d 3 digits)."""
    from motorloop.reports.reproduce import STAIRCASE_LOG

    printed = (report.get("appendix") or {}).get("static_map") or {}
    if not printed:
        return
    path = None if folder is None else folder / STAIRCASE_LOG
    if path is None or not path.is_file():
        yield Pair("appendix.static_map", f"{STAIRCASE_LOG} (missing)", 1.0, None, _P3)
        return
    from motorloop.identify.importers import read_record
    from motorloop.identify.staticmap import fit_static_map

    fit = fit_static_map(read_record(path))
    yield Pair("appendix.static_map.gain", f"{STAIRCASE_LOG} static map gain",
               printed["gain"], float(fit.gain), _P4)  # fmt: skip
    yield Pair("appendix.static_map.dead_zone_v", f"{STAIRCASE_LOG} static map dead zone",
               printed["dead_zone_v"], float(fit.dead_zone_v), _P3)  # fmt: skip


def compare(report: Repro, ran: Repro, *, folder: Path | None = None) -> tuple[Pair, ...]:
    """Return every pair of a reported and a recomputed number.

    Parameters
    ----------
    report : mapping
        ``report.json``.
    ran : mapping
        Command name -> its ``repro/<name>.json``.
    folder : Path, optional
        The output folder, for the simulated rows' CSV (u max and min).

    Returns
    -------
    tuple of Pair
        In the order of ``report.json``; :attr:`Pair.agrees` says which differ.
    """
    return (
        *_pairs_identification(report, ran),
        *_pairs_table1(report, ran),
        *_pairs_loop(report, ran),
        *_pairs_corners(report, ran),
        *_pairs_sweep(report, ran, folder),
        *_pairs_compliance(report, ran),
        *_pairs_closed_loop(report, folder),
        *_pairs_plant_sweep(report, folder),
        *_pairs_static_map(report, folder),
    )


def check_folder(folder: Path) -> tuple[tuple[Pair, ...], tuple[str, ...]]:
    """Compare a report folder's ``report.json`` with its ``repro/``.

    Returns
    -------
    pairs : tuple of Pair
        Every compared number.
    missing : tuple of str
        The appendix's commands whose JSON is not in ``repro/`` (not run, or failed).

    Raises
    ------
    ReportError
        If the folder has no ``report.json`` or it has no appendix.
    """
    path = folder / "report.json"
    if not path.is_file():
        raise ReportError(f"{folder}: has no report.json; pass a folder `motorloop report` wrote")
    report = json.loads(path.read_text())
    commands = [c["name"] for c in (report.get("appendix") or {}).get("commands") or ()]
    if not commands:
        raise ReportError(f"{path}: has no appendix of commands to check")
    ran = {}
    for name in commands:
        out = folder / REPRO_FOLDER / f"{name}.json"
        if out.is_file():
            ran[name] = json.loads(out.read_text())
    missing = tuple(n for n in commands if n not in ran)
    return compare(report, ran, folder=folder), missing
