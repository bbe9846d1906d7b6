"""Quaternion helpers, [w, x, y, z], vectorised over leading axes.

A quaternion ``q_AB`` maps coordinates in frame B to coordinates in frame A:
``v_A = q_AB (x) v_B (x) q_AB*`` (the paper's notation ^B_A q, section 3.1).
"""
from __future__ import annotations

import numpy as np


def quat_mul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product p (x) q, shapes (..., 4)."""
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    pw, px, py, pz = np.moveaxis(p, -1, 0)
    qw, qx, qy, qz = np.moveaxis(q, -1, 0)
    return np.stack([
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    ], axis=-1)


def quat_conj(q: np.ndarray) -> np.ndarray:
    """Conjugate (the inverse of a unit quaternion), shape (..., 4)."""
    q = np.asarray(q, dtype=float)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """q (x) v (x) q*: coordinates of v rotated by the unit quaternion q.

    q: (..., 4), v: (..., 3); broadcasting over the leading axes.
    """
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def quat_from_yaw(delta) -> np.ndarray:
    """Rotation about z by delta (rad): [cos(d/2), 0, 0, sin(d/2)] (Eq. 3, Eq. 9)."""
    d = np.asarray(delta, dtype=float)
    z = np.zeros_like(d)
    return np.stack([np.cos(d / 2), z, z, np.sin(d / 2)], axis=-1)


def quat_yaw(q: np.ndarray) -> np.ndarray:
    """Heading (rad, in (-pi, pi]) of a rotation: the z-axis angle of its z-y'-x'' Euler
    decomposition. For a pure rotation about z this is the rotation angle."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quat_from_matrix(m: np.ndarray) -> np.ndarray:
    """Unit quaternion(s) [w, x, y, z] of rotation matrices (..., 3, 3) (columns = rotated axes)."""
    from scipy.spatial.transform import Rotation

    m = np.asarray(m, dtype=float)
    flat = m.reshape(-1, 3, 3)
    q = Rotation.from_matrix(flat).as_quat(scalar_first=True)
    return q.reshape(m.shape[:-2] + (4,))


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4)."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=-2)


def wrap_angle(a):
    """Angle(s) wrapped into [-pi, pi)."""
    return (np.asarray(a, dtype=float) + np.pi) % (2 * np.pi) - np.pi
