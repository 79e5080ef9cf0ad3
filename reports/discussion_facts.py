"""The facts chapter 4's discussion is written from (questions 4.1, 4.2 and 4.6).

Plain frozen records: :mod:`motorloop.app.lab_sequence` computes them from this run's
design, verification and simulations; :mod:`.discussion_design` turns them into
sentences. Closed-loop and sweep facts are read from the report's own records
(:mod:`.content_time`), so the text and the tables share one source.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "GainBound",
    "DesignFacts",
    "EnergyFacts",
    "DelayCheck",
    "LabSequenceFacts",
    "BindingSpec",
    "DesignChoice",
    "PlantGainFacts",
    "OvershootFacts",
    "FullDesignFacts",
]


@dataclass(frozen=True, slots=True)
class GainBound:
    """The largest k1 one spec allows, from the closed form of L ≈ k0 k1 e^(−sτ)/s."""

    spec: str
    """``"pm"``, ``"gm"``, ``"hf"`` or ``"delay"`` (the verifier's check names)."""
    k1_max: float
    """The bound on k1 in V/rad (``inf`` when the spec sets none)."""
    slack: float
    """The verifier's worst-case margin over the required value, relative (>= 0 passes)."""


@dataclass(frozen=True, slots=True)
class DesignFacts:
    """What question 4.1's rationale rests on: the cancellation, the binding spec, the bounds."""

    k0: float
    """Plant gain in (rad/s)/V."""
    a: float
    """Plant pole in rad/s."""
    k1: float
    """Chosen integral gain in V/rad."""
    z: float
    """Chosen zero in rad/s."""
    crossover_rad_s: float
    """Gain crossover of K G (delay-free loop as printed in the Bode figure), rad/s."""
    phase_margin_deg: float
    """Phase margin of K G, as in the Bode figure, deg."""
    gain_margin_db: float
    """Gain margin of K G, as in the Bode figure, dB (``inf`` without a phase crossover)."""
    implementation_delay_s: float
    """The sampled loop's own delay (ZOH and one sample), s."""
    dead_time_s: float
    """The identified plant's dead time θ, in the loop always, s."""
    required_delay_s: float
    """The delay the loop must tolerate (4.6), s."""
    pm_required_deg: float
    """Requisite iii, deg."""
    hf_gain_db: float
    """Requisite iv's bound, dB."""
    hf_factor: float
    """Requisite iv's barrier starts at hf_factor a."""
    bounds: tuple[GainBound, ...]
    """One bound per checked spec, in the verifier's order."""
    binding: str
    """The spec with the least relative slack (a :attr:`GainBound.spec`)."""
    nyquist_stable: bool
    """The verifier's stability verdict (no encirclement of −1, no unstable pole)."""

    @property
    def zero_ratio(self) -> float:
        """z/a: 1 is an exact cancellation of the plant pole by the PI zero."""
        return self.z / self.a


@dataclass(frozen=True, slots=True)
class EnergyFacts:
    """Question 4.2: the actuation's peak and transient energy for a reference step."""

    reference_rad_s: float
    """The step r, rad/s."""
    kp: float
    """Proportional gain k1/z, V s/rad: u(0+) = kp r."""
    u_peak_v: float
    """u(0+) = kp r, V."""
    u_final_v: float
    """u∞ = r/k0, V (the voltage that holds the speed in the linear model)."""
    energy_v2_s: float
    """∫(u − u∞)² dt of the delay-free model loop, V² s."""
    energy_double_k1_v2_s: float
    """The same with k1 doubled (z fixed), V² s."""
    energy_double_z_v2_s: float
    """The same with z doubled (k1 fixed), V² s."""
    kp_max: float
    """The kp requisite iv allows, 10^(hf/20) hf_factor/k0 (high-frequency |K G| ≈ kp k0 a/ω)."""


@dataclass(frozen=True, slots=True)
class DelayCheck:
    """One controller tried with the required delay in the loop (4.6, damping at the delay)."""

    label: str
    """What the design is, e.g. ``"delay-free design"``."""
    k1: float
    """Integral gain, V/rad."""
    z: float
    """Zero, rad/s."""
    crossover_rad_s: float
    """Gain crossover, rad/s."""
    phase_margin_deg: float
    """PM of the delay-free loop, deg."""
    delay_margin_s: float
    """The extra delay the delay-free loop tolerates, PM/ωc, s (predicted threshold)."""
    pm_at_delay_deg: float
    """PM with the required delay in the loop, deg (negative: unstable)."""
    overshoot_at_delay_percent: float
    """Overshoot of the simulated step with the required delay, % (``nan`` if unstable)."""
    stable_at_delay: bool
    """Whether the simulated loop with the required delay settles."""


@dataclass(frozen=True, slots=True)
class LabSequenceFacts:
    """Question 4.6 in the lab's own order: naive design, threshold, retuned, robust."""

    delay_s: float
    """The delay tried (the required 20 ms), s."""
    naive: DelayCheck
    """The design with no delay in mind (τ = 0, no implementation delay)."""
    observed_threshold_s: float
    """The smallest simulated delay that destabilises the naive design, s."""
    threshold_resolution_s: float
    """The step of the delay grid the threshold was found on, s."""
    retuned: DelayCheck
    """The design of this report (delay-aware, lab semantics)."""
    robust: DelayCheck | None
    """The design with the margins measured with the delay in the loop, or None."""
    robust_reason: str = ""
    """Why there is no robust design (infeasible specs), or ""."""
    tradeoff_crossover_rad_s: float = math.nan
    """The trade-off curve's crossover at the required delay, rad/s."""
    damping_pm_deg: float = math.nan
    """The damping requirement: PM with the required delay in the loop, deg (nan: none)."""
    damped: DelayCheck | None = None
    """The fastest design meeting the lab specs and that requirement, or None."""
    damped_span: tuple[float, float, float, float] = (math.nan,) * 4
    """That design's crossover curve: (first delay s, its wc rad/s, last delay s, its wc)."""
    pid_report: bool = False
    """Whether the report's design is a PID (``retuned`` is then the PI it started from)."""


@dataclass(frozen=True, slots=True)
class BindingSpec:
    """One spec of the design's own binding list, at the plant of the box where it binds."""

    spec: str
    """``"pm"``, ``"gm"``, ``"hf"`` or ``"delay"`` (the design's binding names)."""
    k0: float
    """Gain of the plant where the spec is worst, (rad/s)/V (the nominal without a box)."""
    a: float
    """Pole of that plant, rad/s."""
    worst: float
    """The spec's figure there: PM deg, GM dB, |KG| dB or delay margin s."""
    required: float
    """The spec's value, in the same unit."""
    tightened: float
    """The spec tightened by the design's safety factor, what the optimum holds."""
    at_corner: bool
    """Whether that plant is a corner of the box (both k0 and a at an end)."""


@dataclass(frozen=True, slots=True)
class DesignChoice:
    """Question 4.1's design rationale: what the optimum maximises, under what, and where."""

    objective: str
    """The design's objective (:class:`~motorloop.optimize.encode.Objective` value)."""
    semantics: str
    """The specs' semantics (``"lab"``: margins with the loop's own delays)."""
    safety: float
    """The relative slack kept on every spec (the safety factor is 1 + safety)."""
    on_box: bool
    """Whether the specs were held over an uncertainty box (else on the nominal plant)."""
    k0_range: tuple[float, float]
    """The box's k0 interval, (rad/s)/V (the nominal twice without a box)."""
    a_range: tuple[float, float]
    """The box's a interval, rad/s."""
    binding: tuple[BindingSpec, ...]
    """The design's binding list, in its order, each where it binds."""
    k1: float
    """The optimum's k1, V/rad."""


@dataclass(frozen=True, slots=True)
class PlantGainFacts:
    """Why the plant's closed loop is less damped than the model's (4.4), in numbers."""

    model_k0: float
    """The fitted k0 the design uses, (rad/s)/V."""
    plant_gain: float
    """The plant's small-signal gain, from the bench's staircase, (rad/s)/V."""
    delay_s: float
    """The extra delay of the run explained (the largest of the closed-loop runs), s."""
    model_crossover_rad_s: float
    """ωc of the loop with the fitted k0, rad/s."""
    plant_crossover_rad_s: float
    """ωc of the same loop with the plant's gain, rad/s."""
    model_pm_at_delay_deg: float
    """PM of the model's loop with :attr:`delay_s` added, deg."""
    plant_pm_at_delay_deg: float
    """PM of the loop with the plant's gain and :attr:`delay_s` added, deg."""
    plant_overshoot_percent: float
    """The plant run's overshoot at :attr:`delay_s`, %."""
    model_overshoot_percent: float
    """The model run's overshoot at :attr:`delay_s`, %."""
    u_peak_v: float
    """The plant run's peak input, V."""
    u_limit_v: float
    """The actuator's limit, V."""

    @property
    def saturated(self) -> bool:
        """Whether the plant run's input reaches the limit."""
        return self.u_peak_v >= (1.0 - 1e-6) * self.u_limit_v


@dataclass(frozen=True, slots=True)
class OvershootFacts:
    """Why z ≈ a leaves a nearly first-order loop, and where its overshoot comes from."""

    z: float
    """The zero, rad/s."""
    a: float
    """The plant pole, rad/s."""
    crossover_rad_s: float
    """ωc of the loop (its delays in), rad/s."""
    phase_margin_deg: float
    """PM of the loop, deg."""
    mismatch_lag_deg: float
    """atan(ωc/a) − atan(ωc/z): the phase the z/a mismatch costs at ωc, deg."""
    loop_delay_s: float
    """The loop's own delay θ (dead time and implementation), s."""
    delay_s: float
    """The required delay τ added (4.6), s."""
    pm_at_delay_deg: float
    """PM with τ added, deg (the margin engine's)."""
    overshoot_free_percent: float
    """The model's simulated overshoot without τ, % (nan if not simulated)."""
    overshoot_at_delay_percent: float
    """The model's simulated overshoot with τ, % (nan if unstable or not simulated)."""
    rule_overshoot_percent: float = math.nan
    """The overshoot ζ ≈ PM/100 predicts at :attr:`pm_at_delay_deg`, %."""

    @property
    def delay_lag_deg(self) -> float:
        """ωc θ: the phase the loop's own delay costs at ωc, deg."""
        return math.degrees(self.crossover_rad_s * self.loop_delay_s)

    @property
    def extra_lag_deg(self) -> float:
        """ωc τ: the phase the required delay costs at ωc, deg (|L| and so ωc unchanged)."""
        return math.degrees(self.crossover_rad_s * self.delay_s)


@dataclass(frozen=True, slots=True)
class FullDesignFacts:
    """What 4.1's discussion of a design on the full (second-order) model rests on.

    Every figure is of the continuous loop on the full model with the implementation
    delay (the Loop engine's margins, the verifier's verdicts); the first-order design's
    are the same figures of the design that was not used.
    """

    name: str
    """The model designed on, in words."""
    why: str
    """Why the first-order model was not used, with the numbers."""
    box: str
    """What the verification covers."""
    p1: float
    """The dominant (slow) pole, rad/s: what the guide's a stands for here (nan: a pair)."""
    p2: float
    """The second (fast) pole, rad/s (nan for a complex pair)."""
    wn_rad_s: float
    """ωn of the denominator s² + 2ζωn s + ωn², rad/s (real poles too: √(p1 p2))."""
    zeta: float
    """ζ of that denominator (< 1: a complex pair; > 1: real poles)."""
    poles: str
    """The poles in words (the pair with ωn and ζ, or the two real poles)."""
    lab_pole_rad_s: float
    """The a the 10a barrier is placed against (the first-order reduction's), rad/s."""
    k1: float
    """The design's k1, V/rad."""
    z: float
    """The design's zero, rad/s."""
    crossover_rad_s: float
    """Gain crossover of the loop, rad/s."""
    phase_margin_deg: float
    """PM of the loop, deg."""
    gain_margin_db: float
    """GM of the loop, dB (``inf`` without a phase crossover)."""
    delay_margin_s: float
    """Delay margin of the loop, s."""
    loop_delay_s: float
    """The loop's whole delay θ (dead time and implementation delay), s."""
    budget_pm_deg: float
    """90° + atan(ωc/z) − (the plant's lag at ωc) − ωc θ: the phase budget, deg."""
    overshoot_percent: float
    """The design's unit-step overshoot on the full model (continuous, linear), %."""
    binding: tuple[str, ...]
    """The specs the synthesis reports binding."""
    missed: tuple[str, ...]
    """Specs the design misses on the full model (empty: all met over the stated box)."""
    first_k1: float
    """The first-order design's k1, V/rad."""
    first_z: float
    """The first-order design's zero, rad/s."""
    first_figures: tuple[tuple[str, float], ...]
    """Its (spec, figure) on the full model: pm deg, gm dB, hf dB, delay s."""
    first_missed: tuple[str, ...]
    """Specs it misses on the full model."""
    first_overshoot_percent: float
    """Its unit-step overshoot on the full model, %."""

    @property
    def is_resonant(self) -> bool:
        """Whether the plant's poles are a complex pair."""
        return self.zeta < 1.0

    @property
    def plant_lag_deg(self) -> float:
        """arg(ωn² − ωc² + j 2ζωn ωc), deg: the plant's lag at ωc (both poles' together)."""
        w, wn = self.crossover_rad_s, self.wn_rad_s
        return math.degrees(math.atan2(2.0 * self.zeta * wn * w, wn * wn - w * w))

    @property
    def lag_p1_deg(self) -> float:
        """atan(ωc/p1), deg."""
        return math.degrees(math.atan(self.crossover_rad_s / self.p1))

    @property
    def lag_p2_deg(self) -> float:
        """atan(ωc/p2), deg: what the second pole costs at ωc."""
        return math.degrees(math.atan(self.crossover_rad_s / self.p2))

    @property
    def lead_z_deg(self) -> float:
        """atan(ωc/z), deg."""
        return math.degrees(math.atan(self.crossover_rad_s / self.z))

    @property
    def delay_lag_deg(self) -> float:
        """ωc θ, deg."""
        return math.degrees(self.crossover_rad_s * self.loop_delay_s)
