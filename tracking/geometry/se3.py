"""Small rigid-transform helpers (batched over leading axes).

Homogeneous transforms ``T`` are (..., 4, 4) arrays mapping child coordinates to parent
coordinates: ``p_parent = T[:3, :3] @ p_child + T[:3, 3]`` (metres). Rotation matrices
are (..., 3, 3) with the child's axes as columns. Quaternions are [w, x, y, z] unless
named xyzw (PyBullet's order). The rotation math itself (rot_x/y/z, rot_axis, exp/log,
quaternions) lives in ``tracking.geometry.rotations``.
"""
from __future__ import annotations

import numpy as np

from tracking.geometry.rotations import quat_from_matrix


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


def nearest_rotation(M: np.ndarray) -> np.ndarray:
    """Closest rotation matrix (Frobenius) to M (..., 3, 3), by SVD with det = +1."""
    U, _, Vt = np.linalg.svd(M)
    d = np.sign(np.linalg.det(U @ Vt))
    D = np.ones(M.shape[:-2] + (3,))
    D[..., 2] = d
    return (U * D[..., None, :]) @ Vt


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
