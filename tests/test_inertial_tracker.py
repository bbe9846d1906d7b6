"""The online inertial tracker: end to end against truth, status, flags and stream faults."""

import numpy as np
import pytest

from tracking.evaluation import metrics as M
from tracking.hal import ImuSample, RobotSample
from tracking.sim.analytic_arm import synthetic_session
from tracking.inertial.body_calibration import BodyCalibrationParams
from tracking.inertial.tracker import InertialParams, make_inertial_tracker, make_published_tracker
from tracking.state import CONVERGING, DEGRADED, OK, make_tracker
from tracking.tracker_config import TrackerConfig


@pytest.fixture(scope="module")
def session():
    return synthetic_session(70.0, seed=3, gyro_bias=(0.004, -0.006, 0.008), gyro_noise=0.005, acc_noise=0.05,
                             pos_noise=0.002)


def _run(tracker, samples):
    return [st for s in samples if (st := tracker.push(s)) is not None]


def test_synthetic_session_against_truth(session):
    info, samples, truth = session
    tr = make_tracker(info, None, "default", diagnostics=True)
    states = _run(tr, samples)
    assert len(states) == len(truth["t_robot"])  # one state per robot sample
    ok = np.array([s.status == OK for s in states])
    assert ok[-1] and not ok[0] and states[0].status == CONVERGING
    t_ok = states[int(np.argmax(ok))].t
    assert t_ok <= 30.0
    sh = np.array([s.shoulder for s, k in zip(states, ok) if k])
    err = M.position_error(sh, truth["shoulder"][ok])
    assert np.median(err) < 0.02
    d = tr.diag.arrays()
    qRS = np.stack([np.interp(d["t"], truth["t_imu"], truth["quat_RS"][:, k]) for k in range(4)], -1)
    herr = M.angle_error(d["offset"], M.true_heading_offset(qRS, d["quat"]))[ok]
    assert np.degrees(np.median(herr)) < 2.0
    # convergence progresses from 0 to 1
    conv = [s.convergence for s in states]
    assert conv[0] == 0.0 and conv[-1] == 1.0 and all(0.0 <= c <= 1.0 for c in conv)


def test_published_variant_converges_later(session):
    info, samples, _ = session
    tr = make_published_tracker(info, None)
    states = _run(tr, samples)
    t_ok = next(s.t for s in states if s.status == OK)
    assert t_ok >= 39.0


def test_invalid_samples_are_rejected_and_flagged(session):
    info, samples, _ = session
    tr2 = make_inertial_tracker(info)
    states = []
    for s in samples[:3000]:
        if isinstance(s, RobotSample) and abs(s.t - 12.0) < 0.03:
            s = RobotSample(s.t, s.wrist_cuff, s.proximal_cuff, np.array([np.inf, 0.0, 0.0]))
        if isinstance(s, ImuSample) and abs(s.t - 12.5) < 0.03:
            s = ImuSample(s.t, s.gyr, np.array([0.0, np.nan, 9.81]))
        st = tr2.push(s)
        if st is not None:
            states.append(st)
            assert all(np.isfinite(st.elbow)) and (st.shoulder is None or all(np.isfinite(st.shoulder)))
    near = [st for st in states if 12.0 < st.t < 13.0]
    assert near and all("invalid_sample" in st.flags for st in near)
    assert "invalid_sample" not in states[-1].flags


def test_lost_streams_time_jumps_and_reestimation(session):
    info, samples, truth = session
    tr = make_inertial_tracker(info)
    # IMU silent between 40 and 45 s; robot silent between 50 and 52 s
    kept = [s for s in samples if not (isinstance(s, ImuSample) and 40.0 < s.t < 45.0)
            and not (isinstance(s, RobotSample) and 50.0 < s.t < 52.0)]
    states = _run(tr, kept)
    during_imu = [s for s in states if 40.5 < s.t < 44.9]
    assert during_imu and all("imu_lost" in s.flags and s.status == DEGRADED and s.shoulder is None
                              for s in during_imu)
    # a 5-s gap is bridged: the heading is kept (re-anchored orientation), status OK at once,
    # re-estimated in the background
    after = [s for s in states if 45.0 < s.t < 49.0]
    assert after and all("heading_reestimating" in s.flags and s.status == OK for s in after)
    assert tr.gaps[0][2] == "bridged"
    sh_after = np.array([s.shoulder for s in after])
    assert np.median(M.position_error(sh_after, truth["shoulder"][np.isin(truth["t_robot"], [s.t for s in after])])) < 0.03
    during_robot = [s for s in states if 50.5 < s.t < 51.9]
    assert during_robot and all("robot_lost" in s.flags and s.elbow is None for s in during_robot)
    # about one state per robot period while the robot is lost (published on IMU samples)
    assert 30 <= len(during_robot) <= 40
    # the time running backwards: rejected and flagged
    st = tr.push(ImuSample(kept[-1].t - 1.0, np.zeros(3), np.array([0, 0, 9.81])))
    assert st is None and "time_jump" in tr.guard.flags(kept[-1].t)
    # a jump far ahead restarts the tracker
    last = kept[-1].t
    jumped = [st for s in samples[:400]
              if (st := tr.push(type(s)(**{f: getattr(s, f) for f in s.__slots__ if f != "t"}, t=s.t + last + 100.0)))]
    assert jumped and all(st.status == CONVERGING for st in jumped)
    assert "time_jump" in jumped[0].flags and "time_jump" not in jumped[-1].flags


