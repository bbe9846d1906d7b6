"""Joint acceleration from the upper-arm IMU and from the robot (section 3.2.1).

IMU side: the specific force at the elbow from the sensor's specific force, angular rate
and angular acceleration (Eq. 1), rotated into the IMU reference frame I with gravity
removed (Eq. 2). Robot side: the second time derivative of the elbow position.
Both are then low-passed (5th-order Butterworth, 0.5 Hz by default) before they are compared.

Frames: ``acc``, ``gyr`` and ``p_E`` in the sensor/segment frame A; the quaternion maps A to I.
Units: m/s^2, rad/s, rad/s^2, m, s.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy import signal

from tracking.geometry.rotations import cross3, quat_rotate

try:  # scipy's compiled second-order-section filter, without sosfilt's checks and axis moves
    from scipy.signal._sosfilt import _sosfilt
except ImportError:  # a scipy that moved it: the public function, same numbers
    _sosfilt = None

GRAVITY = 9.81  # m/s^2, Eq. 2


@lru_cache(maxsize=64)
def butter_lowpass(cutoff_hz: float, fs_hz: float, order: int = 5) -> np.ndarray:
    """Second-order sections of a Butterworth low-pass (cached per design)."""
    if not (0 < cutoff_hz < fs_hz / 2):
        raise ValueError(f"low-pass cutoff {cutoff_hz} Hz: expected 0 < cutoff < fs/2 = {fs_hz / 2} Hz")
    return signal.butter(order, cutoff_hz, btype="low", fs=fs_hz, output="sos")


@lru_cache(maxsize=64)
def _lowpass_zi(cutoff_hz: float, fs_hz: float, order: int) -> np.ndarray:
    return signal.sosfilt_zi(butter_lowpass(cutoff_hz, fs_hz, order))


def lowpass(x: np.ndarray, fs_hz: float, cutoff_hz: float, order: int = 5, zero_phase: bool = False) -> np.ndarray:
    """Butterworth low-pass along axis 0. Causal (``sosfilt``, started in the steady state
    of the mean of the first half period of the cutoff, so neither an offset nor one noisy
    edge value starts a transient) or zero-phase (``sosfiltfilt``)."""
    x = np.asarray(x, dtype=float)
    sos = butter_lowpass(float(cutoff_hz), float(fs_hz), int(order))
    zi = _lowpass_zi(float(cutoff_hz), float(fs_hz), int(order))  # (n_sections, 2), unit-step steady state
    if zero_phase:
        return _sosfiltfilt(sos, zi, x, min(x.shape[0] - 1, 3 * (2 * len(sos) + 1)))
    x0 = x[: max(1, int(0.5 * fs_hz / cutoff_hz))].mean(axis=0)
    zi = zi[:, :, None] * x0[None, None, :] if x.ndim == 2 else zi * x0
    return sosfilt0(sos, x, zi)


def sosfilt0(sos: np.ndarray, x: np.ndarray, zi: np.ndarray) -> np.ndarray:
    """``scipy.signal.sosfilt(sos, x, axis=0, zi=zi)[0]`` (the same numbers: scipy's compiled
    filter), without the checks and axis moves that cost more than the filtering of a
    heading window. x (N,) or (N, k); zi (n_sections, 2) or (n_sections, 2, k)."""
    if _sosfilt is None or x.ndim > 2 or x.dtype != np.float64 or sos.dtype != np.float64:
        return signal.sosfilt(sos, x, axis=0, zi=zi)[0]
    y = np.array(x.T if x.ndim == 2 else x[None, :], dtype=float, order="C")  # (k, N), filtered in place
    z = np.array(np.moveaxis(zi, 2, 0) if x.ndim == 2 else zi[None], dtype=float, order="C")  # (k, n_sections, 2)
    _sosfilt(np.ascontiguousarray(sos), y, z)
    return y.T if x.ndim == 2 else y[0]


def detrend_columns(x: np.ndarray, kind: str = "linear") -> np.ndarray:
    """``scipy.signal.detrend(x, axis=0, type=kind)`` ("constant" or "linear") for x (N,
    k), N >= 2: the mean or the least-squares line of each column removed. The line's
    design matrix is scipy's; its pseudo-inverse is cached per N (a heading window's length
    recurs), so a window costs two small products instead of a least-squares solve."""
    if kind == "constant":
        return x - np.mean(x, axis=0, keepdims=True)
    A, P = _line_basis(len(x))
    return x - A @ (P @ x)


@lru_cache(maxsize=64)
def _line_basis(n: int) -> tuple[np.ndarray, np.ndarray]:
    """scipy's detrend design matrix (n, 2), columns [1..n] / n and ones, and its pseudo-inverse."""
    A = np.ones((n, 2))
    A[:, 0] = np.arange(1, n + 1, dtype=float) / n
    return A, np.linalg.pinv(A)


def _odd_extension(x: np.ndarray, n: int) -> np.ndarray:
    """x (N, ...) extended by n samples at each end, point-symmetric about its end values
    (``scipy.signal``'s "odd" padding)."""
    if n < 1:
        return x
    return np.concatenate((2 * x[:1] - x[n:0:-1], x, 2 * x[-1:] - x[-2:-(n + 2):-1]), axis=0)


