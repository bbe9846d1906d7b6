"""The conventional method: the shoulder assumed fixed at its nominal position (section 4.1
of Passon et al. 2020; Dipietro et al. 2007, Rosati et al. 2007).

The robot alone: the shoulder is the nominal position set at calibration, the upper-arm
axis is the line from it to the robot's elbow, and the elbow angle is Eq. 11 with that
axis. Publishes one ``TrackingState`` per robot sample, status OK (there is nothing to
converge); without a nominal shoulder it cannot estimate anything (status LOST) until
``nominal_shoulder`` is set. While the robot stream is silent for more than 0.3 s it
publishes on the other streams' samples with flag ``robot_lost`` (status LOST).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from tracking.hal import RobotSample, SourceInfo
from tracking.inertial.arm import segment_quat_from_axes
from tracking.state import LOST, OK, TrackingState


class ConventionalTracker:
    """Fixed-shoulder baseline. nominal_shoulder: (3,) m, robot frame (default: settings'
    ``nominal_shoulder``, then ``info.nominal_shoulder``)."""

    def __init__(self, info: SourceInfo, settings: Any = None, *, nominal_shoulder=None,
                 lost_timeout_s: float = 0.3, flag_hold_s: float = 1.0):
        self.info = info
        nom = nominal_shoulder
        if nom is None and settings is not None:
            nom = settings.get("nominal_shoulder") if isinstance(settings, dict) else getattr(settings, "nominal_shoulder", None)
        if nom is None:
            nom = info.nominal_shoulder
        self.nominal_shoulder = None if nom is None else np.asarray(nom, dtype=float).reshape(3)
        self.fs_robot = float(info.rates.get("robot", 25.0))
        self.lost_timeout_s = float(lost_timeout_s)
        self.flag_hold_s = float(flag_hold_s)
        self.state: TrackingState | None = None
        self._t_rob: float | None = None
        self._t_pub = -math.inf
        self._invalid_until = -math.inf

    def push(self, sample) -> TrackingState | None:
        t = sample.t
        if not math.isfinite(t):
            return None
        if isinstance(sample, RobotSample):
            e, w, p = sample.elbow, sample.wrist_cuff, sample.proximal_cuff
            if (np.shape(e) != (3,) or np.shape(w) != (3,) or np.shape(p) != (3,)
                    or not math.isfinite(float(e.sum() + w.sum() + p.sum()))):
                self._invalid_until = t + self.flag_hold_s
                return None
            if self._t_rob is not None and t <= self._t_rob:
                return None
            self._t_rob = t
            return self._publish(t, sample)
        if self._t_rob is not None and t - self._t_rob > self.lost_timeout_s \
                and t - self._t_pub >= 1.0 / self.fs_robot - 1e-9:
            return self._publish(t, None)
        return None

    def _publish(self, t: float, s: RobotSample | None) -> TrackingState:
        flags = ["invalid_sample"] if t <= self._invalid_until else []
        nom = self.nominal_shoulder
        if s is None or nom is None:
            if s is None:
                flags.append("robot_lost")
            st = TrackingState(t=t, shoulder=None, elbow=None if s is None else s.elbow,
                               hand=None if s is None else s.wrist_cuff, nominal_shoulder=nom,
                               status=LOST, flags=tuple(flags), convergence=0.0)
        else:
            d = s.elbow - nom
            n = float(np.linalg.norm(d))
            x_A = d / n if n > 1e-9 else np.array([1.0, 0.0, 0.0])
            x_C = s.wrist_cuff - s.proximal_cuff
            angle = float(np.arctan2(np.linalg.norm(np.cross(x_A, x_C)), np.dot(x_A, x_C)))  # Eq. 11
            st = TrackingState(t=t, shoulder=nom.copy(), elbow=s.elbow, hand=s.wrist_cuff, nominal_shoulder=nom,
                               upper_arm_quat=segment_quat_from_axes(x_A, x_C), elbow_angle=angle,
                               status=OK, flags=tuple(flags), convergence=1.0)
        self.state = st
        self._t_pub = t
        return st


def make_conventional_tracker(info: SourceInfo, settings: Any = None, **options) -> ConventionalTracker:
    """The fixed-shoulder baseline (registered in tracking.state.TRACKERS)."""
    return ConventionalTracker(info, settings, **options)
