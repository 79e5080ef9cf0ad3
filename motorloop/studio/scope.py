"""The scope's memory: every streamed sample, kept for the display and the export.

The bench thread appends one row per device sample; the server's broadcaster reads the
rows added since the last frame, so no sample is skipped however slowly a frame is
drawn. "Export what is on screen" writes the rows of a time window in the log format
of :mod:`motorloop.plant.log` (``time_s,voltage_v,speed_rad_s,...``), which
``motorloop identify`` reads as it reads a log of ``motorloop experiment``.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from motorloop.errors import DataError
from motorloop.plant.log import LOG_COLUMNS, LogWriter

__all__ = [
    "REPLAY_SAMPLES",
    "ScopeRow",
    "SampleBuffer",
    "SCOPE_FIELDS",
    "EXPORT_COLUMNS",
    "export_log",
    "rows_to_arrays",
]

#: The channels of one scope row, in order.
SCOPE_FIELDS = ("t", "u", "y", "y_sim", "u_sim", "r", "tach_v", "sample")
#: The exported log's columns: the log contract's three, then the extras.
EXPORT_COLUMNS = (*LOG_COLUMNS, "tach_v", "sample", "reference_rad_s", "y_sim_rad_s")


#: Rows a new bench tab is sent on arrival, and y_sim is redrawn over after Identify
#: (20 s at 1 kHz): the last capture's window.
REPLAY_SAMPLES = 20_000


@dataclass(frozen=True, slots=True)
class ScopeRow:
    """One device sample as the scope shows it."""

    t: float
    """Device time, s."""
    u: float
    """Voltage that acts from this sample on, V."""
    y: float
    """Measured speed, rad/s."""
    y_sim: float
    """The current model's speed for the same input (or loop), rad/s."""
    u_sim: float
    """The model loop's voltage (equals u in open loop), V."""
    r: float
    """Reference, rad/s (nan in open loop)."""
    tach_v: float
    """Raw tachometer, V."""
    sample: int
    """Device sample counter."""


class SampleBuffer:
    """A thread-safe, bounded record of scope rows with a running sequence number.

    Examples
    --------
    >>> buf = SampleBuffer(capacity=4)
    >>> for k in range(6):
    ...     buf.append(ScopeRow(k * 1e-3, 1.0, 2.0, 2.0, 1.0, float("nan"), -0.1, k))
    >>> seq, rows = buf.since(0)
    >>> seq, [r.sample for r in rows]
    (6, [3, 4, 5])
    """

    def __init__(self, capacity: int = 120_000) -> None:
        self.capacity = capacity
        self._rows: list[ScopeRow] = []
        self._first_seq = 0
        self._lock = threading.Lock()

    @property
    def seq(self) -> int:
        """Sequence number one past the newest row."""
        with self._lock:
            return self._first_seq + len(self._rows)

    def append(self, row: ScopeRow) -> None:
        """Add one row; the oldest half is dropped when the buffer is full."""
        with self._lock:
            self._rows.append(row)
            if len(self._rows) > self.capacity:
                drop = len(self._rows) - self.capacity // 2
                del self._rows[:drop]
                self._first_seq += drop

    def since(self, seq: int) -> tuple[int, list[ScopeRow]]:
        """Return (newest seq, rows added after ``seq`` that are still kept)."""
        with self._lock:
            start = max(seq - self._first_seq, 0)
            return self._first_seq + len(self._rows), self._rows[start:]

    def window(self, t0_s: float, t1_s: float) -> list[ScopeRow]:
        """Return the rows with t0 <= t <= t1 (device time)."""
        with self._lock:
            return [r for r in self._rows if t0_s <= r.t <= t1_s]

    def redraw_y_sim(self, seq: int, y_sim: Sequence[float]) -> None:
        """Replace y_sim of the rows from ``seq`` on with ``y_sim`` (one value per row).

        A new model's y_sim over what the scope holds (Identify): a tab that opens later
        is replayed the capture with it. Rows dropped since ``seq`` are skipped.

        Examples
        --------
        >>> buf = SampleBuffer()
        >>> for k in range(3):
        ...     buf.append(ScopeRow(k * 1e-3, 1.0, 2.0, float("nan"), 1.0, 0.0, 0.0, k))
        >>> buf.redraw_y_sim(1, [5.0, 6.0])
        >>> [r.y_sim for r in buf.since(0)[1]][1:]
        [5.0, 6.0]
        """
        with self._lock:
            start = seq - self._first_seq
            for k, value in enumerate(y_sim):
                i = start + k
                if 0 <= i < len(self._rows):
                    self._rows[i] = replace(self._rows[i], y_sim=value)

    def clear(self) -> None:
        """Forget every row (the sequence number keeps counting)."""
        with self._lock:
            self._first_seq += len(self._rows)
            self._rows = []


def export_log(rows: list[ScopeRow], path: str | os.PathLike[str], meta: Mapping[str, Any]) -> Path:
    """Write ``rows`` as a motorloop log (time from the first row) that ``identify`` reads.

    Written by :class:`~motorloop.plant.log.LogWriter`: the CSV and its ``.meta.json``,
    both atomically.

    Raises
    ------
    DataError
        If there are fewer than two rows in the window.
    """
    if len(rows) < 2:
        raise DataError(
            f"the scope window holds {len(rows)} sample(s); widen the time base or run longer"
        )
    t0 = rows[0].t
    with LogWriter(path, EXPORT_COLUMNS[3:], meta) as log:
        for r in rows:
            log.write([r.t - t0, r.u, r.y, r.tach_v, r.sample, r.r, r.y_sim])
    return log.path


def rows_to_arrays(rows: list[ScopeRow]) -> dict[str, np.ndarray]:
    """Return the rows column by column (``SCOPE_FIELDS``)."""
    return {
        name: np.array([getattr(r, name) for r in rows], dtype=int if name == "sample" else float)
        for name in SCOPE_FIELDS
    }
