"""The online inertial-robotic tracker (Passon, Schauer, Seel 2020, sections 3.2-3.3).

Every sample passes the session's stream guard first (``tracking.stream_guard``:
plausibility, time stamps, device identity, stream loss); the tracker sees only what it
admits. Per IMU sample (100 Hz): one VQF 6-D update, append gyroscope, accelerometer and
quaternion to a ring buffer (queued; one VQF batch when anything reads them, same numbers).
Per robot sample (25 Hz): append the elbow to a ring buffer, publish one ``TrackingState``
(Eq. 9-12 with the heading offset valid at that moment). Every ``step_s`` (5 s) the heading estimator processes the window in one
vectorised batch (Eq. 1-8). So the tracker publishes at the robot's rate; while the robot
stream is lost it publishes on IMU samples at the same rate (flag ``robot_lost``).

Status: CONVERGING until the heading offset has converged (``convergence`` 0..1), then OK;
DEGRADED with ``imu_lost`` / ``robot_lost`` when a stream has been silent for more than
``lost_timeout_s`` (0.3 s, ``StreamGuard.silent``). The guard's flags (``invalid_sample``,
``time_jump``, ``foreign_device``) are published as it sets them; a clock jump it confirms
(verdict RESTART) restarts the tracker at the new clock. Robot samples with a slack rope
(``tracking.inertial.slack``) are rejected (``rope_slack``: no elbow, no shoulder, status
DEGRADED); the heading window bridges them. A robot sample gets the IMU orientation of its
own time (``tracking.inertial.imu_history``; none, ``robot_backlog``: older than its history,
or far behind the IMU outside a backlog's burst).

After an IMU gap (silent for more than ``lost_timeout_s``) the rule is:

- gap up to ``bridge_gap_s`` (30 s, the drift extrapolation limit of the heading estimator):
  the heading estimate is kept and extrapolated with its drift rate; the orientation filter
  restarts (keeping its bias) re-anchored in the old frame I: inclination from the first
  accelerometer sample, heading from the robot's arm pose with the last shoulder estimate
  (``tracking.inertial.reanchor``). Status is OK again with the first sample back (the
  estimate is shown); the heading is re-estimated in the background (flag
  ``heading_reestimating`` until the next accepted window, which absorbs the re-anchoring
  error: ``HeadingEstimator.rebase``). Until then the state is not judged (the flag is
  untrusted): the re-anchored shoulder is the one predicted from before the gap;
- longer gaps, or no shoulder estimate to re-anchor with: the heading is estimated afresh
  (status CONVERGING, ``heading_reestimating``), as after a time jump.

The heading offset is applied causally: a state at time t uses only the estimate computed
from samples up to t (held, or extrapolated with the estimated drift rate in the default).
Rest and low excitation (flags, the offset held, its uncertainty): ``tracking.inertial.rest``.

The thresholds named above, the lengths l_A and p_E and the nominal shoulder are the
session's ``TrackerConfig``; the method's parameters are ``InertialParams``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tracking.hal import ImuSample, RobotSample, SourceInfo
from tracking.inertial import arm
from tracking.inertial.body_calibration import BodyCalibrationParams, UpperArmLengthEstimator, published_calibration
from tracking.inertial.buffer import SampleBuffer
from tracking.inertial.heading import DEFAULT, PUBLISHED, HeadingEstimator, HeadingParams, Verdict, WindowResult
from tracking.inertial.imu_batch import process_imu
from tracking.inertial.imu_history import orientation_of, unpaired_detail
from tracking.inertial.lever_arm import LeverArmEstimator, LeverArmParams
from tracking.inertial.orientation import OrientationFilter
from tracking.inertial.reanchor import predict_shoulder, reanchored_quat, upper_arm_axis
from tracking.inertial.rest import RestParams, RestState
from tracking.inertial.slack import ArmSlackParams, InertialSlack
from tracking.inertial.slack_bridge import append_stand_in, bridge_burst, bridgeable
from tracking.inertial.window import window_signals
from tracking.state import CONVERGING, DEGRADED, OK, TrackingState
from tracking.stream_guard import Admission, StreamGuard
from tracking.tracker_config import TrackerConfig

ANCHOR_HISTORY_S = 20.0  # s of shoulder estimates behind the shoulder prior after an IMU gap


@dataclass(frozen=True)
class InertialParams:
    """The method's parameters (the patient's lengths and the fault thresholds are the
    session's ``TrackerConfig``).

    heading: HeadingParams (``DEFAULT`` or ``PUBLISHED``, or a variant of them).
    quat_SA: (4,) [w, x, y, z] segment-to-sensor alignment (A to S); None: identity (the
    sensor axes are the segment's).
    rest_bias, motion_bias: VQF's gyroscope bias estimation at rest / during motion.
    rest: RestParams (``tracking.inertial.rest``): rest detection, the heading through rest,
    its uncertainty and trust.
    body: the online estimation of the upper-arm length (``tracking.inertial.body_calibration``).
    lever: the online estimation of the IMU's lever arm p_E (``tracking.inertial.lever_arm``).
    slack: rope slack seen by the robot and the IMU together (``tracking.inertial.slack``).
    """

    heading: HeadingParams = DEFAULT
    quat_SA: tuple[float, float, float, float] | None = None
    rest_bias: bool = True
    motion_bias: bool = True
    rest: RestParams = RestParams()
    body: BodyCalibrationParams = BodyCalibrationParams()
    lever: LeverArmParams = LeverArmParams()
    slack: ArmSlackParams = ArmSlackParams()


DEFAULT_PARAMS = InertialParams(heading=DEFAULT)
PUBLISHED_PARAMS = InertialParams(heading=PUBLISHED, rest=RestParams(follow_bias=False),
                                  body=BodyCalibrationParams(enabled=False), lever=LeverArmParams(enabled=False),
                                  slack=ArmSlackParams(enabled=False))  # the paper's method: its cuff test alone


@dataclass(frozen=True)
class InertialCoefficients:
    """Constants derived once from the source's rates, the config and the params.

    fs_imu, fs_robot: Hz. p_E: (3,) m, the configured elbow relative to the sensor in frame A
    (Eq. 1; the sensor lies lateral, +z_A on a right arm, so the elbow is at -z_A from it): the
    prior of the lever-arm estimate. p_E_sd: (3,) m its sds.
    publish_period_s: least time between two states published on IMU samples (one robot
    period, less a rounding margin). imu_rows, robot_rows: ring-buffer capacities holding a
    heading window with its settling time and two steps; estimate_rows: every 5th shoulder
    estimate of ``ANCHOR_HISTORY_S``. orientation: keyword arguments of ``OrientationFilter``.
    """

    fs_imu: float
    fs_robot: float
    p_E: np.ndarray
    p_E_sd: np.ndarray
    publish_period_s: float
    imu_rows: int
    robot_rows: int
    estimate_rows: int
    orientation: dict

    @classmethod
    def derive(cls, info: SourceInfo, config: TrackerConfig, params: InertialParams) -> "InertialCoefficients":
        rates = info.rates
        if "imu" not in rates or "robot" not in rates:
            raise ValueError(f"inertial tracker: SourceInfo.rates needs 'imu' and 'robot' streams, got {sorted(rates)}")
        fs_imu, fs_robot = float(rates["imu"]), float(rates["robot"])
        hp = params.heading
        keep_s = hp.window_s + hp.settle_s + 2 * hp.step_s
        lateral = 1.0 if config.arm_side == "right" else -1.0  # lateral is +z_A on a right arm
        return cls(fs_imu=fs_imu, fs_robot=fs_robot,
                   p_E=np.array([config.sensor_to_elbow_m, 0.0, -lateral * config.sensor_lateral_m]),
                   p_E_sd=np.array([config.sensor_to_elbow_sd_m, params.lever.anterior_sd_m, config.sensor_lateral_sd_m]),
                   publish_period_s=1.0 / fs_robot - 1e-9,
                   imu_rows=int(keep_s * fs_imu) + 16, robot_rows=int(keep_s * fs_robot) + 16,
                   estimate_rows=int(ANCHOR_HISTORY_S * fs_robot / 5) + 4,
                   orientation=dict(rest_bias=params.rest_bias, motion_bias=params.motion_bias,
                                    tau_acc=hp.tau_acc, bias_sigma_init_dps=hp.bias_sigma_init_dps))


@dataclass
class InertialState:
    """Everything time-dependent that a restart (a confirmed clock jump) forgets.

    Times are s of the source clock, None before the first such sample. t_imu: newest IMU
    sample; t_rob: newest robot sample (slack or not); t_good: newest robot sample that was not
    slack; t_imu_at_robot: t_imu when the previous robot sample came; t_pub: last published
    state. next_update: time of the next heading update. quat: latest 6-D quaternion (S to I).
    reestimating: the heading is being estimated afresh or re-estimated after a gap. last_robot:
    the newest accepted robot sample that was not slack. signals_from: heading windows use
    signals from this time on (after a gap). gaps: the IMU gaps (time back, gap s,
    "bridged"|"restarted"). imu, robot: ring buffers of the heading window's signals (imu
    "drift": the bias drift C per sample, rad; "quat": the IMU history); estimates: the shoulder
    estimates behind the shoulder prior after an IMU gap. rest: the rest bookkeeping
    (``tracking.inertial.rest.RestState``).
    """

    imu: SampleBuffer
    robot: SampleBuffer
    estimates: SampleBuffer
    t_imu: float | None = None
    t_rob: float | None = None
    t_good: float | None = None
    t_imu_at_robot: float | None = None
    t_pub: float = -math.inf
    next_update: float | None = None
    quat: np.ndarray | None = None
    reestimating: bool = False
    last_robot: RobotSample | None = None
    signals_from: float = -math.inf
    gaps: list[tuple[float, float, str]] = field(default_factory=list)
    rest: RestState = field(default_factory=RestState)

    @classmethod
    def empty(cls, coeffs: InertialCoefficients, reestimating: bool = False) -> "InertialState":
        return cls(imu=SampleBuffer(coeffs.imu_rows, {"gyr": (3,), "acc": (3,), "quat": (4,), "drift": ()}),
                   robot=SampleBuffer(coeffs.robot_rows, {"elbow": (3,)}),
                   estimates=SampleBuffer(coeffs.estimate_rows, {"elbow": (3,), "shoulder": (3,)}),
                   reestimating=reestimating)


@dataclass
class Diagnostics:
    """What the tracker did, for evaluations (off by default). Per published state:
    t, the 6-D quaternion (S to I), the applied offset and its uncertainty (rad, NaN while
    undefined), the arm at rest. (The heading updates are the tracker's ``windows``.)"""

    t: list = field(default_factory=list)
    quat: list = field(default_factory=list)
    offset: list = field(default_factory=list)
    sigma: list = field(default_factory=list)
    rest: list = field(default_factory=list)

    def arrays(self) -> dict[str, np.ndarray]:
        return {"t": np.asarray(self.t), "quat": np.asarray(self.quat).reshape(-1, 4),
                "offset": np.asarray(self.offset, dtype=float), "sigma": np.asarray(self.sigma, dtype=float),
                "rest": np.asarray(self.rest, dtype=bool)}


class InertialTracker:
    """Online hybrid estimator for an end-effector robot with one upper-arm IMU.

    info: the source's SourceInfo (IMU and robot rates). config: the session's
    TrackerConfig (lengths, nominal shoulder, fault thresholds; None:
    ``TrackerConfig.from_source(info)``, the device's values). params: InertialParams (the
    heading estimation's parameters, sensor alignment, bias estimation). diagnostics: keep
    ``diag`` (per state: quaternion and applied offset).

    Like ``vqf.PyVQF``: ``params`` and ``config`` are fixed, ``coeffs`` derived from them
    once, and ``_st`` (InertialState) is everything a restart forgets. ``windows`` (every
    heading update) and the orientation filter's bias outlive restarts.
    """

    def __init__(self, info: SourceInfo, config: TrackerConfig | None = None,
                 params: InertialParams = DEFAULT_PARAMS, *, diagnostics: bool = False):
        self.info = info
        self.config = config if config is not None else TrackerConfig.from_source(info)
        self.params = params
        self.coeffs = InertialCoefficients.derive(info, self.config, params)
        cfg = self.config
        self.nominal_shoulder = None if cfg.nominal_shoulder is None else np.asarray(cfg.nominal_shoulder, dtype=float)
        self.quat_SA = None if params.quat_SA is None else np.asarray(params.quat_SA, dtype=float)
        self.guard = StreamGuard(info, cfg)
        self.slack = None if cfg.slack_tolerance_m is None else InertialSlack(cfg.slack_tolerance_m, params.slack, self.guard.hold)
        self.orientation = OrientationFilter(self.coeffs.fs_imu, **self.coeffs.orientation)
        self.heading = HeadingEstimator(params.heading, self.coeffs.fs_robot)
        # the patient's geometry outlives restarts, like the orientation filter's bias
        self.body = UpperArmLengthEstimator(cfg.upper_arm_length_m, cfg.upper_arm_length_sd_m, self.nominal_shoulder, params.body)
        configured = self.coeffs.p_E if params.lever.lateral else self.coeffs.p_E * [1.0, 1.0, 0.0]
        self.lever = LeverArmEstimator(self.coeffs.p_E, self.coeffs.p_E_sd, configured, params.lever)
        self.body_calibration = published_calibration(self.body, self.lever)
        self._n_est = 0  # shoulder estimates published while converged (every 5th is kept)
        self.diag = Diagnostics() if diagnostics else None
        self.state: TrackingState | None = None
        self.windows: list[WindowResult] = []
        self.heading_uncertainty: float | None = None  # rad, of the latest state's offset (None: undefined)
        self._st = InertialState.empty(self.coeffs)
        self._pose_cache: tuple | None = None  # (delta, quat, arm.pose_floats of them)
        self._imu_queue: list[tuple] = []  # admitted IMU samples not yet processed: (t, gyr, acc, dt or None, missed)

    @property
    def gaps(self) -> list[tuple[float, float, str]]:
        """The IMU gaps since the last restart: (time back s, gap s, "bridged"|"restarted")."""
        return self._st.gaps

    # ------------------------------------------------------------------ input
    def push(self, sample) -> TrackingState | None:
        """Consume one sample; return the state published for it, if any. Every sample
        passes the stream guard first (``tracking.stream_guard``: plausibility, time,
        device identity); what it refuses is never used."""
        admission = self.guard.admit(sample)
        if admission is Admission.REFUSE:
            return None
        if admission is Admission.RESTART:
            self._restart()
        if isinstance(sample, ImuSample):
            return self._push_imu(sample.t, sample.gyr, sample.acc)
        if isinstance(sample, RobotSample):
            return self._push_robot(sample)
        return None  # other sample types are not ours

    def _restart(self) -> None:
        """Forget everything time-dependent (a confirmed clock jump): the state, the
        orientation (its bias kept), the slack detector's reference, the heading."""
        self._process_imu()  # the samples of the old clock first
        self._st = InertialState.empty(self.coeffs, reestimating=True)
        self.orientation.reset(keep_bias=True)
        if self.slack is not None:
            self.slack.reset()
        self.heading.reset()

    def _push_imu(self, t: float, gyr: np.ndarray, acc: np.ndarray) -> TrackingState | None:
        """Queue an admitted IMU sample (``_process_imu`` runs the queue when anything reads
        the orientation or the buffers: the next robot sample, a state, a gap)."""
        st = self._st
        last = st.t_imu
        missed = 0
        if last is not None:
            if t - last > self.config.lost_timeout_s:
                self._process_imu()
                self._after_imu_gap(t, t - last, acc)
            else:
                # samples missed since the last one (refused by the guard, dropped on the way):
                # the filter steps a fixed period per update, so their rotation is integrated at
                # this sample's rate instead of lost (a tenth of the samples refused would lose a
                # tenth of every turn: the heading, and with it the shoulder, off)
                missed = max(round((t - last) * self.coeffs.fs_imu) - 1, 0)
        self._imu_queue.append((t, gyr, acc, None if last is None else t - last, missed))
        st.t_imu = t
        if st.t_rob is not None and self.guard.silent("robot", t) and t - st.t_pub >= self.coeffs.publish_period_s:
            self._process_imu()
            return self._publish(t, None, self._st.quat)
        return None

    def _process_imu(self) -> None:
        """The queued IMU samples into the orientation and the buffer (``imu_batch.process_imu``)."""
        if self._imu_queue:
            queue, self._imu_queue = self._imu_queue, []
            self._st.quat = process_imu(queue, self.orientation, self._st.rest.drift, self._st.imu)

    def _push_robot(self, s: RobotSample) -> TrackingState | None:
        self._process_imu()
        t, st = s.t, self._st
        burst, st.t_imu_at_robot = st.t_imu == st.t_imu_at_robot, st.t_imu
        quat = None if st.quat is None else orientation_of(t, st.t_imu, st.quat, st.imu, self.config.lost_timeout_s, burst)
        if quat is None and st.quat is not None:  # no orientation of its moment: no shoulder
            self.guard.hold("robot_backlog", t, unpaired_detail(t, st.t_imu, st.imu))
        fresh = quat is not None and t - st.t_imu <= self.config.lost_timeout_s
        slack = self.slack is not None and self.slack.check(t, s, self._axis(t, quat) if fresh else None, self.body.length_m)
        gap = st.t_good is not None and t - st.t_good > self.config.lost_timeout_s
        bridged = gap and bridgeable(t, st.t_good, st.robot.last_t, self.config.lost_timeout_s)
        st.t_rob = t
        if slack:
            self.guard.hold("rope_slack", t)
            if (not gap or bridged) and len(st.robot) >= 2:
                append_stand_in(st.robot, t)  # keeps the heading window's sampling uniform
            return self._publish(t, s, quat, slack=True)
        if bridged:
            bridge_burst(st.robot, st.t_good, st.last_robot.elbow, t, s.elbow)
        elif gap:
            st.robot.clear()  # the window's second derivative must not span the gap
            st.signals_from = max(st.signals_from, t + self.params.heading.settle_s)
        st.t_good = t
        i = st.robot.append_row(t)
        st.robot.data["elbow"][i] = s.elbow
        st.last_robot = s
        if st.next_update is None:
            st.next_update = t + self.params.heading.first_window_s  # first update, then every step_s
        elif t >= st.next_update:
            self._update_heading(t)
            while st.next_update <= t:
                st.next_update += self.params.heading.step_s
        return self._publish(t, s, quat)

    def _after_imu_gap(self, t: float, gap: float, acc: np.ndarray) -> None:
        """The IMU is back after ``gap`` s: re-anchor the orientation and keep the heading
        (gap <= bridge_gap_s and a shoulder estimate to anchor with), else start afresh."""
        st = self._st
        st.imu.clear()
        st.robot.clear()
        st.signals_from = t + self.params.heading.settle_s
        st.reestimating = True
        q = None
        r = st.last_robot
        if (gap <= self.config.bridge_gap_s and self.heading.defined and r is not None
                and t - r.t <= self.config.lost_timeout_s and math.isfinite(float(np.sum(acc))) and np.any(acc)):
            shoulder = self._shoulder_prior(r.elbow, t)
            x_A = None if shoulder is None else upper_arm_axis(r.elbow, shoulder)
            if x_A is not None:
                q = reanchored_quat(acc, x_A, self._offset(t), self.quat_SA, r.wrist_cuff - r.proximal_cuff)
        if q is not None:
            self.orientation.reset_to(q)
            self.heading.rebase()
        else:
            self.orientation.reset(keep_bias=True)
            self.heading.reset()
        st.gaps.append((t, gap, "bridged" if q is not None else "restarted"))

    def _shoulder_prior(self, elbow: np.ndarray, t: float) -> np.ndarray | None:
        """Where the shoulder is expected now: the regression of the recent shoulder
        estimates on the elbow (``predict_shoulder``), else the nominal shoulder."""
        estimates = self._st.estimates
        last = estimates.last_t
        te, est = estimates.since(last - ANCHOR_HISTORY_S) if last is not None else ((), None)
        if len(te) >= 10:
            return predict_shoulder(est["elbow"], est["shoulder"], elbow)
        return self.nominal_shoulder

    # ------------------------------------------------------------------ heading window
    def window_signals(self, t_now: float, span_s: float | None = None, basis: bool = False):
        """``tracking.inertial.window.window_signals`` of the last ``span_s`` (default: the heading
        window and its settling) with the applied lever arm, or the basis of Eq. 18."""
        hp = self.params.heading
        self._process_imu()
        return window_signals(self._st.imu, self._st.robot, t_now - (span_s or hp.window_s + hp.settle_s),
                              self._st.signals_from, None if basis else self.lever.applied,
                              self.coeffs.fs_imu, self.coeffs.fs_robot, hp)

    def _update_heading(self, t_now: float) -> None:
        sig = self.window_signals(t_now)
        if sig is None:
            res = WindowResult(t_now, Verdict.SHORT, converged=self.heading.converged)
        else:
            res = self.heading.update(t_now, *sig)
        if self.lever.due(res.verdict == Verdict.ACCEPTED and res.converged):  # Eq. 20-21 at this heading
            sig = self.window_signals(t_now, self.params.lever.window_s + self.params.heading.settle_s, basis=True)
            self.lever.update_window(t_now, sig, res.estimate, res.t_ref, self.heading.rate)
        self.windows.append(res)
        self.body.close_window(self.heading.converged)
        self.body_calibration = published_calibration(self.body, self.lever)
        if len(self.windows) > 20000:  # hours of updates: keep the recent ones
            del self.windows[:10000]
        if self._st.rest.after_window(res, self.heading, self.orientation.bias, self.params.rest):
            self._st.imu.data["drift"][:] = 0.0
        if self.heading.converged and res.verdict == Verdict.ACCEPTED:
            self._st.reestimating = False

    # ------------------------------------------------------------------ output
    def _offset(self, t: float) -> float | None:
        """The heading offset applied at t (rad): held at rest, else the estimator's line
        plus the bias drift C."""
        return self._st.rest.offset(self.heading.offset(t))

    def _pose(self, delta: float, quat: np.ndarray) -> tuple[tuple[float, ...], tuple[float, float, float]]:
        """Eq. 9-10 for the 6-D quaternion quat (S to I) at the heading offset delta (rad), floats
        (``arm.pose_floats``); the slack test and the state of a robot sample ask for it once."""
        c = self._pose_cache
        if c is not None and c[0] == delta and c[1] is quat:
            return c[2]
        out = arm.pose_floats(delta, quat, self.quat_SA)
        self._pose_cache = (delta, quat, out)
        return out

    def _axis(self, t: float, quat: np.ndarray) -> tuple[float, float, float]:
        """x_A in R at t (quat: of t) for the slack test (``arm.axis_in_R``: x, y NaN without a heading)."""
        delta = self._offset(t)
        return arm.axis_in_R(None, quat, self.quat_SA) if delta is None else self._pose(delta, quat)[1]

    def _publish(self, t: float, s: RobotSample | None, quat: np.ndarray | None, slack: bool = False) -> TrackingState:
        # quat: the IMU orientation of t (a robot backlog after a stall lags the IMU by seconds)
        st = self._st
        flags = []
        imu_lost = self.guard.silent("imu", t)
        robot_lost = s is None  # published on an IMU sample: the robot is silent (``guard.silent``)
        if imu_lost:
            flags.append("imu_lost")
        if robot_lost:
            flags.append("robot_lost")
        flags += self.guard.flags(t)
        if st.reestimating:
            flags.append("heading_reestimating")
        if st.t_imu is not None:
            forearm = None if s is None or slack else s.wrist_cuff - s.proximal_cuff  # the hinge reference's
            st.rest.observe(t, min(max(t - st.t_pub, 0.0), 1.0), st.imu, st.robot, self.orientation, self.heading,
                            self.params.rest, forearm, None if imu_lost else st.quat, self.quat_SA)
        delta = self._offset(t)
        self.heading_uncertainty = sigma = None if delta is None else st.rest.sigma(t, self.params.rest)
        flags += st.rest.flags(sigma, self.params.rest)
        q_RA = x_A = shoulder = angle = None
        if delta is not None and not imu_lost and quat is not None:
            q, x_A = self._pose(delta, quat)  # Eq. 9-10
            q_RA = np.array(q)
        elbow = hand = None
        if s is not None and not slack:
            elbow = s.elbow
            hand = s.wrist_cuff
            if x_A is not None:
                l_A = self.body.length_m
                (ex, ey, ez), (wx, wy, wz), (px, py, pz) = elbow.tolist(), hand.tolist(), s.proximal_cuff.tolist()
                shoulder = np.array([ex - x_A[0] * l_A, ey - x_A[1] * l_A, ez - x_A[2] * l_A])  # Eq. 12
                angle = arm.elbow_angle_scalar(x_A, (wx - px, wy - py, wz - pz))  # Eq. 11
        if shoulder is not None and self.heading.converged:
            self.body.add((ex, ey, ez), x_A)  # (the floats of Eq. 12's elbow)
            self._n_est += 1
            if self._n_est % 5 == 0:
                i = st.estimates.append_row(t)
                st.estimates.data["elbow"][i] = elbow
                st.estimates.data["shoulder"][i] = shoulder
        if imu_lost or robot_lost or slack or (s is not None and st.quat is not None and quat is None):
            status = DEGRADED
        elif self.heading.converged:
            status = OK
        else:
            status = CONVERGING
        out = TrackingState.publish(t=t, shoulder=shoulder, elbow=elbow, hand=hand, nominal_shoulder=self.nominal_shoulder,
                                    upper_arm_quat=q_RA, elbow_angle=angle, gh_angles=None, heading_offset=delta,
                                    status=status, flags=tuple(flags), flag_details=self.guard.details(flags),
                                    convergence=self.heading.convergence, body_calibration=self.body_calibration)
        self.state = out
        st.t_pub = t
        if self.diag is not None:
            self.diag.t.append(t)
            self.diag.quat.append(quat if quat is not None else np.full(4, np.nan))
            self.diag.offset.append(np.nan if delta is None else delta)
            self.diag.sigma.append(np.nan if sigma is None else sigma)
            self.diag.rest.append("at_rest" in flags)
        return out

    def diagnostics(self) -> Diagnostics | None:
        """The heading-offset record (made with ``diagnostics=True``), else None."""
        return self.diag

    def close(self) -> None:
        self._process_imu()  # nothing to release (pure computation); the queue is processed


def make_inertial_tracker(info: SourceInfo, config: TrackerConfig | None = None, *,
                          params: InertialParams = DEFAULT_PARAMS, diagnostics: bool = False) -> InertialTracker:
    """The default (improved) inertial-robotic tracker; ``params`` overrides its parameters."""
    return InertialTracker(info, config, params, diagnostics=diagnostics)


def make_published_tracker(info: SourceInfo, config: TrackerConfig | None = None, *,
                           diagnostics: bool = False) -> InertialTracker:
    """The method exactly as published: grid search, 20-s windows, no drift compensation."""
    return InertialTracker(info, config, PUBLISHED_PARAMS, diagnostics=diagnostics)
