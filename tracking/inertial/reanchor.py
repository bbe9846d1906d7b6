"""Re-anchoring the 6-D orientation after an IMU gap, so the heading offset survives it.

While the IMU is silent its rotation is not integrated: when the samples come back, the
6-D filter's orientation is wrong in inclination and heading. The inclination comes back
from the accelerometer at once; the heading (about the vertical) is not observable from
the IMU alone. It is taken from the robot instead: the upper-arm axis x_A runs from the
shoulder (its last estimate, which moves slowly) to the robot's elbow, and the forearm
axis (wrist cuff minus proximal cuff) fixes the rotation about x_A (Eq. 11-12 read
backwards). With the heading offset delta predicted through the gap, that pose expressed
in the old frame I gives the sensor's heading in I, so the filter restarts in the frame
the heading estimator knows: q_IS = Rz(-delta) q_RA q_SA* (Eq. 9-10 solved for q_IS).

Frames as in ``tracking.inertial.arm``: R robot, I IMU reference (z up), S sensor, A upper-arm
segment. Quaternions [w, x, y, z]; vectors in m or unitless; angles rad.
"""
from __future__ import annotations

import math

import numpy as np

from tracking.inertial.arm import segment_quat_from_axes
from tracking.inertial.quat import quat_conj, quat_from_yaw, quat_mul, quat_to_matrix

Z_AXIS = np.array([0.0, 0.0, 1.0])


def inclination_quat(acc_S: np.ndarray) -> np.ndarray:
    """q_IS with heading zero whose inclination puts the measured specific force ``acc_S``
    (sensor frame, m/s^2, gravity included: +z up at rest) on +z of I: the smallest
    rotation taking acc_S/|acc_S| onto z."""
    a = np.asarray(acc_S, dtype=float)
    n = float(np.linalg.norm(a))
    if not (n > 0 and math.isfinite(n)):
        raise ValueError(f"inclination_quat: expected a finite non-zero specific force, got {a}")
    u = a / n
    c = float(u[2])  # cos of the angle between u and z
    axis = np.cross(u, Z_AXIS)
    s = float(np.linalg.norm(axis))
    if s < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0]) if c > 0 else np.array([0.0, 1.0, 0.0, 0.0])
    ang = math.atan2(s, c)
    return np.concatenate([[math.cos(ang / 2)], math.sin(ang / 2) * axis / s])


def best_yaw(m: np.ndarray) -> float:
    """The rotation angle (rad) about z of the z-rotation closest to the 3x3 matrix ``m``
    (least squares over its columns): atan2(m10 - m01, m00 + m11)."""
    return float(math.atan2(m[1, 0] - m[0, 1], m[0, 0] + m[1, 1]))


def arm_pose_from_robot(elbow: np.ndarray, wrist_cuff: np.ndarray, proximal_cuff: np.ndarray,
                        shoulder: np.ndarray) -> np.ndarray | None:
    """q_RA of the upper arm from an assumed shoulder position and the robot's cuffs
    (all (3,) m in R): x_A from the shoulder to the elbow, z_A = x_A x x_C (flexion axis).
    None when the arm is (nearly) straight or the elbow sits on the shoulder."""
    d = np.asarray(elbow, dtype=float) - np.asarray(shoulder, dtype=float)
    n = float(np.linalg.norm(d))
    if n < 1e-3:
        return None
    x_A = d / n
    x_C = np.asarray(wrist_cuff, dtype=float) - np.asarray(proximal_cuff, dtype=float)
    x_C = x_C / max(float(np.linalg.norm(x_C)), 1e-12)
    if float(np.linalg.norm(np.cross(x_A, x_C))) < math.sin(math.radians(10.0)):
        return None  # straight arm: the rotation about x_A is unknown
    return segment_quat_from_axes(x_A, x_C)


def reanchored_quat(acc_S: np.ndarray, quat_RA: np.ndarray, delta: float,
                    quat_SA: np.ndarray | None = None) -> np.ndarray:
    """The sensor orientation q_IS to restart the 6-D filter with after a gap: inclination
    from ``acc_S`` (sensor frame, m/s^2), heading such that the segment pose ``quat_RA``
    (from the robot, ``arm_pose_from_robot``) seen through the heading offset ``delta``
    (rad, rotating I onto R) holds: q_IS = Rz(psi) q_incl with psi the best yaw of
    (Rz(-delta) q_RA q_SA*) q_incl* (Eq. 9-10 solved for q_IS)."""
    q_RS = quat_RA if quat_SA is None else quat_mul(quat_RA, quat_conj(quat_SA))
    q_IS_robot = quat_mul(quat_from_yaw(-delta), q_RS)
    q_incl = inclination_quat(acc_S)
    psi = best_yaw(quat_to_matrix(q_IS_robot) @ quat_to_matrix(q_incl).T)
    q = quat_mul(quat_from_yaw(psi), q_incl)
    return q / np.linalg.norm(q)
