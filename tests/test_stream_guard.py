"""The stream guard (tracking/stream_guard.py): plausibility, time stamps, loss and device
identity, decided per stream, with flags that name what was refused."""
import math

import numpy as np
import pytest

from tracking.hal import (CameraFrame, DeviceIdentity, ExoSample, ImuSample, RobotSample, SourceInfo, StreamState,
                          StreamStatus)
from tracking.state import FLAG_MESSAGES, TrackingState
from tracking.stream_guard import (ACC_MAX_M_S2, GYRO_MAX_RAD_S, Admission, StreamGuard, loss_flag)
from tracking.tracker_config import TrackerConfig

INFO = SourceInfo("end-effector", "right", {"imu": 100.0, "robot": 25.0})
G = np.array([0.0, 0.0, 9.81])


def _guard(info=INFO):
    return StreamGuard(info, TrackerConfig())


def _imu(t, gyr=(0.0, 0.0, 0.0), acc=G):
    return ImuSample(t, np.asarray(gyr, float), np.asarray(acc, float))


def _robot(t, elbow=(0.2, 0.3, 0.7), rope=None, deflection=None):
    e = np.asarray(elbow, float)
    return RobotSample(t, e + [0, 0.25, 0], e + [0, 0.07, 0], e,
                       None if rope is None else np.asarray(rope, float),
                       None if deflection is None else np.asarray(deflection, float))


@pytest.mark.parametrize("sample, field", [
    (_imu(1.0, gyr=(1e300, 0, 0)), "gyr"),
    (_imu(1.0, gyr=(0, math.nan, 0)), "gyr"),
    (_imu(1.0, gyr=(0, 0, GYRO_MAX_RAD_S * 1.01)), "gyr"),
    (_imu(1.0, acc=(0, 0, ACC_MAX_M_S2 * 1.01)), "acc"),
    (_imu(1.0, acc=(0, 0)), "acc"),
    (_robot(1.0, elbow=(0, 300.0, 0)), "wrist_cuff"),  # mm taken for m
    (_robot(1.0, elbow=(0, math.inf, 0)), "wrist_cuff"),
    (_robot(1.0, rope=(-0.1, 1.0)), "rope_length"),
    (_robot(1.0, deflection=[[0, 0], [0, 7.0]]), "deflection"),
])
def test_implausible_values_are_refused_naming_stream_and_field(sample, field):
    g = _guard()
    assert g.admit(_imu(0.5)) is Admission.ACCEPT and g.admit(_robot(0.5)) is Admission.ACCEPT
    assert g.admit(sample) is Admission.REFUSE
    assert g.flags(1.0) == ["invalid_sample"]
    (flag, detail), = g.details(["invalid_sample"])
    assert detail.startswith(f"{sample.stream}: {field}")
    assert g.refused == {(sample.stream, "invalid_sample"): 1}
    assert g.flags(1.0 + TrackerConfig().flag_hold_s + 0.01) == []  # held for flag_hold_s only


def test_plausible_values_at_the_limits_pass():
    g = _guard()
    assert g.admit(_imu(0.0, gyr=(GYRO_MAX_RAD_S, -GYRO_MAX_RAD_S, 0), acc=(ACC_MAX_M_S2, 0, 0))) is Admission.ACCEPT
    assert g.admit(_robot(0.0, rope=(0.0, 2.5), deflection=[[0.1, -0.2], [3.0, 0.0]])) is Admission.ACCEPT
    assert g.flags(0.0) == []


def test_encoders_and_depth_images():
    info = SourceInfo("exoskeleton", "right", {"exo": 66.6, "camera": 66.6}, exo_joints=("a", "b"), cameras=("r0",))
    g = _guard(info)
    rgb = np.zeros((4, 4, 3), np.uint8)
    depth = np.full((4, 4), 0.2, np.float32)
    depth[0, 0] = np.nan  # no reading: allowed
    depth[0, 1] = 0.0
    assert g.admit(ExoSample(0.0, np.array([0.1, -0.2]))) is Admission.ACCEPT
    assert g.admit(CameraFrame(0.01, "r0", rgb, depth)) is Admission.ACCEPT
    assert g.admit(ExoSample(0.02, np.array([0.1, -0.2, 0.3]))) is Admission.REFUSE  # not the source's joints
    assert g.admit(ExoSample(0.03, np.array([0.1, 40.0]))) is Admission.REFUSE  # beyond a turn
    bad = depth.copy()
    bad[2, 2] = -1.0
    assert g.admit(CameraFrame(0.04, "r0", rgb, bad)) is Admission.REFUSE
    assert g.details(["invalid_sample"])[0][1].startswith("camera_r0: depth = -1.0 m")
    assert g.refused == {("exo", "invalid_sample"): 2, ("camera_r0", "invalid_sample"): 1}


