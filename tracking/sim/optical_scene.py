"""The PyBullet scene the exoskeleton cameras see: a minimal seated upper body (trunk,
head, shoulder, upper arm, forearm, hand as visual shapes), the two markers and the
exoskeleton URDF, all kinematic (poses set every frame, no dynamics), in ``p.DIRECT``.

The body here is deliberately small and self-contained (``_BodyVisuals``); it needs only
BodyKinematics and the subject's segment lengths, so a richer body model can replace it.
"""
from __future__ import annotations

import numpy as np

from tracking.optical.markers import DEFAULT_MARKER, MarkerGeometry
from tracking.optical.se3 import make_T
from tracking.sim.exoskeleton import ASSET_URDF, ExoFit, write_urdf
from tracking.sim.markers import ARM_RADIUS, create_marker_body, place_body

SKIN = (0.86, 0.67, 0.56, 1.0)
SHIRT = (0.42, 0.43, 0.40, 1.0)
FAR_AWAY = make_T(np.eye(3), np.array([0.0, 0.0, -50.0]))


def lowpoly_capsule(radius: float, length: float, segments: int = 14, rings: int = 4):
    """A capsule along z (cylinder of ``length`` between hemispheres of ``radius``) as a
    coarse triangle mesh: (vertices, indices, normals). TinyRenderer's cost grows with the
    triangle count; PyBullet's built-in spheres and capsules are finely tessellated."""
    verts, normals = [], []
    phis = np.linspace(0.0, np.pi / 2, rings + 1)
    # rings from the bottom pole to the top pole: lower hemisphere, then upper
    levels = [(-length / 2, -np.cos(p), np.sin(p)) for p in phis] + [(length / 2, np.sin(p), np.cos(p)) for p in phis]
    th = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    for zc, nz, rho in levels:
        for t in th:
            n = np.array([rho * np.cos(t), rho * np.sin(t), nz])
            verts.append(list(n * radius + np.array([0.0, 0.0, zc])))
            normals.append(list(n))
    idx = []
    for a in range(len(levels) - 1):
        for k in range(segments):
            i0, i1 = a * segments + k, a * segments + (k + 1) % segments
            j0, j1 = i0 + segments, i1 + segments
            idx += [i0, i1, j1, i0, j1, j0]
    return verts, idx, normals


class _BodyVisuals:
    def __init__(self, client: int, subject):
        import pybullet as p

        def body(shape, rgba, **kw):
            vs = p.createVisualShape(shape, rgbaColor=list(rgba), physicsClientId=client, **kw)
            return p.createMultiBody(0, -1, vs, [0, 0, 0], physicsClientId=client)

        self.client = client
        self.s = subject
        self.trunk = body(p.GEOM_BOX, SHIRT, halfExtents=[0.14, 0.09, subject.trunk_length / 2])
        v, i, n = lowpoly_capsule(0.09, 0.0, 10, 3)
        self.head = body(p.GEOM_MESH, SKIN, vertices=v, indices=i, normals=n)
        def capsule(rgba, radius, length):
            v, i, n = lowpoly_capsule(radius, length)
            return body(p.GEOM_MESH, rgba, vertices=v, indices=i, normals=n)

        self.shoulder = capsule(SHIRT, ARM_RADIUS, 0.0)
        self.upper = capsule(SKIN, ARM_RADIUS, subject.upper_arm_length - 0.05)
        self.fore = capsule(SKIN, 0.035, subject.forearm_length - 0.04)
        self.hand = body(p.GEOM_BOX, SKIN, halfExtents=[0.045, 0.02, 0.04])

    def place(self, kin, i: int) -> None:
        c = self.client
        RT = kin.trunk_rot[i]
        lateral = self.s.sc_lateral + self.s.clavicle_length
        place_body(c, self.trunk, make_T(RT, kin.shoulder[i] - RT @ np.array([lateral, -0.03, self.s.trunk_length / 2])))
        place_body(c, self.head, make_T(RT, kin.shoulder[i] + RT @ np.array([-0.18, 0.0, 0.2])))
        place_body(c, self.shoulder, make_T(kin.scapula_rot[i], kin.shoulder[i]))
        RA = kin.upper_arm_rot[i]
        place_body(c, self.upper, make_T(RA[:, [1, 2, 0]], 0.5 * (kin.shoulder[i] + kin.elbow[i])))
        RF = kin.forearm_rot[i]
        place_body(c, self.fore, make_T(RF[:, [1, 2, 0]], 0.5 * (kin.elbow[i] + kin.wrist[i])))
        RH = kin.hand_rot[i]
        place_body(c, self.hand, make_T(RH, kin.wrist[i] + 0.05 * RH[:, 0]))

    def hide(self) -> None:
        for b in (self.trunk, self.head, self.shoulder, self.upper, self.fore, self.hand):
            place_body(self.client, b, FAR_AWAY)


class OpticalScene:
    """The rendered world. ``set_pose(kin, i, markers, q)`` poses body, markers and
    exoskeleton at sample i; cameras render it with ``SimCamera.render(scene.client, T)``."""

    def __init__(self, subject, fit: ExoFit, geometry: MarkerGeometry = DEFAULT_MARKER, with_body: bool = True):
        import pybullet as p

        self.client = p.connect(p.DIRECT)
        if not ASSET_URDF.exists():
            write_urdf()
        self.exo = p.loadURDF(str(ASSET_URDF), basePosition=list(fit.base), useFixedBase=True,
                              physicsClientId=self.client)
        self.n_joints = p.getNumJoints(self.exo, physicsClientId=self.client)
        self.body = _BodyVisuals(self.client, subject) if with_body else None
        self.markers = {"m0": create_marker_body(self.client, geometry), "m1": create_marker_body(self.client, geometry)}
        self.calibration_object = create_marker_body(self.client, geometry)
        place_body(self.client, self.calibration_object, FAR_AWAY)

    def set_pose(self, kin, i: int, marker_T: dict[str, np.ndarray], q: np.ndarray) -> None:
        import pybullet as p

        if self.body is not None:
            self.body.place(kin, i)
        for name, body in self.markers.items():
            place_body(self.client, body, marker_T[name][i])
        for j in range(self.n_joints):
            p.resetJointState(self.exo, j, float(q[j]), physicsClientId=self.client)

    def set_exo(self, q: np.ndarray) -> None:
        import pybullet as p

        for j in range(self.n_joints):
            p.resetJointState(self.exo, j, float(q[j]), physicsClientId=self.client)

    def show_calibration_object(self, T: np.ndarray | None) -> None:
        """Show the calibration object at pose T (world), hide the patient (None: remove it)."""
        place_body(self.client, self.calibration_object, FAR_AWAY if T is None else T)
        if T is not None:
            if self.body is not None:
                self.body.hide()
            for b in self.markers.values():
                place_body(self.client, b, FAR_AWAY)

    def close(self) -> None:
        import pybullet as p

        if self.client is not None and p.isConnected(self.client):
            p.disconnect(self.client)
        self.client = None
