"""``design_many``: one built solver, many plants, results as arrays.

Every plant reuses the solver built once by :func:`motorloop.optimize.problem.build_solver`;
only the parameters change. In normalised units the optimum depends on the plant only
through its normalised delays, so plants are solved in order of those and each one is
warm-started from the closed form and from its predecessor's optimum; the full
multi-start runs only when neither start converges.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from motorloop.errors import DataError, InfeasibleSpecsError, MotorloopError, ParameterError
from motorloop.model import FirstOrderPlant
from motorloop.optimize.closed_form import closed_form_optimum, covered
from motorloop.optimize.closed_form_one import CLOSED_FORM, NLP
from motorloop.optimize.design import DesignOptions, encode_design
from motorloop.optimize.encode import LOG_BOUND, Objective
from motorloop.optimize.loop_margins import loop_figure_arrays, violation_masks
from motorloop.optimize.problem import N_GLOBAL_PARAMS, PLANT_PARAMS
from motorloop.optimize.solve import solve
from motorloop.optimize.warmstart import closed_form_start, grid_starts
from motorloop.specs import Specs

__all__ = ["BatchDesign", "design_many", "read_plants_csv"]


@dataclass(frozen=True, slots=True)
class BatchDesign:
    """Designs for many plants, one entry per plant (nan where infeasible)."""

    plants: tuple[FirstOrderPlant, ...]
    """The plants, in the order given."""
    specs: Specs
    """The specs every design meets."""
    objective: Objective
    """What was optimised."""
    k1: np.ndarray
    """Integral gains in V/rad."""
    z: np.ndarray
    """Zeros in rad/s."""
    crossover_rad_s: np.ndarray
    """Gain crossovers in rad/s."""
    phase_margin_deg: np.ndarray
    """Phase margins in degrees (delay per the semantics)."""
    gain_margin_db: np.ndarray
    """Gain margins in dB (inf without a phase crossover)."""
    delay_margin_s: np.ndarray
    """Extra delay tolerated in s."""
    hf_gain_db: np.ndarray
    """|L(j hf_factor a)| in dB."""
    status: tuple[str, ...]
    """Solver status per plant ("infeasible: ..." when no design exists)."""
    iterations: np.ndarray
    """SQP iterations per plant."""
    binding: tuple[tuple[str, ...], ...]
    """Binding specs per plant."""
    method: tuple[str, ...] = ()
    """Per plant, how the optimum was found: "closed form" (certified) or "nlp"."""

    def rows(self) -> list[dict[str, Any]]:
        """Return one flat dict per plant (gain margin None when infinite)."""
        out = []
        for i, plant in enumerate(self.plants):
            gm = float(self.gain_margin_db[i])
            out.append(
                {
                    "k0": plant.k0,
                    "a": plant.a,
                    "delay_s": plant.delay_s,
                    "k1": float(self.k1[i]),
                    "z": float(self.z[i]),
                    "kp": float(self.k1[i] / self.z[i]),
                    "ki": float(self.k1[i]),
                    "crossover_rad_s": float(self.crossover_rad_s[i]),
                    "phase_margin_deg": float(self.phase_margin_deg[i]),
                    "gain_margin_db": gm,
                    "delay_margin_s": float(self.delay_margin_s[i]),
                    "hf_gain_db": float(self.hf_gain_db[i]),
                    "binding": list(self.binding[i]),
                    "status": self.status[i],
                    "iterations": int(self.iterations[i]),
                    "method": self.method[i] if self.method else NLP,
                }
            )
        return out

    def to_csv(self) -> str:
        """Return the rows as CSV text (binding joined with '+')."""
        rows = self.rows()
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=list(rows[0]) if rows else ["k0"])
        writer.writeheader()
        for row in rows:
            writer.writerow({**row, "binding": "+".join(row["binding"])})
        return buffer.getvalue()


def design_many(
    plants: Sequence[FirstOrderPlant],
    specs: Specs | None = None,
    *,
    objective: Objective | str = Objective.KI,
    safety: float = 0.0,
    z_min_rad_s: float | None = None,
    target_crossover_rad_s: float | None = None,
) -> BatchDesign:
    """Design one PI controller per plant with one reused solver.

    The solver is mapped over the plants (two threads). Each plant starts from the
    optimum of the nearest "anchor" plant (in normalised delay), solved with the full
    multi-start; a result is accepted only if it is feasible and its KKT stationarity
    residual vanishes, else that plant is re-solved alone with the full multi-start.
    Mapped solves record no iteration count (reported as -1).

    Infeasible plants do not stop the batch: their entries are nan and their status
    starts with "infeasible". Other arguments as :func:`~motorloop.optimize.design_pi`.

    Examples
    --------
    >>> b = design_many([FirstOrderPlant(2.5, 5.0), FirstOrderPlant(18.52, 40.0)])
    >>> b.k1.round(3).tolist()
    [10.533, 4.855]
    """
    specs = specs or Specs()
    options: DesignOptions = {
        "safety": safety,
        "z_min_rad_s": z_min_rad_s,
        "target_crossover_rad_s": target_crossover_rad_s,
    }
    plants = tuple(plants)
    if not plants:
        raise DataError("design_many needs at least one plant")
    k0, a, delay = _plant_arrays(plants)
    enc0 = encode_design(plants[:1], specs, objective, **options)
    cols = _columns(enc0, plants, specs, options, (a, delay))
    n = len(plants)
    x = np.full((2, n), np.nan)
    status, iters = ["Solve_Succeeded"] * n, np.full(n, -1)
    binding: list[tuple[str, ...]] = [()] * n
    method = [NLP] * n
    done, x[:, done], names = _closed_form_rows(cols)
    iters[done] = 0
    for i, name in zip(done.tolist(), names, strict=True):
        binding[i], method[i] = name, CLOSED_FORM
    left = np.ones(n, bool)
    left[done] = False
    rest = np.flatnonzero(left).tolist()
    if rest:
        sub = {key: value[:, rest] for key, value in cols.items()}
        found = _nlp_rows([plants[i] for i in rest], specs, objective, options, sub)
        for j, i in enumerate(rest):
            x[:, i], status[i], iters[i], binding[i] = found[0][:, j], *(f[j] for f in found[1:])
    k1, z = np.exp(x[0]) * a / k0, np.exp(x[1]) * a
    out = _assemble(
        plants, (k0, a, delay), specs, Objective(objective), k1, z, status, iters, binding, safety
    )
    return replace(out, method=tuple(method))


def _closed_form_rows(cols: dict) -> tuple[np.ndarray, np.ndarray, list[tuple[str, ...]]]:
    """Return the rows the certified closed form answers: indices, (log_k1, log_z), binding."""
    from motorloop.specs import SPEC_NAMES

    idx = np.flatnonzero(covered(cols["p"], cols["lbg"][-1]))
    if idx.size == 0:
        return idx, np.zeros((2, 0)), []
    cf = closed_form_optimum(cols["p"][:, idx], cols["lbx"][1, idx])
    keep = np.flatnonzero(cf.certified)
    # Each row's binding set as a bit code, named once per code.
    codes = (cf.active[:, keep] * (1 << np.arange(len(SPEC_NAMES)))[:, None]).sum(axis=0)
    table = [tuple(n for j, n in enumerate(SPEC_NAMES) if c >> j & 1) for c in range(16)]
    names = [table[c] for c in codes.tolist()]
    return idx[keep], np.array([cf.log_kappa[keep], cf.log_zeta[keep]]), names


def _nlp_rows(plants, specs, objective, options, cols) -> tuple:  # noqa: ANN001
    """Solve the rows the closed form leaves with the mapped NLP (anchors, KKT gate)."""
    x0 = _anchor_starts(plants, specs, objective, options, cols)
    # Nudge the starts off the anchors' optima so SQP takes a step and returns multipliers.
    x, g, lam = _mapped_solve(x0 - np.array([[_NUDGE], [0.0]]), cols)
    n = len(plants)
    status, iters = ["Solve_Succeeded"] * n, np.full(n, -1)
    accepted = _accepted(x, g, lam, cols)
    for i in np.flatnonzero(~accepted):
        enc = encode_design([plants[i]], specs, objective, **options)
        sol = solve(enc, [*closed_form_start(enc), *grid_starts(enc)])
        if sol is None:
            status[i], x[:, i] = _infeasible_status(enc, specs), np.nan
            continue
        x[:, i], g[:, i] = (sol.log_k1, sol.log_z), sol.g
        status[i], iters[i] = sol.status, sol.iterations
    return x, status, iters, _binding(g, cols["lbg"], np.isfinite(x[0]))


_CHUNK = 256
_NUDGE = 1e-3
#: The gate's slack on the recomputed figures (deg, dB; relative on the delay), as design_pi's.
_CHECK_TOL = 1e-7


def _plant_arrays(plants: Sequence[FirstOrderPlant]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return the plants' k0, a and delay_s as arrays (one pass over the plants)."""
    n = len(plants)
    flat = np.fromiter((v for p in plants for v in (p.k0, p.a, p.delay_s)), float, 3 * n)
    k0, a, delay = flat.reshape(n, 3).T
    return k0.copy(), a.copy(), delay.copy()


