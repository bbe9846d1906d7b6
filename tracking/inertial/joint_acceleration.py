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

from tracking.geometry.rotations import quat_rotate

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
    y, _ = signal.sosfilt(sos, x, axis=0, zi=zi)
    return y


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
    y, _ = signal.sosfilt(sos, ext, axis=0, zi=zi * ext[:1])
    y, _ = signal.sosfilt(sos, y[::-1], axis=0, zi=zi * y[-1:])
    y = y[::-1]
    return y[padlen:-padlen] if padlen > 0 else y


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b along the last axis (broadcast), component by component (``np.cross``'s
    products and differences without its axis handling)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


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
    return np.gradient(w, 1.0 / fs_hz, axis=0)


def joint_specific_force(acc: np.ndarray, gyr: np.ndarray, gyr_dot: np.ndarray, p_E: np.ndarray) -> np.ndarray:
    """Eq. 1: specific force at the joint, frame A.

    a_E = a_A + [w]x^2 p_E + [w_dot]x p_E = a_A + w x (w x p_E) + w_dot x p_E.
    acc, gyr, gyr_dot: (N, 3); p_E: (3,) position of the joint relative to the sensor, m.
    """
    p_E = np.asarray(p_E, dtype=float)
    return acc + _cross(gyr, _cross(gyr, p_E)) + _cross(gyr_dot, p_E)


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
    v = np.gradient(p, t, axis=0)
    return np.gradient(v, t, axis=0)
