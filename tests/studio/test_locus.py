"""The designer's root locus (:mod:`motorloop.studio.locus`) against independent roots."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from motorloop.controller import PIController
from motorloop.loop import Loop
from motorloop.model import FirstOrderPlant
from motorloop.pid import PIDController
from motorloop.studio.locus import loop_locus
from motorloop.verify.loop_engine import rational_loop
from motorloop.verify.quasi_roots import loop_roots
from motorloop.verify.rational import RationalLoop

PLANT = FirstOrderPlant(18.52, 40.0, 0.0015)


@pytest.mark.parametrize("k1", [0.1, 3.0, 10.0, 30.0, 100.0])
@pytest.mark.parametrize(("delay_s", "reach"), [(0.0015, 2000.0), (0.05, 300.0)])
def test_the_pi_s_roots_with_a_delay_are_the_report_s_quasi_polynomial_roots(k1, delay_s, reach):
    # The Loop's N and D give roots of the PI's own q(s) = z s (s + a) + k1 k0 a (s + z)
    # e^(-s tau), written here from its coefficients; the report's locus reads the same
    # search from those coefficients, and finds the same roots.
    from motorloop.reports.delay_locus import quasi_roots

    plant, z = FirstOrderPlant(18.52, 40.0, delay_s), 43.0
    loop = RationalLoop.from_pi(PIController(1.0, z), plant)
    got = loop_roots(loop, k1, reach)
    assert got.size >= 2
    k0a = plant.k0 * plant.a
    q = z * got * (got + plant.a) + k1 * k0a * (got + z) * np.exp(-got * delay_s)
    size = np.abs(z * got * (got + plant.a)) + np.abs(k1 * k0a * (got + z) * np.exp(-got * delay_s))
    assert np.all(np.abs(q) <= 1e-9 * size)
    want = quasi_roots(k1, plant.k0, plant.a, z, delay_s, reach)
    key = lambda r: (round(r.real, 6), r.imag)  # noqa: E731 (conjugates in one order)
    assert_allclose(sorted(got, key=key), sorted(want, key=key), rtol=1e-9)


def test_without_a_delay_the_locus_is_the_pi_s_closed_form():
    from motorloop.verify.studies import root_locus

    pi = PIController(3.0, 43.0)
    locus = loop_locus(RationalLoop.from_pi(pi, FirstOrderPlant(18.52, 40.0)), pi.k1)
    closed = root_locus(FirstOrderPlant(18.52, 40.0), pi, locus.values)
    assert_allclose(np.sort_complex(locus.poles), np.sort_complex(closed.poles), rtol=1e-9)


def test_the_pid_s_design_roots_solve_its_characteristic_equation_and_say_its_stability():
    from motorloop.verify.stability import rhp_pole_count

    for kd in (0.0, 0.003, 0.01):  # stable, stable, two roots in the right half plane
        pid = PIDController(kp=0.08, ki=3.0, kd=kd, tf=0.002)
        loop = rational_loop(Loop(PLANT, pid))
        locus = loop_locus(loop, pid.ki)
        s = locus.design_poles
        d, n = np.polyval(loop.den, s), np.polyval(loop.num, s) * np.exp(-s * loop.delay_s)
        assert np.all(np.abs(d + n) <= 1e-8 * (np.abs(d) + np.abs(n)))  # 1 + L(s) = 0
        # The box holds the rightmost roots: its count of RHP roots is the engine's.
        assert np.sum(s.real > 0) == rhp_pole_count(loop)
        # The locus is in k1 = ki, the ratios held: at k1 = ki it passes the design's roots.
        assert_allclose(locus.values[0] * 100, 10 ** round(np.log10(pid.ki)), rtol=1e-12)
        shape = np.sort_complex(loop_roots(loop, 1.0, locus.reach_rad_s))
        assert_allclose(np.sort_complex(s), shape, rtol=1e-12)
        poles = set(np.round(locus.open_loop_poles.real, 6))
        assert poles >= ({0.0, -40.0, -500.0} if kd else {0.0, -40.0})  # s, -a, -1/tf


def test_an_unstable_gain_has_its_roots_in_the_right_half_plane():
    from motorloop.verify.margin_engine import margins

    pi = PIController(3.0, 43.0)
    loop = RationalLoop.from_pi(pi, PLANT)
    gm = 10 ** (margins(loop).gain_margin_db / 20)  # the gain that puts a root on the axis
    for factor, unstable in ((0.9, False), (1.1, True)):
        roots = loop_roots(loop, factor * gm, 4 * margins(loop).phase_crossover_rad_s)
        assert bool(np.any(roots.real > 0)) is unstable
