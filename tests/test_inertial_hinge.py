"""The heading reference from the robot at rest (``tracking.inertial.hinge``): the elbow
hinge relates the robot's forearm axis to the IMU's upper arm (Eq. H1-H4), analytic cases."""
import math

import numpy as np
import pytest

from tracking.geometry.rotations import quat_from_matrix, quat_from_yaw, quat_mul, rot_x, rot_z
from tracking.inertial.hinge import HingeParams, HingeReference, hinge_axis_in_I, hinge_heading, hinge_residual


def arm(delta: float, yaw_arm: float, flexion: float, carrying: float = 0.0, abduction: float = 0.2):
    """A right arm on a table-top robot: the upper arm hangs forward-down (x_A), the hinge
    axis z_A nearly horizontal, the forearm at ``flexion`` from x_A, ``carrying`` (rad) out of
    the hinge's plane. Returns (forearm x_C in R, q_IS of a sensor whose axes are the
    segment's, seen in frame I = Rz(-delta) R)."""
    R_RA = rot_z(yaw_arm) @ rot_x(abduction) @ np.column_stack([[0.0, 0.3, -0.95], [0.0, 0.95, 0.3], [1.0, 0.0, 0.0]])
    u, _, vt = np.linalg.svd(R_RA)
    R_RA = u @ vt  # orthonormal
    x_C = R_RA @ np.array([math.cos(flexion) * math.cos(carrying), math.sin(flexion) * math.cos(carrying),
                           math.sin(carrying)])
    q_IS = quat_mul(quat_from_yaw(-delta), quat_from_matrix(R_RA))
    return x_C, q_IS


@pytest.mark.parametrize("delta", [-2.5, -0.7, 0.0, 0.4, 3.0])
@pytest.mark.parametrize("flexion", [0.9, 1.27, 1.6])  # the forearm on the table: about 1.27
def test_the_hinge_gives_the_heading_offset_of_an_ideal_elbow(delta, flexion):
    x_C, q = arm(delta, 0.3, flexion)
    z_I = hinge_axis_in_I(q)
    assert hinge_residual(x_C, z_I, delta) == pytest.approx(0.0, abs=1e-12)  # Eq. H1 with k = 0
    est, g = hinge_heading(0.2 * x_C, z_I, 0.0, delta + 0.4)  # the solution nearer the prediction
    assert est == pytest.approx(delta + 2 * math.pi * round((est - delta) / (2 * math.pi)), abs=1e-9)
    assert 0.5 < g <= 1.0  # forearm and hinge axis nearly horizontal: well observable


def test_a_carrying_angle_is_learned_as_k_and_then_gives_the_heading():
    carrying = math.radians(8.0)
    x_C, q = arm(0.9, -0.2, 1.2, carrying)
    z_I = hinge_axis_in_I(q)
    assert hinge_residual(x_C, z_I, 0.9) == pytest.approx(math.sin(carrying), abs=1e-12)
    wrong, g = hinge_heading(x_C, z_I, 0.0, 0.9)
    assert abs(wrong - 0.9) > math.radians(4.0)  # k = 0 is wrong by about carrying / g
    ref = HingeReference(HingeParams(learn_min_s=5.0))
    for _ in range(250):  # 10 s of trusted states at 25 Hz
        ref.learn(0.04, x_C, z_I, 0.9, math.radians(1.5))
    assert ref.ready and ref.k == pytest.approx(math.sin(carrying), abs=1e-9)
    assert hinge_heading(x_C, z_I, ref.k, 0.9)[0] == pytest.approx(0.9, abs=1e-9)


