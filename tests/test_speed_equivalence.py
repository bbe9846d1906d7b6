"""The speed rewrites of the optical loop compute what the plain formulas compute: the
camera-noise steps bit for bit (the images must not change for a seed), the detection and
pose-chain steps bit for bit where the arithmetic is the same and to rounding (1e-12)
where a closed form replaces a LAPACK call."""
import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tracking.geometry.camera import CameraIntrinsics
from tracking.geometry.marker_geometry import DEFAULT_MARKER
from tracking.optical.markers import _PAIRS, Blobs, check_blob_sizes, check_geometry, fit_plane, plate_mask
from tracking.optical.rigid_fit import kabsch
from tracking.sim.cameras import FAR, NEAR, DepthNoise, add_depth_noise, depth_jumps, linearise_depth

INTR = CameraIntrinsics()


def _bits(a):
    return a.dtype, a.shape, a.tobytes()


def _plain_depth_noise(z, intr, model, rng, unit):
    """The depth-noise model written out plainly (the formulas of ``tracking.sim.cameras``)."""
    zn = model.sigma(z) * unit + model.frame_offset * rng.standard_normal() * model.sigma(z) + z
    zn = np.round(zn / model.quantum) * model.quantum
    bad = (z < intr.depth_min) | (z > intr.depth_max) | (zn < intr.depth_min) | (zn > intr.depth_max)
    dv = np.abs(np.diff(z, axis=0)) > model.edge_jump
    du = np.abs(np.diff(z, axis=1)) > model.edge_jump
    bad[1:] |= dv
    bad[:-1] |= dv
    bad[:, 1:] |= du
    bad[:, :-1] |= du
    zn[bad] = 0.0
    return zn.astype(np.float32)


def _test_depths(rng):
    u = np.linspace(0.0, 1.0, 128)
    z_smooth = 0.12 + 0.1 * u[None, :] + 0.05 * u[:, None] ** 2  # a smooth surface with a step in front
    z_smooth[40:70, 50:80] -= 0.04
    b = ((FAR - FAR * NEAR / z_smooth) / (FAR - NEAR)).astype(np.float32)  # its depth buffer
    yield linearise_depth(b)
    z = rng.uniform(0.03, 0.35, (128, 128))
    z[20:60, 30:90] = 0.3  # the range limits exactly
    z[70:80] = 0.05
    z[90:100] = 0.2 + 0.01 * (np.arange(128) % 2)  # 1 cm steps: on the jump threshold
    yield z
    z = rng.uniform(0.15, 0.152, (7, 9))  # small and odd-sized
    z[3, 4] = 0.4
    yield z


def test_depth_noise_is_the_plain_formula_bit_for_bit():
    rng = np.random.default_rng(11)
    model = DepthNoise()
    for z in _test_depths(rng):
        unit = rng.standard_normal(z.shape).astype(np.float32)
        seed = int(rng.integers(1 << 31))
        fast = add_depth_noise(z, INTR, model, np.random.default_rng(seed), unit)
        plain = _plain_depth_noise(z, INTR, model, np.random.default_rng(seed), unit)
        assert _bits(fast) == _bits(plain)
        assert 0 < np.count_nonzero(fast) < fast.size


def test_depth_jumps_and_linearisation_are_the_plain_formulas():
    rng = np.random.default_rng(12)
    for z in _test_depths(rng):
        dv = np.abs(np.diff(z, axis=0)) > 0.01
        du = np.abs(np.diff(z, axis=1)) > 0.01
        ref = np.zeros(z.shape, bool)
        ref[1:] |= dv
        ref[:-1] |= dv
        ref[:, 1:] |= du
        ref[:, :-1] |= du
        assert np.array_equal(depth_jumps(z, 0.01), ref)
    assert not depth_jumps(np.full((1, 5), 0.2), 0.01).any()
    b = rng.random((128, 128)).astype(np.float32)
    plain = FAR * NEAR / (FAR - (FAR - NEAR) * b.astype(np.float64))
    assert _bits(linearise_depth(b)) == _bits(plain)


