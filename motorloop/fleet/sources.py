"""Where a fleet's motors come from, cut into partitions that a worker loads by itself.

The driver only plans: a partition is a small description (a row range of a Parquet
table, a byte range of a CSV, a list of step logs, an index range of a simulated
fleet), so the graph stays small and no input passes through the driver's memory. A
worker loads its partition into :class:`~motorloop.fleet.columns.PlantColumns`.

Plant tables have the columns ``k0`` and ``a``, and optionally ``delay_s``, the
interval ends ``k0_lo``, ``k0_hi``, ``a_lo``, ``a_hi``, and an ``id`` column (else the
row number is the id). A CSV is cut at record ends (:mod:`motorloop.fleet.csvtable`),
so a quoted field may hold newlines. No source is cut into more than
:data:`~motorloop.fleet.csvtable.MAX_PARTITIONS` tasks: that is checked before the
partition list is made, so no input is materialised beyond that bound.
"""

from __future__ import annotations

import glob
import math
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

import numpy as np

from motorloop.errors import DataError
from motorloop.fleet.columns import PlantColumns
from motorloop.fleet.csvtable import MAX_PARTITIONS, plan_csv, read_csv_rows
from motorloop.fleet.second_order import SECOND_ORDER_COLUMNS, SecondOrderColumns

__all__ = ["SourceKind", "Partition", "plan_partitions", "load_partition", "TABLE_COLUMNS"]

#: The numeric columns a plant table may have (k0 and a are required).
TABLE_COLUMNS = ("k0", "a", "delay_s", "k0_lo", "k0_hi", "a_lo", "a_hi")
#: Every column a table's reader takes (the second-order fleet's too, and the ids).
_READ = (*TABLE_COLUMNS, *SECOND_ORDER_COLUMNS, "id")
_LOG_SUFFIXES = (".csv", ".tsv", ".txt", ".mat", ".npz")


class SourceKind(StrEnum):
    """The kind of a fleet input."""

    SIM = "sim"
    CSV = "csv"
    PARQUET = "parquet"
    LOGS = "logs"


@dataclass(frozen=True, slots=True)
class Partition:
    """A slice of a fleet's input, loaded by whichever worker runs it."""

    index: int
    """Position of the partition in the fleet (the output keeps this order)."""
    kind: SourceKind
    """What the source is."""
    source: str
    """The file, folder or ``sim://`` URL."""
    start: int
    """Index of the first motor in the whole fleet."""
    stop: int
    """One past the last motor."""
    byte_range: tuple[int, int] = (0, 0)
    """Byte offsets of the rows in a CSV (after the header)."""
    paths: tuple[str, ...] = ()
    """The step logs of a log partition."""
    columns: tuple[str, ...] = ()
    """A CSV's header (the records in ``byte_range`` have these fields)."""

    @property
    def size(self) -> int:
        """Number of motors."""
        return self.stop - self.start


def plan_partitions(source: str, partition_size: int) -> list[Partition]:
    """Cut ``source`` into partitions of ``partition_size`` motors (the last may be short).

    Raises
    ------
    DataError
        If the source does not exist, has no motors, or lacks the k0 and a columns.
    """
    if partition_size < 1:
        raise DataError(f"--partition-size must be >= 1; got {partition_size}")
    if source.startswith("sim:"):
        from motorloop.fleet.simulated import parse_sim

        fleet = parse_sim(source)
        _check_tasks(source, fleet.count, partition_size)
        return _ranges(SourceKind.SIM, fleet.url(), fleet.count, partition_size)
    path = Path(source)
    if path.is_dir() or glob.has_magic(source):
        return _log_partitions(source, partition_size)
    if not path.is_file():
        raise DataError(
            f"{source}: no such file or folder; give a plant table (.csv, .parquet), a folder "
            "or glob of step logs, or sim://lab-motor?count=N"
        )
    if path.suffix.lower() in (".parquet", ".pq"):
        return _parquet_partitions(path, partition_size)
    return _csv_partitions(path, partition_size)


