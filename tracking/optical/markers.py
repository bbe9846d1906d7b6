"""Planar colour markers and their detection in RGB-D frames (section 3.3.1, Eq. 1-5).

A marker (Appendix A, 3(a)) is a square plate with four disks k0..k3 of four distinct
colours. Marker frame m: origin at the centre of the plate's face, z_m the face normal
(towards the camera), disk centres at (+d, -d), (-d, -d), (+d, +d), (-d, +d) for k0..k3,
so that Eq. 5's edge vectors (p0 - p1), (p2 - p3) point along +x_m and (p2 - p0),
(p3 - p1) along +y_m.

Two detectors share the segmentation and blob extraction:

- ``detect_marker_paper``: the paper's version: bounding-box centres in Z^2 (step 1c),
  the 3-D point of that one pixel of the depth image (Eq. 1-3), origin as the mean of the
  four points (Eq. 4), axes by edge-vector averaging (Eq. 5), normalised.
- ``detect_marker_improved``: sub-pixel blob centroids, a least-squares plane fitted to the
  depth of every plate pixel between the disks (outliers rejected), the disk centres as
  the intersections of their viewing rays with that plane, and a least-squares rigid fit
  (Kabsch) of the marker model to the four points.

Either returns a ``MarkerPose`` whose ``T`` is None unless all four disks were found once
each, unclipped, of plausible size, within the sensing range and in the marker's
geometry: a missing, merged, clipped, out-of-range or inconsistent disk gives a status,
never a wrong pose.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field

import cv2
import numpy as np

from tracking.optical.camera_model import CameraIntrinsics
from tracking.optical.se3 import make_T

# OpenCV's thread pool costs more CPU than it saves on 128x128 images and small ROIs (and
# the machines are shared): run OpenCV single-threaded (process-wide; only the optical
# modules use OpenCV).
cv2.setNumThreads(1)

# Status values of a detection.
OK = "ok"
MISSING_DISK = "missing_disk"
MERGED_DISK = "merged_disk"
CLIPPED_DISK = "clipped_disk"
OUT_OF_RANGE = "out_of_range"
BAD_GEOMETRY = "bad_geometry"
PARTIAL_DISK = "partial_disk"
OCCLUDED_PLATE = "occluded_plate"


@dataclass(frozen=True)
class MarkerGeometry:
    """plate_side: m, edge of the square plate. disk_radius: m. half_spacing d: m, disk
    centres at (+-d, +-d). colors: RGB 0..1 of k0..k3. hsv_ranges: per disk, a list of
    (h_lo, h_hi) OpenCV hue ranges (0..179) with the saturation and value floors."""

    plate_side: float = 0.036
    disk_radius: float = 0.0035
    half_spacing: float = 0.0115
    colors: tuple = ((0.85, 0.08, 0.08), (0.10, 0.75, 0.12), (0.10, 0.22, 0.90), (0.92, 0.85, 0.10))
    hue_ranges: tuple = (((0, 8), (170, 179)), ((45, 85),), ((100, 130),), ((20, 36),))
    sat_min: int = 120
    val_min: int = 50

    def model_points(self) -> np.ndarray:
        """Disk centres k0..k3 in the marker frame, (4, 3) m (Appendix A, 3(a)i)."""
        d = self.half_spacing
        return np.array([[d, -d, 0.0], [-d, -d, 0.0], [d, d, 0.0], [-d, d, 0.0]])


DEFAULT_MARKER = MarkerGeometry()


@dataclass
class Blobs:
    """Per disk k0..k3: found (bool), bbox centre (int u, v), sub-pixel centroid (u, v),
    area (px), bbox (x, y, w, h), status of the blob search (OK or a failure)."""

    found: np.ndarray
    bbox_centre: np.ndarray
    centroid: np.ndarray
    area: np.ndarray
    bbox: np.ndarray
    status: str = OK


@dataclass
class MarkerPose:
    """T: (4, 4) marker pose in the camera frame (T_m^r), or None. points: (4, 3) m, the
    disk centres in the camera frame used for the fit (None when not reached). status:
    OK or the reason for no pose. residual: m, RMS of the rigid fit (improved) or of the
    pairwise-distance check (paper)."""

    T: np.ndarray | None
    status: str
    points: np.ndarray | None = None
    residual: float = float("nan")
    blobs: Blobs | None = field(default=None, repr=False)


def _check_rgb(rgb: np.ndarray) -> None:
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"segment: expected an (H, W, 3) uint8 RGB image, got {rgb.shape} {rgb.dtype}")


def _saturated_rect(hsv: np.ndarray, geometry: MarkerGeometry) -> tuple[int, int, int, int]:
    """Bounding rectangle (x, y, w, h) of the pixels that pass the saturation and value
    floors, common to all disk colours: no pixel outside it can be in any colour mask."""
    return cv2.boundingRect(cv2.inRange(hsv, (0, geometry.sat_min, geometry.val_min), (255, 255, 255)))


def segment(rgb: np.ndarray, geometry: MarkerGeometry = DEFAULT_MARKER) -> list[np.ndarray]:
    """Colour segmentation (step 1a): one uint8 mask (H, W) per disk colour, from HSV
    thresholds (hue ranges, saturation and value floors). The hue thresholds are applied
    only inside ``_saturated_rect``, so the masks are those of the whole image."""
    _check_rgb(rgb)
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    x, y, w, h = _saturated_rect(hsv, geometry)
    roi = hsv[y:y + h, x:x + w]
    masks = []
    for ranges in geometry.hue_ranges:
        m = np.zeros(hsv.shape[:2], np.uint8)
        if w > 0 and h > 0:
            for lo, hi in ranges:
                m[y:y + h, x:x + w] |= cv2.inRange(roi, (lo, geometry.sat_min, geometry.val_min), (hi, 255, 255))
        masks.append(m)
    return masks


def extract_blobs(masks: list[np.ndarray], min_area: int = 3) -> Blobs:
    """Blob extraction (step 1b) and disk centres (step 1c): connected components of each
    colour mask; exactly one component of at least ``min_area`` px per colour is required
    (none: MISSING_DISK; several: MERGED_DISK, an ambiguous colour); a blob touching the
    image border is CLIPPED_DISK. One labelling pass over the union of the masks; each
    component takes the colour of most of its pixels."""
    colour = np.zeros(masks[0].shape, np.uint8)
    for j, m in enumerate(masks):  # masks are 0 / 255: (255 & (j + 1)) = j + 1
        colour = cv2.max(colour, cv2.bitwise_and(m, j + 1))
    x0, y0, w0, h0 = cv2.boundingRect(colour)  # every component lies in it
    return _blobs(colour[y0:y0 + h0, x0:x0 + w0], (x0, y0), colour.shape, len(masks), min_area)


def find_blobs(rgb: np.ndarray, geometry: MarkerGeometry = DEFAULT_MARKER, min_area: int = 3) -> Blobs:
    """``extract_blobs(segment(rgb, geometry))`` computed inside ``_saturated_rect`` only
    (the same blobs, in image coordinates)."""
    _check_rgb(rgb)
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    x, y, w, h = _saturated_rect(hsv, geometry)
    roi = hsv[y:y + h, x:x + w]
    colour = np.zeros((h, w), np.uint8)
    if w > 0 and h > 0:
        for j, ranges in enumerate(geometry.hue_ranges):
            for lo, hi in ranges:
                r = cv2.inRange(roi, (lo, geometry.sat_min, geometry.val_min), (hi, 255, 255))
                colour = cv2.max(colour, cv2.bitwise_and(r, j + 1))
    return _blobs(colour, (x, y), rgb.shape[:2], len(geometry.hue_ranges), min_area)


def _blobs(colour: np.ndarray, origin: tuple[int, int], shape: tuple[int, int], n: int, min_area: int) -> Blobs:
    """Blobs of the colour-index image ``colour`` (0 = none, j + 1 = disk j), a window at
    ``origin`` (x, y) px of an image of ``shape`` (H, W)."""
    found = np.zeros(n, bool)
    bbox_centre = np.zeros((n, 2), int)
    centroid = np.full((n, 2), np.nan)
    area = np.zeros(n)
    bbox = np.zeros((n, 4), int)
    H, W = shape
    x0, y0 = origin
    status = OK
    per_colour: list[list[int]] = [[] for _ in range(n)]
    if colour.size:
        count, labels, stats, cents = cv2.connectedComponentsWithStats(colour, connectivity=8)
        # the colour of most of each component's pixels (ties: the lower index)
        votes = np.bincount(labels.ravel() * (n + 1) + colour.ravel(), minlength=count * (n + 1))
        kinds = votes.reshape(count, n + 1)[:, 1:].argmax(1)
        for i in range(1, count):
            if stats[i, cv2.CC_STAT_AREA] >= min_area:
                per_colour[int(kinds[i])].append(i)
    for j, comps in enumerate(per_colour):
        if len(comps) == 0:
            status = status if status != OK else MISSING_DISK
            continue
        if len(comps) > 1:
            status = status if status != OK else MERGED_DISK
            continue
        i = comps[0]
        x, y, w, h, a = stats[i]
        x, y = x + x0, y + y0  # image coordinates
        if x == 0 or y == 0 or x + w >= W or y + h >= H:
            status = status if status != OK else CLIPPED_DISK
            continue
        found[j] = True
        bbox[j] = (x, y, w, h)
        bbox_centre[j] = (x + w // 2, y + h // 2)
        centroid[j] = cents[i] + (x0, y0)
        area[j] = a
    return Blobs(found, bbox_centre, centroid, area, bbox, status)


def check_blob_sizes(blobs: Blobs, z: np.ndarray, intr: CameraIntrinsics,
                     geometry: MarkerGeometry = DEFAULT_MARKER, lo: float = 0.3, hi: float = 2.0,
                     consistency: float = 0.8) -> str:
    """A disk seen at depth z (m) covers about pi (r f / z)^2 cos(tilt) px. More than ``hi``
    times that: MERGED_DISK; less than ``lo`` times (a disk mostly occluded, or seen too
    obliquely): MISSING_DISK. The four disks of one marker look alike: one smaller than
    ``consistency`` x their median area is partly occluded (its centre would be biased):
    PARTIAL_DISK. Returns OK or the failure."""
    expected = np.pi * (geometry.disk_radius * intr.f / np.asarray(z, float)) ** 2
    area = blobs.area
    if (area > hi * expected + 4.0).any():
        return MERGED_DISK
    if (area < lo * expected).any():
        return MISSING_DISK
    s = np.sort(area)
    n = len(s)
    median = s[n // 2] if n % 2 else 0.5 * (s[n // 2 - 1] + s[n // 2])
    if s[0] < consistency * median:
        return PARTIAL_DISK
    return OK


_PAIRS = np.triu_indices(4, 1)


@functools.lru_cache(maxsize=8)
def _model_distances(geometry: MarkerGeometry) -> np.ndarray:
    model = geometry.model_points()
    i, j = _PAIRS
    return np.sqrt(np.sum((model[i] - model[j]) ** 2, -1))


def check_geometry(points: np.ndarray, geometry: MarkerGeometry = DEFAULT_MARKER, tol: float = 0.003) -> tuple[str, float]:
    """The six pairwise distances of the four 3-D disk centres against the model's (m).
    Returns (OK or BAD_GEOMETRY, RMS distance error)."""
    i, j = _PAIRS
    err = np.sqrt(np.sum((points[i] - points[j]) ** 2, -1)) - _model_distances(geometry)
    rms = float(np.sqrt(np.mean(err ** 2)))
    return (OK if float(np.max(np.abs(err))) < tol else BAD_GEOMETRY), rms


def frame_from_points_paper(P: np.ndarray) -> np.ndarray:
    """Marker pose from four disk centres (4, 3) by Eq. 4-5: origin the mean, x and y the
    averaged edge vectors, z = x cross y; normalised to SO(3) (x kept, y re-orthogonalised)."""
    O = P.mean(axis=0)  # Eq. 4
    vx = 0.5 * ((P[0] - P[1]) + (P[2] - P[3]))  # Eq. 5
    vy = 0.5 * ((P[2] - P[0]) + (P[3] - P[1]))
    x = vx / np.linalg.norm(vx)
    z = np.cross(x, vy)
    z /= np.linalg.norm(z)
    y = np.cross(z, x)
    return make_T(np.stack([x, y, z], -1), O)


def kabsch(model: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares rigid fit: T (4, 4) minimising sum ||T model_j - points_j||^2, and the
    RMS residual (m). model, points: (n, 3)."""
    mc, pc = model.mean(0), points.mean(0)
    H = (model - mc).T @ (points - pc)
    U, _, Vt = np.linalg.svd(H.T)
    if np.linalg.det(U @ Vt) < 0:  # nearest rotation, det = +1
        U = U * np.array([1.0, 1.0, -1.0])
    R = U @ Vt
    t = pc - R @ mc
    res = points - (model @ R.T + t)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T, float(np.sqrt(np.sum(res * res) / len(points)))


