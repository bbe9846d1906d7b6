"""The virtual patient in PyBullet: a seated upper body generated from a Subject, plus
table, suitcase and the exercise path drawn as thin boxes.

Kinematic tree (URDF written to a temporary folder; joint values = the BodyKinematics
angles, so ``pose`` only copies them):

    pelvis (base, at the hip pivot; thighs and shanks drawn on it)
      trunk_flexion   revolute, axis -x          } R_T = Rx(-flex) Ry(side bend)
      trunk_bend      revolute, axis side*y      }       Rz(-side axial)
      trunk_axial     revolute, axis -side*z     -> thorax (torso, neck, head)
      girdle_protraction  at the SC joint, axis side*z   } R_S = R_T Rz(side prot)
      girdle_elevation    axis -side*y               -> scapula (clavicle, acromion)
      gh              spherical, at the GH centre    -> upper_arm (frame A)
      elbow           revolute, axis z_A             -> forearm0 (frame F0)
      pronation       revolute, axis -side*x_F       -> forearm (frame F)
      wrist_flexion   revolute, axis side*y          } -> hand (frame H)
      wrist_deviation revolute, axis z               }
      palm            fixed, hand_length along x_H   (palm centre marker)
      acromion        fixed on the scapula

The same chain as ``tracking.body.arm_ik`` (numpy, the fast path for the truth); a test
checks that PyBullet's link frames equal the numpy kinematics. Always ``p.DIRECT`` unless a
client is given.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from tracking.level import Placement
from tracking.body.subject import Subject

SKIN = (0.91, 0.74, 0.62, 1.0)
SHIRT = (0.20, 0.42, 0.72, 1.0)
TROUSERS = (0.22, 0.22, 0.28, 1.0)
HAIR = (0.25, 0.16, 0.10, 1.0)
SUITCASE = (0.45, 0.27, 0.12, 1.0)
TABLE = (0.80, 0.68, 0.50, 1.0)
CHAIR = (0.35, 0.35, 0.38, 1.0)
PATH = (1.0, 0.85, 0.10, 1.0)

JOINTS = ("trunk_flexion", "trunk_bend", "trunk_axial", "girdle_protraction", "girdle_elevation", "gh",
          "elbow", "pronation", "wrist_flexion", "wrist_deviation", "palm", "acromion")


def _v(x) -> str:
    return " ".join(f"{float(a):.6f}" for a in x)


def _visual(geom: str, xyz=(0, 0, 0), rpy=(0, 0, 0), rgba=SKIN) -> str:
    return (f'<visual><origin xyz="{_v(xyz)}" rpy="{_v(rpy)}"/><geometry>{geom}</geometry>'
            f'<material name="m{abs(hash(rgba)) % 10**8}"><color rgba="{_v(rgba)}"/></material></visual>')


def _box(size, xyz=(0, 0, 0), rpy=(0, 0, 0), rgba=SKIN) -> str:
    return _visual(f'<box size="{_v(size)}"/>', xyz, rpy, rgba)


def _cyl_x(length, radius, rgba) -> str:
    """A cylinder along the link's x axis from 0 to length (plus a sphere at the joint)."""
    return (_visual(f'<cylinder radius="{radius:.4f}" length="{length:.4f}"/>', (0.5 * length, 0, 0),
                    (0, 0.5 * np.pi, 0), rgba)
            + _visual(f'<sphere radius="{radius * 1.05:.4f}"/>', (0, 0, 0), (0, 0, 0), rgba))


def _link(name: str, visuals: str = "", mass: float = 0.1) -> str:
    return (f'<link name="{name}">{visuals}<inertial><origin xyz="0 0 0"/><mass value="{mass}"/>'
            f'<inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial></link>')


