"""Rendering only the window around the markers (``ExoSimConfig.windowed_render``): the
window's pixels are those of the whole image, the window holds every marker, and the
tracker's estimates are those of whole images."""
import dataclasses

import numpy as np
import pytest

from tracking.geometry.camera import CameraIntrinsics
from tracking.geometry.se3 import make_T
from tracking.sim.cameras import FAR, NEAR
from tracking.sim.exo_renderer import WINDOW_MARGIN_PX, marker_windows
from tracking.sim.marker_mounts import marker_box

INTR = CameraIntrinsics()


@pytest.fixture(scope="module")
def comb():
    from tracking.sim.exo_source import ExoSimConfig, SimulatedExoSource

    src = SimulatedExoSource("COMB", samples=700, seed=1, config=ExoSimConfig(parallel_render=False))
    yield src
    src.close()


def _facing(distance: float, lateral: float = 0.0) -> np.ndarray:
    """A marker at ``distance`` m along the optical axis of a camera at the origin (camera
    frame = world), ``lateral`` m to the right, its face towards the camera."""
    R = np.diag([1.0, -1.0, -1.0])  # z_m towards the camera
    return make_T(R, np.array([lateral, 0.0, distance]))[None]


def test_window_of_a_marker_ahead_is_its_projected_plate_with_the_margin():
    """Analytic: a plate of side s at depth z (its face), thickness t behind it: the
    nearest corners at z - 0.001 bound the window: half-width f (s / 2) / (z - 0.001)."""
    cam = np.eye(4)[None]
    z = 0.16
    w = marker_windows(cam, [_facing(z)], marker_box(), INTR, NEAR)[0]
    half = INTR.f * 0.018 / (z - 0.001)
    expect_u = (np.floor(INTR.cx - half) - WINDOW_MARGIN_PX, np.ceil(INTR.cx + half) + WINDOW_MARGIN_PX + 1)
    expect_v = (np.floor(INTR.cy - half) - WINDOW_MARGIN_PX, np.ceil(INTR.cy + half) + WINDOW_MARGIN_PX + 1)
    assert (w[0], w[2]) == expect_u and (w[1], w[3]) == expect_v


def test_windows_empty_clipped_whole_and_unions():
    cam = np.eye(4)[None]
    behind = _facing(-0.2)
    aside = _facing(0.16, lateral=0.5)  # far outside the 45 deg view
    across_near = _facing(NEAR)  # the plate straddles the near plane
    edge = _facing(0.16, lateral=0.08)  # partly out of the image on the right
    assert tuple(marker_windows(cam, [behind], marker_box(), INTR, NEAR)[0]) == (0, 0, 0, 0)
    assert tuple(marker_windows(cam, [aside, behind], marker_box(), INTR, NEAR)[0])[2] <= INTR.width  # clipped
    u0, v0, u1, v1 = marker_windows(cam, [aside], marker_box(), INTR, NEAR)[0]
    assert u1 <= u0  # empty once clipped
    assert tuple(marker_windows(cam, [across_near], marker_box(), INTR, NEAR)[0]) == (0, 0, INTR.width, INTR.height)
    e = marker_windows(cam, [edge], marker_box(), INTR, NEAR)[0]
    assert e[2] == INTR.width and e[0] > INTR.cx
    c = marker_windows(cam, [_facing(0.16)], marker_box(), INTR, NEAR)[0]
    both = marker_windows(cam, [_facing(0.16), edge, aside], marker_box(), INTR, NEAR)[0]
    assert tuple(both) == (min(c[0], e[0]), min(c[1], e[1]), max(c[2], e[2]), max(c[3], e[3]))


@pytest.mark.parametrize("camera", ["r0", "r1"])
def test_window_pixels_are_the_whole_image_pixels(comb, camera):
    r = comb.renderer
    sc = r.camera_scene(camera)
    cam = r.cameras[camera]
    for i in (0, 650, 90, 400, 233):
        window = tuple(int(v) for v in r.windows(camera)[i])
        u0, v0, u1, v1 = window
        assert u1 - u0 >= 40 and v1 - v0 >= 40  # the marker is in view in these frames
        sc.set_frame(i)
        rgb, z = cam.render_true(sc.client, comb.truth.cameras[camera][i])
        rgb_w, z_w = cam.render_true(sc.client, comb.truth.cameras[camera][i], window)
        inside = np.zeros(z.shape, bool)
        inside[v0:v1, u0:u1] = True
        differ = np.any(rgb != rgb_w, axis=-1) & inside
        assert differ.sum() <= 3  # float rounding of the sub-window projection, on a silhouette
        assert np.abs(z - z_w)[inside].max() < 1e-5
        assert np.all(rgb_w[~inside] == 255) and np.all(z_w[~inside] == pytest.approx(FAR))
        assert (z[inside] < 0.99 * FAR).mean() > 0.5  # a real image: the window is mostly covered


def test_every_marker_pixel_lies_in_its_window(comb):
    """The markers' own pixels (rendered alone, nothing else in the scene) lie inside the
    window, at least the colour blur's reach from its border."""
    from tracking.sim.optical_scene import CameraScene

    r = comb.renderer
    poses = {m: r.rendered_markers[m] for m in ("m0", "m1")}
    for camera in ("r0", "r1"):
        sc = CameraScene(["m0", "m1"], poses, comb.subject, r.geometry)
        try:
            for i in range(0, 700, 35):
                sc.set_frame(i)
                _, z = r.cameras[camera].render_true(sc.client, comb.truth.cameras[camera][i])
                v, u = np.nonzero(z < 0.99 * FAR)
                u0, v0, u1, v1 = r.windows(camera)[i]
                if len(u):
                    assert u.min() >= u0 + 3 or u0 == 0
                    assert v.min() >= v0 + 3 or v0 == 0
                    assert u.max() < u1 - 3 or u1 == INTR.width
                    assert v.max() < v1 - 3 or v1 == INTR.height
        finally:
            sc.close()


@pytest.mark.slow
def test_tracker_on_windows_matches_whole_images():
    """The improved tracker's states over an exercise session: windows vs whole images."""
    from tracking.optical.tracker import make_optical_tracker
    from tracking.sim.exo_source import ExoSimConfig, exercise_exo_source

    states = {}
    for windowed in (False, True):
        src = exercise_exo_source("S1", "proper", "rectangle", seed=3, duration=4.0,
                                  config=ExoSimConfig(parallel_render=False, windowed_render=windowed))
        trk = make_optical_tracker(src.info)
        states[windowed] = [s for s in (trk.push(x) for x in src) if s is not None]
        src.close()
    a, b = states[False], states[True]
    assert len(a) == len(b) > 200
    seen = 0
    for x, y in zip(a, b):
        assert x.status == y.status and x.flags == y.flags
        if x.shoulder is not None:
            seen += 1
            assert np.allclose(x.shoulder, y.shoulder, atol=1e-4, rtol=0)
    assert seen > 100