def _check_tasks(source: str, count: int, size: int) -> None:
    """Refuse, before the partition list is made, a fleet cut into too many tasks."""
    tasks = math.ceil(count / size)
    if tasks > MAX_PARTITIONS:
        raise DataError(
            f"{source}: {count} motors in partitions of {size} are {tasks} tasks, more than "
            f"{MAX_PARTITIONS}; pass --partition-size {math.ceil(count / MAX_PARTITIONS)} or more"
        )


def _ranges(kind: SourceKind, source: str, count: int, size: int) -> list[Partition]:
    _check_tasks(source, count, size)
    starts = range(0, count, size)
    return [Partition(i, kind, source, lo, min(lo + size, count)) for i, lo in enumerate(starts)]


def _log_partitions(source: str, size: int) -> list[Partition]:
    path = Path(source)
    found = sorted(path.iterdir()) if path.is_dir() else sorted(map(Path, glob.glob(source)))
    logs = [str(p) for p in found if p.is_file() and p.suffix.lower() in _LOG_SUFFIXES]
    if not logs:
        raise DataError(
            f"{source}: no step logs ({', '.join(_LOG_SUFFIXES)}) found; point at the folder "
            "that `motorloop experiment` wrote to"
        )
    parts = _ranges(SourceKind.LOGS, source, len(logs), size)
    return [
        Partition(p.index, p.kind, p.source, p.start, p.stop, paths=tuple(logs[p.start : p.stop]))
        for p in parts
    ]


def _parquet_partitions(path: Path, size: int) -> list[Partition]:
    import pyarrow.parquet as pq

    try:
        meta = pq.ParquetFile(path)
    except Exception as err:  # pyarrow raises several types for a broken file
        raise DataError(f"{path}: not a readable Parquet file ({err})") from err
    _require_columns(path, meta.schema_arrow.names)
    if meta.metadata.num_rows == 0:
        raise DataError(f"{path}: the plant table has no rows")
    return _ranges(SourceKind.PARQUET, str(path), meta.metadata.num_rows, size)


def _require_columns(path: Path, names: list[str] | tuple[str, ...]) -> None:
    twice = sorted({n for n in names if n and names.count(n) > 1})
    if twice:
        raise DataError(f"{path}: the plant table has column {', '.join(twice)} more than once")
    second = {"p1", "p2"} & set(names)
    if second and "a" in names:
        raise DataError(
            f"{path}: the plant table has a (first order) and {', '.join(sorted(second))} "
            "(second order): give k0 and a, or k0, p1 and p2"
        )
    missing = ({"k0", "p1", "p2"} if second else {"k0", "a"}) - set(names)
    if not missing:
        return
    found = ", ".join(repr(n) for n in names[:8]) + (", ..." if len(names) > 8 else "")
    hint = ""
    if len(names) == 1 and (sep := next((s for s in ";\t|" if s in names[0]), None)):
        hint = (
            f"; the header reads as one column, split by {sep!r}: the plant table must be "
            "comma-separated (save it as CSV with commas)"
        )
    raise DataError(
        f"{path}: the plant table needs columns k0 and a (optionally delay_s, id, "
        f"k0_lo, k0_hi, a_lo, a_hi), or k0, p1 and p2 for second-order motors; missing "
        f"{', '.join(sorted(missing))}; found {found}{hint}"
    )


def _csv_partitions(path: Path, size: int) -> list[Partition]:
    """Scan the records once and cut every ``size`` rows (bounded memory)."""
    plan = plan_csv(path, size)
    _require_columns(path, plan.columns)
    if plan.rows == 0:
        raise DataError(f"{path}: the plant table has no rows")
    bounds = (*plan.cuts, plan.end)
    return [
        Partition(
            p.index,
            p.kind,
            p.source,
            p.start,
            p.stop,
            byte_range=(bounds[p.index], bounds[p.index + 1]),
            columns=plan.columns,
        )
        for p in _ranges(SourceKind.CSV, str(path), plan.rows, size)
    ]


