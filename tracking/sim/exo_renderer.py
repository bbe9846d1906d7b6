"""The two RGB-D cameras of the simulated exoskeleton: the rendered scene of a session and
its images (PyBullet TinyRenderer, then the cameras' noise models).

``ExoRenderer`` holds, for one session, the truth it renders (the body's kinematics, the
exoskeleton's true joints and fit, the true camera poses), the markers as rendered (with a
``marker_shift``), the marker design, and one ``SimCamera`` per camera with its own noise
stream (seed ``seed * 10 + i``), so a camera's images do not depend on which process
renders them. Scenes are built lazily: one reference world with everything
(``scene``) and, per camera, a world of only the parts that enter its view
(``camera_scene``, the same images, faster).

By default (``windowed``) each image is rendered only in the window around the markers
that can be in it (``marker_windows``: both markers' plates, projected, grown by
``WINDOW_MARGIN_PX``): TinyRenderer's cost is per pixel, the markers cover a fifth of the
image or less, and the trackers look only at the markers (the rest of the image shows
nothing; ``windowed=False`` renders the whole scene).

Frames: world = robot frame R = the exoskeleton's E; poses (4, 4) T_x^E, metres.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from tracking.geometry.camera import CameraIntrinsics
from tracking.geometry.marker_geometry import MarkerGeometry
from tracking.geometry.se3 import inv_T
from tracking.sim.cameras import FAR, NEAR, ColorNoise, DepthNoise, SimCamera

CAMERAS = ("r0", "r1")
# px around a marker's projected plate that a window keeps: the colour blur's
# kernel (radius 3 px at 0.7 px sigma), the flying-pixel filter's neighbour (1 px), the
# renderer's principal point within 1 px of the model's, and spare; pixels this far from a
# marker do not enter any detector (disks and plate lie inside the box)
WINDOW_MARGIN_PX = 8


def marker_windows(T_cam: np.ndarray, T_markers: list[np.ndarray], box: np.ndarray, intr: CameraIntrinsics,
                   near: float, margin_px: int = WINDOW_MARGIN_PX) -> np.ndarray:
    """The pixel window (N, 4) int (u0, v0, u1, v1: columns [u0, u1), rows [v0, v1)) of
    cameras T_cam (N, 4, 4) that holds every marker T_markers ((N, 4, 4) each), whose shape
    lies inside the convex hull of ``box`` ((K, 3) m in the marker frame), with
    ``margin_px`` px around it, clipped to the image; empty (u1 <= u0) where no marker
    reaches into the image; the whole image where a marker crosses the near plane. (The
    projection of a convex hull is the hull of the projected points.)"""
    n = len(T_cam)
    size = np.array([intr.width, intr.height])
    out = np.zeros((n, 4), int)
    whole = np.zeros(n, bool)
    for T_m in T_markers:
        rel = inv_T(T_cam) @ T_m
        corners = np.einsum("nij,kj->nki", rel[:, :3, :3], box) + rel[:, None, :3, 3]  # (N, K, 3) in C
        z = corners[..., 2]
        ahead = (z > near).all(axis=1)
        whole |= ~ahead & (z > near).any(axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = intr.project(corners)
        w = np.zeros((n, 4), int)
        w[ahead, :2] = np.clip(np.floor(uv[ahead].min(axis=1)) - margin_px, 0, size)
        w[ahead, 2:] = np.clip(np.ceil(uv[ahead].max(axis=1)) + margin_px + 1, 0, size)
        new = (w[:, 2] > w[:, 0]) & (w[:, 3] > w[:, 1])  # this marker reaches into the image
        old = (out[:, 2] > out[:, 0]) & (out[:, 3] > out[:, 1])
        both = new & old
        out[new & ~old] = w[new & ~old]
        out[both, :2] = np.minimum(out[both, :2], w[both, :2])
        out[both, 2:] = np.maximum(out[both, 2:], w[both, 2:])
    out[whole] = (0, 0, intr.width, intr.height)
    return out


class ExoRenderer:
    """The images of one simulated exoskeleton session.

    subject: the Subject in the device. truth: its ``OpticalTruth`` (kin, q, fit, cameras at
    the frames' times). rendered_markers: {"m0", "m1"} -> (N, 4, 4) the markers as
    rendered. geometry: the marker design. intrinsics, depth_noise, color_noise: the
    cameras' model; seed: the session seed of their noise streams.
    """

    def __init__(self, subject, truth, rendered_markers: dict[str, np.ndarray], geometry: MarkerGeometry,
                 intrinsics: CameraIntrinsics, depth_noise: DepthNoise, color_noise: ColorNoise, seed: int,
                 windowed: bool = True):
        self.subject = subject
        self.truth = truth
        self.rendered_markers = rendered_markers
        self.geometry = geometry
        self.intr = intrinsics
        self.cameras = {c: SimCamera(intrinsics, depth_noise, color_noise, seed=seed * 10 + i)
                        for i, c in enumerate(CAMERAS)}
        self._scene = None
        self._camera_scenes: dict = {}
        self._part_poses = None
        self.windowed = windowed
        self._windows: dict[str, np.ndarray] = {}

    def windows(self, camera_id: str) -> np.ndarray:
        """The render window (N, 4) of one camera at every frame (``marker_windows`` of both
        markers as rendered)."""
        if camera_id not in self._windows:
            from tracking.sim.marker_mounts import marker_box

            self._windows[camera_id] = marker_windows(self.truth.cameras[camera_id],
                                                      [self.rendered_markers[m] for m in ("m0", "m1")],
                                                      marker_box(self.geometry), self.intr, NEAR)
        return self._windows[camera_id]

    def restart_noise(self) -> None:
        """Restart every camera's noise stream from its seed (each iteration of a source
        yields the same images)."""
        self.cameras = {c: dataclasses.replace(cam) for c, cam in self.cameras.items()}

    def markers_in_view(self, margin_px: float = 1.0) -> dict[str, np.ndarray]:
        """Geometric coverage, from the truth (no rendering, occlusion not counted):
        {"m0", "m1"} -> (N,) bool, whether all four disks of the marker (as rendered) lie
        inside its camera's image (r0 for m0, r1 for m1) with ``margin_px`` px to spare
        beyond the disk's radius, within the sensing range and with the face towards the
        camera, at each frame."""
        tr, intr = self.truth, self.intr
        out = {}
        for cam, m in (("r0", "m0"), ("r1", "m1")):
            rel = inv_T(tr.cameras[cam]) @ self.rendered_markers[m]  # T_m^C (N, 4, 4)
            P = np.einsum("nij,kj->nki", rel[:, :3, :3], self.geometry.model_points()) + rel[:, None, :3, 3]
            z = P[..., 2]
            with np.errstate(divide="ignore", invalid="ignore"):
                uv = intr.project(P)
                lo = intr.f * self.geometry.disk_radius / z + margin_px - 0.5
            inside = ((uv[..., 0] >= lo) & (uv[..., 0] <= intr.width - 1 - lo)
                      & (uv[..., 1] >= lo) & (uv[..., 1] <= intr.height - 1 - lo)
                      & (z > intr.depth_min) & (z < intr.depth_max))
            out[m] = inside.all(axis=1) & (rel[:, 2, 2] < 0.0)  # plate normal z_m towards the camera
        return out

    def scene(self):
        """The reference world (``OpticalScene``: one client with everything, the exoskeleton
        from its URDF); used for the calibration object and as the reference render."""
        if self._scene is None:
            from tracking.sim.optical_scene import OpticalScene

            self._scene = OpticalScene(self.subject, self.truth.fit, self.geometry)
        return self._scene

    def camera_scene(self, camera_id: str):
        """The world of one camera (``CameraScene``): the parts that enter its view in this
        sequence, nearest first, posed from ``part_poses``, each hidden in the frames where
        it is out of the view (same images as ``scene()``)."""
        if camera_id not in self._camera_scenes:
            from tracking.sim.optical_scene import CameraScene, part_shapes, part_visibility, visible_parts

            poses = self.part_poses()
            T_cam = self.truth.cameras[camera_id]
            seen = part_visibility(T_cam, poses, part_shapes(self.subject, self.geometry), self.intr, NEAR, FAR)
            parts = visible_parts(T_cam, poses, seen)
            self._camera_scenes[camera_id] = CameraScene(parts, poses, self.subject, self.geometry, visible=seen)
        return self._camera_scenes[camera_id]

    def part_poses(self) -> dict[str, np.ndarray]:
        """World poses (N, 4, 4) of every rendered part at the frames' times: body parts,
        exoskeleton bars (true joint values), markers as rendered (with ``marker_shift``)."""
        if self._part_poses is None:
            from tracking.sim.optical_scene import body_part_poses, exo_part_poses

            tr = self.truth
            self._part_poses = {**exo_part_poses(tr.fit, tr.q), **body_part_poses(tr.kin, self.subject),
                                **self.rendered_markers}
        return self._part_poses

    def render_true(self, camera_id: str, i: int, reference: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Noise-free RGB (H, W, 3) uint8 and metric depth (H, W) m of one camera at frame i,
        from its ``camera_scene`` or (``reference``) from the reference ``scene()``."""
        T = self.truth.cameras[camera_id][i]
        if reference:
            sc = self.scene()
            sc.set_pose(self.truth.kin, i, self.rendered_markers, self.truth.q[i])
            return self.cameras[camera_id].render_true(sc.client, T)
        sc = self.camera_scene(camera_id)
        sc.set_frame(i)
        return self.cameras[camera_id].render_true(sc.client, T)

    def render_frame(self, i: int) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """RGB and depth of both cameras at frame i."""
        return {c: self.render_camera(c, i) for c in CAMERAS}

    def render_camera(self, camera_id: str, i: int) -> tuple[np.ndarray, np.ndarray]:
        """RGB (H, W, 3) uint8 and depth (H, W) m of one camera at frame i, with its noise."""
        window = tuple(int(v) for v in self.windows(camera_id)[i]) if self.windowed else None
        sc = self.camera_scene(camera_id)
        if window is None or (window[2] > window[0] and window[3] > window[1]):
            sc.set_frame(i)  # (an empty window renders nothing: no posing)
        return self.cameras[camera_id].render(sc.client, self.truth.cameras[camera_id][i], window)

    def in_forked_process(self) -> "ExoRenderer":
        """This renderer for use in a forked child: the parent's PyBullet clients are not the
        child's, so it forgets them (the child builds its own scenes; the part poses, the
        truth and the cameras' noise state are kept)."""
        self._scene = None
        self._camera_scenes = {}
        return self

    def close(self) -> None:
        if self._scene is not None:
            self._scene.close()
            self._scene = None
        for sc in self._camera_scenes.values():
            sc.close()
        self._camera_scenes = {}
