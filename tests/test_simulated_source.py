"""SimulatedSource: a SensorSource of time-ordered merged samples, deterministic, truth beside."""
from dataclasses import replace

import numpy as np
import pytest

from tracking.hal import ImuSample, RobotSample, SensorSource
from tracking.sim.analytic_motion import AnalyticMotion
from tracking.sim.sensor_config import SensorConfig
from tracking.truth.end_effector import read_truth, write_truth
from tracking.sim.source import SimulatedSource, sample_times, session_sensor_seed


@pytest.fixture(scope="module")
def source():
    return SimulatedSource(motion=AnalyticMotion(duration=30.0), seed=1)


def test_is_a_sensor_source_with_end_effector_info(source):
    assert isinstance(source, SensorSource)
    info = source.info
    assert info.robot_kind == "end-effector" and info.arm_side == "right"
    assert info.rates == {"imu": 100.0, "robot": 25.0}
    assert info.params["cuff_to_elbow_m"] == 0.07 and info.params["imu_to_elbow_m"] == 0.15
    # l_A as a therapist measures it with a tape: the true 0.30 m plus a few cm at most, never exactly
    assert 0.0 < abs(info.params["upper_arm_length_m"] - 0.30) < 0.03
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
    # the sensors' own seed overrides the one derived from the session seed and the subject
    from dataclasses import replace
    d = SimulatedSource(motion=m, seed=5, sensors=replace(SensorConfig(), seed=a.sensor_seed))
    assert d.sensor_seed == a.sensor_seed != c.sensor_seed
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
    with pytest.raises(ValueError, match=r"samples\.csv:6: expected 32 fields"):
        read_truth(tmp_path)
    write_truth(source.truth, tmp_path)
    (folder / "cycles.csv").unlink()
    with pytest.raises(FileNotFoundError, match="cycles.csv"):
        read_truth(folder)


def test_upper_arm_length_carries_the_tape_error_and_subjects_get_their_own_sensors():
    from dataclasses import replace

    from tracking.sim.sensor_config import SensorConfig

    srcs = {name: SimulatedSource(name, "proper", seed=0, duration=2.0) for name in ("S1", "S2", "S4")}
    for src in srcs.values():
        true_l = np.median(np.linalg.norm(src.truth.elbow - src.truth.shoulder, axis=1))
        err = src.info.params["upper_arm_length_m"] - true_l
        assert 0.0 < abs(err) <= 0.03 + 1e-9  # 1 cm sd, limited to 3 sd
    # one seed, three subjects: three IMUs with their own bias (as their motions differ)
    biases = [tuple(s.imu_data.realisation.gyro_bias) for s in srcs.values()]
    assert len(set(biases)) == 3
    # calibration errors off: l_A is the true length; a fixed error adds exactly
    cfg = SensorConfig()
    ideal = SimulatedSource("S2", "proper", seed=0, duration=2.0,
                            sensors=replace(cfg, calibration=replace(cfg.calibration, enabled=False)))
    assert ideal.info.params["upper_arm_length_m"] == pytest.approx(0.295, abs=1e-9)
    fixed = SimulatedSource("S2", "proper", seed=0, duration=2.0, sensors=replace(
        cfg, calibration=replace(cfg.calibration, upper_arm_length_sd_m=0.0, upper_arm_length_error_m=0.025)))
    assert fixed.info.params["upper_arm_length_m"] == pytest.approx(0.32, abs=1e-9)


def test_a_shorter_duration_ends_the_same_session_early():
    short = SimulatedSource("S3", "paper", seed=4, duration=30.0)
    long = SimulatedSource("S3", "paper", seed=4, duration=45.0)
    a, b = short.arrays(), long.arrays()
    n = len(a.t_robot)
    assert np.array_equal(a.t_robot, b.t_robot[:n])
    # the patient's motion and the robot's faults (noise, swings, slack) are the same
    assert np.array_equal(short.truth.interpolate(a.t_robot, "shoulder"), long.truth.interpolate(a.t_robot, "shoulder"))
    np.testing.assert_allclose(a.elbow[: n - 25], b.elbow[: n - 25], atol=1e-12)
    # the IMU too, but for the soft-tissue envelope's smoothing near the shorter end
    m = a.t_imu < 25.0
    np.testing.assert_allclose(a.gyr[m], b.gyr[: m.sum()], atol=1e-9)
    assert short.info.params == long.info.params and short.info.nominal_shoulder == long.info.nominal_shoulder


def test_params_carry_the_setup_geometry_through_record_and_replay(tmp_path):
    from tracking.body.subject import load_subject
    from tracking.sources.recorder import record
    from tracking.sources.replay import ReplaySource

    src = SimulatedSource("S2", "proper", seed=3, duration=0.5)
    p = src.info.params
    centre = np.asarray(src.motion.path.centre)
    assert [p["path_centre_x_m"], p["path_centre_y_m"], p["path_centre_z_m"]] == centre.tolist()
    hand = load_subject("S2").hand_length
    assert p["cuff_to_palm_m"] == pytest.approx(src.config.robot.wrist_cuff_to_wrist_m + hand, abs=1e-12)
    assert 0.09 < p["cuff_to_palm_m"] < 0.12  # 3 cm cuff offset + 0.4 x the hand of a ~1.7 m subject
    record(src, tmp_path / "rec")
    back = ReplaySource(tmp_path / "rec")
    assert back.info.params == p


def test_a_motion_without_path_or_subject_gives_no_setup_geometry():
    src = SimulatedSource(motion=AnalyticMotion(duration=2.0), duration=0.5)
    assert not any(k.startswith("path_centre") or k == "cuff_to_palm_m" for k in src.info.params)


def test_a_subject_file_seeds_by_its_name_not_by_the_path_it_is_given_by(tmp_path, monkeypatch):
    (tmp_path / "me.toml").write_text('name = "patient-7"\nbase = "S2"\n')
    monkeypatch.chdir(tmp_path)
    rel = SimulatedSource("me.toml", "proper", duration=2.0)
    absolute = SimulatedSource(str(tmp_path / "me.toml"), "proper", duration=2.0)
    assert rel.sensor_seed == absolute.sensor_seed == session_sensor_seed(0, "patient-7")
    assert rel.truth.meta["subject"] == "patient-7"
    assert np.array_equal(rel.arrays().gyr, absolute.arrays().gyr)


def test_the_sensor_file_can_misplace_the_imu_against_its_configuration():
    base = SensorConfig()
    moved = replace(base, calibration=replace(base.calibration, imu_to_elbow_error_m=-0.05,
                                              imu_lateral_offset_error_m=0.02))
    a = SimulatedSource("S1", "proper", duration=2.0, sensors=base)
    b = SimulatedSource("S1", "proper", duration=2.0, sensors=moved)
    assert a.info.params["imu_to_elbow_m"] == pytest.approx(0.15) and a.info.params["imu_lateral_offset_m"] == pytest.approx(0.04)
    assert b.info.params["imu_to_elbow_m"] == pytest.approx(0.10) and b.info.params["imu_lateral_offset_m"] == pytest.approx(0.06)
    # what is configured changes, not where the sensor is
    assert np.array_equal(a.arrays().acc, b.arrays().acc)
