"""Rotation math: the one implementation of elementary rotations, so(3) <-> SO(3) and quaternions.

Conventions (every function here):

- A rotation matrix ``R`` (..., 3, 3) maps body coordinates to parent coordinates,
  ``v_parent = R @ v_body``; its columns are the body axes expressed in the parent frame.
- Quaternions are [w, x, y, z], scalar first (scipy ``Rotation`` with ``scalar_first=True``).
  ``q_AB`` maps B coordinates to A coordinates: ``v_A = q_AB (x) v_B (x) q_AB*`` and
  ``quat_to_matrix(q_AB) = R_AB``.
- Rotation vectors are axis * angle, angles in rad, right-handed.
- All functions are vectorised over leading axes (numpy broadcasting where two arguments).

Conditioning / singularities:

- ``so3_exp``: none (Taylor series below 1e-6 rad).
- ``so3_log``: the rotation vector is not unique at exactly pi (both +-pi * axis are valid;
  the sign follows the quaternion hemisphere of ``quat_from_matrix``) and the result jumps
  there; otherwise well conditioned, including near 0 (computed through the quaternion,
  no 1/sin(theta) or arccos).
- ``rotation_angle``: well conditioned on [0, pi] (atan2 of the skew and symmetric parts,
  not arccos of the trace, which loses half the digits near 0 and pi).
- ``quat_from_matrix``: none (scipy: nearest rotation, then Shepperd's method, which always
  divides by the largest component); hemisphere: the largest-magnitude component is
  positive, so the sign of the output can jump between neighbouring inputs.
- ``rot_axis``: the axis must be non-zero.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

_SMALL_ANGLE = 1e-6  # rad: below this so3_exp uses its Taylor series


# ----------------------------------------------------------------------------- elementary rotations


def _plane_rotation(a, i: int, j: int) -> np.ndarray:
    """(..., 3, 3) rotations by angles a (...) rad in the plane of axes i -> j (about axis k)."""
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(a.shape + (3, 3))
    k = 3 - i - j
    out[..., k, k] = 1.0
    out[..., i, i] = c
    out[..., j, j] = c
    out[..., i, j] = -s
    out[..., j, i] = s
    return out


def rot_x(a) -> np.ndarray:
    """(..., 3, 3) rotations about x by angles a (...), rad."""
    return _plane_rotation(a, 1, 2)


def rot_y(a) -> np.ndarray:
    """(..., 3, 3) rotations about y by angles a (...), rad."""
    return _plane_rotation(a, 2, 0)


def rot_z(a) -> np.ndarray:
    """(..., 3, 3) rotations about z by angles a (...), rad."""
    return _plane_rotation(a, 0, 1)


def rot_axis(axis, a) -> np.ndarray:
    """(..., 3, 3) rotations by angles a (...) rad about the axis (3,) (normalised here; non-zero)."""
    axis = np.asarray(axis, dtype=float)
    n = np.linalg.norm(axis)
    if axis.shape != (3,) or not n > 0.0:
        raise ValueError(f"rot_axis: axis must be a non-zero 3-vector, got {axis!r}")
    K = skew(axis / n)  # Rodrigues with a unit axis: exact for every angle, one K for all
    a = np.asarray(a, dtype=float)[..., None, None]
    return np.eye(3) + np.sin(a) * K + (1.0 - np.cos(a)) * (K @ K)


# ----------------------------------------------------------------------------- so(3) <-> SO(3)


def skew(v) -> np.ndarray:
    """(..., 3, 3) cross-product matrices [v]x of vectors v (..., 3): [v]x u = v x u."""
    v = np.asarray(v, dtype=float)
    z = np.zeros(v.shape[:-1])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([np.stack([z, -w, y], -1), np.stack([w, z, -x], -1), np.stack([-y, x, z], -1)], -2)


def vee(M) -> np.ndarray:
    """Vectors (..., 3) of the skew part of matrices (..., 3, 3): vee((M - M^T) / 2), the
    inverse of ``skew``; for a rotation, sin(theta) * axis (the small-angle rotation vector)."""
    M = np.asarray(M, dtype=float)
    return 0.5 * np.stack([M[..., 2, 1] - M[..., 1, 2], M[..., 0, 2] - M[..., 2, 0], M[..., 1, 0] - M[..., 0, 1]], -1)


def so3_exp(rotvec) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of rotation vectors (..., 3) (axis * angle, rad); Rodrigues,
    R = I + sin(t)/t K + (1 - cos(t))/t^2 K^2 with K = [rotvec]x, Taylor series below 1e-6 rad."""
    rotvec = np.asarray(rotvec, dtype=float)
    if rotvec.shape == (3,):  # one vector (per-frame callers): the same formula, scalar math
        x, y, z = rotvec
        th = math.sqrt(x * x + y * y + z * z)
        K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
        if th < _SMALL_ANGLE:
            a, b = 1.0 - th * th / 6.0, 0.5 - th * th / 24.0
        else:
            a, b = math.sin(th) / th, (1.0 - math.cos(th)) / (th * th)
        return np.eye(3) + a * K + b * (K @ K)
    theta = np.linalg.norm(rotvec, axis=-1)[..., None, None]
    K = skew(rotvec)
    small = theta < _SMALL_ANGLE
    th = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta**2 / 6.0, np.sin(th) / th)
    b = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(th)) / th**2)
    return np.eye(3) + a * K + b * (K @ K)