def _joint(name: str, kind: str, parent: str, child: str, xyz=(0, 0, 0), axis=(1, 0, 0)) -> str:
    limit = '<limit lower="-3.14" upper="3.14" effort="100" velocity="10"/>' if kind == "revolute" else ""
    ax = f'<axis xyz="{_v(axis)}"/>' if kind in ("revolute", "spherical") else ""
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{_v(xyz)}" rpy="0 0 0"/>{ax}{limit}</joint>')


def body_urdf(subject: Subject) -> str:
    """URDF text of the seated upper body of ``subject`` (lengths m)."""
    s = subject
    sd = s.side_sign
    hb = s.hip_above_seat
    thigh = 0.245 * s.height  # Winter Fig. 4.1
    shank = s.seat_height
    width = 0.75 * s.shoulder_breadth
    legs = "".join(
        _box((0.14, thigh, 0.13), (x, 0.5 * thigh - 0.05, -hb + 0.07), rgba=TROUSERS)
        + _box((0.11, 0.11, shank), (x, thigh - 0.07, -hb - 0.5 * shank + 0.08), rgba=TROUSERS)
        for x in (-0.09, 0.09))
    pelvis = _box((0.34, 0.22, 0.16), (0, -0.02, 0.0), rgba=TROUSERS) + legs
    t = s.trunk_length
    thorax = (_box((width, 0.21, 0.62 * t), (0, -0.01, 0.62 * t), rgba=SHIRT)
              + _box((0.8 * width, 0.19, 0.45 * t), (0, -0.01, 0.25 * t), rgba=SHIRT)
              + _visual('<cylinder radius="0.05" length="0.10"/>', (0, -0.02, t + 0.05), rgba=SKIN)
              + _visual('<sphere radius="0.095"/>', (0, -0.01, t + 0.17), rgba=SKIN)
              + _visual('<sphere radius="0.09"/>', (0, -0.03, t + 0.19), rgba=HAIR))
    clav = s.clavicle_length
    scapula = (_visual(f'<cylinder radius="0.035" length="{clav:.4f}"/>', (0.5 * sd * clav, -0.5 * s.clavicle_back, 0),
                       (0, 0.5 * np.pi, -np.arctan2(s.clavicle_back, clav) * sd), SHIRT)
               + _visual('<sphere radius="0.06"/>', (sd * clav, -s.clavicle_back, 0.01), rgba=SHIRT))
    hand = _box((2.2 * s.hand_length, 0.085, 0.03), (1.1 * s.hand_length, 0, 0), rgba=SKIN)
    parts = [
        _link("pelvis", pelvis, 1.0),
        _link("trunk_flex_link"), _link("trunk_bend_link"), _link("thorax", thorax, 1.0),
        _link("girdle_link"), _link("scapula", scapula),
        _link("upper_arm", _cyl_x(s.upper_arm_length, 0.045, SHIRT)),
        _link("forearm0"), _link("forearm", _cyl_x(s.forearm_length, 0.035, SKIN)),
        _link("hand_flex_link"), _link("hand", hand), _link("palm"),
        _link("acromion_link", _visual('<sphere radius="0.012"/>', rgba=(0.9, 0.2, 0.2, 1.0))),
        _joint("trunk_flexion", "revolute", "pelvis", "trunk_flex_link", axis=(-1, 0, 0)),
        _joint("trunk_bend", "revolute", "trunk_flex_link", "trunk_bend_link", axis=(0, sd, 0)),
        _joint("trunk_axial", "revolute", "trunk_bend_link", "thorax", axis=(0, 0, -sd)),
        _joint("girdle_protraction", "revolute", "thorax", "girdle_link", (sd * s.sc_lateral, 0, t), (0, 0, sd)),
        _joint("girdle_elevation", "revolute", "girdle_link", "scapula", axis=(0, -sd, 0)),
        _joint("gh", "spherical", "scapula", "upper_arm", (sd * clav, -s.clavicle_back, 0)),
        _joint("elbow", "revolute", "upper_arm", "forearm0", (s.upper_arm_length, 0, 0), (0, 0, 1)),
        _joint("pronation", "revolute", "forearm0", "forearm", axis=(-sd, 0, 0)),
        _joint("wrist_flexion", "revolute", "forearm", "hand_flex_link", (s.forearm_length, 0, 0), (0, sd, 0)),
        _joint("wrist_deviation", "revolute", "hand_flex_link", "hand", axis=(0, 0, 1)),
        _joint("palm", "fixed", "hand", "palm", (s.hand_length, 0, 0)),
        _joint("acromion", "fixed", "scapula", "acromion_link",
               (sd * (clav + s.acromion_lateral), -s.clavicle_back, s.acromion_offset)),
    ]
    # one element a line: PyBullet's URDF reader fails on very long lines
    return f'<?xml version="1.0"?>\n<robot name="patient_{s.name}">\n' + "\n".join(parts) + "\n</robot>\n"


