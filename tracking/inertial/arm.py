"""Upper-arm orientation, elbow angle and shoulder position in the robot frame (section 3.3).

Frames: R robot, I IMU reference (z up, drifting heading), S sensor, A upper-arm segment
(x_A along the humerus, pointing to the elbow). Positions in metres, angles in radians.
All functions broadcast over leading axes.
"""
from __future__ import annotations

import math

import numpy as np

from tracking.geometry.rotations import quat_from_yaw, quat_mul, quat_rotate

X_AXIS = np.array([1.0, 0.0, 0.0])


def upper_arm_quat(delta, quat_IS: np.ndarray, quat_SA: np.ndarray | None = None) -> np.ndarray:
    """Eq. 9-10: q_RA = q_RI(delta) (x) q_IS (x) q_SA.

    delta: heading offset (rad) rotating I onto R; quat_IS: sensor orientation from the 6-D
    filter (S to I); quat_SA: segment-to-sensor alignment (A to S, identity when None).
    """
    q_IA = quat_IS if quat_SA is None else quat_mul(quat_IS, quat_SA)
    return quat_mul(quat_from_yaw(delta), q_IA)  # Eq. 9, Eq. 10


def segment_axis(quat_RA: np.ndarray) -> np.ndarray:
    """x_A expressed in R: the unit vector from the shoulder to the elbow."""
    return quat_rotate(quat_RA, X_AXIS)


def angle_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Angle (rad, 0..pi) between vectors u and v (..., 3), robust near 0 and pi."""
    u = np.asarray(u, dtype=float)
    v = np.asarray(v, dtype=float)
    return np.arctan2(np.linalg.norm(np.cross(u, v), axis=-1), np.sum(u * v, axis=-1))


def elbow_angle(x_A: np.ndarray, x_C: np.ndarray) -> np.ndarray:
    """Eq. 11: angle between the upper-arm axis x_A (shoulder to elbow) and the forearm
    axis x_C (elbow to wrist), both in R; 0 = straight arm."""
    return angle_between(x_A, x_C)


def forearm_axis(wrist: np.ndarray, proximal: np.ndarray) -> np.ndarray:
    """x_C in R from the robot's cuff positions: unit vector from the proximal cuff
    towards the wrist cuff (the line of Eq. 13, pointing away from the elbow)."""
    d = np.asarray(wrist, dtype=float) - np.asarray(proximal, dtype=float)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def shoulder_position(elbow: np.ndarray, x_A: np.ndarray, upper_arm_length: float) -> np.ndarray:
    """Eq. 12: p_S = p_E - x_A l_A (m, frame R)."""
    return np.asarray(elbow, dtype=float) - np.asarray(x_A, dtype=float) * upper_arm_length


def segment_quat_from_axes(x_A: np.ndarray, x_C: np.ndarray) -> np.ndarray | None:
    """Orientation q_RA of a segment frame with x_A along the upper arm and z_A along the
    elbow flexion axis (x_A cross x_C), for the conventional method; None when the arm is
    straight (the flexion axis is undefined)."""
    from tracking.geometry.rotations import quat_from_matrix

    x = np.asarray(x_A, dtype=float)
    z = np.cross(x, x_C)
    nz = np.linalg.norm(z)
    if nz < 1e-6:
        return None
    z = z / nz
    y = np.cross(z, x)
    return quat_from_matrix(np.column_stack([x, y, z]))


def pose_floats(delta: float, q_IS, q_SA=None) -> tuple[tuple[float, float, float, float], tuple[float, float, float]]:
    """Eq. 9-10 and x_A for ONE sample with Python floats (the tracker's per-sample hot
    path; numpy's small-array overhead would dominate): returns (q_RA [w, x, y, z], x_A in R)."""
    w, x, y, z = q_IS.tolist() if isinstance(q_IS, np.ndarray) else q_IS
    if q_SA is not None:
        a, b, c, d = np.asarray(q_SA, dtype=float).tolist()
        w, x, y, z = (w * a - x * b - y * c - z * d, w * b + x * a + y * d - z * c,
                      w * c - x * d + y * a + z * b, w * d + x * c - y * b + z * a)
    cz, sz = math.cos(0.5 * delta), math.sin(0.5 * delta)  # Eq. 9: [cz, 0, 0, sz]
    qw, qx, qy, qz = cz * w - sz * z, cz * x - sz * y, cz * y + sz * x, cz * z + sz * w  # Eq. 10
    x_A = (1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy + qw * qz), 2.0 * (qx * qz - qw * qy))
    return (qw, qx, qy, qz), x_A


def pose_scalar(delta: float, q_IS, q_SA=None) -> tuple[np.ndarray, tuple[float, float, float]]:
    """``pose_floats`` with q_RA as a (4,) array."""
    q, x_A = pose_floats(delta, q_IS, q_SA)
    return np.array(q), x_A


def elbow_angle_scalar(x_A, x_C) -> float:
    """Eq. 11 for one sample with Python floats (x_C need not be normalised)."""
    ax, ay, az = x_A
    cx, cy, cz = x_C.tolist() if isinstance(x_C, np.ndarray) else x_C
    crx, cry, crz = ay * cz - az * cy, az * cx - ax * cz, ax * cy - ay * cx
    return math.atan2(math.sqrt(crx * crx + cry * cry + crz * crz), ax * cx + ay * cy + az * cz)


def axis_in_R(delta: float | None, q_IS, q_SA=None) -> tuple[float, float, float]:
    """x_A in R for one sample (Eq. 9-10), floats; without a heading (delta None) only its
    vertical component is known (the 6-D filter's inclination): x and y are NaN."""
    x_A = pose_floats(0.0 if delta is None else delta, q_IS, q_SA)[1]
    return (math.nan, math.nan, x_A[2]) if delta is None else x_A
