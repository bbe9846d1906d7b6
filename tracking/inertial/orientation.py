"""Magnetometer-free (6-D) orientation of the upper-arm IMU with VQF (section 3.2).

VQF (Laidig and Seel 2023) is the successor of the filter the paper uses (Seel and Ruppin
2017). Only gyroscope and accelerometer are fused: the reference frame I has z up and an
arbitrary heading that drifts with the residual gyroscope bias. The quaternion maps sensor
coordinates to I, [w, x, y, z].

VQF estimates the gyroscope bias at rest and during motion (``rest_bias``, ``motion_bias``):
both on by default. The heading component of the bias is unobservable without a
magnetometer, which is why the heading-offset estimator exists.
"""
from __future__ import annotations

import numpy as np
from vqf import VQF


class OrientationFilter:
    """Causal, sample-by-sample 6-D orientation. ``update(gyr, acc)`` with rad/s and m/s^2
    in the sensor frame; ``quat`` is the latest estimate (S to I)."""

    def __init__(self, rate_hz: float, rest_bias: bool = True, motion_bias: bool = True,
                 tau_acc: float | None = None, bias_sigma_init_dps: float | None = None):
        if not (rate_hz > 0 and np.isfinite(rate_hz)):
            raise ValueError(f"OrientationFilter: IMU rate must be a positive number of Hz, got {rate_hz!r}")
        self.ts = 1.0 / float(rate_hz)
        self._kw = dict(restBiasEstEnabled=bool(rest_bias), motionBiasEstEnabled=bool(motion_bias))
        if tau_acc is not None:
            self._kw["tauAcc"] = float(tau_acc)
        if bias_sigma_init_dps is not None:
            self._kw["biasSigmaInit"] = float(bias_sigma_init_dps)
        self._vqf = VQF(self.ts, **self._kw)
        self.update = self._vqf.update  # (gyr (3,), acc (3,)) -> None; hot path, no wrapper
        self.get_quat = self._vqf.getQuat6D

    def update_batch(self, gyr: np.ndarray, acc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``update`` for each row of gyr, acc (N, 3) in turn, in one call (VQF's updateBatch:
        the same numbers): the quaternion (N, 4) and the bias estimate (N, 3) after each."""
        out = self._vqf.updateBatch(np.ascontiguousarray(gyr, dtype=float), np.ascontiguousarray(acc, dtype=float))
        return out["quat6D"], out["bias"]

    @property
    def quat(self) -> np.ndarray:
        return self._vqf.getQuat6D()

    @property
    def bias(self) -> np.ndarray:
        """Estimated gyroscope bias, rad/s, sensor frame."""
        return self._vqf.getBiasEstimate()[0]

    @property
    def bias_sigma(self) -> float:
        """VQF's uncertainty of the bias estimate in its worst direction (sd, rad/s)."""
        return float(self._vqf.getBiasEstimate()[1])

    @property
    def rest(self) -> bool:
        return bool(self._vqf.getRestDetected())

    def reset(self, keep_bias: bool = True) -> None:
        """Start the orientation afresh (after a long sensor loss), keeping the bias estimate."""
        bias = self._vqf.getBiasEstimate()[0].copy()
        self._vqf.resetState()
        if keep_bias:
            self._vqf.setBiasEstimate(bias, -1.0)

    def reset_to(self, quat_IS: np.ndarray) -> None:
        """Restart the orientation at ``quat_IS`` (S to I, [w, x, y, z]; after a gap,
        ``tracking.inertial.reanchor``), keeping everything the filter learnt about the
        gyroscope (bias estimate, its covariance, the motion-bias and rest-detection states):
        the strapdown quaternion is set to it, the accelerometer correction and its low-pass
        cleared, so the 6-D quaternion equals ``quat_IS`` and the accelerometer corrects it
        from there."""
        q = np.asarray(quat_IS, dtype=float)
        state = self._vqf.state
        state["gyrQuat"] = q / np.linalg.norm(q)
        state["accQuat"] = np.array([1.0, 0.0, 0.0, 0.0])
        state["delta"] = 0.0
        state["lastAccLp"] = np.zeros(3)
        state["accLpState"] = np.full(6, np.nan)  # re-initialised from the next sample
        state["lastAccCorrAngularRate"] = 0.0
        self._vqf.state = state


def orientation_batch(gyr: np.ndarray, acc: np.ndarray, rate_hz: float, **options) -> np.ndarray:
    """The same filter (same options as OrientationFilter) over whole arrays (N, 3) ->
    (N, 4) quaternions (offline analyses)."""
    v = OrientationFilter(rate_hz, **options)._vqf
    out = v.updateBatch(np.ascontiguousarray(gyr, dtype=float), np.ascontiguousarray(acc, dtype=float))
    return out["quat6D"]
