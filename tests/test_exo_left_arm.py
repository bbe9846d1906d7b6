"""Either arm in the exoskeleton: the left device is the sagittal mirror image of the right
one (analytic), and a left-arm session tracks like a right-arm one."""
import numpy as np
import pytest

from tracking.geometry.exoskeleton_links import URDF_LEFT, urdf_path
from tracking.geometry.rotations import quat_to_matrix
from tracking.geometry.mirror import M4, mirror_angles_yxz, mirror_poses
from tracking.geometry.arm_frames import yxz_to_matrix
from tracking.optical.exo_kinematics import ExoKinematics
from tracking.optical.gh_angles import matrix_to_yxz
from tracking.sim.exoskeleton import CHAIN, CHAINS, JOINT_NAMES, fk, urdf_text


def _random_q(rng):
    q = rng.uniform(-1.5, 1.5, len(CHAIN))
    q[4], q[6] = 0.28, 0.2
    return q


def test_left_chain_is_the_mirror_image_of_the_right():
    """Every link frame of the left chain is M T M of the right one at the same joint
    values (M = diag(-1, 1, 1, 1)): positions x -> -x, a proper rotation."""
    rng = np.random.default_rng(4)
    q = np.stack([_random_q(rng) for _ in range(6)])
    right, left = fk(q, arm_side="right"), fk(q, arm_side="left")
    for link, T in right.items():
        assert np.allclose(left[link], M4 @ T @ M4, atol=1e-12), link
        assert np.allclose(np.linalg.det(left[link][:, :3, :3]), 1.0)
    # the table mirrored: origins x -> -x, revolute axes -M a, prismatic M a
    for r, l in zip(CHAINS["right"], CHAINS["left"]):
        assert l.origin == (-r.origin[0], r.origin[1], r.origin[2])
        sign = -1.0 if r.kind == "revolute" else 1.0
        assert np.allclose(l.axis, sign * np.array([-r.axis[0], r.axis[1], r.axis[2]]))


def test_shipped_left_urdf_is_generated_and_pybullet_agrees():
    assert URDF_LEFT.read_text() == urdf_text("left") and urdf_path("left") == URDF_LEFT
    base = np.array([-0.2, -0.05, 1.1])
    ek = ExoKinematics(JOINT_NAMES, base, URDF_LEFT)
    rng = np.random.default_rng(1)
    try:
        for _ in range(4):
            q = _random_q(rng)
            ref = fk(q[None], arm_side="left")
            got = ek.link_poses(q, ("l0", "l3", "l5", "l7", "l9"))
            for name, T in got.items():
                expect = ref[name][0].copy()
                expect[:3, 3] += base
                assert np.allclose(T, expect, atol=1e-6), name
    finally:
        ek.close()


def test_mirrored_rotation_has_the_angles_of_the_original():
    rng = np.random.default_rng(2)
    a = rng.uniform(-1.0, 1.0, (20, 3))
    R = yxz_to_matrix(a)
    mirrored = mirror_poses(np.concatenate([np.concatenate([R, np.zeros((20, 3, 1))], -1),
                                            np.tile([[[0, 0, 0, 1.0]]], (20, 1, 1))], 1))[:, :3, :3]
    assert np.allclose(mirror_angles_yxz(matrix_to_yxz(mirrored)), a, atol=1e-12)


def test_left_source_is_the_mirror_of_the_right_one():
    """The same dataset, subject and seed: the left truth's poses are M T M of the right's,
    the joint values and GH angles equal, the info says left."""
    from tracking.sim.exo_source import dataset_exo_source

    r = dataset_exo_source("SFE", samples=30, seed=2)
    l = dataset_exo_source("SFE", samples=30, seed=2, arm_side="left")
    try:
        assert l.info.arm_side == "left" and r.info.arm_side == "right"
        assert np.array_equal(l.encoders, r.encoders) and np.array_equal(l.truth.gh, r.truth.gh)
        for group in ("markers", "joints", "cameras"):
            for k, T in getattr(r.truth, group).items():
                assert np.allclose(getattr(l.truth, group)[k], M4 @ T @ M4, atol=1e-12), (group, k)
        assert np.allclose(l.truth.kin.shoulder, r.truth.kin.shoulder * [-1, 1, 1])
        assert l.truth.kin.shoulder[0, 0] < 0 < r.truth.kin.shoulder[0, 0]  # the patient's left
        assert np.allclose(l.design.exo_base, r.design.exo_base * [-1, 1, 1])
    finally:
        r.close()
        l.close()


def test_left_scripted_patient_plays_in_the_exoskeleton():
    """A left subject's scripted patient: its own kinematics are rendered (not the mirror's
    of another patient), the GH angles are the left convention's (equal to the mirror's)."""
    from tracking.sim.exo_source import exercise_exo_source
    from tracking.sim.truth import gh_angles_yxz

    src = exercise_exo_source("S1", "proper", "rectangle", seed=1, duration=2.0, arm_side="left")
    try:
        kin = src.motion.evaluate(src.truth.t)
        assert src.motion.arm_side == "left" and src.info.arm_side == "left"
        assert np.allclose(src.truth.kin.shoulder, kin.shoulder, atol=1e-12)
        assert np.allclose(src.truth.kin.upper_arm_rot, kin.upper_arm_rot, atol=1e-12)
        assert np.allclose(src.truth.gh, gh_angles_yxz(kin.scapula_rot, kin.upper_arm_rot, "left"), atol=1e-9)
    finally:
        src.close()


@pytest.mark.slow
@pytest.mark.parametrize("arm", ["right", "left"])
def test_session_tracks_within_the_goals_for_either_arm(arm):
    """The improved tracker on COMB (as-built camera mounts): arm position RMS < 2 mm and
    orientation RMS < 1 deg in the m0 frame (Eq. 10), GH angles within 3 deg, for both arms."""
    from tracking.optical.pose_chain import arm_errors, refer_to_acromion
    from tracking.sim.exo_source import dataset_exo_source
    from tracking.state import make_tracker

    src = dataset_exo_source("COMB", samples=200, seed=1, arm_side=arm)
    try:
        cal = src.design.with_(T_cam_link=dict(src.truth.cam_link))
        trk = make_tracker(src.info, calibration=cal, keep_history=True)
        for s in src:
            trk.push(s)
        tr, H = src.truth, trk.history
        idx = [i for i, h in enumerate(H) if h.T_arm_E is not None and h.gh is not None]
        assert len(idx) >= 150
        dp, da = arm_errors(refer_to_acromion(tr.markers["m0"][idx], tr.joints["arm"][idx]),
                            refer_to_acromion(np.stack([H[i].T_m0_E for i in idx]),
                                              np.stack([H[i].T_arm_E for i in idx])))
        gh = np.stack([H[i].gh for i in idx])
        assert np.sqrt(np.mean(dp ** 2)) < 2e-3 and np.degrees(np.sqrt(np.mean(da ** 2))) < 1.0
        assert np.degrees(np.max(np.abs(gh - tr.gh[idx]))) < 3.0
        st = trk.state
        assert st.usable and np.linalg.norm(st.shoulder - tr.kin.shoulder[-1]) < 3e-3
        # the published segment frame A follows the arm side's convention (a left A is M A diag(1, 1, -1))
        R_est = quat_to_matrix(st.upper_arm_quat)
        R_err = R_est @ tr.kin.upper_arm_rot[-1].T
        assert np.degrees(np.arccos(np.clip((np.trace(R_err) - 1) / 2, -1, 1))) < 3.0
        trk.close()
    finally:
        src.close()