def so3_log(R) -> np.ndarray:
    """Rotation vectors (..., 3), angle in [0, pi], of rotation matrices (..., 3, 3).

    Through the quaternion (w >= 0): theta = 2 atan2(|v|, w), rotvec = theta v / |v| with the
    series 2/w (1 - |v|^2 / (3 w^2)) for tiny |v|; well conditioned everywhere; at exactly pi
    the sign of the axis is the hemisphere choice of ``quat_from_matrix`` (which also maps a
    slightly non-orthonormal R to its nearest rotation first)."""
    R = np.asarray(R, dtype=float)
    if R.shape == (3, 3):  # one matrix (per-frame callers): skew part and trace, scalar math
        v = vee(R)
        s = math.sqrt(float(v @ v))
        c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
        if c > -0.99:  # angle below ~172 deg: atan2 of sin and cos is well conditioned
            theta = math.atan2(s, c)
            return v * (1.0 + theta * theta / 6.0 if s < 1e-12 else theta / s)
    q = quat_from_matrix(R)
    q = np.where(q[..., :1] < 0.0, -q, q)
    w, v = q[..., 0], q[..., 1:]
    n = np.linalg.norm(v, axis=-1)
    tiny = n < 1e-8
    scale = np.where(tiny, 2.0 / w * (1.0 - n**2 / (3.0 * w**2)),
                     2.0 * np.arctan2(n, w) / np.where(tiny, 1.0, n))
    return v * scale[..., None]


def rotation_angle(R) -> np.ndarray:
    """Angle(s) (...) in [0, pi], rad, of rotation matrices (..., 3, 3): |so3_log(R)|,
    computed as atan2(|vee(R - R^T)| / 2, (trace(R) - 1) / 2) (well conditioned near 0)."""
    R = np.asarray(R, dtype=float)
    c = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    return np.arctan2(np.linalg.norm(vee(R), axis=-1), c)


# ----------------------------------------------------------------------------- quaternions


def quat_mul(p, q) -> np.ndarray:
    """Hamilton product p (x) q, shapes (..., 4), broadcasting; quat_to_matrix(p (x) q) =
    quat_to_matrix(p) @ quat_to_matrix(q)."""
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


def quat_conj(q) -> np.ndarray:
    """Conjugate [w, -x, -y, -z] (the inverse of a unit quaternion), shape (..., 4)."""
    q = np.asarray(q, dtype=float)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of arrays (..., 3) along the last axis (broadcast), component by component:
    ``np.cross``'s products and differences (the same numbers) without its axis handling,
    which costs more than the products on the heading windows' arrays."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def quat_rotate(q, v) -> np.ndarray:
    """q (x) v (x) q*: vectors v (..., 3) rotated by unit quaternions q (..., 4), broadcasting;
    equal to quat_to_matrix(q) @ v."""
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * cross3(u, v)
    return v + w * t + cross3(u, t)


