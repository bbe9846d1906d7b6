"""Re-anchoring the 6-D orientation after an IMU gap, so the heading offset survives it.

While the IMU is silent its rotation is not integrated: when the samples come back, the
6-D filter's orientation is wrong in inclination and heading. The inclination comes back
from the accelerometer at once; the heading (about the vertical) is not observable from
the IMU alone. It is taken from the robot instead: the upper-arm axis x_A runs from the
shoulder (predicted from the recent estimates, ``predict_shoulder``) to the robot's elbow
(Eq. 12 read backwards). With the heading offset delta predicted through the gap, that
axis expressed in the old frame I gives the sensor's heading in I, so the filter restarts
in the frame the heading estimator knows (Eq. 9-10 solved for q_IS).

Frames as in ``tracking.inertial.arm``: R robot, I IMU reference (z up), S sensor, A upper-arm
segment. Quaternions [w, x, y, z]; vectors in m or unitless; angles rad.
"""
from __future__ import annotations

import math

import numpy as np

from tracking.geometry.rotations import quat_conj, quat_from_yaw, quat_mul, quat_rotate, quat_to_matrix
from tracking.inertial.arm import segment_quat_from_axes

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


MIN_HORIZONTAL = math.sin(math.radians(15.0))  # |horizontal part| of a unit x_A good for a heading


def upper_arm_axis(elbow: np.ndarray, shoulder: np.ndarray) -> np.ndarray | None:
    """x_A in R (unit, from the shoulder to the elbow; positions (3,) m), None when they coincide."""
    d = np.asarray(elbow, dtype=float) - np.asarray(shoulder, dtype=float)
    n = float(np.linalg.norm(d))
    return None if n < 1e-3 else d / n


def reanchored_quat(acc_S: np.ndarray, x_A_R: np.ndarray, delta: float, quat_SA: np.ndarray | None = None,
                    forearm_R: np.ndarray | None = None) -> np.ndarray | None:
    """The sensor orientation q_IS to restart the 6-D filter with after a gap, or None
    when the arm pose cannot fix the heading.

    Inclination from ``acc_S`` (sensor frame, m/s^2); heading psi such that the upper-arm
    axis seen by the sensor, x_I = q_IS x_A(S), matches the robot's ``x_A_R`` (unit, R)
    seen through the heading offset ``delta`` (rad, rotating I onto R): v = Rz(-delta) x_A_R
    (Eq. 9-10 solved for q_IS), psi = the yaw from the horizontal part of q_incl x_A(S) to
    the horizontal part of v. Only the humerus axis is used (the paper's one assumption on
    the sensor placement), which needs the upper arm at least 15 deg off the vertical.
    Nearer the vertical, ``forearm_R`` (the forearm axis in R, wrist cuff minus proximal cuff)
    also fixes the rotation about the humerus (z_A = x_A x x_C, which assumes the sensor's
    axes are the segment's); None when that is not given or the arm is straight too.
    """
    q_incl = inclination_quat(acc_S)
    x_S = np.array([1.0, 0.0, 0.0]) if quat_SA is None else quat_rotate(quat_SA, np.array([1.0, 0.0, 0.0]))
    u = quat_rotate(q_incl, x_S)
    v = quat_rotate(quat_from_yaw(-delta), np.asarray(x_A_R, dtype=float))
    if math.hypot(u[0], u[1]) >= MIN_HORIZONTAL and math.hypot(v[0], v[1]) >= MIN_HORIZONTAL:
        psi = math.atan2(u[0] * v[1] - u[1] * v[0], u[0] * v[0] + u[1] * v[1])
    else:
        if forearm_R is None:
            return None
        x_C = np.asarray(forearm_R, dtype=float)
        x_C = x_C / max(float(np.linalg.norm(x_C)), 1e-12)
        if float(np.linalg.norm(np.cross(x_A_R, x_C))) < math.sin(math.radians(10.0)):
            return None  # straight arm: the rotation about x_A is unknown
        q_RA = segment_quat_from_axes(np.asarray(x_A_R, dtype=float), x_C)
        q_RS = q_RA if quat_SA is None else quat_mul(q_RA, quat_conj(quat_SA))
        q_IS_robot = quat_mul(quat_from_yaw(-delta), q_RS)
        psi = best_yaw(quat_to_matrix(q_IS_robot) @ quat_to_matrix(q_incl).T)
    q = quat_mul(quat_from_yaw(psi), q_incl)
    return q / np.linalg.norm(q)


def predict_shoulder(elbows: np.ndarray, shoulders: np.ndarray, elbow_now: np.ndarray,
                     ridge_m: float = 0.02) -> np.ndarray:
    """The shoulder (3,) m expected with the elbow at ``elbow_now`` (3,) m, from recent
    estimates (elbows, shoulders: (N, 3) m, robot frame): the ridge-regularised linear fit
    s = s_mean + K (e - e_mean). A patient who compensates leans with the reach, so K
    learns the compensation; K -> 0 (the mean shoulder) when the data do not show any.
    ridge_m: elbow spread (m) below which the fit prefers K = 0."""
    e = np.asarray(elbows, dtype=float)
    s = np.asarray(shoulders, dtype=float)
    if e.ndim != 2 or e.shape[1] != 3 or e.shape != s.shape or not len(e):
        raise ValueError(f"predict_shoulder: expected elbows and shoulders of equal shape (N, 3), got {e.shape}, {s.shape}")
    e_mean, s_mean = e.mean(axis=0), s.mean(axis=0)
    de = e - e_mean
    K = np.linalg.solve(de.T @ de + len(e) * ridge_m ** 2 * np.eye(3), de.T @ (s - s_mean))  # (3, 3)
    return s_mean + (np.asarray(elbow_now, dtype=float) - e_mean) @ K
