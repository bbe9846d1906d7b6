"""Recovering from sensor faults: the IMU gap bridged with the heading kept (re-anchoring),
stray time stamps, rope slack; the pure pieces against analytic cases."""
import math
from dataclasses import replace

import numpy as np
import pytest

from tracking.evaluation import metrics as M
from tracking.geometry.rotations import quat_from_yaw, quat_rotate
from tracking.stream_guard import JumpConfirmation
from tracking.inertial.heading import HeadingEstimator, HeadingParams, Solver, Verdict
from tracking.inertial.reanchor import (best_yaw, inclination_quat, predict_shoulder, reanchored_quat,
                                        upper_arm_axis)
from tracking.inertial.slack import RopeSlackDetector
from tracking.sources.faults import Fault, FaultySource
from tracking.tracker_config import TrackerConfig


# -- pure pieces ----------------------------------------------------------------------

def _rand_quat(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def test_inclination_quat_puts_the_specific_force_on_z_with_no_heading():
    rng = np.random.default_rng(0)
    for _ in range(20):
        a = rng.normal(size=3) * 5
        q = inclination_quat(a)
        np.testing.assert_allclose(quat_rotate(q, a), [0, 0, np.linalg.norm(a)], atol=1e-9)
    np.testing.assert_allclose(inclination_quat([0, 0, 9.81]), [1, 0, 0, 0])
    np.testing.assert_allclose(abs(quat_rotate(inclination_quat([0, 0, -9.81]), [0, 0, -1.0])), [0, 0, 1.0], atol=1e-12)
    with pytest.raises(ValueError, match="finite non-zero"):
        inclination_quat([0, 0, 0])


def test_best_yaw_of_a_z_rotation_is_its_angle():
    for a in (-3.0, -0.4, 0.0, 1.2, 3.1):
        c, s = math.cos(a), math.sin(a)
        assert best_yaw(np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])) == pytest.approx(a)


@pytest.mark.parametrize("with_forearm", [False, True])
def test_reanchored_quat_recovers_the_true_sensor_orientation(with_forearm):
    """Exact inputs (gravity-only specific force, true arm axis): q_IS is recovered exactly,
    from the humerus axis alone or, arm near vertical, with the forearm."""
    rng = np.random.default_rng(1)
    for _ in range(20):
        q_IS = _rand_quat(rng)
        delta = rng.uniform(-math.pi, math.pi)
        acc_S = quat_rotate(q_IS * [1, -1, -1, -1], [0, 0, 9.81])  # gravity seen by the sensor
        x_R = quat_rotate(quat_from_yaw(delta), quat_rotate(q_IS, [1.0, 0, 0]))
        y_R = quat_rotate(quat_from_yaw(delta), quat_rotate(q_IS, [0, 1.0, 0]))
        forearm = 0.5 * x_R + 0.8 * y_R  # in the x-y plane of A, elbow bent: z_A = x_A x x_C
        horizontal = math.hypot(x_R[0], x_R[1]) > 0.3
        q = reanchored_quat(acc_S, x_R, delta, None, forearm if with_forearm else None)
        if not horizontal and not with_forearm:
            assert q is None or math.hypot(x_R[0], x_R[1]) >= math.sin(math.radians(15))
            continue
        assert q is not None
        assert min(np.abs(q - q_IS).max(), np.abs(q + q_IS).max()) < 1e-9


def test_upper_arm_axis_and_shoulder_prediction():
    np.testing.assert_allclose(upper_arm_axis([0.3, 0, 1.0], [0, 0, 1.0]), [1, 0, 0])
    assert upper_arm_axis([0, 0, 1.0], [0, 0, 1.0]) is None
    rng = np.random.default_rng(2)
    e = rng.normal(0, 0.1, (200, 3))
    K = np.array([[0.3, 0, 0], [0, 0.2, 0], [0, 0, 0.0]])
    s = np.array([0, -0.3, 1.1]) + e @ K
    e_now = np.array([0.15, -0.05, 0.02])
    np.testing.assert_allclose(predict_shoulder(e, s, e_now, ridge_m=1e-6), [0, -0.3, 1.1] + e_now @ K, atol=1e-9)
    still = np.tile([0.2, 0.1, 1.0], (50, 1))
    np.testing.assert_allclose(predict_shoulder(still, np.tile([0, -0.3, 1.1], (50, 1)), e_now), [0, -0.3, 1.1])
    with pytest.raises(ValueError, match="equal shape"):
        predict_shoulder(e, s[:3], e_now)


