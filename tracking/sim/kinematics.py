"""The true motion of the virtual patient, as arrays over a time vector.

This is the contract between the patient model (``tracking.sim.patient``), which produces
the motion, and the sensor models (``tracking.sim.imu``, ``tracking.sim.cable_robot``,
the exoskeleton and cameras), which turn it into readings, and the evaluation, which
compares estimates against it.

All positions in the robot frame R (metres; y forward, z up). Rotation matrices map
segment coordinates to R coordinates (columns are the segment axes expressed in R).
Every array's first axis is time, matching ``t``.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Protocol

import numpy as np

from tracking.truth.cycles import Cycle


@dataclass
class BodyKinematics:
    """True kinematics at times t (N,), s.

    shoulder: (N, 3) gleno-humeral joint centre. elbow: (N, 3) elbow joint centre (on the
    flexion axis). wrist: (N, 3) wrist joint centre. hand: (N, 3) the point that traces
    the exercise path (palm centre).
    trunk_rot: (N, 3, 3) thorax frame (x right, y forward, z up when upright).
    scapula_rot: (N, 3, 3) frame of the acromion / shoulder girdle (thorax frame moved by
    girdle elevation and protraction): the frame the GH angles are referred to.
    acromion: (N, 3) acromion landmark (on the shoulder girdle, above the GH centre).
    upper_arm_rot: (N, 3, 3) segment frame A: x_A along the humerus pointing to the elbow,
    z_A along the elbow flexion axis, y_A = z_A x x_A (in the arm plane, towards the forearm).
    forearm_rot: (N, 3, 3) forearm frame F: x_F from elbow to wrist, z_F = elbow flexion
    axis before pronation; pronation rotates y_F, z_F about x_F.
    hand_rot: (N, 3, 3) hand frame.
    trunk_angles: (N, 3) rad, hip flexion (forward +), lateral bend (towards arm side +),
    axial rotation (towards arm side +).
    girdle_angles: (N, 2) rad, shoulder-girdle elevation (+ up) and protraction (+ forward).
    elbow_flexion: (N,) rad, 0 = straight arm. pronation: (N,) rad. wrist_angles: (N, 2) rad
    (flexion, radial/ulnar deviation).
    phase: (N,) cycles of the exercise path completed (cycle k spans [k, k+1)).
    compensation: (N,) 0..1, how much the trunk and girdle carry the hand (behaviour level).
    """

    t: np.ndarray
    shoulder: np.ndarray
    elbow: np.ndarray
    wrist: np.ndarray
    hand: np.ndarray
    trunk_rot: np.ndarray
    scapula_rot: np.ndarray
    acromion: np.ndarray
    upper_arm_rot: np.ndarray
    forearm_rot: np.ndarray
    hand_rot: np.ndarray
    trunk_angles: np.ndarray
    girdle_angles: np.ndarray
    elbow_flexion: np.ndarray
    pronation: np.ndarray
    wrist_angles: np.ndarray
    phase: np.ndarray
    compensation: np.ndarray

    def __len__(self) -> int:
        return len(self.t)

    def select(self, index) -> "BodyKinematics":
        """The same kinematics at a subset of samples (any numpy index along time)."""
        # the field names once (dataclasses.fields costs more than the indexing on the live
        # patient's chunks, which select three times each)
        return BodyKinematics(**{name: getattr(self, name)[index] for name in _KINEMATICS_FIELDS})


_KINEMATICS_FIELDS = tuple(f.name for f in fields(BodyKinematics))


class PatientMotion(Protocol):
    """A scripted virtual patient: a smooth motion defined for any time in [0, duration]."""

    duration: float
    arm_side: str
    nominal_shoulder: np.ndarray  # (3,) upright shoulder position set at calibration

    def evaluate(self, t: np.ndarray) -> BodyKinematics: ...

    def cycles(self) -> list[Cycle]: ...


def mirror_kinematics(kin: BodyKinematics) -> BodyKinematics:
    """The sagittal mirror image (x -> -x in R, ``tracking.geometry.mirror``) of a body's
    kinematics, the convention of a left body against its right one
    (docs/virtual-patient.md): positions M p, thorax and girdle M R M, segment frames
    M R diag(1, 1, -1); every angle equal. Its own inverse."""
    from tracking.geometry.mirror import M, mirror_points, mirror_rotations

    D = np.diag([1.0, 1.0, -1.0])
    values = {f.name: getattr(kin, f.name) for f in fields(kin)}
    for name in ("shoulder", "elbow", "wrist", "hand", "acromion"):
        values[name] = mirror_points(values[name])
    for name in ("trunk_rot", "scapula_rot"):
        values[name] = mirror_rotations(values[name])
    for name in ("upper_arm_rot", "forearm_rot", "hand_rot"):
        values[name] = M @ values[name] @ D
    return BodyKinematics(**values)
