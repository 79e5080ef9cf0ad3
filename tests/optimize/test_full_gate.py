"""The full-model design is the optimum or an error, on any CPU: starts, scaling and gate."""

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from motorloop import MotorParameters, Specs
from motorloop.defaults import LAB_MOTOR
from motorloop.errors import SolverError
from motorloop.optimize import full
from motorloop.optimize.full import design_full, full_figures, full_poles
from motorloop.optimize.loop_margins import violated

sys.path.insert(0, str(Path(__file__).parent))
import oracle  # noqa: E402

_SLOW = settings(
    max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


@pytest.fixture(scope="module")
def reference():
    return {s: design_full(LAB_MOTOR, Specs(semantics=s)) for s in ("lab", "robust")}


class _FakeSolver:
    """Answers every solve with a fixed point and status, as a diverged IPOPT does."""

    def __init__(self, x, status, g=None):
        self.x, self.status = x, status
        self.g = np.zeros(6) if g is None else g

    def __call__(self, **_):
        return {"x": self.x, "g": self.g, "f": 0.0, "lam_g": np.zeros(6)}

    def stats(self):
        ok = self.status == "Solve_Succeeded"
        return {"success": ok, "return_status": self.status, "iter_count": 3}


def test_a_diverged_solve_is_never_a_design(monkeypatch):
    # The EPYC failure: IPOPT stops with Invalid_Number_Detected at x = (110, 355, ...),
    # its g reads as satisfied and its objective beats the real optimum.
    bad = _FakeSolver(np.array([110.52, 354.856, -12.423, -5.992]), "Invalid_Number_Detected")
    monkeypatch.setattr(full, "_solver", lambda: (bad, bad))
    with pytest.raises(SolverError, match="no start converged"):
        design_full(LAB_MOTOR, Specs(semantics="robust"))


def test_an_optimum_that_fails_its_recomputed_figures_is_refused(monkeypatch, reference):
    # A 'converged' point whose gain is 3x the optimum's: its own g claim feasibility,
    # the margin engine's figures say PM and GM fail. The gate names them.
    d = reference["robust"]
    k0, p1, _ = full_poles(LAB_MOTOR)
    x = np.array([math.log(3 * d.k1 * k0 / p1), math.log(d.z / p1), 0.0, 0.0])
    monkeypatch.setattr(full, "_solver", lambda: (_FakeSolver(x, "Solve_Succeeded"),))
    with pytest.raises(SolverError, match=r"misses .*pm"):
        design_full(LAB_MOTOR, Specs(semantics="robust"))


@_SLOW
@given(
    semantics=st.sampled_from(["lab", "robust"]),
    offsets=st.lists(st.floats(-2.0, 2.0), min_size=4, max_size=4),
)
def test_the_design_does_not_depend_on_the_starts(monkeypatch, reference, semantics, offsets):
    original = full._start

    def shifted(*args):
        return [v + o for v, o in zip(original(*args), offsets, strict=True)]

    with monkeypatch.context() as m:
        m.setattr(full, "_start", shifted)
        d = design_full(LAB_MOTOR, Specs(semantics=semantics))
    assert_allclose([d.k1, d.z], [reference[semantics].k1, reference[semantics].z], rtol=1e-6)


@_SLOW
@given(c=st.floats(1e-3, 1e3), semantics=st.sampled_from(["lab", "robust"]))
def test_time_scaling_the_motor_scales_the_controller(reference, c, semantics):
    # J, L -> J/c, L/c gives G(s/c): poles times c. With the delay over c (the barrier
    # follows a), the optimum is K(s/c): k1 and z times c.
    sym = LAB_MOTOR.symbol_values()
    motor = MotorParameters.from_symbols(**{**sym, "J": sym["J"] / c, "L": sym["L"] / c})
    specs = Specs(semantics=semantics, delay_s=0.02 / c)
    d = design_full(motor, specs)
    ref = reference[semantics]
    assert_allclose([d.k1, d.z], [c * ref.k1, c * ref.z], rtol=1e-6)


@_SLOW
@given(
    r=st.floats(0.5, 2.0), inductance=st.floats(0.3, 3.0), j=st.floats(0.5, 2.0),
    semantics=st.sampled_from(["lab", "robust"]),
)  # fmt: skip
def test_full_model_design_over_random_motors_is_the_brute_force_optimum(
    r, inductance, j, semantics
):
    sym = LAB_MOTOR.symbol_values()
    scaled = {"R": sym["R"] * r, "L": sym["L"] * inductance, "J": sym["J"] * j}
    motor = MotorParameters.from_symbols(**{**sym, **scaled})
    _, (d2, d1, d0) = motor.full_coefficients()
    assume(d1 * d1 > 4.1 * d2 * d0)  # real poles (a complex pair: test_full_resonant.py)
    specs = Specs(semantics=semantics)
    k0, p1, p2 = full_poles(motor)
    d = design_full(motor, specs)
    assert not violated(full_figures(motor, d.controller, specs), specs, 0.0, 1e-6)
    oracle.EXTRA_POLE["p2"] = p2
    try:
        # The oracle's plant pole is p1; the barrier stays at 10 a of the lab's reduction.
        at_a = dataclasses.replace(specs, hf_factor=specs.hf_factor * motor.first_order().a / p1)
        k1, _ = oracle.best_design(k0, p1, 0.0, at_a, n_z=120)
        f = oracle.figures(k0, p1, 0.0, d.k1, d.z, at_a)
    finally:
        oracle.EXTRA_POLE["p2"] = None
    assert_allclose(d.k1, k1, rtol=1e-5)  # the brute force optimum ...
    assert f["pm_deg"] >= 80 - 1e-6 and f["gm_db"] >= 20 - 1e-6  # ... and feasible by it
    assert f["dm_s"] >= 0.02 * (1 - 1e-6)
