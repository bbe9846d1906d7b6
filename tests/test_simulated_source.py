"""SimulatedSource: a SensorSource of time-ordered merged samples, deterministic, truth beside."""
import numpy as np
import pytest

from tracking.hal import ImuSample, RobotSample, SensorSource
from tracking.sim.analytic_motion import AnalyticMotion
from tracking.sim.sensor_config import SensorConfig
from tracking.sim.truth import read_truth, write_truth
from tracking.sources.simulated import SimulatedSource, sample_times


@pytest.fixture(scope="module")
def source():
    return SimulatedSource(motion=AnalyticMotion(duration=30.0), seed=1)


def test_is_a_sensor_source_with_end_effector_info(source):
    assert isinstance(source, SensorSource)
    info = source.info
    assert info.robot_kind == "end-effector" and info.arm_side == "right"
    assert info.rates == {"imu": 100.0, "robot": 25.0}
    assert info.params["cuff_to_elbow_m"] == 0.07 and info.params["imu_to_elbow_m"] == 0.15
    assert info.params["upper_arm_length_m"] == pytest.approx(0.30)
    # calibrated nominal shoulder: the true one plus a few mm of calibration error
    err = np.linalg.norm(np.array(info.nominal_shoulder) - source.truth.nominal_shoulder)
    assert 0 < err < 0.02


def test_yields_time_ordered_merged_samples_at_the_rates(source):
    samples = list(source)
    t = np.array([s.t for s in samples])
    assert (np.diff(t) >= 0).all()
    imu = [s for s in samples if isinstance(s, ImuSample)]
    rob = [s for s in samples if isinstance(s, RobotSample)]
    assert len(imu) + len(rob) == len(samples)
    assert np.allclose(np.diff([s.t for s in imu]), 0.01) and np.allclose(np.diff([s.t for s in rob]), 0.04)
    assert len(imu) == pytest.approx(4 * len(rob), abs=4) and len(imu) >= 2990
    assert imu[0].gyr.shape == (3,) and rob[0].elbow.shape == (3,)
    assert rob[0].rope_length.shape == (2,) and rob[0].deflection.shape == (2, 2)
    a = source.arrays()
    assert np.array_equal(np.array([s.gyr for s in imu]), a.gyr)
    assert np.array_equal(np.array([s.elbow for s in rob]), a.elbow)
    with pytest.raises(ValueError):
        a.gyr[0, 0] = 1.0  # read-only


def test_truth_is_beside_at_the_imu_times(source):
    tr, a = source.truth, source.arrays()
    assert np.array_equal(tr.t, a.t_imu)
    kin = source.motion.evaluate(tr.t)
    assert np.allclose(tr.shoulder, kin.shoulder) and np.allclose(tr.elbow, kin.elbow)
    assert np.allclose(tr.elbow_angle, kin.elbow_flexion)  # geometric angle = model's flexion
    assert np.allclose(np.linalg.norm(tr.upper_arm_quat, axis=1), 1.0)
    assert len(tr.cycles) == 6 and tr.meta["imu"]["gyro_bias_rad_s"]
    # the robot elbow is the true elbow up to the rope faults (a few mm, oscillation ~1 cm)
    err = np.linalg.norm(a.elbow - tr.interpolate(a.t_robot, "elbow"), axis=1)
    assert 0.002 < np.median(err) < 0.02


def test_same_seed_identical_samples_other_seed_different():
    m = AnalyticMotion(duration=8.0)
    a, b, c = (SimulatedSource(motion=m, seed=s) for s in (4, 4, 5))
    for x, y in zip(a, b):
        assert type(x) is type(y) and x.t == y.t
        if isinstance(x, ImuSample):
            assert np.array_equal(x.gyr, y.gyr) and np.array_equal(x.acc, y.acc)
        else:
            assert np.array_equal(x.elbow, y.elbow) and np.array_equal(x.deflection, y.deflection)
    assert not np.allclose(a.arrays().gyr, c.arrays().gyr)
    # the sensors' own seed overrides the session seed
    from dataclasses import replace
    d = SimulatedSource(motion=m, seed=5, sensors=replace(SensorConfig(), seed=4))
    assert np.array_equal(a.arrays().gyr, d.arrays().gyr)


def test_ideal_sensors_give_exact_readings():
    s = SimulatedSource(motion=AnalyticMotion(duration=10.0), sensors=SensorConfig.ideal())
    a = s.arrays()
    assert np.abs(a.elbow - s.truth.interpolate(a.t_robot, "elbow")).max() < 1e-9
    assert np.array_equal(np.array(s.info.nominal_shoulder), s.truth.nominal_shoulder)


def test_sample_times_keep_the_difference_margin():
    t = sample_times(2.0, 100.0, 1e-3)
    assert t[0] == 0.01 and t[-1] == pytest.approx(1.99) and len(t) == 199
    assert np.allclose(sample_times(2.0, 25.0, 0.0)[[0, -1]], [0.04, 2.0])


def test_bad_arguments_are_named():
    m = AnalyticMotion(duration=5.0)
    with pytest.raises(ValueError, match="seed"):
        SimulatedSource(motion=m, seed=-1)
    with pytest.raises(ValueError, match="arm_side"):
        SimulatedSource(motion=m, arm_side="middle")
    with pytest.raises(ValueError, match="duration"):
        SimulatedSource(motion=m, duration=0.0)


def test_truth_csv_round_trip(source, tmp_path):
    write_truth(source.truth, tmp_path)
    back = read_truth(tmp_path)
    for name in ("t", "shoulder", "elbow", "hand", "upper_arm_quat", "sensor_quat", "gh_angles", "compensation"):
        assert np.array_equal(getattr(back, name), getattr(source.truth, name)), name
    assert back.cycles == source.truth.cycles
    assert np.array_equal(back.nominal_shoulder, source.truth.nominal_shoulder)
    assert back.meta["seed"] == 1


def test_truth_reader_names_the_broken_file(source, tmp_path):
    folder = write_truth(source.truth, tmp_path)
    lines = (folder / "samples.csv").read_text().splitlines()
    (folder / "samples.csv").write_text("\n".join(lines[:5] + [lines[5][:20]]) + "\n")
    with pytest.raises(ValueError, match="samples.csv.*line 6"):
        read_truth(tmp_path)
    write_truth(source.truth, tmp_path)
    (folder / "cycles.csv").unlink()
    with pytest.raises(FileNotFoundError, match="cycles.csv"):
        read_truth(folder)
