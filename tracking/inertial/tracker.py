"""The online inertial-robotic tracker (Passon, Schauer, Seel 2020, sections 3.2-3.3).

Per IMU sample (100 Hz): validate, one VQF 6-D update, append gyroscope, accelerometer and
quaternion to a ring buffer. Per robot sample (25 Hz): validate, append the elbow to a ring
buffer, and publish one ``TrackingState`` (Eq. 9-12 with the heading offset valid at that
moment). Every ``step_s`` (5 s) the heading estimator processes the window in one
vectorised batch (Eq. 1-8). So the tracker publishes at the robot's rate; while the robot
stream is lost it publishes on IMU samples at the same rate (flag ``robot_lost``).

Status: CONVERGING until the heading offset has converged (``convergence`` 0..1), then OK;
DEGRADED with ``imu_lost`` / ``robot_lost`` when a stream has been silent for more than
``lost_timeout_s`` (0.3 s). NaN/inf samples are rejected (flag ``invalid_sample``),
samples whose time runs backwards are rejected (``time_jump``); a jump of more than
``time_jump_s`` either way is rejected as a stray, and restarts the tracker at the new clock
once it has lasted 0.5 s (``tracking.inertial.clock``). Robot samples whose cuff distance leaves
its running median by more than 1.5 cm are rejected (``rope_slack``, see
``tracking.inertial.slack``): they feed neither the heading window nor the published elbow
(the state has no elbow and no shoulder then, status DEGRADED).

After an IMU gap (silent for more than ``lost_timeout_s``) the rule is:

- gap up to ``bridge_gap_s`` (30 s, the drift extrapolation limit of the heading estimator):
  the heading estimate is kept and extrapolated with its drift rate; the orientation filter
  restarts (keeping its bias) re-anchored in the old frame I: inclination from the first
  accelerometer sample, heading from the robot's arm pose with the last shoulder estimate
  (``tracking.inertial.reanchor``). Status is OK again with the first sample back; the
  heading is re-estimated in the background (flag ``heading_reestimating`` until the next
  accepted window, which absorbs the re-anchoring error: ``HeadingEstimator.rebase``);
- longer gaps, or no shoulder estimate to re-anchor with: the heading is estimated afresh
  (status CONVERGING, ``heading_reestimating``), as after a time jump.

The heading offset is applied causally: a state at time t uses only the estimate computed
from samples up to t (held, or extrapolated with the estimated drift rate in the default).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from tracking.hal import ImuSample, RobotSample, SourceInfo
from tracking.inertial import arm
from tracking.inertial.buffer import SampleBuffer
from tracking.inertial.clock import JumpConfirmation
from tracking.inertial.heading import DEFAULT, PUBLISHED, HeadingEstimator, HeadingParams, Verdict, WindowResult
from tracking.inertial.joint_acceleration import (angular_acceleration, joint_acceleration,
                                                   joint_specific_force, lowpass, second_derivative)
from tracking.inertial.orientation import OrientationFilter
from tracking.inertial.reanchor import predict_shoulder, reanchored_quat, upper_arm_axis
from tracking.inertial.slack import RopeSlackDetector
from tracking.state import CONVERGING, DEGRADED, OK, TrackingState

DEFAULT_UPPER_ARM_LENGTH = 0.30  # m, when neither settings nor the source give one
DEFAULT_SENSOR_TO_ELBOW = 0.15  # m, paper section 4.3.3
ANCHOR_HISTORY_S = 20.0  # s of shoulder estimates behind the shoulder prior after an IMU gap


def _setting(settings: Any, names: tuple[str, ...], default):
    """First attribute (or mapping key) of ``settings`` among ``names`` that is set."""
    if settings is None:
        return default
    for n in names:
        v = settings.get(n) if isinstance(settings, dict) else getattr(settings, n, None)
        if v is not None:
            return v
    return default


@dataclass
class Diagnostics:
    """What the tracker did, for evaluations (off by default). Per published state:
    t, the 6-D quaternion (S to I) and the applied offset (NaN while undefined);
    per heading update: the WindowResult."""

    t: list
    quat: list
    offset: list
    windows: list

    def arrays(self) -> dict[str, np.ndarray]:
        return {"t": np.asarray(self.t), "quat": np.asarray(self.quat).reshape(-1, 4),
                "offset": np.asarray(self.offset, dtype=float)}


class InertialTracker:
    """Online hybrid estimator for an end-effector robot with one upper-arm IMU.

    info: the source's SourceInfo (IMU and robot rates, nominal shoulder).
    settings: None or an object/dict with ``upper_arm_length`` (m), ``sensor_to_elbow`` (m),
    ``nominal_shoulder`` ((3,) m, robot frame); explicit keyword options win over settings,
    which win over ``info`` (nominal_shoulder, params ``upper_arm_length_m``,
    ``imu_to_elbow_m``), which win over the defaults (0.30 m, 0.15 m).
    heading: HeadingParams (``DEFAULT`` or ``PUBLISHED``, or a variant of them).
    quat_SA: (4,) segment-to-sensor alignment (identity: the sensor axes are the segment's).
    """

    def __init__(self, info: SourceInfo, settings: Any = None, heading: HeadingParams = DEFAULT, *,
                 upper_arm_length: float | None = None, sensor_to_elbow: float | None = None,
                 nominal_shoulder=None, quat_SA=None, rest_bias: bool = True, motion_bias: bool = True,
                 tau_acc: float | None = None,
                 lost_timeout_s: float = 0.3, time_jump_s: float = 5.0, flag_hold_s: float = 1.0,
                 bridge_gap_s: float = 30.0, slack_tolerance_m: float | None = 0.015,
                 diagnostics: bool = False):
        self.info = info
        rates = info.rates
        if "imu" not in rates or "robot" not in rates:
            raise ValueError(f"inertial tracker: SourceInfo.rates needs 'imu' and 'robot' streams, got {sorted(rates)}")
        self.fs_imu = float(rates["imu"])
        self.fs_robot = float(rates["robot"])
        params = info.params or {}
        self.upper_arm_length = float(upper_arm_length if upper_arm_length is not None else _setting(
            settings, ("upper_arm_length", "upper_arm_length_m"), params.get("upper_arm_length_m", DEFAULT_UPPER_ARM_LENGTH)))
        self.sensor_to_elbow = float(sensor_to_elbow if sensor_to_elbow is not None else _setting(
            settings, ("sensor_to_elbow", "sensor_to_elbow_m"), params.get("imu_to_elbow_m", DEFAULT_SENSOR_TO_ELBOW)))
        for name, v in (("upper_arm_length", self.upper_arm_length), ("sensor_to_elbow", self.sensor_to_elbow)):
            if not (math.isfinite(v) and 0 <= v < 1.0):
                raise ValueError(f"inertial tracker: {name} must be in [0, 1) m, got {v!r}")
        nom = nominal_shoulder if nominal_shoulder is not None else _setting(settings, ("nominal_shoulder",), info.nominal_shoulder)
        self.nominal_shoulder = None if nom is None else np.asarray(nom, dtype=float).reshape(3)
        self.p_E = np.array([self.sensor_to_elbow, 0.0, 0.0])  # joint relative to the sensor, frame A
        self.quat_SA = None if quat_SA is None else np.asarray(quat_SA, dtype=float)
        self.params = heading
        self.lost_timeout_s = float(lost_timeout_s)
        self.time_jump_s = float(time_jump_s)
        self.flag_hold_s = float(flag_hold_s)
        self.bridge_gap_s = float(bridge_gap_s)
        self.slack = None if slack_tolerance_m is None else RopeSlackDetector(slack_tolerance_m)
        self._jump = JumpConfirmation(self.time_jump_s)
        self._orient_kw = dict(rest_bias=rest_bias, motion_bias=motion_bias,
                               tau_acc=heading.tau_acc if tau_acc is None else tau_acc,
                               bias_sigma_init_dps=heading.bias_sigma_init_dps)
        self.orientation = OrientationFilter(self.fs_imu, **self._orient_kw)
        self.heading = HeadingEstimator(heading, self.fs_robot)
        keep_s = heading.window_s + heading.settle_s + 2 * heading.step_s
        self._imu = SampleBuffer(int(keep_s * self.fs_imu) + 16, {"gyr": (3,), "acc": (3,), "quat": (4,)})
        self._rob = SampleBuffer(int(keep_s * self.fs_robot) + 16, {"elbow": (3,)})
        # every 5th estimate of the last ANCHOR_HISTORY_S: the shoulder prior after a gap
        self._est = SampleBuffer(int(ANCHOR_HISTORY_S * self.fs_robot / 5) + 4, {"elbow": (3,), "shoulder": (3,)})
        self._n_est = 0
        self.diag = Diagnostics([], [], [], []) if diagnostics else None
        self.state: TrackingState | None = None
        self.windows: list[WindowResult] = []
        self._reset_clock()

    def _reset_clock(self) -> None:
        self._t_last = None  # newest accepted sample time of any stream
        self._t_imu = None
        self._t_rob = None  # newest robot sample (slack or not)
        self._t_good = None  # newest robot sample that was not slack
        self._next_update = None
        self._quat = None
        self._flag_until: dict[str, float] = {}
        self._reestimating = False
        self._last_robot: RobotSample | None = None
        self._t_pub = -math.inf
        self._signals_from = -math.inf  # heading windows use signals from this time on (after a gap)
        self.gaps: list[tuple[float, float, str]] = []  # IMU gaps: (t back, gap s, "bridged"|"restarted")

    # ------------------------------------------------------------------ input
    def push(self, sample) -> TrackingState | None:
        """Consume one sample; return the state published for it, if any."""
        t = sample.t
        if isinstance(sample, ImuSample):
            if not self._valid_time(t, self._t_imu):
                return None
            gyr, acc = sample.gyr, sample.acc
            if gyr.shape != (3,) or acc.shape != (3,) or not math.isfinite(float(gyr.sum() + acc.sum())):
                self._flag("invalid_sample", t)
                return None
            return self._push_imu(t, gyr, acc)
        if isinstance(sample, RobotSample):
            if not self._valid_time(t, self._t_rob):
                return None
            e, w, p = sample.elbow, sample.wrist_cuff, sample.proximal_cuff
            if (e.shape != (3,) or w.shape != (3,) or p.shape != (3,)
                    or not math.isfinite(float(e.sum() + w.sum() + p.sum()))):
                self._flag("invalid_sample", t)
                return None
            return self._push_robot(sample)
        return None  # other sample types are not ours

    def _valid_time(self, t: float, t_own: float | None) -> bool:
        """False to reject a sample for its time. A time more than ``time_jump_s`` ahead of
        the newest sample, or behind its own stream's newest, is a jump: rejected as a stray
        until it has lasted 0.5 s (``JumpConfirmation``), then the tracker restarts at it."""
        if not math.isfinite(t):
            self._flag("invalid_sample", self._t_last if self._t_last is not None else 0.0)
            return False
        if self._t_last is not None:
            if t - self._t_last > self.time_jump_s or (t_own is not None and t_own - t > self.time_jump_s):
                if self._jump.jumped(t):
                    self._restart(t)
                    self._flag("time_jump", t)
                    return True
                self._flag("time_jump", self._t_last)
                return False
            self._jump.normal()
        return True

    def _flag(self, name: str, t: float) -> None:
        self._flag_until[name] = t + self.flag_hold_s

    def _restart(self, t: float) -> None:
        """Forget everything time-dependent (time jump): orientation, buffers, heading."""
        self._reset_clock()
        self.orientation.reset(keep_bias=True)
        self._imu.clear()
        self._rob.clear()
        self._est.clear()
        if self.slack is not None:
            self.slack.reset()
        self.heading.reset()
        self._reestimating = True

    def _push_imu(self, t: float, gyr: np.ndarray, acc: np.ndarray) -> TrackingState | None:
        if self._t_imu is not None:
            if t <= self._t_imu:
                self._flag("time_jump", max(t, self._t_last))  # held from now, not from the stale stamp
                return None
            if t - self._t_imu > self.lost_timeout_s:
                self._after_imu_gap(t, t - self._t_imu, acc)
        self.orientation.update(gyr, acc)
        q = self.orientation.get_quat()
        i = self._imu.append_row(t)
        self._imu.data["gyr"][i] = gyr
        self._imu.data["acc"][i] = acc
        self._imu.data["quat"][i] = q
        self._quat = q
        self._t_imu = t
        self._t_last = t if self._t_last is None or t > self._t_last else self._t_last
        if self._t_rob is None or t - self._t_rob > self.lost_timeout_s:
            if t - self._t_pub >= 1.0 / self.fs_robot - 1e-9 and self._t_rob is not None:
                return self._publish(t, None)
        return None

    def _push_robot(self, s: RobotSample) -> TrackingState | None:
        t = s.t
        if self._t_rob is not None:
            if t <= self._t_rob:
                self._flag("time_jump", max(t, self._t_last))
                return None
        slack = self.slack is not None and self.slack.check(t, s.wrist_cuff, s.proximal_cuff)
        gap = self._t_good is not None and t - self._t_good > self.lost_timeout_s
        self._t_rob = t
        self._t_last = t if self._t_last is None or t > self._t_last else self._t_last
        if slack:
            self._flag("rope_slack", t)
            if not gap and len(self._rob) >= 2:
                # keep the heading window's sampling uniform: the elbow extrapolated at constant
                # velocity stands in for the rejected one (a short burst; a longer one is a gap)
                tt, rows = self._rob.since(self._rob.t[self._rob.n - 2])
                e0, e1 = rows["elbow"][-2], rows["elbow"][-1]
                e = e1 + (e1 - e0) * ((t - tt[-1]) / max(tt[-1] - tt[-2], 1e-9))
                k = self._rob.append_row(t)
                self._rob.data["elbow"][k] = e
            return self._publish(t, s, slack=True)
        if gap:
            self._rob.clear()  # the window's second derivative must not span the gap
            self._signals_from = max(self._signals_from, t + self.params.settle_s)
        self._t_good = t
        i = self._rob.append_row(t)
        self._rob.data["elbow"][i] = s.elbow
        self._last_robot = s
        if self._next_update is None:
            self._next_update = t + self.params.first_window_s  # first update, then every step_s
        elif t >= self._next_update:
            self._update_heading(t)
            while self._next_update <= t:
                self._next_update += self.params.step_s
        return self._publish(t, s)

    def _after_imu_gap(self, t: float, gap: float, acc: np.ndarray) -> None:
        """The IMU is back after ``gap`` s: re-anchor the orientation and keep the heading
        (gap <= bridge_gap_s and a shoulder estimate to anchor with), else start afresh."""
        self._imu.clear()
        self._rob.clear()
        self._signals_from = t + self.params.settle_s
        self._reestimating = True
        q = None
        r = self._last_robot
        if (gap <= self.bridge_gap_s and self.heading.defined and r is not None
                and t - r.t <= self.lost_timeout_s and math.isfinite(float(np.sum(acc))) and np.any(acc)):
            shoulder = self._shoulder_prior(r.elbow, t)
            x_A = None if shoulder is None else upper_arm_axis(r.elbow, shoulder)
            if x_A is not None:
                q = reanchored_quat(acc, x_A, self.heading.offset(t), self.quat_SA, r.wrist_cuff - r.proximal_cuff)
        if q is not None:
            self.orientation.reset_to(q)
            self.heading.rebase()
        else:
            self.orientation.reset(keep_bias=True)
            self.heading.reset()
        self.gaps.append((t, gap, "bridged" if q is not None else "restarted"))

    def _shoulder_prior(self, elbow: np.ndarray, t: float) -> np.ndarray | None:
        """Where the shoulder is expected now: the regression of the recent shoulder
        estimates on the elbow (``predict_shoulder``), else the nominal shoulder."""
        last = self._est.last_t
        te, est = self._est.since(last - ANCHOR_HISTORY_S) if last is not None else ((), None)
        if len(te) >= 10:
            return predict_shoulder(est["elbow"], est["shoulder"], elbow)
        return self.nominal_shoulder

    # ------------------------------------------------------------------ heading window
    def window_signals(self, t_now: float):
        """The processed signals of the current window: robot times, IMU joint acceleration
        in I (Eq. 1-2, low-passed, at the robot times), robot joint acceleration (low-passed)
        and robot joint positions; None when there is too little data."""
        hp = self.params
        t0 = t_now - hp.window_s - hp.settle_s
        ti, imu = self._imu.since(t0)
        tr, rob = self._rob.since(max(t0, ti[0] if len(ti) else t0))
        if len(ti) < 16 or len(tr) < 8:
            return None
        gd = angular_acceleration(imu["gyr"], self.fs_imu, hp.gyr_cutoff_hz, hp.filter_order)
        f = joint_specific_force(imu["acc"], imu["gyr"], gd, self.p_E)  # Eq. 1
        a = joint_acceleration(imu["quat"], f)  # Eq. 2
        a = lowpass(a, self.fs_imu, hp.acc_cutoff_hz, hp.filter_order, hp.zero_phase)
        keep = tr <= ti[-1]
        tr = tr[keep]
        pos = rob["elbow"][keep]
        if len(tr) < 8:
            return None
        a_r = np.column_stack([np.interp(tr, ti, a[:, k]) for k in range(3)])
        pdd = second_derivative(tr, pos)
        pdd = lowpass(pdd, self.fs_robot, hp.acc_cutoff_hz, hp.filter_order, hp.zero_phase)
        if tr[0] < self._signals_from:  # after a gap: the filters' start-up is not part of any window
            keep = tr >= self._signals_from
            tr, a_r, pdd, pos = tr[keep], a_r[keep], pdd[keep], pos[keep]
            if len(tr) < 8:
                return None
        return tr, a_r, pdd, pos

    def _update_heading(self, t_now: float) -> None:
        sig = self.window_signals(t_now)
        if sig is None:
            res = WindowResult(t_now, Verdict.SHORT, converged=self.heading.converged)
        else:
            res = self.heading.update(t_now, *sig)
        self.windows.append(res)
        if len(self.windows) > 20000:  # hours of updates: keep the recent ones
            del self.windows[:10000]
        if self.heading.converged and res.verdict == Verdict.ACCEPTED:
            self._reestimating = False

    # ------------------------------------------------------------------ output
    def _publish(self, t: float, s: RobotSample | None, slack: bool = False) -> TrackingState:
        flags = []
        imu_lost = self._t_imu is None or t - self._t_imu > self.lost_timeout_s
        robot_lost = s is None
        if imu_lost:
            flags.append("imu_lost")
        if robot_lost:
            flags.append("robot_lost")
        for name, until in self._flag_until.items():
            if t <= until:
                flags.append(name)
        if self._reestimating:
            flags.append("heading_reestimating")
        delta = self.heading.offset(t)
        q_RA = x_A = shoulder = angle = None
        if delta is not None and not imu_lost and self._quat is not None:
            q_RA, x_A = arm.pose_scalar(delta, self._quat, self.quat_SA)  # Eq. 9-10
        elbow = hand = None
        if s is not None and not slack:
            elbow = s.elbow
            hand = s.wrist_cuff
            if x_A is not None:
                l_A = self.upper_arm_length
                shoulder = np.array([elbow[0] - x_A[0] * l_A, elbow[1] - x_A[1] * l_A, elbow[2] - x_A[2] * l_A])  # Eq. 12
                angle = arm.elbow_angle_scalar(x_A, s.wrist_cuff - s.proximal_cuff)  # Eq. 11
        if shoulder is not None and self.heading.converged:
            self._n_est += 1
            if self._n_est % 5 == 0:
                i = self._est.append_row(t)
                self._est.data["elbow"][i] = elbow
                self._est.data["shoulder"][i] = shoulder
        if imu_lost or robot_lost or slack:
            status = DEGRADED
        elif self.heading.converged:
            status = OK
        else:
            status = CONVERGING
        st = TrackingState(t=t, shoulder=shoulder, elbow=elbow, hand=hand, nominal_shoulder=self.nominal_shoulder,
                           upper_arm_quat=q_RA, elbow_angle=angle, heading_offset=delta, status=status,
                           flags=tuple(flags), convergence=self.heading.convergence)
        self.state = st
        self._t_pub = t
        if self.diag is not None:
            self.diag.t.append(t)
            self.diag.quat.append(self._quat if self._quat is not None else np.full(4, np.nan))
            self.diag.offset.append(np.nan if delta is None else delta)
        return st


def make_inertial_tracker(info: SourceInfo, settings: Any = None, **options) -> InertialTracker:
    """The default (improved) inertial-robotic tracker; ``heading=`` overrides its parameters."""
    options.setdefault("heading", DEFAULT)
    return InertialTracker(info, settings, **options)


def make_published_tracker(info: SourceInfo, settings: Any = None, **options) -> InertialTracker:
    """The method exactly as published: grid search, 20-s windows, no drift compensation."""
    options.setdefault("heading", PUBLISHED)
    return InertialTracker(info, settings, **options)
