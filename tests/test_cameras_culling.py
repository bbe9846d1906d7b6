"""The fast render path (one culled, depth-ordered client per camera, ``CameraScene``) gives
the images of the reference path (``OpticalScene``, everything in one client), and the
exact-equivalence rewrites of the noise and segmentation steps."""
import cv2
import numpy as np
import pytest

from tracking.geometry.camera import CameraIntrinsics
from tracking.geometry.marker_geometry import DEFAULT_MARKER
from tracking.optical.markers import _blobs, find_blobs
from tracking.sim.cameras import FAR, NEAR, ColorNoise, SimCamera, add_color_noise, depth_jumps
from tracking.sim.optical_scene import box_mesh, in_frustum, lowpoly_capsule

INTR = CameraIntrinsics()


@pytest.fixture(scope="module")
def comb():
    from tracking.sim.exo_source import SimulatedExoSource

    src = SimulatedExoSource("COMB", samples=700, seed=1)
    yield src
    src.close()


@pytest.mark.parametrize("camera", ["r0", "r1"])
def test_camera_scene_renders_the_reference_images(comb, camera):
    """Frames spread over COMB's extremes, in an order that hides and shows parts."""
    sc = comb.renderer.camera_scene(camera)
    all_parts = set(comb.renderer.part_poses())
    assert set(sc.parts) < all_parts  # some parts culled for the whole sequence
    for i in (0, 650, 90, 400, 233, 520, 10):
        rgb, z = comb.renderer.render_true(camera, i)
        rgb_ref, z_ref = comb.renderer.render_true(camera, i, reference=True)
        differ = np.any(rgb != rgb_ref, axis=-1)
        assert differ.sum() <= 3  # at most a pixel or so on a silhouette (float rounding)
        same = ~differ
        assert np.abs(z[same] - z_ref[same]).max() < 1e-5
        assert (z_ref < 0.99 * FAR).sum() > 5000  # a real image: much of it covered


def test_hidden_parts_are_out_of_view(comb):
    """Showing the parts hidden at a frame (alpha 0 outside the frustum) changes no pixel."""
    import pybullet as p

    sc = comb.renderer.camera_scene("r0")
    i = next(i for i in range(0, 700, 7) if not all(v[i] for v in sc._visible))
    rgb, z = comb.renderer.render_true("r0", i)
    hidden = [k for k, shown in enumerate(sc._shown) if not shown]
    assert hidden
    for k in hidden:
        sc._show(k, True)
        pos, quat = sc._poses[k][i]
        p.resetBasePositionAndOrientation(sc.bodies[k], pos, quat, physicsClientId=sc.client)
    rgb_all, z_all = comb.renderer.cameras["r0"].render_true(sc.client, comb.truth.cameras["r0"][i])
    for k in hidden:
        sc._show(k, False)
    assert np.array_equal(rgb, rgb_all) and np.array_equal(z, z_all)


def test_frustum_test_of_spheres():
    T = np.eye(4)[None]  # camera at the origin, looking along +z
    a = np.radians(INTR.fov_deg / 2)
    r = 0.01
    z = 0.2
    edge = z * np.tan(a)
    centres = np.array([[0.0, 0.0, z],  # on the axis
                        [edge + 0.5 * r / np.cos(a), 0.0, z],  # straddles the right plane
                        [0.0, -(edge + 1.5 * r / np.cos(a) + 0.011 / np.cos(a)), z],  # just outside the top
                        [0.0, 0.0, -0.05],  # behind the camera
                        [0.0, 0.0, FAR + 0.05]])  # beyond the far plane
    out = [bool(in_frustum(T, c[None], r, INTR, NEAR, FAR)[0]) for c in centres]
    assert out == [True, True, False, False, False]


def test_box_mesh_is_the_box_surface_with_outward_faces():
    h = np.array([0.01, 0.06, 0.009])
    v, idx, n = box_mesh(h, 0.02)
    V, N = np.array(v), np.array(n)
    assert np.allclose(np.abs(V).max(0), h) and np.all(np.isclose(np.abs(V), h).any(1))  # on the surface
    tri = V[np.array(idx).reshape(-1, 3)]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(cross, axis=1)
    assert np.isclose(area.sum(), 8 * (h[0] * h[1] + h[1] * h[2] + h[0] * h[2]))
    normals = N[np.array(idx).reshape(-1, 3)[:, 0]]
    assert np.all(np.einsum("ij,ij->i", cross, normals) > 0)  # counter-clockwise seen from outside
    assert np.max(np.ptp(tri, axis=1)) <= 0.02 + 1e-12  # no cell longer than 2 cm


def test_capsule_split_along_its_length_is_the_same_surface():
    v1, i1, _ = lowpoly_capsule(0.04, 0.2)
    v8, i8, n8 = lowpoly_capsule(0.04, 0.2, length_cells=8)

    def area(v, i):
        t = np.array(v)[np.array(i).reshape(-1, 3)]
        return 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum()

    assert np.isclose(area(v1, i1), area(v8, i8), rtol=1e-12)
    V = np.array(v8)
    side = np.abs(V[:, 2]) <= 0.1 + 1e-12
    assert np.allclose(np.hypot(V[side, 0], V[side, 1]), 0.04)
    assert np.allclose(np.linalg.norm(n8, axis=1), 1.0)


