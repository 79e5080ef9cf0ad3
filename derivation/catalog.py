"""Which derived expressions leave SymPy, under what names and with which arguments.

This list is what the bridge compiles. Each entry points at an expression of the
derivation itself, so the numeric code can never drift from what the derivation shows.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from motorloop.derivation import symbols as sy
from motorloop.derivation.loop import derive_loop
from motorloop.derivation.motor import derive_motor
from motorloop.derivation.pi_closed_form import SYMBOLS as _CLOSED_SYMBOLS
from motorloop.derivation.pi_closed_form import derive_closed_form
from motorloop.derivation.pi_optimum import SYMBOLS as _OPTIMUM_SYMBOLS
from motorloop.derivation.pi_optimum import derive_pi_optimum
from motorloop.derivation.response import derive_response

__all__ = ["CatalogEntry", "catalog"]

_MOTOR_ARGS = ("R", "L", "Ke", "Kn", "J", "b")
_SYMBOLS = {**sy.MOTOR_SYMBOLS, **sy.LOOP_SYMBOLS, **sy.POLE_SYMBOLS, "t": sy.t}
_SYMBOLS.update(_OPTIMUM_SYMBOLS)
_SYMBOLS.update(_CLOSED_SYMBOLS)


#: Entries whose expression holds a symbol that another entry computes: the margins are
#: the phase at the gain crossover, so their functions call ``loop_crossover`` first.
_GIVEN = {
    "loop_phase_margin": (("w", "loop_crossover"),),
    "loop_delay_margin": (("w", "loop_crossover"),),
}


@dataclass(frozen=True, slots=True)
class CatalogEntry:
    """One compiled expression: its name, its SymPy form and its ordered arguments.

    ``given`` pairs a symbol of ``expr`` that is not an argument with the entry that
    computes it (on that entry's arguments, which must be among these).
    """

    name: str
    expr: sp.Expr
    args: tuple[str, ...]
    doc: str
    given: tuple[tuple[str, str], ...] = ()

    @property
    def arg_symbols(self) -> tuple[sp.Symbol, ...]:
        """The SymPy symbols for :attr:`args`, in order."""
        return tuple(_SYMBOLS[name] for name in self.args)

    @property
    def given_symbols(self) -> tuple[sp.Symbol, ...]:
        """The SymPy symbols of :attr:`given`, in order."""
        return tuple(_SYMBOLS[name] for name, _ in self.given)


def catalog() -> tuple[CatalogEntry, ...]:
    """Return every expression that numeric code may use, derived afresh."""
    motor = derive_motor()
    loop = derive_loop()
    den = sp.Poly(sp.denom(motor.full_tf), sy.s).all_coeffs()
    plant_mag = loop.plant_tf.subs(sp.Symbol("s"), sp.I * sy.w)
    pi, loop_w = ("k0", "a", "k1", "z"), ("k0", "a", "k1", "z", "w")
    # The phase margin at the crossover w (loop_crossover, see _GIVEN): pi + arg L(jw).
    margin = sp.pi + loop.phase
    entries = [
        ("motor_k0", motor.k0, _MOTOR_ARGS, "Static gain k0 in (rad/s)/V (question 2.1)."),
        ("motor_a", motor.a, _MOTOR_ARGS, "First-order pole a in rad/s (question 2.1)."),
        ("motor_full_num", sp.numer(motor.full_tf), _MOTOR_ARGS, "Full-model numerator."),
        ("motor_full_den2", den[0], _MOTOR_ARGS, "Full-model s^2 coefficient."),
        ("motor_full_den1", den[1], _MOTOR_ARGS, "Full-model s^1 coefficient."),
        ("motor_full_den0", den[2], _MOTOR_ARGS, "Full-model s^0 coefficient."),
        ("step_response", derive_response().step_response, ("k0", "a", "t"),
         "Unit-step response of G in rad/s (question 3.1)."),
        ("plant_magnitude", sp.Abs(plant_mag).simplify(), ("k0", "a", "w"), "|G(jw)|."),
        ("loop_magnitude", loop.magnitude, loop_w, "|L(jw)|."),
        ("loop_phase", loop.phase, (*loop_w, "tau"),
         "arg L(jw) in rad, unwrapped, with dead time tau."),
        ("loop_phase_slope", sp.diff(loop.phase, sy.w), (*loop_w, "tau"),
         "d arg L / dw in s, for Newton on the phase crossover."),
        ("loop_crossover", loop.crossover_numeric, pi, "The unique gain crossover in rad/s."),
        ("loop_phase_margin", margin, (*pi, "tau"),
         "Phase margin in rad at the crossover, with dead time tau."),
        ("loop_hf_gain_db", loop.hf_gain_db, (*pi, "hf_factor"),
         "20 log10 |L(j hf_factor a)| in dB (requisite iv)."),
        ("loop_delay_margin", margin / sy.w, (*pi, "tau"),
         "Extra delay in s that the loop tolerates (question 4.3)."),
        ("motor_full_step_response", motor.full_step_response, ("k0", "p1", "p2", "t"),
         "Full-model unit-step response in rad/s from its distinct poles p1, p2 (complex "
         "allowed with NumPy)."),
        *_optimum_rows(),
        *_closed_form_rows(),
    ]  # fmt: skip
    return tuple(
        CatalogEntry(name, expr, args, doc, _GIVEN.get(name, ()))
        for name, expr, args, doc in entries
    )


def _optimum_rows() -> list[tuple[str, sp.Expr, tuple[str, ...], str]]:
    """Return the synthesis closed forms of :mod:`motorloop.derivation.pi_optimum`."""
    opt = derive_pi_optimum()
    quartic = [
        (
            f"pi_optimum_quartic{4 - i}",
            coeff,
            ("pm", "hf_ratio", "hf_factor"),
            f"Omega^{4 - i} coefficient of the normalised PM+HF optimum's quartic.",
        )
        for i, coeff in enumerate(opt.quartic.all_coeffs())
    ]
    return [
        *quartic,
        (
            "pi_optimum_zero",
            opt.zero_at_pm,
            ("w", "pm"),
            "Normalised zero z/a giving phase margin pm at normalised crossover w/a.",
        ),
        (
            "pi_step_energy",
            opt.step_energy,
            ("k0", "a", "k1", "z"),
            "int (u - u_inf)^2 dt in V^2 s for a unit reference step, delay-free loop.",
        ),
        (
            "lag_phase",
            opt.lag_phase,
            ("a", "w"),
            "arg a/(jw + a) in rad: the phase of an extra real pole at -a.",
        ),
    ]


def _closed_form_rows() -> list[tuple[str, sp.Expr, tuple[str, ...], str]]:
    """Return the max-k1 closed forms of :mod:`motorloop.derivation.pi_closed_form`."""
    cf = derive_closed_form()
    phase, hf = ("w", "pm", "tau"), ("w", "hf_ratio", "hf_factor")
    return [
        ("pi_cf_gain_at_crossover", cf.gain_at_crossover, ("w", "z"),
         "Normalised gain k0 k1/a that puts the crossover at w/a, for the zero z/a."),
        ("pi_cf_zero_at_phase", cf.zero_at_phase, phase,
         "Largest z/a meeting phase pm at crossover w/a with normalised delay tau."),
        ("pi_cf_phase_gain_slope", cf.phase_gain_slope, phase,
         "d log(k0 k1/a)/d(w/a) along pi_cf_zero_at_phase (one phase spec binding)."),
        ("pi_cf_hf_a", cf.hf_a, hf, "A of the HF barrier A (z/a)^2 <= B at crossover w/a."),
        ("pi_cf_hf_b", cf.hf_b, hf, "B of the HF barrier A (z/a)^2 <= B at crossover w/a."),
        ("pi_cf_hf_gain_slope", cf.hf_gain_slope, hf,
         "d log(k0 k1/a)/d(w/a) along the HF barrier (only it binding)."),
        ("pi_cf_pm_delay_crossover", cf.pm_delay_crossover, ("pm", "tau", "tau_stab"),
         "The w/a where the PM (delay tau) and the delay spec (delay tau_stab) bind together."),
    ]  # fmt: skip
