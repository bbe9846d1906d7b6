"""RGB-only marker pose (the paper's future work (c)): ``cv2.solvePnP`` on the four
sub-pixel disk centres, no depth image.

Uses ``cv2.SOLVEPNP_IPPE_SQUARE`` (the planar-square solver), whose model points must be
ordered (-s/2, s/2), (s/2, s/2), (s/2, -s/2), (-s/2, -s/2): disks k3, k2, k0, k1 of our
marker. The same validity gates as the RGB-D detectors apply (blob count and size,
range); in addition the reprojection error must stay below ``max_reproj_px``.
"""
from __future__ import annotations

import cv2
import numpy as np

from tracking.geometry.camera import CameraIntrinsics
from tracking.geometry.marker_geometry import DEFAULT_MARKER, MarkerGeometry
from tracking.geometry.se3 import make_T
from tracking.optical.markers import BAD_GEOMETRY, OK, OUT_OF_RANGE, MarkerPose, check_blob_sizes, find_blobs

IPPE_ORDER = [3, 2, 0, 1]


def detect_marker_pnp(rgb: np.ndarray, depth: np.ndarray | None, intr: CameraIntrinsics,
                      geometry: MarkerGeometry = DEFAULT_MARKER, max_reproj_px: float = 1.5) -> MarkerPose:
    """Marker pose T_m^r from the colour image alone (``depth`` is ignored)."""
    blobs = find_blobs(rgb, geometry)
    if blobs.status != OK:
        return MarkerPose(None, blobs.status, blobs=blobs)
    obj = geometry.model_points()[IPPE_ORDER].astype(np.float64)
    img = blobs.centroid[IPPE_ORDER].astype(np.float64)
    ok, rvec, tvec = cv2.solvePnP(obj, img, intr.K, None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
    if not ok:
        return MarkerPose(None, BAD_GEOMETRY, blobs=blobs)
    R, _ = cv2.Rodrigues(rvec)
    t = tvec.reshape(3)
    P = obj @ R.T + t
    if not np.all((P[:, 2] >= intr.depth_min) & (P[:, 2] <= intr.depth_max)):
        return MarkerPose(None, OUT_OF_RANGE, blobs=blobs)
    size = check_blob_sizes(blobs, P[:, 2], intr, geometry)
    if size != OK:
        return MarkerPose(None, size, blobs=blobs)
    reproj = intr.project(P) - img
    rms = float(np.sqrt(np.mean(np.sum(reproj ** 2, -1))))
    if rms > max_reproj_px:
        return MarkerPose(None, BAD_GEOMETRY, blobs=blobs)
    T = make_T(R, t)
    # rows back to k0..k3 order for the caller
    points = np.empty_like(P)
    points[IPPE_ORDER] = P
    return MarkerPose(T, OK, points=points, residual=rms, blobs=blobs)
