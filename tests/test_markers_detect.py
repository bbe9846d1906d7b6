"""Marker detection on rendered images: known poses recovered, occlusion and ambiguity
give no pose and a status, never a wrong pose."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tracking.geometry.camera import CameraIntrinsics
from tracking.geometry.rotations import rotation_angle
from tracking.geometry.se3 import make_T
from tracking.optical.markers import MERGED_DISK, MISSING_DISK, OK, detect_marker_improved, detect_marker_paper
from tracking.optical.pnp import detect_marker_pnp
from tracking.sim.cameras import PERFECT_COLOR, PERFECT_DEPTH, SimCamera
from tracking.sim.marker_mounts import create_marker_body, place_body

INTR = CameraIntrinsics()
POSES = [((0.0, 0.0, 0.15), (0, 0, 0)), ((0.012, -0.008, 0.13), (15, -10, 30)), ((-0.02, 0.01, 0.18), (-25, 20, -60))]


@pytest.fixture(scope="module")
def world():
    import pybullet as p

    c = p.connect(p.DIRECT)
    marker = create_marker_body(c)
    yield c, marker
    p.disconnect(c)


def _pose(xyz, euler_deg):
    # marker facing the camera (its z towards -z_C), then tilted
    R = np.diag([1.0, -1.0, -1.0]) @ Rotation.from_euler("xyz", euler_deg, degrees=True).as_matrix()
    return make_T(R, np.array(xyz))


@pytest.mark.parametrize("xyz,euler", POSES)
def test_marker_at_known_pose_recovered_within_1mm_and_half_a_degree(world, xyz, euler):
    c, marker = world
    T = _pose(xyz, euler)
    place_body(c, marker, T)
    rgb, z = SimCamera(INTR, PERFECT_DEPTH, PERFECT_COLOR).render(c, np.eye(4))
    for detect, (tol_mm, tol_deg) in ((detect_marker_improved, (1.0, 0.5)), (detect_marker_paper, (1.0, 1.5)),
                                      (detect_marker_pnp, (3.0, 3.0))):
        mp = detect(rgb, z, INTR)
        assert mp.status == OK, detect.__name__
        assert np.linalg.norm(mp.T[:3, 3] - T[:3, 3]) < tol_mm * 1e-3, detect.__name__
        assert np.degrees(rotation_angle(mp.T[:3, :3].T @ T[:3, :3])) < tol_deg, detect.__name__


def test_noisy_camera_recovers_the_pose_on_average(world):
    c, marker = world
    T = _pose((0.005, 0.0, 0.15), (10, 5, 20))
    place_body(c, marker, T)
    cam = SimCamera(INTR, seed=3)
    Ts = [detect_marker_improved(*cam.render(c, np.eye(4)), INTR).T for _ in range(12)]
    assert all(t is not None for t in Ts)
    mean_p = np.mean([t[:3, 3] for t in Ts], axis=0)
    assert np.linalg.norm(mean_p - T[:3, 3]) < 1e-3
    mean_R = Rotation.from_matrix(np.stack([t[:3, :3] for t in Ts])).mean().as_matrix()
    assert np.degrees(rotation_angle(mean_R.T @ T[:3, :3])) < 0.5


def test_half_occluded_marker_gives_no_pose_and_a_status(world):
    import pybullet as p

    c, marker = world
    place_body(c, marker, _pose((0.0, 0.0, 0.15), (0, 0, 0)))
    occluder = p.createMultiBody(0, -1, p.createVisualShape(p.GEOM_BOX, halfExtents=[0.03, 0.012, 0.001],
                                                            rgbaColor=[0.2, 0.2, 0.2, 1], physicsClientId=c),
                                 [0.0, 0.012, 0.12], physicsClientId=c)
    rgb, z = SimCamera(INTR, PERFECT_DEPTH, PERFECT_COLOR).render(c, np.eye(4))
    p.removeBody(occluder, physicsClientId=c)
    for detect in (detect_marker_improved, detect_marker_paper, detect_marker_pnp):
        mp = detect(rgb, z, INTR)
        assert mp.T is None and mp.status == MISSING_DISK


def test_a_second_blob_of_a_disk_colour_is_ambiguous(world):
    c, marker = world
    place_body(c, marker, _pose((0.0, 0.0, 0.15), (0, 0, 0)))
    rgb, z = SimCamera(INTR, PERFECT_DEPTH, PERFECT_COLOR).render(c, np.eye(4))
    rgb = rgb.copy()
    rgb[5:10, 5:10] = (220, 20, 20)  # a red patch elsewhere in the image
    mp = detect_marker_improved(rgb, z, INTR)
    assert mp.T is None and mp.status == MERGED_DISK


def test_find_blobs_rejects_a_wrong_image_type():
    from tracking.optical.markers import find_blobs

    with pytest.raises(ValueError, match="find_blobs: expected an \\(H, W, 3\\) uint8 RGB"):
        find_blobs(np.zeros((4, 4), np.uint8))
