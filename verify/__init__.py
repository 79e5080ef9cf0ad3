"""motorloop.verify: independent margins, step metrics, closed-loop simulation and spec checks.

Nothing here imports the optimiser or the derivation's compiled formulas: the margins
come from the loop's polynomials (:mod:`.margin_engine`) or from the loop's definition
(:mod:`.fast`), so the verifier is an independent check of every design.
"""

from __future__ import annotations

from motorloop._lazy import lazy_package

_HOME = {
    "RationalLoop": ".rational",
    "HeadlineMargins": ".margin_engine",
    "Margins": ".margin_engine",
    "GainCrossover": ".margin_engine",
    "PhaseCrossover": ".margin_engine",
    "margins": ".margin_engine",
    "is_stable": ".stability",
    "closed_loop_poles": ".stability",
    "FastMargins": ".fast",
    "pi_loop_margins": ".fast",
    "FastSensitivity": ".fast_sensitivity",
    "pi_loop_sensitivity": ".fast_sensitivity",
    "pi_loop_disk_margin": ".fast_sensitivity",
    "SensitivityPeaks": ".sensitivity",
    "sensitivity_peaks": ".sensitivity",
    "DiskMargin": ".disk",
    "disk_margin": ".disk",
    "DiscreteLoop": ".sampled",
    "SampledMargins": ".sampled",
    "discrete_margins": ".sampled",
    "zoh_sample": ".zoh",
    "sampled_pi_loop": ".zoh",
    "MeasuredLoop": ".frd",
    "MeasuredMargins": ".frd",
    "frd_margins": ".frd",
    "StepMetrics": ".metrics",
    "step_metrics": ".metrics",
    "SimulationOptions": ".options",
    "Discretisation": ".options",
    "AntiWindup": ".options",
    "Reference": ".options",
    "SimulationResult": ".simulation",
    "simulate": ".simulation",
    "simulate_batch": ".simulation",
    "simulate_motor": ".simulation",
    "LoopRecord": ".compare",
    "Comparison": ".compare",
    "run_loop": ".compare",
    "side_by_side": ".compare",
    "from_adapter": ".compare",
    "first_order_plant": ".compare",
    "motor_plant": ".compare",
    "UncertaintyBox": "motorloop.uncertainty_box",
    "SpecCheck": ".verification",
    "Counterexample": ".verification",
    "VerificationReport": ".verification",
    "verify_design": ".verification",
    "SweepStudy": ".studies",
    "RootLocus": ".studies",
    "DelayStudy": ".studies",
    "sweep": ".studies",
    "root_locus": ".studies",
    "delay_study": ".studies",
    "strategies": ".strategies",  # the Hypothesis strategies module itself
}

__all__, __getattr__, __dir__ = lazy_package(__name__, _HOME)
