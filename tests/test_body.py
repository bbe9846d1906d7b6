"""PyBullet holds the same bodies as the numpy kinematics (game.avatar_body)."""
import numpy as np
import pytest

from game.avatar_body import PatientBody, body_urdf, path_segments
from tracking.sim.patient import make_patient_motion
from tracking.body.subject import load_subject


@pytest.mark.parametrize("side", ["right", "left"])
def test_pybullet_link_poses_equal_numpy_kinematics(side):
    subject = load_subject("S4", arm_side=side)
    m = make_patient_motion(subject, "paper", "rectangle", seed=2)
    body = PatientBody(subject, m.placement)
    try:
        t = np.array([0.0, 7.3, 120.9, 250.4, 330.0, 470.2])
        k = m.evaluate(t)
        for i in range(len(t)):
            body.pose(k, i)
            got = body.link_positions()
            for name in ("shoulder", "elbow", "wrist", "hand", "acromion"):
                err = np.linalg.norm(got[name] - getattr(k, name)[i])
                assert err < 1e-3, (side, t[i], name, err)
            _, ra = body.link_frame("gh")
            _, rh = body.link_frame("wrist_deviation")
            _, rt = body.link_frame("trunk_axial")
            assert np.abs(ra - k.upper_arm_rot[i]).max() < 1e-6
            assert np.abs(rh - k.hand_rot[i]).max() < 1e-6
            assert np.abs(rt - k.trunk_rot[i]).max() < 1e-6
    finally:
        body.close()


def test_scene_renders_patient_suitcase_and_path():
    subject = load_subject("S2")
    m = make_patient_motion(subject, "proper", "rectangle", seed=0, duration=20.0)
    body = PatientBody(subject, m.placement)
    try:
        body.pose(m.evaluate(np.array([5.0])))
        img = body.render(160, 120)
        assert img.shape == (120, 160, 3) and img.dtype == np.uint8
        # suitcase brown and path yellow are visible from the default camera
        r, g, b = (img[..., c].astype(int) for c in range(3))
        brown = (abs(r - 115) < 30) & (abs(g - 69) < 30) & (b < 60)
        yellow = (r > 200) & (g > 170) & (b < 80)
        assert brown.sum() > 30 and yellow.sum() > 3
    finally:
        body.close()


def test_urdf_and_path_segments():
    text = body_urdf(load_subject("S1"))
    assert text.count("<joint ") == 12 and 'type="spherical"' in text
    pts = np.array([[0, 0, 0], [0.1, 0, 0], [0.1, 0.2, 0]], dtype=float)
    centres, sizes, yaws = path_segments(pts, z=0.5)
    np.testing.assert_allclose(centres, [[0.05, 0, 0.5], [0.1, 0.1, 0.5]])
    np.testing.assert_allclose(sizes[:, 0], [0.1 + 0.008, 0.2 + 0.008])
    np.testing.assert_allclose(yaws, [0.0, np.pi / 2])
