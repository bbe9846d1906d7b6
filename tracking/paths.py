"""Exercise path geometry: pure, vectorised curves in the robot frame R.

A path is a horizontal curve at height ``centre[2]`` traced by the palm centre. Its
parameter is the *phase* in cycles: ``point_at(phase)`` is periodic with period 1 (one
motion cycle) for the closed paths; the timing along the curve is part of the path (the
hand slows into the rectangle's corners: minimum-jerk per edge), so ``point_at(phi(t))``
is C2 in time for a C2 phase phi(t).

Shapes are defined for a right arm in *table coordinates* (u to the right, v forward,
metres, relative to ``centre``); ``side=-1`` mirrors them (u -> -u) for a left arm, which
also mirrors the direction of travel.

- ``RectanglePath``: the edge of a box top, counter-clockwise seen from above (right arm),
  starting at the near corner on the arm side: near-right -> far-right -> far-left ->
  near-left. Each edge is one minimum-jerk stroke (zero velocity and acceleration at the
  corners), edge durations proportional to edge length.
- ``CirclePath``: counter-clockwise from the nearest point, uniform in phase.
- ``FigureEightPath``: lemniscate of Gerono u = w/2 sin(2 pi phi), v = d/2 sin(4 pi phi),
  starting at the crossing, arm-side lobe first.
- ``ReachingPath``: centre-out reaching; cycle k goes from the centre to target
  ``k mod n`` and back (minimum-jerk out, minimum-jerk back), targets on a circle.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def minimum_jerk(tau: np.ndarray) -> np.ndarray:
    """Minimum-jerk position profile 10 t^3 - 15 t^4 + 6 t^5 on [0, 1] (clipped outside)."""
    t = np.clip(tau, 0.0, 1.0)
    return t**3 * (10.0 + t * (-15.0 + 6.0 * t))


def minimum_jerk_inverse(s: np.ndarray) -> np.ndarray:
    """tau in [0, 1] with minimum_jerk(tau) = s (vectorised bisection to machine
    precision in s; tau is ill-conditioned at the flat ends, ~1e-5 within 1e-5 of 0 or 1)."""
    s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
    lo, hi = np.zeros_like(s), np.ones_like(s)
    for _ in range(52):  # minimum_jerk is monotone on [0, 1]
        mid = 0.5 * (lo + hi)
        below = minimum_jerk(mid) < s
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    return 0.5 * (lo + hi)


class Path:
    """Base class: a closed horizontal curve at height centre[2], period 1 in phase.

    Subclasses implement ``_local(phase) -> (N, 2)`` in table coordinates (right arm).
    """

    kind = "path"
    samples_per_cycle = 4096
    cyclic = True

    def __init__(self, centre, side: float = 1.0):
        self.centre = np.asarray(centre, dtype=float).reshape(3)
        if side not in (1.0, -1.0, 1, -1):
            raise ValueError(f"path side: expected +1 (right arm) or -1 (left arm), got {side!r}")
        self.side = float(side)
        self._tree = None

    # --- geometry -------------------------------------------------------------------------
    def _local(self, phase: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def point_at(self, phase) -> np.ndarray:
        """(N, 3) palm-centre target in R at ``phase`` (N,) cycles (scalar -> (3,))."""
        ph = np.asarray(phase, dtype=float)
        uv = self._local(np.atleast_1d(ph))
        out = np.empty((uv.shape[0], 3))
        out[:, 0] = self.centre[0] + self.side * uv[:, 0]
        out[:, 1] = self.centre[1] + uv[:, 1]
        out[:, 2] = self.centre[2]
        return out[0] if ph.ndim == 0 else out

    def key_phases(self) -> np.ndarray:
        """Phases within [0, 1) of the path's landmarks (corners, extremes), for placing
        cycle-to-cycle variations."""
        return np.linspace(0.0, 1.0, 8, endpoint=False)

    def _samples(self):
        if self._tree is None:
            ph = np.arange(self.samples_per_cycle + 1) / self.samples_per_cycle
            pts = self.point_at(ph)
            self._ph, self._pts = ph, pts
            self._tree = (cKDTree(pts[:, :2]), cKDTree(pts))
        return self._ph, self._pts

    @property
    def length(self) -> float:
        """Length of one cycle of the curve, m."""
        _, pts = self._samples()
        return float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))

    def _nearest(self, points, planar: bool):
        """(phase (N,), nearest point (N,3)) of the nearest path point, by a dense
        polyline (samples_per_cycle segments) and projection onto adjacent segments."""
        ph, pts = self._samples()
        q = np.atleast_2d(np.asarray(points, dtype=float))
        if q.shape[-1] != 3:
            raise ValueError(f"path points: expected shape (N, 3), got {q.shape}")
        dims = 2 if planar else 3
        tree = self._tree[0] if planar else self._tree[1]
        _, i = tree.query(q[:, :dims])
        m = self.samples_per_cycle
        best_d = np.full(len(q), np.inf)
        best_ph = np.zeros(len(q))
        best_p = np.zeros((len(q), 3))
        for a_idx in ((i - 1) % m, i % m):  # segments [a, a+1] around the nearest sample
            a, b = pts[a_idx], pts[a_idx + 1]
            ab = (b - a)[:, :dims]
            denom = np.maximum(np.sum(ab * ab, axis=1), 1e-300)
            s = np.clip(np.sum((q[:, :dims] - a[:, :dims]) * ab, axis=1) / denom, 0.0, 1.0)
            p = a + s[:, None] * (b - a)
            d = np.linalg.norm((q - p)[:, :dims], axis=1)
            better = d < best_d
            best_d = np.where(better, d, best_d)
            best_ph = np.where(better, ph[a_idx] + s * (ph[a_idx + 1] - ph[a_idx]), best_ph)
            best_p = np.where(better[:, None], p, best_p)
        return best_ph % 1.0, best_p

    def progress(self, points, planar: bool = True) -> np.ndarray:
        """Phase in [0, 1) of the path point nearest to each of ``points`` (N,3), m, R.
        planar: nearest in the horizontal plane (ignores height; for cuff positions)."""
        return self._nearest(points, planar)[0]

    def distance(self, points, planar: bool = False) -> np.ndarray:
        """Distance (N,) m of each of ``points`` (N,3) from the path curve (3-D, or
        horizontal with planar=True)."""
        q = np.atleast_2d(np.asarray(points, dtype=float))
        _, p = self._nearest(q, planar)
        diff = q - p
        if planar:
            diff = diff[:, :2]
        return np.linalg.norm(diff, axis=1)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(min (3,), max (3,)) corners of the path's bounding box, m, R."""
        _, pts = self._samples()
        return pts.min(axis=0), pts.max(axis=0)

    def polyline(self, n: int = 64) -> np.ndarray:
        """(n+1, 3) points along one cycle (for drawing)."""
        return self.point_at(np.linspace(0.0, 1.0, n + 1))