def test_bad_stamps_are_refused_and_flagged_on_the_session_clock():
    g = _guard()
    for k in range(100):
        assert g.admit(_imu(k / 100)) is Admission.ACCEPT
    t_now = 0.99
    assert g.admit(_imu(math.inf)) is Admission.REFUSE
    assert g.admit(_robot(math.nan)) is Admission.REFUSE
    assert g.admit(_imu(0.5)) is Admission.REFUSE  # behind its own stream: out of order
    assert g.admit(_imu(0.99)) is Admission.REFUSE  # duplicate
    assert g.admit(_robot(1e9)) is Admission.REFUSE  # a stray far ahead
    assert not g.time_plausible(_robot(1e9)) and not g.time_plausible(_imu(math.inf))
    assert g.time_plausible(_imu(1.0))
    assert g.refused == {("imu", "invalid_sample"): 1, ("robot", "invalid_sample"): 1,
                         ("imu", "time_jump"): 2, ("robot", "time_jump"): 1}
    # held from the session clock (0.99 s), never from the absurd stamp
    assert set(g.flags(t_now + 0.5)) == {"invalid_sample", "time_jump"}
    assert g.flags(t_now + 1.1) == []
    assert g.admit(_imu(1.0)) is Admission.ACCEPT and g.admit(_robot(1.0)) is Admission.ACCEPT  # the rest goes on
    assert g.clock_shift == 0.0


def test_flags_are_on_exactly_within_their_holds_whatever_their_order():
    g = _guard()
    assert g.flags(0.0) == [] and g.details([]) == ()
    g.admit(_imu(0.0))
    g.admit(_imu(0.01))
    assert g.admit(_imu(0.005)) is Admission.REFUSE  # out of order: time_jump from 0.01 s to 1.01 s
    g.hold("rope_slack", 0.5, "robot: cuff distance")  # a tracker's own flag, to 1.5 s
    assert g.flags(1.0) == ["time_jump", "rope_slack"]
    assert g.flags(1.2) == ["rope_slack"] and g.details(["rope_slack"]) == (("rope_slack", "robot: cuff distance"),)
    assert g.flags(1.5) == ["rope_slack"] and g.flags(1.6) == [] and g.details(g.flags(1.6)) == ()
    g.hold("rope_slack", 0.1)  # held again from an earlier time: to 1.1 s, not 1.5 s
    assert g.flags(1.05) == ["rope_slack"] and g.flags(1.2) == []
    assert g.flags(0.5) == ["time_jump", "rope_slack"]  # a state stamped before the newest holds


def test_a_lasting_jump_restarts_the_clock_once_it_has_lasted_half_a_second():
    g = _guard()
    for k in range(100):
        g.admit(_imu(k / 100))
    got = [g.admit(_imu(1000.0 + k / 100)) for k in range(60)]
    assert got[:50] == [Admission.REFUSE] * 50 and got[50] is Admission.RESTART
    assert got[51:] == [Admission.ACCEPT] * 9
    # the new clock's first stamp follows the old newest: the 0.5 s of confirmation stay time
    assert g.clock_shift == pytest.approx(1000.0 - 0.99)
    assert "time_jump" in g.flags(1000.6) and g.silent("robot", 1000.6)  # the robot's old clock is forgotten


def test_loss_is_silence_of_accepted_samples():
    g = _guard()
    assert g.silent("imu", 0.0)
    g.admit(_imu(1.0))
    assert not g.silent("imu", 1.29) and g.silent("imu", 1.31)
    g.admit(_imu(1.2, gyr=(math.nan, 0, 0)))  # refused: does not keep the stream alive
    assert g.silent("imu", 1.31) and g.last("imu") == 1.0
    assert [loss_flag(k) for k in ("imu", "robot", "exo", "camera_r0", "camera_r1")] == \
        ["imu_lost", "robot_lost", "exo_lost", "camera_lost", "camera_lost"]


def _identity(source_id="dev-1", hostname="lab-pc", uid="u1", session="s1"):
    return DeviceIdentity(name="rehab-imu", source_id=source_id, hostname=hostname, device_session=session, uid=uid)


