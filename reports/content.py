"""The report's input model: everything the lab report shows, in plain types.

The pipeline adapts each stage's results (derivation, identification, design,
verification, runs) into these frozen records; ``reports`` draws and typesets them and
never imports another stage. Every array is a read-only float NumPy array in SI units
(rad/s, s, V); Hz and dB appear only where the guide's tables use them and the field
name says so. A section left as ``None`` is reported as missing, with the reason given
in :attr:`ReportContent.missing`; nothing is ever invented to fill it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from motorloop.controller import PIController
from motorloop.errors import ReportError
from motorloop.forwarded import Forwarded
from motorloop.reports._checks import arrays as _arrays
from motorloop.reports._checks import numbers as _numbers
from motorloop.reports._checks import one_of as _one_of
from motorloop.reports.content_pid import PIDSummary
from motorloop.reports.content_time import (
    ClosedLoopRun,
    DelayCase,
    DelayData,
    LocusData,
    RunMetrics,
    SweepCase,
    SweepData,
)
from motorloop.reports.prose import Paragraph
from motorloop.reports.reproduce import Appendix

__all__ = [
    "MathStep",
    "DerivationSection",
    "Table1Row",
    "Estimate",
    "Identification",
    "StepFitData",
    "PlantBodeData",
    "LoopBodeData",
    "NyquistData",
    "ClosedLoopRun",
    "RunMetrics",
    "LocusData",
    "SweepCase",
    "SweepData",
    "DelayCase",
    "DelayData",
    "SpecRow",
    "ControllerSummary",
    "DesignModel",
    "ReportContent",
    "SECTIONS",
    "CornerMargins",
    "WorstCase",
    "UncertaintyData",
]

#: The report's optional sections, in the guide's order: field name -> heading.
SECTIONS: dict[str, str] = {
    "step_fit": "3.3 Step-response identification",
    "table1": "3.4 Frequency response (Table 1)",
    "plant_bode": "3.5 Bode magnitude of G",
    "identification": "3.5 Identification results",
    "loop_bode": "4.1 Loop shaping: Bode diagram of K G",
    "nyquist": "4.1 Nyquist diagram of K G",
    "compliance": "4.1 Spec compliance",
    "closed_loop": "4.4 Closed-loop step response",
    "sweep": "4.5 Effect of k1 and z",
    "delay": "4.6 Time delay",
    "controller": "The controller, ready to use",
    "appendix": "A. Commands that reproduce every number",
}


@dataclass(frozen=True, slots=True)
class MathStep:
    """One step of a derivation: a sentence, then (optionally) one displayed formula."""

    text: str
    """Plain prose (no markup) shown before the formula."""
    expr: Any = None
    """A SymPy expression or relation (``sympy.Eq``, ``sympy.Le``...), or None."""


@dataclass(frozen=True, slots=True)
class DerivationSection:
    """The worked answer to one theoretical question of the guide."""

    question: str
    """The guide's question number, e.g. ``"2.1"``."""
    title: str
    """A short title, e.g. ``"First-order model of the motor"``."""
    steps: tuple[MathStep, ...]
    """The steps, in order."""
    conclusion: str = ""
    """One closing paragraph of prose."""


@dataclass(frozen=True, slots=True)
class Table1Row:
    """One line of the guide's Table 1 (question 3.4)."""

    frequency_hz: float
    """Sine frequency in Hz."""
    input_amplitude_v: float
    """Amplitude of the input voltage in V."""
    output_amplitude: float
    """Amplitude of the measured speed, in :attr:`output_unit`."""
    output_unit: str = "rad/s"
    """Unit of the output amplitude (the gain in dB is of output/input in these units)."""

    def __post_init__(self) -> None:
        _numbers(self, positive=("frequency_hz", "input_amplitude_v", "output_amplitude"))

    @property
    def gain_db(self) -> float:
        """20 log10(output amplitude / input amplitude)."""
        return 20.0 * math.log10(self.output_amplitude / self.input_amplitude_v)

    @property
    def frequency_rad_s(self) -> float:
        """The frequency in rad/s."""
        return 2.0 * math.pi * self.frequency_hz


@dataclass(frozen=True, slots=True)
class Estimate:
    """A parameter estimate with its confidence interval."""

    value: float
    """Point estimate."""
    ci_low: float
    """Lower end of the confidence interval (``nan`` if unknown)."""
    ci_high: float
    """Upper end of the confidence interval (``nan`` if unknown)."""
    unit: str = ""
    """Unit, e.g. ``"rad/s"``."""


