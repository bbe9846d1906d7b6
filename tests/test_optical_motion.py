"""The optical tracker on recorded motion: the shoulder camera aimed at the recorded acromion
marker, and the session's functional GH-centre calibration.

Ground truth is analytic (rigid poses about a known centre) or geometric (the marker's
projection into the camera, from the simulation's truth)."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests.test_mocap import _synthetic
from tracking.geometry.se3 import make_T
from tracking.optical.system_calibration import functional_joint_centre
from tracking.sim.mocap.recorded_motion import MotionOptions, load_recorded_motion


def _relative_poses(c0, c1, rotvecs):
    """T_m1^m0 (n, 4, 4) of segments sharing the centre c0 (m0 frame) = c1 (m1 frame)."""
    R = Rotation.from_rotvec(rotvecs).as_matrix()
    return make_T(R, c0 - np.einsum("nij,j->ni", R, c1))


def test_functional_fit_with_a_prior_takes_the_excited_directions_from_the_data():
    c0, c1 = np.array([0.01, -0.02, -0.06]), np.array([0.0, -0.05, -0.23])
    a = np.linspace(0.0, 1.2, 200)
    one_axis = np.outer(a, [0.0, 1.0, 0.0])  # rotation about m0's y only (a forward reach)
    T = _relative_poses(c0, c1, one_axis)
    with pytest.raises(ValueError, match="ill-conditioned"):
        functional_joint_centre(T)
    prior0, prior1 = c0 + [0.02, 0.015, -0.01], c1 + [0.0, 0.015, 0.0]  # both wrong by 15 mm along y
    f0, f1, res = functional_joint_centre(T, prior=(prior0, prior1))
    # x and z are excited by the rotation about y: recovered; y (along the axis) from the prior
    np.testing.assert_allclose(f0[[0, 2]], c0[[0, 2]], atol=2e-4)
    assert f0[1] == pytest.approx(prior0[1], abs=1e-3)
    assert res < 1e-3
    # rotation about two axes: the whole centre from the data, whatever the prior
    two_axes = np.stack([0.3 * np.sin(3 * a), a, 0.2 * np.cos(2 * a)], -1)
    f0, f1, res = functional_joint_centre(_relative_poses(c0, c1, two_axes), prior=(prior0, prior1))
    np.testing.assert_allclose(f0, c0, atol=5e-4)
    np.testing.assert_allclose(f1, c1, atol=5e-4)


def test_recorded_acromion_sets_the_subject_and_r0_sees_m0(tmp_path):
    # an acromion cluster 3 cm medial and 1 cm in front of the GH centre (the body model
    # puts the acromion 2.5 cm lateral): the camera aimed at the model's would miss it
    from tracking.sim.mocap.sources import recorded_exoskeleton_source

    offset = np.array([-0.03, 0.01, 0.045])
    truth = _synthetic(tmp_path, acromion=offset)
    files = [truth["folder"] / "S01FR1.csv"]
    opts = MotionOptions(cutoff_hz=15.0, lead_in_s=1.0, tail_s=0.5)
    motion = load_recorded_motion(files, options=opts)
    s = motion.subject
    kin = motion.evaluate(np.zeros(1))
    np.testing.assert_allclose([s.acromion_lateral, s.acromion_forward, s.acromion_offset],
                               kin.acromion[0] - kin.shoulder[0], atol=1e-9)
    np.testing.assert_allclose([s.acromion_lateral, s.acromion_forward, s.acromion_offset], offset, atol=3e-3)
    src = recorded_exoskeleton_source(files, options=opts)
    try:
        seen = src.renderer.markers_in_view()["m0"]
        lead_in = src.truth.t < opts.lead_in_s
        assert seen[lead_in].all() and seen.mean() > 0.9
    finally:
        src.close()



def test_a_recorded_acromion_far_medial_of_the_gh_centre_is_accepted(tmp_path):
    # ADL001's left acromion cluster sits 4.0 cm medial of its functional GH centre; the
    # Subject's range once stopped at 4 cm and refused the left arm's session
    offset = np.array([-0.05, 0.0, 0.04])
    truth = _synthetic(tmp_path, acromion=offset)
    s = load_recorded_motion([truth["folder"] / "S01FR1.csv"], options=MotionOptions(cutoff_hz=15.0)).subject
    assert s.acromion_lateral == pytest.approx(-0.05, abs=3e-3)


@pytest.mark.slow
def test_session_calibration_fits_the_recorded_gh_centre_in_m0(tmp_path):
    # end to end: the synthetic arm rendered in the exoskeleton, the camera mounts calibrated
    # on the fixture, then the GH centre fitted to the improved tracker's m0/m1 poses; the
    # truth (the GH centre in the true m0 frame, fixed in the girdle) only checks the result
    from dataclasses import replace

    from tracking.evaluation.optical.motion import session_gh_calibration
    from tracking.geometry.optical_calibration import OpticalCalibration
    from tracking.geometry.se3 import inv_T
    from tracking.sim.mocap.sources import recorded_exoskeleton_source

    truth = _synthetic(tmp_path, acromion=np.array([-0.03, 0.01, 0.045]), seconds=3.0)
    opts = MotionOptions(cutoff_hz=15.0, lead_in_s=1.0, tail_s=0.5)
    src = recorded_exoskeleton_source([truth["folder"] / "S01FR1.csv"], options=opts)
    # the body model's T_G^m0 is 2-3 cm off a recorded person's (docs/real-motion.md); this
    # synthetic girdle is neutral, so the design is put 15 mm off for the fit to correct
    design = OpticalCalibration.from_params(src.info.params)
    T_G = design.T_G_m0.copy()
    T_G[:3, 3] += [0.009, -0.006, 0.01]
    src.info = replace(src.info, params={**src.info.params, **design.with_(T_G_m0=T_G).to_params()})
    try:
        cal, report = session_gh_calibration(src, src.truth.cycles[0].t_end)
        gh_in_m0 = (inv_T(src.truth.markers["m0"]) @ src.truth.joints["G"])[:, :3, 3]
    finally:
        src.close()
    assert np.ptp(gh_in_m0, axis=0).max() < 1e-6  # fixed in m0: one true value
    error = np.linalg.norm(cal.T_G_m0[:3, 3] - gh_in_m0[0])
    assert report.design_error_mm == pytest.approx(1e3 * np.linalg.norm(T_G[:3, 3] - gh_in_m0[0]), rel=1e-6)
    assert report.frames > 100 and report.design_error_mm > 14 and error < 1.5e-3
    assert report.error_mm == pytest.approx(1e3 * error, rel=1e-6)
    assert all(m.mount_error_mm < 0.5 for m in report.mounts.values())