def _columns(
    enc0: Any,
    plants: Sequence[FirstOrderPlant],
    specs: Specs,
    options: DesignOptions,
    arrays: tuple[np.ndarray, np.ndarray] | None = None,
) -> dict:
    """Parameters and bounds of every plant as columns (one plant per column).

    ``arrays`` are the plants' a and delay_s when the caller has them already.
    """
    from motorloop.optimize.encode import plant_rows

    n = len(plants)
    tight = specs.tightened(options["safety"])
    a, delay = arrays if arrays is not None else _plant_arrays(plants)[1:]
    rows = plant_rows(a, delay, specs, tight)
    glob = np.repeat(enc0.p[:N_GLOBAL_PARAMS, None], n, axis=1)
    lbx = np.repeat(enc0.lbx[:, None], n, axis=1)
    if options["z_min_rad_s"] is not None:
        lbx[1] = np.maximum(-LOG_BOUND, np.log(options["z_min_rad_s"] / a))
    # else: the default bound is a fixed fraction of each plant's a, as encoded for plant 0
    lbg = np.repeat(enc0.lbg[:, None], n, axis=1)
    ubg = np.repeat(enc0.ubg[:, None], n, axis=1)
    if options["target_crossover_rad_s"] is not None:
        lbg[-1] = ubg[-1] = np.log(options["target_crossover_rad_s"] / a)
    ubx = np.repeat(enc0.ubx[:, None], n, axis=1)
    return {"p": np.vstack([glob, rows]), "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}


def _anchor_starts(plants, specs, objective, options, cols) -> np.ndarray:  # noqa: ANN001
    """Solve a few anchor plants fully; start every plant from its nearest anchor."""
    delays = [N_GLOBAL_PARAMS + PLANT_PARAMS.index(k) for k in ("t_pm", "t_gm", "t_stab")]
    keys = np.log1p(cols["p"][delays].T)
    keys = np.hstack([keys, cols["lbx"][1:].T, np.nan_to_num(cols["lbg"][-1:].T)])
    order = np.lexsort(keys.T[::-1])
    picks = np.unique(order[np.linspace(0, len(order) - 1, min(12, len(order))).astype(int)])
    anchors, points = [], []
    for i in picks:
        enc = encode_design([plants[i]], specs, objective, **options)
        sol = solve(enc, [*closed_form_start(enc), *grid_starts(enc)])
        if sol is not None:
            anchors.append(keys[i])
            points.append((sol.log_k1, sol.log_z))
    if not anchors:
        return np.zeros((2, len(plants)))
    dist = np.abs(keys[:, None, :] - np.array(anchors)[None, :, :]).sum(axis=2)
    return np.array(points)[np.argmin(dist, axis=1)].T


def _mapped_solve(x0: np.ndarray, cols: dict) -> tuple[np.ndarray, np.ndarray, dict]:
    from motorloop.optimize.problem import build_batch

    solver, _ = build_batch(_CHUNK)
    n = x0.shape[1]
    out: dict[str, list] = {"x": [], "g": [], "lam_g": [], "lam_x": []}
    for lo in range(0, n, _CHUNK):
        idx = np.minimum(np.arange(lo, lo + _CHUNK), n - 1)  # pad the last chunk
        res = solver(
            x0=x0[:, idx],
            p=cols["p"][:, idx],
            lbx=cols["lbx"][:, idx],
            ubx=cols["ubx"][:, idx],
            lbg=cols["lbg"][:, idx],
            ubg=cols["ubg"][:, idx],
        )
        keep = slice(0, min(_CHUNK, n - lo))
        for key in out:
            out[key].append(np.asarray(res[key], dtype=float)[:, keep])
    x, g = np.hstack(out["x"]), np.hstack(out["g"])
    return x, g, {"lam_g": np.hstack(out["lam_g"]), "lam_x": np.hstack(out["lam_x"])}


def _accepted(x: np.ndarray, g: np.ndarray, lam: dict, cols: dict) -> np.ndarray:
    """Feasible, within bounds and KKT-stationary (checked here, not taken on trust)."""
    from motorloop.optimize.problem import build_batch
    from motorloop.optimize.solve import FEASIBILITY_TOL

    _, kkt = build_batch(_CHUNK)
    n = x.shape[1]
    residual = []
    for lo in range(0, n, _CHUNK):
        idx = np.minimum(np.arange(lo, lo + _CHUNK), n - 1)
        r = kkt(x[:, idx], cols["p"][:, idx], lam["lam_g"][:, idx], lam["lam_x"][:, idx])
        residual.append(np.asarray(r, dtype=float)[:, : min(_CHUNK, n - lo)])
    stationary = np.max(np.abs(np.hstack(residual)), axis=0) <= 1e-7
    with np.errstate(invalid="ignore"):
        worst = np.maximum(np.max(cols["lbg"] - g, axis=0), np.max(g - cols["ubg"], axis=0))
        inside = np.all((x >= cols["lbx"] - 1e-9) & (x <= cols["ubx"] + 1e-9), axis=0)
    return stationary & (worst <= FEASIBILITY_TOL) & inside & np.all(np.isfinite(x), axis=0)


def _binding(g: np.ndarray, lbg: np.ndarray, ok: np.ndarray) -> list[tuple[str, ...]]:
    from motorloop.optimize.solve import ACTIVE_TOL
    from motorloop.specs import SPEC_NAMES

    active = (g[: len(SPEC_NAMES)] - lbg[: len(SPEC_NAMES)]) <= ACTIVE_TOL
    return [
        tuple(n for j, n in enumerate(SPEC_NAMES) if active[j, i]) if ok[i] else ()
        for i in range(g.shape[1])
    ]


def _infeasible_status(enc: Any, specs: Specs) -> str:
    from motorloop.optimize.infeasible import diagnose

    err: MotorloopError = diagnose(enc, specs)
    if isinstance(err, InfeasibleSpecsError):
        return "infeasible: " + "+".join(err.conflicting)
    return "infeasible"  # pragma: no cover


def _assemble(
    plants, arrays, specs, objective, k1, z, status, iters, binding, safety
) -> BatchDesign:  # noqa: ANN001
    k0, a, theta = arrays
    with np.errstate(all="ignore"):  # a failed design's k1 is NaN: its figures are NaN
        f = loop_figure_arrays(k0, a, k1, z, theta, specs, samples=256)
    status, binding = list(status), list(binding)
    missed = violation_masks(f, specs, safety, _CHECK_TOL)
    failed = np.isfinite(k1) & np.logical_or.reduce(list(missed.values()))
    for i in np.flatnonzero(failed):  # the solver's point fails the recomputed figures
        names = [n for n in missed if missed[n][i]]
        status[i], binding[i] = "failed check: " + "+".join(names), ()
    given = np.fromiter((s.startswith("failed check") for s in status), bool, len(status))
    ok = ~(failed | given) & np.isfinite(k1)

    def kept(values: np.ndarray) -> np.ndarray:
        return np.where(ok, values, np.nan)

    return BatchDesign(
        plants, specs, objective, kept(k1), kept(z), kept(f.crossover_rad_s),
        kept(f.phase_margin_deg), kept(f.gain_margin_db), kept(f.delay_margin_s),
        kept(f.hf_gain_db), tuple(status), iters, tuple(binding),
    )  # fmt: skip


def read_plants_csv(path: str | Path) -> list[FirstOrderPlant]:
    """Read plants from a CSV with a header naming ``k0``, ``a`` and optionally ``delay_s``.

    Raises
    ------
    DataError
        If the file is missing, lacks a column, or a value is not a number.
    """
    from motorloop.fileio import read_user_text

    target = Path(path)
    text = read_user_text(target, what="plants CSV")
    from motorloop.identify.tabular import header_delimiter

    # a European Excel writes ';' between fields: read the delimiter the header uses
    delimiter = header_delimiter(text.partition("\n")[0])
    reader = csv.DictReader(io.StringIO(text), delimiter=delimiter)
    missing = {"k0", "a"} - set(reader.fieldnames or ())
    if missing:
        raise DataError(
            f"{target}: the plants CSV needs columns k0 and a (and optionally delay_s); "
            f"missing {', '.join(sorted(missing))}"
        )
    plants = []
    for line, row in enumerate(reader, start=2):
        try:
            comma = delimiter == ";"  # such a file writes decimal commas: 2,5
            cells = {k: str(row.get(k) or "") for k in ("k0", "a", "delay_s")}
            if comma:
                cells = {k: v.replace(",", ".") for k, v in cells.items()}
            values = {k: float(cells[k]) for k in ("k0", "a")}
            values["delay_s"] = float(cells["delay_s"] or 0.0)
        except ValueError as err:
            raise DataError(f"{target}:{line}: not a number ({err})") from err
        try:
            plants.append(FirstOrderPlant(**values))
        except ParameterError as err:  # the row and the field, not only the value
            raise DataError(f"{target}:{line}: {err}; fix or remove the row") from None
    if not plants:
        raise DataError(f"{target}: the plants CSV has no rows")
    return plants
