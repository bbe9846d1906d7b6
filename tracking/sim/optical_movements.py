"""Therapy-like shoulder movements of the virtual patient for the optical-exoskeleton
study: the four datasets of Table 2 (Cortes et al.), driven by the gleno-humeral angles.

The movement is defined by the GH angles (YXZ, ``tracking.geometry.arm_frames``) of the
humerus relative to the GH reference frame G of the shoulder girdle, plus a small,
coupled motion of the trunk and the shoulder girdle (scapulo-humeral rhythm and postural
sway), the elbow flexion and the forearm pronation. Every angle is a smooth sum of
sinusoids about a base posture; the peak-to-peak range of each GH angle equals the
amplitude of Table 2:

=========  ===================  =======  ======================================
dataset    amplitude (deg)      samples  base posture (alpha, beta, gamma) deg
=========  ===================  =======  ======================================
SAbAd      (6, 31, 10)          1000     (65, 0, 0): horizontal ab-/adduction
SFE        (31, 8, 1)           1000     (45, 0, 0): flexion-extension
SIR        (3, 3, 34)           1000     (45, 0, 0): internal-external rotation
COMB       (40, 90, 60)         2000     (50, -10, 0): all three
CAL        (30, 60, 40)         400      (45, 0, 0): calibration movement
=========  ===================  =======  ======================================

All at 66.6 Hz (the Armeo's rate). Body geometry: the foundation's ``Subject`` and
``arm_ik.girdle_points`` (trunk, shoulder girdle, GH centre, acromion), right arm.
Frames: robot frame R (x right, y forward, z up), the hip pivot at (0, 0, hip height)
(``hip_position``; the exercise-driven source, ``tracking.sim.exo_source``, passes
the hip where the level's placement seats the patient instead: a pure translation).
GH reference frame G = scapula frame S with axes renamed: X_G = y_S (forward),
Y_G = x_S (lateral), Z_G = -z_S (down): ``R_G = R_S @ C_GS``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tracking.geometry.arm_frames import segment_rot_from_paper, yxz_to_matrix
from tracking.geometry.rotations import rot_x, rot_y, rot_z
from tracking.sim.kinematics import BodyKinematics

RATE_HZ = 66.6
C_GS = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # columns: G axes in S


@dataclass(frozen=True)
class OpticalDataset:
    """amplitude_deg: peak-to-peak (alpha, beta, gamma); samples at RATE_HZ; base_deg:
    the posture the movement oscillates about; periods_s: period of each angle;
    phases: rad."""

    name: str
    amplitude_deg: tuple[float, float, float]
    samples: int
    base_deg: tuple[float, float, float]
    periods_s: tuple[float, float, float]
    phases: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def duration(self) -> float:
        return (self.samples - 1) / RATE_HZ


DATASETS: dict[str, OpticalDataset] = {
    "SAbAd": OpticalDataset("SAbAd", (6.0, 31.0, 10.0), 1000, (65.0, 0.0, 0.0), (5.0, 5.0, 5.0), (1.2, 0.0, 0.6)),
    "SFE": OpticalDataset("SFE", (31.0, 8.0, 1.0), 1000, (45.0, 0.0, 0.0), (5.0, 5.0, 5.0), (0.0, 1.0, 0.5)),
    "SIR": OpticalDataset("SIR", (3.0, 3.0, 34.0), 1000, (45.0, 0.0, 0.0), (5.0, 5.0, 5.0), (0.8, 1.6, 0.0)),
    "COMB": OpticalDataset("COMB", (40.0, 90.0, 60.0), 2000, (50.0, -10.0, 0.0), (9.3, 7.1, 5.9), (0.0, 0.0, 0.0)),
    "CAL": OpticalDataset("CAL", (30.0, 60.0, 40.0), 400, (45.0, 0.0, 0.0), (3.0, 2.1, 1.7), (0.0, 0.0, 0.0)),
}
TABLE2 = ("SAbAd", "SFE", "SIR", "COMB")


def get_dataset(name: str) -> OpticalDataset:
    if name not in DATASETS:
        raise ValueError(f"optical dataset {name!r}: expected one of {sorted(DATASETS)}")
    return DATASETS[name]


def gh_angle_profile(ds: OpticalDataset, t: np.ndarray) -> np.ndarray:
    """GH angles (N, 3) rad at times t (N,) s: base + amplitude/2 sin(2 pi t / T + phase)."""
    t = np.asarray(t, float)[:, None]
    base = np.radians(ds.base_deg)
    amp = np.radians(ds.amplitude_deg) / 2.0
    return base + amp * np.sin(2 * np.pi * t / np.array(ds.periods_s) + np.array(ds.phases))


def secondary_angles(ds: OpticalDataset, t: np.ndarray, gh: np.ndarray) -> dict[str, np.ndarray]:
    """Trunk sway, girdle motion coupled to the humerus (rad), elbow, pronation, wrist."""
    t = np.asarray(t, float)
    base = np.radians(ds.base_deg)
    d_elev = gh[:, 0] - base[0]
    trunk = np.radians(np.stack([1.5 * np.sin(2 * np.pi * t / 11.0),
                                 1.0 * np.sin(2 * np.pi * t / 13.0 + 0.7),
                                 1.2 * np.sin(2 * np.pi * t / 9.0 + 1.9)], -1))
    girdle = np.stack([0.20 * d_elev + np.radians(1.0) * np.sin(2 * np.pi * t / 6.1),
                       0.15 * gh[:, 1] + np.radians(1.0) * np.sin(2 * np.pi * t / 7.3 + 0.4)], -1)
    elbow = np.radians(85.0 + 10.0 * np.sin(2 * np.pi * t / 7.0))
    pronation = np.radians(15.0 * np.sin(2 * np.pi * t / 8.0))
    wrist = np.radians(np.stack([10.0 * np.sin(2 * np.pi * t / 6.0), np.zeros_like(t)], -1))
    return {"trunk": trunk, "girdle": girdle, "elbow": elbow, "pronation": pronation, "wrist": wrist}


def hip_position(subject) -> np.ndarray:
    """Hip pivot in R, m: the scene's origin below it."""
    return np.array([0.0, 0.0, subject.hip_height])


