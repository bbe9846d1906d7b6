"""The PyBullet scene the exoskeleton cameras see: a minimal seated upper body (trunk,
head, shoulder, upper arm, forearm, hand as visual shapes), the two markers and the
exoskeleton, all kinematic (poses set every frame, no dynamics), in ``p.DIRECT``.

Two builds of the same world:

- ``OpticalScene``: the reference build, one client with everything (the exoskeleton
  loaded from its URDF, posed by its joint values); also used for the calibration object.
- ``CameraScene``: one client per camera, for speed (TinyRenderer's cost is per covered
  pixel and per pixel of each triangle's bounding box, ``docs/optical.md``). Same shapes,
  same poses, same light, so the same images (``tests/test_cameras_culling.py``), built so
  that TinyRenderer does less work:
    - only the parts whose bounding sphere enters that camera's view frustum at some frame
      of the sequence are in its client (``visible_parts``; a part outside the frustum
      cannot cover a pixel);
    - parts are created nearest first (median depth in that camera), because TinyRenderer
      draws in creation order and a fragment behind the depth buffer is not shaded;
    - the exoskeleton bars are separate bodies posed at the link frames of the same
      forward kinematics, as box meshes split along their length (``box_mesh``): the same
      surface, but no long thin triangle whose bounding box spans the image;
    - all poses are computed once for the sequence (``part_poses``), vectorised.

The body here is deliberately small and self-contained (``_BodyVisuals``); it needs only
BodyKinematics and the subject's segment lengths, so a richer body model can replace it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tracking.geometry.camera import CameraIntrinsics
from tracking.geometry.marker_geometry import DEFAULT_MARKER, MarkerGeometry
from tracking.geometry.se3 import make_T, quat_from_R
from tracking.geometry.exoskeleton_links import urdf_path
from tracking.sim.exoskeleton import _GREY, _VISUALS, LINK_NAMES, ExoFit, link_visuals, write_urdf
from tracking.sim.marker_mounts import ARM_RADIUS, create_marker_body, place_body

SKIN = (0.86, 0.67, 0.56, 1.0)
SHIRT = (0.42, 0.43, 0.40, 1.0)
EXO_GREY = tuple(float(v) for v in _GREY.split())
FAR_AWAY = make_T(np.eye(3), np.array([0.0, 0.0, -50.0]))
BODY_PARTS = ("trunk", "head", "shoulder", "upper", "fore", "hand")
EXO_PARTS = tuple(f"exo_{link}" for link in LINK_NAMES)
MARKER_PARTS = ("m0", "m1")
BAR_CELL = 0.04  # m, longest cell of an exoskeleton bar mesh along its length


def lowpoly_capsule(radius: float, length: float, segments: int = 14, rings: int = 4, length_cells: int = 1):
    """A capsule along z (cylinder of ``length`` between hemispheres of ``radius``) as a
    coarse triangle mesh: (vertices, indices, normals). TinyRenderer's cost grows with the
    triangle count; PyBullet's built-in spheres and capsules are finely tessellated.
    ``length_cells`` > 1 splits the cylinder into that many rings of quads (the same
    surface and normals; smaller triangle bounding boxes)."""
    verts, normals = [], []
    phis = np.linspace(0.0, np.pi / 2, rings + 1)
    # rings from the bottom pole to the top pole: lower hemisphere, cylinder, upper hemisphere
    zs = np.linspace(-length / 2, length / 2, length_cells + 1)[1:-1]
    levels = ([(-length / 2, -np.cos(p), np.sin(p)) for p in phis] + [(z, 0.0, 1.0) for z in zs]
              + [(length / 2, np.sin(p), np.cos(p)) for p in phis])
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


def box_mesh(half_extents, max_cell: float = BAR_CELL):
    """A box centred at the origin as a triangle mesh (vertices, indices, normals), each
    face split into a grid of cells no longer than ``max_cell`` m (flat normals, outward,
    counter-clockwise seen from outside): the surface of ``p.GEOM_BOX`` with smaller
    triangles."""
    h = np.asarray(half_extents, float)
    verts, normals, idx = [], [], []
    for axis in range(3):
        for sign in (1.0, -1.0):
            u, v = (axis + 1) % 3, (axis + 2) % 3
            if sign < 0:
                u, v = v, u  # keep (e_u x e_v) = sign * e_axis: outward, counter-clockwise
            nu = max(1, int(np.ceil(2 * h[u] / max_cell - 1e-9)))
            nv = max(1, int(np.ceil(2 * h[v] / max_cell - 1e-9)))
            n = np.zeros(3)
            n[axis] = sign
            base = len(verts)
            for b in np.linspace(-h[v], h[v], nv + 1):
                for a in np.linspace(-h[u], h[u], nu + 1):
                    x = np.zeros(3)
                    x[axis], x[u], x[v] = sign * h[axis], a, b
                    verts.append(list(x))
                    normals.append(list(n))
            for jb in range(nv):
                for ja in range(nu):
                    i0 = base + jb * (nu + 1) + ja
                    i1, j0 = i0 + 1, i0 + nu + 1
                    idx += [i0, i1, j0 + 1, i0, j0 + 1, j0]
    return verts, idx, normals


def body_part_poses(kin, subject) -> dict[str, np.ndarray]:
    """World poses (N, 4, 4) of the body's visual parts (``BODY_PARTS``) for BodyKinematics
    kin (all samples, vectorised); the trunk and head lie medial of the subject's arm side."""
    RT = kin.trunk_rot
    side = subject.side_sign
    lateral = subject.sc_lateral + subject.clavicle_length
    RA, RF, RH = kin.upper_arm_rot, kin.forearm_rot, kin.hand_rot
    off_trunk = np.array([side * lateral, -0.03, subject.trunk_length / 2])
    off_head = np.array([-side * 0.18, 0.0, 0.2])
    return {
        "trunk": make_T(RT, kin.shoulder - RT @ off_trunk),
        "head": make_T(RT, kin.shoulder + RT @ off_head),
        "shoulder": make_T(kin.scapula_rot, kin.shoulder),
        "upper": make_T(RA[:, :, [1, 2, 0]], 0.5 * (kin.shoulder + kin.elbow)),
        "fore": make_T(RF[:, :, [1, 2, 0]], 0.5 * (kin.elbow + kin.wrist)),
        "hand": make_T(RH, kin.wrist + 0.05 * RH[:, :, 0]),
    }


