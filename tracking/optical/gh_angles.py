"""The estimator's gleno-humeral angles: the YXZ Euler decomposition of section 3.3.4
(step 4). Frames and the angle convention (R_P^G = R_y(alpha) R_x(beta) R_z(gamma)) are
defined in ``tracking.geometry.arm_frames``; the simulation's ground truth decomposes its
matrices on its own (scipy's, ``gh_angles_yxz`` of the simulated truth), and a test holds
the two together.

Near gimbal lock (cos(beta) = 0, the humerus along +-Y_G) alpha and gamma are not
separable: below ``SINGULAR_MARGIN`` gamma is set to 0 and alpha absorbs the rest.
"""
from __future__ import annotations

import numpy as np

SINGULAR_MARGIN = 1e-6  # |cos(beta)| below this: gamma set to 0, alpha absorbs the rest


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
