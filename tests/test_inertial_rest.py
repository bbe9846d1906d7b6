"""Rest-aware inertial tracking (issue 15): the arm at rest or barely excited, the heading
held through it, its uncertainty, and re-acquisition (``tracking.inertial.rest``)."""
import math

import numpy as np
import pytest

from tracking.evaluation import metrics as M
from tracking.inertial.heading import DEFAULT, Verdict, WindowResult
from tracking.inertial.hinge import hinge_axis_in_I, hinge_heading
from tracking.inertial.rest import (BiasDrift, RestParams, RestState, arm_at_rest, heading_sigma, held_growth,
                                    vertical_in_sensor)
from tracking.inertial.tracker import DEFAULT_PARAMS, InertialParams, InertialTracker
from tracking.sim.profiles import fidget_profile, rest_profile
from tracking.sim.source import SimulatedSource
from tracking.state import FLAG_MESSAGES

# the tracker as it was: no rest handling, no windows from small movements
UNAWARE = InertialParams(heading=DEFAULT.with_(still_motion_acc=math.inf), rest=RestParams(follow_bias=False))
# the rest rule from the IMU alone: the offset held, no heading reference from the robot
IMU_ONLY = InertialParams(rest=RestParams(hinge=None))


def test_rest_detection_from_the_gyroscope_and_the_robot():
    rng = np.random.default_rng(0)
    p = RestParams()
    gyr = np.deg2rad(0.8) + rng.normal(0, np.deg2rad(0.5), (200, 3))  # bias + noise, 2 s at 100 Hz
    elbow = np.array([0.1, 0.3, 0.9]) + rng.normal(0, 0.008, (50, 3))  # rope oscillation, 2 s at 25 Hz
    assert arm_at_rest(gyr, elbow, p)
    assert not arm_at_rest(gyr + np.deg2rad(8.0), elbow, p)  # turning at 8 deg/s
    moving = elbow + np.linspace(0, 0.1, 50)[:, None] * np.array([1.0, 0.0, 0.0])  # 5 cm/s
    assert not arm_at_rest(gyr, moving, p)
    assert heading_sigma(p, 100.0, 3.0) == pytest.approx(math.radians(p.sigma0_deg + 0.02 * 100 + 3.0))
    # held: the uncertainty grows at VQF's bias uncertainty, at least at sigma_hold_dps
    assert held_growth(p, 10.0, math.radians(0.04)) == pytest.approx(0.4)
    assert held_growth(p, 10.0, math.radians(0.001)) == pytest.approx(10.0 * p.sigma_hold_dps)
    with pytest.raises(ValueError, match="RestParams.trust_deg"):
        RestParams(trust_deg=-1.0)


def test_bias_drift_integrates_the_vertical_part_of_the_bias_change():
    q = np.tile([1.0, 0.0, 0.0, 0.0], (101, 1))  # sensor z up
    assert np.allclose(vertical_in_sensor(q[0]), [0, 0, 1])
    tilted = np.array([math.cos(0.25 * math.pi), math.sin(0.25 * math.pi), 0.0, 0.0])  # 90 deg about x
    assert np.allclose(vertical_in_sensor(tilted), [0, 1, 0])
    d = BiasDrift()
    t = np.linspace(0.0, 1.0, 101)
    c = d.start(t, q, np.zeros(3), np.array([0.3, 0.0, 0.01]))  # the bias estimate ramps to +0.01 rad/s on z
    assert c[-1] == pytest.approx(0.005, rel=0.02) and d.value == c[-1]  # integral of a ramp
    d.update(2.0, q[0], np.array([0.0, 0.0, 0.01]))
    assert d.value == pytest.approx(0.025, rel=0.01)
    d.update(1.0, tilted, np.array([0.0, 0.0, 0.01]))  # the bias change is horizontal now
    assert d.value == pytest.approx(0.025, rel=0.01)


class _Line:
    """What RestState reads of the heading estimator: converged, its line's offset (rad)."""

    converged = defined = True
    extension_s = rate = 0.0

    def __init__(self, delta: float):
        self.delta = delta

    def offset(self, t: float) -> float:
        return self.delta


class _Vqf:
    bias_sigma = math.radians(0.01)  # rad/s


def _move(st, t0: float, n: int, x_C, z_I, line, p: RestParams) -> float:
    """n states of motion at 25 Hz from t0 on, a window accepted every 4 s with its reference
    time 10 s back (k learns from the states a window covers). Returns the last time."""
    t = t0
    for k in range(n):
        t = t0 + 0.04 * k
        st.t_accepted = t
        st.hinge_step(t, 0.04, False, x_C, z_I, _Vqf(), line, p)
        if k % 100 == 99:
            st.after_window(WindowResult(t, Verdict.ACCEPTED, estimate=line.offset(t - 10.0), t_ref=t - 10.0,
                                         converged=True), line, np.zeros(3), p)
    return t


