"""The vectorised closed form's answer for a design does not depend on its batch.

The search evaluates its grid in blocks of designs, the root finds only over the designs
an equation can decide, and the candidates only where a root was found: each is a way of
evaluating the same element-wise arithmetic, so a design's answer must be the same to
the bit whatever designs share its batch, in whatever order, and whatever the block size.
"""

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from motorloop.model import FirstOrderPlant
from motorloop.optimize import closed_form
from motorloop.optimize.batch import _columns
from motorloop.optimize.closed_form import _candidate_gains, _params, closed_form_optimum
from motorloop.optimize.closed_form_curves import _log_at_least, log_gain, phase_bounds, phase_zero
from motorloop.optimize.design import encode_design
from motorloop.specs import Specs

OPTIONS = {"safety": 0.01, "z_min_rad_s": None, "target_crossover_rad_s": None}


def _problem(
    n: int, specs: Specs, seed: int, delay_free: float = 0.5
) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    dead = np.where(rng.random(n) < delay_free, 0.0, 10 ** rng.uniform(-4, -2, n))
    plants = [
        FirstOrderPlant(float(k0), float(a), float(d))
        for k0, a, d in zip(
            10 ** rng.uniform(-1, 2, n), 10 ** rng.uniform(0, 2.5, n), dead, strict=True
        )
    ]
    enc = encode_design(plants[:1], specs, "ki", **OPTIONS)
    cols = _columns(enc, plants, specs, OPTIONS)
    return cols["p"], cols["lbx"][1]


def _answer(p: np.ndarray, log_zeta_min: np.ndarray) -> tuple[np.ndarray, ...]:
    cf = closed_form_optimum(p, log_zeta_min)
    return cf.log_kappa, cf.log_zeta, cf.certified, cf.active, cf.multipliers


@pytest.mark.parametrize("semantics", ["lab", "robust"])
def test_a_design_gets_the_same_bits_in_any_batch(semantics, monkeypatch):
    p, zmin = _problem(700, Specs(semantics=semantics), seed=len(semantics))
    whole = _answer(p, zmin)
    assert whole[2].sum() > 100  # the closed form answers most of them
    order = np.random.default_rng(1).permutation(p.shape[1])[:300]
    for ours, theirs in zip(_answer(p[:, order], zmin[order]), whole, strict=True):
        assert_array_equal(ours, theirs[..., order])
    for block in (1, 7, 10**6):
        monkeypatch.setattr(closed_form, "_GRID_BLOCK", block)
        for ours, theirs in zip(_answer(p, zmin), whole, strict=True):
            assert_array_equal(ours, theirs)


def test_the_shared_arctan_gives_the_phase_bounds_bit_for_bit():
    p, zmin = _problem(200, Specs(semantics="robust"), seed=3)  # 8 200 points: shared
    q = {key: val[:, None] for key, val in _params(p, np.exp(zmin)).items()}
    x = np.geomspace(1e-4, 3.0, 41)[None, :] * np.ones((200, 1))
    with np.errstate(all="ignore"):
        pm, delay = phase_bounds(x, q)
        assert_array_equal(pm, phase_zero(x, q["phi"], q["t_pm"]))
        assert_array_equal(delay, phase_zero(x, 0.0, q["t_stab"]))


def test_a_large_grids_phase_bound_is_the_formula_everywhere_to_the_bit():
    # phase_zero skips the formula where theta leaves (0, pi/2) on large arrays; where it
    # keeps it, the numbers are those of evaluating it over the whole array.
    from motorloop.derivation import compiled

    p, zmin = _problem(200, Specs(), seed=6)
    q = {key: val[:, None] for key, val in _params(p, np.exp(zmin)).items()}
    x = np.geomspace(1e-4, 30.0, 41)[None, :] * np.ones((200, 1))
    x[0, 3] = np.nan  # a NaN crossover stays NaN
    with np.errstate(all="ignore"):
        theta = q["phi"] - np.pi / 2 + np.arctan(x) + x * q["t_pm"]
        full = compiled.pi_cf_zero_at_phase(x, q["phi"], q["t_pm"], m=compiled.NUMPY)
        want = np.where(theta <= 0.0, np.inf, np.where(theta >= np.pi / 2, 0.0, full))
        got = phase_zero(x, q["phi"], q["t_pm"])
    assert 0 < np.count_nonzero((theta > 0) & (theta < np.pi / 2)) < x.size  # both kinds
    assert_array_equal(got, want)


def test_the_candidates_are_evaluated_as_over_the_whole_array():
    p, zmin = _problem(40, Specs(), seed=4)
    q = _params(p, np.exp(zmin))
    rng = np.random.default_rng(5)
    xs = 10 ** rng.uniform(-3, 0.5, (9, 40))
    xs[rng.random(xs.shape) < 0.6] = np.nan
    xs[0] = 0.3
    with np.errstate(all="ignore"):
        values, tops = _candidate_gains(xs, q)
        full, full_tops = log_gain(xs, q)
    finite = np.isfinite(xs)
    assert_array_equal(values, np.where(finite, full, -np.inf))
    assert_array_equal(tops[finite], full_tops[finite])


def test_the_log_comparison_is_decided_as_the_logs_decide_it():
    rng = np.random.default_rng(6)
    floor = np.concatenate([10 ** rng.uniform(-300, 300, 4000), [1e-300, 1.0, np.nan, np.inf]])
    floor = np.tile(floor, 9)
    rel = np.repeat([0.0, -1e-16, 1e-16, -5e-13, -1e-12, -2e-12, -1e-9, -1e-6, 3.0], 4004)
    top = floor * (1.0 + rel)
    top[::97] = np.nextafter(floor[::97], 0.0)
    top[::89] = 0.0
    top[::83] = np.nan
    top[::79] = 1e-310
    with np.errstate(all="ignore"):
        want = np.log(top) >= np.log(floor) - 1e-12
    assert_array_equal(_log_at_least(top, floor), want)


def test_designs_that_share_the_pm_and_hf_bounds_get_them_to_the_bit(monkeypatch):
    # delay-free plants, one spec set: most grids end at the HF barrier and coincide
    p, zmin = _problem(900, Specs(), seed=8, delay_free=1.0)
    taken, share = [], closed_form._shared_groups

    def spy(*args):
        taken.append(share(*args))
        return taken[-1]

    monkeypatch.setattr(closed_form, "_shared_groups", spy)
    blocks, curves = [], closed_form._shared_curves

    def block_spy(*args):
        blocks.append(curves(*args) is not None)
        return curves(*args)

    monkeypatch.setattr(closed_form, "_shared_curves", block_spy)
    shared = _answer(p, zmin)
    assert blocks and all(blocks)  # every block of the grid took the shared bounds
    assert taken[0] is not None and taken[0][1].size < 450  # groups formed
    monkeypatch.setattr(closed_form, "_shared_groups", lambda x_top, q: None)
    for ours, theirs in zip(shared, _answer(p, zmin), strict=True):
        assert_array_equal(ours, theirs)
