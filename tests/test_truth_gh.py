"""Ground-truth GH angles mean what the optical tracker publishes (YXZ of Cortes et al.), computed
independently of the tracker (scipy), and the tracker's decomposition agrees with them."""
import numpy as np

from tracking.geometry.arm_frames import yxz_to_matrix
from tracking.geometry.rotations import rot_x
from tracking.sim.truth import gh_angles_yxz

# Arm hanging, forearm forward (docs/virtual-patient.md): x_A = -z, y_A = +y, z_A = +x.
HANGING = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
M = np.diag([-1.0, 1.0, 1.0])
D = np.diag([1.0, 1.0, -1.0])


def test_hanging_arm_is_zero_and_forward_flexion_is_positive_alpha():
    S = np.eye(3)[None]
    assert np.allclose(gh_angles_yxz(S, HANGING[None]), 0.0, atol=1e-12)
    flexed = rot_x(np.radians(40.0)) @ HANGING  # humerus swung forward about the lateral axis
    assert np.allclose(gh_angles_yxz(S, flexed[None]), [[np.radians(40.0), 0.0, 0.0]], atol=1e-12)


def test_angles_round_trip_and_left_arm_mirrors_right():
    rng = np.random.default_rng(3)
    angles = rng.uniform([-1.0, -0.8, -1.2], [1.5, 0.8, 1.2], (20, 3))
    S = np.stack([rot_x(a) for a in rng.uniform(-0.3, 0.3, 20)])  # tilted shoulder girdles
    # Build right-arm segment frames from known GH angles: P = G R(angles), A = P P_from_A^T.
    G = S @ np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    P = G @ yxz_to_matrix(angles)
    A = P @ np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]).T
    assert np.allclose(gh_angles_yxz(S, A, "right"), angles, atol=1e-10)
    # The mirrored body (scapula M S M, segment M A D) has the same anatomical angles.
    assert np.allclose(gh_angles_yxz(M @ S @ M, M @ A @ D, "left"), angles, atol=1e-10)


def _wrapped(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def _estimator_on_body_frames(S, A):
    """The optical tracker's decomposition (``tracking.optical.gh_angles``) of the same frames."""
    from tracking.geometry.arm_frames import paper_rot_from_segment
    from tracking.optical.gh_angles import gh_angles
    from tracking.sim.optical_movements import C_GS

    return gh_angles(S @ C_GS, paper_rot_from_segment(A))


def test_estimator_gh_angles_agree_with_the_independent_truth_on_random_rotations():
    from scipy.spatial.transform import Rotation

    S = Rotation.random(2000, random_state=5).as_matrix()
    A = Rotation.random(2000, random_state=6).as_matrix()
    truth = gh_angles_yxz(S, A)
    assert truth.shape == (2000, 3) and np.all(np.abs(truth[:, 1]) <= np.pi / 2)
    assert np.abs(_wrapped(_estimator_on_body_frames(S, A) - truth)).max() < 1e-9
    # and the truth means the convention: composing its angles gives back R_P^G
    G = S @ np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    R_PG = np.swapaxes(G, 1, 2) @ A[:, :, [1, 2, 0]]
    assert np.allclose(yxz_to_matrix(truth), R_PG, atol=1e-12)


def test_estimator_and_truth_agree_near_and_at_gimbal_lock():
    rng = np.random.default_rng(7)
    n = 50
    S = np.stack([rot_x(a) for a in rng.uniform(-0.3, 0.3, n)])
    G = S @ np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    to_segment = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]).T
    for eps in (1e-2, 1e-4, 1e-5):  # cos(beta) = eps: regular, alpha and gamma ill-conditioned (~1e-16 / eps)
        for sign in (1.0, -1.0):
            ang = np.column_stack([rng.uniform(-3, 3, n), np.full(n, sign * (np.pi / 2 - eps)), rng.uniform(-3, 3, n)])
            A = G @ yxz_to_matrix(ang) @ to_segment
            truth, est = gh_angles_yxz(S, A), _estimator_on_body_frames(S, A)
            assert np.abs(_wrapped(truth - ang)).max() < 1e-9
            assert np.abs(_wrapped(est - truth)).max() < 1e-9
    for sign in (1.0, -1.0):  # exactly at the lock: gamma = 0 in both, alpha takes alpha +- gamma
        ang = np.column_stack([rng.uniform(-1, 1, n), np.full(n, sign * np.pi / 2), rng.uniform(-1, 1, n)])
        A = G @ yxz_to_matrix(ang) @ to_segment
        truth, est = gh_angles_yxz(S, A), _estimator_on_body_frames(S, A)
        assert np.allclose(truth[:, 2], 0.0, atol=1e-12) and np.allclose(est[:, 2], 0.0, atol=1e-12)
        assert np.abs(_wrapped(truth[:, 0] - (ang[:, 0] - sign * ang[:, 2]))).max() < 1e-9
        assert np.abs(_wrapped(est - truth)).max() < 1e-9
        assert np.allclose(yxz_to_matrix(truth) @ to_segment, np.swapaxes(G, 1, 2) @ A, atol=1e-9)
