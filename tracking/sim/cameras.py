"""Simulated RGB-D cameras (Table 1 of Cortes et al.): PyBullet TinyRenderer images with
metric depth and the faults of low-cost RGB-D sensors.

Rendering: ``p.getCameraImage`` with ``renderer=p.ER_TINY_RENDERER`` (CPU, works in
``p.DIRECT``); the OpenGL depth buffer b in [0, 1] is linearised to metric depth along the
optical axis, z = f n / (f - (f - n) b), with near n and far f of the projection matrix
(``linearise_depth``).

Depth-noise model (``DepthNoise``; defaults after the short-range structured-light and
time-of-flight sensors the paper names, SR300 / DS525 / pico):
  - per-pixel noise of standard deviation sigma(z) = sigma_ref (z / z_ref)^2, with
    sigma_ref = 1 mm at z_ref = 0.2 m (grows with the square of the distance); split
    into an independent part (75 % of the variance) and a spatially correlated part
    (Gaussian-smoothed white noise, 1.5 px: 25 %, the footprint of the sensors' matching
    windows), so that averaging over a blob does not beat it down as 1/sqrt(n);
  - a per-frame offset common to the image of 0.3 sigma(z) (temperature / exposure drift);
  - quantisation to 1 mm (the depth unit of 16-bit millimetre depth maps);
  - no reading (0) outside the sensing range 0.05-0.3 m and at depth discontinuities of
    more than 1 cm to a neighbour (flying-pixel filter of real sensors).
Colour model (``ColorNoise``): optical blur (Gaussian, sigma 0.7 px), a per-frame gain
of 1 +- 8 % and white-balance jitter of +- 3 % per channel, additive pixel noise of 3
grey levels, rounding to 8 bit. Light: a directional light fixed in the world with
ambient, diffuse and specular terms (shadows off for speed). For speed, the unit noise
images come from banks of 24 precomputed images per camera (a random member, randomly
flipped, per frame).
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from tracking.geometry.camera import CameraIntrinsics

NEAR, FAR = 0.02, 1.5  # m, OpenGL clip planes (the sensing range is applied after)


@dataclass(frozen=True)
class DepthNoise:
    sigma_ref: float = 0.001
    z_ref: float = 0.2
    correlated_fraction: float = 0.25
    correlation_px: float = 1.5
    frame_offset: float = 0.3
    quantum: float = 0.001
    edge_jump: float = 0.01

    def sigma(self, z: np.ndarray) -> np.ndarray:
        """Per-pixel standard deviation (m) at depth z (m)."""
        return self.sigma_ref * (np.asarray(z) / self.z_ref) ** 2


@dataclass(frozen=True)
class ColorNoise:
    blur_px: float = 0.7
    gain_sd: float = 0.08
    white_balance_sd: float = 0.03
    pixel_sd: float = 3.0


PERFECT_DEPTH = DepthNoise(sigma_ref=0.0, frame_offset=0.0, quantum=0.0, edge_jump=np.inf)
PERFECT_COLOR = ColorNoise(blur_px=0.0, gain_sd=0.0, white_balance_sd=0.0, pixel_sd=0.0)


def view_matrix(T_cam: np.ndarray) -> list[float]:
    """OpenGL view matrix (column-major, 16) of a camera at pose T_cam (4, 4) in the world,
    camera frame C: x right, y down, z along the optical axis."""
    import pybullet as p

    eye = T_cam[:3, 3]
    return p.computeViewMatrix(list(eye), list(eye + T_cam[:3, 2]), list(-T_cam[:3, 1]))


def projection_matrix(intr: CameraIntrinsics) -> list[float]:
    import pybullet as p

    return p.computeProjectionMatrixFOV(intr.fov_deg, intr.width / intr.height, NEAR, FAR)


def window_projection(proj: list[float], size: tuple[int, int], window: tuple[int, int, int, int]) -> list[float]:
    """The projection matrix (column-major, 16) that renders only the pixels
    [u0, u1) x [v0, v1) (``window``) of an image of ``size`` (W, H) px projected by ``proj``:
    the same pixel grid, so the window's pixels are those of the whole image (to the
    renderer's float rounding: a depth-buffer ulp, rarely one colour level on an edge).
    In clip coordinates x' = (W / w) x + ((W - w - 2 u0) / w) w_c, and likewise for y,
    whose rows count from the top (NDC y = +1)."""
    W, H = size
    u0, v0, u1, v1 = window
    w, h = u1 - u0, v1 - v0
    M = np.eye(4)
    M[0, 0], M[0, 3] = W / w, (W - w - 2.0 * u0) / w
    M[1, 1], M[1, 3] = H / h, (h - H + 2.0 * v0) / h
    P = np.asarray(proj, float).reshape(4, 4).T  # column-major -> row-major
    return list((M @ P).T.reshape(-1))


def linearise_depth(buffer: np.ndarray, near: float = NEAR, far: float = FAR) -> np.ndarray:
    """Metric depth (m, along the optical axis) from the OpenGL depth buffer in [0, 1]
    (a new float64 array; the arithmetic of ``far * near / (far - (far - near) * b)``,
    in place)."""
    z = np.array(buffer, np.float64)
    z *= far - near
    np.subtract(far, z, out=z)
    np.divide(far * near, z, out=z)
    return z


def unit_depth_noise(shape: tuple[int, int], model: DepthNoise, rng: np.random.Generator) -> np.ndarray:
    """One unit-variance noise image (H, W): white and spatially correlated parts mixed."""
    white = rng.standard_normal(shape)
    corr = cv2.GaussianBlur(rng.standard_normal(shape), (0, 0), model.correlation_px)
    corr /= max(np.std(corr), 1e-9)
    white *= np.sqrt(1 - model.correlated_fraction)  # sqrt(1 - c) white + sqrt(c) corr, in place
    corr *= np.sqrt(model.correlated_fraction)
    white += corr
    return white


def depth_jumps(z: np.ndarray, jump: float) -> np.ndarray:
    """Pixels (H, W) bool whose depth differs by more than ``jump`` m from one of their four
    neighbours (the flying-pixel filter)."""
    z = np.ascontiguousarray(z, np.float64)
    out = np.zeros(z.shape, bool)
    if z.shape[0] > 1:
        dv = cv2.absdiff(z[1:], z[:-1]) > jump  # |z[v + 1, u] - z[v, u]|
        out[1:] |= dv
        out[:-1] |= dv
    if z.shape[1] > 1:
        du = cv2.absdiff(z[:, 1:], z[:, :-1]) > jump
        out[:, 1:] |= du
        out[:, :-1] |= du
    return out


def add_depth_noise(z: np.ndarray, intr: CameraIntrinsics, model: DepthNoise, rng: np.random.Generator,
                    unit_noise: np.ndarray | None = None) -> np.ndarray:
    """Noisy depth image (float32, m, 0 = no reading) from true metric depth z (H, W).
    ``unit_noise``: a precomputed ``unit_depth_noise`` image (else drawn here). (The
    arithmetic of ``model.sigma`` and of the formulas below, in place: fewer temporaries.)"""
    z = np.ascontiguousarray(z, np.float64)
    if model.sigma_ref > 0:
        noise = unit_depth_noise(z.shape, model, rng) if unit_noise is None else unit_noise
        sig = np.divide(z, model.z_ref)  # sigma(z) = sigma_ref (z / z_ref)^2
        np.square(sig, out=sig)
        sig *= model.sigma_ref
        zn = sig * noise  # the per-pixel part, then the per-frame offset
        sig *= model.frame_offset * rng.standard_normal()
        zn += sig
        zn += z
    else:
        zn = z.copy()
    if model.quantum > 0:
        zn /= model.quantum
        np.round(zn, out=zn)
        zn *= model.quantum
    bad = (z < intr.depth_min) | (z > intr.depth_max) | (zn < intr.depth_min) | (zn > intr.depth_max)
    if np.isfinite(model.edge_jump):
        bad |= depth_jumps(z, model.edge_jump)
    out = zn.astype(np.float32)
    np.logical_not(bad, out=bad)
    return cv2.copyTo(out, bad.view(np.uint8), np.zeros_like(out))  # 0 where bad (= zn[bad] = 0)


def add_color_noise(rgb: np.ndarray, model: ColorNoise, rng: np.random.Generator,
                    unit_noise: np.ndarray | None = None) -> np.ndarray:
    """Noisy uint8 RGB image (H, W, 3) from the rendered one. ``unit_noise``: a
    precomputed standard-normal float32 image (H, W, 3) (else drawn here)."""
    if model == PERFECT_COLOR:
        return np.ascontiguousarray(rgb)
    img = np.ascontiguousarray(rgb).astype(np.float32)  # every step below in place
    if model.blur_px > 0:
        cv2.GaussianBlur(img, (0, 0), model.blur_px, dst=img)
    gain = (1.0 + model.gain_sd * rng.standard_normal()) * (1.0 + model.white_balance_sd * rng.standard_normal(3))
    cv2.multiply(img, tuple(float(g) for g in gain.astype(np.float32)) + (0.0,), dst=img)  # per channel
    if model.pixel_sd > 0:
        noise = rng.standard_normal(img.shape).astype(np.float32) if unit_noise is None else unit_noise
        cv2.scaleAdd(np.ascontiguousarray(noise, np.float32), model.pixel_sd, img, dst=img)
    np.clip(img, -0.5, 254.5, out=img)  # = clip(img + 0.5, 0, 255) - 0.5
    img += 0.5
    return img.astype(np.uint8)  # truncation of img + 0.5: rounding


@dataclass
class SimCamera:
    """One simulated RGB-D camera: intrinsics, noise models, its own random stream."""

    intr: CameraIntrinsics
    depth_noise: DepthNoise = DepthNoise()
    color_noise: ColorNoise = ColorNoise()
    seed: int = 0
    light_direction: tuple[float, float, float] = (0.4, -0.3, 1.0)

    bank_size: int = 24

    def __post_init__(self) -> None:
        # OpenCV's thread pool costs more CPU than it saves on 128x128 images (and the machines
        # are shared): the noise models run OpenCV single-threaded (process-wide).
        cv2.setNumThreads(1)
        self.rng = np.random.default_rng(self.seed)
        self._proj = projection_matrix(self.intr)
        self._depth_bank = self._color_bank = None

    def _noise(self):
        """Unit noise images drawn from banks precomputed once (speed): a random member,
        randomly flipped, per frame, for depth and for colour independently."""
        shape = (self.intr.height, self.intr.width)
        if self._depth_bank is None:
            self._depth_bank = np.empty((self.bank_size,) + shape, np.float32)
            for k in range(self.bank_size):  # each member rounded to float32 as it is drawn
                self._depth_bank[k] = unit_depth_noise(shape, self.depth_noise, self.rng)
            self._color_bank = self.rng.standard_normal((self.bank_size,) + shape + (3,), dtype=np.float32)
        i, j, f = self.rng.integers(self.bank_size), self.rng.integers(self.bank_size), self.rng.integers(4)
        d, c = self._depth_bank[i], self._color_bank[j]
        if f:  # bit 0: rows reversed, bit 1: columns reversed (cv2.flip codes 0, 1, -1)
            code = {1: 0, 2: 1, 3: -1}[int(f)]
            d, c = cv2.flip(d, code), cv2.flip(c, code)
        return d, c

    def render_true(self, client: int, T_cam: np.ndarray,
                    window: tuple[int, int, int, int] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Noise-free render at camera pose T_cam (4, 4) in the world: RGB (H, W, 3) uint8
        and metric depth (H, W) float64 (m; the far plane where nothing is seen).
        ``window`` (u0, v0, u1, v1) px: render only those pixels (``window_projection``;
        TinyRenderer's cost is per pixel), the rest of the image shows nothing (white, far
        plane), as where the scene is empty; an empty window renders nothing."""
        import pybullet as p

        W, H = self.intr.width, self.intr.height
        if window is None:
            u0, v0, u1, v1, proj = 0, 0, W, H, self._proj
        else:
            u0, v0, u1, v1 = window
            rgb, buf = np.full((H, W, 3), 255, np.uint8), np.ones((H, W))
            if u1 <= u0 or v1 <= v0:
                return rgb, linearise_depth(buf)
            proj = window_projection(self._proj, (W, H), window)
        w, h = u1 - u0, v1 - v0
        _, _, rgba, wbuf, _ = p.getCameraImage(
            w, h, view_matrix(T_cam), proj, renderer=p.ER_TINY_RENDERER, shadow=0,
            lightDirection=list(self.light_direction), lightColor=[1.0, 1.0, 1.0], lightAmbientCoeff=0.45,
            lightDiffuseCoeff=0.55, lightSpecularCoeff=0.15, flags=p.ER_NO_SEGMENTATION_MASK,
            physicsClientId=client)
        wrgb = cv2.cvtColor(np.asarray(rgba, np.uint8).reshape(h, w, 4), cv2.COLOR_RGBA2RGB)
        if window is None:
            return wrgb, linearise_depth(np.reshape(wbuf, (H, W)))  # (a new float64 array)
        rgb[v0:v1, u0:u1] = wrgb
        buf[v0:v1, u0:u1] = np.reshape(wbuf, (h, w))
        return rgb, linearise_depth(buf)

    def render(self, client: int, T_cam: np.ndarray,
               window: tuple[int, int, int, int] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Render with the sensor's faults: RGB uint8 (H, W, 3), depth float32 (H, W) m.
        ``window`` as ``render_true``: the faults are applied inside the window only (the
        same random stream: the same draws, the unit noise images cropped; an empty window
        draws them on one pixel), the rest reads nothing (white, depth 0) as an empty
        scene would; only the window's border pixels (blur, flying-pixel filter) differ
        from noise applied to the whole image."""
        rgb, z = self.render_true(client, T_cam, window)
        d, c = self._noise()
        if window is None:
            return (add_color_noise(rgb, self.color_noise, self.rng, c),
                    add_depth_noise(z, self.intr, self.depth_noise, self.rng, d))
        u0, v0, u1, v1 = window
        empty = u1 <= u0 or v1 <= v0
        if empty:
            u0, v0, u1, v1 = 0, 0, 1, 1
        crop = (slice(v0, v1), slice(u0, u1))
        rgb_w = add_color_noise(rgb[crop], self.color_noise, self.rng, c[crop])
        z_w = add_depth_noise(z[crop], self.intr, self.depth_noise, self.rng, d[crop])
        out_rgb, out_z = np.full_like(rgb, 255), np.zeros(z.shape, np.float32)
        if not empty:
            out_rgb[crop], out_z[crop] = rgb_w, z_w
        return out_rgb, out_z