def exo_part_poses(fit: ExoFit, q: np.ndarray) -> dict[str, np.ndarray]:
    """World poses (N, 4, 4) of the exoskeleton's bars (``EXO_PARTS``: the centre of each
    link's box visual) at joint values q (N, 9): link frames by the chain's forward
    kinematics (the URDF's, ``tests/test_exo_chain.py``) times the visual origin."""
    links = fit.link_poses(q)
    visuals = link_visuals(fit.arm_side)
    out = {}
    for link in LINK_NAMES:
        (kind, size, xyz), = visuals[link]
        out[f"exo_{link}"] = links[link] @ make_T(np.eye(3), np.array(xyz))
    return out


@dataclass(frozen=True)
class PartShape:
    """One rendered part: how to build it in a client (``create(client) -> body id``) and its
    bounding sphere in its own frame (centre at the origin), radius m."""

    name: str
    radius: float

    def create(self, client: int, subject, geometry: MarkerGeometry) -> int:
        import pybullet as p

        def body(shape, rgba, **kw):
            vs = p.createVisualShape(shape, rgbaColor=list(rgba), physicsClientId=client, **kw)
            return p.createMultiBody(0, -1, vs, [0, 0, 0], physicsClientId=client)

        def mesh(rgba, vin):
            v, i, n = vin
            return body(p.GEOM_MESH, rgba, vertices=v, indices=i, normals=n)

        n = self.name
        if n in MARKER_PARTS:
            return create_marker_body(client, geometry)
        if n.startswith("exo_"):
            (_, size, _), = _VISUALS[n[4:]]
            return mesh(EXO_GREY, box_mesh(0.5 * np.asarray(size)))
        if n == "trunk":
            return body(p.GEOM_BOX, SHIRT, halfExtents=[0.14, 0.09, subject.trunk_length / 2])
        if n == "head":
            return mesh(SKIN, lowpoly_capsule(0.09, 0.0, 10, 3))
        if n == "shoulder":
            return mesh(SHIRT, lowpoly_capsule(ARM_RADIUS, 0.0))
        if n == "upper":
            return mesh(SKIN, lowpoly_capsule(ARM_RADIUS, subject.upper_arm_length - 0.05, length_cells=4))
        if n == "fore":
            return mesh(SKIN, lowpoly_capsule(0.035, subject.forearm_length - 0.04, length_cells=4))
        if n == "hand":
            return body(p.GEOM_BOX, SKIN, halfExtents=[0.045, 0.02, 0.04])
        raise ValueError(f"scene part: unknown name {n!r}")