def test_the_heading_s_uncertainty_is_larger_early_after_convergence():
    p, st, line = RestParams(), RestState(), _Line(0.2)
    st.after_window(WindowResult(20.0, Verdict.ACCEPTED, converged=True), line, np.zeros(3), p)
    assert math.degrees(st.sigma(20.0, p)) == pytest.approx(p.sigma_early_deg)  # just converged
    st.after_window(WindowResult(20.0 + p.early_s, Verdict.ACCEPTED, converged=True), line, np.zeros(3), p)
    assert math.degrees(st.sigma(20.0 + p.early_s, p)) == pytest.approx(p.sigma0_deg)  # settled
    assert p.sigma0_deg < p.sigma_early_deg


def test_when_the_rest_is_detected_the_hinge_reference_rewinds_to_its_start():
    from tests.test_inertial_hinge import arm  # the analytic arm on the table

    p = RestParams()
    x_C, q = arm(0.3, 0.1, 1.3)
    z_I = hinge_axis_in_I(q)
    errs = []
    for rewind in (False, True):
        st = RestState()
        t = _move(st, 20.0, 1500, x_C, z_I, _Line(0.3), p)  # a minute of motion at the true offset, settled
        # the rest test's window: 2 s of still samples before the detection (else this one only)
        st.recent.extend((t + 0.04 * j, x_C, z_I) for j in range(1 if rewind else 56, 57))
        # detected with the line 3 deg off: the first state at rest
        st.hinge_step(t + 2.24, 0.04, True, x_C, z_I, _Vqf(), _Line(0.3 + math.radians(3.0)), p)
        errs.append(math.degrees(st.hold_delta - 0.3))
        beta = st.hinge.beta_sigma()
    # the filter's level: the prior's 3 deg enter with the share the prior is trusted with
    mix = 3.0 * beta ** 2 / (beta ** 2 + math.radians(p.sigma0_deg) ** 2)
    assert errs[1] == pytest.approx(mix, abs=0.35), (errs, mix)  # the window's samples took it there at once
    assert errs[0] > errs[1] + 0.8  # one sample alone: still near the prior


def test_a_hinge_disagreeing_with_the_heading_in_motion_raises_its_uncertainty():
    from tests.test_inertial_hinge import arm

    p = RestParams()
    x_C, q = arm(0.3, 0.1, 1.3)
    z_I = hinge_axis_in_I(q)
    st = RestState()
    t = _move(st, 20.0, 1500, x_C, z_I, _Line(0.3), p)  # a minute of motion at the true offset: k learned, the hinge agrees
    assert math.degrees(st.sigma(t, p)) == pytest.approx(p.sigma0_deg)
    for k in range(250):  # 10 s with the windows' offset 6 deg off (and claimed 1.5 deg)
        t += 0.04
        st.t_accepted = t
        st.hinge_step(t, 0.04, False, x_C, z_I, _Vqf(), _Line(0.3 + math.radians(6.0)), p)
    # Eq. H7: what k's uncertainty leaves of the disagreement (no window meanwhile: k did not learn)
    d = hinge_heading(x_C, z_I, st.hinge.k, 0.3 + math.radians(6.0))[0] - (0.3 + math.radians(6.0))
    unexplained = math.sqrt(d ** 2 - st.hinge.beta_sigma() ** 2)
    assert st.sigma(t, p, checked=True) == pytest.approx(unexplained, rel=0.1)
    assert math.degrees(st.sigma(t, p, checked=True)) > 4.0
    # the check weights the rest filter's start only: the published uncertainty is the calibrated one
    assert math.degrees(st.sigma(t, p)) == pytest.approx(p.sigma0_deg)


def test_k_is_learned_from_the_windows_line_not_from_the_offset_extrapolated_then():
    from tests.test_inertial_hinge import arm

    class _Extrapolated(_Line):
        """The line right where windows cover it (t <= t_fit), 3 deg off beyond (extrapolated)."""

        t_fit = -math.inf

        def offset(self, t: float) -> float:
            return self.delta if t <= self.t_fit else self.delta + math.radians(3.0)

    p = RestParams()
    x_C, q = arm(0.3, 0.1, 1.3)
    z_I = hinge_axis_in_I(q)
    st, line = RestState(), _Extrapolated(0.3)
    for k in range(1500):  # a minute of motion; every 4 s a window refers to 10 s back
        t = 20.0 + 0.04 * k
        st.hinge_step(t, 0.04, False, x_C, z_I, _Vqf(), line, p)
        if k % 100 == 99:
            line.t_fit = t - 10.0
            st.after_window(WindowResult(t, Verdict.ACCEPTED, estimate=0.3, t_ref=t - 10.0, converged=True),
                            line, np.zeros(3), p)
    assert st.hinge.ready
    # the hinge's level is the windows' (0.3), not the 3 deg the offset applied was off then
    assert math.degrees(hinge_heading(x_C, z_I, st.hinge.k, 0.3)[0] - 0.3) == pytest.approx(0.0, abs=0.05)
    assert all(ts > line.t_fit for ts, *_ in st.pending)  # the states no window covers yet wait


