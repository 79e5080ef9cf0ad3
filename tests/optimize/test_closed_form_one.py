"""The one-design closed form in Python floats against the vectorised one and the NLP."""

import math
import sys
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from motorloop.controller import PIController
from motorloop.model import FirstOrderPlant
from motorloop.optimize import closed_form_one
from motorloop.optimize.closed_form import _params, closed_form_optimum
from motorloop.optimize.closed_form_curves import log_gain
from motorloop.optimize.closed_form_one import CLOSED_FORM, one_problem, unit_grid
from motorloop.optimize.closed_form_one import closed_form_one as solve_one
from motorloop.optimize.design import design_pi, encode_design
from motorloop.optimize.loop_margins import LoopFigures, loop_figures
from motorloop.optimize.scalar_figures import (
    phase_crossover_rad_s,
    pi_loop_figures,
    stationary_phase_rad_s,
)
from motorloop.optimize.solve import solve
from motorloop.optimize.warmstart import closed_form_start, grid_starts, ranked_starts
from motorloop.specs import SPEC_NAMES, Specs

sys.path.insert(0, str(Path(__file__).parent))
from design_strategies import plants, spec_sets  # noqa: E402

# Delays from 1 us: below that (pi/tau past 1e170 rad/s) the array path's margins leave
# the floats' range and refuse what the float path certifies; no motor loop has one.
specs_st, plant_st = spec_sets(min_delay_s=1e-6), plants(min_delay_s=1e-6)


def _vectorised(enc):
    """The array path's answer for the design: two columns, so no one-design shortcut."""
    p = np.repeat(enc.p[:, None], 2, axis=1)
    return closed_form_optimum(p, np.repeat(enc.lbx[1:], 2), margins=False)


