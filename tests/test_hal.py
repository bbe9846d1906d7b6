"""The sensor interface: time-ordered merging and SourceInfo validation."""
import numpy as np
import pytest

from tracking.hal import (ImuSample, ListSource, RobotSample, SensorSource, SourceInfo,
                          merge_in_time_order)


def _imu(t):
    return ImuSample(t, np.zeros(3), np.array([0.0, 0.0, 9.81]))


def _robot(t):
    z = np.zeros(3)
    return RobotSample(t, z, z, z)


def test_merge_interleaves_streams_of_different_rates_in_time_order():
    imu = [_imu(k / 100.0) for k in range(100)]
    robot = [_robot(k / 25.0) for k in range(25)]
    merged = list(merge_in_time_order(imu, robot))
    assert len(merged) == 125
    times = [s.t for s in merged]
    assert times == sorted(times)
    # at equal times the first-given stream comes first (stable merge)
    assert isinstance(merged[0], ImuSample) and isinstance(merged[1], RobotSample)


def test_source_info_round_trips_and_rejects_bad_values():
    info = SourceInfo("end-effector", "left", {"imu": 100.0, "robot": 25.0}, name="sim",
                      params={"cuff_to_elbow_m": 0.07}, nominal_shoulder=(0.1, -0.2, 1.1))
    assert SourceInfo.from_dict(info.to_dict()) == info
    with pytest.raises(ValueError, match="robot_kind"):
        SourceInfo("treadmill", "left", {})
    with pytest.raises(ValueError, match="arm_side"):
        SourceInfo("exoskeleton", "both", {})
    with pytest.raises(ValueError, match=r"rates\['imu'\]"):
        SourceInfo("exoskeleton", "right", {"imu": -1.0})
    with pytest.raises(ValueError, match="missing field 'rates'"):
        SourceInfo.from_dict({"robot_kind": "exoskeleton", "arm_side": "right"})


def test_list_source_is_a_sensor_source_in_time_order():
    info = SourceInfo("end-effector", "right", {"imu": 100.0})
    src = ListSource(info, [_imu(0.3), _imu(0.1), _imu(0.2)])
    assert isinstance(src, SensorSource)
    assert [s.t for s in src] == [0.1, 0.2, 0.3]
