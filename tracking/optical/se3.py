"""Small rigid-transform helpers (batched over leading axes).

Homogeneous transforms ``T`` are (..., 4, 4) arrays mapping child coordinates to parent
coordinates: ``p_parent = T[:3, :3] @ p_child + T[:3, 3]`` (metres). Rotation matrices
are (..., 3, 3) with the child's axes as columns. Quaternions are [w, x, y, z].
The rotation math itself (rot_x/y/z, rot_axis, exp/log, quaternions) lives in
``tracking.rotations``; the names here are kept as aliases for existing callers.
"""
from __future__ import annotations

import numpy as np

from tracking.rotations import (quat_from_matrix, quat_to_matrix, rot_axis, rot_x, rot_y, rot_z,  # noqa: F401
                                 rotation_angle, so3_exp, so3_log)


def make_T(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Transform(s) from rotation(s) (..., 3, 3) and translation(s) (..., 3)."""
    R = np.asarray(R, float)
    p = np.asarray(p, float)
    shape = np.broadcast_shapes(R.shape[:-2], p.shape[:-1])
    T = np.zeros(shape + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = p
    T[..., 3, 3] = 1.0
    return T


def inv_T(T: np.ndarray) -> np.ndarray:
    """Inverse of rigid transform(s) (..., 4, 4)."""
    R = T[..., :3, :3]
    Rt = np.swapaxes(R, -1, -2)
    return make_T(Rt, -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3]))


def apply_T(T: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Transform point(s) p (..., 3) by T (..., 4, 4)."""
    return np.einsum("...ij,...j->...i", T[..., :3, :3], p) + T[..., :3, 3]


def nearest_rotation(M: np.ndarray) -> np.ndarray:
    """Closest rotation matrix (Frobenius) to M (..., 3, 3), by SVD with det = +1."""
    U, _, Vt = np.linalg.svd(M)
    d = np.sign(np.linalg.det(U @ Vt))
    D = np.ones(M.shape[:-2] + (3,))
    D[..., 2] = d
    return (U * D[..., None, :]) @ Vt


# so(3) <-> SO(3) under this module's historical names (one implementation: tracking.rotations)
exp_so3 = so3_exp
log_so3 = so3_log
rotvec = so3_log
R_from_quat = quat_to_matrix


def quat_from_R(R: np.ndarray) -> np.ndarray:
    """Quaternion(s) [w, x, y, z] of rotation(s) (..., 3, 3) (``rotations.quat_from_matrix``).

    Hemisphere: a single matrix (3, 3) whose |w| > 0.1 (angle below ~168.5 deg) gets w > 0;
    otherwise (and for every batched input) the largest-magnitude component is positive."""
    q = quat_from_matrix(R)
    if q.shape == (4,) and q[0] < -0.1:
        q = -q
    return q


def quat_xyzw_from_R(R: np.ndarray) -> list[float]:
    """PyBullet's quaternion order [x, y, z, w] of one rotation (3, 3)."""
    w, x, y, z = quat_from_R(np.asarray(R, float))
    return [float(x), float(y), float(z), float(w)]


def R_from_quat_xyzw(q) -> np.ndarray:
    """Rotation matrix (..., 3, 3) of PyBullet quaternion(s) [x, y, z, w] (..., 4)."""
    return quat_to_matrix(np.asarray(q, float)[..., [3, 0, 1, 2]])
