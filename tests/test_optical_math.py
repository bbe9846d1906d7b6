"""Pure math of the optical pipeline against analytic cases (GH angles, pose chain,
marker frames, calibration fits, sensitivity)."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tracking.evaluation.optical.sensitivity import relative_sensitivity
from tracking.geometry.arm_frames import paper_rot_from_segment, segment_rot_from_paper, yxz_to_matrix
from tracking.geometry.marker_geometry import DEFAULT_MARKER
from tracking.geometry.rotations import rotation_angle
from tracking.geometry.se3 import inv_T, make_T
from tracking.geometry.optical_calibration import OpticalCalibration
from tracking.optical.system_calibration import average_transforms, camera_to_link, functional_joint_centre
from tracking.optical.gh_angles import gh_angles, matrix_to_yxz
from tracking.optical.markers import frame_from_points_paper
from tracking.optical.rigid_fit import kabsch
from tracking.optical.pose_chain import arm_errors, arm_pose, refer_to_acromion


def _random_T(rng, scale=0.1):
    return make_T(Rotation.random(random_state=rng).as_matrix(), rng.normal(size=3) * scale)


def test_yxz_matches_scipy_intrinsic_and_round_trips_away_from_singularity():
    rng = np.random.default_rng(1)
    ang = np.column_stack([rng.uniform(-3, 3, 200), rng.uniform(-1.4, 1.4, 200), rng.uniform(-3, 3, 200)])
    R = yxz_to_matrix(ang)
    ref = Rotation.from_euler("YXZ", ang).as_matrix()
    assert np.allclose(R, ref, atol=1e-12)
    assert np.allclose(matrix_to_yxz(R), ang, atol=1e-9)


def test_yxz_at_gimbal_lock_still_reproduces_the_rotation():
    ang = np.array([0.3, np.pi / 2, 0.5])  # cos(beta) = 0: alpha and gamma not separable
    R = yxz_to_matrix(ang)
    back = matrix_to_yxz(R)
    assert back[2] == 0.0
    assert np.allclose(yxz_to_matrix(back), R, atol=1e-9)


def test_gh_angles_of_flexion_about_the_lateral_axis():
    R_G = np.array([[0.0, 1, 0], [1, 0, 0], [0, 0, -1]])  # X forward, Y right, Z down (in R)
    R_arm = R_G @ yxz_to_matrix(np.array([np.radians(40), 0, 0]))
    assert np.allclose(gh_angles(R_G, R_arm), [np.radians(40), 0, 0])
    # the humerus (z of the arm frame) then points forward-down
    assert R_arm[1, 2] > 0 and R_arm[2, 2] < 0


def test_arm_pose_direction_midpoint_and_roll_from_the_marker():
    p_gh, p_elw = np.zeros(3), np.array([0.0, 0.0, -0.3])
    R_m1 = np.eye(3)
    T = arm_pose(p_gh, p_elw, R_m1, np.eye(3))
    assert np.allclose(T[:3, 3], [0, 0, -0.15])
    assert np.allclose(T[:3, 2], [0, 0, -1])
    assert np.allclose(T[:3, 0], [1, 0, 0])  # m1's x, orthogonal to the arm, kept
    assert np.isclose(np.linalg.det(T[:3, :3]), 1.0)


def test_segment_and_paper_frames_are_the_same_axes_renamed():
    R = Rotation.random(random_state=3).as_matrix()
    A = segment_rot_from_paper(R)
    assert np.allclose(A[:, 0], R[:, 2]) and np.allclose(paper_rot_from_segment(A), R)


def test_arm_errors_are_distance_and_exponential_map_norm():
    T = make_T(np.eye(3), [0.1, 0, 0])
    Te = make_T(Rotation.from_rotvec([0, 0, 0.02]).as_matrix(), [0.1, 0.003, 0])
    dp, da = arm_errors(T[None], Te[None])
    assert np.isclose(dp[0], 0.003) and np.isclose(da[0], 0.02)
    T0 = _random_T(np.random.default_rng(2))
    assert np.allclose(refer_to_acromion(T0, T0 @ T), T)


def test_paper_frame_and_kabsch_recover_a_marker_pose_from_exact_points():
    T = _random_T(np.random.default_rng(4))
    P = DEFAULT_MARKER.model_points() @ T[:3, :3].T + T[:3, 3]
    assert np.allclose(frame_from_points_paper(P), T, atol=1e-12)
    Tk, res = kabsch(DEFAULT_MARKER.model_points(), P)
    assert np.allclose(Tk, T, atol=1e-12) and res < 1e-12


def test_functional_joint_centre_recovers_the_pivot():
    rng = np.random.default_rng(5)
    c0, c1 = np.array([0.01, -0.03, -0.05]), np.array([0.2, 0.0, -0.06])
    Ts = []
    for _ in range(60):
        R = Rotation.from_rotvec(rng.normal(size=3) * 0.5).as_matrix()
        Ts.append(make_T(R, c0 - R @ c1 + rng.normal(size=3) * 1e-4))
    e0, e1, res = functional_joint_centre(np.stack(Ts))
    assert np.linalg.norm(e0 - c0) < 1e-3 and np.linalg.norm(e1 - c1) < 1e-3 and res < 5e-4
    with pytest.raises(ValueError, match="enough axes"):  # rotation about one axis only
        functional_joint_centre(np.stack([make_T(Rotation.from_rotvec([0, 0, a]).as_matrix(), np.zeros(3))
                                          for a in np.linspace(0, 1, 20)]))


def test_camera_to_link_inverts_the_calibration_object_view():
    rng = np.random.default_rng(6)
    T_cam_link, T_obj_link = _random_T(rng), _random_T(rng)
    T_obj_cam = inv_T(T_cam_link) @ T_obj_link
    assert np.allclose(camera_to_link(np.stack([T_obj_cam] * 3), T_obj_link), T_cam_link, atol=1e-12)
    assert rotation_angle(average_transforms(np.stack([T_obj_cam] * 2))[:3, :3].T @ T_obj_cam[:3, :3]) < 1e-7


def test_calibration_round_trips_through_params_and_reports_missing_values(tmp_path):
    rng = np.random.default_rng(7)
    cal = OpticalCalibration({"r0": _random_T(rng), "r1": _random_T(rng)}, *[_random_T(rng) for _ in range(6)],
                             exo_base=np.array([0.1, 0.2, 0.3]))
    back = OpticalCalibration.from_params(cal.to_params())
    assert np.allclose(back.T_cam_link["r1"], cal.T_cam_link["r1"]) and np.allclose(back.T_G_m0, cal.T_G_m0)
    cal.save(tmp_path / "cal.json")
    assert np.allclose(OpticalCalibration.load(tmp_path / "cal.json").T_arm_l5, cal.T_arm_l5)
    with pytest.raises(ValueError, match="T_r0_link"):
        OpticalCalibration.from_params({})


def test_relative_sensitivity_of_linear_and_quadratic_errors():
    q = np.linspace(0, 0.02, 11)
    S_lin = relative_sensitivity(q, 3.0 * q)
    assert np.isnan(S_lin[0]) and np.allclose(S_lin[1:], 1.0)
    # backward differences of F = q^2: ((q_i^2 - q_{i-1}^2) / q_i^2) / ((q_i - q_{i-1}) / q_i)
    S_sq = relative_sensitivity(q, q ** 2)
    assert np.allclose(S_sq[1:], (q[1:] + q[:-1]) / q[1:])


def test_pybullet_quaternion_conversion_matches_scipy():
    from tracking.geometry.rotations import so3_exp, so3_log
    from tracking.geometry.se3 import quat_from_R, quat_xyzw_from_R

    R = Rotation.random(5, random_state=8)
    for r in R:
        xyzw = np.array(quat_xyzw_from_R(r.as_matrix()))
        assert np.allclose(Rotation.from_quat(xyzw).as_matrix(), r.as_matrix(), atol=1e-12)
        assert np.allclose(so3_exp(so3_log(r.as_matrix())), r.as_matrix(), atol=1e-9)
        q = quat_from_R(r.as_matrix())
        assert np.allclose(Rotation.from_quat(q, scalar_first=True).as_matrix(), r.as_matrix(), atol=1e-9)


def test_encoder_extrapolation_follows_a_revolute_joint_across_pi():
    from tracking.optical.tracker import extrapolated_joints

    # joint 0 turns +0.02 rad per 15 ms through pi (read as 3.13 then -3.1332); joint 1 is a
    # length (m), joint 2 turns the other way through -pi
    q0 = np.array([3.13, 0.297, -3.13])
    q1 = np.array([3.15 - 2 * np.pi, 0.298, -3.15 + 2 * np.pi])
    q = extrapolated_joints(0.0, q0, 0.015, q1, 0.0225)
    np.testing.assert_allclose(q, q1 + np.array([0.01, 0.0005, -0.01]), atol=1e-12)
