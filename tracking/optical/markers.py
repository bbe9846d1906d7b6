"""Planar colour markers and their detection in RGB-D frames (section 3.3.1, Eq. 1-5).

The marker plate (four disks k0..k3 of four colours) and its frame m are described in
``tracking.geometry.marker_geometry``.

Two detectors share the segmentation and blob extraction (``find_blobs``):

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
import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from tracking.geometry.camera import CameraIntrinsics
from tracking.geometry.marker_geometry import DEFAULT_MARKER, MarkerGeometry
from tracking.geometry.se3 import make_T
from tracking.optical.rigid_fit import kabsch

# Status values of a detection.
OK = "ok"
MISSING_DISK = "missing_disk"
MERGED_DISK = "merged_disk"
CLIPPED_DISK = "clipped_disk"
OUT_OF_RANGE = "out_of_range"
BAD_GEOMETRY = "bad_geometry"
PARTIAL_DISK = "partial_disk"
OCCLUDED_PLATE = "occluded_plate"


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
        raise ValueError(f"find_blobs: expected an (H, W, 3) uint8 RGB image, got {rgb.shape} {rgb.dtype}")


@functools.lru_cache(maxsize=8)
def _hue_lut(geometry: MarkerGeometry) -> np.ndarray:
    """(256,) uint8: OpenCV hue -> colour index j + 1 of the disk whose hue range holds it
    (the highest j where ranges overlap; 0: none)."""
    h = np.arange(256)
    lut = np.zeros(256, np.uint8)
    for j, ranges in enumerate(geometry.hue_ranges):
        for lo, hi in ranges:
            lut[(h >= lo) & (h <= hi)] = j + 1
    return lut


def find_blobs(rgb: np.ndarray, geometry: MarkerGeometry = DEFAULT_MARKER, min_area: int = 3) -> Blobs:
    """Colour segmentation (step 1a), blob extraction (step 1b) and disk centres (step 1c).

    Segmentation: HSV thresholds per disk colour (hue ranges, saturation and value floors).
    The colours share the floors, so the colour-index image (0 = none, j + 1 = disk j) is one
    hue lookup (``_hue_lut``) masked by the pixels that pass the floors, computed only inside
    their bounding rectangle. Blobs: connected components of the colour-index image; exactly
    one component of at least ``min_area`` px per colour is required (none: MISSING_DISK;
    several: MERGED_DISK, an ambiguous colour); a blob touching the image border is
    CLIPPED_DISK; each component takes the colour of most of its pixels. Image coordinates."""
    _check_rgb(rgb)
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    floors = cv2.inRange(hsv, (0, geometry.sat_min, geometry.val_min), (255, 255, 255))
    x, y, w, h = cv2.boundingRect(floors)
    if w > 0 and h > 0:
        colour = cv2.LUT(hsv[y:y + h, x:x + w, 0], _hue_lut(geometry))
        cv2.bitwise_and(colour, floors[y:y + h, x:x + w], dst=colour)  # floors: 0 / 255
    else:
        colour = np.zeros((0, 0), np.uint8)
    return _blobs(colour, (x, y), rgb.shape[:2], len(geometry.hue_ranges), min_area)


def _blobs(colour: np.ndarray, origin: tuple[int, int], shape: tuple[int, int], n: int, min_area: int) -> Blobs:
    """Blobs of the colour-index image ``colour`` (0 = none, j + 1 = disk j), a window at
    ``origin`` (x, y) px of an image of ``shape`` (H, W)."""
    found = [False] * n
    bbox_centre = [(0, 0)] * n
    centroid = [(math.nan, math.nan)] * n
    area = [0.0] * n
    bbox = [(0, 0, 0, 0)] * n
    H, W = shape
    x0, y0 = origin
    status = OK
    per_colour: list[list[int]] = [[] for _ in range(n)]
    if colour.size:
        count, labels, stats, cents = cv2.connectedComponentsWithStats(colour, connectivity=8)
        # the colour of most of each component's pixels (ties: the lower index)
        labels *= n + 1
        labels += colour
        votes = np.bincount(labels.ravel(), minlength=count * (n + 1))
        kinds = votes.reshape(count, n + 1)[:, 1:].argmax(1).tolist()
        for i, a in enumerate(stats[:, cv2.CC_STAT_AREA].tolist()):
            if i > 0 and a >= min_area:
                per_colour[kinds[i]].append(i)
    for j, comps in enumerate(per_colour):
        if len(comps) == 0:
            status = status if status != OK else MISSING_DISK
            continue
        if len(comps) > 1:
            status = status if status != OK else MERGED_DISK
            continue
        i = comps[0]
        x, y, w, h, a = stats[i].tolist()
        x, y = x + x0, y + y0  # image coordinates
        if x == 0 or y == 0 or x + w >= W or y + h >= H:
            status = status if status != OK else CLIPPED_DISK
            continue
        found[j] = True
        bbox[j] = (x, y, w, h)
        bbox_centre[j] = (x + w // 2, y + h // 2)
        cu, cv = cents[i].tolist()
        centroid[j] = (cu + x0, cv + y0)
        area[j] = float(a)
    return Blobs(np.array(found), np.array(bbox_centre), np.array(centroid), np.array(area), np.array(bbox), status)


def check_blob_sizes(blobs: Blobs, z: np.ndarray, intr: CameraIntrinsics,
                     geometry: MarkerGeometry = DEFAULT_MARKER, lo: float = 0.3, hi: float = 2.0,
                     consistency: float = 0.8) -> str:
    """A disk seen at depth z (m) covers about pi (r f / z)^2 cos(tilt) px. More than ``hi``
    times that: MERGED_DISK; less than ``lo`` times (a disk mostly occluded, or seen too
    obliquely): MISSING_DISK. The four disks of one marker look alike: one smaller than
    ``consistency`` x their median area is partly occluded (its centre would be biased):
    PARTIAL_DISK. Returns OK or the failure. (Scalar arithmetic: four values.)"""
    rf = geometry.disk_radius * intr.f
    area = np.asarray(blobs.area, float).tolist()
    z = z if isinstance(z, list) else np.broadcast_to(np.asarray(z, float), (len(area),)).tolist()
    expected = [math.pi * (rf / zk) * (rf / zk) for zk in z]
    if any(a > hi * e + 4.0 for a, e in zip(area, expected)):
        return MERGED_DISK
    if any(a < lo * e for a, e in zip(area, expected)):
        return MISSING_DISK
    s = sorted(area)
    n = len(s)
    median = s[n // 2] if n % 2 else 0.5 * (s[n // 2 - 1] + s[n // 2])
    if s[0] < consistency * median:
        return PARTIAL_DISK
    return OK


_PAIRS = np.triu_indices(4, 1)
_PAIRS_LISTS = (_PAIRS[0].tolist(), _PAIRS[1].tolist())


@functools.lru_cache(maxsize=8)
def _model_distances(geometry: MarkerGeometry) -> np.ndarray:
    model = geometry.model_points()
    i, j = _PAIRS
    return np.sqrt(np.sum((model[i] - model[j]) ** 2, -1))


def check_geometry(points: np.ndarray, geometry: MarkerGeometry = DEFAULT_MARKER, tol: float = 0.003) -> tuple[str, float]:
    """The six pairwise distances of the four 3-D disk centres against the model's (m).
    Returns (OK or BAD_GEOMETRY, RMS distance error). (Scalar arithmetic on the four points:
    numpy's per-call overhead dominates at this size.)"""
    P = points if isinstance(points, list) else np.asarray(points, float).tolist()
    err = []
    for i, j, d in zip(*_PAIRS_LISTS, _model_distances(geometry).tolist()):
        dx, dy, dz = P[i][0] - P[j][0], P[i][1] - P[j][1], P[i][2] - P[j][2]
        err.append(math.sqrt(dx * dx + dy * dy + dz * dz) - d)  # x * x: Python's x ** 2 rounds differently
    rms = math.sqrt(sum(e * e for e in err) / len(err))
    return (OK if max(abs(e) for e in err) < tol else BAD_GEOMETRY), rms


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
    p = np.partition(a, k)
    if n % 2:
        return float(p[k])
    return float(0.5 * (p[:k].max() + p[k]))  # p[:k] holds the k smallest: its maximum is the k-th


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
    return _fit_plane(A, z, reject, refits, far)


def _fit_plane(A: np.ndarray, z: np.ndarray, reject: float, refits: int, far: float) -> tuple[np.ndarray, np.ndarray, float]:
    """``fit_plane`` on the design matrix A (n, 3) whose columns 0, 1 hold x, y (column 2 is
    set to 1 here)."""
    A[:, 2] = 1.0
    b = 1.0 / z
    keep = None  # all pixels
    for k in range(refits + 1):
        Ak, bk = (A, b) if keep is None else (A.compress(keep, axis=0), b.compress(keep))
        theta = np.linalg.solve(Ak.T @ Ak, Ak.T @ bk)  # the normal equations
        r = A @ theta
        r -= b
        r *= z
        r *= z  # depth residual, m (first order)
        if k == refits:
            break
        ar = np.abs(r)
        sigma = max(1.4826 * _median(ar), 2e-4)
        new = ar < reject * sigma
        n_new = np.count_nonzero(new)
        if n_new < 3 or (keep is None and n_new == len(new)) or (keep is not None and np.array_equal(new, keep)):
            break
        keep = new
    norm = math.sqrt(float(theta @ theta))
    n = theta / norm
    return n, n / norm, np.count_nonzero(np.abs(r) < far) / len(r)


@functools.lru_cache(maxsize=8)
def _normalised_grid(intr: CameraIntrinsics, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """(u - cx) / f and (v - cy) / f of every pixel of an image of ``shape`` (H, W), (H, W)
    each (read-only)."""
    H, W = shape
    gx = np.broadcast_to((np.arange(W) - intr.cx) / intr.f, (H, W)).copy()
    gy = np.broadcast_to(((np.arange(H) - intr.cy) / intr.f)[:, None], (H, W)).copy()
    gx.flags.writeable = gy.flags.writeable = False
    return gx, gy


def plate_mask(centroids: np.ndarray, shape: tuple[int, int], grow: float = 1.45) -> tuple[int, int, np.ndarray]:
    """The pixels inside the quadrilateral of the four disk centroids (order k0, k1, k3, k2
    around the square) grown by ``grow`` about its centre, as a window of an image of
    ``shape`` (H, W): (u0, v0, mask), mask (h, w) uint8 0 / 1 with pixel (u0, v0) at [0, 0]."""
    c = np.asarray(centroids, float).tolist()  # scalar arithmetic: 4 points
    quad = [c[0], c[1], c[3], c[2]]
    cu = (quad[0][0] + quad[1][0] + quad[2][0] + quad[3][0]) / 4
    cv = (quad[0][1] + quad[1][1] + quad[2][1] + quad[3][1]) / 4
    quad = [(cu + grow * (u - cu), cv + grow * (v - cv)) for u, v in quad]
    us, vs = [q[0] for q in quad], [q[1] for q in quad]
    u0, v0 = max(math.floor(min(us)), 0), max(math.floor(min(vs)), 0)
    u1, v1 = min(math.ceil(max(us)) + 1, shape[1]), min(math.ceil(max(vs)) + 1, shape[0])
    mask = np.zeros((max(v1 - v0, 1), max(u1 - u0, 1)), np.uint8)
    pts = np.array([(round((u - u0) * 16), round((v - v0) * 16)) for u, v in quad], np.int32)  # half to even, as np.rint
    cv2.fillConvexPoly(mask, pts, 1, lineType=cv2.LINE_8, shift=4)
    return u0, v0, mask


def detect_marker_improved(rgb: np.ndarray, depth: np.ndarray, intr: CameraIntrinsics,
                           geometry: MarkerGeometry = DEFAULT_MARKER) -> MarkerPose:
    """The improved detector: sub-pixel centroids, plane fit over the plate's depth,
    ray-plane intersection, Kabsch fit; see the module docstring."""
    blobs = find_blobs(rgb, geometry)
    if blobs.status != OK:
        return MarkerPose(None, blobs.status, blobs=blobs)
    u0, v0, mask = plate_mask(blobs.centroid, depth.shape)
    zw = depth[v0:v0 + mask.shape[0], u0:u0 + mask.shape[1]].astype(float)  # the window, m
    inside = mask[:zw.shape[0], :zw.shape[1]].view(bool)
    valid = _valid_depth(zw, intr)
    valid &= inside
    n_valid = np.count_nonzero(valid)
    if n_valid < 20:
        return MarkerPose(None, OUT_OF_RANGE, blobs=blobs)
    if n_valid / np.count_nonzero(inside) < 0.8:  # much of the plate without depth: an edge in front of it
        return MarkerPose(None, OCCLUDED_PLATE, blobs=blobs)
    gx, gy = _normalised_grid(intr, depth.shape)
    window = (slice(v0, v0 + valid.shape[0]), slice(u0, u0 + valid.shape[1]))
    A = np.empty((n_valid, 3))  # x, y of the valid plate pixels (row-major order)
    A[:, 0] = gx[window][valid]
    A[:, 1] = gy[window][valid]
    n, c, inliers = _fit_plane(A, zw[valid], 3.5, 1, 0.004)  # fit_plane's defaults
    if inliers < 0.95:  # something other than the plate in front of it
        return MarkerPose(None, OCCLUDED_PLATE, blobs=blobs)
    # the disk centres: viewing rays (z = 1) through the centroids met with the plane
    f, cx, cy = intr.f, intr.cx, intr.cy
    (n0, n1, n2), (c0, c1, c2) = n.tolist(), c.tolist()
    cn = c0 * n0 + c1 * n1 + c2 * n2
    pts = []
    for u, v in blobs.centroid.tolist():
        x, y = (u - cx) / f, (v - cy) / f
        s = cn / (x * n0 + y * n1 + n2)
        pts.append([x * s, y * s, s])
    zP = [p[2] for p in pts]
    if not all(intr.depth_min <= zk <= intr.depth_max for zk in zP):  # (NaN fails too)
        return MarkerPose(None, OUT_OF_RANGE, blobs=blobs)
    size = check_blob_sizes(blobs, zP, intr, geometry)
    if size != OK:
        return MarkerPose(None, size, blobs=blobs)
    ok, _ = check_geometry(pts, geometry)
    P = np.array(pts)
    if ok != OK:
        return MarkerPose(None, ok, points=P, blobs=blobs)
    T, rms = kabsch(geometry.model_points(), P)
    return MarkerPose(T, OK, points=P, residual=rms, blobs=blobs)


DETECTORS = {"paper": detect_marker_paper, "improved": detect_marker_improved}
