"""The upper-arm length estimate (Eq. 14-17) on synthetic arm poses with a known truth."""
import math

import numpy as np
import pytest

from tracking.inertial.body_calibration import BodyCalibrationParams, BodyVerdict, UpperArmLengthEstimator

NOMINAL = np.array([0.1, -0.2, 1.0])


def _poses(n, rng, shoulder_sd=0.02, shoulder_offset=(0.0, 0.0, 0.0), l_true=0.30):
    """n arm poses: a unit humerus axis pointing forward-down within +-60 deg, the shoulder
    at the nominal one plus noise (plus an offset), the elbow l_true along the axis."""
    az = rng.uniform(-1.0, 1.0, n)
    el = rng.uniform(-1.2, 0.2, n)
    x = np.column_stack([np.cos(el) * np.sin(az), np.cos(el) * np.cos(az), np.sin(el)])
    s = NOMINAL + np.asarray(shoulder_offset) + rng.normal(0.0, shoulder_sd / math.sqrt(3), (n, 3))
    return s + l_true * x, x


def _feed(est, rng, windows, **kw):
    verdicts = []
    for _ in range(windows):
        e, x = _poses(100, rng, **kw)
        for ek, xk in zip(e, x):
            est.add(ek, xk)
        verdicts.append(est.close_window(True))
    return verdicts


@pytest.mark.parametrize("tape_error", [0.03, -0.03])
def test_the_length_converges_to_the_truth_from_a_wrong_tape(tape_error):
    rng = np.random.default_rng(1)
    est = UpperArmLengthEstimator(0.30 + tape_error, 0.02, NOMINAL)
    assert est.length_m == pytest.approx(0.30 + tape_error) and not est.converged
    verdicts = _feed(est, rng, 20)
    assert all(v == BodyVerdict.ACCEPTED for v in verdicts)
    # prior weight 1/0.02^2 against 20 windows of 1/0.015^2: 1.4 % of the tape error remains
    assert est.length_m == pytest.approx(0.30, abs=0.0015)
    assert est.sd_m == pytest.approx((1 / 0.02 ** 2 + 20 / 0.015 ** 2) ** -0.5)
    assert est.converged


def test_a_compensating_window_is_refused_and_keeps_the_estimate():
    rng = np.random.default_rng(2)
    est = UpperArmLengthEstimator(0.30, 0.02, NOMINAL)
    _feed(est, rng, 5)
    before = est.length_m
    verdicts = _feed(est, rng, 3, shoulder_offset=(0.0, 0.12, -0.02))  # a trunk lean of 12 cm
    assert verdicts == [BodyVerdict.COMPENSATING] * 3
    assert est.length_m == before and est.st.refused == 3


def test_without_nominal_shoulder_or_heading_the_prior_is_kept():
    rng = np.random.default_rng(3)
    est = UpperArmLengthEstimator(0.31, 0.02, None)
    assert not est.active and _feed(est, rng, 3) == [None] * 3 and est.length_m == pytest.approx(0.31)
    est = UpperArmLengthEstimator(0.31, 0.02, NOMINAL, BodyCalibrationParams(min_samples=200))
    assert _feed(est, rng, 2) == [BodyVerdict.SHORT] * 2 and est.length_m == pytest.approx(0.31)
    assert est.close_window(False) == BodyVerdict.NO_HEADING and not est.converged
    with pytest.raises(ValueError, match="prior_sd_m"):
        UpperArmLengthEstimator(0.3, 0.0, NOMINAL)
