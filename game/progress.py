"""Online progress along the exercise path, robust to where ``Path.progress`` is ambiguous.

The compensation judge segments cycles from the hand's progress (phase) along the path
(``tracking.compensation.CycleJudge`` takes a ``progress`` callable). The plain nearest
point (``Path.progress``) is ambiguous where a path crosses itself (the figure eight's
centre: both branches are equally near) and, for centre-out reaching, maps distance to
phase through the minimum-jerk profile, so the home zone shrinks to a few millimetres.
These stateful callables fix both:

- ``ContinuousProgress`` (closed paths): the nearest point is searched only within
  +-``window`` cycles of the previous phase (the hand moves continuously), falling back to
  the global nearest point at the start and when the hand is far from the path.
- ``ReachProgress`` (reaching): the phase grows linearly with the distance from the
  centre along the nearest target ray: 0 inside the home zone (``home`` x radius), 0.5 at
  ``reach`` x radius and beyond (the outward half of the cycle, as ``ReachingPath``).

Positions (N, 3) m in the robot frame; phases in cycles.
"""
from __future__ import annotations

import numpy as np


class ContinuousProgress:
    def __init__(self, path, window: float = 0.12, grid: int = 121, lost_m: float = 0.10):
        self.path = path
        self.window = window
        self.offsets = np.linspace(-window, window, grid)
        self.lost_m = lost_m
        self.last: float | None = None

    def __call__(self, points: np.ndarray) -> np.ndarray:
        q = np.atleast_2d(np.asarray(points, dtype=float))
        out = np.empty(len(q))
        for i, p in enumerate(q):  # one point per call online; small loop for batches
            out[i] = self._one(p)
        return out

    def _one(self, p: np.ndarray) -> float:
        if self.last is not None:
            cand = (self.last + self.offsets) % 1.0
            pts = self.path.point_at(cand)
            d = np.hypot(pts[:, 0] - p[0], pts[:, 1] - p[1])
            k = int(np.argmin(d))
            if d[k] <= self.lost_m:
                self.last = float(cand[k])
                return self.last
        self.last = float(self.path.progress(p.reshape(1, 3))[0])
        return self.last


class ReachProgress:
    def __init__(self, path, home: float = 0.15, reach: float = 0.85):
        self.path = path
        self.home, self.reach = home, reach

    def __call__(self, points: np.ndarray) -> np.ndarray:
        q = np.atleast_2d(np.asarray(points, dtype=float))
        c = self.path.centre
        tg = self.path.targets()
        rays = tg[:, :2] - c[:2]  # (n, 2)
        rel = q[:, :2] - c[:2]  # (N, 2)
        s = np.clip(rel @ rays.T / np.sum(rays * rays, axis=1), 0.0, 1.0)  # (N, n) fraction along each ray
        foot = s[:, :, None] * rays[None]  # (N, n, 2)
        dist = np.linalg.norm(rel[:, None, :] - foot, axis=2)
        best = s[np.arange(len(q)), np.argmin(dist, axis=1)]
        return 0.5 * np.clip((best - self.home) / (self.reach - self.home), 0.0, 1.0)


def progress_for(path):
    """The progress callable for a path of ``tracking.paths``."""
    return ReachProgress(path) if not getattr(path, "cyclic", True) else ContinuousProgress(path)
