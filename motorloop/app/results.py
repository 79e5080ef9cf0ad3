"""The pipeline's typed results: what each stage hands to the stages after it.

:class:`PipelineResult` holds one frozen record per stage that produces objects other
stages need: :class:`IdentifiedModel` (identify), :class:`DesignOutcome` (design) and
:class:`VerificationOutcome` (verify). A stage receives the result so far and returns a
:class:`StageOutput`: its report fields and the result with its own part filled in.
``motorloop.app.assemble.run_pipeline`` returns the final result beside the report's
content, so model and design files can be written from the very objects the report shows.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from motorloop.controller import PIController
from motorloop.loopdelay import ImplementationDelay
from motorloop.model import FirstOrderPlant, MotorParameters, SecondOrderPlant
from motorloop.specs import Specs

if TYPE_CHECKING:
    from motorloop.optimize.pid_result import PIDDesign

__all__ = [
    "DesignInputs",
    "DesignOutcome",
    "FullModel",
    "IdentifiedModel",
    "PipelineResult",
    "StageOutput",
    "StageUnavailable",
    "StudyOutcome",
    "UncertaintySet",
    "VerificationOutcome",
    "WidenedInterval",
]


class StageUnavailable(Exception):  # noqa: N818 (a signal, not an error the user caused)
    """Raised by a stage that cannot produce its results; the message says why."""


@dataclass(frozen=True, slots=True)
class WidenedInterval:
    """One fit's 95 % intervals widened because its residuals are correlated."""

    label: str
    """The fit (``"step"``, ``"frequency"``, ``"joint"``)."""
    autocorrelation: float
    """Lag-1 autocorrelation of its residuals."""
    factor: float
    """How much too narrow its intervals are, sqrt((1 + rho)/(1 - rho))."""
    k0: tuple[tuple[float, float], tuple[float, float]]
    """k0's interval as fitted and widened, (rad/s)/V."""
    a: tuple[tuple[float, float], tuple[float, float]]
    """a's interval as fitted and widened, rad/s."""


@dataclass(frozen=True, slots=True)
class UncertaintySet:
    """The plant box the design and the verification cover: the hull of 95 % intervals.

    Each fit's interval alone covers its noise only; the step and frequency estimates of a
    real motor disagree (dry friction and the dead zone lower a step's large-signal gain),
    so the box is the hull of every fit's interval, which covers the model error too.
    """

    k0: tuple[float, float]
    """k0 interval in (rad/s)/V: [min of the fits' lower ends, max of their upper ends]."""
    a: tuple[float, float]
    """a interval in rad/s, likewise."""
    sources: tuple[str, ...]
    """The fits whose intervals the hull takes (e.g. ``("step", "frequency", "joint")``)."""
    confidence: float = 0.95
    """The confidence level of each fit's interval."""
    widened: tuple[WidenedInterval, ...] = ()
    """The fits whose residual checks failed, with the intervals before and after widening."""

    def corners(self) -> tuple[tuple[float, float], ...]:
        """Return the four (k0, a) corners, k0 varying slowest."""
        return tuple((k0, a) for k0 in self.k0 for a in self.a)

    def to_dict(self) -> dict[str, Any]:
        """Return the file form (``"k0"``/``"a"`` as [lo, hi], the definition)."""
        return {
            "k0": list(self.k0),
            "a": list(self.a),
            "definition": (
                f"hull of the {self.confidence:.0%} intervals of the "
                + ", ".join(self.sources)
                + " fits"
                + "".join(
                    f"; the {w.label} fit's widened {w.factor:.3g}x in log space "
                    f"(residual lag-1 autocorrelation {w.autocorrelation:.3f})"
                    for w in self.widened
                )
            ),
        }


@dataclass(frozen=True, slots=True)
class IdentifiedModel:
    """The identify stage's outcome: the chosen model, every fit, the box, the points."""

    plant: FirstOrderPlant
    """The model the design uses (the last of :attr:`fits`: joint when both exist)."""
    label: str
    """Which fit it is: ``"step"``, ``"frequency"`` or ``"joint"``."""
    fits: tuple[tuple[str, Any], ...]
    """Every fit by label, in order (step, frequency, joint)."""
    box: UncertaintySet
    """The uncertainty set (hull of the fits' 95 % intervals)."""
    frequency_data: Any = None
    """The measured frequency points (:class:`~motorloop.identify.FrequencyData`) or None."""
    facts: Any = None
    """Chapter 3's facts for the discussion (:class:`~motorloop.app.facts_model.IdentifyFacts`)."""
    logs: Mapping[str, bytes] = field(default_factory=dict)
    """The experiment logs of a simulated run, file name -> bytes (empty for data files)."""
    operating_point: Any = None
    """Where an incremental model from a step log holds
    (:class:`~motorloop.app.datachecks.OperatingPoint`), or None for a step from rest."""

    @property
    def fit(self) -> Any:
        """The chosen fit object (what the model file is written from)."""
        return dict(self.fits)[self.label]


