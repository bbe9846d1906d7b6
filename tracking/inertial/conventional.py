"""The conventional method: the shoulder assumed fixed at its nominal position (section 4.1
of Passon et al. 2020; Dipietro et al. 2007, Rosati et al. 2007).

The robot alone: the shoulder is the nominal position set at calibration, the upper-arm
axis is the line from it to the robot's elbow, and the elbow angle is Eq. 11 with that
axis. Publishes one ``TrackingState`` per robot sample, status OK (there is nothing to
converge); without a nominal shoulder it cannot estimate anything (status LOST) until
``nominal_shoulder`` is set. While the robot stream is silent for more than 0.3 s it
publishes on the other streams' samples with flag ``robot_lost`` (status LOST).

Faults of the robot stream: NaN/inf samples are rejected (flag ``invalid_sample``), samples
whose time does not advance are rejected (``time_jump``), a jump of more than ``time_jump_s`` (5 s) either way is rejected as a stray and taken as
the new clock once it has lasted 0.5 s (``time_jump``, ``tracking.inertial.clock``), samples with a slack rope
(``tracking.inertial.slack``) publish no elbow and no elbow angle (``rope_slack``, status
DEGRADED; the fixed shoulder stays). The IMU is not used, so its faults do not matter here.
It lives with the inertial tracker because it shares its end-effector robot pipeline
(clock, rope slack, Eq. 11), not its IMU.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from tracking.hal import RobotSample, SourceInfo
from tracking.inertial.arm import segment_quat_from_axes
from tracking.inertial.clock import JumpConfirmation
from tracking.inertial.slack import RopeSlackDetector
from tracking.state import DEGRADED, LOST, OK, TrackingState


class ConventionalTracker:
    """Fixed-shoulder baseline. nominal_shoulder: (3,) m, robot frame (default: settings'
    ``nominal_shoulder``, then ``info.nominal_shoulder``)."""

    def __init__(self, info: SourceInfo, settings: Any = None, *, nominal_shoulder=None,
                 lost_timeout_s: float = 0.3, flag_hold_s: float = 1.0, time_jump_s: float = 5.0, slack_tolerance_m: float | None = 0.015):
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
        self.time_jump_s = float(time_jump_s)
        self.state: TrackingState | None = None
        self._t_rob: float | None = None
        self._t_pub = -math.inf
        self._flag_until: dict[str, float] = {}  # flag -> time until which it is shown
        self.slack = None if slack_tolerance_m is None else RopeSlackDetector(slack_tolerance_m)
        self._jump = JumpConfirmation(self.time_jump_s)

    def push(self, sample) -> TrackingState | None:
        t = sample.t
        if not math.isfinite(t):
            if isinstance(sample, RobotSample) and self._t_rob is not None:
                self._flag_until["invalid_sample"] = self._t_rob + self.flag_hold_s
            return None
        if isinstance(sample, RobotSample):
            e, w, p = sample.elbow, sample.wrist_cuff, sample.proximal_cuff
            now = t if self._t_rob is None else max(t, self._t_rob)
            if (np.shape(e) != (3,) or np.shape(w) != (3,) or np.shape(p) != (3,)
                    or not math.isfinite(float(e.sum() + w.sum() + p.sum()))):
                self._flag_until["invalid_sample"] = now + self.flag_hold_s
                return None
            if self._t_rob is not None and abs(t - self._t_rob) > self.time_jump_s:
                if not self._jump.jumped(t):  # a stray stamp: rejected
                    self._flag_until["time_jump"] = now + self.flag_hold_s
                    return None
                self._flag_until = {"time_jump": t + self.flag_hold_s}  # the clock jumped for good: start from t
                self._t_pub = -math.inf
                if self.slack is not None:
                    self.slack.reset()
            elif self._t_rob is not None and t <= self._t_rob:
                self._flag_until["time_jump"] = now + self.flag_hold_s
                return None
            self._jump.normal()
            self._t_rob = t
            slack = self.slack is not None and self.slack.check(t, w, p)
            if slack:
                self._flag_until["rope_slack"] = t + self.flag_hold_s
            return self._publish(t, sample, slack)
        if self._t_rob is not None and t - self._t_rob > self.lost_timeout_s \
                and t - self._t_pub >= 1.0 / self.fs_robot - 1e-9:
            return self._publish(t, None)
        return None

    def _publish(self, t: float, s: RobotSample | None, slack: bool = False) -> TrackingState:
        flags = [name for name, until in self._flag_until.items() if t <= until]
        nom = self.nominal_shoulder
        if s is None or nom is None:
            if s is None:
                flags.append("robot_lost")
            st = TrackingState(t=t, shoulder=None, elbow=None if s is None else s.elbow,
                               hand=None if s is None else s.wrist_cuff, nominal_shoulder=nom,
                               status=LOST, flags=tuple(flags), convergence=0.0)
        elif slack:
            st = TrackingState(t=t, shoulder=nom.copy(), elbow=None, hand=None, nominal_shoulder=nom,
                               status=DEGRADED, flags=tuple(flags), convergence=1.0)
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