_I3 = np.eye(3)


def _shepperd(R: list) -> np.ndarray:
    """Shepperd's method on one orthonormal matrix (nested lists), as scipy: the largest of
    4w^2, 4x^2, 4y^2, 4z^2 chosen as divisor and made positive."""
    (a, b, c), (d, e, f), (g, h, i) = R
    tr = a + e + i
    k = max(range(4), key=(a, e, i, tr).__getitem__)
    if k == 3:
        w = 1.0 + tr
        q = (w, h - f, c - g, d - b)
    elif k == 0:
        x = 1.0 + a - e - i
        q = (h - f, x, b + d, c + g)
    elif k == 1:
        y = 1.0 - a + e - i
        q = (c - g, b + d, y, f + h)
    else:
        z = 1.0 - a - e + i
        q = (d - b, c + g, f + h, z)
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return np.array(q) / n


def quat_to_matrix(q) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of quaternions [w, x, y, z] (..., 4); a non-unit q is
    normalised (s = 2 / |q|^2); q and -q give the same matrix."""
    q = np.asarray(q, dtype=float)
    if q.shape == (4,):  # one quaternion (per-frame callers): the same formula, scalar math
        w, x, y, z = q.tolist()
        s = 2.0 / (w * w + x * x + y * y + z * z)
        return np.array([[1 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y)],
                         [s * (x * y + w * z), 1 - s * (x * x + z * z), s * (y * z - w * x)],
                         [s * (x * z - w * y), s * (y * z + w * x), 1 - s * (x * x + y * y)]])
    w, x, y, z = np.moveaxis(q, -1, 0)
    s = 2.0 / np.sum(q * q, axis=-1)
    return np.stack([
        np.stack([1 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y)], axis=-1),
        np.stack([s * (x * y + w * z), 1 - s * (x * x + z * z), s * (y * z - w * x)], axis=-1),
        np.stack([s * (x * z - w * y), s * (y * z + w * x), 1 - s * (x * x + y * y)], axis=-1),
    ], axis=-2)


def quat_from_matrix(R) -> np.ndarray:
    """Unit quaternions [w, x, y, z] (..., 4) of rotation matrices (..., 3, 3).

    scipy ``Rotation.from_matrix``: a matrix that is not exactly orthonormal (or is scaled) is
    first replaced by its nearest rotation; then Shepperd's method (divide by the largest of
    4w^2 = 1 + tr, 4x^2 = 1 - tr + 2 R_00, ...), that largest component made positive."""
    R = np.asarray(R, dtype=float)
    if R.ndim < 2 or R.shape[-2:] != (3, 3):
        raise ValueError(f"quat_from_matrix: expected rotation matrices (..., 3, 3), got shape {R.shape}")
    if R.shape == (3, 3) and np.abs(R @ R.T - _I3).max() < 1e-9 and np.linalg.det(R) > 0.0:
        return _shepperd(R.tolist())  # one rotation (per-frame callers): scalar math, same result
    q = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat(scalar_first=True)
    return q.reshape(R.shape[:-2] + (4,))


def quat_from_yaw(delta) -> np.ndarray:
    """Rotations about z by angles delta (...) rad: [cos(d/2), 0, 0, sin(d/2)] (..., 4)."""
    d = np.asarray(delta, dtype=float)
    z = np.zeros_like(d)
    return np.stack([np.cos(d / 2), z, z, np.sin(d / 2)], axis=-1)


def quat_yaw(q) -> np.ndarray:
    """Heading (...) rad, in (-pi, pi], of rotations q (..., 4): the z-axis angle of their
    z-y'-x'' Euler decomposition. For a pure rotation about z this is the rotation angle."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


# ----------------------------------------------------------------------------- angles


def wrap_angle(a):
    """Angle(s) rad wrapped into [-pi, pi) (a Python float for a float: the trackers wrap
    one per sample; Python's float modulo is numpy's, the same number)."""
    if type(a) is float:
        return (a + math.pi) % (2 * math.pi) - math.pi
    return (np.asarray(a, dtype=float) + np.pi) % (2 * np.pi) - np.pi
