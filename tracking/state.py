"""Tracking state: what every estimator publishes and the game reads.

The game never names a tracking method: it asks ``make_tracker(source.info, config)`` for
the estimator that fits the source's robot kind and reads only ``TrackingState``.
Ground truth, when a simulation has it, travels beside the state, never inside it.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass, fields
from typing import Protocol

import numpy as np

from tracking.hal import Sample, SourceInfo
from tracking.stream_guard import StreamGuard
from tracking.tracker_config import TrackerConfig

# Status values, from best to worst.
CONVERGING = "converging"  # estimator running, but not yet trustworthy (e.g. heading unknown)
OK = "ok"
DEGRADED = "degraded"  # running on partial data (a stream lost, a marker unseen); see flags
LOST = "lost"  # no usable estimate

# Flag vocabulary (TrackingState.flags): short machine-readable reasons, shown by the game.
FLAG_MESSAGES = {
    "imu_lost": "IMU sensor lost",
    "robot_lost": "robot position lost",
    "exo_lost": "exoskeleton encoders lost",
    "camera_lost": "camera stream lost",
    "device_lost": "device lost, reconnecting",
    "marker_m0_unseen": "camera cannot see shoulder marker",
    "marker_m1_unseen": "camera cannot see upper-arm marker",
    "invalid_sample": "invalid sensor sample rejected",
    "time_jump": "sensor time jumped",
    "heading_reestimating": "re-estimating heading",
    "rope_slack": "robot rope slack",
    "robot_backlog": "robot sample too late to pair with the IMU",
    "slack_released": "long rope slack taken as a lasting change",
    "at_rest": "arm at rest: heading held",
    "low_excitation": "little arm motion: heading held",
    "heading_uncertain": "heading uncertain after a long rest: not judged",
    "foreign_device": "different device",
    "stream_refused": "sensor stream refused, not judged",
}
DEVICE_LOST = "device_lost"  # a live device's streams all lost: the game waits for it (game.runner)
# Flags that make an estimate untrustworthy: shown, but never judged (``usable`` is False).
# heading_reestimating: after an IMU gap the orientation is re-anchored on the shoulder
# predicted from the estimates before the gap, so until a new heading window is accepted
# the shoulder says where it was expected, not where it is (a lean begun during the gap
# would be judged proper).
# stream_refused: every sample of the streams left is refused (absurd stamps or values): no
# estimate at all, the state says why (``game.runner``)
STREAM_REFUSED = "stream_refused"
UNTRUSTED_FLAGS = frozenset({"imu_lost", "heading_uncertain", "foreign_device", "heading_reestimating",
                             STREAM_REFUSED})


@dataclass(frozen=True)
class BodyCalibration:
    """A tracker's own estimate of the patient's and the sensor's geometry, m.

    upper_arm_length_m / _sd_m: l_A (GH centre to elbow) and its sd; upper_arm_converged: the
    sd is below the tracker's threshold. sensor_to_elbow_m, sensor_lateral_m (and _sd_m): the
    IMU's position on the upper arm (along the humerus from the elbow, lateral of its axis);
    sensor_observable: the movement so far has informed them more than their prior.
    """

    upper_arm_length_m: float
    upper_arm_length_sd_m: float
    upper_arm_converged: bool
    sensor_to_elbow_m: float
    sensor_to_elbow_sd_m: float
    sensor_lateral_m: float
    sensor_lateral_sd_m: float
    sensor_observable: bool

    def to_dict(self) -> dict:
        return {k: (round(v, 4) if isinstance(v, float) else v) for k, v in self.__dict__.items()}


@dataclass(frozen=True)
class TrackingState:
    """One estimate of the arm, robot frame R (metres, radians).

    shoulder, elbow, hand: (3,) positions. nominal_shoulder: (3,) the position set at
    calibration (tolerance centre for compensation detection).
    upper_arm_quat: (4,) [w, x, y, z] orientation of the upper-arm segment frame A in R
    (x_A along the humerus, pointing to the elbow).
    elbow_angle: rad, angle between upper-arm and forearm axes (0 = straight arm).
    gh_angles: (3,) rad, gleno-humeral angles (YXZ, see tracking.optical) where known.
    heading_offset: rad, estimated heading offset between IMU reference and robot frame.
    status: CONVERGING, OK, DEGRADED or LOST; flags: reasons (keys of FLAG_MESSAGES).
    flag_details: (flag, text) for flags that say more than their message (the stream guard's:
    which stream, field and value was refused; "imu: source_id: ..." of a different device).
    body_calibration: the tracker's estimate of the lengths it uses, when it estimates them.
    """

    t: float
    shoulder: np.ndarray | None
    elbow: np.ndarray | None
    hand: np.ndarray | None
    nominal_shoulder: np.ndarray | None = None
    upper_arm_quat: np.ndarray | None = None
    elbow_angle: float | None = None
    gh_angles: np.ndarray | None = None
    heading_offset: float | None = None
    status: str = CONVERGING
    flags: tuple[str, ...] = ()
    flag_details: tuple[tuple[str, str], ...] = ()
    convergence: float = 0.0  # 0..1 progress towards OK, for the calibration scene
    body_calibration: BodyCalibration | None = None

    @classmethod
    def publish(cls, **fields) -> "TrackingState":
        """``TrackingState(**fields)`` with every field given by name, built in one step: the
        frozen dataclass sets its 14 fields one ``object.__setattr__`` at a time, which costs
        more than the rest of a state's construction at a tracker's 25-100 states a second.
        Unknown or missing names raise TypeError, as the constructor would."""
        if fields.keys() != _STATE_FIELDS:
            missing, unknown = sorted(_STATE_FIELDS - fields.keys()), sorted(fields.keys() - _STATE_FIELDS)
            raise TypeError(f"TrackingState.publish: every field by name, missing {missing}, unknown {unknown}")
        out = object.__new__(cls)
        object.__setattr__(out, "__dict__", fields)  # the call's own dict: nobody else holds it
        return out

    @property
    def shoulder_displacement(self) -> float | None:
        """Distance of the estimated shoulder from the nominal position, m."""
        if self.shoulder is None or self.nominal_shoulder is None:
            return None
        return float(np.linalg.norm(self.shoulder - self.nominal_shoulder))

    @property
    def usable(self) -> bool:
        """True when the shoulder estimate may be judged (scored, classified)."""
        return self.status in (OK, DEGRADED) and self.shoulder is not None and UNTRUSTED_FLAGS.isdisjoint(self.flags)

    def messages(self) -> list[str]:
        """The flags as texts, each with its detail where there is one
        ("invalid sensor sample rejected: imu: gyr = 1e+300 rad/s, expected ...")."""
        details = dict(self.flag_details)
        return [FLAG_MESSAGES.get(f, f) + (f": {details[f]}" if f in details else "") for f in self.flags]


_STATE_FIELDS = frozenset(f.name for f in fields(TrackingState))


class Tracker(Protocol):
    """An online estimator. ``push`` consumes one sample and returns a new state when it
    publishes one (else None); ``state`` is the latest published state (or None);
    ``close`` releases what it holds (e.g. a physics client; idempotent).

    ``guard`` is the tracker's ``tracking.stream_guard.StreamGuard`` (made in its
    constructor from the source info and the config): ``push`` passes every sample through
    it first and uses only what it admits, and publishes its flags. The game gives it the
    live streams' status events (device identities) and paces replays by it.

    ``diagnostics()`` is the evaluation's view of the estimator's working, kept only when
    the tracker was made to keep it (the inertial tracker's heading-offset record
    ``tracking.inertial.tracker.Diagnostics``, the optical trackers' per-frame estimates
    ``tracking.optical.tracker.FrameEstimate``), else None; the game never reads it."""

    state: TrackingState | None
    guard: StreamGuard

    def push(self, sample: Sample) -> TrackingState | None: ...

    def close(self) -> None: ...

    def diagnostics(self) -> object | None: ...


# Which estimator serves which robot kind, and the named variants ("method") of each.
# Values are "module:factory"; factories take (info, config: TrackerConfig | None, **options).
TRACKERS: dict[str, dict[str, str]] = {
    "end-effector": {
        "default": "tracking.inertial.tracker:make_inertial_tracker",
        "published": "tracking.inertial.tracker:make_published_tracker",
        "conventional": "tracking.inertial.conventional:make_conventional_tracker",
    },
    "exoskeleton": {
        "default": "tracking.optical.tracker:make_optical_tracker",
        "paper": "tracking.optical.tracker:make_paper_tracker",
        "exoskeleton-angles": "tracking.optical.tracker:make_exoskeleton_angle_tracker",
    },
}


def make_tracker(info: SourceInfo, config: TrackerConfig | None = None, method: str = "default",
                 **options) -> Tracker:
    """The estimator for the source's robot kind. ``config``: the session's
    ``tracking.tracker_config.TrackerConfig`` (the patient's lengths, priors and fault
    thresholds; the game builds it from its settings with ``PatientSettings.tracker_config``),
    None for the device's own values (``TrackerConfig.from_source(info)``). ``method``
    selects a variant listed in TRACKERS; ``options`` go to its factory."""
    variants = TRACKERS.get(info.robot_kind)
    if variants is None:
        raise ValueError(f"no tracker for robot kind {info.robot_kind!r}; known: {sorted(TRACKERS)}")
    if method not in variants:
        raise ValueError(f"tracker method {method!r} for {info.robot_kind}: expected one of {sorted(variants)}")
    module_name, factory_name = variants[method].split(":")
    factory = getattr(importlib.import_module(module_name), factory_name)
    return factory(info, config, **options)
