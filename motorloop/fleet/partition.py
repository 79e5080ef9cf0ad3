"""One fleet task: load a partition, design and verify all its motors, store the rows.

This is the function each Dask task runs, on thousands of motors at once: one
:func:`~motorloop.optimize.design_many` call (the vectorised batch path) and one
vectorised box check. Its result is written atomically to ``<key>-<sha>.parquet``,
where the key hashes the partition's content, the settings and the motorloop version,
and ``sha`` is the SHA-256 of the file's own bytes. A rerun finds finished partitions
by their key and reuses one only if its bytes still hash to its name: a part file that
was truncated, emptied or edited is removed and its partition computed again.

One row's problem stays that row's: rows outside the plant ranges are error rows before
the design, and if a batch design still fails as a whole, the batch is split in halves
and designed again until the failing rows are found (:func:`design_partition`).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from motorloop._version import __version__
from motorloop.errors import DataError, MotorloopError
from motorloop.fleet.check import SPEC_NAMES, BoxCheck, check_boxes
from motorloop.fleet.columns import PlantColumns
from motorloop.fleet.config import FleetConfig
from motorloop.fleet.robust import DESIGN_FIELDS, RowDesigns, design_over_boxes
from motorloop.fleet.second_order import SecondOrderColumns, design_second_order_rows
from motorloop.fleet.sources import Partition, SourceKind, load_partition

__all__ = [
    "PartitionOutcome",
    "partition_key",
    "run_partition",
    "design_partition",
    "stored_part",
    "read_part",
    "STATUSES",
]

#: Row statuses: all specs met over the box, a spec violated, no design, bad input.
STATUSES = ("pass", "fail", "infeasible", "error")


@dataclass(frozen=True, slots=True)
class PartitionOutcome:
    """What one task did."""

    index: int
    """The partition's position in the fleet."""
    key: str
    """The content key of the partition."""
    file: str
    """The stored rows' file name in the parts folder, ``<key>-<sha>.parquet``."""
    rows: int
    """Motors in the partition."""
    skipped: bool
    """Whether the rows were already stored by an earlier run."""


def partition_key(
    part: Partition, config: FleetConfig, plants: PlantColumns | SecondOrderColumns | None
) -> str:
    """Hash the partition's content with the settings and the version.

    Simulated fleets hash their URL and index range (the motors are a pure function of
    them), logs hash each file's bytes with its name, tables hash the loaded columns.
    """
    h = hashlib.sha256(json.dumps([__version__, config.to_dict()], sort_keys=True).encode())
    if part.kind is SourceKind.SIM:
        h.update(f"{part.source}|{part.start}|{part.stop}".encode())
    elif part.kind is SourceKind.LOGS:
        from motorloop.identify.record import file_sha256

        for path in part.paths:
            h.update(f"{Path(path).stem}|{_file_hash(path, file_sha256)}\n".encode())
    elif plants is not None:
        h.update(plants.digest().encode())
    return h.hexdigest()[:40]


def _file_hash(path: str, hasher: Any) -> str:
    try:
        return str(hasher(path))
    except OSError as err:  # an unreadable log is a bad row, found again when loading
        return f"unreadable: {err}"


def run_partition(part: Partition, config: FleetConfig, parts_dir: str) -> PartitionOutcome:
    """Design and verify one partition unless its result is stored (and intact) already."""
    from motorloop.fileio import write_bytes_atomic

    table_kind = part.kind in (SourceKind.CSV, SourceKind.PARQUET)
    plants = load_partition(part) if table_kind else None
    key = partition_key(part, config, plants)
    stored = stored_part(Path(parts_dir), key)
    if stored is not None:
        return PartitionOutcome(part.index, key, stored.name, part.size, True)
    if plants is None:
        plants = load_partition(part, fit_dead_time=config.fit_dead_time)
    data = _parquet_bytes(design_partition(plants, config))
    name = f"{key}-{_sha(data)}.parquet"
    write_bytes_atomic(Path(parts_dir) / name, data)
    return PartitionOutcome(part.index, key, name, part.size, False)


def _parquet_bytes(table: Any) -> bytes:
    import pyarrow as pa
    import pyarrow.parquet as pq

    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    return bytes(sink.getvalue())


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:32]


def stored_part(folder: Path, key: str) -> Path | None:
    """Return the intact stored file of ``key``; remove any whose bytes do not match."""
    for path in sorted(folder.glob(f"{key}-*.parquet")):
        try:
            intact = path.stem.rpartition("-")[2] == _sha(path.read_bytes())
        except OSError:
            continue
        if intact:
            return path
        path.unlink(missing_ok=True)
    return None