def part_shapes(subject, geometry: MarkerGeometry = DEFAULT_MARKER) -> dict[str, PartShape]:
    """Bounding spheres of every part (``BODY_PARTS + EXO_PARTS + MARKER_PARTS``)."""
    shapes = {
        "trunk": PartShape("trunk", float(np.linalg.norm([0.14, 0.09, subject.trunk_length / 2]))),
        "head": PartShape("head", 0.09),
        "shoulder": PartShape("shoulder", ARM_RADIUS),
        "upper": PartShape("upper", ARM_RADIUS + (subject.upper_arm_length - 0.05) / 2),
        "fore": PartShape("fore", 0.035 + (subject.forearm_length - 0.04) / 2),
        "hand": PartShape("hand", float(np.linalg.norm([0.045, 0.02, 0.04]))),
    }
    for name in MARKER_PARTS:
        shapes[name] = PartShape(name, float(np.sqrt(2) * geometry.plate_side / 2 + 0.004))
    for link in LINK_NAMES:
        (_, size, _), = _VISUALS[link]
        shapes[f"exo_{link}"] = PartShape(f"exo_{link}", float(np.linalg.norm(size) / 2))
    return shapes


def in_frustum(T_cam: np.ndarray, centres: np.ndarray, radius: float, intr: CameraIntrinsics,
               near: float, far: float, margin: float = 0.01) -> np.ndarray:
    """Whether spheres (centres (N, 3) m in the world, ``radius`` m, grown by ``margin``)
    intersect the view frustum of cameras T_cam (N, 4, 4) (camera frame C: z optical axis;
    square pixels, vertical = horizontal field of view ``intr.fov_deg``; clip planes near,
    far m). Conservative: True may be a sphere just outside a frustum corner, never
    False for a sphere that reaches into the frustum. (N,) bool."""
    d = centres - T_cam[:, :3, 3]
    c = np.einsum("nji,nj->ni", T_cam[:, :3, :3], d)  # centres in C
    r = radius + margin
    a = np.radians(intr.fov_deg) / 2
    ca, sa = np.cos(a), np.sin(a)
    x, y, z = c[:, 0], c[:, 1], c[:, 2]
    # the four side planes through the optical centre, inward normals (-+cos a, 0, sin a)...
    ok = (z * sa - x * ca >= -r) & (z * sa + x * ca >= -r) & (z * sa - y * ca >= -r) & (z * sa + y * ca >= -r)
    return ok & (z >= near - r) & (z <= far + r)


def part_visibility(T_cam: np.ndarray, poses: dict[str, np.ndarray], shapes: dict[str, PartShape],
                    intr: CameraIntrinsics, near: float, far: float) -> dict[str, np.ndarray]:
    """For camera poses T_cam (N, 4, 4) and part poses (name -> (N, 4, 4)): name -> (N,)
    bool, the frames where the part's bounding sphere reaches into the view frustum."""
    return {name: in_frustum(T_cam, T[:, :3, 3], shapes[name].radius, intr, near, far) for name, T in poses.items()}


