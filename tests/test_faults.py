"""Fault injection: every fault kind does exactly what it says, deterministically, and the
tracker survives each of them, saying what is wrong."""
import math

import numpy as np
import pytest

from tracking.hal import CameraFrame, ExoSample, ImuSample, RobotSample
from tracking.rope_geometry import direction_from_tilt, elbow_from_cuffs
from tracking.sources.faults import Fault, FaultySource, dump_faults, load_faults
from tracking.sources.synthetic import SyntheticSource, synthetic_info


def _src(duration=3.0, **kw):
    return SyntheticSource(duration, synthetic_info(**kw))


def _of(samples, kind, cam=None):
    return [s for s in samples if isinstance(s, kind) and (cam is None or s.camera_id == cam)]


def test_drop_burst_removes_exactly_the_window_of_one_stream():
    clean = list(_src())
    out = list(FaultySource(_src(), [Fault("drop", "imu", 1.0, 2.0)]))
    imu_t = [s.t for s in _of(out, ImuSample)]
    assert len(imu_t) == 200 and not any(1.0 <= t < 2.0 for t in imu_t)
    assert len(_of(out, RobotSample)) == len(_of(clean, RobotSample))


def test_random_drops_are_deterministic_for_a_seed():
    f = [Fault("drop", "imu", probability=0.3)]
    a = [s.t for s in FaultySource(_src(), f, seed=4)]
    b = [s.t for s in FaultySource(_src(), f, seed=4)]
    c = [s.t for s in FaultySource(_src(), f, seed=5)]
    assert a == b and a != c
    n_imu = sum(1 for s in FaultySource(_src(), f, seed=4) if isinstance(s, ImuSample))
    assert 300 * 0.7 - 40 < n_imu < 300 * 0.7 + 40


def test_nan_and_inf_replace_the_measured_values_only_in_the_window():
    src = FaultySource(_src(exo=True), [Fault("nan", "imu", 1.0, 1.5), Fault("inf", "robot", 0.0, 0.5),
                                        Fault("nan", "exo", 2.0, 2.1)])
    out = list(src)
    for s in _of(out, ImuSample):
        assert np.isnan(np.r_[s.gyr, s.acc]).all() == (1.0 <= s.t < 1.5)
    for s in _of(out, RobotSample):
        assert np.isinf(np.r_[s.wrist_cuff, s.proximal_cuff, s.elbow]).all() == (s.t < 0.5)
    assert sum(np.isnan(s.joints).all() for s in _of(out, ExoSample)) == 5
    assert sum(1 for _, k, kind in src.injected if kind == "nan" and k == "imu") == 50


def test_absurd_values_and_bad_times_hit_only_the_window():
    src = FaultySource(_src(), [Fault("absurd", "imu", 1.0, 1.5, value=1e300),
                                Fault("bad_time", "robot", 2.0, 2.2, value=math.inf)])
    timed = list(src.timed())
    for _, s in timed:
        if isinstance(s, ImuSample):
            assert (np.r_[s.gyr, s.acc] == 1e300).all() == (1.0 <= s.t < 1.5)
    robot = [(t_true, s) for t_true, s in timed if isinstance(s, RobotSample)]
    assert [t_true for t_true, s in robot if s.t == math.inf] == [k / 25 for k in range(50, 55)]
    assert all(s.t == t_true for t_true, s in robot if not 2.0 <= t_true < 2.2)
    with pytest.raises(ValueError, match=r"Fault\(absurd\): field 'value': expected a number, got nan"):
        Fault("absurd", value=math.nan)  # nan and inf are faults of their own
    assert math.isnan(Fault("bad_time", value=math.nan).value)  # a bad time may be anything


def test_a_dumped_fault_file_loads_back_to_the_same_faults(tmp_path):
    faults = [Fault("stall", "imu", 2.0, 7.5, backlog=True), Fault("bad_time", "robot", 3.0, 3.1, 0.5, -math.inf),
              Fault("absurd", "*", 1.0, 2.0, value=-1e300), Fault("rope_slack", "robot", 4.0, rope=0, value=0.08),
              Fault("drop", probability=0.25)]
    path = tmp_path / "faults.toml"
    path.write_text(dump_faults(faults, seed=7))
    assert load_faults(path) == (faults, 7)


