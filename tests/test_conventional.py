"""The conventional fixed-shoulder baseline."""
import math

import numpy as np
import pytest

from tracking.inertial.conventional import make_conventional_tracker
from tracking.hal import ImuSample, RobotSample, SourceInfo
from tracking.inertial.arm import segment_axis
from tracking.state import LOST, OK, make_tracker

INFO = SourceInfo("end-effector", "right", {"imu": 100.0, "robot": 25.0}, nominal_shoulder=(0.0, 0.0, 1.0))


def _robot(t, elbow, forearm_dir):
    f = np.asarray(forearm_dir, dtype=float) / np.linalg.norm(forearm_dir)
    return RobotSample(t, elbow + 0.25 * f, elbow + 0.07 * f, np.asarray(elbow, dtype=float))


def test_shoulder_is_nominal_and_the_elbow_angle_follows_the_line_to_it():
    tr = make_tracker(INFO, None, "conventional")
    # elbow 0.3 m straight below the shoulder, forearm horizontal forward: 90 deg
    st = tr.push(_robot(0.04, np.array([0.0, 0.0, 0.7]), [0.0, 1.0, 0.0]))
    assert st.status == OK
    assert np.allclose(st.shoulder, [0.0, 0.0, 1.0])
    assert st.elbow_angle == pytest.approx(math.pi / 2)
    assert np.allclose(segment_axis(st.upper_arm_quat), [0.0, 0.0, -1.0])
    assert st.shoulder_displacement == 0.0
    # forearm continuing the line shoulder-elbow: straight arm
    st = tr.push(_robot(0.08, np.array([0.0, 0.3, 1.0]), [0.0, 1.0, 0.0]))
    assert st.elbow_angle == pytest.approx(0.0, abs=1e-9)


def test_a_displaced_shoulder_is_not_seen():
    # the true shoulder moved 15 cm forward; the conventional method reports the nominal one
    tr = make_conventional_tracker(INFO)
    true_shoulder = np.array([0.0, 0.15, 1.0])
    elbow = true_shoulder + np.array([0.0, 0.0, -0.3])
    st = tr.push(_robot(0.04, elbow, [0.0, 1.0, 0.0]))
    assert np.linalg.norm(st.shoulder - true_shoulder) == pytest.approx(0.15)
    # the elbow angle is wrong too: the assumed upper arm tilts forward by atan(15/30)
    assert math.degrees(st.elbow_angle) == pytest.approx(90 - math.degrees(math.atan2(0.15, 0.3)), abs=1e-6)


def test_without_nominal_shoulder_and_lost_robot_and_bad_samples():
    info = SourceInfo("end-effector", "right", {"imu": 100.0, "robot": 25.0})
    tr = make_conventional_tracker(info)
    st = tr.push(_robot(0.04, np.array([0.0, 0.0, 0.7]), [0.0, 1.0, 0.0]))
    assert st.status == LOST and st.shoulder is None
    tr.nominal_shoulder = np.array([0.0, 0.0, 1.0])
    assert tr.push(_robot(0.08, np.array([0.0, 0.0, 0.7]), [0.0, 1.0, 0.0])).status == OK
    assert tr.push(RobotSample(0.12, np.zeros(3), np.zeros(3), np.array([np.nan, 0, 0]))) is None
    assert tr.push(RobotSample(0.13, np.zeros(3), np.zeros(3), np.zeros(2))) is None  # wrong shape: rejected
    st = tr.push(_robot(0.16, np.array([0.0, 0.0, 0.7]), [0.0, 1.0, 0.0]))
    assert "invalid_sample" in st.flags
    lost = [tr.push(ImuSample(0.16 + 0.01 * k, np.zeros(3), np.array([0, 0, 9.81]))) for k in range(1, 60)]
    lost = [s for s in lost if s is not None]
    assert lost and all("robot_lost" in s.flags and s.status == LOST for s in lost)
    assert lost[0].t > 0.16 + 0.3 - 1e-9
