"""The two RGB-D cameras of the simulated exoskeleton: the rendered scene of a session and
its images (PyBullet TinyRenderer, then the cameras' noise models).

``ExoRenderer`` holds, for one session, the truth it renders (the body's kinematics, the
exoskeleton's true joints and fit, the true camera poses), the markers as rendered (with a
``marker_shift``), the marker design, and one ``SimCamera`` per camera with its own noise
stream (seed ``seed * 10 + i``), so a camera's images do not depend on which process
renders them. Scenes are built lazily: one reference world with everything
(``scene``) and, per camera, a world of only the parts that enter its view
(``camera_scene``, the same images, faster).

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


class ExoRenderer:
    """The images of one simulated exoskeleton session.

    subject: the Subject in the device. truth: its ``OpticalTruth`` (kin, q, fit, cameras at
    the frames' times). rendered_markers: {"m0", "m1"} -> (N, 4, 4) the markers as
    rendered. geometry: the marker design. intrinsics, depth_noise, color_noise: the
    cameras' model; seed: the session seed of their noise streams.
    """

    def __init__(self, subject, truth, rendered_markers: dict[str, np.ndarray], geometry: MarkerGeometry,
                 intrinsics: CameraIntrinsics, depth_noise: DepthNoise, color_noise: ColorNoise, seed: int):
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
        sc = self.camera_scene(camera_id)
        sc.set_frame(i)
        return self.cameras[camera_id].render(sc.client, self.truth.cameras[camera_id][i])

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