def test_jump_confirmation_rejects_strays_and_confirms_a_lasting_jump():
    j = JumpConfirmation(jump_s=5.0, confirm_s=0.5, forget_after=3)
    assert not any(j.jumped(100.0 + 0.01 * k) for k in range(10))  # 0.09 s of a jumped clock: strays
    for _ in range(3):
        j.normal()
    assert not j.pending  # forgotten
    results = [j.jumped(200.0 + 0.01 * k) for k in range(60)]
    assert results.index(True) == 50 and sum(results) == 1  # confirmed after 0.5 s of its own time


def test_rope_slack_detector_flags_bursts_not_noise_and_accepts_a_lasting_change():
    rng = np.random.default_rng(3)
    det = RopeSlackDetector()
    prox = np.zeros(3)
    t = np.arange(0, 20, 0.04)
    d = 0.18 + rng.normal(0, 0.002, len(t))
    burst = (t >= 8) & (t < 8.5)
    d[burst] += 0.03
    d[t >= 12] += 0.05  # re-strapped: a lasting change
    flags = np.array([det.check(tk, np.array([dk, 0, 0]), prox) for tk, dk in zip(t, d)])
    assert flags[burst].all()
    assert not flags[(t < 8) | ((t >= 8.5) & (t < 12))].any()
    assert flags[(t >= 12) & (t < 16.9)].all() and not flags[t >= 17.5].any()


def _circle_window(t, delta):
    """Robot joint positions on a 0.1-m circle and the matching accelerations (R and I)."""
    w = 2 * math.pi / 4.0
    pos = np.column_stack([0.1 * np.cos(w * t), 0.1 * np.sin(w * t), np.zeros_like(t)])
    p = -w * w * pos
    a = quat_rotate(quat_from_yaw(-delta), p)  # a_I = Rz(-delta) p_R
    return pos, p, a


@pytest.mark.parametrize("rebase", [False, True])
def test_heading_rebase_absorbs_a_step_that_would_be_an_outlier(rebase):
    hp = HeadingParams(solver=Solver.CLOSED, window_s=8.0, first_window_s=8.0, sub_window_s=4.0, step_s=4.0,
                       converge_count=2, outlier_deg=10.0, reconverge_after=3)
    est = HeadingEstimator(hp, 25.0)
    t = np.arange(0, 60, 0.04)
    d0, d1 = 0.5, 0.5 + math.radians(20)
    for t_now in (8.0, 12.0, 16.0):
        m = t <= t_now
        pos, p, a = _circle_window(t[m], d0)
        est.update(t_now, t[m], a, p, pos)
    assert est.converged and est.offset(16.0) == pytest.approx(d0, abs=1e-6)
    if rebase:
        est.rebase()
    m = (t > 16.0) & (t <= 28.0)
    pos, p, a = _circle_window(t[m], d1)
    res = est.update(28.0, t[m], a, p, pos)
    if rebase:
        assert res.verdict == Verdict.ACCEPTED and est.converged and est.offset(28.0) == pytest.approx(d1, abs=1e-6)
    else:
        assert res.verdict == Verdict.OUTLIER and est.offset(28.0) == pytest.approx(d0, abs=1e-6)


# -- the tracker ------------------------------------------------------------------------

@pytest.fixture(scope="module")
def sim40():
    from tracking.sim.source import SimulatedSource

    return SimulatedSource("S1", "proper", seed=1, duration=40.0)


def _run(source, method="default", config=None, **options):
    from tracking.state import make_tracker

    tracker = make_tracker(source.info, config, method, **options)
    return tracker, [st for s in source if (st := tracker.push(s)) is not None]


@pytest.fixture(scope="module")
def sim46():
    from tracking.sim.source import SimulatedSource

    return SimulatedSource("S1", "proper", seed=1, duration=46.0)


