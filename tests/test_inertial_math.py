"""Analytic checks of the inertial-robotic math (Eq. 1-2, 9-12) and the quaternion helpers."""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tracking.geometry.rotations import (quat_conj, quat_from_matrix, quat_from_yaw, quat_mul, quat_rotate,
                                         quat_to_matrix, quat_yaw, wrap_angle)
from tracking.inertial import arm
from tracking.inertial.buffer import SampleBuffer
from tracking.inertial.joint_acceleration import (GRAVITY, angular_acceleration, group_delay, joint_acceleration,
                                                  joint_specific_force, lowpass, second_derivative)


def _random_quats(n, seed=0):
    return Rotation.random(n, random_state=seed).as_quat(scalar_first=True)


def test_quat_rotate_matches_scipy():
    q = _random_quats(20)
    v = np.random.default_rng(1).normal(size=(20, 3))
    ref = Rotation.from_quat(q, scalar_first=True).apply(v)
    assert np.allclose(quat_rotate(q, v), ref, atol=1e-12)
    assert np.allclose(quat_to_matrix(q) @ v[..., None], ref[..., None], atol=1e-12)
    assert np.allclose(np.abs(np.sum(quat_from_matrix(quat_to_matrix(q)) * q, axis=1)), 1.0)


def test_quat_mul_composes_rotations():
    p, q = _random_quats(10, 2), _random_quats(10, 3)
    v = np.array([0.3, -0.2, 0.9])
    assert np.allclose(quat_rotate(quat_mul(p, q), v), quat_rotate(p, quat_rotate(q, v)), atol=1e-12)
    assert np.allclose(quat_rotate(quat_mul(q, quat_conj(q)), v), v, atol=1e-12)


def test_yaw_of_pure_z_rotation_and_wrap():
    d = np.radians([-179.0, -30.0, 0.0, 45.0, 137.0, 179.5])
    assert np.allclose(quat_yaw(quat_from_yaw(d)), d, atol=1e-12)
    assert np.allclose(wrap_angle(np.radians(370.0)), np.radians(10.0))
    assert wrap_angle(math.pi) == pytest.approx(-math.pi)


def test_eq1_constant_rotation_gives_centripetal_acceleration():
    # sensor spinning at w about its z axis; the joint 0.15 m along x: specific force at the
    # joint = sensor's + w x (w x p) = -w^2 p (no angular acceleration)
    w = 2.0
    gyr = np.array([[0.0, 0.0, w]])
    p_E = np.array([0.15, 0.0, 0.0])
    f = joint_specific_force(np.zeros((1, 3)), gyr, np.zeros((1, 3)), p_E)
    assert np.allclose(f[0], [-w * w * 0.15, 0.0, 0.0])
    # angular acceleration alpha about z adds the tangential alpha x p
    f = joint_specific_force(np.zeros((1, 3)), np.zeros((1, 3)), np.array([[0.0, 0.0, 3.0]]), p_E)
    assert np.allclose(f[0], [0.0, 3.0 * 0.15, 0.0])


def test_eq1_on_an_analytic_rotation_matches_the_joints_true_acceleration():
    # a rigid body rotating about a fixed axis with angle phi(t) = sin(t); the sensor sits at
    # the origin of the rotation (at rest), the joint at p_E in the body: its acceleration
    # in the body frame must equal Eq. 1 (the sensor's own specific force is zero here, no g)
    fs = 1000.0
    t = np.arange(0, 4, 1 / fs)
    axis = np.array([0.2, -0.5, 0.84])
    axis /= np.linalg.norm(axis)
    phi = np.sin(t)
    R = Rotation.from_rotvec(phi[:, None] * axis).as_matrix()
    p_E = np.array([0.15, 0.02, -0.03])
    joint = R @ p_E  # world positions of the joint
    acc_world = second_derivative(t, joint)
    acc_body = np.einsum("nji,nj->ni", R, acc_world)
    gyr = np.cos(t)[:, None] * axis  # body rate (fixed axis: same in body and world)
    gyr_dot = angular_acceleration(gyr, fs, cutoff_hz=20.0)
    f = joint_specific_force(np.zeros_like(gyr), gyr, gyr_dot, p_E)
    sl = slice(200, -200)
    assert np.allclose(f[sl], acc_body[sl], atol=2e-3)


