"""Simulated RGB-D cameras: depth linearisation, principal point, back-projection of the
rendered geometry, and the depth-noise model."""
import numpy as np
import pytest

from tracking.geometry.camera import CameraIntrinsics
from tracking.sim.cameras import (FAR, NEAR, PERFECT_COLOR, PERFECT_DEPTH, DepthNoise, SimCamera, add_depth_noise,
                                  linearise_depth)

INTR = CameraIntrinsics()


@pytest.fixture(scope="module")
def world():
    import pybullet as p

    c = p.connect(p.DIRECT)
    plane = p.createMultiBody(0, -1, p.createVisualShape(p.GEOM_BOX, halfExtents=[0.2, 0.2, 0.001],
                                                         rgbaColor=[1, 1, 1, 1], visualFramePosition=[0, 0, -0.001],
                                                         physicsClientId=c), [0, 0, 0], physicsClientId=c)
    yield c, plane
    p.disconnect(c)


def _face_camera(c, body, z, tilt=0.0):
    import pybullet as p
    from scipy.spatial.transform import Rotation

    # camera at the origin looking along +z; the plate's normal +z faces the camera
    R = Rotation.from_euler("x", np.pi + tilt).as_quat()
    p.resetBasePositionAndOrientation(body, [0, 0, z], list(R), physicsClientId=c)


def test_linearise_depth_inverts_the_opengl_buffer():
    z = np.array([0.05, 0.1, 0.3, 1.0])
    b = (1.0 / NEAR - 1.0 / z) / (1.0 / NEAR - 1.0 / FAR)  # perspective depth buffer
    assert np.allclose(linearise_depth(b), z, rtol=1e-12)


def test_rendered_depth_of_a_plane_is_metric(world):
    c, plane = world
    cam = SimCamera(INTR, PERFECT_DEPTH, PERFECT_COLOR)
    for z0 in (0.06, 0.15, 0.29):
        _face_camera(c, plane, z0)
        _, z = cam.render_true(c, np.eye(4))
        assert abs(z[64, 63] - z0) < 1e-5 and abs(z[5, 120] - z0) < 1e-5


def test_back_projection_matches_a_tilted_plane(world):
    c, plane = world
    tilt = np.radians(30)
    _face_camera(c, plane, 0.15, tilt)
    _, z = SimCamera(INTR, PERFECT_DEPTH, PERFECT_COLOR).render_true(c, np.eye(4))
    P = INTR.back_project(z.astype(np.float32)).reshape(-1, 3)
    P = P[(P[:, 2] > 0.05) & (P[:, 2] < 0.3)]
    normal = np.array([0.0, np.sin(tilt), -np.cos(tilt)])  # R_x(pi + tilt) e_z: the plate normal
    dist = (P - np.array([0, 0, 0.15])) @ normal
    assert len(P) > 10000 and np.max(np.abs(dist)) < 2e-4  # within 0.2 mm of the plane everywhere


def test_principal_point_of_the_renderer(world):
    """A small disk on the optical axis is imaged at (cx, cy) = (64, 63)."""
    import pybullet as p
    from tracking.sim.marker_mounts import disk_mesh

    c, plane = world
    v, i, n = disk_mesh(0.004)
    disk = p.createMultiBody(0, -1, p.createVisualShape(p.GEOM_MESH, vertices=v, indices=i, normals=n,
                                                        rgbaColor=[1, 0, 0, 1], physicsClientId=c), [0, 0, 0],
                             physicsClientId=c)
    _face_camera(c, disk, 0.12)
    _face_camera(c, plane, 0.5)
    rgb, _ = SimCamera(INTR, PERFECT_DEPTH, PERFECT_COLOR).render_true(c, np.eye(4))
    red = (rgb[:, :, 0].astype(int) - rgb[:, :, 1]) > 80
    vv, uu = np.nonzero(red)
    assert abs(uu.mean() - INTR.cx) < 0.05 and abs(vv.mean() - INTR.cy) < 0.05
    p.removeBody(disk, physicsClientId=c)


def test_depth_noise_grows_with_the_square_of_distance_and_is_quantised():
    from dataclasses import replace

    model = DepthNoise()
    unquantised = replace(model, quantum=0.0)
    rng = np.random.default_rng(0)
    for z0 in (0.1, 0.2, 0.28):
        z = np.full((128, 128), z0)
        sd = np.std(add_depth_noise(z, INTR, unquantised, rng) - z0 - 0.0)
        # per-pixel SD (the per-frame offset adds 0.3 sigma in quadrature over frames, not within one)
        within = np.std(add_depth_noise(z, INTR, unquantised, rng) - add_depth_noise(z, INTR, unquantised, rng)) / np.sqrt(2)
        assert within == pytest.approx(model.sigma(z0), rel=0.08)
        assert sd < 2 * model.sigma(z0)
        zn = add_depth_noise(z, INTR, model, rng)
        assert np.allclose(zn / model.quantum, np.round(zn / model.quantum), atol=1e-3)
    assert model.sigma(0.2) == pytest.approx(0.001)
    out = add_depth_noise(np.full((8, 8), 0.4), INTR, model, rng)  # beyond the 0.3 m range
    assert np.all(out == 0)
