"""tracking.geometry.rotations: analytic cases, round trips near 0 and pi, quaternion <-> matrix;
se3's quaternion hemisphere."""
import numpy as np
import pytest

from tracking.geometry.rotations import (quat_conj, quat_from_matrix, quat_mul, quat_rotate, quat_to_matrix, rot_axis,
                                         rot_x, rot_y, rot_z, rotation_angle, skew, so3_exp, so3_log, vee)

H = np.pi / 2
EX, EY, EZ = np.eye(3)


def _random_rotvecs(rng, n, angles):
    axes = rng.normal(size=(n, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    return axes * np.asarray(angles)[:, None]


def test_quarter_turns_map_axes_right_handed():
    # columns are the body axes in the parent frame: Rz(90) sends x to y, y to -x
    assert np.allclose(rot_z(H) @ EX, EY, atol=1e-15) and np.allclose(rot_z(H) @ EY, -EX, atol=1e-15)
    assert np.allclose(rot_x(H) @ EY, EZ, atol=1e-15) and np.allclose(rot_x(H) @ EZ, -EY, atol=1e-15)
    assert np.allclose(rot_y(H) @ EZ, EX, atol=1e-15) and np.allclose(rot_y(H) @ EX, -EZ, atol=1e-15)
    assert np.allclose(rot_axis([0, 0, 2.0], H), rot_z(H), atol=1e-15)
    assert np.allclose(so3_exp([0, H, 0]), rot_y(H), atol=1e-15)
    assert np.allclose(so3_log(rot_x(H)), [H, 0, 0], atol=1e-15)


def test_elementary_rotations_vectorised_and_composed():
    a = np.linspace(-4, 4, 7)
    assert rot_x(a).shape == (7, 3, 3) and rot_y(a.reshape(7, 1)).shape == (7, 1, 3, 3)
    assert np.allclose(rot_z(a[:, None] * [1.0, 1.0]), rot_z(a)[:, None], atol=0)
    assert np.allclose(rot_z(a[2]) @ rot_z(a[5]), rot_z(a[2] + a[5]), atol=1e-14)
    # Rz(90) Rx(90) cycles the axes x -> y -> z -> x: 120 deg about (1, 1, 1)/sqrt(3)
    assert np.allclose(rot_z(H) @ rot_x(H), rot_axis([1, 1, 1], 2 * np.pi / 3), atol=1e-15)
    with pytest.raises(ValueError, match="axis"):
        rot_axis([0, 0, 0], 1.0)


def test_skew_is_cross_product():
    rng = np.random.default_rng(1)
    v, u = rng.normal(size=(2, 10, 3))
    assert np.allclose(np.einsum("nij,nj->ni", skew(v), u), np.cross(v, u), atol=1e-15)
    assert np.allclose(skew(v), -np.swapaxes(skew(v), -1, -2), atol=0)
    assert np.allclose(vee(skew(v)), v, atol=0)
    assert np.allclose(vee(rot_z(0.3)), [0, 0, np.sin(0.3)], atol=1e-16)


@pytest.mark.parametrize("angles", [
    np.logspace(-15, -6, 50),                    # near 0, incl. the Taylor branch
    np.linspace(1e-3, np.pi - 1e-3, 50),
    np.pi - np.logspace(-3, -11, 50),            # near pi
])
def test_exp_log_round_trip(angles):
    rng = np.random.default_rng(2)
    v = _random_rotvecs(rng, len(angles), angles)
    R = so3_exp(v)
    assert np.allclose(R @ np.swapaxes(R, -1, -2), np.eye(3), atol=1e-15)
    assert np.allclose(np.linalg.det(R), 1.0, atol=1e-15)
    # relative accuracy near 0, absolute near pi (where the error of the matrix itself is eps)
    err = np.linalg.norm(so3_log(R) - v, axis=1)
    assert np.all(err <= 2e-15 * np.maximum(angles, 1e-300) + 1e-15 * (angles > 1e-6))
    assert np.allclose(rotation_angle(R), angles, rtol=1e-14, atol=2e-15)


def test_log_at_exactly_pi_is_a_valid_logarithm():
    for R in [rot_x(np.pi), rot_y(np.pi), rot_axis([1, -2, 0.5], np.pi)]:
        v = so3_log(R)
        assert np.isclose(np.linalg.norm(v), np.pi, atol=1e-14)
        assert np.allclose(so3_exp(v), R, atol=1e-14)


def test_small_angle_exp_matches_series():
    v = np.array([3e-9, -1e-9, 2e-9])
    assert np.allclose(so3_exp(v), np.eye(3) + skew(v), atol=1e-17, rtol=0)
    assert np.allclose(so3_log(np.eye(3) + skew(v)), v, rtol=1e-9, atol=0)


def test_quaternion_matrix_round_trip_and_hemisphere():
    rng = np.random.default_rng(3)
    v = _random_rotvecs(rng, 300, rng.uniform(0, np.pi, 300))
    R = so3_exp(v)
    q = quat_from_matrix(R)
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-15)
    assert np.allclose(quat_to_matrix(q), R, atol=1e-14)
    # q = [cos(t/2), sin(t/2) k] up to sign; the largest-magnitude component is positive
    ref = np.column_stack([np.cos(np.linalg.norm(v, axis=1) / 2), np.sin(np.linalg.norm(v, axis=1) / 2)[:, None]
                           * v / np.linalg.norm(v, axis=1, keepdims=True)])
    assert np.allclose(np.abs(np.sum(q * ref, axis=1)), 1.0, atol=1e-14)
    assert np.all(q[np.arange(len(q)), np.argmax(np.abs(q), axis=1)] > 0)
    # analytic: 90 deg about z; 180 deg about x
    assert np.allclose(quat_from_matrix(rot_z(H)), [np.sqrt(0.5), 0, 0, np.sqrt(0.5)], atol=1e-15)
    assert np.allclose(quat_from_matrix(rot_x(np.pi)), [0, 1, 0, 0], atol=1e-15)
    # a non-unit quaternion is normalised; q and -q are the same rotation
    assert np.allclose(quat_to_matrix(3.0 * q), R, atol=1e-14)
    assert np.allclose(quat_to_matrix(-q), R, atol=1e-14)
    with pytest.raises(ValueError, match=r"\(\.\.\., 3, 3\)"):
        quat_from_matrix(np.eye(4))


def test_one_matrix_and_one_quaternion_fast_paths_equal_the_batched_ones():
    rng = np.random.default_rng(8)
    R = so3_exp(_random_rotvecs(rng, 200, rng.uniform(0, np.pi, 200)))
    # ties and the four Shepperd branches: identity and the half turns about x, y, z
    R = np.concatenate([R, [np.eye(3), rot_x(np.pi), rot_y(np.pi), rot_z(np.pi)]])
    q = quat_from_matrix(R)
    assert np.allclose(np.array([quat_from_matrix(r) for r in R]), q, atol=1e-15)  # same sign too
    assert np.allclose(np.array([quat_to_matrix(x) for x in 2.0 * q]), quat_to_matrix(2.0 * q), atol=1e-15)
    # a slightly non-orthonormal matrix still goes to its nearest rotation
    noisy = R[0] + 1e-6 * rng.normal(size=(3, 3))
    assert np.allclose(quat_from_matrix(noisy), quat_from_matrix(noisy[None])[0], atol=1e-15)


def test_quaternion_algebra_matches_matrices():
    rng = np.random.default_rng(4)
    p = quat_from_matrix(so3_exp(rng.normal(size=(50, 3))))
    q = quat_from_matrix(so3_exp(rng.normal(size=(50, 3))))
    u = rng.normal(size=(50, 3))
    Rp, Rq = quat_to_matrix(p), quat_to_matrix(q)
    assert np.allclose(quat_rotate(q, u), np.einsum("nij,nj->ni", Rq, u), atol=1e-14)
    assert np.allclose(quat_to_matrix(quat_mul(p, q)), Rp @ Rq, atol=1e-14)
    assert np.allclose(quat_mul(q, quat_conj(q)), [1, 0, 0, 0], atol=1e-15)
    assert np.allclose(quat_to_matrix(quat_conj(q)), np.swapaxes(Rq, 1, 2), atol=1e-14)
    # analytic: [cos45, 0, 0, sin45] turns x into y; broadcasting one q over many vectors
    qz = np.array([np.sqrt(0.5), 0, 0, np.sqrt(0.5)])
    assert np.allclose(quat_rotate(qz, np.stack([EX, EY])), np.stack([EY, -EX]), atol=1e-15)


def test_se3_quaternions_keep_their_hemisphere_and_pybullet_order():
    from tracking.geometry.se3 import quat_from_R, quat_xyzw_from_R

    # quat_from_R: w > 0 for one matrix with |w| > 0.1 (here 160 deg about -x)
    R = rot_axis([-1, 0, 0], np.deg2rad(160))
    assert quat_from_matrix(R)[0] < 0 < quat_from_R(R)[0]
    assert np.allclose(quat_from_R(R), -quat_from_matrix(R), atol=0)
    x, y, z, w = quat_xyzw_from_R(R)
    assert np.allclose(quat_to_matrix([w, x, y, z]), R, atol=1e-15)
