"""Rigid marker clusters: their pose in every frame, landmarks rebuilt through them, gaps bridged.

A cluster's pose in frame i is the rigid motion (R_i, p_i) that maps the cluster's markers
in the static trial onto the same markers in frame i (least squares over the markers seen,
three or more; Kabsch / Arun et al. 1987): x_i = R_i x_static + p_i. A landmark of the
static trial (an epicondyle, a styloid) rides on its segment's cluster:
l_i = R_i l_static + p_i.

Frames where a cluster has fewer than three markers are gaps: a gap up to ``max_gap_s`` is
bridged by a cubic spline through the frames around it; a longer one is refused, naming the
file, the cluster's markers and the frames.
"""
from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from tracking.sim.mocap.trajectories import MarkerTrajectories


def rigid_fit(model: np.ndarray, points: np.ndarray, pivot: tuple[np.ndarray, np.ndarray] | None = None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per frame, the rigid motion from ``model`` (M, 3) to ``points`` (F, M, 3; NaN = unseen).

    pivot: (x_static (3,), x (F, 3)): a point the motion must carry exactly from its
    static-trial position to its trajectory (a joint centre known from another segment);
    the rotation is then the least-squares one about it (Kabsch with the centroids replaced
    by the pivot: a segment that turns about the joint). Returns R (F, 3, 3), p (F, 3) with
    points ~= R model + p, and seen (F,) bool: three or more markers seen (elsewhere R, p
    are NaN)."""
    model = np.asarray(model, dtype=float)
    pts = np.asarray(points, dtype=float)
    w = np.all(np.isfinite(pts), axis=-1).astype(float)  # (F, M)
    n = w.sum(axis=1)
    seen = n >= 3
    safe = np.where(w[..., None] > 0, pts, 0.0)
    nn = np.maximum(n, 1.0)[:, None]
    if pivot is None:
        c_pts = (w[..., None] * safe).sum(axis=1) / nn
        c_mod = (w @ model) / nn
    else:
        c_mod = np.broadcast_to(np.asarray(pivot[0], dtype=float), (len(pts), 3))
        c_pts = np.asarray(pivot[1], dtype=float)
    a = (model[None] - c_mod[:, None]) * w[..., None]
    b = (safe - c_pts[:, None]) * w[..., None]
    h = np.einsum("fmi,fmj->fij", a, b)  # sum over markers of model x point^T
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(np.swapaxes(vt, 1, 2) @ np.swapaxes(u, 1, 2)))
    fix = np.ones((len(pts), 3))
    fix[:, 2] = d
    rot = np.swapaxes(vt, 1, 2) @ (fix[:, :, None] * np.swapaxes(u, 1, 2))
    p = c_pts - np.einsum("fij,fj->fi", rot, c_mod)
    rot[~seen] = np.nan
    p[~seen] = np.nan
    return rot, p, seen


def apply_pose(rot: np.ndarray, p: np.ndarray, x_static: np.ndarray) -> np.ndarray:
    """(F, 3): the static-trial point(s) x_static (3,) carried by the poses (F, 3, 3), (F, 3)."""
    return np.einsum("fij,j->fi", rot, np.asarray(x_static, dtype=float)) + p


def gaps(seen: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) frame ranges where ``seen`` (F,) is False."""
    edges = np.diff(np.concatenate([[0], (~seen).astype(int), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()))


def bridge(values: np.ndarray, seen: np.ndarray, rate_hz: float, max_gap_s: float, what: str) -> np.ndarray:
    """``values`` (F, ...) with the frames not ``seen`` filled by a cubic spline through the
    seen frames; raises ValueError naming ``what`` when a gap is longer than ``max_gap_s``
    or touches the first or last frame."""
    seen = np.asarray(seen, dtype=bool)
    if seen.all():
        return values
    n = len(seen)
    for i, j in gaps(seen):
        if i == 0 or j == n or (j - i) / rate_hz > max_gap_s:
            where = "at the start" if i == 0 else "at the end" if j == n else "in the middle"
            raise ValueError(f"{what}: unseen in frames {i + 1}-{j} ({(j - i) / rate_hz:.2f} s {where}); "
                             f"at most {max_gap_s:g} s between seen frames can be bridged")
    t = np.arange(n)
    out = np.array(values, dtype=float, copy=True)
    flat = out.reshape(n, -1)
    flat[~seen] = CubicSpline(t[seen], flat[seen], axis=0)(t[~seen])
    return out


def cluster_pose(trial: MarkerTrajectories, static: MarkerTrajectories, markers: tuple[str, ...],
                 max_gap_s: float, what: str, pivot: tuple[np.ndarray, np.ndarray] | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The cluster's pose (F, 3, 3), (F, 3) in every frame of ``trial``, relative to
    ``static`` (the static trial's mean marker positions), gaps bridged; with ``pivot``
    (``rigid_fit``) the pose that turns about that point."""
    model = np.nanmean(np.stack([static.marker(m) for m in markers], axis=1), axis=0)
    if not np.all(np.isfinite(model)):
        bad = [m for m, row in zip(markers, model) if not np.all(np.isfinite(row))]
        raise ValueError(f"{static.source}: static trial: markers {bad} of the {what} are never seen")
    pts = np.stack([trial.marker(m) for m in markers], axis=1)
    rot, p, seen = rigid_fit(model, pts, pivot)
    for i, j in gaps(seen):
        if i == 0 or j == len(seen) or (j - i) / trial.rate_hz > max_gap_s:
            unseen = [m for k, m in enumerate(markers) if not np.isfinite(pts[i:j, k]).all()]
            raise ValueError(f"{trial.source}: {what} ({', '.join(markers)}): marker(s) {', '.join(unseen)} unseen "
                             f"in frames {i + 1}-{j} ({(j - i) / trial.rate_hz:.2f} s), fewer than 3 of the cluster "
                             f"seen; at most {max_gap_s:g} s can be bridged")
    label = f"{trial.source}: {what} ({', '.join(markers)}; fewer than 3 seen)"
    p = bridge(p, seen, trial.rate_hz, max_gap_s, label)
    rot = bridge(rot, seen, trial.rate_hz, max_gap_s, label)
    if not seen.all():  # a spline through rotation matrices is not one: project back onto SO(3)
        u, _, vt = np.linalg.svd(rot[~seen])
        rot[~seen] = u @ vt
    return rot, p


def static_point(static: MarkerTrajectories, marker: str) -> np.ndarray:
    """(3,) m: a landmark's mean position over the static trial."""
    x = static.marker(marker)
    if not np.isfinite(x).all(axis=1).any():
        raise ValueError(f"{static.source}: static trial: landmark {marker!r} is never seen")
    return np.nanmean(x, axis=0)
