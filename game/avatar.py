"""Pose the 3-D avatar from a TrackingState (pure numpy, robot frame R, m, rad).

The avatar is the virtual patient's body model (``game.avatar_body``) of some subject.
From the estimate it gets: the shoulder displacement from the nominal position, turned
into trunk and shoulder-girdle angles by the least-norm inverse of the girdle Jacobian
plus two Gauss-Newton steps (as the virtual patient does), and the arm by two-link IK
from that shoulder to the estimated palm with the elbow swivelled towards the measured
elbow. So the avatar shows what the tracker believes, with the avatar's own segment
lengths.
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from tracking.body import arm_ik


class AvatarPoser:
    """subject: ``tracking.body.subject.Subject``; hip: (3,) the avatar's hip pivot, placed
    so that its upright shoulder is at ``nominal`` (3,)."""

    def __init__(self, subject, nominal: np.ndarray):
        self.subject = subject
        self.nominal = np.asarray(nominal, dtype=float)
        up = arm_ik.girdle_points(subject, np.zeros(3), np.zeros((1, 3)), np.zeros((1, 2)))["shoulder"][0]
        self.hip = self.nominal - up
        self.j_inv = np.linalg.pinv(arm_ik.girdle_jacobian(subject))

    def girdle_angles(self, displacement: np.ndarray) -> np.ndarray:
        """(5,) trunk (flexion, bend, axial) and girdle (elevation, protraction) angles, rad,
        that move the shoulder by ``displacement`` (3,) m."""
        d = np.asarray(displacement, dtype=float).reshape(1, 3)
        ang = d @ self.j_inv.T
        for _ in range(2):
            gp = arm_ik.girdle_points(self.subject, self.hip, ang[:, :3], ang[:, 3:])
            ang = ang + (d - (gp["shoulder"] - self.nominal)) @ self.j_inv.T
        return ang[0]

    def pose(self, shoulder: np.ndarray | None, elbow: np.ndarray | None, palm: np.ndarray | None) -> SimpleNamespace:
        """Joint values for ``game.avatar_body.PatientBody.pose`` (length-1 arrays)."""
        s = self.subject
        d = np.zeros(3) if shoulder is None else np.asarray(shoulder, dtype=float) - self.nominal
        d = d * min(1.0, 0.35 / max(np.linalg.norm(d), 1e-9))  # a bad estimate must not fold the avatar
        ang = self.girdle_angles(d)[None]
        gp = arm_ik.girdle_points(s, self.hip, ang[:, :3], ang[:, 3:])
        sh = gp["shoulder"]
        if palm is None:
            palm = sh[0] + np.array([0.05 * s.side_sign, 0.35, -0.2])
        hand = np.asarray(palm, dtype=float).reshape(1, 3)
        fingers = hand - sh
        fingers[:, 2] *= 0.3
        hint = np.array([[0.0, 0.0, 1.0]])
        if elbow is not None:
            swivel_dir = np.asarray(elbow, dtype=float).reshape(1, 3) - sh
        else:
            swivel_dir = arm_ik.elbow_swivel_direction(gp["trunk_rot"], s.side_sign)
        arm = arm_ik.solve_arm(s, sh, hand, fingers, hint, swivel_dir, 0.0)
        return SimpleNamespace(trunk_angles=ang[:, :3], girdle_angles=ang[:, 3:], elbow_flexion=arm["elbow_flexion"],
                               pronation=arm["pronation"], wrist_angles=arm["wrist_angles"],
                               scapula_rot=gp["scapula_rot"], upper_arm_rot=arm["upper_arm_rot"],
                               shoulder=sh, elbow=arm["elbow"], hand=arm["hand"])