def load_partition(
    part: Partition, *, fit_dead_time: bool = False
) -> PlantColumns | SecondOrderColumns:
    """Load one partition's motors (identifying each step log of a log partition)."""
    if part.kind is SourceKind.SIM:
        from motorloop.fleet.simulated import parse_sim, simulated_plants

        fleet = parse_sim(part.source)
        if fleet.logs:
            from motorloop.fleet.identified import identify_simulated

            return identify_simulated(fleet, part.start, part.stop, fit_dead_time=fit_dead_time)
        return simulated_plants(fleet, part.start, part.stop)
    if part.kind is SourceKind.LOGS:
        from motorloop.fleet.identified import identify_logs

        return identify_logs(part.paths, fit_dead_time=fit_dead_time)
    table, errors = _read_table(part)
    return _table_columns(table, part, errors)


def _read_table(part: Partition):  # noqa: ANN202 - a pyarrow.Table
    import pyarrow as pa

    if part.kind is SourceKind.PARQUET:
        import pyarrow.parquet as pq

        handle = pq.ParquetFile(part.source)
        names = [c for c in handle.schema_arrow.names if c in _READ]
        return _row_range(handle, names, part.start, part.stop), [None] * part.size
    rows, errors = read_csv_rows(part.source, part.byte_range, len(part.columns))
    if len(rows) != part.size:
        raise DataError(
            f"{part.source}: rows {part.start + 1}-{part.stop} changed while the fleet ran; "
            "run it again on a file that is not being written"
        )
    wanted = [(j, n) for j, n in enumerate(part.columns) if n in _READ]
    cells = {n: [None if r is None else r[j] for r in rows] for j, n in wanted}
    table = pa.table({n: pa.array(v, pa.string()) for n, v in cells.items()})
    return table, [None if e is None else f"row {part.start + i + 1}: {e}" for i, e in
                   enumerate(errors)]  # fmt: skip


def _row_range(handle, names: list[str], start: int, stop: int):  # noqa: ANN001, ANN202
    """Read rows [start, stop) of a Parquet file, touching only the row groups needed."""
    import pyarrow as pa

    tables, first = [], 0
    for g in range(handle.metadata.num_row_groups):
        n = handle.metadata.row_group(g).num_rows
        if first < stop and first + n > start:
            table = handle.read_row_group(g, columns=names)
            lo = max(start - first, 0)
            tables.append(table.slice(lo, min(stop - first, n) - lo))
        first += n
    return pa.concat_tables(tables)


def _table_columns(
    table, part: Partition, errors: list[str | None]
) -> PlantColumns | SecondOrderColumns:  # noqa: ANN001, E501
    """Convert a table's columns to floats row by row where needed; bad cells are errors.

    A table with ``p1`` and ``p2`` is a second-order fleet (:mod:`.second_order`).
    """
    second = "p1" in table.column_names
    values, absent = {}, {}
    for name in SECOND_ORDER_COLUMNS if second else TABLE_COLUMNS:
        if name in table.column_names:
            values[name], absent[name] = _floats(table.column(name), name, errors)
    if "id" in table.column_names:
        ids = tuple("" if x is None else str(x) for x in table.column("id").to_pylist())
    else:
        ids = tuple(f"row-{i}" for i in range(part.start + 1, part.stop + 1))
    if second:
        return SecondOrderColumns.from_table(ids, values, errors, absent=absent)
    return PlantColumns.from_values(ids, values, errors, absent=absent)


def _floats(column, name: str, errors: list[str | None]) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001
    """Return a column as floats and the mask of its empty cells.

    A cell that is not a number is that row's error. An empty cell is not given; a cell
    written ``nan`` is given, and is checked (and refused) as a value.
    """
    import pyarrow as pa
    import pyarrow.compute as pc

    if pa.types.is_string(column.type) or pa.types.is_large_string(column.type):
        column = pc.if_else(pc.equal(pc.utf8_trim_whitespace(column), ""), None, column)
    absent = np.asarray(column.is_null().to_numpy(zero_copy_only=False), dtype=bool)
    try:
        out = pc.cast(column, pa.float64()).to_numpy(zero_copy_only=False).astype(float)
        return out, absent
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
        pass
    out = np.full(len(column), np.nan)
    for i, cell in enumerate(column.to_pylist()):
        if cell is None:
            continue
        try:
            out[i] = float(cell)
        except (TypeError, ValueError):
            errors[i] = errors[i] or f"{name} = {cell!r} is not a number"
    return out, absent
