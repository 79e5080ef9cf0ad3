"""The certified closed form of the max-k1 design against the NLP, and its fallbacks."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from motorloop.model import FirstOrderPlant
from motorloop.optimize.batch import design_many
from motorloop.optimize.certificate import certify
from motorloop.optimize.closed_form import _params, closed_form_optimum, covered
from motorloop.optimize.closed_form_one import CLOSED_FORM, NLP
from motorloop.optimize.design import design_pi, encode_design
from motorloop.optimize.solve import solve
from motorloop.optimize.warmstart import closed_form_start, grid_starts, ranked_starts
from motorloop.specs import Specs

sys.path.insert(0, str(Path(__file__).parent))
from design_strategies import plants, spec_sets  # noqa: E402


def _nlp(enc):
    return solve(enc, ranked_starts(enc)) or solve(
        enc, [*closed_form_start(enc), *grid_starts(enc, count=4)]
    )


def _closed(enc):
    return closed_form_optimum(enc.p[:, None], enc.lbx[1:])


specs_st, plant_st = spec_sets(), plants()


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    plant=plant_st,
    specs=specs_st,
    safety=st.one_of(st.just(0.0), st.floats(0.0, 0.3)),
    z_min_ratio=st.one_of(st.none(), st.floats(0.01, 3.0)),
)
def test_closed_form_equals_the_nlp_wherever_it_certifies(plant, specs, safety, z_min_ratio):
    z_min = None if z_min_ratio is None else z_min_ratio * plant.a
    enc = encode_design([plant], specs, "ki", safety=safety, z_min_rad_s=z_min)
    cf = _closed(enc)
    sol = _nlp(enc)
    event(f"certified={bool(cf.certified[0])}, semantics={specs.semantics.value}")
    if not cf.certified[0]:
        return
    # A certified answer is feasible, so the NLP finds the same optimum.
    assert sol is not None
    assert_allclose(cf.log_kappa[0], sol.log_k1, atol=1e-9)
    assert_allclose(cf.log_zeta[0], sol.log_z, atol=1e-9)


@pytest.mark.parametrize("semantics", ["lab", "robust"])
@pytest.mark.parametrize(
    ("k0", "a", "dead"),
    [(18.5, 40.0, 0.0), (2.5, 5.0, 0.0), (18.5, 40.0, 0.003), (1.0, 150.0, 0.0)],
)
def test_the_lab_designs_are_answered_by_the_closed_form(k0, a, dead, semantics):
    plant, specs = FirstOrderPlant(k0, a, dead), Specs(semantics=semantics)
    d = design_pi(plant, specs)
    enc = encode_design([plant], specs, "ki")
    sol = _nlp(enc)
    # The closed form has no GM bound: where GM binds (robust semantics), the NLP answers.
    assert d.method == (NLP if "gm" in d.binding else CLOSED_FORM)
    assert d.summary()["method"] == d.method
    if semantics == "lab" and dead == 0.0:  # GM is infinite there
        assert d.method == CLOSED_FORM
    if d.method == CLOSED_FORM:
        assert_allclose(math.log(d.k1 / enc.k1_scale), sol.log_k1, atol=1e-9)
        assert_allclose(math.log(d.z / enc.z_scale), sol.log_z, atol=1e-9)
        binding, multipliers = sol.binding(enc)
        assert d.binding == binding
        for name in binding:
            assert_allclose(d.multipliers[name], multipliers[name], rtol=1e-5)


def test_the_binding_spec_changes_where_the_derivation_says():
    # The lab's motor: PM and delay bind together at x = pm/(T_s - T), the kink of the
    # derivation; a longer tolerated delay leaves the delay spec alone (its stationary
    # point); a fast plant leaves PM and HF (the quartic).
    from motorloop.derivation import compiled

    plant = FirstOrderPlant(18.5, 40.0)
    d = design_pi(plant, Specs())
    assert d.method == CLOSED_FORM and d.binding == ("pm", "delay")
    x = compiled.pi_cf_pm_delay_crossover(math.radians(80.0), 0.0, 40.0 * 0.02, m=compiled.NUMPY)
    assert_allclose(d.figures.crossover_rad_s / plant.a, x, rtol=1e-12)
    alone = design_pi(plant, Specs(delay_s=0.05))
    assert alone.method == CLOSED_FORM and alone.binding == ("delay",)
    slope = compiled.pi_cf_phase_gain_slope(
        alone.figures.crossover_rad_s / plant.a, 0.0, 40.0 * 0.05, m=compiled.NUMPY
    )
    assert abs(slope) < 1e-8
    fast = design_pi(FirstOrderPlant(2.5, 5.0), Specs())
    assert fast.method == CLOSED_FORM and fast.binding == ("pm", "hf")


def test_uncovered_problems_fall_back_to_the_nlp_and_say_so():
    plant = FirstOrderPlant(2.5, 5.0)
    energy = design_pi(plant, objective="energy", target_crossover_rad_s=10.0)
    crossover = design_pi(plant, objective="crossover")
    assert energy.method == NLP and crossover.method == NLP
    enc = encode_design([plant, FirstOrderPlant(2.6, 5.2)], Specs(), "ki")
    assert not covered(enc.p[:, None], enc.lbg[-1:], len(enc.plants))[0]


def test_the_certificate_refuses_a_feasible_point_that_is_not_the_optimum():
    enc = encode_design([FirstOrderPlant(2.5, 5.0)], Specs(), "ki")
    cf = _closed(enc)
    assert cf.certified[0]
    q = _params(enc.p[:, None], np.exp(enc.lbx[1:]))
    # Lower the gain a little from the optimum: still feasible, nothing binds.
    lower = certify(cf.log_kappa - 1e-3, cf.log_zeta, np.ones(1), q, np.ones(1, bool))
    assert not lower.certified[0]
    # Raise it a little: the PM and HF specs are missed.
    higher = certify(cf.log_kappa + 1e-6, cf.log_zeta, np.ones(1), q, np.ones(1, bool))
    assert not higher.certified[0]


@settings(max_examples=10, deadline=None)
@given(
    k0=st.lists(st.floats(0.1, 100.0), min_size=3, max_size=12),
    a=st.floats(1.0, 100.0),
    semantics=st.sampled_from(["lab", "robust"]),
)
def test_the_batch_takes_the_same_closed_form_as_design_pi(k0, a, semantics):
    specs = Specs(semantics=semantics)
    plants = [FirstOrderPlant(k, a * (1 + 0.1 * i)) for i, k in enumerate(k0)]
    batch = design_many(plants, specs)
    for i, plant in enumerate(plants):
        d = design_pi(plant, specs)
        assert batch.method[i] == d.method
        assert batch.rows()[i]["method"] == d.method
        tol = 1e-9 if d.method == CLOSED_FORM else 1e-6  # the NLP's own tolerance
        assert_allclose(batch.k1[i], d.k1, rtol=tol)
        assert_allclose(batch.z[i], d.z, rtol=tol)
        assert batch.binding[i] == d.binding


def test_a_closed_form_row_whose_figures_fail_is_an_error_not_a_design(monkeypatch):
    from dataclasses import replace

    from motorloop.optimize import batch

    plants = [FirstOrderPlant(2.5, 5.0), FirstOrderPlant(18.52, 40.0)]
    real = batch.closed_form_optimum

    def overshooting(p, log_zeta_min):
        out = real(p, log_zeta_min)
        return replace(out, log_kappa=out.log_kappa + np.array([0.0, math.log(3.0)]))

    monkeypatch.setattr(batch, "closed_form_optimum", overshooting)
    out = design_many(plants)
    assert out.method == (CLOSED_FORM, CLOSED_FORM) and out.status[0] == "Solve_Succeeded"
    assert out.status[1].startswith("failed check: ") and np.isnan(out.k1[1])


def test_one_design_whose_closed_form_is_not_the_optimum_goes_to_the_nlp(monkeypatch):
    # The one-design path certifies in Python floats: a point off the optimum fails its
    # KKT check and design_pi answers with the NLP, the same design.
    from motorloop.optimize import closed_form_one

    plant = FirstOrderPlant(18.5, 40.0)
    good = design_pi(plant)
    real = closed_form_one.best_one

    def off(lo, mid, hi, q):
        x, log_kappa, log_zeta = real(lo, mid, hi, q)
        return x, log_kappa - 1e-3, log_zeta

    monkeypatch.setattr(closed_form_one, "best_one", off)
    d = design_pi(plant)
    assert good.method == CLOSED_FORM and d.method == NLP
    assert_allclose([d.k1, d.z], [good.k1, good.z], rtol=1e-8)


def test_a_closed_form_design_whose_figures_miss_a_spec_goes_to_the_nlp(monkeypatch):
    # design_pi checks the closed form's answer on its exact figures; a miss there (here
    # forced once) is not returned: the NLP answers, and says so.
    from motorloop.optimize import design

    calls = []
    real = design.violated

    def once(figures, specs, safety, tol):
        calls.append(1)
        return ["pm"] if len(calls) == 1 else real(figures, specs, safety, tol)

    monkeypatch.setattr(design, "violated", once)
    d = design_pi(FirstOrderPlant(2.5, 5.0))
    assert d.method == NLP and len(calls) >= 2


def test_a_solve_that_stops_with_a_multiplier_on_a_slack_spec_is_no_optimum():
    # Hypothesis found it: SQP from the ranked start stopped "Solve_Succeeded" with z at
    # its bound and PM 116.7 deg (slack, yet its multiplier -5.6), below the optimum where
    # PM binds at 83 x 1.28125 = 106.3 deg. KKT complementarity now refuses that point.
    plant, specs = FirstOrderPlant(1.0, 1.0), Specs(pm_deg=83.0, hf_gain_db=0.0, hf_factor=3.0)
    enc = encode_design([plant], specs, "ki", safety=0.28125, z_min_rad_s=0.375)
    sol, cf = solve(enc, ranked_starts(enc)), _closed(enc)
    assert sol is not None and cf.certified[0]
    assert_allclose([sol.log_k1, sol.log_z], [cf.log_kappa[0], cf.log_zeta[0]], atol=1e-9)
    assert sol.binding(enc)[0] == ("pm",)
