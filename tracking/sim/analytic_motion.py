"""A closed-form virtual patient for tests: smooth sinusoidal arm motion with known truth.

``AnalyticMotion`` implements the ``PatientMotion`` contract of ``tracking.sim.kinematics``
without PyBullet or inverse kinematics: every quantity is an explicit smooth function of
time, so sensor models and estimators can be checked against it quickly and exactly.

Frames as in ``kinematics``: robot frame R (x right, y forward, z up), the nominal shoulder
at the origin. Upper-arm frame A: x_A along the humerus to the elbow, z_A the elbow flexion
axis, y_A = z_A x x_A towards the forearm. At rest (all angles 0) the right arm hangs
(x_A = -z_R) with the forearm pointing forward (y_A = y_R), so z_A = x_R (lateral).
"""
from __future__ import annotations

import numpy as np

from tracking.geometry.rotations import rot_x, rot_z
from tracking.sim.kinematics import BodyKinematics
from tracking.truth.cycles import Cycle


# Upper-arm frame at rest for a right arm: columns x_A = -z_R, y_A = y_R, z_A = x_R.
REST_UPPER_ARM = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
MIRROR_X = np.diag([-1.0, 1.0, 1.0])
FLIP_Z = np.diag([1.0, 1.0, -1.0])


class AnalyticMotion:
    """Sinusoidal reaching-like arm motion with a swaying shoulder (PatientMotion).

    period: s per cycle. shoulder_sway: m amplitude of the shoulder's motion. Angles, rad:
    shoulder flexion 0.7 +- 0.45, horizontal swing +- 0.35, humeral rotation +- 0.3, elbow
    flexion 1.0 +- 0.45, pronation +- 0.3. Segment lengths upper_arm_length,
    forearm_length (elbow to wrist centre), hand_length (wrist to palm centre), m.
    A left arm is the mirror image (x -> -x) of the right one.
    """

    def __init__(self, duration: float = 60.0, arm_side: str = "right", period: float = 4.6,
                 shoulder_sway: float = 0.02, upper_arm_length: float = 0.30,
                 forearm_length: float = 0.27, hand_length: float = 0.07):
        if arm_side not in ("right", "left"):
            raise ValueError(f"AnalyticMotion.arm_side: expected 'right' or 'left', got {arm_side!r}")
        self.duration = float(duration)
        self.arm_side = arm_side
        self.period = float(period)
        self.shoulder_sway = float(shoulder_sway)
        self.upper_arm_length = float(upper_arm_length)
        self.forearm_length = float(forearm_length)
        self.hand_length = float(hand_length)
        self.nominal_shoulder = np.zeros(3)

    def evaluate(self, t: np.ndarray) -> BodyKinematics:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        w = 2 * np.pi / self.period
        n = len(t)
        sway = self.shoulder_sway * np.stack(
            [np.sin(w * t), 0.6 * np.sin(2 * w * t + 1.0), 0.4 * np.sin(w * t + 2.0)], -1)
        shoulder = self.nominal_shoulder + sway
        flex_sh = 0.7 + 0.45 * np.sin(w * t)
        swing = 0.35 * np.sin(w * t + 0.5)
        humeral = 0.3 * np.sin(2 * w * t)
        ua = rot_z(swing) @ rot_x(flex_sh) @ REST_UPPER_ARM @ rot_x(humeral)
        elbow_flex = 1.0 + 0.45 * np.sin(w * t + 1.0)
        pron = 0.3 * np.sin(w * t + 2.0)
        fa = ua @ rot_z(elbow_flex) @ rot_x(pron)
        if self.arm_side == "left":
            shoulder = shoulder @ MIRROR_X
            ua = MIRROR_X @ ua @ FLIP_Z
            fa = MIRROR_X @ fa @ FLIP_Z
        elbow = shoulder + self.upper_arm_length * ua[:, :, 0]
        wrist = elbow + self.forearm_length * fa[:, :, 0]
        hand = wrist + self.hand_length * fa[:, :, 0]
        eye = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
        return BodyKinematics(
            t=t, shoulder=shoulder, elbow=elbow, wrist=wrist, hand=hand,
            trunk_rot=eye, scapula_rot=eye.copy(), acromion=shoulder + np.array([0.0, 0.0, 0.03]),
            upper_arm_rot=ua, forearm_rot=fa, hand_rot=fa.copy(),
            trunk_angles=np.zeros((n, 3)), girdle_angles=np.zeros((n, 2)),
            elbow_flexion=elbow_flex, pronation=pron, wrist_angles=np.zeros((n, 2)),
            phase=t / self.period, compensation=np.zeros(n),
        )

    def cycles(self) -> list[Cycle]:
        out = []
        k = 0
        while (k + 1) * self.period <= self.duration + 1e-9:
            t = np.linspace(k * self.period, (k + 1) * self.period, 200)
            d = np.linalg.norm(self.evaluate(t).shoulder - self.nominal_shoulder, axis=1)
            out.append(Cycle(k, k * self.period, (k + 1) * self.period, "proper",
                             float(np.mean(d > 0.10)), float(d.max())))
            k += 1
        return out
