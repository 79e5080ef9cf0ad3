"""The one bridge by which derived expressions leave SymPy.

Two targets share one printed form: every compiled function takes the math namespace
``m`` as a keyword, :data:`NUMPY` for vectorised NumPy evaluation or :data:`CASADI` for
``casadi.SX``/``MX`` graphs in ``optimize/``. Any free symbol not among the declared
arguments is rejected with :class:`~motorloop.errors.DerivationError`.

The printed module is cached as ``motorloop/_formulas.py`` (``make generate``) and
keyed by a hash of the derivation's source, so numeric code never imports SymPy on its
hot path; :func:`render_module` is what writes it.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any

from motorloop.errors import DerivationError

if TYPE_CHECKING:
    import sympy as sp

    from motorloop.derivation.catalog import CatalogEntry

__all__ = [
    "GENERATED_NAME",
    "check_free_symbols",
    "compile_expr",
    "numpy_namespace",
    "casadi_namespace",
    "render_module",
    "source_hash",
]

#: The generated cache itself, which the source hash leaves out.
GENERATED_NAME = "_generated.py"
_FUNCTIONS = ("sqrt", "atan", "atan2", "exp", "log", "log10", "sin", "cos", "fabs")


def numpy_namespace() -> SimpleNamespace:
    """Return the math namespace that evaluates compiled functions with NumPy.

    The one home of the NumPy and CasADi math namespaces: the compiled formulas and the
    optimisers' frequency responses (:mod:`motorloop.optimize.responses`) both read them.
    ``interp`` is piecewise-linear interpolation on a fixed grid.
    """
    import numpy as np

    names = {"atan": np.arctan, "atan2": np.arctan2, "fabs": np.abs}
    return SimpleNamespace(
        pi=np.pi,
        interp=lambda x, xp, fp: np.interp(x, xp, fp),
        **{f: names.get(f, getattr(np, f, None)) for f in _FUNCTIONS},
    )


def casadi_namespace() -> SimpleNamespace:
    """Return the math namespace that builds CasADi expression graphs."""
    import casadi as ca

    return SimpleNamespace(
        pi=ca.pi,
        interp=lambda x, xp, fp: _casadi_interp(ca, x, xp, fp),
        **{f: getattr(ca, f) for f in _FUNCTIONS},
    )


def _casadi_interp(ca: Any, x: Any, xp: Any, fp: Any) -> Any:
    """Piecewise-linear interpolation: numeric on a DM grid, ``pw_lin`` on symbols."""
    import numpy as np

    if isinstance(x, ca.DM):
        return ca.DM(np.interp(np.asarray(x).ravel(), xp, fp))
    pieces = [ca.pw_lin(x[i], ca.SX(ca.DM(xp)), ca.SX(ca.DM(fp))) for i in range(x.shape[0])]
    return ca.vertcat(*pieces)


def check_free_symbols(expr: sp.Expr, args: Sequence[sp.Symbol], name: str) -> None:
    """Raise :class:`DerivationError` if ``expr`` has a symbol outside ``args``."""
    stray = sorted(str(sym) for sym in expr.free_symbols - set(args))
    if stray:
        raise DerivationError(
            f"expression {name!r} has free symbol(s) {', '.join(stray)} that are not among "
            f"its arguments ({', '.join(map(str, args))}); substitute them or declare them"
        )


def compile_expr(
    expr: sp.Expr, args: Sequence[sp.Symbol], name: str = "expr"
) -> Callable[..., Any]:
    """Compile one expression to a function of ``args`` taking the namespace ``m``.

    Examples
    --------
    >>> import sympy as sp
    >>> x = sp.Symbol("x", positive=True)
    >>> f = compile_expr(sp.sqrt(x) + 1, [x])
    >>> float(f(4.0, m=numpy_namespace()))
    3.0
    """
    source = _render_function(name, expr, args, doc="")
    namespace: dict[str, Any] = {}
    exec(compile(source, f"<motorloop.derivation:{name}>", "exec"), namespace)
    return namespace[name]


def source_hash(folder: Path | None = None) -> str:
    """Return the SHA-256 of every derivation source file but the generated cache."""
    folder = folder or Path(__file__).parent
    digest = hashlib.sha256()
    for path in sorted(folder.glob("*.py")):
        if path.name != GENERATED_NAME:
            digest.update(path.name.encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


def render_module(entries: Iterable[CatalogEntry], digest: str) -> str:
    """Print the catalog as one Python module with no SymPy import."""
    parts = [
        '"""Numeric code printed from the SymPy derivation by derivation/bridge.py.',
        "",
        "Do not edit: run `make generate`. Each function takes the math namespace `m`",
        '(bridge.numpy_namespace() or bridge.casadi_namespace())."""',
        "",
        "# fmt: off",
        f'SOURCE_HASH = "{digest}"',
        "",
    ]
    listed = list(entries)
    homes = {entry.name: entry for entry in listed}
    names = []
    for entry in listed:
        given = [
            (symbol, _given_call(entry, homes.get(source), source))
            for symbol, (_, source) in zip(entry.given_symbols, entry.given, strict=True)
        ]
        parts.append(
            _render_function(
                entry.name, entry.expr, entry.arg_symbols, entry.doc, entry.args, given
            )
        )
        names.append(entry.name)
    parts.append(f"__all__ = {sorted(names)!r}")
    return "\n".join(parts) + "\n"


