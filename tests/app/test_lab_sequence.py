"""Question 4.6's facts: the simulated delay threshold against the predicted one."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from motorloop.app.lab_sequence import _observed_threshold
from motorloop.controller import PIController
from motorloop.model import FirstOrderPlant
from motorloop.verify.margin_engine import margins
from motorloop.verify.rational import RationalLoop


def _threshold(plant, pi):
    predicted = margins(RationalLoop.from_pi(pi, plant)).delay_margin_s
    observed, grid = _observed_threshold(plant, pi, predicted)
    return predicted, observed, grid


def test_the_demo_loops_simulated_threshold_is_its_delay_margin():
    """The demo's delay-free design: 8.74 ms predicted; a 1 s (or 1 ms-step) run read 6 % less."""
    plant = FirstOrderPlant(16.59, 41.6, 0.0015)
    predicted, observed, grid = _threshold(plant, PIController(12.58, 67.16))
    assert math.isclose(grid, 0.01 * predicted, rel_tol=1e-9)
    # What is left: the hold's half step (0.01/wc of delay) and the 1 % grid.
    assert -0.025 <= (observed - predicted) / predicted <= 0.01


@settings(max_examples=4, deadline=None)
@given(
    wc_over_a=st.floats(0.5, 4.0),
    # No dead time, or one the margin engine resolves (it refuses below 1e-300 s, and a
    # subnormal theta a / a is one).
    theta_a=st.one_of(st.just(0.0), st.floats(1e-6, 0.2)),
)
def test_the_threshold_follows_the_margin_for_slow_and_fast_loops(wc_over_a, theta_a):
    """Scaled in time (a from 1 to 100 rad/s), the threshold stays within 2.5 % below."""
    for a in (1.0, 100.0):
        plant = FirstOrderPlant(20.0, a, theta_a / a)
        pi = PIController(wc_over_a * a / 20.0, a)
        predicted, observed, _ = _threshold(plant, pi)
        if not predicted > 0:
            continue
        assert -0.025 <= (observed - predicted) / predicted <= 0.01