def test_depth_jumps_flag_both_sides_of_a_step():
    z = np.full((6, 7), 0.2)
    z[:, 4:] = 0.25  # a 5 cm step between columns 3 and 4
    z[2, 1] = 0.205  # a 5 mm bump: no jump
    j = depth_jumps(z, 0.01)
    expected = np.zeros_like(j)
    expected[:, 3:5] = True
    assert np.array_equal(j, expected)


def test_colour_noise_matches_the_plain_formula():
    rng = np.random.default_rng(3)
    rgb = rng.integers(0, 256, (128, 128, 3), dtype=np.uint8)
    unit = rng.standard_normal((128, 128, 3)).astype(np.float32)
    model = ColorNoise()
    out = add_color_noise(rgb, model, np.random.default_rng(5), unit)
    g = np.random.default_rng(5)
    gain = (1.0 + model.gain_sd * g.standard_normal()) * (1.0 + model.white_balance_sd * g.standard_normal(3))
    img = cv2.GaussianBlur(rgb.astype(np.float32), (0, 0), model.blur_px) * gain.astype(np.float32)
    ref = np.clip(img + model.pixel_sd * unit + 0.5, 0, 255).astype(np.uint8)
    d = np.abs(out.astype(int) - ref)
    assert d.max() <= 1 and (d > 0).mean() < 1e-3  # last-bit rounding only


def test_noise_bank_flips_are_the_flipped_bank_images():
    cam = SimCamera(INTR, seed=2)
    d, c = cam._noise()
    banks = cam._depth_bank, cam._color_bank
    found = False
    for k in range(cam.bank_size):
        for flip in (lambda a: a, lambda a: a[::-1], lambda a: a[:, ::-1], lambda a: a[::-1, ::-1]):
            if np.array_equal(flip(banks[0][k]), d):
                found = True
    assert found and d.flags["C_CONTIGUOUS"] and c.flags["C_CONTIGUOUS"]


def _segment_full_image(rgb, geometry=DEFAULT_MARKER):
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    masks = []
    for ranges in geometry.hue_ranges:
        m = np.zeros(rgb.shape[:2], np.uint8)
        for lo, hi in ranges:
            m |= cv2.inRange(hsv, (lo, geometry.sat_min, geometry.val_min), (hi, 255, 255))
        masks.append(m)
    return masks


def test_segmentation_and_blobs_in_the_saturated_rectangle_equal_the_full_image():
    rng = np.random.default_rng(0)
    for trial in range(20):
        rgb = np.full((128, 128, 3), 200, np.uint8) + rng.integers(-20, 20, (128, 128, 3)).astype(np.uint8)
        for _ in range(trial % 5):  # coloured disks anywhere, also on the border
            u, v = rng.integers(0, 128, 2)
            cv2.circle(rgb, (int(u), int(v)), int(rng.integers(2, 6)),
                       tuple(int(255 * x) for x in DEFAULT_MARKER.colors[rng.integers(4)]), -1)
        colour = np.zeros(rgb.shape[:2], np.uint8)  # the colour index j + 1 of every pixel, whole image
        for j, m in enumerate(_segment_full_image(rgb)):
            colour[m > 0] = j + 1
        fast, ref = find_blobs(rgb), _blobs(colour, (0, 0), rgb.shape[:2], 4, 3)
        assert fast.status == ref.status and np.array_equal(fast.found, ref.found)
        assert np.array_equal(fast.area, ref.area) and np.array_equal(fast.bbox, ref.bbox)
        assert np.allclose(fast.centroid, ref.centroid, atol=1e-9, equal_nan=True)


def test_blobs_in_the_rectangle_keep_image_coordinates():
    rgb = np.full((128, 128, 3), 210, np.uint8)
    centres = [(30, 40), (90, 41), (31, 100), (92, 99)]
    for (u, v), col in zip(centres, DEFAULT_MARKER.colors):
        cv2.circle(rgb, (u, v), 4, tuple(int(255 * x) for x in col), -1)
    b = find_blobs(rgb)
    assert b.status == "ok" and np.allclose(b.centroid, centres, atol=1e-9)
    cv2.circle(rgb, (0, 60), 4, tuple(int(255 * x) for x in DEFAULT_MARKER.colors[0]), -1)
    assert find_blobs(rgb).status == "merged_disk"
    rgb[:] = 210
    cv2.circle(rgb, (127, 60), 4, tuple(int(255 * x) for x in DEFAULT_MARKER.colors[0]), -1)
    for (u, v), col in zip(centres[1:], DEFAULT_MARKER.colors[1:]):
        cv2.circle(rgb, (u, v), 4, tuple(int(255 * x) for x in col), -1)
    assert find_blobs(rgb).status == "clipped_disk"


def test_median_helper_is_the_median():
    from tracking.optical.markers import _median

    assert _median(np.array([3.0, 1.0, 2.0])) == 2.0
    assert _median(np.array([4.0, 1.0, 3.0, 2.0])) == 2.5
    a = np.random.default_rng(1).random(1244)
    assert _median(a) == np.median(a)
