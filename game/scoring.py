"""Scores of one motion cycle: path accuracy, pace, smoothness (normalised jerk).

Pure functions of arrays. Units: t in s, positions in m (any fixed frame).
Scores are 0..1 (1 = best); the cycle score is 0..100 points.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.signal import savgol_filter

JERK_RATE_HZ = 50.0  # uniform resampling rate for the jerk estimate
JERK_WINDOW_S = 0.8  # Savitzky-Golay window: 5th-order polynomial (exact for minimum-jerk strokes),
#                     long enough to average out 25 Hz cuff noise and ~2 Hz rope oscillation
MIN_JERK_NJ = math.sqrt(360.0)  # normalised jerk of a minimum-jerk point-to-point stroke

WEIGHTS = {"accuracy": 0.5, "pace": 0.25, "smoothness": 0.25}
COMPENSATORY_FACTOR = 0.5  # a compensatory cycle earns half its points


def path_accuracy(distance: np.ndarray, band: float) -> tuple[float, float]:
    """(mean distance m, share of samples within the band 0..1) of hand-to-path distances."""
    d = np.asarray(distance, dtype=float)
    d = d[np.isfinite(d)]
    if d.size == 0:
        return math.nan, 0.0
    return float(d.mean()), float(np.mean(d <= band))


def pace_score(duration: float, target: float) -> float:
    """1 at the target cycle duration, falling linearly in log ratio to 0 at twice or half."""
    if not (duration > 0 and target > 0):
        return 0.0
    return float(np.clip(1.0 - abs(math.log(duration / target)) / math.log(2.0), 0.0, 1.0))


def normalized_jerk(t: np.ndarray, pos: np.ndarray) -> float:
    """Dimensionless normalised jerk sqrt(T^5 / (2 L^2) * integral |d3x/dt3|^2 dt)
    (Teulings et al. 1997) of a trajectory pos (N, D) at times t (N,).

    Resampled uniformly at JERK_RATE_HZ and differentiated with a 5th-order
    Savitzky-Golay filter. A minimum-jerk stroke gives sqrt(360) = 18.97 whatever its
    length and duration. NaN when the trajectory is too short.
    """
    t = np.asarray(t, dtype=float)
    pos = np.asarray(pos, dtype=float).reshape(len(t), -1)
    duration = t[-1] - t[0] if len(t) else 0.0
    n = int(round(duration * JERK_RATE_HZ)) + 1
    window = int(round(JERK_WINDOW_S * JERK_RATE_HZ)) | 1
    if n < window + 2:
        return math.nan
    tu = np.linspace(t[0], t[-1], n)
    dt = tu[1] - tu[0]
    xu = np.column_stack([np.interp(tu, t, pos[:, k]) for k in range(pos.shape[1])])
    jerk = savgol_filter(xu, window, 5, deriv=3, delta=dt, axis=0, mode="interp")
    length = float(np.sum(np.linalg.norm(np.diff(xu, axis=0), axis=1)))
    if length <= 0:
        return math.nan
    integral = float(np.trapezoid(np.sum(jerk**2, axis=1), dx=dt))
    return math.sqrt(0.5 * integral * duration**5 / length**2)


def smoothness_score(nj: float, nj_reference: float) -> float:
    """1 when the normalised jerk is at most the reference (the level's ideal
    trajectory), falling as reference / nj above it."""
    if not (math.isfinite(nj) and nj > 0):
        return 0.0
    return float(min(1.0, nj_reference / nj))


def cycle_points(accuracy: float, pace: float, smoothness: float, proper: bool) -> int:
    """Points 0..100 for one cycle: weighted scores, halved for a compensatory cycle."""
    s = WEIGHTS["accuracy"] * accuracy + WEIGHTS["pace"] * pace + WEIGHTS["smoothness"] * smoothness
    return int(round(100.0 * s * (1.0 if proper else COMPENSATORY_FACTOR)))
