"""Gleno-humeral angles: the YXZ Euler decomposition of section 3.3.4 (step 4).

Convention (intrinsic Y, then the mobile X, then the mobile Z)::

    R_arm^G = R_y(alpha) @ R_x(beta) @ R_z(gamma)

R_arm^G is the orientation of the paper's upper-arm frame P in the GH reference frame G
(the acromion / scapula frame carried by marker m0, Eq. 10). Both frames, at zero angles
and upright: X forward, Y lateral (away from the trunk), Z down along the hanging
humerus (z_P points from the GH centre to the elbow).

- alpha (about Y): flexion (+) / extension, from the projection of z_P on the X-Z plane;
- beta (about the mobile X): horizontal adduction (+, towards the midline) / abduction;
- gamma (about the mobile Z = the humerus): internal (+) / external rotation.

Singular (gimbal lock) where cos(beta) = 0, i.e. when the humerus points along +-Y_G
(abducted 90 deg in the frontal plane, or across the chest): there alpha and gamma are
not separable. ``SINGULAR_MARGIN`` says how close to it a decomposition is reported.
"""
from __future__ import annotations

import numpy as np

from tracking.optical.se3 import rot_x, rot_y, rot_z

SINGULAR_MARGIN = 1e-6  # |cos(beta)| below this: gamma set to 0, alpha absorbs the rest


def yxz_to_matrix(angles: np.ndarray) -> np.ndarray:
    """R = R_y(a) R_x(b) R_z(c) for angles (..., 3) rad -> (..., 3, 3)."""
    angles = np.asarray(angles, float)
    return rot_y(angles[..., 0]) @ rot_x(angles[..., 1]) @ rot_z(angles[..., 2])


def matrix_to_yxz(R: np.ndarray) -> np.ndarray:
    """YXZ angles (..., 3) rad, with beta in [-pi/2, pi/2], of rotation(s) (..., 3, 3).

    From R = Ry Rx Rz: R[:, 2] = (cb sa, -sb, cb ca) and R[1, :] = (cb sc, cb cc, -sb).
    """
    R = np.asarray(R, float)
    sb = -R[..., 1, 2]
    cb = np.hypot(R[..., 1, 0], R[..., 1, 1])
    beta = np.arctan2(sb, cb)
    regular = cb > SINGULAR_MARGIN
    alpha = np.where(regular, np.arctan2(R[..., 0, 2], R[..., 2, 2]),
                     np.arctan2(-R[..., 2, 0], R[..., 0, 0]))
    gamma = np.where(regular, np.arctan2(R[..., 1, 0], R[..., 1, 1]), 0.0)
    return np.stack([alpha, beta, gamma], -1)


def gh_angles(R_G: np.ndarray, R_arm: np.ndarray) -> np.ndarray:
    """GH angles (..., 3) rad of the arm frame P (..., 3, 3) relative to the GH reference
    frame G (..., 3, 3), both given in the same parent frame (e.g. the exoskeleton E)."""
    return matrix_to_yxz(np.swapaxes(R_G, -1, -2) @ R_arm)


def distance_to_singularity(angles: np.ndarray) -> np.ndarray:
    """|cos(beta)| (1 far from gimbal lock, 0 at it) for angles (..., 3)."""
    return np.abs(np.cos(np.asarray(angles, float)[..., 1]))