def test_duplicates_and_out_of_order_timestamps():
    out = list(FaultySource(_src(), [Fault("duplicate", "imu", 1.0, 1.1)]))
    t = [s.t for s in _of(out, ImuSample)]
    assert len(t) == 310 and sum(np.diff(t) == 0) == 10
    src = FaultySource(_src(), [Fault("out_of_order", "robot", 1.0, 2.0, probability=0.5)], seed=2)
    t = np.array([s.t for s in _of(list(src), RobotSample)])
    swaps = sum(1 for _, k, kind in src.injected if kind == "out_of_order")
    assert len(t) == 75 and sorted(t.tolist()) == [k / 25 for k in range(75)]
    assert 0 < np.sum(np.diff(t) < 0) <= swaps


def test_time_jump_shifts_the_stamps_but_not_the_sending_time():
    src = FaultySource(_src(), [Fault("time_jump", "imu", start=1.0, value=3.0)])
    for t_true, s in src.timed():
        if isinstance(s, ImuSample):
            assert s.t == pytest.approx(t_true + (3.0 if t_true >= 1.0 else 0.0), abs=1e-12)
        else:
            assert s.t == t_true


def test_stall_without_and_with_backlog():
    lost = list(FaultySource(_src(), [Fault("stall", "imu", 1.0, 2.5)]))
    assert not any(1.0 <= s.t < 2.5 for s in _of(lost, ImuSample))
    src = FaultySource(_src(), [Fault("stall", "imu", 1.0, 2.5, backlog=True)])
    timed = list(src.timed())
    imu = [(tt, s.t) for tt, s in timed if isinstance(s, ImuSample)]
    assert sorted(t for _, t in imu) == [k / 100 for k in range(300)]
    held = [(tt, t) for tt, t in imu if 1.0 <= t < 2.5]
    assert all(tt == 2.5 for tt, _ in held)  # all sent when the stall ends, with their old stamps
    i = next(k for k, (_, s) in enumerate(timed) if isinstance(s, ImuSample) and s.t == 1.0)
    assert isinstance(timed[i - 1][1], RobotSample) and timed[i - 1][1].t == 2.48  # after the stalled window


def test_rope_slack_lengthens_the_rope_and_moves_the_cuff_along_it():
    clean = _of(list(_src()), RobotSample)
    out = _of(list(FaultySource(_src(), [Fault("rope_slack", "robot", 1.0, 1.4, value=0.05, rope=0)])), RobotSample)
    for a, b in zip(clean, out):
        if not 1.0 <= a.t < 1.4:
            assert np.array_equal(a.wrist_cuff, b.wrist_cuff)
            continue
        u = np.array([0, 0, -1.0]) if a.deflection is None else direction_from_tilt(a.deflection[0])
        np.testing.assert_allclose(b.wrist_cuff - a.wrist_cuff, 0.05 * u, atol=1e-15)
        np.testing.assert_array_equal(b.proximal_cuff, a.proximal_cuff)
        np.testing.assert_allclose(b.elbow, elbow_from_cuffs(b.wrist_cuff, b.proximal_cuff, 0.07), atol=1e-15)
        if a.rope_length is not None:
            np.testing.assert_allclose(b.rope_length - a.rope_length, [0.05, 0.0], atol=1e-15)


def test_marker_unseen_blanks_one_camera():
    src = _src(robot_kind="exoskeleton", cameras=("r0", "r1"), exo=True, robot=False)
    out = list(FaultySource(src, [Fault("marker_unseen", "camera_r0", 0.5, 1.5)]))
    for f in _of(out, CameraFrame):
        blank = not f.rgb.any() and not f.depth.any()
        assert blank == (f.camera_id == "r0" and 0.5 <= f.t < 1.5)


def test_fault_file_loads_and_errors_name_file_and_entry(tmp_path):
    good = tmp_path / "faults.toml"
    good.write_text('seed = 3\n[[fault]]\nkind = "stall"\nstream = "imu"\nstart = 2.0\nduration = 5.0\n'
                    '[[fault]]\nkind = "drop"\nprobability = 0.1\n')
    faults, seed = load_faults(good)
    assert seed == 3 and faults[0] == Fault("stall", "imu", 2.0, 7.0) and faults[1].end == math.inf
    bad = tmp_path / "bad.toml"
    bad.write_text('[[fault]]\nkind = "drop"\n[[fault]]\nkind = "melt"\n')
    with pytest.raises(ValueError, match=r"bad\.toml: fault\[1\]: Fault\.kind: expected one of"):
        load_faults(bad)
    bad.write_text('[[fault]]\nkind = "drop"\nprobabilty = 0.1\n')
    with pytest.raises(ValueError, match=r"bad\.toml: fault\[0\]: unknown keys \['probabilty'\]"):
        load_faults(bad)


# -- the tracker survives every fault -------------------------------------------------