def _run(profile, subject, seed, params):
    src = SimulatedSource(subject, profile, seed=seed)
    samples = list(src)
    tr = InertialTracker(src.info, params=params, diagnostics=True)
    states = [st for s in samples if (st := tr.push(s)) is not None]
    d = tr.diag.arrays()
    true = M.true_heading_offset(src.truth.interpolate(d["t"], "sensor_quat"), d["quat"])
    return tr, states, d, np.rad2deg(np.abs(M.angle_error(d["offset"], true))), np.rad2deg(np.unwrap(true))


@pytest.mark.parametrize("subject,seed", [("S1", 0), ("S3", 1)])
@pytest.mark.slow
def test_the_heading_is_held_through_a_rest_and_the_drift_line_restarts_after_it(subject, seed):
    prof = rest_profile(60.0, before_s=40.0, after_s=30.0)  # rest 40-100 s
    tr, states, d, err, true = _run(prof, subject, seed, IMU_ONLY)
    rest = (d["t"] > 42) & (d["t"] < 99)
    assert d["rest"][rest].mean() > 0.9
    assert all("at_rest" in s.flags for s in states if 45 < s.t < 98)
    assert "at_rest" in FLAG_MESSAGES and "low_excitation" in FLAG_MESSAGES
    held = rest & (d["t"] > 65)  # VQF has detected rest by then (its 2-deg/s threshold includes the bias)
    offset = np.rad2deg(np.unwrap(d["offset"][held]))
    assert np.ptp(offset) < 0.5  # held, not extrapolated ...
    assert np.ptp(true[held]) < 4.0  # ... as the frame hardly drifts while VQF estimates the bias at rest
    assert err[rest].max() < 5.5
    assert np.degrees(d["sigma"][held]).max() < RestParams().trust_deg  # a minute's rest stays trusted
    _, _, d0, err0, _ = _run(prof, subject, seed, UNAWARE)
    assert err0[rest].max() > err[rest].max() + 1.0  # the drift line went on for 30 s, then held
    # re-acquired within two heading updates of the motion's return, and accurate after
    back = (d["t"] > 110) & (d["t"] < 130)
    assert err[back].max() < 4.0
    assert any(w.verdict == "accepted" and 100.0 < w.t <= 109.0 for w in tr.windows)


@pytest.mark.slow
def test_at_rest_the_robot_s_elbow_hinge_keeps_the_heading_where_the_imu_alone_drifts():
    prof = rest_profile(60.0, before_s=60.0, after_s=30.0)  # rest 60-120 s
    worse = 0
    for subject, seed in (("S2", 0), ("S4", 1)):  # held from the IMU alone: 8.6 and 8.2 deg off
        tr, states, d, err, true = _run(prof, subject, seed, DEFAULT_PARAMS)
        _, _, _, err0, _ = _run(prof, subject, seed, IMU_ONLY)
        rest = (d["t"] > 60) & (d["t"] < 120)
        # S2 seed 0: the heading in motion is 3 deg off through the 20 s k is learned from, and the
        # prior with it, so the level is (4.2 deg at most; 3.4 when k took in the first seconds
        # after convergence, off the other way, at a weight the heading did not deserve)
        assert err[rest].max() < 4.5 and np.median(err[rest]) < 2.5
        worse += err0[rest].max() > err[rest].max() + 3.0
        held = rest & (d["t"] > 65)
        assert np.ptp(np.rad2deg(np.unwrap(d["offset"][held]))) > 0.5  # followed, not held
        assert np.degrees(d["sigma"][held]).max() < 2.0  # and trusted: it is measured
        back = (d["t"] > 130) & (d["t"] < 150)
        assert err[back].max() < 4.0
    assert worse == 2


@pytest.mark.slow
def test_five_minutes_of_small_movements_keep_the_heading_right():
    for subject, seed in (("S1", 0), ("S3", 1)):
        _, states, d, err, _ = _run(fidget_profile(300.0), subject, seed, DEFAULT_PARAMS)
        _, _, _, err0, _ = _run(fidget_profile(300.0), subject, seed, UNAWARE)
        sel = (d["t"] > 60) & (d["t"] < 360)
        assert err[sel].max() < 7.0 and np.median(err[sel]) < 1.5
        assert err0[sel].max() > 12.0  # held or extrapolated blindly, it wandered off
        assert not any("heading_uncertain" in s.flags for s in states)


def test_a_heading_not_trusted_any_more_is_flagged_and_not_usable():
    # held from the IMU alone, trusted for part of the rest only (rest 40-100 s)
    params = InertialParams(rest=RestParams(trust_deg=1.15, sigma0_deg=1.0, sigma_early_deg=1.0, hinge=None))
    _, states, d, _, _ = _run(rest_profile(60.0, before_s=40.0, after_s=30.0), "S1", 0, params)
    flagged = [s for s in states if "heading_uncertain" in s.flags]
    assert flagged and all(not s.usable for s in flagged)
    assert all(s.shoulder is not None for s in flagged if "rope_slack" not in s.flags)  # shown
    assert min(s.t for s in flagged) > 42.0 and max(s.t for s in flagged) < 112.0
    assert "heading_uncertain" in FLAG_MESSAGES
