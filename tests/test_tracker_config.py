"""TrackerConfig: built once from the device's SourceInfo and the therapist's settings,
validated with the field named, and obeyed by every tracker."""
import dataclasses

import numpy as np
import pytest

from game.settings import PatientSettings
from tracking.hal import ImuSample, RobotSample, SourceInfo
from tracking.state import LOST, OK, TRACKERS, make_tracker
from tracking.tracker_config import TrackerConfig, measured_upper_arm_length

RATES = {"imu": 100.0, "robot": 25.0}
DEVICE = SourceInfo("end-effector", "left", RATES, params={"upper_arm_length_m": 0.31, "imu_to_elbow_m": 0.12},
                    nominal_shoulder=(0.1, -0.3, 1.2))


def test_from_source_takes_the_device_values_and_the_defaults_otherwise():
    c = TrackerConfig.from_source(DEVICE)
    assert (c.arm_side, c.upper_arm_length_m, c.sensor_to_elbow_m) == ("left", 0.31, 0.12)
    assert c.nominal_shoulder == (0.1, -0.3, 1.2)
    bare = TrackerConfig.from_source(SourceInfo("end-effector", "right", RATES))
    assert (bare.upper_arm_length_m, bare.sensor_to_elbow_m, bare.nominal_shoulder) == (0.30, 0.15, None)
    assert measured_upper_arm_length(SourceInfo("end-effector", "right", RATES)) is None
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.upper_arm_length_m = 0.2


def test_the_therapist_s_measurements_win_over_the_device_s():
    c = PatientSettings(upper_arm_length_m=0.29).tracker_config(DEVICE)
    assert (c.upper_arm_length_m, c.sensor_to_elbow_m, c.arm_side) == (0.29, 0.12, "left")
    c = PatientSettings(sensor_to_elbow_m=0.10).tracker_config(DEVICE)
    assert (c.upper_arm_length_m, c.sensor_to_elbow_m) == (0.31, 0.10)
    assert PatientSettings().tracker_config(DEVICE) == TrackerConfig.from_source(DEVICE)


@pytest.mark.parametrize("field, value", [
    ("upper_arm_length_m", -0.1), ("upper_arm_length_m", 1.5), ("sensor_to_elbow_m", float("nan")),
    ("sensor_to_elbow_m", True), ("lost_timeout_s", 0.0), ("time_jump_s", -5.0), ("flag_hold_s", "1"),
    ("bridge_gap_s", float("inf")), ("slack_tolerance_m", 0.0), ("arm_side", "up"),
    ("nominal_shoulder", (0.0, 1.0)), ("nominal_shoulder", (0.0, float("nan"), 1.0)), ("nominal_shoulder", 3.0),
])
def test_invalid_values_raise_naming_the_field(field, value):
    with pytest.raises(ValueError, match=rf"TrackerConfig\.{field}: expected"):
        TrackerConfig(**{field: value})


def test_invalid_device_values_raise_naming_the_field():
    # the device's own value is refused as it reports it (tracking.device_ranges) ...
    with pytest.raises(ValueError, match="'imu_to_elbow_m': 2 is implausible"):
        SourceInfo("end-effector", "right", RATES, params={"imu_to_elbow_m": 2.0})
    # ... and the config's, whatever gives it
    with pytest.raises(ValueError, match="sensor_to_elbow_m"):
        TrackerConfig.from_source(SourceInfo("end-effector", "right", RATES), sensor_to_elbow_m=2.0)


def test_values_are_stored_as_floats_and_slack_may_be_off():
    c = TrackerConfig(nominal_shoulder=np.array([0, 1, 2]), upper_arm_length_m=0, slack_tolerance_m=None)
    assert c.nominal_shoulder == (0.0, 1.0, 2.0) and type(c.nominal_shoulder[0]) is float
    assert c.upper_arm_length_m == 0.0 and c.slack_tolerance_m is None


def _robot(t, elbow=(0.0, 0.0, 0.7)):
    e = np.asarray(elbow, dtype=float)
    return RobotSample(t, e + [0.0, 0.25, 0.0], e + [0.0, 0.07, 0.0], e)


def test_every_end_effector_tracker_takes_the_config():
    config = dataclasses.replace(TrackerConfig.from_source(DEVICE), nominal_shoulder=(0.0, 0.0, 1.0))
    for method in TRACKERS["end-effector"]:
        tr = make_tracker(DEVICE, config, method)
        assert tr.config is config
        st = tr.push(_robot(0.04))
        assert np.array_equal(st.nominal_shoulder, [0.0, 0.0, 1.0])


def test_the_conventional_tracker_obeys_the_config_s_lost_timeout():
    """The robot silent while IMU samples arrive: robot_lost after lost_timeout_s, not before."""
    for timeout in (0.3, 1.0):
        config = TrackerConfig(nominal_shoulder=(0.0, 0.0, 1.0), lost_timeout_s=timeout)
        tr = make_tracker(SourceInfo("end-effector", "right", RATES), config, "conventional")
        assert tr.push(_robot(0.0)).status == OK
        states = [s for k in range(1, 200) if (s := tr.push(ImuSample(0.01 * k, np.zeros(3), np.array([0, 0, 9.81]))))]
        assert states[0].status == LOST and "robot_lost" in states[0].flags
        assert timeout < states[0].t <= timeout + 0.011


def test_the_optical_tracker_takes_the_arm_side_from_the_config():
    from tracking.optical.tracker import ExoskeletonAngleTracker, OpticalTracker

    from tracking.sim.exo_source import dataset_exo_source

    src = dataset_exo_source("SFE", samples=2)  # a right-arm source's info
    try:
        for cls in (OpticalTracker, ExoskeletonAngleTracker):
            # the config's side picks the device: the left arm's mirrored chain puts the second
            # shoulder joint 5.5 cm to the left of the base (the right's: to the right)
            for side, dx in (("left", -0.055), ("right", 0.055)):
                trk = cls(src.info, TrackerConfig(arm_side=side))
                T = trk.kin.link_poses(np.zeros(len(src.info.exo_joints)), ("l2",))["l2"]
                assert trk.arm_side == side and T[0, 3] - src.design.exo_base[0] == pytest.approx(dx)
                trk.close()
    finally:
        src.close()