def _valid_depth(z: np.ndarray, intr: CameraIntrinsics) -> np.ndarray:
    return (z >= intr.depth_min) & (z <= intr.depth_max) & np.isfinite(z)


def detect_marker_paper(rgb: np.ndarray, depth: np.ndarray, intr: CameraIntrinsics,
                        geometry: MarkerGeometry = DEFAULT_MARKER) -> MarkerPose:
    """The paper's detector (steps 1-3, Eq. 1-5); see the module docstring."""
    blobs = find_blobs(rgb, geometry)
    if blobs.status != OK:
        return MarkerPose(None, blobs.status, blobs=blobs)
    H, W = depth.shape
    A, B = rgb.shape[1], rgb.shape[0]
    # Eq. 1: colour-image pixel -> depth-image pixel (identity at equal resolutions)
    scale = np.array([(W - 1) / (A - 1), (H - 1) / (B - 1)])
    uv = np.rint(blobs.bbox_centre * scale).astype(int)
    # Eq. 2-3: the (X, Y, Z) of that pixel in the flattened point array D_i. (The paper
    # prints the index as 3u + Lv; the row-major index of pixel (u, v) is 3 (u + L v).)
    D = intr.back_project(depth).reshape(-1)
    a = 3 * (uv[:, 0] + W * uv[:, 1])
    P = np.stack([D[a], D[a + 1], D[a + 2]], -1).astype(float)
    if not np.all(_valid_depth(P[:, 2], intr)):
        return MarkerPose(None, OUT_OF_RANGE, blobs=blobs)
    size = check_blob_sizes(blobs, P[:, 2], intr, geometry)
    if size != OK:
        return MarkerPose(None, size, blobs=blobs)
    ok, rms = check_geometry(P, geometry)
    if ok != OK:
        return MarkerPose(None, ok, points=P, residual=rms, blobs=blobs)
    return MarkerPose(frame_from_points_paper(P), OK, points=P, residual=rms, blobs=blobs)


