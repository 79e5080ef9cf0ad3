"""The checked covariance: refusals say why, and an accepted fit costs no explanation."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from motorloop.errors import IdentificationError
from motorloop.identify.covariance import FitContext, checked_covariance

NAMES = ("k0", "a")
VALUES = {"k0": 2.0, "a": 100.0}


def _never() -> float:
    raise AssertionError("the sample interval is read only to explain a refusal")


def test_an_accepted_fit_is_sigma2_times_the_inverse_and_reads_no_interval():
    normal = np.array([[4.0, 1.0], [1.0, 3.0]])
    ctx = FitContext("log.csv", 100.0, 5.0, _never)
    # definition: sigma^2 (J^T J)^-1
    assert_allclose(
        checked_covariance(normal, 0.5, NAMES, VALUES, ctx), 0.5 * np.linalg.inv(normal), rtol=1e-12
    )


def test_a_time_constant_below_the_sample_interval_is_named_in_the_refusal():
    singular = np.array([[1.0, 1.0], [1.0, 1.0 + 1e-14]])
    ctx = FitContext("log.csv", 100.0, 5.0, lambda: 0.1)  # 1/a = 10 ms, samples 100 ms apart
    with pytest.raises(IdentificationError, match=r"shorter than the sample interval 0\.1 s"):
        checked_covariance(singular, 0.5, NAMES, VALUES, ctx)


def test_a_record_shorter_than_a_time_constant_is_refused_without_the_interval():
    singular = np.array([[1.0, 1.0], [1.0, 1.0 + 1e-14]])
    ctx = FitContext("log.csv", 100.0, 0.005, _never)
    with pytest.raises(IdentificationError, match="shorter than one time constant"):
        checked_covariance(singular, 0.5, NAMES, VALUES, ctx)
