"""Least-squares rigid fit of a model point set to measured points (Kabsch), used by the
improved marker detector for the four disk centres of a marker.

``kabsch`` is the textbook SVD solution with the det = +1 correction. The markers' model
is planar (z = 0), for which ``_kabsch_planar`` gives the same rotation in closed form.
"""
from __future__ import annotations

import math

import numpy as np


def kabsch(model: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares rigid fit: T (4, 4) minimising sum ||T model_j - points_j||^2, and the
    RMS residual (m). model, points: (n, 3), m. A planar model (z = 0, the markers') takes
    the closed form of ``_kabsch_planar``; otherwise SVD with the det = +1 correction."""
    if not model[:, 2].any():
        fit = _kabsch_planar(model, points)
        if fit is not None:
            return fit
    n = len(points)
    mc, pc = np.add.reduce(model, 0) / n, np.add.reduce(points, 0) / n  # = .mean(0)
    H = (model - mc).T @ (points - pc)
    U, _, Vt = np.linalg.svd(H.T)
    R = U @ Vt
    if _det3(R.tolist()) < 0:  # nearest rotation, det = +1
        R = (U * np.array([1.0, 1.0, -1.0])) @ Vt
    t = pc - R @ mc
    res = points - (model @ R.T + t)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T, math.sqrt(float(np.sum(res * res)) / n)


# Why scalar Python arithmetic below, not numpy: the fit runs once per marker per camera
# frame on four points, where the per-call overhead of numpy and of LAPACK's SVD costs more
# than the arithmetic; tests/test_speed_equivalence.py checks it against the SVD (1e-12).
def _kabsch_planar(model: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, float] | None:
    """``kabsch`` for a model in its z = 0 plane, in closed form (no LAPACK call).

    With centred model points m_j = (u_j, v_j) and centred points d_j (3,), the fit
    maximises tr(R2^T A), A = sum_j d_j m_j^T (3, 2), over the first two columns R2 of R:
    R2 = A S^-1/2 with S = A^T A (2, 2), the polar factor of A, where the 2x2 square root is
    sqrt(S) = (S + sqrt(det S) I) / sqrt(tr S + 2 sqrt(det S)); then r3 = r1 x r2 (det +1:
    the rotation SVD gives with its det correction). Returns (T (4, 4), RMS residual m), or
    None for a degenerate (collinear) configuration, left to the SVD."""
    n = len(points)
    M, P = np.asarray(model, float).tolist(), np.asarray(points, float).tolist()
    # centroids
    mx, my = sum(m[0] for m in M) / n, sum(m[1] for m in M) / n
    pc = [sum(p[k] for p in P) / n for k in range(3)]
    # A = sum_j d_j m_j^T, rows k = 0..2, columns (u, v)
    A = [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]
    for m, p in zip(M, P):
        u, v = m[0] - mx, m[1] - my
        for k in range(3):
            d = p[k] - pc[k]
            A[k][0] += d * u
            A[k][1] += d * v
    # S = A^T A
    s11 = A[0][0] * A[0][0] + A[1][0] * A[1][0] + A[2][0] * A[2][0]
    s12 = A[0][0] * A[0][1] + A[1][0] * A[1][1] + A[2][0] * A[2][1]
    s22 = A[0][1] * A[0][1] + A[1][1] * A[1][1] + A[2][1] * A[2][1]
    det, tr = s11 * s22 - s12 * s12, s11 + s22
    if not det > 1e-12 * tr * tr:
        return None
    # S^-1/2 = c adj(S + sqrt(det S) I), c = sqrt(tr S + 2 sqrt(det S)) / det(S + sqrt(det S) I)
    sd = math.sqrt(det)
    q11, q22 = s11 + sd, s22 + sd
    c = math.sqrt(tr + 2.0 * sd) / (q11 * q22 - s12 * s12)
    i11, i12, i22 = c * q22, -c * s12, c * q11
    # R = [r1 r2 r3]: R2 = A S^-1/2, r3 = r1 x r2
    r1 = [a[0] * i11 + a[1] * i12 for a in A]
    r2 = [a[0] * i12 + a[1] * i22 for a in A]
    r3 = [r1[1] * r2[2] - r1[2] * r2[1], r1[2] * r2[0] - r1[0] * r2[2], r1[0] * r2[1] - r1[1] * r2[0]]
    # t = pc - R mc (mc has z = 0), and the residual
    t = [pc[k] - (r1[k] * mx + r2[k] * my) for k in range(3)]
    ss = 0.0
    for m, p in zip(M, P):
        for k in range(3):
            e = p[k] - (r1[k] * m[0] + r2[k] * m[1] + t[k])
            ss += e * e
    T = np.array([[r1[0], r2[0], r3[0], t[0]], [r1[1], r2[1], r3[1], t[1]], [r1[2], r2[2], r3[2], t[2]],
                  [0.0, 0.0, 0.0, 1.0]])
    return T, math.sqrt(ss / n)


def _det3(M: list) -> float:
    """Determinant of a 3x3 matrix given as nested lists (scalar arithmetic)."""
    (a, b, c), (d, e, f), (g, h, i) = M
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