def _median(a: np.ndarray) -> float:
    """Median of a 1-D array (as ``np.median``, without its overhead)."""
    n = len(a)
    k = n // 2
    if n % 2:
        return float(np.partition(a, k)[k])
    p = np.partition(a, (k - 1, k))
    return float(0.5 * (p[k - 1] + p[k]))


def fit_plane(xy: np.ndarray, z: np.ndarray, reject: float = 3.5, refits: int = 1,
              far: float = 0.004) -> tuple[np.ndarray, np.ndarray, float]:
    """Least-squares plane through depth pixels: xy (n, 2) normalised image coordinates
    ((u - cx) / f, (v - cy) / f), z (n,) depth, m. A plane n.P = d through P = z (x, y, 1)
    satisfies 1 / z = (n_x x + n_y y + n_z) / d, linear in (x, y): solved by least squares,
    refitted ``refits`` times on the pixels within ``reject`` robust standard deviations
    (1.4826 x the median absolute depth residual, at least 0.2 mm), so that an occluding edge
    in front of the plate does not tilt it. Returns (unit normal, a point of the plane,
    fraction of the pixels within ``far`` m of it)."""
    A = np.empty((len(z), 3))
    A[:, :2] = xy
    A[:, 2] = 1.0
    b = 1.0 / z
    keep = None  # all pixels
    for k in range(refits + 1):
        Ak, bk = (A, b) if keep is None else (A[keep], b[keep])
        theta = np.linalg.solve(Ak.T @ Ak, Ak.T @ bk)
        r = (A @ theta - b) * z * z  # depth residual, m (first order)
        if k == refits:
            break
        ar = np.abs(r)
        sigma = max(1.4826 * _median(ar), 2e-4)
        new = ar < reject * sigma
        if new.sum() < 3 or (keep is None and new.all()) or (keep is not None and np.array_equal(new, keep)):
            break
        keep = new
    norm = np.linalg.norm(theta)
    n = theta / norm
    return n, n / norm, np.count_nonzero(np.abs(r) < far) / len(r)


