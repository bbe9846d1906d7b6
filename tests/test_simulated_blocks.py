"""The virtual patient simulates its sensors block by block: the stream equals the
whole-session simulation bit for bit (samples and truth), whatever the block length."""
from dataclasses import fields, replace

import numpy as np
import pytest

from tracking.hal import ImuSample, RobotSample
from tracking.sim.sensor_config import SensorConfig, set_faults
from tracking.sim.source import SimulatedSource
from tracking.sim.truth import truth_from_kinematics
from tracking.truth.end_effector import SAMPLE_FIELDS, read_truth, write_truth

# every fault on, slack bursts frequent enough to fall on block boundaries
FAULTY = set_faults(SensorConfig(), True)
FAULTY = replace(FAULTY, robot=replace(FAULTY.robot, slack=replace(FAULTY.robot.slack, rate_per_min=6.0)))


@pytest.fixture(scope="module")
def sources():
    def make(block_s):
        return SimulatedSource("S2", "paper", seed=3, sensors=FAULTY, duration=75.0, block_s=block_s)
    return make(1.37), make(30.0)


def _streams(src):
    samples = list(src)
    imu = [s for s in samples if isinstance(s, ImuSample)]
    robot = [s for s in samples if isinstance(s, RobotSample)]
    assert len(imu) + len(robot) == len(samples)
    return samples, imu, robot


def test_the_stream_equals_the_whole_session_bit_for_bit(sources):
    small, large = sources
    a = small.arrays()  # the whole session at once
    assert len(small.truth.meta["robot"]["oscillation_events_s"]) > 10
    assert len(small.truth.meta["robot"]["slack_bursts"]) >= 3
    samples, imu, robot = _streams(small)
    assert np.array_equal([s.t for s in imu], a.t_imu) and np.array_equal([s.t for s in robot], a.t_robot)
    assert np.array_equal(np.array([s.gyr for s in imu]), a.gyr)
    assert np.array_equal(np.array([s.acc for s in imu]), a.acc)
    for field, column in (("wrist_cuff", a.wrist), ("proximal_cuff", a.proximal), ("elbow", a.elbow),
                          ("rope_length", a.rope_length), ("deflection", a.deflection)):
        assert np.array_equal(np.array([getattr(s, field) for s in robot]), column), field
    assert [s.t for s in samples] == sorted(s.t for s in samples)
    # another block length, and a second pass over the same source: the same stream
    other, _, _ = _streams(large)
    again, _, _ = _streams(small)
    for x, y, z in zip(samples, other, again):
        assert type(x) is type(y) is type(z) and x.t == y.t == z.t
        for f in fields(x):
            vx = getattr(x, f.name)
            assert np.array_equal(vx, getattr(y, f.name)) and np.array_equal(vx, getattr(z, f.name)), f.name


def test_the_truth_equals_the_whole_session_truth_bit_for_bit(sources, tmp_path):
    small, large = sources
    imu = small.imu_data  # the whole-session simulation with its kinematics
    whole, _ = truth_from_kinematics(imu.kin, imu.sensor_rot, [], small.truth.nominal_shoulder,
                                     arm_side=small.info.arm_side)
    for name in SAMPLE_FIELDS:
        assert np.array_equal(getattr(small.truth, name), getattr(whole, name)), name
        assert np.array_equal(getattr(large.truth, name), getattr(whole, name)), name
    assert len(list(small.truth.blocks())) > 50
    # written block by block, read back whole
    write_truth(small.truth, tmp_path)
    back = read_truth(tmp_path)
    for name in SAMPLE_FIELDS:
        assert np.array_equal(getattr(back, name), getattr(whole, name)), name
    assert back.cycles == small.truth.cycles


def test_quaternion_sign_continuity_carries_across_blocks():
    from tracking.sim.truth import matrix_to_quat
    from tracking.geometry.rotations import so3_exp

    # a rotation about z through 3 turns: the unsigned quaternions flip at every half turn
    R = so3_exp(np.linspace(0, 6 * np.pi, 601)[:, None] * np.array([0.0, 0.0, 1.0]))
    whole, _ = matrix_to_quat(R)
    assert np.all(np.einsum("ij,ij->i", whole[1:], whole[:-1]) > 0)  # continuous
    parts, state = [], None
    for i in range(0, 601, 37):
        q, state = matrix_to_quat(R[i:i + 37], state)
        parts.append(q)
    assert np.array_equal(np.concatenate(parts), whole)