def test_a_vertical_hinge_axis_says_nothing_about_the_heading():
    # upper arm horizontal to the side, forearm forward on the table: the hinge axis is vertical
    R_RA = np.column_stack([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    q = quat_mul(quat_from_yaw(-0.5), quat_from_matrix(R_RA))
    _, g = hinge_heading(np.array([0.0, 1.0, 0.0]), hinge_axis_in_I(q), 0.0, 0.5)
    assert g < 1e-9
    ref = HingeReference()
    ref.learn(1.0, np.array([0.0, 1.0, 0.0]), hinge_axis_in_I(q), 0.5, math.radians(1.5))
    assert ref.learned_s == 0.0  # not learned from an unobservable pose


def test_at_rest_the_filter_tracks_the_offset_and_mixes_the_prediction_with_the_hinge():
    rng = np.random.default_rng(1)
    p = HingeParams()
    ref = HingeReference(p)
    x_C, q = arm(0.3, 0.1, 1.3)
    for _ in range(3000):  # two minutes of learning at the true offset
        ref.learn(0.04, x_C, hinge_axis_in_I(q), 0.3, math.radians(1.5))
    prior_err = math.radians(3.0)
    ref.start(0.3 + prior_err, math.radians(1.0))
    # the offset drifts at 0.05 deg/s for 60 s (the arm turns slowly, VQF's frame stays)
    true = 0.3
    for k in range(1500):
        true += math.radians(0.05) * 0.04
        x_C, q = arm(true, 0.1 + 0.002 * k / 1500, 1.3 + 0.01 * math.sin(k / 50))
        noisy = x_C + rng.normal(0, math.radians(3.0), 3)
        ref.update(0.04, noisy, hinge_axis_in_I(q), math.radians(0.03))
    err = math.degrees(ref.delta - true)
    w_prior = ref.beta_sigma() ** 2 / (ref.beta_sigma() ** 2 + math.radians(1.0) ** 2)
    # the 3-deg drift is followed; of the start's 3-deg error at most the share the prior was
    # trusted with remains (less, as the random walk lets delta's prior age)
    assert -0.3 < err < 3.0 * w_prior + 0.3, (err, w_prior)
    assert math.degrees(ref.sigma) < 1.0
    with pytest.raises(ValueError, match="HingeParams.noise_deg"):
        HingeParams(noise_deg=-1.0)


def test_k_is_learned_with_the_weight_of_the_heading_s_uncertainty():
    # 10 s at an offset 10 deg off while it is claimed 4 deg uncertain (early after
    # convergence), then 10 s at the true offset, claimed 1.5 deg: the inverse-variance mean
    x_C, q = arm(0.3, 0.1, 1.3)
    z_I = hinge_axis_in_I(q)
    p = HingeParams(learn_tau_s=1e9, floor_deg=0.0)  # no forgetting: the plain weighted mean
    ref = HingeReference(p)
    early, settled = math.radians(4.0), math.radians(1.5)
    for _ in range(250):
        ref.learn(0.04, x_C, z_I, 0.3 + math.radians(10.0), early)
    for _ in range(250):
        ref.learn(0.04, x_C, z_I, 0.3, settled)
    bias = math.degrees(hinge_heading(x_C, z_I, ref.k, 0.3)[0] - 0.3)
    w_early = early ** -2 / (early ** -2 + settled ** -2)
    assert abs(bias) == pytest.approx(10.0 * w_early, rel=0.05)  # the 10 deg enter with weight 0.12
    # its uncertainty: the errors correlated over correlation_s, sigma^2 = correlation_s / sum(dt / sigma^2)
    info = 10.0 * (early ** -2 + settled ** -2)
    assert ref.beta_sigma() == pytest.approx(math.sqrt(p.correlation_s / info), rel=1e-3)


def test_a_drift_predicted_at_a_wrong_rate_is_corrected_by_the_hinge():
    # the offset stays at 0.3 through a minute's rest while the IMU's prediction drifts at
    # 0.05 deg/s (the drift line's rate error): with the rate error a state of the filter the
    # hinge's measurements take it out; without (rate_sigma 0), delta's random walk lags the
    # ramp and beta takes in part of it
    rng = np.random.default_rng(2)
    x_C, q = arm(0.3, 0.1, 1.3)
    errs = []
    for rate_sigma in (0.0, math.radians(0.02)):
        ref = HingeReference(HingeParams())
        for _ in range(3000):
            ref.learn(0.04, x_C, hinge_axis_in_I(q), 0.3, math.radians(1.2))
        ref.start(0.3, math.radians(1.5), rate_sigma)
        for _ in range(1500):
            noisy = x_C + rng.normal(0, math.radians(3.0), 3)
            ref.update(0.04, noisy, hinge_axis_in_I(q), math.radians(0.03), drift=math.radians(0.05) * 0.04)
        errs.append(abs(math.degrees(ref.delta - 0.3)))
    assert errs[0] > 0.5 and errs[1] < 0.2, errs  # measured 0.71 and 0.04 of the 3-deg ramp
