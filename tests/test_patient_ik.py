"""Arm and girdle kinematics (tracking.body.arm_ik): IK round trips, frames, analytic cases."""
import numpy as np
import pytest

from tracking.geometry.rotations import rot_x, rot_y, rot_z
from tracking.body import arm_ik
from tracking.body.subject import load_subject


def orthonormal(r):
    eye = np.einsum("nji,njk->nik", r, r)
    return np.abs(eye - np.eye(3)).max(), np.linalg.det(r)


def test_two_link_ik_reaches_target_and_keeps_lengths():
    rng = np.random.default_rng(1)
    n = 2000
    s = rng.normal(size=(n, 3)) * 0.1
    l1, l2 = 0.30, 0.25
    d = rng.uniform(0.2, 0.5, n)  # inside [d_min + knee, d_max - knee]
    target = s + d[:, None] * arm_ik.normalize(rng.normal(size=(n, 3)))
    swivel = np.array([0.3, -0.1, -1.0])
    elbow, reached, flex = arm_ik.two_link_ik(s, target, l1, l2, swivel, rng.uniform(-0.3, 0.3, n))
    np.testing.assert_allclose(reached, target, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(elbow - s, axis=1), l1, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(target - elbow, axis=1), l2, atol=1e-9)
    cos = (l1**2 + l2**2 - d**2) / (2 * l1 * l2)
    np.testing.assert_allclose(flex, np.pi - np.arccos(cos), atol=1e-9)


def test_two_link_ik_limits_extension_smoothly():
    s = np.zeros((200, 3))
    d = np.linspace(0.3, 0.8, 200)
    target = np.stack([np.zeros(200), d, np.zeros(200)], axis=1)
    elbow, reached, flex = arm_ik.two_link_ik(s, target, 0.3, 0.25, np.array([0, 0, -1.0]))
    assert flex.min() >= arm_ik.MIN_ELBOW_FLEXION - 1e-9
    assert np.all(np.diff(np.linalg.norm(reached, axis=1)) >= 0)  # monotone, no jump
    np.testing.assert_allclose(np.linalg.norm(target - reached, axis=1)[d < 0.5], 0.0, atol=1e-12)


def test_elbow_low_and_outward_for_right_and_left():
    s = np.zeros((1, 3))
    t = np.array([[0.0, 0.35, -0.15]])
    for side in (1.0, -1.0):
        sw = arm_ik.elbow_swivel_direction(np.eye(3)[None], side)
        elbow, _, _ = arm_ik.two_link_ik(s, t, 0.3, 0.3, sw)
        assert elbow[0, 2] < -0.1 and side * elbow[0, 0] > 0.0


def test_arm_frames_follow_the_docstring():
    s = np.zeros((1, 3))
    e = np.array([[0.0, 0.0, -0.3]])  # arm hanging
    w = np.array([[0.0, 0.25, -0.3]])  # forearm forward
    ra, rf0, flex = arm_ik.arm_frames(s, e, w)
    np.testing.assert_allclose(ra[0], [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], atol=1e-12)  # x_A down, z_A = +x
    np.testing.assert_allclose(rf0[0][:, 0], [0, 1, 0], atol=1e-12)
    assert flex[0] == pytest.approx(np.pi / 2)
    np.testing.assert_allclose(ra[0] @ rot_z(flex)[0], rf0[0], atol=1e-12)  # F0 = A Rz(flexion)


def test_trunk_and_girdle_analytic():
    s = load_subject("S3")
    z = np.zeros((1, 3))
    up = arm_ik.girdle_points(s, np.zeros(3), z, np.zeros((1, 2)))
    gh0 = np.array([s.sc_lateral + s.clavicle_length, -s.clavicle_back, s.trunk_length])
    np.testing.assert_allclose(up["shoulder"][0], gh0, atol=1e-12)
    np.testing.assert_allclose(up["acromion"][0] - up["shoulder"][0], [s.acromion_lateral, 0, s.acromion_offset])
    # 90 deg hip flexion: the thorax's z axis points forward
    flex = arm_ik.girdle_points(s, np.zeros(3), np.array([[np.pi / 2, 0, 0]]), np.zeros((1, 2)))
    np.testing.assert_allclose(flex["trunk_rot"][0][:, 2], [0, 1, 0], atol=1e-12)
    # bend and axial rotation towards the arm side; protraction forward; elevation up
    for side, name in ((1.0, "S3"), (-1.0, "S3")):
        sub = load_subject(name, arm_side="right" if side > 0 else "left")
        base = arm_ik.girdle_points(sub, np.zeros(3), z, np.zeros((1, 2)))["shoulder"][0]
        bend = arm_ik.girdle_points(sub, np.zeros(3), np.array([[0, 0.1, 0]]), np.zeros((1, 2)))["shoulder"][0]
        assert side * (bend[0] - base[0]) > 0.02
        g = arm_ik.girdle_points(sub, np.zeros(3), z, np.array([[0.2, 0.0]]))["shoulder"][0]
        assert g[2] - base[2] > 0.02
        g = arm_ik.girdle_points(sub, np.zeros(3), z, np.array([[0.0, 0.2]]))["shoulder"][0]
        assert g[1] - base[1] > 0.02
    jac = arm_ik.girdle_jacobian(s)
    assert jac[1, 0] == pytest.approx(s.trunk_length, rel=1e-6)  # flexion moves GH forward by its height