def plate_pixels(centroids: np.ndarray, shape: tuple[int, int], grow: float = 1.45) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (rows v, cols u) inside the quadrilateral of the four disk
    centroids (order k0, k1, k3, k2 around the square) grown by ``grow`` about its centre."""
    quad = centroids[[0, 1, 3, 2]]
    c = quad.mean(0)
    quad = c + grow * (quad - c)
    lo = np.maximum(np.floor(quad.min(0)).astype(int), 0)
    hi = np.minimum(np.ceil(quad.max(0)).astype(int) + 1, np.array([shape[1], shape[0]]))
    mask = np.zeros((max(hi[1] - lo[1], 1), max(hi[0] - lo[0], 1)), np.uint8)
    cv2.fillConvexPoly(mask, np.rint((quad - lo) * 16).astype(np.int32), 1, lineType=cv2.LINE_8, shift=4)
    vv, uu = np.nonzero(mask)
    return vv + lo[1], uu + lo[0]


def detect_marker_improved(rgb: np.ndarray, depth: np.ndarray, intr: CameraIntrinsics,
                           geometry: MarkerGeometry = DEFAULT_MARKER) -> MarkerPose:
    """The improved detector: sub-pixel centroids, plane fit over the plate's depth,
    ray-plane intersection, Kabsch fit; see the module docstring."""
    blobs = find_blobs(rgb, geometry)
    if blobs.status != OK:
        return MarkerPose(None, blobs.status, blobs=blobs)
    vv, uu = plate_pixels(blobs.centroid, depth.shape)
    z = depth[vv, uu].astype(float)
    valid = _valid_depth(z, intr)
    if valid.sum() < 20:
        return MarkerPose(None, OUT_OF_RANGE, blobs=blobs)
    if valid.mean() < 0.8:  # much of the plate without depth: an edge in front of it
        return MarkerPose(None, OCCLUDED_PLATE, blobs=blobs)
    xy = np.column_stack([(uu[valid] - intr.cx) / intr.f, (vv[valid] - intr.cy) / intr.f])
    n, c, inliers = fit_plane(xy, z[valid])
    if inliers < 0.95:  # something other than the plate in front of it
        return MarkerPose(None, OCCLUDED_PLATE, blobs=blobs)
    d_rays = intr.rays(blobs.centroid)
    s = (c @ n) / (d_rays @ n)  # ray-plane intersection
    P = d_rays * s[:, None]
    if not np.all(_valid_depth(P[:, 2], intr)):
        return MarkerPose(None, OUT_OF_RANGE, blobs=blobs)
    size = check_blob_sizes(blobs, P[:, 2], intr, geometry)
    if size != OK:
        return MarkerPose(None, size, blobs=blobs)
    ok, _ = check_geometry(P, geometry)
    if ok != OK:
        return MarkerPose(None, ok, points=P, blobs=blobs)
    T, rms = kabsch(geometry.model_points(), P)
    return MarkerPose(T, OK, points=P, residual=rms, blobs=blobs)


DETECTORS = {"paper": detect_marker_paper, "improved": detect_marker_improved}
