"""Temporal smoothing of a marker pose in its camera's frame (improved pipeline).

Each marker moves slowly in its own camera's frame (r0 is fixed to the base and the
acromion moves little; r1 rides on the upper-arm link, which follows the humerus), so a
constant-velocity alpha-beta filter there removes much of the depth noise without the lag
it would cause on the fast absolute motion of m1. Rotation handled on the manifold: the
innovation is the rotation vector of R_meas R_pred^T. The filter resets on a gap of more
than ``max_gap`` s or an innovation beyond ``gate_m`` / ``gate_rad``.

Motion-adaptive gains (``alpha_fast``): a gain tuned for a still marker lags a moving one,
and recorded human motion moves the markers 4-5x faster in the cameras' frames than the
simulator's datasets (90th percentile 21-38 against 2-11 deg/s). As in the one-euro filter
(Casiez et al. 2012, CHI), the gain rises with the filter's own speed estimate: alpha goes
linearly from ``alpha`` at rest to ``alpha_fast`` at ``speed_ref`` rad/s (a translation
counts as its speed over ``lever_m``), beta in proportion.
"""
from __future__ import annotations

import math

import numpy as np

from tracking.geometry.rotations import so3_exp, so3_log


class PoseAlphaBeta:
    """alpha: position / rotation correction gain at rest (0..1, 1 = no smoothing); beta:
    velocity gain at rest; alpha_fast (None: fixed gains), speed_ref (rad/s), lever_m (m):
    the motion-adaptive gains of the module docstring."""

    def __init__(self, alpha: float = 0.35, beta: float = 0.04, gate_m: float = 0.008,
                 gate_rad: float = np.radians(6.0), max_gap: float = 0.05, alpha_fast: float | None = None,
                 speed_ref: float = np.radians(10.0), lever_m: float = 0.1):
        self.alpha, self.beta = alpha, beta
        self.gate_m, self.gate_rad, self.max_gap = gate_m, gate_rad, max_gap
        self.alpha_fast = alpha if alpha_fast is None else alpha_fast
        self.speed_ref, self.lever_m = speed_ref, lever_m
        self.t = None

    def gains(self) -> tuple[float, float]:
        """(alpha, beta) for the next update, from the current velocity estimate."""
        if self.alpha_fast == self.alpha:
            return self.alpha, self.beta
        speed = max(math.sqrt(self.w @ self.w), math.sqrt(self.v @ self.v) / self.lever_m)
        a = self.alpha + (self.alpha_fast - self.alpha) * min(1.0, speed / self.speed_ref)
        return a, self.beta * a / self.alpha

    def reset(self) -> None:
        self.t = None

    def update(self, t: float, T: np.ndarray) -> np.ndarray:
        """Filtered pose (4, 4) after the measurement T (4, 4) at time t (s)."""
        p_m, R_m = T[:3, 3], T[:3, :3]
        if self.t is None or t - self.t > self.max_gap or t <= self.t:
            self.t, self.p, self.R = t, p_m.copy(), R_m
            self.v, self.w = np.zeros(3), np.zeros(3)
            return T.copy()
        dt = t - self.t
        p_pred = self.p + self.v * dt
        R_pred = so3_exp(self.w * dt) @ self.R
        e_p = p_m - p_pred
        e_r = so3_log(R_m @ R_pred.T)
        if math.sqrt(e_p @ e_p) > self.gate_m or math.sqrt(e_r @ e_r) > self.gate_rad:  # (= np.linalg.norm)
            self.t = None
            return self.update(t, T)
        alpha, beta = self.gains()
        self.p = p_pred + alpha * e_p
        self.v = self.v + beta / dt * e_p
        self.R = so3_exp(alpha * e_r) @ R_pred
        self.w = self.w + beta / dt * e_r
        self.t = t
        T = np.empty((4, 4))
        T[:3, :3], T[:3, 3], T[3] = self.R, self.p, (0.0, 0.0, 0.0, 1.0)
        return T