def body_kinematics(subject, t: np.ndarray, gh: np.ndarray, trunk: np.ndarray, girdle: np.ndarray,
                    elbow: np.ndarray, pronation: np.ndarray, wrist: np.ndarray,
                    hip: np.ndarray | None = None) -> BodyKinematics:
    """True body kinematics (robot frame R) from the joint angles, right arm. hip: (3,) m,
    the hip pivot in R (default ``hip_position(subject)``; the exercise-driven source puts
    it where the level's placement seats the patient)."""
    from tracking.body.arm_ik import girdle_points

    if subject.arm_side != "right":
        raise ValueError(f"optical movements: subject {subject.name!r}: only the right arm is modelled "
                         f"(arm_side {subject.arm_side!r})")
    t = np.asarray(t, float)
    g = girdle_points(subject, hip_position(subject) if hip is None else np.asarray(hip, float), trunk, girdle)
    R_G = g["scapula_rot"] @ C_GS
    R_P = R_G @ yxz_to_matrix(gh)
    R_A = segment_rot_from_paper(R_P)
    shoulder = g["shoulder"]
    elbow_p = shoulder + subject.upper_arm_length * R_A[:, :, 0]
    R_F = R_A @ rot_z(elbow) @ rot_x(pronation)
    wrist_p = elbow_p + subject.forearm_length * R_F[:, :, 0]
    R_H = R_F @ rot_z(wrist[:, 0]) @ rot_y(wrist[:, 1])
    hand = wrist_p + subject.hand_length * R_H[:, :, 0]
    n = len(t)
    return BodyKinematics(
        t=t, shoulder=shoulder, elbow=elbow_p, wrist=wrist_p, hand=hand, trunk_rot=g["trunk_rot"],
        scapula_rot=g["scapula_rot"], acromion=g["acromion"], upper_arm_rot=R_A, forearm_rot=R_F,
        hand_rot=R_H, trunk_angles=trunk, girdle_angles=girdle, elbow_flexion=elbow, pronation=pronation,
        wrist_angles=wrist, phase=np.zeros(n), compensation=np.zeros(n))


def movement(subject, dataset: str | OpticalDataset, t: np.ndarray) -> tuple[BodyKinematics, np.ndarray]:
    """The dataset's movement at times t (N,) s: (BodyKinematics, true GH angles (N, 3) rad)."""
    ds = get_dataset(dataset) if isinstance(dataset, str) else dataset
    gh = gh_angle_profile(ds, t)
    s = secondary_angles(ds, t, gh)
    return body_kinematics(subject, t, gh, s["trunk"], s["girdle"], s["elbow"], s["pronation"], s["wrist"]), gh


def rest_kinematics(subject, hip: np.ndarray | None = None) -> BodyKinematics:
    """The fitting posture (one sample): upright, girdle neutral, humerus hanging (GH
    angles 0), elbow at 90 deg, forearm forward. The exoskeleton is fitted to it. hip:
    as ``body_kinematics``."""
    z = np.zeros((1, 3))
    return body_kinematics(subject, np.zeros(1), z, z, np.zeros((1, 2)), np.full(1, np.pi / 2),
                           np.zeros(1), np.zeros((1, 2)), hip)


def working_kinematics(subject, hip: np.ndarray | None = None) -> BodyKinematics:
    """The working posture the cameras are set up in (one sample): upright, GH angles
    (45, 0, 0) deg, elbow at 85 deg. hip: as ``body_kinematics``."""
    z = np.zeros((1, 3))
    gh = np.radians([[45.0, 0.0, 0.0]])
    return body_kinematics(subject, np.zeros(1), gh, z, np.zeros((1, 2)), np.radians([85.0]),
                           np.zeros(1), np.zeros((1, 2)), hip)


def gh_reference_rot(kin: BodyKinematics) -> np.ndarray:
    """R_G (N, 3, 3): the GH reference frame in R."""
    return kin.scapula_rot @ C_GS