@dataclass(frozen=True, slots=True)
class Identification:
    """One identified first-order model G(s) = k0 a/(s + a) (questions 3.3 and 3.5)."""

    method: str
    """How it was obtained, e.g. ``"step"``, ``"frequency"``, ``"joint"``."""
    k0: Estimate
    """Static gain in (rad/s)/V."""
    a: Estimate
    """Pole in rad/s."""
    confidence: float = 0.95
    """Confidence level of the intervals, in (0, 1)."""
    fit_percent: float = math.nan
    """NRMSE fit in percent (MATLAB ``compare``), ``nan`` if not computed."""
    note: str = ""
    """One line on how the estimate was made."""
    delay_s: float = 0.0
    """The model's dead time in s (0 unless the fit found one), part of every loop."""
    recommended: bool = False
    """Whether this fit is the model comparison's recommended one, refitted (issue 29)."""

    def __post_init__(self) -> None:
        if not 0.0 < float(self.confidence) < 1.0:
            raise ReportError(
                f"Identification.confidence must lie in (0, 1), e.g. 0.95; got {self.confidence!r}"
            )


@dataclass(frozen=True, slots=True, eq=False)
class StepFitData:
    """The measured step response and the fitted model's response (question 3.3)."""

    t_s: np.ndarray
    """Sample times in s."""
    y_measured_rad_s: np.ndarray
    """Measured speed in rad/s."""
    y_model_rad_s: np.ndarray
    """Response of the step-identified model in rad/s."""
    step_v: float = 1.0
    """Step amplitude in V."""
    k0: float = math.nan
    """Identified static gain, for the annotation."""
    a: float = math.nan
    """Identified pole in rad/s, for the annotation (t = t0 + delay + 1/a is marked)."""
    step_time_s: float = 0.0
    """When the input stepped, s (the fit's t0)."""
    offset_rad_s: float = 0.0
    """Output level before the step (the fit's offset), rad/s."""
    delay_s: float = 0.0
    """Identified dead time, s."""

    def __post_init__(self) -> None:
        _arrays(self, ("t_s", "y_measured_rad_s", "y_model_rad_s"))


@dataclass(frozen=True, slots=True, eq=False)
class PlantBodeData:
    """Bode magnitude of G: measured points, fitted model and asymptotes (question 3.5)."""

    measured_w_rad_s: np.ndarray
    """Frequencies of the measured points in rad/s."""
    measured_gain_db: np.ndarray
    """Measured gains in dB."""
    model_w_rad_s: np.ndarray
    """Frequency grid of the fitted model's curve in rad/s."""
    model_gain_db: np.ndarray
    """Fitted model's |G(jw)| in dB."""
    lf_gain_db: float
    """Low-frequency asymptote through the measured points (their 20 log10 k0), in dB."""
    corner_rad_s: float
    """Where the measured points' asymptotes meet (their a), in rad/s (HF slope -20 dB/decade)."""

    def __post_init__(self) -> None:
        _arrays(self, ("measured_w_rad_s", "measured_gain_db"))
        _arrays(self, ("model_w_rad_s", "model_gain_db"))


@dataclass(frozen=True, slots=True, eq=False)
class LoopBodeData:
    """Bode diagram of L = K G with the margins and requisite iv's barrier (4.1)."""

    w_rad_s: np.ndarray
    """Frequency grid in rad/s."""
    magnitude_db: np.ndarray
    """|L(jw)| in dB."""
    phase_deg: np.ndarray
    """arg L(jw) in degrees, unwrapped."""
    crossover_rad_s: float
    """Gain crossover w_c in rad/s (``nan`` if none)."""
    phase_margin_deg: float
    """Phase margin in degrees."""
    gain_margin_db: float
    """Gain margin in dB (``math.inf`` when the phase never crosses -180 deg)."""
    phase_crossover_rad_s: float
    """Phase crossover in rad/s (``math.nan`` when there is none)."""
    barrier_w_rad_s: float
    """Requisite iv: |L| must stay below :attr:`barrier_db` for w above this, in rad/s."""
    barrier_db: float
    """Requisite iv's bound in dB."""
    plant_dead_time_s: float = 0.0
    """The identified plant's own dead time, which the loop carries too, in s."""
    implementation_delay_s: float = 0.0
    """The implementation delay the loop (and every margin above) carries, in s."""
    implementation_text: str = ""
    """Its parts in words, e.g. ``"1.5 ms (ZOH T/2 = 0.5 ms + one sample ..., at T = 1 ms)"``."""
    delay_free_phase_margin_deg: float = math.nan
    """The phase margin of K G without the implementation delay (the plant's dead time
    kept), in degrees."""
    delay_free_gain_margin_db: float = math.nan
    """The gain margin without it, in dB (``math.inf`` without a phase crossover)."""

    def __post_init__(self) -> None:
        _arrays(self, ("w_rad_s", "magnitude_db", "phase_deg"))