@pytest.fixture(scope="module")
def sim():
    from tracking.sim.source import SimulatedSource

    return SimulatedSource("S1", "proper", seed=1, duration=24.0)


def _run_tracker(source, method="default"):
    from tracking.state import make_tracker

    tracker = make_tracker(source.info, None, method)
    states = []
    for s in source:
        st = tracker.push(s)
        if st is not None:
            states.append(st)
    return states


# fault -> (flag of the inertial tracker, flag of the conventional one); None: no flag
# required (the fault is harmless to it, e.g. IMU faults for the robot-only baseline)
FAULT_FLAGS = [
    (Fault("nan", "imu", 10.0, 10.5), "invalid_sample", None),
    (Fault("nan", "robot", 10.0, 10.5), "invalid_sample", "invalid_sample"),
    (Fault("inf", "robot", 10.0, 10.5), "invalid_sample", "invalid_sample"),
    (Fault("time_jump", "imu", 10.0, 10.1, value=8.0), "time_jump", None),
    (Fault("time_jump", "imu", 10.0, 10.1, value=-2.0), "time_jump", None),
    (Fault("time_jump", "robot", 10.0, 10.1, value=8.0), "time_jump", "time_jump"),
    (Fault("time_jump", "robot", 10.0, 10.1, value=-2.0), "time_jump", "time_jump"),
    (Fault("out_of_order", "imu", 10.0, 11.0, probability=0.2), "time_jump", None),
    (Fault("out_of_order", "robot", 10.0, 11.0, probability=0.3), "time_jump", "time_jump"),
    (Fault("duplicate", "robot", 10.0, 11.0), "time_jump", "time_jump"),
    (Fault("duplicate", "imu", 10.0, 11.0), "time_jump", None),
    (Fault("drop", "*", 10.0, 14.0, probability=0.3), None, None),
    (Fault("drop", "robot", 10.0, 11.0), "robot_lost", "robot_lost"),
    (Fault("stall", "robot", 10.0, 12.0), "robot_lost", "robot_lost"),
    (Fault("stall", "imu", 10.0, 11.0, backlog=True), "imu_lost", None),
    (Fault("stall", "imu", 10.0, 11.0), "imu_lost", None),
    (Fault("rope_slack", "robot", 10.0, 11.0, value=0.08), "rope_slack", "rope_slack"),
    (Fault("rope_slack", "robot", 10.0, 10.4, value=0.03, rope=1), "rope_slack", "rope_slack"),
]


@pytest.mark.parametrize("method", ["default", "conventional"])
@pytest.mark.parametrize("fault, flag, conventional_flag", FAULT_FLAGS)
def test_tracker_carries_on_through_each_fault_and_flags_it(sim, fault, flag, conventional_flag, method):
    src = FaultySource(sim, [fault], seed=1)
    states = _run_tracker(src, method)
    assert src.injected, "the fault was never applied"
    assert states[-1].t > 23.0  # it carried on to the end
    want = flag if method == "default" else conventional_flag
    if want is not None:
        assert any(want in s.flags for s in states if 9.9 <= s.t < 13.0), want
    for s in states:  # whatever it publishes is finite
        for v in (s.shoulder, s.elbow, s.hand):
            assert v is None or np.isfinite(v).all()
    if method == "conventional":
        assert states[-1].status == "ok"  # recovered


def test_imu_stall_of_5_s_is_reported_within_half_a_second_and_tracking_resumes(sim):
    states = _run_tracker(FaultySource(sim, [Fault("stall", "imu", 8.0, 13.0)]))
    lost = [s.t for s in states if "imu_lost" in s.flags]
    assert lost and 8.0 <= lost[0] <= 8.5
    assert not any(s.usable for s in states if 8.5 <= s.t < 13.0)  # nothing judged while blind
    back = [s for s in states if s.t >= 13.0 and "imu_lost" not in s.flags]
    assert back and back[0].t <= 14.0  # running again, re-estimating the heading it lost
    assert back[0].status == "ok" or "heading_reestimating" in back[0].flags


def test_optical_tracker_says_the_camera_cannot_see_the_marker_and_recovers():
    from tracking.sim.exo_source import SimulatedExoSource

    exo = SimulatedExoSource("COMB", "S1", samples=40)
    states = _run_tracker(FaultySource(exo, [Fault("marker_unseen", "*", 0.2, 0.4)]))
    during = [s for s in states if 0.25 <= s.t < 0.4]
    assert during and all({"marker_m0_unseen", "marker_m1_unseen"} & set(s.flags) for s in during)
    assert all(s.status != "ok" for s in during)
    assert any(s.status == "ok" and not s.flags for s in states if s.t >= 0.45)