def test_scalar_marker_checks_equal_the_array_formulas():
    rng = np.random.default_rng(13)
    model = DEFAULT_MARKER.model_points()
    i, j = _PAIRS
    d_model = np.sqrt(np.sum((model[i] - model[j]) ** 2, -1))
    for k in range(300):
        P = model + rng.normal(0.0, 0.0015, (4, 3)) + [0.0, 0.0, 0.2]
        err = np.sqrt(np.sum((P[i] - P[j]) ** 2, -1)) - d_model
        status, rms = check_geometry(P)
        assert rms == float(np.sqrt(np.mean(err ** 2)))
        assert status == ("ok" if np.max(np.abs(err)) < 0.003 else "bad_geometry")
        z, area = rng.uniform(0.05, 0.3, 4), rng.uniform(0.0, 150.0, 4)
        expected = np.pi * (DEFAULT_MARKER.disk_radius * INTR.f / z) ** 2
        ref = ("merged_disk" if (area > 2.0 * expected + 4.0).any() else "missing_disk" if (area < 0.3 * expected).any()
               else "partial_disk" if area.min() < 0.8 * np.median(area) else "ok")
        blobs = Blobs(np.ones(4, bool), np.zeros((4, 2), int), np.zeros((4, 2)), area, np.zeros((4, 4), int))
        assert check_blob_sizes(blobs, z, INTR) == check_blob_sizes(blobs, z.tolist(), INTR) == ref


def _kabsch_svd(model, points):
    mc, pc = model.mean(0), points.mean(0)
    U, _, Vt = np.linalg.svd(((model - mc).T @ (points - pc)).T)
    if np.linalg.det(U @ Vt) < 0:
        U = U * np.array([1.0, 1.0, -1.0])
    R = U @ Vt
    return R, pc - R @ mc


def test_planar_kabsch_is_the_svd_solution():
    rng = np.random.default_rng(14)
    model = DEFAULT_MARKER.model_points()
    for k in range(300):
        R = Rotation.random(random_state=k).as_matrix()
        P = model @ R.T + rng.normal(0.0, 0.001, (4, 3)) + rng.normal(0.0, 0.1, 3)
        T, res = kabsch(model, P)
        R_ref, t_ref = _kabsch_svd(model, P)
        assert np.allclose(T[:3, :3], R_ref, atol=1e-12) and np.allclose(T[:3, 3], t_ref, atol=1e-12)
        assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-12) and np.linalg.det(T[:3, :3]) > 0
        fit = model @ T[:3, :3].T + T[:3, 3]
        assert res == pytest.approx(np.sqrt(np.sum((P - fit) ** 2) / 4), rel=1e-9)
    collinear = np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.02, 0.0, 0.0], [0.03, 0.0, 0.0]])
    T, res = kabsch(collinear, collinear + [0.0, 0.0, 0.1])  # degenerate: the SVD path
    assert np.allclose(T[:3, 3], [0.0, 0.0, 0.1]) and res < 1e-12