def read_part(path: Path) -> Any:
    """Return a stored part's rows (a ``pyarrow.Table``) after checking its bytes' hash.

    Raises
    ------
    DataError
        If the file no longer matches the hash in its name (changed after it was stored).
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    data = path.read_bytes()
    if path.stem.rpartition("-")[2] != _sha(data):
        raise DataError(
            f"{path}: a stored partition changed on disk during the run; run the fleet again"
        )
    return pq.read_table(pa.BufferReader(data))


#: Failed batch designs after which :func:`design_partition` stops splitting a batch to
#: find its failing rows (a few bad rows cost ~2 log2(n) batches each; a hopeless batch
#: should not cost 2n).
SPLIT_BUDGET = 64


def design_partition(plants: PlantColumns | SecondOrderColumns, config: FleetConfig) -> Any:
    """Return the result rows (a ``pyarrow.Table``) of designing and checking ``plants``.

    A second-order table's rows are designed and checked one by one
    (:func:`~motorloop.fleet.second_order.design_second_order_rows`).

    A batch whose design fails as a whole is split in halves, each designed on its own,
    so that the rows that make it fail get the error and the others their designs; after
    :data:`SPLIT_BUDGET` failed batches the rows still undecided get the error.
    """
    if isinstance(plants, SecondOrderColumns):
        return design_second_order_rows(plants, config)
    errors = list(plants.errors)
    rows = np.flatnonzero([e is None for e in errors])
    designs = RowDesigns.empty(plants.size)
    # The loop carries the implementation delay beside each motor's own dead time.
    loop = replace(plants, delay_s=plants.delay_s + config.implementation.total_s)
    if rows.size:
        _design_splitting(loop, rows, config, designs, errors, [SPLIT_BUDGET])
    k1, z = designs.values["k1"], designs.values["z"]
    check = check_boxes(loop, k1, z, config.specs, grid_points=config.grid_points)
    return _table(plants, designs, errors, check)


def _design_splitting(
    plants: PlantColumns,
    rows: np.ndarray,
    config: FleetConfig,
    designs: RowDesigns,
    errors: list[str | None],
    budget: list[int],
) -> None:
    try:
        found, _ = design_over_boxes(plants, rows, config)
    except (MotorloopError, RuntimeError, ArithmeticError) as err:
        budget[0] -= 1
        if rows.size == 1 or budget[0] <= 0:
            _fail_rows(errors, rows, f"design: {_reason(err)}")
            return
        half = rows.size // 2
        for piece in (rows[:half], rows[half:]):
            _design_splitting(plants, piece, config, designs, errors, budget)
        return
    designs.take(found, rows, 0)
    designs.rounds[rows] = found.rounds[rows]


def _fail_rows(errors: list[str | None], rows: np.ndarray, message: str) -> None:
    for i in rows:
        errors[i] = message


def _reason(err: BaseException) -> str:
    if isinstance(err, MotorloopError):
        return str(err)
    # e.g. CasADi's "Evaluation failed" on a hopeless batch: its last line says why
    lines = str(err).splitlines() or [""]
    return f"{type(err).__name__}: {lines[-1]}"


def _status(errors: list[str | None], solver: list[str], check: BoxCheck) -> list[str]:
    out = []
    for i, err in enumerate(errors):
        if err is not None:
            out.append("error")
        elif solver[i].startswith("infeasible"):
            out.append("infeasible")
        else:
            out.append("pass" if all(check.passed[s][i] for s in SPEC_NAMES) else "fail")
    return out


def _table(plants, designs, errors, check) -> Any:  # noqa: ANN001
    import pyarrow as pa

    status = _status(errors, designs.solver, check)
    judged = pa.array([s in ("pass", "fail") for s in status])
    columns: dict[str, Any] = {
        "id": pa.array(plants.ids, pa.string()),
        "status": pa.array(status, pa.string()),
        "error": pa.array(errors, pa.string()),
    }
    for k in ("k0", "a", "delay_s", "k0_lo", "k0_hi", "a_lo", "a_hi", "fit_percent"):
        columns[k] = pa.array(getattr(plants, k), pa.float64())
    for k in DESIGN_FIELDS:
        columns[k] = pa.array(designs.values[k], pa.float64())
    columns["binding"] = pa.array(designs.binding, pa.string())
    columns["design_status"] = pa.array(designs.solver, pa.string())
    columns["design_rounds"] = pa.array(designs.rounds, pa.int8())
    for s in SPEC_NAMES:
        columns[f"worst_{s}"] = pa.array(check.worst[s], pa.float64())
        columns[f"margin_{s}"] = pa.array(check.margin[s], pa.float64())
        columns[f"pass_{s}"] = pa.array(
            [
                bool(p) if j else None
                for p, j in zip(check.passed[s], judged.to_pylist(), strict=True)
            ],
            pa.bool_(),
        )
    columns["passed"] = pa.array([{"pass": True, "fail": False}.get(s) for s in status], pa.bool_())
    return pa.table(columns)