@dataclass(frozen=True, slots=True)
class FullModel:
    """The second-order model a design is computed on instead of the first order, and why.

    Either the project's motor fails the first-order check (its constants give the full
    model, the inductance kept) or the step log's model comparison recommends a second
    order (:mod:`motorloop.app.full_model`).
    """

    plant: MotorParameters | SecondOrderPlant
    """The model designed on (its own dead time, without the implementation delay)."""
    name: str
    """What it is, in words (``"full motor model (inductance kept)"``...)."""
    reduction: Any = None
    """The failed first-order check (:class:`~motorloop.derivation.validity.ReductionCheck`)."""
    comparison: Any = None
    """The comparison that recommends it (:class:`~motorloop.identify.adequacy.ModelComparison`)."""

    @property
    def is_resonant(self) -> bool:
        """Whether the two poles are a complex pair (L/R comparable to J/b)."""
        from motorloop.optimize.full import has_complex_poles

        return has_complex_poles(self.plant)

    @property
    def natural(self) -> tuple[float, float]:
        """(wn in rad/s, zeta) of the denominator s^2 + 2 zeta wn s + wn^2 (real poles too)."""
        from motorloop.model import natural_form

        return natural_form(self.plant)

    @property
    def poles_rad_s(self) -> tuple[float, float]:
        """The poles' speeds |p| (p1 <= p2), rad/s: p1 the dominant one; wn, wn for a pair."""
        if self.is_resonant:
            wn, _ = self.natural
            return wn, wn
        from motorloop.optimize.full import full_poles

        _, p1, p2 = full_poles(self.plant)
        return p1, p2

    def poles_text(self) -> str:
        """Return the poles in words: ``−61.86 and −107.8 rad/s``, or the pair with wn, zeta."""
        from motorloop.reports.layout import fmt

        if self.is_resonant:
            wn, zeta = self.natural
            pole = self.plant.full_poles_rad_s()[1]  # the one above the real axis
            return (
                f"a complex pair −{fmt(-pole.real)} ± j{fmt(pole.imag)} rad/s "
                f"(ωn = {fmt(wn)} rad/s, ζ = {fmt(zeta, 3)})"
            )
        p1, p2 = self.poles_rad_s
        return f"−{fmt(p1)} and −{fmt(p2)} rad/s"

    @property
    def lab_pole_rad_s(self) -> float:
        """The pole the guide calls a for this plant (the 10a barrier), rad/s."""
        from motorloop.model import lab_pole_rad_s

        return lab_pole_rad_s(self.plant)


@dataclass(frozen=True, slots=True)
class DesignInputs:
    """Everything a design is computed from; every stage that designs uses these."""

    nominal: FirstOrderPlant
    """The identified plant (its own dead time, without the implementation delay)."""
    specs: Specs
    """The project's specs (``delay_s`` is the tolerated delay beyond the loop's own)."""
    implementation: ImplementationDelay
    """The sampled controller's delay, carried in the loop beside the plant's dead time."""
    safety: float
    """Relative slack kept on every binding spec."""
    box: UncertaintySet | None = None
    """The uncertainty set designed over, or None for the nominal plant alone."""
    full: FullModel | None = None
    """The second-order model designed on instead of :attr:`nominal`, or None."""

    def loop(self, controller: Any) -> Any:
        """Return the :class:`~motorloop.loop.Loop` the design is on, with ``controller``.

        The full model's when there is one, else the first-order nominal's, with the
        implementation delay.
        """
        from motorloop.loop import Loop

        plant = self.nominal if self.full is None else self.full.plant
        return Loop(plant, controller, implementation=self.implementation)

    def first_order(self) -> DesignInputs:
        """Return these inputs without the full model: the first-order design's."""
        from dataclasses import replace

        return replace(self, full=None)

    @property
    def loop_plant(self) -> FirstOrderPlant:
        """The plant as the loop sees it: the implementation delay added to its dead time."""
        return self.implementation.in_loop(self.nominal)

    def plant_box(self) -> Any:
        """Return the :class:`~motorloop.optimize.PlantBox` around :attr:`loop_plant`, or None."""
        if self.box is None:
            return None
        from motorloop.optimize.box import PlantBox

        return PlantBox.around(self.loop_plant, self.verify_box())

    def verify_box(self) -> Any:
        """Return the set's intervals as the one box record (an ``UncertaintyBox``), or None."""
        if self.box is None:
            return None
        from motorloop.uncertainty_box import UncertaintyBox

        return UncertaintyBox(k0=self.box.k0, a=self.box.a)


