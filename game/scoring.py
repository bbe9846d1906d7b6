"""Scores of one motion cycle: path accuracy, pace, smoothness (spectral arc length).

Smoothness is the spectral arc length SPARC (Balasubramanian et al. 2012, 2015) of the
hand's speed profile, after a zero-phase low-pass (``SMOOTH_CUTOFF_HZ``) of the hand
trajectory: the cuffs' measurement noise and rope jitter lie above it, voluntary hand
motion below. The score compares it with the SPARC of the level's ideal trajectory at
the level's pace, processed the same way, so proper cycles of every level score alike.
The normalised jerk (Teulings) is still computed for the record; it is dominated by
the remaining noise (hundreds for a measured hand against ~28 for an ideal circle) and
is not used for the score.

Pure functions of arrays. Units: t in s, positions in m (any fixed frame).
Scores are 0..1 (1 = best); the cycle score is 0..100 points, none for a compensatory cycle.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.signal import butter, filtfilt, savgol_filter

JERK_RATE_HZ = 50.0  # uniform resampling rate for the jerk estimate
JERK_WINDOW_S = 0.8  # Savitzky-Golay window: 5th-order polynomial (exact for minimum-jerk strokes),
#                     long enough to average out 25 Hz cuff noise and ~2 Hz rope oscillation
SMOOTH_CUTOFF_HZ = 2.0  # zero-phase Butterworth (2nd order, run forward and back) on the hand trajectory
SPARC_MAX_HZ = 10.0  # SPARC: highest frequency considered (Balasubramanian 2015: 10 Hz for hand motion)
SPARC_AMP_TH = 0.05  # SPARC: spectrum below this share of its peak is ignored (adaptive cut-off)
SPARC_PAD = 4  # SPARC: zero padding, FFT length = 2^(ceil(log2 N) + pad)
MIN_JERK_NJ = math.sqrt(360.0)  # normalised jerk of a minimum-jerk point-to-point stroke

WEIGHTS = {"accuracy": 0.5, "pace": 0.25, "smoothness": 0.25}


def path_accuracy(distance: np.ndarray, band: float) -> tuple[float, float]:
    """(mean distance m, accuracy score 0..1) of hand-to-path distances (m) against the
    level's path band (m): the score is 1 - mean distance / band, clipped to 0..1 (1 on
    the path, 0.5 at half the band, 0 at its edge or beyond). Graded, unlike the share
    of samples within the band, which is 100 % for any patient who stays roughly on the path."""
    d = np.asarray(distance, dtype=float)
    d = d[np.isfinite(d)]
    if d.size == 0:
        return math.nan, 0.0
    mean = float(d.mean())
    return mean, float(np.clip(1.0 - mean / band, 0.0, 1.0))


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


def resample_uniform(t: np.ndarray, pos: np.ndarray, rate_hz: float = JERK_RATE_HZ) -> tuple[np.ndarray, np.ndarray]:
    """(tu (M,), xu (M, D)): pos (N, D) at times t (N,) s linearly resampled at rate_hz."""
    t = np.asarray(t, dtype=float)
    pos = np.asarray(pos, dtype=float).reshape(len(t), -1)
    n = int(round((t[-1] - t[0]) * rate_hz)) + 1 if len(t) else 0
    tu = np.linspace(t[0], t[-1], n) if n > 1 else t[:n]
    return tu, np.column_stack([np.interp(tu, t, pos[:, k]) for k in range(pos.shape[1])])


def lowpass(xu: np.ndarray, rate_hz: float, cutoff_hz: float = SMOOTH_CUTOFF_HZ) -> np.ndarray:
    """Zero-phase 2nd-order Butterworth low-pass (filtfilt) of uniformly sampled xu (M, D)
    along axis 0; rate and cut-off in Hz."""
    b, a = butter(2, cutoff_hz / (0.5 * rate_hz))
    return filtfilt(b, a, xu, axis=0)


def sparc(speed: np.ndarray, rate_hz: float, max_hz: float = SPARC_MAX_HZ, amp_th: float = SPARC_AMP_TH,
          pad: int = SPARC_PAD) -> float:
    """Spectral arc length of a speed profile (Balasubramanian et al. 2015, Eq. 4): minus
    the length of the magnitude spectrum |V(f)| / |V(0..)|max plotted against f / f_c,
    f_c = the highest frequency <= max_hz where the spectrum still reaches amp_th (Eq. 5).
    Dimensionless, < 0; closer to 0 is smoother (a single bell-shaped stroke ~ -1.5,
    more sub-movements and tremor lengthen the arc)."""
    v = np.asarray(speed, dtype=float)
    if v.size < 4 or not np.any(v > 0):
        return math.nan
    nfft = int(2 ** (math.ceil(math.log2(v.size)) + pad))
    f = np.fft.rfftfreq(nfft, 1.0 / rate_hz)
    mag = np.abs(np.fft.rfft(v, nfft))
    mag = mag / mag.max()
    sel = f <= max_hz
    f, mag = f[sel], mag[sel]
    above = np.nonzero(mag >= amp_th)[0]
    f, mag = f[: above[-1] + 1], mag[: above[-1] + 1]
    if f.size < 2:
        return math.nan
    fn = f / f[-1]
    return -float(np.sum(np.hypot(np.diff(fn), np.diff(mag))))


def trajectory_sparc(t: np.ndarray, pos: np.ndarray, cutoff_hz: float = SMOOTH_CUTOFF_HZ,
                     rate_hz: float = JERK_RATE_HZ) -> float:
    """SPARC of a trajectory pos (N, D) m at times t (N,) s: resampled uniformly,
    low-passed at cutoff_hz (zero phase), speed by central differences. NaN when too
    short (fewer than about 1 s of samples)."""
    t = np.asarray(t, dtype=float)
    if len(t) < 2 or (t[-1] - t[0]) * rate_hz < 50:
        return math.nan
    tu, xu = resample_uniform(t, pos, rate_hz)
    xs = lowpass(xu, rate_hz, cutoff_hz)
    speed = np.linalg.norm(np.gradient(xs, 1.0 / rate_hz, axis=0), axis=1)
    return sparc(speed, rate_hz)


def smoothness_score(value: float, reference: float) -> float:
    """1 when the cycle's SPARC is at least the reference (the level's ideal trajectory
    at the level's pace), falling as reference / value below it (both < 0). 0 when
    unknown."""
    if not (math.isfinite(value) and value < 0 and math.isfinite(reference) and reference < 0):
        return 0.0
    return float(min(1.0, reference / value))


def cycle_points(accuracy: float, pace: float, smoothness: float, proper: bool) -> int:
    """Points 0..100 for one cycle: the weighted scores; a compensatory cycle earns none.

    The points reward the movement done the intended way: a cycle the trunk carried is
    not the exercise the therapist set, and half points for it (the earlier rule) told the
    patient "good, +46" and "wrong" at once. Its banner says "lean less" instead, and the
    report keeps its accuracy, pace and smoothness."""
    if not proper:
        return 0
    s = WEIGHTS["accuracy"] * accuracy + WEIGHTS["pace"] * pace + WEIGHTS["smoothness"] * smoothness
    return int(round(100.0 * s))