def test_plane_fit_and_plate_pixels():
    rng = np.random.default_rng(15)
    # a tilted plane through depth pixels, with an occluder in front of a tenth of them
    xy = rng.uniform(-0.2, 0.2, (2, 600))  # rows x, y
    n_true = np.array([0.2, -0.1, -1.0]) / np.linalg.norm([0.2, -0.1, -1.0])
    z = -0.18 / (n_true[0] * xy[0] + n_true[1] * xy[1] + n_true[2])  # the plane n.P = -0.18 m, P = z (x, y, 1)
    z[:60] -= 0.03
    n, c, inliers = fit_plane(xy.T, z)
    assert abs(abs(n @ n_true) - 1.0) < 1e-9 and inliers == pytest.approx(0.9)
    for k in range(200):  # the plate pixels: those of the plain fillConvexPoly on the grown quadrilateral
        cen = rng.uniform(-5.0, 133.0, (4, 2))
        quad = cen[[0, 1, 3, 2]]
        quad = quad.mean(0) + 1.45 * (quad - quad.mean(0))
        lo = np.maximum(np.floor(quad.min(0)).astype(int), 0)
        hi = np.minimum(np.ceil(quad.max(0)).astype(int) + 1, 128)
        mask = np.zeros((max(hi[1] - lo[1], 1), max(hi[0] - lo[0], 1)), np.uint8)
        cv2.fillConvexPoly(mask, np.rint((quad - lo) * 16).astype(np.int32), 1, lineType=cv2.LINE_8, shift=4)
        vv, uu = np.nonzero(mask)
        u0, v0, got = plate_mask(cen, (128, 128))
        gv, gu = np.nonzero(got)
        assert np.array_equal(gv + v0, vv + lo[1]) and np.array_equal(gu + u0, uu + lo[0])


def test_one_sample_arm_pose_and_batched_kinematics_agree():
    import pybullet as p

    from tracking.optical.exo_kinematics import ExoKinematics
    from tracking.optical.pose_chain import arm_pose
    from tracking.sim.exoskeleton import JOINT_NAMES

    rng = np.random.default_rng(16)
    g, e = rng.normal(0.0, 0.3, (5, 3)), rng.normal(0.0, 0.3, (5, 3))
    R1 = Rotation.random(5, random_state=1).as_matrix()
    R2 = Rotation.random(random_state=2).as_matrix()
    batched = arm_pose(g, e, R1, R2)
    for k in range(5):
        assert np.allclose(arm_pose(g[k], e[k], R1[k], R2), batched[k], atol=1e-14)
    kin = ExoKinematics(JOINT_NAMES, np.array([0.1, -0.2, 0.3]))
    try:
        for k in range(20):
            q = rng.uniform(-1.2, 1.2, len(JOINT_NAMES))
            got = kin.link_poses(q, ("l9", "l0", "l5"))
            for j, v in zip(kin.joint_index, q):  # the plain per-joint PyBullet calls
                p.resetJointState(kin.body, j, float(v), physicsClientId=kin.client)
            for name in ("l5", "l9"):
                st = p.getLinkState(kin.body, kin.link_index[name], computeForwardKinematics=True,
                                    physicsClientId=kin.client)
                R = Rotation.from_quat(st[5]).as_matrix()
                assert np.allclose(got[name][:3, :3], R, atol=1e-12) and np.array_equal(got[name][:3, 3], st[4])
            assert np.array_equal(got["l0"], kin.base)
    finally:
        kin.close()


def test_render_applies_the_noise_to_the_true_render():
    """``SimCamera.render`` equals the noise models applied to ``render_true``, bit for bit
    (the in-place noise steps and the noise-bank draws)."""
    import pybullet as p

    from tracking.geometry.se3 import make_T
    from tracking.sim.cameras import SimCamera, add_color_noise
    from tracking.sim.marker_mounts import create_marker_body, place_body

    c = p.connect(p.DIRECT)
    try:
        place_body(c, create_marker_body(c, DEFAULT_MARKER), make_T(np.diag([1.0, -1.0, -1.0]), np.array([0.0, 0.0, 0.15])))
        fast, plain = SimCamera(INTR, seed=5), SimCamera(INTR, seed=5)
        for _ in range(3):
            rgb, depth = fast.render(c, np.eye(4))
            rgb_true, z = plain.render_true(c, np.eye(4))
            d, col = plain._noise()
            assert _bits(rgb) == _bits(add_color_noise(rgb_true, plain.color_noise, plain.rng, col))
            assert _bits(depth) == _bits(add_depth_noise(z, INTR, plain.depth_noise, plain.rng, d))
            assert np.count_nonzero(depth) > 500 and rgb.flags["C_CONTIGUOUS"]
    finally:
        p.disconnect(c)
