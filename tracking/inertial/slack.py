"""Rope-slack detection for an end-effector (cable) robot.

Both cuffs sit on the rigid forearm, so the distance between the wrist cuff and the
proximal cuff is nearly constant. A slack rope pays out more length than the cuff's true
distance from the outlet, which moves the computed cuff along the rope (and the elbow of
Eq. 13 with it): the cuff distance changes. A robot sample whose cuff distance deviates
from the running median of the accepted samples' distances by more than the threshold
max(``tolerance_m`` (1.5 cm), ``n_sigma`` (4) robust standard deviations of those distances,
1.4826 MAD) is flagged ``rope_slack`` and must not be used for the elbow or the heading.
(The robust spread keeps a robot with noisy deflection sensors, whose cuff distance scatters
by ~0.5 cm, from being flagged all the time.)

The running median and spread are those of the last ``history`` accepted distances,
recomputed every ``every`` samples (cheap at 25 Hz). The check starts once ``min_samples`` distances
are known. A deviation that persists for ``accept_after_s`` (the cuffs were re-strapped)
becomes the new reference.
"""
from __future__ import annotations

import math

import numpy as np


def cuff_distance(wrist_cuff: np.ndarray, proximal_cuff: np.ndarray) -> float:
    """Distance between the two cuffs, m (positions (3,) m in the robot frame)."""
    dx, dy, dz = (float(w) - float(p) for w, p in zip(wrist_cuff, proximal_cuff))
    return math.sqrt(dx * dx + dy * dy + dz * dz)


class RopeSlackDetector:
    """``check(t, wrist_cuff, proximal_cuff)`` -> True when the sample is slack (reject it)."""

    def __init__(self, tolerance_m: float = 0.015, history: int = 125, every: int = 25, min_samples: int = 25,
                 accept_after_s: float = 5.0, n_sigma: float = 4.0):
        if not (tolerance_m > 0 and history >= min_samples >= 1 and every >= 1):
            raise ValueError("RopeSlackDetector: expected tolerance_m > 0 and history >= min_samples >= 1")
        self.tolerance_m = float(tolerance_m)
        self.accept_after_s = float(accept_after_s)
        self.n_sigma = float(n_sigma)
        self.every = int(every)
        self.min_samples = int(min_samples)
        self._d = np.zeros(int(history))
        self.rejected = 0  # samples flagged so far
        self.reset()

    def reset(self) -> None:
        self._n = 0  # distances stored
        self._since = 0  # accepted since the median was computed
        self.median: float | None = None
        self.threshold = self.tolerance_m
        self._slack_since: float | None = None

    def _store(self, d: float) -> None:
        self._d[self._n % len(self._d)] = d
        self._n += 1
        self._since += 1
        if self._n >= self.min_samples and (self.median is None or self._since >= self.every):
            d = self._d[:min(self._n, len(self._d))]
            self.median = float(np.median(d))
            sigma = 1.4826 * float(np.median(np.abs(d - self.median)))
            self.threshold = max(self.tolerance_m, self.n_sigma * sigma)
            self._since = 0

    def check(self, t: float, wrist_cuff: np.ndarray, proximal_cuff: np.ndarray) -> bool:
        d = cuff_distance(wrist_cuff, proximal_cuff)
        if self.median is not None and abs(d - self.median) > self.threshold:
            if self._slack_since is None:
                self._slack_since = t
            if t - self._slack_since < self.accept_after_s:
                self.rejected += 1
                return True
            self.reset()  # a lasting change of the cuff distance: the new distance is the reference
        self._slack_since = None
        self._store(d)
        return False
