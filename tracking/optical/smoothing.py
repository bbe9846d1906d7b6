"""Temporal smoothing of a marker pose in its camera's frame (improved pipeline).

Each marker moves slowly in its own camera's frame (r0 is fixed to the base and the
acromion moves little; r1 rides on the upper-arm link, which follows the humerus), so a
constant-velocity alpha-beta filter there removes much of the depth noise without the lag
it would cause on the fast absolute motion of m1. Rotation handled on the manifold: the
innovation is the rotation vector of R_meas R_pred^T. The filter resets on a gap of more
than ``max_gap`` s or an innovation beyond ``gate_m`` / ``gate_rad``.
"""
from __future__ import annotations

import math

import numpy as np

from tracking.geometry.rotations import so3_exp, so3_log


class PoseAlphaBeta:
    """alpha: position / rotation correction gain (0..1, 1 = no smoothing); beta: velocity gain."""

    def __init__(self, alpha: float = 0.35, beta: float = 0.04, gate_m: float = 0.008,
                 gate_rad: float = np.radians(6.0), max_gap: float = 0.05):
        self.alpha, self.beta = alpha, beta
        self.gate_m, self.gate_rad, self.max_gap = gate_m, gate_rad, max_gap
        self.t = None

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
        self.p = p_pred + self.alpha * e_p
        self.v = self.v + self.beta / dt * e_p
        self.R = so3_exp(self.alpha * e_r) @ R_pred
        self.w = self.w + self.beta / dt * e_r
        self.t = t
        T = np.empty((4, 4))
        T[:3, :3], T[:3, 3], T[3] = self.R, self.p, (0.0, 0.0, 0.0, 1.0)
        return T
