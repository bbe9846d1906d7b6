"""The paper's upper-arm and GH frames (Cortes et al. section 3.3.4, Fig. 9) and the YXZ
convention of the gleno-humeral angles: the definitions the simulated movements, the
ground truth and the optical tracker share.

Frames (right arm; at zero angles and upright):

- G, the GH reference frame (the acromion / scapula frame carried by marker m0, Eq. 10):
  X forward, Y lateral (away from the trunk), Z down.
- P, the paper's upper-arm frame: z_P along the humerus from the GH centre to the elbow;
  x_P, y_P as G's at zero GH angles.
- A, the project's segment frame (``BodyKinematics.upper_arm_rot``: x_A along the
  humerus): P with its axes renamed, ``R_A = R_P[:, [2, 0, 1]]``.

GH angles (alpha, beta, gamma), rad: intrinsic Y, then the mobile X, then the mobile Z,
``R_P^G = R_y(alpha) @ R_x(beta) @ R_z(gamma)``:

- alpha (about Y): flexion (+) / extension;
- beta (about the mobile X): horizontal adduction (+, towards the midline) / abduction;
- gamma (about the mobile Z = the humerus): internal (+) / external rotation.

Singular (gimbal lock) where cos(beta) = 0, i.e. when the humerus points along +-Y_G
(abducted 90 deg in the frontal plane, or across the chest): there alpha and gamma are
not separable.
"""
from __future__ import annotations

import numpy as np

from tracking.geometry.rotations import rot_x, rot_y, rot_z


def yxz_to_matrix(angles: np.ndarray) -> np.ndarray:
    """R = R_y(a) R_x(b) R_z(c) for GH angles (..., 3) rad -> (..., 3, 3)."""
    angles = np.asarray(angles, float)
    return rot_y(angles[..., 0]) @ rot_x(angles[..., 1]) @ rot_z(angles[..., 2])


def segment_rot_from_paper(R_P: np.ndarray) -> np.ndarray:
    """Segment frame(s) A (..., 3, 3) (x_A along the humerus) from the paper's arm frame(s) P."""
    return R_P[..., :, [2, 0, 1]]


def paper_rot_from_segment(R_A: np.ndarray) -> np.ndarray:
    """The paper's arm frame(s) P (..., 3, 3) (z_P along the humerus) from segment frame(s) A."""
    return R_A[..., :, [1, 2, 0]]
