import math

import casadi as ca
import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from motorloop import DerivationError
from motorloop.derivation import bridge, compiled
from motorloop.derivation import symbols as sy
from motorloop.derivation.codegen import TARGET, generated_source


def test_generated_module_is_fresh():
    # The committed cache must be exactly what the derivation prints now.
    assert TARGET.read_text() == generated_source(), "run `make generate`"


def test_stray_free_symbol_is_rejected_with_its_name():
    q = sp.Symbol("q")
    with pytest.raises(DerivationError, match="free symbol.*q"):
        bridge.compile_expr(sy.k0 * q, [sy.k0], "bad")


def test_numpy_and_casadi_targets_agree():
    x = ca.SX.sym("x", 4)
    graph = compiled.loop_crossover(x[0], x[1], x[2], x[3], m=compiled.CASADI)
    fn = ca.Function("wc", [x], [graph])
    point = [2.5, 5.0, 3.0, 2.0]
    expected = compiled.loop_crossover(*point, m=compiled.NUMPY)
    assert_allclose(float(fn(point)), expected, rtol=1e-13)


def _control_loop(k0, a, k1, z):
    import control

    return control.tf([k1 / z, k1], [1, 0]) * control.tf([k0 * a], [1, a])


@settings(max_examples=60, deadline=None)
@given(
    k0=st.floats(1e-2, 1e2),
    a=st.floats(0.1, 1e2),
    k1=st.floats(1e-2, 1e2),
    z=st.floats(0.1, 1e2),
)
def test_compiled_loop_matches_python_control(k0, a, k1, z):
    loop = _control_loop(k0, a, k1, z)
    ns = compiled.NUMPY
    wc = compiled.loop_crossover(k0, a, k1, z, m=ns)
    # Definition: |L(j wc)| = 1, evaluated by python-control.
    assert_allclose(abs(loop(1j * wc)), 1.0, rtol=1e-7)
    for w in (0.1 * wc, wc, 10 * wc):
        resp = loop(1j * w)
        assert_allclose(compiled.loop_magnitude(k0, a, k1, z, w, m=ns), abs(resp), rtol=1e-9)
        assert_allclose(compiled.loop_phase(k0, a, k1, z, w, 0.0, m=ns), np.angle(resp), atol=1e-9)
    pm = compiled.loop_phase_margin(k0, a, k1, z, 0.0, m=ns)
    assert_allclose(pm, math.pi + np.angle(loop(1j * wc)), atol=1e-7)


def test_delay_margin_is_pm_over_crossover_and_destabilises():
    ns = compiled.NUMPY
    k0, a, k1, z = 2.5, 5.0, 30.0, 4.0
    dm = compiled.loop_delay_margin(k0, a, k1, z, 0.0, m=ns)
    wc = compiled.loop_crossover(k0, a, k1, z, m=ns)
    # With the delay margin in the loop, L(j wc) = -1: a closed-loop pole at j wc.
    loop = _control_loop(k0, a, k1, z)
    assert_allclose(loop(1j * wc) * np.exp(-1j * wc * dm), -1.0, atol=1e-9)


def test_crossover_keeps_its_digits_when_z_dwarfs_the_gain():
    # k0 k1 = 1e-8 against z = 1: the textbook form cancels to zero here.
    wc = compiled.loop_crossover(1e-4, 6.0, 1e-4, 1.0, m=compiled.NUMPY)
    assert_allclose(
        compiled.loop_magnitude(1e-4, 6.0, 1e-4, 1.0, wc, m=compiled.NUMPY), 1.0, rtol=1e-12
    )


def test_a_given_symbol_is_computed_by_its_entry_first():
    # The margins are the phase at the crossover: their functions call loop_crossover.
    from motorloop.derivation.catalog import CatalogEntry

    crossover = CatalogEntry("wc_of", sy.k0 * sy.k1, ("k0", "k1"), "")
    margin = CatalogEntry("pm_of", sy.w + sy.tau, ("k0", "k1", "tau"), "", (("w", "wc_of"),))
    namespace: dict = {}
    exec(bridge.render_module([crossover, margin], "0"), namespace)
    assert namespace["pm_of"](2.0, 3.0, 0.5, m=compiled.NUMPY) == 6.5


def test_a_given_symbol_from_no_entry_is_refused_with_its_name():
    from motorloop.derivation.catalog import CatalogEntry

    margin = CatalogEntry("pm_of", sy.w + sy.tau, ("tau",), "", (("w", "missing"),))
    with pytest.raises(DerivationError, match="'pm_of' takes a symbol from 'missing'"):
        bridge.render_module([margin], "0")
    crossover = CatalogEntry("wc_of", sy.k0 * sy.k1, ("k0", "k1"), "")
    short = CatalogEntry("pm_of", sy.w + sy.tau, ("k0", "tau"), "", (("w", "wc_of"),))
    with pytest.raises(DerivationError, match="arguments outside"):
        bridge.render_module([crossover, short], "0")