@dataclass(frozen=True, slots=True)
class DesignOutcome:
    """The design stage's outcome: the synthesis result and what it was computed from."""

    inputs: DesignInputs
    """The design inputs."""
    design: Any
    """The :class:`~motorloop.optimize.PIDesign` (or a frequency-grid design)."""
    pid: PIDDesign | None = None
    """The :class:`~motorloop.optimize.pid_result.PIDDesign` a project asking for a PID
    gets on the same inputs, the design the report recommends; None for the lab's PI."""

    @property
    def recommended(self) -> Any:
        """The controller the report recommends and judges: the PID when there is one."""
        return self.controller if self.pid is None else self.pid.controller

    @property
    def controller(self) -> PIController:
        """The designed PI."""
        return self.design.controller  # type: ignore[no-any-return]


@dataclass(frozen=True, slots=True)
class VerificationOutcome:
    """The verify stage's outcome."""

    report: Any
    """The :class:`~motorloop.verify.VerificationReport` over the box."""
    rows: tuple[Any, ...] = ()
    """The compliance table's rows (:class:`~motorloop.reports.content.SpecRow`)."""
    first_order: Any = None
    """With a design on the full model: the first-order design not used, judged on it
    (:class:`~motorloop.app.full_model.FirstOrderOnFull`); else None."""


@dataclass(frozen=True, slots=True)
class StudyOutcome:
    """The run stage's outcome that later stages read: how it simulated, and the sweep."""

    setting: Any
    """The :class:`~motorloop.app.studies.LoopSetting` of every closed loop."""
    sweep: Any
    """The k1/z study (:class:`~motorloop.reports.content_time.SweepData`)."""
    closed_loop: tuple[Any, ...] = ()
    """The closed-loop bench runs of 4.4 (``ClosedLoopRun``), empty without a bench."""


@dataclass(frozen=True, slots=True)
class PipelineResult:
    """The typed objects the stages produced so far (None where a stage did not run)."""

    model: IdentifiedModel | None = None
    """The identification."""
    design: DesignOutcome | None = None
    """The design."""
    verification: VerificationOutcome | None = None
    """The verification."""
    studies: StudyOutcome | None = None
    """The run stage's simulation setting and k1/z study."""

    def need_model(self, stage: str) -> IdentifiedModel:
        """Return the model, or raise :class:`StageUnavailable` naming ``stage``."""
        if self.model is None:
            raise StageUnavailable(
                f"the {stage} stage needs the identified model, which is missing"
            )
        return self.model

    def need_design(self, stage: str) -> DesignOutcome:
        """Return the design, or raise :class:`StageUnavailable` naming ``stage``."""
        if self.design is None:
            raise StageUnavailable(f"the {stage} stage needs the design, which is missing")
        return self.design

    def _model(self) -> IdentifiedModel:
        if self.model is None:
            raise StageUnavailable("the run has no identified model (the identify stage failed)")
        return self.model

    def _design(self) -> DesignOutcome:
        if self.design is None:
            raise StageUnavailable("the run has no design (the design stage failed)")
        return self.design

    @property
    def plant(self) -> FirstOrderPlant:
        """The identified plant (without the implementation delay)."""
        return self._model().plant

    @property
    def box(self) -> UncertaintySet:
        """The uncertainty set."""
        return self._model().box

    @property
    def controller(self) -> PIController:
        """The designed PI."""
        return self._design().controller

    @property
    def implementation_delay(self) -> ImplementationDelay:
        """The implementation delay the design carries."""
        return self._design().inputs.implementation

    @property
    def sample_period_s(self) -> float:
        """The controller's sample period in s."""
        return self.implementation_delay.sample_period_s

    @property
    def specs(self) -> Specs:
        """The project's specs the design meets."""
        return self._design().inputs.specs


@dataclass(frozen=True, slots=True)
class StageOutput:
    """What one stage returns: report fields (and ``discussion``) and the updated result."""

    fields: Mapping[str, Any] = field(default_factory=dict)
    """ReportContent fields by name; ``"discussion"`` maps outline keys to paragraphs."""
    result: PipelineResult | None = None
    """The result with this stage's part filled in; None leaves it unchanged."""