def _sosfiltfilt(sos: np.ndarray, zi: np.ndarray, x: np.ndarray, padlen: int) -> np.ndarray:
    """``scipy.signal.sosfiltfilt(sos, x, axis=0, padlen=padlen)`` step for step, with the
    steady state zi (n_sections, 2) of ``sosfilt_zi`` given (cached: scipy designs it anew
    every call, a quarter of a heading update)."""
    ext = _odd_extension(x, padlen)
    zi = zi.reshape((len(sos), 2) + (1,) * (x.ndim - 1))
    y = sosfilt0(sos, ext, zi * ext[:1])
    y = sosfilt0(sos, y[::-1], zi * y[-1:])
    y = y[::-1]
    return y[padlen:-padlen] if padlen > 0 else y


@lru_cache(maxsize=64)
def group_delay(cutoff_hz: float, fs_hz: float, order: int = 5, f_hz: float = 0.2) -> float:
    """Group delay (s) of the causal Butterworth low-pass at frequency f_hz (the band of
    the arm's motion): -d(phase)/d(omega) by a central difference of the response."""
    sos = butter_lowpass(float(cutoff_hz), float(fs_hz), int(order))
    df = 1e-3 * f_hz
    _, h = signal.sosfreqz(sos, worN=[f_hz - df, f_hz + df], fs=fs_hz)
    dphi = np.angle(h[1] / h[0])
    return float(-dphi / (2 * np.pi * 2 * df))


def angular_acceleration(gyr: np.ndarray, fs_hz: float, cutoff_hz: float = 2.5, order: int = 5) -> np.ndarray:
    """d/dt of the low-passed angular rate (section 3.2.1): zero-phase Butterworth at
    ``cutoff_hz`` (so it stays in phase with the specific force of Eq. 1), then central
    differences. gyr (N, 3) rad/s sampled at fs_hz -> (N, 3) rad/s^2."""
    w = lowpass(gyr, fs_hz, cutoff_hz, order, zero_phase=True)
    return gradient0(w, 1.0 / fs_hz)


def gradient0(f: np.ndarray, spacing) -> np.ndarray:
    """``np.gradient(f, spacing, axis=0)`` (central differences, one-sided at the ends) with
    numpy's arithmetic, the same numbers, without its argument handling (a tenth of a heading
    window's cost). f (N, ...) with N >= 2; spacing: the sample period (s) or the times (N,)
    (equal steps are taken as one period, as numpy does)."""
    f = np.asarray(f, dtype=float)
    if len(f) < 2:
        raise ValueError(f"gradient0: at least 2 samples are required, got {len(f)}")
    dx = spacing
    if np.ndim(spacing) == 1:
        dx = np.diff(np.asarray(spacing, dtype=float))
        if (dx == dx[0]).all():
            dx = dx[0]
    out = np.empty_like(f)
    if np.ndim(dx) == 0:
        out[1:-1] = (f[2:] - f[:-2]) / (2. * dx)
        d0 = dn = dx
    else:
        dx1, dx2 = dx[:-1], dx[1:]
        shape = (-1,) + (1,) * (f.ndim - 1)
        a = (-(dx2) / (dx1 * (dx1 + dx2))).reshape(shape)
        b = ((dx2 - dx1) / (dx1 * dx2)).reshape(shape)
        c = (dx1 / (dx2 * (dx1 + dx2))).reshape(shape)
        out[1:-1] = a * f[:-2] + b * f[1:-1] + c * f[2:]
        d0, dn = dx[0], dx[-1]
    out[0] = (f[1] - f[0]) / d0
    out[-1] = (f[-1] - f[-2]) / dn
    return out


def joint_specific_force(acc: np.ndarray, gyr: np.ndarray, gyr_dot: np.ndarray, p_E: np.ndarray) -> np.ndarray:
    """Eq. 1: specific force at the joint, frame A.

    a_E = a_A + [w]x^2 p_E + [w_dot]x p_E = a_A + w x (w x p_E) + w_dot x p_E.
    acc, gyr, gyr_dot: (N, 3); p_E: (3,) position of the joint relative to the sensor, m.
    """
    p_E = np.asarray(p_E, dtype=float)
    return acc + cross3(gyr, cross3(gyr, p_E)) + cross3(gyr_dot, p_E)


def joint_acceleration(quat_IA: np.ndarray, f_E: np.ndarray) -> np.ndarray:
    """Eq. 2: joint acceleration in the IMU reference frame I, gravity removed.
    quat_IA (N, 4) maps A to I; f_E (N, 3) specific force in A."""
    a = quat_rotate(quat_IA, f_E)
    a[..., 2] -= GRAVITY
    return a


def second_derivative(t: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Second time derivative of positions p (N, 3) sampled at times t (N,), by central
    differences on the actual time vector (the robot's samples need not be equidistant)."""
    t = np.asarray(t, dtype=float)
    return gradient0(gradient0(p, t), t)
