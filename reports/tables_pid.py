"""The PID's controller section: its lead sentence, its laws, and the PI-versus-PID table.

The blocks themselves are assembled by :mod:`.document` (``_controller``), as every
section's; this module writes what they hold from a
:class:`~motorloop.reports.content_pid.PIDSummary`.
"""

from __future__ import annotations

from typing import Any

import sympy as sp

from motorloop.reports.content_pid import PIDSummary
from motorloop.reports.layout import fmt
from motorloop.reports.prose import Math, Paragraph, Ref, para, sym

__all__ = ["pid_law", "pid_difference_equations", "pid_lead", "pid_comparison_table"]


def pid_law(k: PIDSummary) -> Any:
    """Return K(s) = kp + ki/s + kd s/(tf s + 1) = its numbers (a SymPy relation)."""
    s = sym("s")
    kp, ki, kd, tf = sym("k_p"), sym("k_i"), sym("k_d"), sym("t_f")
    law = sp.Add(kp, ki / s, sp.Mul(kd, s / (tf * s + 1), evaluate=False), evaluate=False)
    terms = [sp.Float(k.kp), sp.Mul(sp.Float(k.ki), 1 / s, evaluate=False)]
    if k.kd > 0:  # kd = 0 (the PI optimum kept): no derivative term to print
        terms.append(sp.Mul(sp.Float(k.kd), s / (sp.Float(k.tf) * s + 1), evaluate=False))
    numbers = sp.Add(*terms, evaluate=False)
    return sp.Eq(sp.Function("K")(s), sp.Eq(law, numbers, evaluate=False), evaluate=False)


def pid_difference_equations(k: PIDSummary) -> tuple[Any, ...]:
    """Return the kernel's three updates with its coefficients: u, the integral, the derivative.

    u[n] = kp e[n] + I[n] + D[n]; I[n+1] = I[n] + c0 e[n] + c1 e[n−1];
    D[n] = ad D[n−1] + bd (ed[n] − ed[n−1]) with ed = −y (derivative on the measurement).
    """
    e, u, i_, d, y = (sp.Function(name) for name in ("e", "u", "I", "D", "y"))
    n = sym("n")
    output = sp.Eq(
        u(n),
        sp.Add(sp.Mul(sp.Float(k.kp), e(n), evaluate=False), i_(n), d(n), evaluate=False),
        evaluate=False,
    )
    integral = sp.Eq(
        i_(n + 1),
        sp.Add(i_(n), sp.Mul(sp.Float(k.c0), e(n), evaluate=False),
               sp.Mul(sp.Float(k.c1), e(n - 1), evaluate=False), evaluate=False),
        evaluate=False,
    )  # fmt: skip
    derivative = sp.Eq(
        d(n),
        sp.Add(sp.Mul(sp.Float(k.ad), d(n - 1), evaluate=False),
               sp.Mul(sp.Float(k.bd), sp.Add(y(n - 1), -y(n), evaluate=False), evaluate=False),
               evaluate=False),
        evaluate=False,
    )  # fmt: skip
    return (output, integral) if k.kd == 0.0 else (output, integral, derivative)


def pid_lead(k: PIDSummary) -> Paragraph:
    """Return the sentence before the PID's continuous and discrete forms."""
    method = "Tustin" if k.method == "tustin" else "backward Euler"
    why = f" ({k.method_note})" if k.method_note else ""
    kept = (
        ("No PID beats the PI optimum on these specs: the PID is that PI, ",
         Math(sp.Eq(sym("k_d"), 0, evaluate=False)), ". ")
        if k.kept_pi
        else ()
    )  # fmt: skip
    return para(
        *kept,
        f"The PID's continuous form, and the discrete form the kernel runs, by {method}{why} at ",
        Math(sym("T")),
        f" = {fmt(k.sample_period_s * 1e3)} ms (",
        Math(sp.Eq(sym("e"), sym("r") - sym("y"), evaluate=False)),
        " in rad/s, ",
        Math(sym("u")),
        " in V, the derivative on the measurement ",
        Math(sym("y")),
        "); ",
        Ref("tab-pid_comparison"),
        " sets it beside the PI optimum, ",
        Ref("fig-pid_step"),
        " draws both on the sampled loop:",
    )


#: A comparison row's column heading (its unit in it).
def _heading(quantity: str, unit: str) -> str:
    return f"{quantity} ({unit})" if unit else quantity


def pid_comparison_table(k: PIDSummary) -> tuple[list[Any], list[list[Any]]]:
    """Return the PI-versus-PID table: one column per quantity, rows PI, PID, PID against PI.

    The last row is the difference for a quantity in dB or degrees, else the ratio.
    """
    header: list[Any] = ["", *(_heading(r.quantity, r.unit) for r in k.comparison)]
    against: list[Any] = ["PID against PI"]
    for r in k.comparison:
        if r.unit in ("dB", "deg"):
            diff = r.pid - r.pi
            against.append(("+" if diff >= 0 else "") + fmt(diff, 3))
        else:
            against.append(f"× {fmt(r.pid / r.pi, 3)}" if r.pi else "–")
    body: list[list[Any]] = [
        ["PI optimum", *(fmt(r.pi) for r in k.comparison)],
        ["PID", *(fmt(r.pid) for r in k.comparison)],
        against,
    ]
    return header, body
