"""Online optical-exoskeleton tracker (section 3.3): encoder samples and the two cameras'
frames in, one ``TrackingState`` per pair of frames out.

Per frame pair: marker poses in the cameras (``detector``: "improved" (default), "paper"
or "pnp", the RGB-only variant), the camera poses from PyBullet forward kinematics of the
encoder values (Eq. 6), markers in E (Eq. 7), GH and elbow centres (Eq. 8-9), the arm pose
(section 3.3.4) and the GH angles referred to the acromion marker (Eq. 10).

Timing (``sync``): the paper pairs each frame with the latest encoder sample ("hold");
the improved tracker extrapolates the encoder values linearly from the last two samples
to the frame's exposure time ("extrapolate"), removing the lag of unsynchronised cameras.

Published state (robot frame R = exoskeleton base frame E, m, rad): shoulder = GH centre,
elbow = elbow centre, hand = the wrist centre (``wrist_estimate``: the elbow extended by the
patient's forearm length along the exoskeleton's forearm; the game adds the source's
``cuff_to_palm_m``), upper_arm_quat = segment frame A, elbow_angle = exoskeleton elbow
reading + 90 deg (its zero is the fitting posture), gh_angles (YXZ).

A marker not seen (flag ``marker_m0_unseen`` / ``marker_m1_unseen``, status DEGRADED):
m0 -> its last orientation is held for at most ``M0_HOLD_S`` (0.25 s, ~16 frames), placed
so that its GH centre is the one m1 carries (``GhInMarker1``; the last pose itself when m1
is not seen either); after
that the GH centre comes from m1 alone (the GH centre is a fixed point of the humerus, so
fixed in m1's frame: ``GhInMarker1``) and there are no GH angles (they are referred to the
acromion); a held pose is never used longer, because a shoulder that leaves r0's view is
often a compensating one. m1 -> no arm pose and no GH angles, the shoulder from m0, the
elbow from the encoders alone (``exo_arm``, ~2 cm; it keeps the hand on the forearm).
Neither marker: no shoulder, status LOST.

Streams: every sample passes the stream guard first (``tracking.stream_guard``: encoder
and image plausibility, time stamps, device identity; its flags are published). While a
camera or the encoders have been silent for ``lost_timeout_s`` (0.3 s) no frame pair can be
estimated: the tracker publishes LOST states (no shoulder, so nothing is judged) at the
camera rate on whatever samples still come, flagged ``camera_lost`` / ``exo_lost``; encoder
values are never extrapolated across such a gap.

``make_exoskeleton_angle_tracker``: the prevailing approach the paper criticises: the
arm pose read off the exoskeleton's upper-arm link (its fitting-posture offset applied),
referred to a fixed shoulder girdle (the fitting posture's).
"""
from __future__ import annotations

import os
from collections import deque
from dataclasses import dataclass
from enum import StrEnum

import cv2
import numpy as np

from tracking.geometry.camera import CameraIntrinsics
from tracking.geometry.exoskeleton_links import CAMERA_LINKS, HAND_LINK, UPPER_ARM_LINK, urdf_path
from tracking.geometry.optical_calibration import OpticalCalibration
from tracking.geometry.rotations import wrap_angle
from tracking.geometry.se3 import quat_from_R
from tracking.hal import CameraFrame, ExoSample, Sample, SourceInfo, stream_key
from tracking.optical.exo_kinematics import ExoKinematics
from tracking.optical.markers import DETECTORS, MarkerPose
from tracking.optical.pnp import detect_marker_pnp
from tracking.optical.pose_chain import arm_gh_angles, arm_pose, arm_segment_rot, joint_from_marker, marker_in_exo
from tracking.optical.smoothing import PoseAlphaBeta
from tracking.state import DEGRADED, LOST, OK, TrackingState
from tracking.stream_guard import Admission, StreamGuard
from tracking.tracker_config import TrackerConfig

ALL_DETECTORS = dict(DETECTORS, pnp=detect_marker_pnp)
M0_HOLD_S = 0.25  # s: longest gap of marker m0 bridged by its last pose (~16 frames at 66.6 Hz)
ELBOW_LINK, WRIST_LINK = "l6", HAND_LINK  # the exoskeleton's elbow and wrist joint links


