"""Sensor configuration: defaults of issue 2, TOML overlay, validation errors, switches."""
import dataclasses

import numpy as np
import pytest

from tracking.sim.sensor_config import (SensorConfig, default_toml_text, describe_fields, fault_rng,
                                        load_sensor_config, set_faults)


def test_defaults_are_the_issue_magnitudes():
    c = SensorConfig()
    assert c.imu.rate_hz == 100.0 and c.robot.rate_hz == 25.0
    assert (c.imu.gyro_bias.min_dps, c.imu.gyro_bias.max_dps) == (0.1, 0.76)
    assert c.imu.gyro_noise.std_rad_s == 0.005 and c.imu.acc_noise.std_m_s2 == 0.05
    assert c.imu.soft_tissue.max_rot_deg == 2.0 and c.imu.soft_tissue.max_trans_m == 0.003
    assert (c.imu.soft_tissue.f_min_hz, c.imu.soft_tissue.f_max_hz) == (1.0, 3.0)
    assert c.imu.misalignment.max_deg == 2.0 and c.imu.imu_to_elbow_m == 0.15
    assert c.robot.oscillation.amplitude_m == 0.01 and c.robot.oscillation.freq_hz == 2.0
    # every field is documented where it is defined
    assert all(doc for _, _, doc in describe_fields())


def test_ideal_switches_every_fault_off_and_back():
    ideal = SensorConfig.ideal()
    switches = [v for name, v, _ in describe_fields(ideal) if name.endswith("enabled")]
    assert len(switches) == 9 and not any(switches)
    assert all(v for name, v, _ in describe_fields(set_faults(ideal, True)) if name.endswith("enabled"))
    # magnitudes are kept: only the switches change
    assert ideal.imu.gyro_noise.std_rad_s == 0.005


def test_toml_overlay_sets_only_the_given_fields(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('seed = 7\n[imu]\nimu_to_elbow_m = 0.12\n[imu.gyro_bias]\nenabled = false\n'
                 '[robot]\noutlet_wrist_m = [0, 0.5, 1]\n[robot.oscillation]\namplitude_m = 2\n')
    c = load_sensor_config(p)
    assert c.seed == 7 and c.imu.imu_to_elbow_m == 0.12 and not c.imu.gyro_bias.enabled
    assert c.robot.outlet_wrist_m == (0, 0.5, 1) and c.robot.oscillation.amplitude_m == 2.0
    assert isinstance(c.robot.oscillation.amplitude_m, float)
    assert c.imu.gyro_noise == SensorConfig().imu.gyro_noise
    assert load_sensor_config(None) == SensorConfig()


@pytest.mark.parametrize("text, field", [
    ("[imu]\nimu_to_elbow_m = -0.1\n", "imu.imu_to_elbow_m"),
    ("[imu.gyro_noise]\nstd_rad_s = 'big'\n", "imu.gyro_noise.std_rad_s"),
    ("[imu.gyro_bias]\nenabled = 1\n", "imu.gyro_bias.enabled"),
    ("[imu]\nrate_hz = 0\n", "imu.rate_hz"),
    ("[robot]\nwobble = 1\n", "robot.wobble"),
    ("[robot]\noutlet_wrist_m = [1, 2]\n", "robot.outlet_wrist_m"),
    ("[imu.gyro_bias]\nmin_dps = 1.0\nmax_dps = 0.5\n", "imu.gyro_bias.min_dps"),
    ("seed = -3\n", "seed"),
    ("imu = 3\n", "imu"),
])
def test_bad_values_name_file_and_field(tmp_path, text, field):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ValueError) as e:
        load_sensor_config(p)
    assert str(p) in str(e.value) and field in str(e.value)


def test_malformed_and_missing_files(tmp_path):
    p = tmp_path / "broken.toml"
    p.write_text("[imu\n")
    with pytest.raises(ValueError, match="broken.toml.*TOML"):
        load_sensor_config(p)
    with pytest.raises(FileNotFoundError, match="nope.toml"):
        load_sensor_config(tmp_path / "nope.toml")


def test_shipped_default_file_equals_the_defaults():
    from pathlib import Path
    path = Path(__file__).resolve().parent.parent / "assets" / "sensors" / "default.toml"
    assert load_sensor_config(path) == SensorConfig()
    assert path.read_text() == default_toml_text()  # regenerate with default_toml_text() after a change


def test_fault_streams_are_deterministic_and_independent():
    a = fault_rng(3, "imu.gyro_bias").normal(size=4)
    assert np.array_equal(a, fault_rng(3, "imu.gyro_bias").normal(size=4))
    assert not np.allclose(a, fault_rng(3, "imu.gyro_noise").normal(size=4))
    assert not np.allclose(a, fault_rng(4, "imu.gyro_bias").normal(size=4))


def test_config_is_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        SensorConfig().imu.rate_hz = 50.0


def test_measured_setup_adds_the_configured_errors_with_their_own_streams():
    from tracking.sim.setup_measurement import measured_setup
    from tracking.sim.sensor_config import CalibrationConfig

    true = np.array([0.1, -0.2, 0.9])
    bias_only = CalibrationConfig(nominal_shoulder_noise_m=0.0, upper_arm_length_sd_m=0.0, upper_arm_length_error_m=0.02)
    nominal, l_a = measured_setup(true, 0.30, bias_only, 11)
    assert np.array_equal(nominal, true) and l_a == pytest.approx(0.32, abs=1e-15)
    cal = CalibrationConfig()
    nominal, l_a = measured_setup(true, 0.30, cal, 11)
    draw = fault_rng(11, "calibration").normal(0.0, 0.005 / np.sqrt(3.0), 3)
    tape = np.clip(fault_rng(11, "calibration.upper_arm_length").normal(), -3, 3)
    np.testing.assert_allclose(nominal, true + draw, atol=1e-15)
    assert l_a == pytest.approx(0.30 + 0.01 * tape, abs=1e-15)
    errs = np.array([measured_setup(true, 0.3, cal, s)[0] - true for s in range(400)])
    assert np.sqrt(np.mean(np.sum(errs ** 2, axis=1))) == pytest.approx(0.005, rel=0.1)  # 5 mm RMS (3-D)
    with pytest.raises(ValueError, match="true_nominal: expected shape"):
        measured_setup(np.zeros(2), 0.3, cal, 1)
