"""Plain-data views of records: a record's named attributes as a dict, in a given order.

The JSON payloads and file forms of the frozen result records are mostly "these
attributes, under their own names" (fields or properties alike). :func:`named` is that
rule once, so a payload lists its keys rather than writing ``"x": self.x`` per line.
"""

from __future__ import annotations

from typing import Any

__all__ = ["named"]


def named(record: Any, *names: str) -> dict[str, Any]:
    """Return ``{name: getattr(record, name)}`` for ``names``, in that order.

    Examples
    --------
    >>> from fractions import Fraction
    >>> named(Fraction(3, 4), "numerator", "denominator")
    {'numerator': 3, 'denominator': 4}
    """
    return {name: getattr(record, name) for name in names}
