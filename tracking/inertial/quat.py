"""Quaternion helpers, [w, x, y, z], vectorised over leading axes.

A quaternion ``q_AB`` maps coordinates in frame B to coordinates in frame A:
``v_A = q_AB (x) v_B (x) q_AB*`` (the paper's notation ^B_A q, section 3.1).
"""
from __future__ import annotations

import numpy as np

# one implementation of the quaternion algebra and conversions: tracking.rotations (re-exported)
from tracking.rotations import quat_conj, quat_from_matrix, quat_mul, quat_rotate, quat_to_matrix  # noqa: F401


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


def wrap_angle(a):
    """Angle(s) wrapped into [-pi, pi)."""
    return (np.asarray(a, dtype=float) + np.pi) % (2 * np.pi) - np.pi
