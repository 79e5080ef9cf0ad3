"""A read-only attribute that a record forwards from one of its parts, declared in one line.

A design answers ``design.kp`` with its controller's ``kp``, and a PID's discrete gains
answer ``sample_time_s`` with their PI part's: :class:`Forwarded` says so once, typed,
where a property would repeat the same three lines for every name.
"""

from __future__ import annotations

from typing import Any, Generic, TypeVar, overload

__all__ = ["Forwarded"]

T = TypeVar("T")


class Forwarded(Generic[T]):
    """``obj.name`` reads ``getattr(getattr(obj, part), name)``; the class reads the descriptor.

    Parameters
    ----------
    part : str
        The attribute that holds the part (``"controller"``, ``"pi"``).
    doc : str
        The attribute's docstring (its meaning and unit).

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class Inner:
    ...     x: float
    >>> @dataclass(frozen=True)
    ... class Outer:
    ...     inner: Inner
    ...     x = Forwarded[float]("inner", "The inner x.")
    >>> Outer(Inner(2.0)).x
    2.0
    """

    def __init__(self, part: str, doc: str) -> None:
        self.part = part
        self.name = ""
        self.__doc__ = doc

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    @overload
    def __get__(self, obj: None, owner: type | None = None) -> Forwarded[T]: ...

    @overload
    def __get__(self, obj: object, owner: type | None = None) -> T: ...

    def __get__(self, obj: object | None, owner: type | None = None) -> Any:
        if obj is None:
            return self
        return getattr(getattr(obj, self.part), self.name)