class SyncMode(StrEnum):
    """How a frame gets its encoder values (see the module docstring)."""

    HOLD = "hold"  # the latest encoder sample (the paper)
    EXTRAPOLATE = "extrapolate"  # linear from the last two samples to the frame's exposure time


def wrist_estimate(links: dict, p_elbow: np.ndarray, forearm_length: float | None) -> np.ndarray:
    """Wrist centre (3,) m in E: the elbow centre ``p_elbow`` extended by the patient's
    ``forearm_length`` (m) along the exoskeleton's forearm (its elbow joint to its wrist
    joint, links l6 -> l9, from the encoders); without a forearm length, the handle's wrist
    joint itself."""
    wrist_joint = links[WRIST_LINK][:3, 3]
    if forearm_length is None:
        return wrist_joint.copy()
    u = wrist_joint - links[ELBOW_LINK][:3, 3]
    return p_elbow + forearm_length * u / np.linalg.norm(u)


def exo_arm(links: dict, cal: OpticalCalibration) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The arm as the exoskeleton's encoders alone give it: T_arm^E (4, 4) from the upper-arm
    link and its fitting-posture offset (``cal.T_arm_l5``), and the shoulder and elbow
    centres (3,) m half the humerus length either side of the arm frame's origin (the
    midpoint). The exoskeleton-angle baseline's estimate; the optical tracker's elbow
    while m1 is not seen."""
    T_arm = links[UPPER_ARM_LINK] @ cal.T_arm_l5
    half_length = float(np.linalg.norm(cal.T_arm_m1[:3, 3] - cal.T_elw_m1[:3, 3]))
    z = T_arm[:3, 2]
    return T_arm, T_arm[:3, 3] - half_length * z, T_arm[:3, 3] + half_length * z


class GhInMarker1:
    """The GH centre in marker m1's frame (m), for the frames where m0 is not seen.

    Starts from the design value (``OpticalCalibration``: the arm frame's origin is the
    midpoint of the GH and elbow centres, so c = 2 t_arm^m1 - t_elw^m1) and is re-estimated
    as the running mean of T_m1^-1 p_GH over the frames where both markers are seen (the
    design value carries the camera-mount errors; the mean over a few seconds does not)."""

    def __init__(self, cal: OpticalCalibration, window: int = 600):
        self.c = 2.0 * cal.T_arm_m1[:3, 3] - cal.T_elw_m1[:3, 3]
        self.window, self.n = window, 0

    def update(self, T_m1_E: np.ndarray, p_gh: np.ndarray) -> None:
        R, t = T_m1_E[:3, :3], T_m1_E[:3, 3]
        self.n = min(self.n + 1, self.window)
        self.c = self.c + (R.T @ (p_gh - t) - self.c) / self.n

    def gh_centre(self, T_m1_E: np.ndarray) -> np.ndarray:
        return T_m1_E[:3, :3] @ self.c + T_m1_E[:3, 3]


@dataclass
class FrameEstimate:
    """Everything the pose chain computed for one frame pair (None where not available)."""

    t: float
    T_m0_E: np.ndarray | None
    T_m1_E: np.ndarray | None
    T_arm_E: np.ndarray | None
    gh: np.ndarray | None
    status0: str
    status1: str


def _check_info(info: SourceInfo, need_cameras: bool = True) -> None:
    if info.robot_kind != "exoskeleton":
        raise ValueError(f"optical tracker: source {info.name!r} is a {info.robot_kind!r} robot, expected an exoskeleton")
    if not info.exo_joints:
        raise ValueError(f"optical tracker: source {info.name!r} reports no exo_joints")
    if need_cameras and not {"r0", "r1"} <= set(info.cameras):
        raise ValueError(f"optical tracker: source {info.name!r} has cameras {info.cameras}, expected r0 and r1")


def extrapolated_joints(t0: float, q0: np.ndarray, t1: float, q1: np.ndarray, t: float) -> np.ndarray:
    """Joint values (J,) at t s on the line through the encoder samples q0 at t0 and q1 at t1
    (rad or m). A revolute joint read as an angle in [-pi, pi) jumps by 2 pi where it crosses
    pi, so its rate is the wrapped difference (a prismatic joint's difference, metres, is far
    below pi and unchanged); the straight difference extrapolated such a crossing by ~3 rad."""
    d = q1 - q0
    d = np.where(np.abs(d) > np.pi, wrap_angle(d), d)  # (only there: elsewhere d to the last bit)
    return q1 + d * (t - t1) / (t1 - t0)


class _ExoJoints:
    """The last two encoder samples; joint values at any time by hold or extrapolation."""

    def __init__(self, n: int, sync: SyncMode | str):
        try:
            self.sync = SyncMode(sync)
        except ValueError:
            raise ValueError(f"sync: expected one of {[m.value for m in SyncMode]}, got {sync!r}") from None
        self.n = n
        self.hist: deque = deque(maxlen=2)

    def push(self, s: ExoSample) -> None:
        """One encoder sample the stream guard admitted (its shape, values and time checked)."""
        self.hist.append((s.t, np.asarray(s.joints, float)))

    def clear(self) -> None:
        self.hist.clear()

    def at(self, t: float) -> np.ndarray | None:
        if not self.hist:
            return None
        t1, q1 = self.hist[-1]
        if self.sync is SyncMode.HOLD or len(self.hist) < 2:
            return q1
        t0, q0 = self.hist[0]
        return extrapolated_joints(t0, q0, t1, q1, t)


class OpticalTracker:
    """The optical-exoskeleton estimator; see the module docstring.

    config: the session's TrackerConfig (arm side, nominal shoulder; None:
    ``TrackerConfig.from_source(info)``); without a nominal shoulder the first GH centre
    estimate becomes it. options: detector ("improved" | "paper" | "pnp"), sync ("extrapolate" | "hold"),
    smoothing (alpha-beta filter of each marker pose in its camera frame; default: on
    except for the paper's detector),
    calibration (OpticalCalibration, a JSON path, or None for the source's design values),
    keep_history (bool: keep a FrameEstimate per frame pair in ``history``)."""

    def __init__(self, info: SourceInfo, config: TrackerConfig | None = None, detector: str = "improved",
                 sync: SyncMode | str = SyncMode.EXTRAPOLATE, calibration=None, keep_history: bool = False,
                 smoothing: bool | None = None):
        config = config if config is not None else TrackerConfig.from_source(info)
        _check_info(info)
        if detector not in ALL_DETECTORS:
            raise ValueError(f"detector: expected one of {sorted(ALL_DETECTORS)}, got {detector!r}")
        # OpenCV's thread pool costs more CPU than it saves on 128x128 images and small ROIs
        # (and the machines are shared): the detection runs OpenCV single-threaded (process-wide).
        cv2.setNumThreads(1)
        self.info = info
        self.detect = ALL_DETECTORS[detector]
        self.intr = CameraIntrinsics.from_params(info.params)
        if isinstance(calibration, (str, bytes, os.PathLike)):
            calibration = OpticalCalibration.load(calibration)
        self.cal = calibration or OpticalCalibration.from_params(info.params)
        self.arm_side = config.arm_side
        self.kin = ExoKinematics(info.exo_joints, self.cal.exo_base, urdf_path(self.arm_side))
        self.joints = _ExoJoints(len(info.exo_joints), sync)
        self.elbow_index = info.exo_joints.index("elbow") if "elbow" in info.exo_joints else None
        self.pending: dict[str, tuple[float, MarkerPose]] = {}
        if smoothing is None:
            smoothing = detector != "paper"
        # r0 is fixed to the base and the acromion moves slowly: stronger smoothing there; the
        # gains rise with the marker's speed (recorded arms move it 4-5x faster than the datasets)
        self.smoothers = {"r0": PoseAlphaBeta(alpha=0.15, beta=0.02, alpha_fast=0.4),
                          "r1": PoseAlphaBeta(alpha=0.3, beta=0.04, alpha_fast=0.5)} if smoothing else None
        self.half_period = 0.5 / info.rates.get("camera", 66.6)
        self.last_m0: np.ndarray | None = None
        self.last_m0_t = -np.inf
        self.gh_in_m1 = GhInMarker1(self.cal)
        self.nominal = None if config.nominal_shoulder is None else np.asarray(config.nominal_shoulder, float)
        self.keep_history = keep_history
        self.history: list[FrameEstimate] = []
        self.state: TrackingState | None = None
        self.guard = StreamGuard(info, config)
        self.t_start: float | None = None  # first admitted sample, s
        self.t_pub = -np.inf  # last published state, s

    def push(self, sample: Sample) -> TrackingState | None:
        admission = self.guard.admit(sample)
        if admission is Admission.REFUSE:
            return self._lost_streams(self.guard.last(stream_key(sample)))
        if admission is Admission.RESTART:  # the clock jumped for good: forget the old one's samples
            self.joints.clear()
            self.pending.clear()
            self.last_m0_t = -np.inf
            if self.smoothers is not None:
                for f in self.smoothers.values():
                    f.reset()
        if self.t_start is None:
            self.t_start = sample.t
        if isinstance(sample, ExoSample):
            self.joints.push(sample)
            return self._lost_streams(sample.t)
        if not isinstance(sample, CameraFrame) or sample.camera_id not in ("r0", "r1"):
            return None
        pose = self.detect(sample.rgb, sample.depth, self.intr)
        if self.smoothers is not None and pose.T is not None:  # a gap resets the filter at its next update
            pose.T = self.smoothers[sample.camera_id].update(sample.t, pose.T)
        self.pending[sample.camera_id] = (sample.t, pose)
        if len(self.pending) < 2:
            return self._lost_streams(sample.t)
        (t0, p0), (t1, p1) = self.pending["r0"], self.pending["r1"]
        if abs(t0 - t1) > self.half_period:  # frames of different exposures: keep the newer one
            older = "r0" if t0 < t1 else "r1"
            del self.pending[older]
            return self._lost_streams(sample.t)
        self.pending.clear()
        self.state = self._estimate(max(t0, t1), p0, p1)
        self.t_pub = self.state.t
        return self.state

    def _lost_flags(self, t: float) -> list[str]:
        """``camera_lost`` / ``exo_lost`` for the streams silent at t (``StreamGuard.silent``;
        a stream never seen counts once the session has run ``lost_timeout_s``)."""
        g = self.guard
        started = self.t_start is not None and t - self.t_start > g.lost_timeout_s
        flags = []
        if any(g.silent(f"camera_{c}", t) and (started or g.last(f"camera_{c}") is not None) for c in ("r0", "r1")):
            flags.append("camera_lost")
        if g.silent("exo", t) and (started or g.last("exo") is not None):
            flags.append("exo_lost")
        return flags

    def _lost_streams(self, t: float | None) -> TrackingState | None:
        """While a camera or the encoders are silent no frame pair can be estimated: a LOST
        state (no shoulder; the encoders' elbow and hand while they are alive) at the camera
        rate, on whatever samples still come, with the flags saying which stream is gone."""
        if t is None or t - self.t_pub < 2.0 * self.half_period - 1e-9:
            return None
        lost = self._lost_flags(t)
        if not lost:
            return None
        flags = lost + self.guard.flags(t)
        elbow = hand = None
        q = None if "exo_lost" in lost else self.joints.at(t)
        if q is not None:
            links = self.kin.link_poses(q, (UPPER_ARM_LINK, ELBOW_LINK, WRIST_LINK))
            elbow = exo_arm(links, self.cal)[2]
            hand = wrist_estimate(links, elbow, self.cal.forearm_length)
        self.state = TrackingState(t, None, elbow, hand, self.nominal, status=LOST, flags=tuple(sorted(set(flags))),
                                   flag_details=self.guard.details(flags))
        self.t_pub = t
        return self.state

    def _estimate(self, t: float, p0: MarkerPose, p1: MarkerPose) -> TrackingState:
        flags = set(self.guard.flags(t))
        q = None if self.guard.silent("exo", t) else self.joints.at(t)
        if q is None:  # no encoder values of now: the camera poses are unknown
            flags.add("exo_lost")
            return TrackingState(t, None, None, None, self.nominal, status=LOST, flags=tuple(sorted(flags)),
                                 flag_details=self.guard.details(flags))
        links = self.kin.link_poses(q, ("l0", UPPER_ARM_LINK, ELBOW_LINK, WRIST_LINK))
        cams = {c: links[CAMERA_LINKS[c]] @ self.cal.T_cam_link[c] for c in ("r0", "r1")}  # Eq. 6
        T_m0 = marker_in_exo(cams["r0"], p0.T) if p0.T is not None else None  # Eq. 7
        T_m1 = marker_in_exo(cams["r1"], p1.T) if p1.T is not None else None
        fresh_m0 = T_m0 is not None
        if fresh_m0:
            self.last_m0, self.last_m0_t = T_m0, t
        else:
            flags.add("marker_m0_unseen")
            T_m0 = self._bridged_m0(T_m1) if t - self.last_m0_t <= M0_HOLD_S else None
        if T_m1 is None:
            flags.add("marker_m1_unseen")
        if T_m0 is not None:
            p_gh = joint_from_marker(T_m0, self.cal.T_G_m0)[:3, 3]  # Eq. 8
            if fresh_m0 and T_m1 is not None:
                self.gh_in_m1.update(T_m1, p_gh)
        elif T_m1 is not None:
            p_gh = self.gh_in_m1.gh_centre(T_m1)  # m0 gone: the GH centre carried by m1
        else:
            p_gh = None
        if T_m1 is not None:
            p_elw = joint_from_marker(T_m1, self.cal.T_elw_m1)[:3, 3]  # Eq. 9
        else:  # the encoders' elbow (~2 cm), so that the game's palm stays on the forearm
            p_elw = exo_arm(links, self.cal)[2]
        hand = wrist_estimate(links, p_elw, self.cal.forearm_length)
        status = DEGRADED if flags & {"marker_m0_unseen", "marker_m1_unseen"} else OK
        if p_gh is None:
            self._record(t, None, T_m1, None, None, p0.status, p1.status)
            return TrackingState(t, None, p_elw, hand, self.nominal, status=LOST, flags=tuple(sorted(flags)),
                                 flag_details=self.guard.details(flags))
        if self.nominal is None:
            self.nominal = p_gh.copy()
        if T_m1 is None:
            self._record(t, T_m0, None, None, None, p0.status, p1.status)
            return TrackingState(t, p_gh, p_elw, hand, self.nominal, status=status, flags=tuple(sorted(flags)),
                                 flag_details=self.guard.details(flags))
        T_arm = arm_pose(p_gh, p_elw, T_m1[:3, :3], self.cal.T_arm_m1[:3, :3])
        gh = arm_gh_angles(T_m0, self.cal.T_G_m0, T_arm, self.arm_side) if T_m0 is not None else None  # Eq. 10
        self._record(t, T_m0, T_m1, T_arm, gh, p0.status, p1.status)
        elbow_angle = None if self.elbow_index is None else float(q[self.elbow_index] + np.pi / 2)
        return TrackingState(t, p_gh, p_elw, hand, self.nominal,
                             upper_arm_quat=quat_from_R(arm_segment_rot(T_arm[:3, :3], self.arm_side)),
                             elbow_angle=elbow_angle, gh_angles=gh, status=status, flags=tuple(sorted(flags)),
                             flag_details=self.guard.details(flags), convergence=1.0)

    def _bridged_m0(self, T_m1: np.ndarray | None) -> np.ndarray:
        """m0's pose in E (4, 4) for a frame that did not see it (within ``M0_HOLD_S`` of the
        last that did): its last orientation, moved so that its GH centre is the one m1
        carries (``GhInMarker1``), since the acromion keeps moving while it is out of view
        (reaching across: 4-5 cm forward); without m1, the last pose held."""
        T = self.last_m0.copy()
        if T_m1 is not None:
            T[:3, 3] = self.gh_in_m1.gh_centre(T_m1) - T[:3, :3] @ self.cal.T_G_m0[:3, 3]
        return T

    def _record(self, *args) -> None:
        if self.keep_history:
            self.history.append(FrameEstimate(*args))

    def diagnostics(self) -> list[FrameEstimate] | None:
        """The estimate of every frame pair (made with ``keep_history=True``), else None."""
        return self.history if self.keep_history else None

    def close(self) -> None:
        self.kin.close()


class ExoskeletonAngleTracker:
    """Baseline: the arm pose read off the exoskeleton's encoders alone (no cameras).
    config: as ``OpticalTracker`` (its nominal shoulder is the fitting posture's GH centre)."""

    def __init__(self, info: SourceInfo, config: TrackerConfig | None = None, calibration=None,
                 keep_history: bool = False):
        config = config if config is not None else TrackerConfig.from_source(info)
        _check_info(info, need_cameras=False)
        self.info = info
        self.guard = StreamGuard(info, config)
        self.arm_side = config.arm_side
        self.cal = calibration or OpticalCalibration.from_params(info.params, cameras=())
        self.kin = ExoKinematics(info.exo_joints, self.cal.exo_base, urdf_path(self.arm_side))
        self.n = len(info.exo_joints)
        self.elbow_index = info.exo_joints.index("elbow") if "elbow" in info.exo_joints else None
        self.R_G = self.cal.T_G_E_rest[:3, :3]
        self.nominal = self.cal.T_G_E_rest[:3, 3].copy()
        self.keep_history = keep_history
        self.history: list[FrameEstimate] = []
        self.state: TrackingState | None = None

    def push(self, sample: Sample) -> TrackingState | None:
        admission = self.guard.admit(sample)
        if not isinstance(sample, ExoSample):
            return None
        if admission is Admission.REFUSE:  # said at the encoders' own clock, never at a refused stamp
            t = self.guard.last("exo")
            if t is None:
                return None
            flags = self.guard.flags(t)
            self.state = TrackingState(t, None, None, None, self.nominal, status=LOST, flags=tuple(flags),
                                       flag_details=self.guard.details(flags))
            return self.state
        q = np.asarray(sample.joints, float)
        flags = self.guard.flags(sample.t)
        links = self.kin.link_poses(q, (UPPER_ARM_LINK, ELBOW_LINK, WRIST_LINK))
        T_arm, shoulder, elbow = exo_arm(links, self.cal)
        gh = arm_gh_angles(np.eye(4), self.cal.T_G_E_rest, T_arm, self.arm_side)
        if self.keep_history:
            self.history.append(FrameEstimate(sample.t, self.cal.T_m0_E_rest, None, T_arm, gh, "exo", "exo"))
        elbow_angle = None if self.elbow_index is None else float(q[self.elbow_index] + np.pi / 2)
        self.state = TrackingState(sample.t, shoulder, elbow, wrist_estimate(links, elbow, self.cal.forearm_length),
                                   self.nominal,
                                   upper_arm_quat=quat_from_R(arm_segment_rot(T_arm[:3, :3], self.arm_side)),
                                   elbow_angle=elbow_angle, gh_angles=gh, status=OK, flags=tuple(flags),
                                   flag_details=self.guard.details(flags), convergence=1.0)
        return self.state

    def diagnostics(self) -> list[FrameEstimate] | None:
        """The estimate of every frame pair (made with ``keep_history=True``), else None."""
        return self.history if self.keep_history else None

    def close(self) -> None:
        self.kin.close()


def make_optical_tracker(info: SourceInfo, config: TrackerConfig | None = None, **options) -> OpticalTracker:
    """The improved pipeline (sub-pixel blobs, plate-plane depth, Kabsch, encoder
    extrapolation to the exposure time). Options as ``OpticalTracker``."""
    return OpticalTracker(info, config, **options)


def make_paper_tracker(info: SourceInfo, config: TrackerConfig | None = None, **options) -> OpticalTracker:
    """The paper's pipeline: bounding-box centres, one depth pixel, Eq. 4-5, latest encoder sample."""
    options.setdefault("detector", "paper")
    options.setdefault("sync", SyncMode.HOLD)
    return OpticalTracker(info, config, **options)


def make_exoskeleton_angle_tracker(info: SourceInfo, config: TrackerConfig | None = None,
                                   **options) -> ExoskeletonAngleTracker:
    """Baseline: GH angles from the exoskeleton joints alone."""
    return ExoskeletonAngleTracker(info, config, **options)