def test_the_config_sets_the_lengths_and_the_source_the_defaults(session):
    info, samples, _ = session
    tr = make_inertial_tracker(info, TrackerConfig.from_source(info, upper_arm_length_m=0.33, sensor_to_elbow_m=0.12))
    assert tr.config.upper_arm_length_m == 0.33 and np.array_equal(tr.coeffs.p_E, [0.12, 0.0, 0.0])
    tr = make_inertial_tracker(info, None)
    assert tr.config.upper_arm_length_m == pytest.approx(0.30) and tr.config.sensor_to_elbow_m == pytest.approx(0.15)
    assert np.allclose(tr.nominal_shoulder, info.nominal_shoulder)
    # the shoulder is the elbow less l_A along the arm (Eq. 12): with the configured l_A kept, a
    # longer one moves it by the difference; estimated (the default), both approach the same l_A
    fixed = InertialParams(body=BodyCalibrationParams(enabled=False))
    for params, expected in ((fixed, 0.05), (InertialParams(), None)):
        short, long_ = (make_inertial_tracker(info, TrackerConfig.from_source(info, upper_arm_length_m=l_a), params=params)
                        for l_a in (0.28, 0.33))
        pairs = [(a, b) for s in samples[:4000] for a, b in [(short.push(s), long_.push(s))]
                 if a is not None and a.shoulder is not None]
        assert len(pairs) > 50
        for a, b in pairs[-5:]:
            d = np.linalg.norm(a.shoulder - b.shoulder)
            assert d == pytest.approx(expected, abs=1e-9) if expected else d < 0.015
        if expected is None:
            assert abs(short.body.length_m - long_.body.length_m) < 0.015 and short.body.st.accepted > 0


@pytest.mark.parametrize("profile", ["proper", "compensatory"])
@pytest.mark.slow
def test_simulated_patient_short_run_against_truth(profile):
    from tracking.inertial.conventional import make_conventional_tracker
    from tracking.sim.source import SimulatedSource

    src = SimulatedSource("S2", profile, seed=1, duration=75.0)
    samples = list(src)
    truth = src.truth
    tr = make_inertial_tracker(src.info, None, diagnostics=True)
    states = _run(tr, samples)
    conv = _run(make_conventional_tracker(src.info), samples)
    ok = np.array([s.status == OK for s in states])
    assert ok.sum() > 0.5 * len(ok)
    t = np.array([s.t for s in states])[ok]
    sh = np.array([s.shoulder for s, k in zip(states, ok) if k])
    err = M.position_error(sh, truth.interpolate(t, "shoulder"))
    ang = M.angle_error(np.array([s.elbow_angle for s, k in zip(states, ok) if k]), truth.interpolate(t, "elbow_angle"))
    assert np.median(err) < 0.025
    assert np.degrees(np.median(ang)) < 3.0
    d = tr.diag.arrays()
    herr = M.angle_error(d["offset"], M.true_heading_offset(truth.interpolate(d["t"], "sensor_quat"), d["quat"]))[ok]
    assert np.degrees(np.median(herr)) < 2.5
    tc = np.array([s.t for s in conv])
    cerr = M.position_error(np.array([s.shoulder for s in conv]), truth.interpolate(tc, "shoulder"))
    if profile == "compensatory":
        assert np.median(cerr) > 0.08 > np.median(err)  # the baseline fails, the hybrid does not
    else:
        assert np.median(cerr) < 0.08


def test_after_a_rest_the_default_converges_soon_after_the_motion_starts():
    from tracking.sim.analytic_arm import SyntheticArm

    info, samples, _ = synthetic_session(90.0, arm=SyntheticArm(start_delay=30.0), gyro_bias=(0.004, -0.006, 0.008),
                                         gyro_noise=0.005, acc_noise=0.05, pos_noise=0.002)
    t_ok = {}
    for name, make in (("default", make_inertial_tracker), ("published", make_published_tracker)):
        states = _run(make(info), samples)
        assert all(s.status == CONVERGING for s in states if s.t < 30.0)  # no estimate from the rest
        t_ok[name] = next(s.t for s in states if s.status == OK) - 30.0
    assert t_ok["default"] <= 20.0 < 25.0 <= t_ok["published"]