def test_the_first_device_is_pinned_and_another_is_refused_until_it_returns():
    g = _guard()
    assert g.observe(StreamStatus(0.0, "imu", StreamState.OK, _identity())) == ()  # pinned
    assert g.admit(_imu(0.1)) is Admission.ACCEPT
    assert g.observe(StreamStatus(1.0, "imu", StreamState.LOST)) == ()
    # the decision, reported at once (the game words its notice from it)
    assert g.observe(StreamStatus(2.0, "imu", StreamState.OK, _identity(source_id="intruder", hostname="laptop",
                                                                         uid="u9"))) == \
        ("source_id: 'dev-1' != 'intruder'", "hostname: 'lab-pc' != 'laptop'")
    assert g.admit(_imu(1.5)) is Admission.ACCEPT  # stamped before the reconnect: still the pinned outlet
    assert g.admit(_imu(2.0)) is Admission.REFUSE and g.admit(_imu(2.1)) is Admission.REFUSE
    assert g.admit(_robot(2.1)) is Admission.ACCEPT  # the other streams go on
    assert "foreign_device" in g.flags(2.1) and "foreign_device" in g.flags(100.0)  # for as long as it lasts
    assert g.silent("imu", 2.1)
    st = TrackingState(2.1, None, None, None, flags=("foreign_device",), flag_details=g.details(["foreign_device"]))
    msg, = st.messages()
    assert msg == ("different device: imu: source_id: 'dev-1' != 'intruder'; "
                   "hostname: 'lab-pc' != 'laptop'")
    assert not st.usable
    # the pinned device restarts (a new outlet uid, same device): accepted again
    assert g.observe(StreamStatus(3.0, "imu", StreamState.OK, _identity(uid="u2"))) == ()  # the same device
    assert g.admit(_imu(3.0)) is Admission.ACCEPT
    assert "foreign_device" not in g.flags(4.5)
    assert g.refused == {("imu", "foreign_device"): 2}
    assert g.summary()["pinned"] == {"imu": {"name": "rehab-imu", "source_id": "dev-1", "hostname": "lab-pc",
                                             "device_session": "s1"}}


def test_a_device_announcing_another_session_is_foreign():
    g = _guard()
    g.observe(StreamStatus(0.0, "robot", StreamState.OK, _identity()))
    g.observe(StreamStatus(0.5, "robot", StreamState.OK, _identity(session="s2")))
    assert g.admit(_robot(0.2)) is Admission.ACCEPT and g.admit(_robot(0.6)) is Admission.REFUSE
    assert "device_session: 's1' != 's2'" in g.details(["foreign_device"])[0][1]


def test_every_guard_flag_has_a_message():
    assert {"invalid_sample", "time_jump", "foreign_device", "imu_lost", "robot_lost", "exo_lost",
            "camera_lost"} <= set(FLAG_MESSAGES)


def test_with_a_local_clock_stamps_far_from_it_are_refused_and_never_a_new_clock():
    now = [10.0]
    g = StreamGuard(INFO, TrackerConfig(), now=lambda: now[0])
    assert g.admit(_imu(9.9)) is Admission.ACCEPT
    got = [g.admit(_imu(100.0 + k / 100)) for k in range(80)]  # 0.8 s of a clock 90 s ahead
    assert set(got) == {Admission.REFUSE} and g.clock_shift == 0.0
    assert g.admit(_robot(2.0)) is Admission.REFUSE  # 8 s behind now: stale
    assert g.refused == {("imu", "time_jump"): 80, ("robot", "time_jump"): 1}
    now[0] = 10.1
    assert g.admit(_imu(10.05)) is Admission.ACCEPT


def test_a_forward_gap_no_longer_than_an_outage_keeps_the_clock_a_longer_one_shifts_it():
    g = _guard()
    for k in range(100):
        g.admit(_imu(k / 100))
    got = [g.admit(_imu(9.0 + k / 100)) for k in range(60)]  # 8 s without samples: may be an outage
    assert Admission.RESTART in got and g.clock_shift == 0.0  # the tracker starts again, time passed
    g.admit(_imu(9.6 + 1e6))
    got = [g.admit(_imu(9.6 + 1e6 + k / 100)) for k in range(1, 60)]
    assert Admission.RESTART in got and g.clock_shift == pytest.approx(1e6, abs=0.02)


def test_with_a_local_clock_a_stamp_that_fits_it_after_an_outage_is_accepted_at_once():
    """Before: 8 s of silence made the device's return a clock jump: 0.5 s refused, then a
    restart (a live outage is no jump: the local clock says the time passed)."""
    now = [0.0]
    g = StreamGuard(INFO, TrackerConfig(), now=lambda: now[0])
    for k in range(100):
        now[0] = k / 100
        assert g.admit(_imu(k / 100)) is Admission.ACCEPT
    now[0] = 9.0
    assert [g.admit(_imu(9.0 + k / 100)) for k in range(5)] == [Admission.ACCEPT] * 5
    assert g.refused == {} and g.clock_shift == 0.0
