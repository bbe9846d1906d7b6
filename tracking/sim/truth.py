"""Ground truth of a simulated session, computed from the true kinematics (never from the
sensor samples): ``truth_from_kinematics`` builds the end-effector session's
``tracking.truth.end_effector.Truth``. Types and files: ``tracking.truth``.

Gleno-humeral angles: the same quantity the optical-exoskeleton tracker publishes
(``tracking.geometry.arm_frames``: intrinsic Y-X'-Z'' Euler angles of the humerus frame P in
the acromion frame G, Cortes et al. section 3.3.4), with G and P built from the scapula frame
and the segment frame A, decomposed by scipy, not by the tracker's code; see ``gh_angles_yxz``.
"""
from __future__ import annotations

import warnings

import numpy as np
from scipy.spatial.transform import Rotation

from tracking.geometry.arm_frames import paper_rot_from_segment
from tracking.geometry.rotations import quat_from_matrix
from tracking.sim.kinematics import BodyKinematics
from tracking.sim.optical_movements import C_GS
from tracking.truth.cycles import Cycle
from tracking.truth.end_effector import Truth

def matrix_to_quat(R: np.ndarray, before: tuple[np.ndarray, float] | None = None) -> tuple[np.ndarray, tuple]:
    """Quaternions (N, 4) [w, x, y, z] of rotation matrices (N, 3, 3), sign made continuous
    along time (w >= 0 at the session's first sample), and the continuity state after
    them: (the last unsigned quaternion, its sign). ``before``: that state after the
    previous block of the session (None: R starts the session), so blocks give the
    quaternions of the whole session at once."""
    q = quat_from_matrix(R)
    if not len(q):
        return q, before
    if before is None:
        first = 1.0 if q[0, 0] >= 0 else -1.0
    else:
        q_last, sign_last = before
        first = sign_last * (-1.0 if np.einsum("ij,ij->i", q[:1], q_last[None])[0] < 0 else 1.0)
    flip = np.einsum("ij,ij->i", q[1:], q[:-1]) < 0
    sign = np.cumprod(np.concatenate([[first], np.where(flip, -1.0, 1.0)]))
    return q * sign[:, None], (q[-1], float(sign[-1]))


# A left body is the mirror of a right one: scapula M S M, segment M A diag(1, 1, -1)
# (docs/virtual-patient.md); these maps give a left arm the angles of its mirror image.
_MIRROR_X = np.diag([-1.0, 1.0, 1.0])
_MIRROR_Z = np.diag([1.0, 1.0, -1.0])


def gh_angles_yxz(scapula_rot: np.ndarray, upper_arm_rot: np.ndarray, arm_side: str = "right") -> np.ndarray:
    """Gleno-humeral angles (N, 3) rad (alpha flexion, beta horizontal adduction, gamma
    internal rotation; ``tracking.geometry.arm_frames``) of the segment frames A (N, 3, 3)
    relative to the scapula frames S (N, 3, 3), both in R. Mirrored arms get equal angles.

    G = S C_GS (``optical_movements.C_GS``), P from A by the axis renaming; the angles are
    scipy's intrinsic 'YXZ' Euler angles of R_P^G = R_G^T R_P (beta in [-pi/2, pi/2]; at
    gimbal lock scipy sets gamma to 0), computed independently of the tracker's
    decomposition so that an error there shows in the evaluation."""
    g, segment = C_GS, upper_arm_rot
    if arm_side == "left":
        g, segment = _MIRROR_X @ g, upper_arm_rot @ _MIRROR_Z
    R_rel = np.swapaxes(scapula_rot @ g, -1, -2) @ paper_rot_from_segment(segment)
    if len(R_rel) == 0:
        return np.zeros((0, 3))
    with warnings.catch_warnings():  # "Gimbal lock detected": gamma = 0 is the documented choice
        warnings.simplefilter("ignore", UserWarning)
        return Rotation.from_matrix(R_rel).as_euler("YXZ")


def elbow_angle(upper_arm_rot: np.ndarray, elbow: np.ndarray, wrist: np.ndarray) -> np.ndarray:
    """Elbow angle (N,) rad between the humerus axis x_A and the forearm axis (elbow to wrist);
    0 = straight arm (the quantity of Eq. 11)."""
    xf = wrist - elbow
    xf = xf / np.linalg.norm(xf, axis=1, keepdims=True)
    return np.arccos(np.clip(np.einsum("ni,ni->n", upper_arm_rot[:, :, 0], xf), -1.0, 1.0))


def truth_from_kinematics(kin: BodyKinematics, sensor_rot: np.ndarray, cycles: list[Cycle],
                          nominal_shoulder: np.ndarray, meta: dict | None = None,
                          arm_side: str = "right", before: tuple | None = None) -> tuple[Truth, tuple]:
    """Truth at the times of ``kin`` (the true sensor orientation sensor_rot (N, 3, 3) at the
    same times), and the quaternions' continuity state after it (``matrix_to_quat``):
    ``before`` the state after the previous block of the session, None at its start."""
    upper, s_upper = matrix_to_quat(kin.upper_arm_rot, None if before is None else before[0])
    sensor, s_sensor = matrix_to_quat(sensor_rot, None if before is None else before[1])
    truth = Truth(
        t=np.asarray(kin.t, dtype=float), shoulder=kin.shoulder, elbow=kin.elbow, wrist=kin.wrist, hand=kin.hand,
        upper_arm_quat=upper, sensor_quat=sensor,
        elbow_angle=elbow_angle(kin.upper_arm_rot, kin.elbow, kin.wrist),
        gh_angles=gh_angles_yxz(kin.scapula_rot, kin.upper_arm_rot, arm_side),
        trunk_angles=kin.trunk_angles, girdle_angles=kin.girdle_angles,
        compensation=kin.compensation, phase=kin.phase,
        cycles=list(cycles), nominal_shoulder=np.asarray(nominal_shoulder, dtype=float), meta=dict(meta or {}),
    )
    return truth, (s_upper, s_sensor)
