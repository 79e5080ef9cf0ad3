"""The implementation delay of a sampled PI: the dead time the controller itself adds.

A PI computed every T seconds and applied through a zero-order hold acts, to first order,
like the continuous PI behind a delay: the hold delays the signal by T/2 on average, and
the controller applies a sample computed from the previous measurement, one more sample
late. The loop therefore carries ``T/2 + n T`` of dead time (1.5 ms at T = 1 ms, n = 1)
that is neither the plant's nor the tolerated delay of requisite iv. It is a named part
of the loop: it is added to the plant's dead time wherever the loop is analysed, written
in model and design files, and printed where the loop is described.

References
----------
Åström, K. J. and Wittenmark, B., *Computer-Controlled Systems*, 3rd ed., sec. 7.4
(the hold as a delay of T/2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

from motorloop.errors import DataError, ParameterError
from motorloop.plain import named

__all__ = ["ImplementationDelay", "CONTINUOUS", "read_implementation_delay"]


@dataclass(frozen=True, slots=True)
class ImplementationDelay:
    """The delay a sampled controller adds to the loop: ZOH T/2 plus computation.

    Examples
    --------
    >>> d = ImplementationDelay(1e-3)
    >>> round(d.total_s, 12), d.describe()
    (0.0015, '1.5 ms (ZOH T/2 = 0.5 ms + one sample of computation 1 ms, at T = 1 ms)')
    >>> CONTINUOUS.total_s
    0.0
    """

    sample_period_s: float
    """The controller's sample period T in s (0 for a continuous controller)."""
    computation_samples: float = 1.0
    """Samples of computation delay: 1 when u[k] is applied at k + 1 (>= 0)."""

    def __post_init__(self) -> None:
        for name in ("sample_period_s", "computation_samples"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ParameterError(
                    f"ImplementationDelay.{name} must be a finite number >= 0; got {value!r}"
                )
            object.__setattr__(self, name, float(value))

    @classmethod
    def of_total(cls, total_s: float) -> ImplementationDelay:
        """Return the delay of a given total, read as ZOH + one sample: T = total / 1.5.

        Examples
        --------
        >>> round(ImplementationDelay.of_total(0.0015).sample_period_s, 12)
        0.001
        """
        return cls(float(total_s) / 1.5)

    @property
    def zoh_s(self) -> float:
        """The hold's share, T/2, in s."""
        return self.sample_period_s / 2.0

    @property
    def computation_s(self) -> float:
        """The computation's share, n T, in s."""
        return self.computation_samples * self.sample_period_s

    @property
    def total_s(self) -> float:
        """The whole implementation delay, T/2 + n T, in s."""
        return self.zoh_s + self.computation_s

    def in_loop(self, plant: Any) -> Any:
        """Return ``plant`` with this delay added to its dead time (the loop's plant)."""
        return replace(plant, delay_s=plant.delay_s + self.total_s)

    def describe(self) -> str:
        """Return e.g. ``"1.5 ms (ZOH T/2 = 0.5 ms + one sample of computation 1 ms, ...)"``."""
        if self.sample_period_s == 0.0:
            return "0 ms (a continuous controller)"
        n = self.computation_samples
        samples = "one sample" if n == 1.0 else f"{n:g} samples"
        return (
            f"{_ms(self.total_s)} (ZOH T/2 = {_ms(self.zoh_s)} + {samples} of computation "
            f"{_ms(self.computation_s)}, at T = {_ms(self.sample_period_s)})"
        )

    def to_dict(self) -> dict[str, float]:
        """Return the file form: the period, its parts and the total, in s."""
        return named(
            self, "sample_period_s", "computation_samples", "zoh_s", "computation_s", "total_s"
        )

    @classmethod
    def from_dict(cls, doc: dict[str, Any]) -> ImplementationDelay:
        """Read :meth:`to_dict`'s form (the parts are checked against the period).

        Raises
        ------
        ParameterError
            If a field is missing or the stated total disagrees with the period.
        """
        try:
            delay = cls(doc["sample_period_s"], doc.get("computation_samples", 1.0))
        except (KeyError, TypeError) as err:
            raise ParameterError(
                f"implementation_delay needs sample_period_s (s); got {doc!r}"
            ) from err
        total = doc.get("total_s", delay.total_s)
        if not math.isclose(float(total), delay.total_s, rel_tol=1e-9, abs_tol=1e-15):
            raise ParameterError(
                f"implementation_delay.total_s = {total!r} s disagrees with T/2 + n T = "
                f"{delay.total_s!r} s; fix or remove total_s"
            )
        return delay


def _ms(seconds: float) -> str:
    return f"{seconds * 1e3:.4g} ms"


#: No implementation delay: a continuous controller.
CONTINUOUS = ImplementationDelay(0.0)


def read_implementation_delay(path: Any) -> ImplementationDelay | None:
    """Return a model or design file's ``implementation_delay`` table, or None if absent.

    Raises
    ------
    DataError
        If the table is malformed (naming the file).
    """
    from motorloop.serialize import read_document

    table = read_document(path).get("implementation_delay")
    if table is None:
        return None
    if not isinstance(table, dict):
        raise DataError(f"{path}: implementation_delay must be a table; got {table!r}")
    try:
        return ImplementationDelay.from_dict(table)
    except ParameterError as err:
        raise DataError(f"{path}: {err}") from err
