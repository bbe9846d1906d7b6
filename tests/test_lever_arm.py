"""The lever-arm estimate (Eq. 18-21): the basis against Eq. 1-2, recovery of a known p_E."""
import numpy as np
import pytest

from tracking.inertial.joint_acceleration import joint_acceleration, joint_specific_force
from tracking.inertial.lever_arm import LeverArmEstimator, LeverArmParams, joint_acceleration_basis


def _signals(n, rng):
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q, rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), rng.normal(size=(n, 3))


def test_the_basis_gives_eq1_eq2_for_any_lever_arm():
    rng = np.random.default_rng(0)
    q, acc, gyr, gd = _signals(50, rng)
    a0, G = joint_acceleration_basis(q, acc, gyr, gd)
    for p in (np.zeros(3), np.array([0.15, 0.0, -0.04]), rng.normal(size=3)):
        direct = joint_acceleration(q, joint_specific_force(acc, gyr, gd, p))
        assert np.allclose(a0 + G @ p, direct, atol=1e-12)


def test_a_known_lever_arm_is_recovered_from_windows_at_a_drifting_heading():
    rng = np.random.default_rng(1)
    p_true = np.array([0.22, 0.0, -0.01])  # placed 7 cm further and 3 cm less lateral than configured
    prior = np.array([0.15, 0.0, -0.04])
    est = LeverArmEstimator(prior, np.array([0.05, 0.01, 0.03]), prior, LeverArmParams(residual_sd=0.01))
    assert not est.observable
    for k in range(10):
        t = k * 8.0 + np.arange(200) / 25.0
        a0 = rng.normal(0.0, 0.1, (200, 3))
        G = rng.normal(0.0, 0.5, (200, 3, 3))
        delta = 0.3 + 0.01 * t
        a = a0 + G @ p_true
        c, s = np.cos(delta), np.sin(delta)
        p_R = np.column_stack([c * a[:, 0] - s * a[:, 1], s * a[:, 0] + c * a[:, 1], a[:, 2]])
        p_R += rng.normal(0.0, 0.01, p_R.shape)
        assert est.update(t, a0, G, p_R, delta)
    assert np.allclose(est.p_E, p_true, atol=0.002)
    assert est.observable and np.all(est.sd < 0.01)
    assert np.array_equal(est.applied, prior)  # reported, not applied (LeverArmParams.apply)
    s = est.summary()
    assert s["sensor_to_elbow_m"] == pytest.approx(0.22, abs=0.002) and s["sensor_lateral_m"] == pytest.approx(0.01, abs=0.002)


def test_a_window_that_disagrees_is_refused():
    rng = np.random.default_rng(2)
    prior = np.array([0.15, 0.0, -0.04])
    est = LeverArmEstimator(prior, np.array([0.05, 0.01, 0.03]), prior)
    t = np.arange(100) / 25.0
    assert not est.update(t, np.zeros((100, 3)), rng.normal(size=(100, 3, 3)), rng.normal(0, 1.0, (100, 3)), 0.0 * t)
    assert est.refused == 1 and np.array_equal(est.p_E, prior)