def _static_box(p, client: int, centre, size, rgba, yaw: float = 0.0) -> int:
    vis = p.createVisualShape(p.GEOM_BOX, halfExtents=[0.5 * v for v in size], rgbaColor=rgba, physicsClientId=client)
    return p.createMultiBody(baseMass=0, baseVisualShapeIndex=vis, basePosition=list(map(float, centre)),
                             baseOrientation=p.getQuaternionFromEuler([0, 0, yaw]), physicsClientId=client)


def path_segments(points: np.ndarray, z: float, width: float = 0.008, thickness: float = 0.002):
    """(centres (M,3), sizes (M,3), yaws (M,)) of thin boxes along a polyline (N,3)."""
    a, b = points[:-1], points[1:]
    d = b - a
    length = np.linalg.norm(d[:, :2], axis=1)
    keep = length > 1e-6
    a, d, length = a[keep], d[keep], length[keep]
    centres = a + 0.5 * d
    centres[:, 2] = z
    sizes = np.stack([length + width, np.full(len(length), width), np.full(len(length), thickness)], axis=1)
    return centres, sizes, np.arctan2(d[:, 1], d[:, 0])


class PatientBody:
    """The patient, table, suitcase and path loaded into a PyBullet client.

    client: a pybullet client id (None: a new p.DIRECT client, closed by ``close``).
    ``pose(kin)`` sets every joint from a BodyKinematics at one time (length-1 or an
    index ``i``); ``link_positions()`` reads the joint centres back from PyBullet.
    """

    def __init__(self, subject: Subject, placement: Placement, client: int | None = None):
        import pybullet as p

        self.p = p
        self._own = client is None
        self.client = p.connect(p.DIRECT) if client is None else client
        self.subject = subject
        self.placement = placement
        self._dir = tempfile.TemporaryDirectory(prefix="patient_urdf_")
        urdf = Path(self._dir.name) / f"patient_{subject.name}_{subject.arm_side}.urdf"
        urdf.write_text(body_urdf(subject), encoding="utf-8")
        self.body = p.loadURDF(str(urdf), basePosition=list(map(float, placement.hip)), useFixedBase=True,
                               physicsClientId=self.client)
        self.joint_index = {}
        for j in range(p.getNumJoints(self.body, physicsClientId=self.client)):
            info = p.getJointInfo(self.body, j, physicsClientId=self.client)
            self.joint_index[info[1].decode()] = j
        self.scene = self._build_scene()

    def _build_scene(self) -> list[int]:
        p, c, pl = self.p, self.client, self.placement
        ids = [_static_box(p, c, pl.table_centre, pl.table_size, TABLE),
               _static_box(p, c, pl.box_centre, pl.box_size, SUITCASE)]
        tc, ts = pl.table_centre, pl.table_size
        for sx in (-1, 1):
            for sy in (-1, 1):
                leg = [tc[0] + sx * (0.5 * ts[0] - 0.04), tc[1] + sy * (0.5 * ts[1] - 0.04), 0.5 * (tc[2] - 0.015)]
                ids.append(_static_box(p, c, leg, (0.05, 0.05, tc[2] - 0.015), TABLE))
        hip = pl.hip
        seat_h = self.subject.seat_height
        ids.append(_static_box(p, c, (hip[0], hip[1] + 0.05, seat_h - 0.03), (0.46, 0.44, 0.06), CHAIR))
        ids.append(_static_box(p, c, (hip[0], hip[1] - 0.20, seat_h + 0.25), (0.44, 0.04, 0.5), CHAIR))
        top = pl.box_centre[2] + 0.5 * pl.box_size[2] + 0.0015
        centres, sizes, yaws = path_segments(pl.path.polyline(96), top)
        for ctr, size, yaw in zip(centres, sizes, yaws):
            ids.append(_static_box(p, c, ctr, size, PATH, yaw))
        return ids

    def pose(self, kin, i: int = 0) -> None:
        """Set the body to sample ``i`` of BodyKinematics ``kin``."""
        p, b, c, ji = self.p, self.body, self.client, self.joint_index
        values = {
            "trunk_flexion": kin.trunk_angles[i, 0], "trunk_bend": kin.trunk_angles[i, 1],
            "trunk_axial": kin.trunk_angles[i, 2], "girdle_elevation": kin.girdle_angles[i, 0],
            "girdle_protraction": kin.girdle_angles[i, 1], "elbow": kin.elbow_flexion[i],
            "pronation": kin.pronation[i], "wrist_flexion": kin.wrist_angles[i, 0],
            "wrist_deviation": kin.wrist_angles[i, 1],
        }
        for name, value in values.items():
            p.resetJointState(b, ji[name], float(value), physicsClientId=c)
        q_gh = kin.scapula_rot[i].T @ kin.upper_arm_rot[i]
        quat = Rotation.from_matrix(q_gh).as_quat()  # x, y, z, w: PyBullet's order
        p.resetJointStateMultiDof(b, ji["gh"], targetValue=list(map(float, quat)), physicsClientId=c)

    def link_frame(self, joint: str) -> tuple[np.ndarray, np.ndarray]:
        """(position (3,), rotation (3,3)) of the URDF frame of the link below ``joint``."""
        st = self.p.getLinkState(self.body, self.joint_index[joint], computeForwardKinematics=True,
                                 physicsClientId=self.client)
        pos = np.array(st[4])
        rot = np.array(self.p.getMatrixFromQuaternion(st[5])).reshape(3, 3)
        return pos, rot

    def link_positions(self) -> dict[str, np.ndarray]:
        """Joint centres read back from PyBullet: shoulder (GH), elbow, wrist, hand (palm
        centre), acromion, sc (m, robot frame)."""
        return {"shoulder": self.link_frame("gh")[0], "elbow": self.link_frame("elbow")[0],
                "wrist": self.link_frame("wrist_flexion")[0], "hand": self.link_frame("palm")[0],
                "acromion": self.link_frame("acromion")[0], "sc": self.link_frame("girdle_protraction")[0]}

    def render(self, width: int = 320, height: int = 240, eye=None, target=None) -> np.ndarray:
        """An RGB image (H, W, 3) uint8 by PyBullet's TinyRenderer (works in DIRECT)."""
        p = self.p
        tgt = self.placement.path.centre if target is None else np.asarray(target)
        eye = tgt + np.array([1.3, -0.9, 0.7]) if eye is None else np.asarray(eye)
        view = p.computeViewMatrix(list(map(float, eye)), list(map(float, tgt)), [0, 0, 1])
        proj = p.computeProjectionMatrixFOV(50, width / height, 0.05, 10.0)
        img = p.getCameraImage(width, height, view, proj, renderer=p.ER_TINY_RENDERER, physicsClientId=self.client)
        return np.reshape(np.asarray(img[2], dtype=np.uint8), (height, width, 4))[:, :, :3]

    def close(self) -> None:
        if self._own and self.client is not None:
            self.p.disconnect(self.client)
        self.client = None
        self._dir.cleanup()
