"""Calibration of the optical-exoskeleton system (section 3.3.2 and Appendix A 3(a)iv, 3(b)iii).

- Camera-to-link transforms T_r^l: the camera sees a calibration object held by a fixture
  at a known pose T_obj^l on its link; T_r^l = T_obj^l (T_obj^r)^-1, averaged over frames
  (``camera_to_link``).
- GH centre in the m0 frame (the translation of T_G^m0): a functional joint-centre fit.
  During a short calibration movement the GH centre is fixed both in m0 and in m1, so for
  the relative poses T_m1^m0(t) = (R_t, p_t): R_t c1 + p_t = c0 for all t; the stacked
  linear least-squares problem [R_t, -I] [c1; c0] = -p_t gives c0 (m0 frame) and c1 (m1
  frame) (``functional_joint_centre``, the "pivot" or SCoRE-type fit). Where the movement
  rotates about one axis only (a forward reach: flexion), the centre's component along it
  is undetermined; ``prior`` (the design values with their uncertainty) then fills it in
  (Tikhonov), while the excited directions come from the data.

The record of the calibrated transforms, ``OpticalCalibration``, is shared with the
simulated device: ``tracking.geometry.optical_calibration``.
"""
from __future__ import annotations

import numpy as np

from tracking.geometry.se3 import inv_T, make_T, nearest_rotation


def average_transforms(Ts: np.ndarray) -> np.ndarray:
    """Mean of rigid transforms (n, 4, 4): mean translation, chordal mean rotation."""
    Ts = np.asarray(Ts, float)
    return make_T(nearest_rotation(Ts[:, :3, :3].mean(0)), Ts[:, :3, 3].mean(0))


def camera_to_link(T_obj_cam: np.ndarray, T_obj_link: np.ndarray) -> np.ndarray:
    """T_r^l = T_obj^l (T_obj^r)^-1 from detections T_obj^r (n, 4, 4) of the calibration
    object at its known pose T_obj^l (4, 4) (section 3.3.2)."""
    return T_obj_link @ inv_T(average_transforms(T_obj_cam))


def functional_joint_centre(T_m1_m0: np.ndarray, prior: tuple[np.ndarray, np.ndarray] | None = None,
                            prior_sd: float = 0.02, noise_sd: float = 0.001) -> tuple[np.ndarray, np.ndarray, float]:
    """Joint centre common to two segments from their relative poses T_m1^m0 (n, 4, 4):
    (c0 in the m0 frame (3,), c1 in the m1 frame (3,), RMS residual m). Without ``prior``
    it needs rotation about at least two axes (raises otherwise). prior: (c0, c1) design
    values (m) with SD ``prior_sd`` (m) against a per-frame residual SD ``noise_sd`` (m):
    minimises sum_t |R_t c1 + p_t - c0|^2 / noise_sd^2 + |c - prior|^2 / prior_sd^2."""
    T = np.asarray(T_m1_m0, float)
    n = len(T)
    A = np.zeros((n, 3, 6))
    A[:, :, :3] = T[:, :3, :3]
    A[:, :, 3:] = -np.eye(3)
    b = -T[:, :3, 3]
    A2, b2 = A.reshape(-1, 6), b.reshape(-1)
    if prior is None:
        sv = np.linalg.svd(A2, compute_uv=False)
        if n < 3 or sv[-1] < 1e-3 * sv[0]:
            raise ValueError("functional_joint_centre: the calibration movement does not rotate m1 about "
                             "enough axes relative to m0 (ill-conditioned fit)")
        x, *_ = np.linalg.lstsq(A2, b2, rcond=None)
    else:
        w = (noise_sd / prior_sd) ** 2
        x0 = np.concatenate([np.asarray(prior[1], float), np.asarray(prior[0], float)])  # unknowns (c1, c0)
        x = np.linalg.solve(A2.T @ A2 + w * np.eye(6), A2.T @ b2 + w * x0)
    res = (A2 @ x - b2).reshape(n, 3)
    return x[3:], x[:3], float(np.sqrt(np.mean(np.sum(res ** 2, -1))))