def test_eq2_removes_gravity_in_the_reference_frame():
    q = _random_quats(5, 4)
    a_true = np.array([0.3, -0.1, 0.2])
    # specific force in the body = R^T (a - g), g = (0, 0, -9.81)
    f = quat_rotate(quat_conj(q), a_true + np.array([0.0, 0.0, GRAVITY]))
    assert np.allclose(joint_acceleration(q, f), a_true, atol=1e-12)


def test_second_derivative_of_a_parabola_on_uneven_times():
    t = np.cumsum(np.full(50, 0.04) + 0.001 * np.sin(np.arange(50)))
    p = np.column_stack([1.5 * t ** 2, -t ** 2, np.zeros_like(t)])
    a = second_derivative(t, p)
    assert np.allclose(a[2:-2], [3.0, -2.0, 0.0], atol=0.05)


def test_lowpass_passes_slow_and_stops_fast_and_has_its_group_delay():
    fs = 100.0
    t = np.arange(0, 60, 1 / fs)
    slow = np.sin(2 * np.pi * 0.1 * t)
    fast = np.sin(2 * np.pi * 5.0 * t)
    y = lowpass(slow + fast, fs, 0.5)
    gd = group_delay(0.5, fs, 5, 0.1)
    delayed = np.sin(2 * np.pi * 0.1 * (t - gd))
    assert 0.9 < gd < 1.2
    assert np.max(np.abs(y[2000:] - delayed[2000:])) < 0.01
    z = lowpass(slow + fast, fs, 0.5, zero_phase=True)
    assert np.max(np.abs(z[1000:-1000] - slow[1000:-1000])) < 0.01
    with pytest.raises(ValueError, match="cutoff"):
        lowpass(slow, fs, 60.0)


def test_eq9_to_12_on_a_known_pose():
    # upper arm pointing forward-down at 30 deg below horizontal, heading 90 deg (along +y) in R;
    # the 6-D frame I is rotated by -40 deg about z against R, so delta = +40 deg
    l_A = 0.3
    x_R = np.array([0.0, math.cos(math.radians(30)), -math.sin(math.radians(30))])
    R_RA = Rotation.from_euler("ZY", [90, 30], degrees=True).as_matrix()
    assert np.allclose(R_RA[:, 0], x_R)
    q_RA = quat_from_matrix(R_RA)
    delta = math.radians(40.0)
    q_IA = quat_mul(quat_from_yaw(-delta), q_RA)
    q_est = arm.upper_arm_quat(delta, q_IA)  # Eq. 9-10
    assert np.allclose(arm.segment_axis(q_est), x_R, atol=1e-12)
    elbow = np.array([0.1, 0.2, 0.8])
    shoulder = arm.shoulder_position(elbow, arm.segment_axis(q_est), l_A)  # Eq. 12
    assert np.allclose(shoulder, elbow - l_A * x_R)
    assert np.linalg.norm(elbow - shoulder) == pytest.approx(l_A)
    # forearm horizontal along +y: elbow angle = 30 deg (Eq. 11)
    wrist, prox = elbow + np.array([0, 0.25, 0]), elbow + np.array([0, 0.07, 0])
    assert math.degrees(arm.elbow_angle(arm.segment_axis(q_est), arm.forearm_axis(wrist, prox))) == pytest.approx(30.0)


def test_segment_quat_from_axes_and_straight_arm():
    x = np.array([0.0, 1.0, 0.0])
    c = np.array([0.0, 0.0, 1.0])
    q = arm.segment_quat_from_axes(x, c)
    assert np.allclose(arm.segment_axis(q), x)
    assert arm.segment_quat_from_axes(x, x) is None


def test_sample_buffer_keeps_order_across_compaction():
    b = SampleBuffer(5, {"v": (2,)})
    for k in range(23):
        i = b.append_row(float(k))
        b.data["v"][i] = [k, -k]
    t, d = b.since(-1.0)
    assert list(t) == [18.0, 19.0, 20.0, 21.0, 22.0]
    assert np.array_equal(d["v"][:, 0], t)
    t, _ = b.since(20.5)
    assert list(t) == [21.0, 22.0]
    b.clear()
    assert len(b) == 0 and b.last_t is None


def test_scalar_pose_equals_the_vectorised_equations():
    q = _random_quats(6, 7)
    q_SA = _random_quats(1, 8)[0]
    for k, d in enumerate(np.radians([0.0, 33.0, -120.0, 179.0, 250.0, 5.0])):
        q_RA, x_A = arm.pose_scalar(d, q[k], q_SA if k % 2 else None)
        ref = arm.upper_arm_quat(d, q[k], q_SA if k % 2 else None)
        assert np.allclose(q_RA, ref, atol=1e-12)
        assert np.allclose(x_A, arm.segment_axis(ref), atol=1e-12)
        x_C = np.array([0.3, -0.4, 0.2])
        assert arm.elbow_angle_scalar(x_A, x_C) == pytest.approx(float(arm.elbow_angle(np.array(x_A), x_C)))