def visible_parts(T_cam: np.ndarray, poses: dict[str, np.ndarray], visibility: dict[str, np.ndarray]) -> list[str]:
    """The parts that enter the view at some frame (``part_visibility``), nearest first:
    by the median depth of the part's centre along the optical axis of cameras T_cam
    (N, 4, 4) over the frames where it is in view."""
    order = []
    for name, T in poses.items():
        seen = visibility[name]
        if seen.any():
            d = np.einsum("ni,ni->n", T[seen, :3, 3] - T_cam[seen, :3, 3], T_cam[seen, :3, 2])
            order.append((float(np.median(d)), name))
    return [name for _, name in sorted(order)]


def pose_lists(T: np.ndarray) -> list[tuple[list[float], list[float]]]:
    """PyBullet (position, quaternion [x, y, z, w]) lists of poses T (N, 4, 4)."""
    q = quat_from_R(T[:, :3, :3])[:, [1, 2, 3, 0]]
    return list(zip(T[:, :3, 3].tolist(), q.tolist()))


class CameraScene:
    """One camera's world in its own ``p.DIRECT`` client: the given parts (names of
    ``part_shapes``) created in the given order, with their poses for every frame
    (name -> (N, 4, 4)). ``set_frame(i)`` poses them; the camera renders ``client``.

    ``visible`` (name -> (N,) bool, optional): frames where the part can be in the view
    (``in_frustum``); elsewhere the part is made transparent (alpha 0), which TinyRenderer
    skips altogether (not even its vertices are transformed)."""

    def __init__(self, parts: list[str], poses: dict[str, np.ndarray], subject,
                 geometry: MarkerGeometry = DEFAULT_MARKER, visible: dict[str, np.ndarray] | None = None):
        import pybullet as p

        self.client = p.connect(p.DIRECT)
        shapes = part_shapes(subject, geometry)
        self.parts = list(parts)
        self.bodies = [shapes[n].create(self.client, subject, geometry) for n in self.parts]
        self._poses = [pose_lists(poses[n]) for n in self.parts]
        self._visible = None if visible is None else [np.asarray(visible[n], bool) for n in self.parts]
        self._shown = [True] * len(self.parts)
        # (link index, rgba) of every visual shape of each body, to hide and show it
        self._colours = [[(v[1], list(v[7])) for v in p.getVisualShapeData(b, physicsClientId=self.client)]
                         for b in self.bodies]

    def _show(self, k: int, show: bool) -> None:
        import pybullet as p

        for link, rgba in self._colours[k]:
            p.changeVisualShape(self.bodies[k], link, rgbaColor=rgba if show else rgba[:3] + [0.0],
                                physicsClientId=self.client)
        self._shown[k] = show

    def set_frame(self, i: int) -> None:
        import pybullet as p

        c = self.client
        for k, (body, poses) in enumerate(zip(self.bodies, self._poses)):
            if self._visible is not None:
                show = bool(self._visible[k][i])
                if show != self._shown[k]:
                    self._show(k, show)
                if not show:
                    continue
            pos, quat = poses[i]
            p.resetBasePositionAndOrientation(body, pos, quat, physicsClientId=c)

    def close(self) -> None:
        import pybullet as p

        if self.client is not None and p.isConnected(self.client):
            p.disconnect(self.client)
        self.client = None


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
        poses = body_part_poses(kin.select(slice(i, i + 1)), self.s)
        for name in BODY_PARTS:
            place_body(self.client, getattr(self, name), poses[name][0])

    def hide(self) -> None:
        for b in (self.trunk, self.head, self.shoulder, self.upper, self.fore, self.hand):
            place_body(self.client, b, FAR_AWAY)


class OpticalScene:
    """The rendered world. ``set_pose(kin, i, markers, q)`` poses body, markers and
    exoskeleton at sample i; cameras render it with ``SimCamera.render(scene.client, T)``."""

    def __init__(self, subject, fit: ExoFit, geometry: MarkerGeometry = DEFAULT_MARKER, with_body: bool = True):
        import pybullet as p

        self.client = p.connect(p.DIRECT)
        urdf = urdf_path(fit.arm_side)
        if not urdf.exists():
            write_urdf(arm_side=fit.arm_side)
        self.exo = p.loadURDF(str(urdf), basePosition=list(fit.base), useFixedBase=True,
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