@dataclass(frozen=True, slots=True, eq=False)
class NyquistData:
    """The Nyquist plot of L(jw) for w > 0 (the mirror image is drawn for w < 0)."""

    real: np.ndarray
    """Re L(jw)."""
    imag: np.ndarray
    """Im L(jw)."""
    phase_margin_deg: float = math.nan
    """Phase margin, drawn as the angle at the unit circle."""
    label: str = "L(jw)"
    """Legend label."""

    def __post_init__(self) -> None:
        _arrays(self, ("real", "imag"))


@dataclass(frozen=True, slots=True)
class SpecRow:
    """One line of the spec-compliance table, as the verifier reports it."""

    spec: str
    """What is checked, e.g. ``"phase margin"``."""
    relation: str
    """``">="`` or ``"<="``: how achieved must compare with required."""
    required: float
    """The bound."""
    achieved: float
    """The value reached (``inf`` allowed, e.g. an infinite gain margin)."""
    unit: str
    """Unit of required, achieved and margin."""
    margin: float
    """How far inside (> 0) or outside (< 0) the bound, as the verifier computed it."""
    passed: bool
    """The verifier's verdict."""
    counted: bool = True
    """Whether the row counts in the report's verdict: False for a design not used (the
    first-order design beside a design on the full model, shown for comparison)."""

    def __post_init__(self) -> None:
        if self.relation not in (">=", "<="):
            raise ReportError(f"SpecRow.relation must be '>=' or '<='; got {self.relation!r}")


@dataclass(frozen=True, slots=True)
class DesignModel:
    """The model the design was computed on, when it is not the identified first order."""

    kind: str
    """The plant's type name (``"MotorParameters"``, ``"SecondOrderPlant"``)."""
    name: str
    """What it is, in words."""
    parameters: Mapping[str, float]
    """Its parameters as its files name them (``k0``, ``p1``, ``p2`` or ``R``, ``L``...)."""
    poles_rad_s: tuple[float, float]
    """The poles' speeds |p|, dominant (slowest) first, rad/s (ωn, ωn for a complex pair)."""
    lab_pole_rad_s: float
    """The pole the guide calls a for it (the 10a barrier), rad/s."""
    why: str
    """Why the first-order model was not used, with the numbers."""
    box: str
    """What the verification covers (the box over its parameters, or the nominal model)."""
    poles_text: str = ""
    """The poles in words (the two real poles, or the pair with ωn and ζ)."""
    zeta: float = math.nan
    """The damping ratio of a complex pair (nan for real poles)."""


@dataclass(frozen=True, slots=True)
class ControllerSummary:
    """The controller K(s) = (k1/s)(s + z)/z and its discrete form, ready to use."""

    k1: float
    """Integral gain k1 in V/rad (= ki)."""
    z: float
    """Zero in rad/s."""
    sample_period_s: float
    """Sample period T of the discrete form in s."""
    method: str = "tustin"
    """Discretisation: ``"tustin"`` or ``"backward_euler"``."""

    def __post_init__(self) -> None:
        _numbers(self, positive=("k1", "z", "sample_period_s"))
        _one_of(self, "method", ("tustin", "backward_euler"))

    @property
    def pi(self) -> PIController:
        """The controller these gains are: the one home of kp = k1/z and ki = k1."""
        return PIController(self.k1, self.z)

    kp = Forwarded[float]("pi", "Proportional gain k1/z in V s/rad.")
    ki = Forwarded[float]("pi", "Integral gain k1 in V/rad.")

    @property
    def difference_gains(self) -> tuple[float, float]:
        """(q0, q1) of u[k] = u[k-1] + q0 e[k] + q1 e[k-1].

        Tustin maps ki/s to ki T/2 (z+1)/(z-1); backward Euler to ki T z/(z-1).
        """
        from motorloop.discrete_pi import integrator_weights

        c0, c1 = integrator_weights(self.ki, self.sample_period_s, self.method)
        return self.kp + c0, -self.kp + c1


@dataclass(frozen=True, slots=True)
class CornerMargins:
    """The verifier's figures of the loop at one plant of the uncertainty set."""

    k0: float
    """Plant gain in (rad/s)/V."""
    a: float
    """Plant pole in rad/s."""
    figures: Mapping[str, float]
    """Spec name (``pm``, ``gm``, ``hf``, ``delay``...) -> value, in the compliance units."""


@dataclass(frozen=True, slots=True)
class WorstCase:
    """Where the verifier found one spec's worst case in the uncertainty set."""

    spec: str
    """Spec name, e.g. ``"pm"``."""
    value: float
    """The worst value (as in the compliance table)."""
    k0: float
    """k0 of the worst plant."""
    a: float
    """a of the worst plant."""
    location: str
    """``"corner"``, ``"edge"`` or ``"interior"`` of the box."""


