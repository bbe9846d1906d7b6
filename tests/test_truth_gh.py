"""Ground-truth GH angles mean what the optical tracker publishes (YXZ of Cortes et al.)."""
import numpy as np

from tracking.geometry.arm_frames import yxz_to_matrix
from tracking.sim.truth import gh_angles_yxz

# Arm hanging, forearm forward (docs/virtual-patient.md): x_A = -z, y_A = +y, z_A = +x.
HANGING = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
M = np.diag([-1.0, 1.0, 1.0])
D = np.diag([1.0, 1.0, -1.0])


def rot_x(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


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