def test_imu_stall_of_5_s_keeps_the_heading_and_is_ok_again_at_once(sim46):
    """Issue 6 acceptance: the status says so within 0.5 s of the silence and tracking
    resumes within 1 s of the return; here the heading is kept (re-anchored), so the state
    is OK with the first robot sample back, and its errors stay small."""
    tr, states = _run(FaultySource(sim46, [Fault("stall", "imu", 22.0, 27.0)]), diagnostics=True)
    assert any(s.status == "ok" for s in states if 20.0 <= s.t < 22.0)  # converged before the stall
    lost = [s.t for s in states if "imu_lost" in s.flags]
    assert lost and 22.0 < lost[0] <= 22.5
    assert not any(s.usable for s in states if 22.5 <= s.t < 27.0)  # nothing judged while blind
    back = [s for s in states if s.t >= 27.0 and "imu_lost" not in s.flags]
    assert back[0].t <= 27.1 and back[0].status == "ok" and back[0].shoulder is not None  # shown at once
    assert "heading_reestimating" in back[0].flags  # in the background
    # judged again only once a heading window after the gap is accepted: the re-anchored
    # shoulder is the one predicted from before the gap, which a lean in the gap would fool
    reestimating = [s for s in back if "heading_reestimating" in s.flags]
    assert not any(s.usable for s in reestimating)
    again = [s for s in back if s.usable]
    assert again and again[0].t > reestimating[0].t and "heading_reestimating" not in again[0].flags
    assert tr.gaps == [(pytest.approx(27.0, abs=0.02), pytest.approx(5.0, abs=0.02), "bridged")]
    after = [s for s in states if 27.0 <= s.t < 30.0]
    t = np.array([s.t for s in after])
    err = M.position_error(np.array([s.shoulder for s in after]), sim46.truth.interpolate(t, "shoulder"))
    assert np.median(err) < 0.03
    d = tr.diag.arrays()
    m = (d["t"] >= 27.0) & (d["t"] < 30.0)
    herr = M.angle_error(d["offset"][m], M.true_heading_offset(sim46.truth.interpolate(d["t"][m], "sensor_quat"),
                                                               d["quat"][m]))
    assert np.degrees(np.median(herr)) < 6.0


def test_a_gap_longer_than_the_bridge_starts_the_heading_afresh(sim40):
    config = replace(TrackerConfig.from_source(sim40.info), bridge_gap_s=3.0)
    tr, states = _run(FaultySource(sim40, [Fault("stall", "imu", 22.0, 27.0)]), config=config)
    assert tr.gaps[0][2] == "restarted"
    back = [s for s in states if 27.0 <= s.t < 30.0]
    assert back and all(s.status == "converging" and "heading_reestimating" in s.flags for s in back)


def test_a_short_time_jump_is_a_stray_and_costs_no_heading(sim40):
    tr, states = _run(FaultySource(sim40, [Fault("time_jump", "imu", 22.0, 22.1, value=8.0)]))
    assert not tr.gaps and any("time_jump" in s.flags for s in states if 22.0 <= s.t < 23.0)
    assert all(s.status in ("ok", "degraded") for s in states if 21.0 <= s.t)  # never converging again


@pytest.mark.parametrize("method", ["default", "conventional"])
def test_rope_slack_bursts_are_rejected_for_the_elbow(sim40, method):
    bursts = [Fault("rope_slack", "robot", t0, t0 + 0.4, value=0.05, rope=k % 2)
              for k, t0 in enumerate((21.0, 25.0, 29.0, 33.0))]
    _, states = _run(FaultySource(sim40, bursts), method)
    in_burst = [s for s in states if any(f.start <= s.t < f.end for f in bursts)]
    rejected = [s for s in in_burst if s.elbow is None]
    assert len(rejected) >= 0.8 * len(in_burst) and all("rope_slack" in s.flags for s in in_burst)
    clean = [s for s in states if s.t > 20.0 and not any(f.start - 0.1 <= s.t < f.end + 0.1 for f in bursts)]
    assert sum(s.elbow is None for s in clean) <= 0.02 * len(clean)  # few false alarms on the noisy robot
    t = np.array([s.t for s in clean if s.elbow is not None])
    err = M.position_error(np.array([s.elbow for s in clean if s.elbow is not None]),
                           sim40.truth.interpolate(t, "elbow"))
    assert np.median(err) < 0.02


def test_imu_samples_refused_now_and_then_lose_no_rotation(sim46):
    """A tenth of the IMU samples refused (NaN) for 15 s: the orientation filter steps a
    fixed period per update, so the missed samples' rotation must be integrated, not lost;
    lost, the heading drifts by a tenth of every turn and the shoulder with it (the chaos
    test judged proper cycles compensatory so: python main.py chaos --seed 1 --only 38)."""
    faulty = FaultySource(sim46, [Fault("nan", "imu", 24.0, 39.0, probability=0.1)])
    _, states = _run(faulty)
    _, clean = _run(sim46)

    def shoulder_error(sts):
        late = [s for s in sts if 33.0 <= s.t < 39.0 and s.shoulder is not None]
        t = np.array([s.t for s in late])
        return np.median(M.position_error(np.array([s.shoulder for s in late]), sim46.truth.interpolate(t, "shoulder")))

    assert shoulder_error(states) < shoulder_error(clean) + 0.01  # within 1 cm of the undisturbed run
