"""Validation helpers for the report's input records (arrays in, read-only arrays kept)."""

from __future__ import annotations

from typing import Any

import numpy as np

from motorloop.errors import ReportError

__all__ = ["array", "arrays", "numbers", "one_of"]


def array(owner: str, name: str, value: Any, *, allow_nonfinite: bool = False) -> np.ndarray:
    """Return ``value`` as a read-only 1-D float array, or raise ReportError."""
    try:
        arr = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as err:
        raise ReportError(f"{owner}.{name} must be an array of numbers ({err})") from err
    if not allow_nonfinite and not np.all(np.isfinite(arr)):
        raise ReportError(f"{owner}.{name} has non-finite values; remove or mask them first")
    arr.setflags(write=False)
    return arr


def arrays(obj: Any, names: tuple[str, ...], *, same_length: bool = True) -> None:
    """Convert the named fields of frozen ``obj`` in place; optionally check equal lengths."""
    owner = type(obj).__name__
    for name in names:
        object.__setattr__(obj, name, array(owner, name, getattr(obj, name)))
    lengths = {len(getattr(obj, n)) for n in names}
    if same_length and len(lengths) > 1:
        sizes = ", ".join(f"{n}={len(getattr(obj, n))}" for n in names)
        raise ReportError(f"{owner}: arrays must have the same length; got {sizes}")


def numbers(obj: Any, positive: tuple[str, ...] = (), nonnegative: tuple[str, ...] = ()) -> None:
    """Set the named fields of frozen ``obj`` to floats, raising unless finite and > 0 (>= 0)."""
    import math

    owner = type(obj).__name__
    for names, bound, ok in ((positive, "> 0", float.__gt__), (nonnegative, ">= 0", float.__ge__)):
        for name in names:
            value = float(getattr(obj, name))
            if not (math.isfinite(value) and ok(value, 0.0)):
                raise ReportError(f"{owner}.{name} must be finite and {bound}; got {value!r}")
            object.__setattr__(obj, name, value)


def one_of(obj: Any, name: str, allowed: tuple[str, ...]) -> None:
    """Raise ReportError unless the field ``name`` of ``obj`` is one of ``allowed``."""
    value = getattr(obj, name)
    if value not in allowed:
        choices = " or ".join(repr(a) for a in allowed)
        raise ReportError(f"{type(obj).__name__}.{name} must be {choices}; got {value!r}")