class RectanglePath(Path):
    """Counter-clockwise rectangle (right arm) of ``width`` (x) by ``depth`` (y), m."""

    kind = "rectangle"

    def __init__(self, centre, width: float, depth: float, side: float = 1.0):
        super().__init__(centre, side)
        if not (width > 0 and depth > 0):
            raise ValueError(f"rectangle: expected positive width and depth, got {width!r}, {depth!r}")
        self.width, self.depth = float(width), float(depth)
        w, d = 0.5 * self.width, 0.5 * self.depth
        # near-right, far-right, far-left, near-left (table coordinates, right arm)
        self.corners_local = np.array([[w, -d], [w, d], [-w, d], [-w, -d]])
        edges = np.linalg.norm(np.roll(self.corners_local, -1, axis=0) - self.corners_local, axis=1)
        self._edge_start = np.concatenate([[0.0], np.cumsum(edges)[:-1]]) / edges.sum()
        self._edge_share = edges / edges.sum()

    def corner_phases(self) -> np.ndarray:
        """(4,) phases of the corners, in travel order (starting at 0)."""
        return self._edge_start.copy()

    def corners(self) -> np.ndarray:
        """(4, 3) corners in R in travel order."""
        return self.point_at(self._edge_start)

    def key_phases(self) -> np.ndarray:
        mids = self._edge_start + 0.5 * self._edge_share
        return np.sort(np.concatenate([self._edge_start, mids]))

    def _local(self, phase):
        f = np.mod(phase, 1.0)
        k = np.clip(np.searchsorted(self._edge_start, f, side="right") - 1, 0, 3)
        tau = (f - self._edge_start[k]) / self._edge_share[k]
        a = self.corners_local[k]
        b = self.corners_local[(k + 1) % 4]
        return a + minimum_jerk(tau)[:, None] * (b - a)


class CirclePath(Path):
    """Counter-clockwise circle (right arm) of ``radius`` m, starting at its nearest point."""

    kind = "circle"

    def __init__(self, centre, radius: float, side: float = 1.0):
        super().__init__(centre, side)
        if not radius > 0:
            raise ValueError(f"circle: expected a positive radius, got {radius!r}")
        self.radius = float(radius)

    def _local(self, phase):
        a = 2.0 * np.pi * phase - 0.5 * np.pi
        return self.radius * np.stack([np.cos(a), np.sin(a)], axis=-1)

    def key_phases(self) -> np.ndarray:
        return np.linspace(0.0, 1.0, 8, endpoint=False)

    def _nearest(self, points, planar: bool):
        """Exact: the nearest circle point lies along the horizontal ray from the centre."""
        q = np.atleast_2d(np.asarray(points, dtype=float))
        if q.shape[-1] != 3:
            raise ValueError(f"path points: expected shape (N, 3), got {q.shape}")
        u = self.side * (q[:, 0] - self.centre[0])
        v = q[:, 1] - self.centre[1]
        phase = ((np.arctan2(v, u) + 0.5 * np.pi) / (2.0 * np.pi)) % 1.0
        return phase, self.point_at(phase)

    @property
    def length(self) -> float:
        return 2.0 * np.pi * self.radius


