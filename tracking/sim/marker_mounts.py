"""The two planar markers on the simulated patient: where they are mounted, the true
marker-to-joint transforms, and their PyBullet visual bodies.

m0 (acromion, Appendix A 3(a)ii): the plate lies 15 mm above the acromion landmark on a
small fixation, face up; x_m0 = forward (y_S), y_m0 = medial (-x_S), z_m0 = up (z_S) of
the shoulder-girdle frame S.
m1 (distal upper arm, 3(a)iii): on a cuff-like fixation on the antero-lateral side of
the humerus (45 deg from lateral towards the forearm, clear of the exoskeleton bar that
runs postero-laterally), 60 mm above the elbow centre, 12 mm off the skin of an arm of
radius 45 mm; x_m1 = x_A (along the humerus), z_m1 = the face normal (y_A + z_A)/sqrt 2.

Joint coordinate systems (Fig. 12): GH CS = the GH reference frame G at the GH centre
(X forward, Y lateral, Z down); elbow CS at the elbow centre with Y along the humerus
towards the GH centre, X = x_P (forward), Z = y_P (lateral).
"""
from __future__ import annotations

import numpy as np

from tracking.geometry.arm_frames import paper_rot_from_segment
from tracking.geometry.marker_geometry import DEFAULT_MARKER, MarkerGeometry
from tracking.geometry.rotations import rot_x
from tracking.geometry.se3 import inv_T, make_T, quat_xyzw_from_R
from tracking.sim.optical_movements import gh_reference_rot

ARM_RADIUS = 0.045
M0_STANDOFF = 0.015
M1_ABOVE_ELBOW = 0.06
M1_STANDOFF = 0.012
M1_ANGLE = -np.pi / 4  # rotation of m1 about the humerus from the lateral side
R_M0_S = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # columns: m0 axes in S


def marker_poses(kin, upper_arm_length: float) -> dict[str, np.ndarray]:
    """True marker poses T_m^R (N, 4, 4) of m0 and m1 for BodyKinematics kin."""
    RS = kin.scapula_rot
    T0 = make_T(RS @ R_M0_S, kin.acromion + M0_STANDOFF * RS[:, :, 2])
    RA = kin.upper_arm_rot
    R1 = RA @ rot_x(M1_ANGLE)
    p1 = kin.shoulder + (upper_arm_length - M1_ABOVE_ELBOW) * RA[:, :, 0] + (ARM_RADIUS + M1_STANDOFF) * R1[:, :, 2]
    T1 = make_T(R1, p1)
    return {"m0": T0, "m1": T1}


def joint_frames(kin) -> dict[str, np.ndarray]:
    """True joint CSs in R (N, 4, 4): "G" (GH centre, GH reference frame), "elw" (elbow CS),
    and "arm" (the paper's arm frame P at the midpoint of GH and elbow centres)."""
    RG = gh_reference_rot(kin)
    RP = paper_rot_from_segment(kin.upper_arm_rot)
    R_elw = np.stack([RP[:, :, 0], -RP[:, :, 2], RP[:, :, 1]], -1)
    return {"G": make_T(RG, kin.shoulder), "elw": make_T(R_elw, kin.elbow),
            "arm": make_T(RP, 0.5 * (kin.shoulder + kin.elbow))}


def true_mounts(kin, upper_arm_length: float) -> dict[str, np.ndarray]:
    """Constant true transforms (4, 4), from the first sample: T_G^m0, T_elw^m1 and the
    marker-to-arm mounting T_arm^m1 (rotation used by the arm pose, section 3.3.4 4c)."""
    m = marker_poses(kin.select(slice(0, 1)), upper_arm_length)
    j = joint_frames(kin.select(slice(0, 1)))
    return {"T_G_m0": (inv_T(m["m0"]) @ j["G"])[0], "T_elw_m1": (inv_T(m["m1"]) @ j["elw"])[0],
            "T_arm_m1": (inv_T(m["m1"]) @ j["arm"])[0]}


def disk_mesh(radius: float, n: int = 24, height: float = 5e-5):
    """A flat disk (triangle fan of n segments) ``height`` m above the plate, normal +z:
    (vertices, indices, normals) for ``p.createVisualShape(p.GEOM_MESH, ...)``. (PyBullet's
    GEOM_CYLINDER visual renders as a dome in TinyRenderer, 1 mm proud of the plate.)"""
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    verts = [[0.0, 0.0, height]] + [[radius * np.cos(t), radius * np.sin(t), height] for t in a]
    idx = []
    for i in range(n):
        idx += [0, 1 + i, 1 + (i + 1) % n]
    return verts, idx, [[0.0, 0.0, 1.0]] * (n + 1)


PLATE_THICKNESS = 0.003  # m, the marker plate behind its face (z_m = 0)


def marker_box(geometry: MarkerGeometry = DEFAULT_MARKER) -> np.ndarray:
    """The eight corners (8, 3) m, in the marker frame, of a box holding the rendered marker
    (plate and disks 0.05 mm proud of its face, with 1 mm to spare)."""
    half = geometry.plate_side / 2.0
    return np.array([[x, y, z] for x in (-half, half) for y in (-half, half) for z in (-PLATE_THICKNESS, 0.001)])


def create_marker_body(client: int, geometry: MarkerGeometry = DEFAULT_MARKER,
                       plate_rgba=(0.93, 0.93, 0.9, 1.0)) -> int:
    """A marker as a PyBullet multibody of visual shapes only (mass 0): a plate whose
    face is the marker frame's z = 0 plane, four flat disks 0.05 mm proud of it. Returns
    the body id; place it with ``place_body``."""
    import pybullet as p

    half = geometry.plate_side / 2.0
    plate = p.createVisualShape(p.GEOM_BOX, halfExtents=[half, half, PLATE_THICKNESS / 2],
                                rgbaColor=list(plate_rgba), visualFramePosition=[0, 0, -PLATE_THICKNESS / 2],
                                physicsClientId=client)
    verts, idx, normals = disk_mesh(geometry.disk_radius)
    disks = [p.createVisualShape(p.GEOM_MESH, vertices=verts, indices=idx, normals=normals,
                                 rgbaColor=list(c) + [1.0], physicsClientId=client) for c in geometry.colors]
    pts = geometry.model_points()
    n = len(disks)
    return p.createMultiBody(0, -1, plate, [0, 0, 0], linkMasses=[0] * n, linkCollisionShapeIndices=[-1] * n,
                             linkVisualShapeIndices=disks, linkPositions=[[x, y, 0.0] for x, y, _ in pts],
                             linkOrientations=[[0, 0, 0, 1]] * n, linkInertialFramePositions=[[0, 0, 0]] * n,
                             linkInertialFrameOrientations=[[0, 0, 0, 1]] * n, linkParentIndices=[0] * n,
                             linkJointTypes=[p.JOINT_FIXED] * n, linkJointAxis=[[0, 0, 1]] * n,
                             physicsClientId=client)


def place_body(client: int, body: int, T: np.ndarray) -> None:
    """Move a kinematic body so that its base frame is at pose T (4, 4) in the world."""
    import pybullet as p

    p.resetBasePositionAndOrientation(body, list(T[:3, 3]), quat_xyzw_from_R(T[:3, :3]), physicsClientId=client)
