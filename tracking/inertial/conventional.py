"""The conventional method: the shoulder assumed fixed at its nominal position (section 4.1
of Passon et al. 2020; Dipietro et al. 2007, Rosati et al. 2007).

The robot alone: the shoulder is the nominal position set at calibration, the upper-arm
axis is the line from it to the robot's elbow, and the elbow angle is Eq. 11 with that
axis. Publishes one ``TrackingState`` per robot sample, status OK (there is nothing to
converge); without a nominal shoulder it cannot estimate anything (status LOST) until
``nominal_shoulder`` is set. While the robot stream is silent for more than
``lost_timeout_s`` (0.3 s) it publishes on the other streams' samples with flag
``robot_lost`` (status LOST). The thresholds are the session's ``TrackerConfig``.

Faults: every sample passes the stream guard first (``tracking.stream_guard``: invalid
values and stamps, time jumps, foreign devices, all flagged there; a confirmed clock jump
restarts the baseline at the new clock); samples with a slack rope
(``tracking.inertial.slack``) publish no elbow and no elbow angle (``rope_slack``, status
DEGRADED; the fixed shoulder stays). The IMU is not used: its samples only tick the clock
while the robot is silent (the guard still refuses and flags their faults).
It lives with the inertial tracker because it shares its end-effector robot pipeline
(rope slack, Eq. 11), not its IMU.
"""
from __future__ import annotations

import math

import numpy as np

from tracking.hal import RobotSample, SourceInfo
from tracking.inertial.arm import segment_quat_from_axes
from tracking.inertial.slack import RopeSlackDetector
from tracking.state import DEGRADED, LOST, OK, TrackingState
from tracking.stream_guard import Admission, StreamGuard
from tracking.tracker_config import TrackerConfig


class ConventionalTracker:
    """Fixed-shoulder baseline. config: the session's TrackerConfig (the nominal shoulder,
    (3,) m, robot frame, and the fault thresholds; None: ``TrackerConfig.from_source(info)``).
    ``nominal_shoulder`` may be set later (the game's calibration)."""

    def __init__(self, info: SourceInfo, config: TrackerConfig | None = None):
        self.info = info
        config = config if config is not None else TrackerConfig.from_source(info)
        self.config = config
        nom = config.nominal_shoulder
        self.nominal_shoulder = None if nom is None else np.asarray(nom, dtype=float)
        self.fs_robot = float(info.rates.get("robot", 25.0))
        self.state: TrackingState | None = None
        self._t_pub = -math.inf
        self.slack = None if config.slack_tolerance_m is None else RopeSlackDetector(config.slack_tolerance_m)
        self.guard = StreamGuard(info, config)

    def push(self, sample) -> TrackingState | None:
        admission = self.guard.admit(sample)
        if admission is Admission.REFUSE:
            return None
        if admission is Admission.RESTART:  # the clock jumped for good: start from this sample
            self._t_pub = -math.inf
            if self.slack is not None:
                self.slack.reset()
        t = sample.t
        if isinstance(sample, RobotSample):
            slack = self.slack is not None and self.slack.check(t, sample.wrist_cuff, sample.proximal_cuff)
            if slack:
                self.guard.hold("rope_slack", t)
            return self._publish(t, sample, slack)
        if (self.guard.last("robot") is not None and self.guard.silent("robot", t)
                and t - self._t_pub >= 1.0 / self.fs_robot - 1e-9):
            return self._publish(t, None)
        return None

    def _publish(self, t: float, s: RobotSample | None, slack: bool = False) -> TrackingState:
        flags = self.guard.flags(t)
        nom = self.nominal_shoulder
        if s is None or nom is None:
            if s is None:
                flags.append("robot_lost")
            st = TrackingState(t=t, shoulder=None, elbow=None if s is None else s.elbow,
                               hand=None if s is None else s.wrist_cuff, nominal_shoulder=nom,
                               status=LOST, flags=tuple(flags), flag_details=self.guard.details(flags),
                               convergence=0.0)
        elif slack:
            st = TrackingState(t=t, shoulder=nom.copy(), elbow=None, hand=None, nominal_shoulder=nom,
                               status=DEGRADED, flags=tuple(flags), flag_details=self.guard.details(flags),
                               convergence=1.0)
        else:
            d = s.elbow - nom
            n = float(np.linalg.norm(d))
            x_A = d / n if n > 1e-9 else np.array([1.0, 0.0, 0.0])
            x_C = s.wrist_cuff - s.proximal_cuff
            angle = float(np.arctan2(np.linalg.norm(np.cross(x_A, x_C)), np.dot(x_A, x_C)))  # Eq. 11
            st = TrackingState(t=t, shoulder=nom.copy(), elbow=s.elbow, hand=s.wrist_cuff, nominal_shoulder=nom,
                               upper_arm_quat=segment_quat_from_axes(x_A, x_C), elbow_angle=angle,
                               status=OK, flags=tuple(flags), flag_details=self.guard.details(flags),
                               convergence=1.0)
        self.state = st
        self._t_pub = t
        return st

    def diagnostics(self) -> None:
        """The baseline keeps no record of its working."""
        return None

    def close(self) -> None:
        """Nothing to release (pure computation)."""


def make_conventional_tracker(info: SourceInfo, config: TrackerConfig | None = None) -> ConventionalTracker:
    """The fixed-shoulder baseline (registered in tracking.state.TRACKERS)."""
    return ConventionalTracker(info, config)
