"""Small rigid-transform helpers (batched over leading axes).

Homogeneous transforms ``T`` are (..., 4, 4) arrays mapping child coordinates to parent
coordinates: ``p_parent = T[:3, :3] @ p_child + T[:3, 3]`` (metres). Rotation matrices
are (..., 3, 3) with the child's axes as columns. Quaternions are [w, x, y, z].
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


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


def rot_x(a) -> np.ndarray:
    """Rotation(s) about x by angle(s) a, rad."""
    a = np.asarray(a, float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)


def rot_y(a) -> np.ndarray:
    """Rotation(s) about y by angle(s) a, rad."""
    a = np.asarray(a, float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def rot_z(a) -> np.ndarray:
    """Rotation(s) about z by angle(s) a, rad."""
    a = np.asarray(a, float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


def rot_axis(axis: np.ndarray, a) -> np.ndarray:
    """Rotation(s) by angle(s) a (rad) about the unit axis (3,) (Rodrigues)."""
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    a = np.asarray(a, float)[..., None, None]
    return np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * (K @ K)


def rotvec(R: np.ndarray) -> np.ndarray:
    """Exponential-map coordinates (rotation vector, rad) of rotation(s) (..., 3, 3)."""
    R = np.asarray(R, float)
    flat = R.reshape(-1, 3, 3)
    return Rotation.from_matrix(flat).as_rotvec().reshape(R.shape[:-2] + (3,))


def rotation_angle(R: np.ndarray) -> np.ndarray:
    """Angle (rad) of rotation(s) (..., 3, 3): the norm of the exponential map."""
    tr = np.clip((np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    return np.arccos(tr)


def nearest_rotation(M: np.ndarray) -> np.ndarray:
    """Closest rotation matrix (Frobenius) to M (..., 3, 3), by SVD with det = +1."""
    U, _, Vt = np.linalg.svd(M)
    d = np.sign(np.linalg.det(U @ Vt))
    D = np.ones(M.shape[:-2] + (3,))
    D[..., 2] = d
    return (U * D[..., None, :]) @ Vt


def exp_so3(w: np.ndarray) -> np.ndarray:
    """Rotation matrix of one rotation vector w (3,) rad (Rodrigues)."""
    th = float(np.linalg.norm(w))
    if th < 1e-12:
        return np.eye(3)
    k = w / th
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(th) * K + (1.0 - np.cos(th)) * (K @ K)


def log_so3(R: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) rad of one rotation matrix R (3, 3), angle below pi."""
    c = np.clip((R[0, 0] + R[1, 1] + R[2, 2] - 1.0) / 2.0, -1.0, 1.0)
    th = np.arccos(c)
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if th < 1e-8:
        return 0.5 * v
    if th > np.pi - 1e-6:
        return rotvec(R)
    return th / (2.0 * np.sin(th)) * v


def quat_from_R(R: np.ndarray) -> np.ndarray:
    """Quaternion(s) [w, x, y, z] of rotation(s) (..., 3, 3)."""
    R = np.asarray(R, float)
    if R.shape == (3, 3):
        w = 0.5 * np.sqrt(max(1.0 + R[0, 0] + R[1, 1] + R[2, 2], 0.0))
        if w > 0.1:
            q = np.array([w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w)])
            return q / np.linalg.norm(q)
    q = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat(scalar_first=True)
    return q.reshape(R.shape[:-2] + (4,))


def R_from_quat(q: np.ndarray) -> np.ndarray:
    """Rotation matrix(es) of quaternion(s) [w, x, y, z] (..., 4)."""
    q = np.asarray(q, float)
    return Rotation.from_quat(q.reshape(-1, 4), scalar_first=True).as_matrix().reshape(q.shape[:-1] + (3, 3))


def quat_xyzw_from_R(R: np.ndarray) -> list[float]:
    """PyBullet's quaternion order [x, y, z, w] of one rotation (3, 3)."""
    w, x, y, z = quat_from_R(np.asarray(R, float))
    return [float(x), float(y), float(z), float(w)]


def R_from_quat_xyzw(q) -> np.ndarray:
    """Rotation matrix of one PyBullet quaternion [x, y, z, w] (unit)."""
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
