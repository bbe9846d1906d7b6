"""The calibration fixture of the simulated exoskeleton: a calibration object (a marker of
the same design) held at a known pose in a camera's link frame, rendered by that camera
with the patient out of the device, for the camera-to-link calibration
(``tracking.optical.system_calibration.camera_to_link``).
"""
from __future__ import annotations

import numpy as np

from tracking.geometry.exoskeleton_links import CAMERA_LINKS
from tracking.geometry.se3 import make_T
from tracking.hal import CameraFrame
from tracking.sim.exo_source import SimulatedExoSource
from tracking.sim.optical_movements import RATE_HZ


def calibration_object_frames(source: SimulatedExoSource, camera_id: str, n: int = 20, distance: float = 0.15):
    """Frames of the calibration object held by a fixture at a known pose T_obj^l in the
    link frame of camera ``camera_id``, ``distance`` m in front of the camera's design
    pose, facing it, with the exoskeleton in its zero posture; rendered with the as-built
    camera mount and the camera's noise (its stream continues from where the source's
    renderer left it). Returns (list of n CameraFrame at k / 66.6 s, T_obj^l (4, 4))."""
    fit = source.truth.fit
    renderer = source.renderer
    link = CAMERA_LINKS[camera_id]
    T_obj_cam = make_T(np.diag([1.0, -1.0, -1.0]), np.array([0.0, 0.0, distance]))
    T_obj_link = fit.T_cam_link_nominal[camera_id] @ T_obj_cam
    q0 = fit.q_full(np.zeros((1, 5)), np.zeros(1), np.zeros(1))
    T_link = fit.link_poses(q0)[link][0]
    sc = renderer.scene()
    sc.set_exo(q0[0])
    sc.show_calibration_object(T_link @ T_obj_link)
    T_cam = T_link @ fit.T_cam_link_true[camera_id]
    frames = []
    for k in range(n):
        rgb, depth = renderer.cameras[camera_id].render(sc.client, T_cam)
        frames.append(CameraFrame(k / RATE_HZ, camera_id, rgb, depth))
    sc.show_calibration_object(None)
    return frames, T_obj_link