def _given_call(entry: CatalogEntry, source: CatalogEntry | None, name: str) -> str:
    """Return the call that computes one of ``entry``'s given symbols: ``source(args, m=m)``."""
    if source is None or not set(source.args) <= set(entry.args):
        raise DerivationError(
            f"expression {entry.name!r} takes a symbol from {name!r}, which is not in the "
            f"catalog or needs arguments outside ({', '.join(entry.args)})"
        )
    return f"{source.name}({', '.join(source.args)}, m=m)"


def _render_function(
    name: str,
    expr: sp.Expr,
    args: Sequence[sp.Symbol],
    doc: str,
    params: Sequence[str] | None = None,
    given: Sequence[tuple[sp.Symbol, str]] = (),
) -> str:
    """Print one function; each ``given`` symbol is first assigned by its call text."""
    bound = [symbol for symbol, _ in given]
    check_free_symbols(expr, [*args, *bound], name)
    printer = _namespace_printer()
    params = list(params or (f"_x{i}" for i in range(len(args))))
    local = [str(symbol) for symbol in bound]
    if set(local) & set(params):
        raise DerivationError(f"expression {name!r}: a given symbol is named as an argument")
    placeholders = _placeholders([*params, *local])
    renamed = expr.subs(dict(zip([*args, *bound], placeholders, strict=True)))
    lines = [f"\ndef {name}({', '.join(params)}, *, m):", f'    """{doc or name}"""']
    lines += [
        f"    {local_name} = {call}" for local_name, (_, call) in zip(local, given, strict=True)
    ]
    shared, (reduced,) = _common_subexpressions(renamed)
    lines += [f"    {sym} = {printer.doprint(sub)}" for sym, sub in shared]
    lines.append(f"    return {printer.doprint(reduced)}")
    return "\n".join(lines) + "\n"


def _common_subexpressions(expr: sp.Expr) -> tuple[list[tuple[Any, Any]], list[Any]]:
    import sympy as sp

    return sp.cse([expr], symbols=sp.numbered_symbols("_c"), optimizations="basic")


def _placeholders(params: Sequence[str]) -> list[Any]:
    import sympy as sp

    return [sp.Symbol(p, real=True) for p in params]


def _namespace_printer() -> Any:
    from sympy.printing.pycode import PythonCodePrinter

    class _Printer(PythonCodePrinter):
        """Prints math.f as m.f, so one text serves NumPy and CasADi."""

        def _module_format(self, fqn: str, register: bool = True) -> str:
            module, _, attr = fqn.rpartition(".")
            return f"m.{attr}" if module == "math" else super()._module_format(fqn, register)

        def _print_Abs(self, expr: Any) -> str:
            return f"m.fabs({self._print(expr.args[0])})"

    return _Printer({"fully_qualified_modules": True})