@dataclass(frozen=True, slots=True)
class UncertaintyData:
    """The uncertainty set the design and the compliance table cover, and its corners."""

    k0: tuple[float, float]
    """k0 interval in (rad/s)/V."""
    a: tuple[float, float]
    """a interval in rad/s."""
    sources: tuple[str, ...]
    """The fits whose intervals the set is the hull of."""
    confidence: float
    """Confidence level of each fit's interval."""
    dead_time_s: float
    """The loop's dead time at every plant (model dead time + implementation delay), s."""
    corners: tuple[CornerMargins, ...]
    """The four corners with their figures."""
    worst: tuple[WorstCase, ...]
    """Each spec's worst case and where it lies."""
    implementation_delay_s: float = 0.0
    """The implementation delay's share of :attr:`dead_time_s`, in s."""
    widened: tuple[str, ...] = ()
    """One sentence per fit whose intervals were widened: the warning, both intervals."""


@dataclass(frozen=True, slots=True)
class ReportContent:
    """Everything one report shows. Sections left ``None`` are reported as missing."""

    title: str
    """Report title."""
    source: str
    """What the data came from, e.g. ``"sim://lab-motor"`` or a project file."""
    authors: tuple[str, ...] = ()
    """Authors, one per entry."""
    group: str = ""
    """The authors' group, printed under their names (empty: none)."""
    model_summary: str = ""
    """One line on the plant, e.g. the motor constants used."""
    derivations: tuple[DerivationSection, ...] = ()
    """Worked theoretical questions (2.1, 3.1, 3.2, 4.1, 4.2, 4.3), in order."""
    step_fit: StepFitData | None = None
    """Step experiment and fit (3.3)."""
    table1: tuple[Table1Row, ...] | None = None
    """The guide's Table 1 (3.4)."""
    plant_bode: PlantBodeData | None = None
    """Bode magnitude of G with points, model and asymptotes (3.5)."""
    identification: tuple[Identification, ...] | None = None
    """Identified models with CIs, e.g. step and frequency, to compare (3.3, 3.5)."""
    loop_bode: LoopBodeData | None = None
    """Bode diagram of K G (4.1)."""
    nyquist: NyquistData | None = None
    """Nyquist diagram of K G (4.1)."""
    compliance: tuple[SpecRow, ...] | None = None
    """Spec-compliance table from the verifier."""
    closed_loop: tuple[ClosedLoopRun, ...] | None = None
    """Closed-loop runs, real against simulated (4.4)."""
    sweep: SweepData | None = None
    """The k1/z study (4.5)."""
    delay: DelayData | None = None
    """The delay study (4.6)."""
    controller: ControllerSummary | PIDSummary | None = None
    """The final controller: the lab's PI, or the PID a project asked for."""
    design_model: DesignModel | None = None
    """The second-order model designed on, or None for a design on the first order."""
    uncertainty: UncertaintyData | None = None
    """The uncertainty set behind the compliance table, with its corners (4.1)."""
    appendix: Appendix | None = None
    """The commands that reproduce the report from its saved files, and those files."""
    discussion: Mapping[str, tuple[Paragraph, ...]] = field(default_factory=dict)
    """Outline key -> the discussion written from this run's numbers, shown after that item.

    Keys are :data:`~motorloop.reports.layout.OUTLINE` keys (a question such as
    ``"2.1"`` or a section field such as ``"delay"``) plus ``"intro"`` (after the
    summary) and ``"conclusion"`` (at the end). Stages add paragraphs; the assembler
    concatenates what several stages give under one key, in stage order.
    """
    missing: Mapping[str, str] = field(default_factory=dict)
    """Section field name -> why it is missing (shown in the report)."""
    warnings: tuple[str, ...] = ()
    """Values of the project that its data contradict, one sentence each (summary)."""

    def __post_init__(self) -> None:
        unknown = sorted(set(self.missing) - set(SECTIONS))
        if unknown:
            raise ReportError(
                f"ReportContent.missing names unknown section(s) {unknown}; "
                f"valid names are {', '.join(SECTIONS)}"
            )
        object.__setattr__(self, "missing", dict(self.missing))
        object.__setattr__(self, "discussion", {k: tuple(v) for k, v in self.discussion.items()})
        object.__setattr__(self, "authors", tuple(self.authors))

    def missing_reason(self, name: str) -> str | None:
        """Return why section ``name`` is missing, or None if it is present."""
        if getattr(self, name) is not None:
            return None
        return self.missing.get(name, "not provided by the pipeline")