def _nlp(enc):
    return solve(enc, ranked_starts(enc)) or solve(
        enc, [*closed_form_start(enc), *grid_starts(enc, count=4)]
    )


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    plant=plant_st,
    specs=specs_st,
    safety=st.one_of(st.just(0.0), st.floats(0.0, 0.3)),
    z_min_ratio=st.one_of(st.none(), st.floats(0.01, 3.0)),
)
def test_the_float_closed_form_equals_the_vectorised_one_and_the_nlp(
    plant, specs, safety, z_min_ratio
):
    z_min = None if z_min_ratio is None else z_min_ratio * plant.a
    enc = encode_design([plant], specs, "ki", safety=safety, z_min_rad_s=z_min)
    point = solve_one(one_problem(plant, specs, safety=safety, z_min_rad_s=z_min))
    cf = _vectorised(enc)
    event(f"certified={point is not None}, semantics={specs.semantics.value}")
    assert (point is not None) == bool(cf.certified[0])
    if point is None:
        return
    assert_allclose([point.log_kappa, point.log_zeta], [cf.log_kappa[0], cf.log_zeta[0]], atol=1e-9)
    assert point.binding == tuple(n for j, n in enumerate(SPEC_NAMES) if cf.active[j, 0])
    # design_pi takes the point where the loop's own figures meet every spec and GM does
    # not bind (the closed form has no GM bound); then the NLP finds the same optimum.
    d = design_pi(plant, specs, safety=safety, z_min_rad_s=z_min)
    event(f"design_pi: {d.method}")
    if d.method != CLOSED_FORM:
        return
    assert_allclose(math.log(d.k1 / enc.k1_scale), point.log_kappa, atol=1e-12)
    sol = _nlp(enc)
    assert sol is not None
    assert_allclose([point.log_kappa, point.log_zeta], [sol.log_k1, sol.log_z], atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(
    k0=st.floats(0.1, 100.0),
    a=st.floats(0.5, 200.0),
    k1=st.floats(0.01, 1000.0),
    z=st.floats(0.05, 2000.0),
    dead=st.one_of(st.just(0.0), st.floats(1e-5, 0.05)),
    semantics=st.sampled_from(["lab", "robust"]),
)
def test_the_float_figures_are_the_vectorised_engines(k0, a, k1, z, dead, semantics):
    plant, pi, specs = FirstOrderPlant(k0, a, dead), PIController(k1, z), Specs(semantics=semantics)
    ours, engine = pi_loop_figures(plant, pi, specs), loop_figures(plant, pi, specs)
    for name in LoopFigures.__dataclass_fields__:
        assert_allclose(getattr(ours, name), getattr(engine, name), rtol=1e-9, atol=1e-12)


def test_the_phase_crossover_is_where_the_phase_is_minus_pi():
    # Definition: arg L(j w180) = -pi with the loop's delay, and no earlier crossing
    # (a fine scan below it stays above -pi). This loop's phase falls, rises and falls
    # (its zero a decade above the pole).
    from motorloop.derivation import compiled

    k0, a, k1, z, tau = 1.0, 1.0, 0.2, 10.0, 0.01
    assert len(stationary_phase_rad_s(a, z, tau)) == 2
    w180 = phase_crossover_rad_s(k0, a, k1, z, tau)
    phase = compiled.loop_phase(k0, a, k1, z, w180, tau, m=compiled.NUMPY)
    assert_allclose(phase, -math.pi, rtol=1e-13)
    below = np.geomspace(1e-6, 1.0, 20001)[:-1] * w180
    assert np.all(compiled.loop_phase(k0, a, k1, z, below, tau, m=compiled.NUMPY) > -math.pi)


@settings(max_examples=100, deadline=None)
@given(a=st.floats(0.1, 100.0), z=st.floats(0.01, 1000.0), tau=st.floats(1e-4, 1.0))
def test_the_stationary_points_zero_the_derivations_phase_slope(a, z, tau):
    from motorloop.derivation import compiled

    for w in stationary_phase_rad_s(a, z, tau):
        slope = compiled.loop_phase_slope(1.0, a, 1.0, z, w, tau, m=compiled.NUMPY)
        scale = tau + 1 / z + 1 / a  # the slope's terms, each at most this large
        assert abs(slope) <= 1e-9 * scale


def test_the_unrolled_grid_is_log_gain_to_the_bit():
    rng = np.random.default_rng(3)
    for _ in range(60):
        plant = FirstOrderPlant(10 ** rng.uniform(-1, 2), 10 ** rng.uniform(0, 2), 0.0)
        specs = Specs(
            pm_deg=rng.uniform(30, 88),
            hf_gain_db=rng.uniform(-25, 10),
            delay_s=rng.uniform(0, 0.05),
            semantics=str(rng.choice(["lab", "robust"])),
        )
        q = one_problem(plant, specs, safety=0.0, z_min_rad_s=None)
        xs = [closed_form_one._x_top(q) * u for u in unit_grid()]
        want = [log_gain(x, q)[0] for x in xs]
        assert closed_form_one._grid_gains(xs, q) == [
            -math.inf if math.isnan(v) else v for v in want
        ]


def test_the_float_problem_and_grid_are_the_encoded_ones():
    plant, specs = FirstOrderPlant(18.5, 40.0, 0.0015), Specs(semantics="robust")
    enc = encode_design([plant], specs, "ki", safety=0.05, z_min_rad_s=3.0)
    arrays = _params(enc.p[:, None], np.exp(enc.lbx[1:]))
    floats = one_problem(plant, specs, safety=0.05, z_min_rad_s=3.0)
    assert floats == {key: float(val[0]) for key, val in arrays.items()}
    assert_array_equal(unit_grid(), np.geomspace(1e-4, 1.0, 41))


def test_design_pi_gives_the_vectorised_closed_forms_design():
    # The lab's motor with the design question's implementation delay: PM and delay bind.
    plant, specs = FirstOrderPlant(18.5, 40.0, 0.0015), Specs()
    d = design_pi(plant, specs, safety=0.01)
    enc = encode_design([plant], specs, "ki", safety=0.01)
    cf = _vectorised(enc)
    assert d.method == CLOSED_FORM and d.binding == ("pm", "delay")
    assert_allclose(math.log(d.k1 / enc.k1_scale), cf.log_kappa[0], rtol=1e-13)
    assert_allclose(math.log(d.z / enc.z_scale), cf.log_zeta[0], rtol=1e-13)
    for name in d.binding:
        row = SPEC_NAMES.index(name)
        assert_allclose(d.multipliers[name], abs(cf.multipliers[row, 0]), rtol=1e-9)
    engine = loop_figures(plant, d.controller, specs)
    for name in LoopFigures.__dataclass_fields__:
        assert_allclose(getattr(d.figures, name), getattr(engine, name), rtol=1e-12)