def test_solve_arm_round_trip_and_wrist_decomposition():
    rng = np.random.default_rng(2)
    n = 500
    sh = np.zeros((n, 3))
    hand = np.stack([rng.uniform(-0.2, 0.05, n), rng.uniform(0.3, 0.42, n), rng.uniform(-0.2, -0.1, n)], axis=1)
    fingers = hand * [1, 1, 0] + rng.normal(size=(n, 3)) * 0.05
    hint = np.array([0.0, 0.0, 1.0])
    for side in ("right", "left"):
        sub = load_subject("S2", arm_side=side)
        h = hand * [sub.side_sign, 1, 1]
        out = arm_ik.solve_arm(sub, sh, h, fingers * [sub.side_sign, 1, 1], hint,
                               arm_ik.elbow_swivel_direction(np.eye(3)[None], sub.side_sign))
        np.testing.assert_allclose(out["hand"], h, atol=1e-6)
        np.testing.assert_allclose(np.linalg.norm(out["elbow"] - sh, axis=1), sub.upper_arm_length, atol=1e-9)
        np.testing.assert_allclose(np.linalg.norm(out["wrist"] - out["elbow"], axis=1), sub.forearm_length, atol=1e-9)
        for key in ("upper_arm_rot", "forearm_rot", "hand_rot"):
            dev, det = orthonormal(out[key])
            assert dev < 1e-9 and np.allclose(det, 1.0)
        np.testing.assert_allclose(out["upper_arm_rot"][:, :, 0], arm_ik.normalize(out["elbow"] - sh), atol=1e-9)
        rf, rh = arm_ik.forearm_hand_frames(out["forearm0_rot"], out["pronation"], out["wrist_angles"], sub.side_sign)
        np.testing.assert_allclose(rf, out["forearm_rot"], atol=1e-9)
        np.testing.assert_allclose(rh, out["hand_rot"], atol=1e-9)
        # palm down -> pronated, roughly 90 deg
        assert np.all((out["pronation"] > np.deg2rad(20)) & (out["pronation"] < np.deg2rad(160)))


def test_smooth_clamp_is_identity_inside_and_bounded():
    x = np.linspace(-1, 2, 3001)
    y = arm_ik.smooth_clamp(x, 0.0, 1.0, 0.1)
    inside = (x >= 0.1) & (x <= 0.9)
    np.testing.assert_allclose(y[inside], x[inside])
    assert y.min() > 0.0 and y.max() < 1.0 and np.all(np.diff(y) > 0)


def test_rotations_and_euler_round_trip():
    rng = np.random.default_rng(3)
    ang = rng.uniform(-1.4, 1.4, (300, 3))
    r = rot_x(ang[:, 0]) @ rot_y(ang[:, 1]) @ rot_z(ang[:, 2])
    np.testing.assert_allclose(arm_ik.euler_xyz(r), ang, atol=1e-12)
    np.testing.assert_allclose(rot_z(np.array([np.pi / 2]))[0] @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(rot_x(np.array([np.pi / 2]))[0] @ [0, 1, 0], [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(rot_y(np.array([np.pi / 2]))[0] @ [0, 0, 1], [1, 0, 0], atol=1e-15)


def test_closed_form_rotations_equal_products():
    rng = np.random.default_rng(4)
    a, b, c = rng.uniform(-3, 3, (3, 200))
    np.testing.assert_allclose(arm_ik.xyz_matrix(a, b, c), rot_x(a) @ rot_y(b) @ rot_z(c),
                               atol=1e-14)
    np.testing.assert_allclose(arm_ik.zy_matrix(a, b), rot_z(a) @ rot_y(b), atol=1e-14)
