"""The Armeo-like exoskeleton: chain, URDF, PyBullet forward kinematics, cuff-following
posture and encoders."""
import numpy as np
import pytest

from tracking.geometry.exoskeleton_links import URDF
from tracking.optical.exo_kinematics import ExoKinematics
from tracking.sim.exoskeleton import (CHAIN, ENCODER_COUNTS, FREE, JOINT_NAMES, fit_exoskeleton, fk, follow_arm,
                                      quantise, upper_cuff_human, urdf_text)
from tracking.sim.optical_movements import movement, rest_kinematics
from tracking.body.subject import load_subject


@pytest.fixture(scope="module")
def fitted():
    s = load_subject("S1")
    rest = rest_kinematics(s)
    return s, rest, fit_exoskeleton(rest, s.upper_arm_length, s.forearm_length)


def test_shipped_urdf_is_generated_from_the_chain():
    assert URDF.read_text() == urdf_text()


def test_numpy_forward_kinematics_matches_pybullet_on_the_urdf(fitted):
    _, _, fit = fitted
    ek = ExoKinematics(JOINT_NAMES, fit.base)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(-1.0, 1.0, len(CHAIN))
        q[4], q[6] = 0.3, 0.2
        ref = fit.link_poses(q[None])
        got = ek.link_poses(q, ("l0", "l3", "l5", "l9"))
        for name, T in got.items():
            assert np.allclose(T, ref[name][0], atol=1e-6), name
    ek.close()


def test_fitting_posture_satisfies_the_cuffs_exactly(fitted):
    _, rest, fit = fitted
    q, res = follow_arm(fit, rest)
    assert res[0] < 1e-6 and np.allclose(q[0, [0, 1, 2, 3, 5]], 0.0, atol=1e-6)


def test_posture_follows_the_arm_but_its_angles_are_not_the_patients(fitted):
    s, _, fit = fitted
    t = np.arange(0, 6.0, 0.05)
    kin, gh = movement(s, "SFE", t)
    q, res = follow_arm(fit, kin)
    L = fit.link_poses(q)
    cuff_exo = (L["l5"] @ fit.T_ucuff)[:, :3, 3]
    gap = np.linalg.norm(cuff_exo - upper_cuff_human(kin)[:, :3, 3], axis=1)
    assert np.max(gap) < 0.04  # the strap holds within a few cm (it slides along the arm)
    # the flexion encoder tracks the GH flexion but not exactly (misaligned axes, girdle motion)
    err = np.degrees(q[:, 2] - gh[:, 0])
    assert np.corrcoef(q[:, 2], gh[:, 0])[0, 1] > 0.95 and np.max(np.abs(err)) > 1.0


@pytest.mark.slow  # ~10 s CPU: a few samples of this window need thousands of iterations
def test_posture_of_a_smooth_arm_is_smooth_and_does_not_depend_on_the_start(fitted):
    """COMB 14.5-17 s, 100 Hz: the arm's GH angles change by < 0.004 deg/sample^2 there;
    the posture solved to convergence must be as smooth and the same whether it starts from
    ``initial_guess`` or from the neighbouring sample's solution (as the camera frames'
    solve starts from the encoders'), and satisfy the cuffs at least as well as a fixed 12
    iterations (which left sh_abd1/sh_abd2 jumping by up to 7 deg/sample^2 here)."""
    s, _, fit = fitted
    t = np.arange(14.5, 17.0, 0.01)
    kin, _ = movement(s, "COMB", t)
    kin_later, _ = movement(s, "COMB", t + 0.004)
    q, res = follow_arm(fit, kin)
    with pytest.warns(RuntimeWarning, match="not converged in 12 iterations"):
        _, res12 = follow_arm(fit, kin, iterations=12)
    q_warm, _ = follow_arm(fit, kin_later, q_init=q)
    q_cold, _ = follow_arm(fit, kin_later)
    free = list(FREE)
    assert np.max(np.abs(np.degrees(np.diff(q[:, free], 2, axis=0)))) < 0.1
    assert np.max(np.abs(np.degrees(q_warm[:, free] - q_cold[:, free]))) < 0.05
    assert np.all(res <= res12 + 1e-9)


def test_a_large_residual_sample_is_solved_to_the_minimum_in_few_iterations(fitted):
    """COMB at 15.72, 16.00, 16.01 s: the cuffs leave a weighted residual norm of ~8 and the
    split of the two vertical joints is barely determined, where Gauss-Newton crawled and its
    damping underflowed (1e-2 deg short after 3000 iterations). The solve must reach, within
    40 iterations and without a not-converged warning, the minimum an independent optimiser
    finds (scipy's BFGS on the cost of the same residuals, from the initial guess)."""
    import warnings

    from scipy.optimize import minimize

    from tracking.sim.exoskeleton import cuff_residuals, forearm_cuff_human, initial_guess

    s, _, fit = fitted
    kin, _ = movement(s, "COMB", np.array([15.72, 16.0, 16.01]))
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        q, res = follow_arm(fit, kin, iterations=40)
    ucuff, fcuff, x0 = upper_cuff_human(kin), forearm_cuff_human(kin), initial_guess(kin)
    free = list(FREE)
    for n in range(len(kin.t)):
        def cost(x, n=n):
            qq = q[n:n + 1].copy()
            qq[0, free] = x
            r = cuff_residuals(fit, qq, ucuff[n:n + 1], fcuff[n:n + 1])[0]
            return r @ r

        ref = minimize(cost, x0[n], method="BFGS", options=dict(gtol=1e-10, maxiter=2000))
        assert res[n] > 5.0  # a large-residual sample
        assert res[n] ** 2 <= ref.fun + 1e-9
        assert np.max(np.abs(np.degrees(q[n, free] - ref.x))) < 1e-3


def test_a_sample_not_converged_is_reported(fitted):
    s, _, fit = fitted
    kin, _ = movement(s, "COMB", np.array([15.72, 16.0]))
    with pytest.warns(RuntimeWarning, match="2 of 2 samples not converged in 2 iterations"):
        follow_arm(fit, kin, iterations=2)


def test_encoders_are_quantised():
    q = np.array([[0.123456, 0.5, 1.0, -0.2, 0.30049, 0.1, 0.2, 0.0, 0.0]])
    out = quantise(q)
    step = 2 * np.pi / ENCODER_COUNTS
    assert np.allclose(out[0, 0] / step, np.round(out[0, 0] / step)) and abs(out[0, 0] - q[0, 0]) <= step / 2
    assert out[0, 4] == pytest.approx(0.300)


def test_forward_kinematics_of_the_first_joint_is_a_yaw():
    q = np.zeros((1, 9))
    q[0, 0] = np.pi / 2
    T = fk(q, upto="l2")["l2"][0]
    assert np.allclose(T[:3, 3], [0.0, 0.055, 0.0], atol=1e-12)  # l1's 5.5 cm arm turned to +y
