import numpy as np
import pytest
from numpy.testing import assert_allclose

from motorloop.controller import PIController
from motorloop.errors import ParameterError
from motorloop.model import FirstOrderPlant
from motorloop.verify.options import SimulationOptions
from motorloop.verify.studies import delay_study, root_locus, sweep

PLANT = FirstOrderPlant(18.52, 40.0)
DESIGN = PIController(3.0, 20.0)
OPTIONS = SimulationOptions(duration_s=1.0)
DELAYED = SimulationOptions(duration_s=1.0, delay_s=0.01)


def test_gain_sweep_peak_time_falls_as_the_crossover_rises():
    # Guide question 4.5: underdamped designs (zero above the pole, 10 ms delay).
    study = sweep(PLANT, PIController(1.0, 80.0), [1.0, 2.0, 4.0, 8.0], options=DELAYED)
    assert np.all(np.diff(study.crossover_rad_s) > 0)
    assert np.all(np.diff(study.metrics.peak_time_s) < 0)
    assert np.all(np.diff(study.metrics.u_peak) > 0)
    assert study.output.shape == (4, DELAYED.samples)
    # The link of question 4.5: t_p w_c varies far less than t_p itself over the sweep.
    product = study.peak_time_crossover_product
    spread = np.ptp(np.log(product)), np.ptp(np.log(study.metrics.peak_time_s))
    assert spread[0] < 0.5 * spread[1]
    assert np.all(study.overshoot_estimate_percent >= 0)


def test_zero_sweep_overshoot_grows_as_the_phase_margin_falls():
    study = sweep(
        PLANT, PIController(3.0, 20.0), [20.0, 40.0, 80.0, 160.0], parameter="z", options=DELAYED
    )
    # The textbook link (lower PM, more overshoot) is a trend, not a law, for a PI whose
    # zero moves: rank correlation must be negative and the extremes ordered.
    pm, overshoot = study.phase_margin_deg, study.metrics.overshoot_percent
    ranks = np.corrcoef(np.argsort(np.argsort(pm)), np.argsort(np.argsort(overshoot)))[0, 1]
    assert ranks < 0 and overshoot[np.argmin(pm)] > overshoot[np.argmax(pm)]


def test_root_locus_poles_solve_the_characteristic_equation():
    k1 = np.array([0.5, 2.0, 8.0])
    locus = root_locus(PLANT, DESIGN, k1)
    k0, a, z = PLANT.k0, PLANT.a, DESIGN.z
    for gain, poles in zip(k1, locus.poles, strict=True):
        # z s^2 + (z a + k0 a k1) s + k0 a k1 z = 0 (from 1 + K G = 0, by hand)
        residual = z * poles**2 + (z * a + k0 * a * gain) * poles + k0 * a * gain * z
        assert_allclose(residual, 0.0, atol=1e-6 * k0 * a * gain * z)
    zs = root_locus(PLANT, DESIGN, [10.0, 40.0], parameter="z")
    assert zs.poles.shape == (2, 2) and np.all(zs.open_loop_zeros == [-10.0, -40.0])


def test_delay_study_is_stable_up_to_the_margin():
    study = delay_study(PLANT, DESIGN, options=OPTIONS)
    assert study.delays_s[0] == 0.0 and study.delays_s[-1] <= study.delay_margin_s
    assert np.all(study.stable)
    beyond = delay_study(
        PLANT,
        DESIGN,
        delays_s=[1.2 * study.delay_margin_s],
        options=SimulationOptions(duration_s=2.0),
    )
    assert not beyond.stable[0]


def test_sweep_refuses_a_parameter_it_cannot_vary():
    with pytest.raises(ParameterError, match="'k1' or 'z'"):
        sweep(PLANT, PIController(3.0, 20.0), [1.0, 2.0], parameter="kd")
