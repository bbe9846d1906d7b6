"""Considerable motion (Passon et al. 2020, section 3.2.2): a sub-window of the heading
window moves when the robot's elbow positions fit in no sphere of the given diameter
(exactly: the smallest enclosing sphere, Welzl's algorithm after cheap bounds)."""
from __future__ import annotations

import math

import numpy as np
from scipy.spatial import ConvexHull, QhullError
from scipy.spatial.distance import pdist


def _ball_through(pts: np.ndarray) -> tuple[np.ndarray, float]:
    """Smallest sphere (centre, squared radius) with the 1-4 points ``pts`` (k, 3) on its
    surface: centre c = p0 + sum_j l_j (p_j - p0) in their affine hull, where
    2 (p_j - p0) . (c - p0) = |p_j - p0|^2 gives G l = diag(G) / 2 (G the Gram matrix)."""
    p0 = pts[0]
    if len(pts) == 1:
        return p0, 0.0
    A = pts[1:] - p0
    G = A @ A.T
    lam = np.linalg.lstsq(G, 0.5 * np.diag(G), rcond=None)[0]  # degenerate (collinear) sets too
    c = p0 + lam @ A
    return c, float(np.max(np.sum((pts - c) ** 2, axis=1)))


def enclosing_radius(points: np.ndarray) -> float:
    """Radius (m) of the smallest sphere that contains all ``points`` (N, 3) (section 3.2.2:
    "the elbow remains within a sphere of ten-centimeters diameter"), exactly, by Welzl's
    incremental algorithm: for each point outside the current ball, the smallest ball of
    the points before it with that point on the surface (at most 4 surface points). The
    search for the next point outside is vectorised; a fixed permutation gives the
    expected linear time deterministically."""
    P = np.asarray(points, dtype=float)
    if len(P) == 0:
        return 0.0
    P = P[np.random.default_rng(0).permutation(len(P))]

    def ball(n: int, surface: list[int]) -> tuple[np.ndarray, float]:
        """Smallest ball of P[:n] with the points ``surface`` on its surface."""
        if surface:
            c, r2 = _ball_through(P[surface])
            i = 0
        else:
            c, r2, i = P[0], 0.0, 1
        if len(surface) == 4:
            return c, r2
        while i < n:
            outside = np.flatnonzero(np.sum((P[i:n] - c) ** 2, axis=1) > r2 * (1 + 1e-12) + 1e-18)
            if not len(outside):
                break
            i += int(outside[0])
            c, r2 = ball(i, surface + [i])
            i += 1
        return c, r2

    return math.sqrt(ball(len(P), [])[1])


def leaves_sphere(points: np.ndarray, diameter: float) -> bool:
    """Whether ``points`` (N, 3) do NOT fit in any sphere of ``diameter`` (m). Bounds first:
    the enclosing radius r lies between half the set's diameter D (largest pairwise
    distance) and the radius around the mean, and below sqrt(3/8) D (Jung's theorem);
    the exact radius (``enclosing_radius`` on the convex hull's vertices) only between."""
    P = np.asarray(points, dtype=float)
    if len(P) < 2:
        return False
    R = diameter / 2
    if float(np.max(np.linalg.norm(P - P.mean(axis=0), axis=1))) <= R:
        return False
    if float(np.max(np.ptp(P, axis=0))) > diameter:  # D >= the extent along any axis
        return True
    D = float(np.max(pdist(P)))
    if D / 2 > R:
        return True
    if math.sqrt(3.0 / 8.0) * D <= R:
        return False
    try:
        P = P[ConvexHull(P).vertices]
    except QhullError:  # flat or degenerate sets: all points
        pass
    return enclosing_radius(P) > R


def moving_subwindows(t: np.ndarray, p: np.ndarray, t_end: float, n_sub: int, sub_s: float,
                      diameter: float) -> np.ndarray:
    """Per sub-window (oldest first), whether the joint has considerable motion: it leaves
    every sphere of ``diameter`` (m), i.e. its positions do not fit in one (section 3.2.2).
    Sub-windows are ``sub_s`` long and end at t_end. t (N,), p (N, 3) -> (n_sub,) bool."""
    out = np.zeros(n_sub, dtype=bool)
    edges = t_end - sub_s * np.arange(n_sub, -1, -1)
    idx = np.searchsorted(t, edges, side="right")
    for k in range(n_sub):
        out[k] = leaves_sphere(p[idx[k]:idx[k + 1]], diameter)
    return out
