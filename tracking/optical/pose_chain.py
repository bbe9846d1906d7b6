"""The pose chain of section 3.3 (Eq. 7-10), batched over leading axes.

Frames: E = exoskeleton base = robot frame R (metres; y forward, z up). ``T_a^b`` maps
frame-a coordinates to frame-b coordinates (4x4). The upper-arm frame P of the paper
(Fig. 9), the GH reference frame G and the project's segment frame A are defined in
``tracking.geometry.arm_frames``.
"""
from __future__ import annotations

import math

import numpy as np

from tracking.geometry.arm_frames import segment_rot_from_paper
from tracking.geometry.mirror import mirror_angles_yxz
from tracking.geometry.se3 import inv_T, make_T
from tracking.optical.gh_angles import gh_angles


def marker_in_exo(T_cam_E: np.ndarray, T_marker_cam: np.ndarray) -> np.ndarray:
    """T_m^E = T_r^E T_m^r (Eq. 7)."""
    return T_cam_E @ T_marker_cam


def joint_from_marker(T_marker_E: np.ndarray, T_joint_marker: np.ndarray) -> np.ndarray:
    """T_G^E = T_m0^E T_G^m0 (Eq. 8) and T_elw^E = T_m1^E T_elw^m1 (Eq. 9)."""
    return T_marker_E @ T_joint_marker


def arm_pose(p_gh: np.ndarray, p_elbow: np.ndarray, R_m1_E: np.ndarray, R_arm_m1: np.ndarray) -> np.ndarray:
    """Upper-arm pose T_arm^E (section 3.3.4, steps 3-5).

    Direction z_P from the GH centre to the elbow (the paper's V_arm, reversed so that
    z_P points distally); origin at the midpoint of the two centres (step 3b); the
    rotation about z_P from marker m1 (step 4c): the arm's x axis as m1 carries it
    (R_m1^E R_arm^m1 e_x, with R_arm^m1 the marker-to-arm mounting rotation) projected
    onto the plane normal to z_P.
    p_gh, p_elbow: (..., 3) m in E; R_m1_E: (..., 3, 3); R_arm_m1: (3, 3) or (..., 3, 3).
    """
    if np.shape(p_gh) == (3,) and np.shape(p_elbow) == (3,) and np.shape(R_m1_E) == (3, 3) \
            and np.shape(R_arm_m1) == (3, 3):
        return _arm_pose_one(p_gh, p_elbow, R_m1_E, R_arm_m1)
    v = p_elbow - p_gh
    z = v / np.linalg.norm(v, axis=-1, keepdims=True)
    x_ref = (R_m1_E @ R_arm_m1)[..., :, 0]
    x = x_ref - np.sum(x_ref * z, -1, keepdims=True) * z
    x /= np.linalg.norm(x, axis=-1, keepdims=True)
    y = np.cross(z, x)
    R = np.stack([x, y, z], -1)
    return make_T(R, 0.5 * (p_gh + p_elbow))


def _arm_pose_one(p_gh: np.ndarray, p_elbow: np.ndarray, R_m1_E: np.ndarray, R_arm_m1: np.ndarray) -> np.ndarray:
    """``arm_pose`` of one sample (the same formulas, scalar arithmetic: the per-frame caller)."""
    (gx, gy, gz), (ex, ey, ez) = np.asarray(p_gh, float).tolist(), np.asarray(p_elbow, float).tolist()
    vx, vy, vz = ex - gx, ey - gy, ez - gz
    n = math.sqrt(vx * vx + vy * vy + vz * vz)
    zx, zy, zz = vx / n, vy / n, vz / n
    ax, ay, az = (np.asarray(R_m1_E, float) @ np.asarray(R_arm_m1, float)[:, 0]).tolist()  # x_ref
    d = ax * zx + ay * zy + az * zz
    xx, xy, xz = ax - d * zx, ay - d * zy, az - d * zz
    n = math.sqrt(xx * xx + xy * xy + xz * xz)
    xx, xy, xz = xx / n, xy / n, xz / n
    yx, yy, yz = zy * xz - zz * xy, zz * xx - zx * xz, zx * xy - zy * xx  # y = z x x
    return np.array([[xx, yx, zx, 0.5 * (gx + ex)], [xy, yy, zy, 0.5 * (gy + ey)], [xz, yz, zz, 0.5 * (gz + ez)],
                     [0.0, 0.0, 0.0, 1.0]])


def refer_to_acromion(T_m0_E: np.ndarray, T_arm_E: np.ndarray) -> np.ndarray:
    """T_arm^m0 = (T_m0^E)^-1 T_arm^E (Eq. 10)."""
    return inv_T(T_m0_E) @ T_arm_E


def arm_gh_angles(T_m0_E: np.ndarray, T_G_m0: np.ndarray, T_arm_E: np.ndarray, arm_side: str = "right") -> np.ndarray:
    """GH angles (..., 3) rad (YXZ) of the arm referred to the acromion marker (Eq. 10). A
    left arm's frames are the mirror images M T M of a right arm's
    (``tracking.geometry.mirror``); its angles are those of that right arm."""
    R_G = (T_m0_E @ T_G_m0)[..., :3, :3]
    angles = gh_angles(R_G, T_arm_E[..., :3, :3])
    return mirror_angles_yxz(angles) if arm_side == "left" else angles


def arm_segment_rot(R_P: np.ndarray, arm_side: str = "right") -> np.ndarray:
    """The segment frame A (``BodyKinematics.upper_arm_rot``) of the arm frame P. A left
    arm's P is the mirror image M R_P M of a right arm's; its A is the left body's
    convention M R_A diag(1, 1, -1), i.e. the renamed axes turned half a turn about x_A."""
    R_A = segment_rot_from_paper(R_P)
    return R_A * np.array([1.0, -1.0, -1.0]) if arm_side == "left" else R_A


def arm_errors(T_arm_m0_true: np.ndarray, T_arm_m0_est: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-sample position error (m) and orientation error (rad) of the arm pose in the m0
    frame (section 3.4.2): ||p - p~|| and ||log(R R~^-1)||, the norm of the exponential map."""
    dp = np.linalg.norm(T_arm_m0_true[..., :3, 3] - T_arm_m0_est[..., :3, 3], axis=-1)
    Rerr = T_arm_m0_true[..., :3, :3] @ np.swapaxes(T_arm_m0_est[..., :3, :3], -1, -2)
    tr = np.clip((np.trace(Rerr, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    return dp, np.arccos(tr)
