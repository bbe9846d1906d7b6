"""Exoskeleton forward kinematics for the pose chain (section 3.3.2): link poses computed
by PyBullet from the URDF asset and the encoder values (the camera poses of Eq. 6 are the
camera links' poses times the camera-to-link calibration).

The URDF (``assets/exoskeleton/armeo_like.urdf``) is the device description; joint
values come in the order of ``SourceInfo.exo_joints`` and are matched to the URDF's joints
by name. Its base link sits at ``exo_base`` (m, robot frame) with the robot frame's axes.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from tracking.geometry.exoskeleton_links import URDF
from tracking.geometry.rotations import quat_to_matrix
from tracking.geometry.se3 import make_T


class ExoKinematics:
    """PyBullet forward kinematics of the exoskeleton (own ``p.DIRECT`` client)."""

    def __init__(self, joint_names: tuple[str, ...], exo_base: np.ndarray, urdf: Path = URDF):
        import pybullet as p

        if not Path(urdf).exists():
            raise FileNotFoundError(f"{urdf}: exoskeleton URDF not found")
        self.client = p.connect(p.DIRECT)
        self.body = p.loadURDF(str(urdf), basePosition=[float(v) for v in exo_base], useFixedBase=True,
                               physicsClientId=self.client)
        index = {}
        self.link_index = {p.getBodyInfo(self.body, physicsClientId=self.client)[0].decode(): -1}
        for j in range(p.getNumJoints(self.body, physicsClientId=self.client)):
            info = p.getJointInfo(self.body, j, physicsClientId=self.client)
            index[info[1].decode()] = j
            self.link_index[info[12].decode()] = j
        missing = [n for n in joint_names if n not in index]
        if missing:
            raise ValueError(f"SourceInfo.exo_joints: joints {missing} are not in {urdf} (has {sorted(index)})")
        self.joint_index = [index[n] for n in joint_names]
        self.base = make_T(np.eye(3), np.asarray(exo_base, float))

    def link_poses(self, q: np.ndarray, links: tuple[str, ...]) -> dict[str, np.ndarray]:
        """T_l^E (4, 4) of the named links for joint values q (len(joint_names),)."""
        import pybullet as p

        c = self.client
        p.resetJointStatesMultiDof(self.body, self.joint_index, [[v] for v in np.asarray(q, float).tolist()],
                                   physicsClientId=c)
        moving = [self.link_index[name] for name in links if self.link_index[name] >= 0]
        states = iter(p.getLinkStates(self.body, moving, computeForwardKinematics=True, physicsClientId=c)
                      if moving else ())
        out = {}
        for name in links:
            if self.link_index[name] < 0:
                out[name] = self.base.copy()
                continue
            st = next(states)
            x, y, z, w = st[5]  # PyBullet's quaternion order
            T = np.empty((4, 4))
            T[:3, :3] = quat_to_matrix((w, x, y, z))
            T[:3, 3] = st[4]
            T[3] = (0.0, 0.0, 0.0, 1.0)
            out[name] = T
        return out

    def close(self) -> None:
        import pybullet as p

        if self.client is not None and p.isConnected(self.client):
            p.disconnect(self.client)
        self.client = None