def test_the_direct_sos_filter_is_scipys_sosfilt():
    from scipy import signal

    from tracking.inertial.joint_acceleration import butter_lowpass, sosfilt0

    sos = butter_lowpass(0.5, 25.0, 5)
    zi = signal.sosfilt_zi(sos)
    x = np.random.default_rng(7).normal(size=(200, 3)).cumsum(axis=0)
    np.testing.assert_array_equal(sosfilt0(sos, x, zi[:, :, None] * x[0]),
                                  signal.sosfilt(sos, x, axis=0, zi=zi[:, :, None] * x[0])[0])
    np.testing.assert_array_equal(sosfilt0(sos, x[::-1, 1], zi * x[-1, 1]),
                                  signal.sosfilt(sos, x[::-1, 1], axis=0, zi=zi * x[-1, 1])[0])


def test_detrend_columns_is_scipys_detrend():
    from scipy import signal

    from tracking.inertial.joint_acceleration import detrend_columns

    x = np.random.default_rng(8).normal(size=(150, 4)) + np.linspace(0.0, 3.0, 150)[:, None]
    for kind in ("linear", "constant"):
        np.testing.assert_allclose(detrend_columns(x, kind), signal.detrend(x, axis=0, type=kind), rtol=0, atol=1e-12)
    np.testing.assert_allclose(detrend_columns(x[:2], "linear"), 0.0, atol=1e-12)  # two points: on their line


def test_gradient0_is_numpys_gradient():
    from tracking.inertial.joint_acceleration import gradient0

    rng = np.random.default_rng(9)
    f = rng.normal(size=(40, 3)).cumsum(axis=0)
    t_jittered = np.cumsum(rng.uniform(0.03, 0.05, size=40))
    for spacing in (0.01, t_jittered, np.arange(40) * 0.04):  # the last: equal steps, numpy's scalar case
        np.testing.assert_array_equal(gradient0(f, spacing), np.gradient(f, spacing, axis=0))
        np.testing.assert_array_equal(gradient0(f[:, 0], spacing), np.gradient(f[:, 0], spacing))
    np.testing.assert_array_equal(gradient0(f[:2], 0.01), np.gradient(f[:2], 0.01, axis=0))
    with pytest.raises(ValueError, match="at least 2"):
        gradient0(f[:1], 0.01)


def test_rows_appended_at_once_are_those_appended_one_by_one():
    one, many = (SampleBuffer(10, {"v": (2,)}) for _ in range(2))
    t = np.arange(47) * 0.01
    for k in range(47):
        one.data["v"][one.append_row(t[k])] = [k, -k]
    for lo, hi in ((0, 3), (3, 12), (12, 13), (13, 23), (23, 33), (33, 43), (43, 47)):
        many.data["v"][many.append_rows(t[lo:hi])] = np.column_stack([np.arange(lo, hi), -np.arange(lo, hi)])
        assert len(many) == min(hi, 10)
    for t0 in (0.0, 0.4, 0.455):
        (ta, va), (tb, vb) = one.since(t0), many.since(t0)
        np.testing.assert_array_equal(ta, tb)
        np.testing.assert_array_equal(va["v"], vb["v"])
    with pytest.raises(ValueError, match="capacity 10"):
        many.append_rows(np.zeros(11))


def test_the_orientation_batch_is_one_update_at_a_time():
    from tracking.inertial.orientation import OrientationFilter

    rng = np.random.default_rng(11)
    gyr = rng.normal(scale=0.5, size=(300, 3))
    acc = rng.normal(scale=0.5, size=(300, 3)) + [0.0, 0.0, 9.81]
    one, many = OrientationFilter(100.0), OrientationFilter(100.0)
    q1 = []
    for g, a in zip(gyr, acc):
        one.update(g, a)
        q1.append((one.get_quat(), one.bias))
    batches = [many.update_batch(gyr[k:k + 7], acc[k:k + 7]) for k in range(0, 300, 7)]
    np.testing.assert_array_equal(np.concatenate([q for q, _ in batches]), [q for q, _ in q1])
    np.testing.assert_array_equal(np.concatenate([b for _, b in batches]), [b for _, b in q1])