class FigureEightPath(Path):
    """Lemniscate of Gerono of full extents ``width`` (x) and ``depth`` (y), m."""

    kind = "figure8"

    def __init__(self, centre, width: float, depth: float, side: float = 1.0):
        super().__init__(centre, side)
        if not (width > 0 and depth > 0):
            raise ValueError(f"figure8: expected positive width and depth, got {width!r}, {depth!r}")
        self.width, self.depth = float(width), float(depth)

    def _local(self, phase):
        a = 2.0 * np.pi * phase
        return np.stack([0.5 * self.width * np.sin(a), 0.5 * self.depth * np.sin(2.0 * a)], axis=-1)


class ReachingPath(Path):
    """Centre-out reaching to ``n_targets`` targets at ``radius`` m around the centre,
    first target at ``first_angle`` rad (0 = to the arm side, pi/2 = forward), then
    counter-clockwise (right arm). One cycle = out to one target and back; target of cycle k
    is k mod n (period n cycles)."""

    kind = "reaching"
    cyclic = False

    def __init__(self, centre, radius: float, n_targets: int = 8, first_angle: float = 0.5 * np.pi,
                 side: float = 1.0):
        super().__init__(centre, side)
        if not radius > 0 or int(n_targets) < 1:
            raise ValueError(f"reaching: expected radius > 0 and n_targets >= 1, got {radius!r}, {n_targets!r}")
        self.radius, self.n_targets = float(radius), int(n_targets)
        ang = first_angle + 2.0 * np.pi * np.arange(self.n_targets) / self.n_targets
        self.targets_local = self.radius * np.stack([np.cos(ang), np.sin(ang)], axis=-1)

    def targets(self) -> np.ndarray:
        """(n, 3) target positions in R."""
        t = self.targets_local
        return np.stack([self.centre[0] + self.side * t[:, 0], self.centre[1] + t[:, 1],
                         np.full(len(t), self.centre[2])], axis=-1)

    def _local(self, phase):
        k = np.floor(phase).astype(int) % self.n_targets
        tau = phase - np.floor(phase)
        s = np.where(tau < 0.5, minimum_jerk(2.0 * tau), minimum_jerk(2.0 - 2.0 * tau))
        return s[:, None] * self.targets_local[k]

    def key_phases(self) -> np.ndarray:
        return np.array([0.0, 0.25, 0.5, 0.75])

    @property
    def length(self) -> float:
        """Length of one cycle (out and back), m."""
        return 2.0 * self.radius

    def _nearest(self, points, planar: bool):
        """Nearest point on the star of reach segments; phase in [0, 0.5] (the outward
        half of the cycle: out and back coincide)."""
        q = np.atleast_2d(np.asarray(points, dtype=float))
        if q.shape[-1] != 3:
            raise ValueError(f"path points: expected shape (N, 3), got {q.shape}")
        dims = 2 if planar else 3
        c = self.centre
        tg = self.targets()
        best_d = np.full(len(q), np.inf)
        best_s = np.zeros(len(q))
        best_p = np.zeros((len(q), 3))
        for j in range(self.n_targets):
            ab = (tg[j] - c)[:dims]
            s = np.clip((q[:, :dims] - c[:dims]) @ ab / (ab @ ab), 0.0, 1.0)
            p = c + s[:, None] * (tg[j] - c)
            d = np.linalg.norm((q - p)[:, :dims], axis=1)
            better = d < best_d
            best_d, best_s = np.where(better, d, best_d), np.where(better, s, best_s)
            best_p = np.where(better[:, None], p, best_p)
        return 0.5 * minimum_jerk_inverse(best_s), best_p

    def target_index(self, points, planar: bool = True) -> np.ndarray:
        """Index (N,) of the reach segment nearest to each point."""
        q = np.atleast_2d(np.asarray(points, dtype=float))
        dims = 2 if planar else 3
        tg = self.targets()
        c = self.centre
        ds = []
        for j in range(self.n_targets):
            ab = (tg[j] - c)[:dims]
            s = np.clip((q[:, :dims] - c[:dims]) @ ab / (ab @ ab), 0.0, 1.0)
            ds.append(np.linalg.norm((q - (c + s[:, None] * (tg[j] - c)))[:, :dims], axis=1))
        return np.argmin(np.stack(ds, axis=1), axis=1)

    def bounds(self):
        pts = np.vstack([self.targets(), self.centre[None]])
        return pts.min(axis=0), pts.max(axis=0)

    def polyline(self, n: int = 64) -> np.ndarray:
        """Centre -> target -> centre for every target (for drawing)."""
        pts = [self.centre]
        for t in self.targets():
            pts += [t, self.centre]
        return np.array(pts)
