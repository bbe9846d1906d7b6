"""The acceptance matrix's sensor-file overlays are valid sensor files that say what they name."""
import pytest

from tracking.evaluation.acceptance import CASES, _toml
from tracking.sim.sensor_config import load_sensor_config


@pytest.mark.parametrize("name", sorted(CASES["placement"]))
def test_a_placement_case_straps_the_imu_elsewhere_than_configured(tmp_path, name):
    overlay, _, _ = CASES["placement"][name]
    path = tmp_path / "s.toml"
    path.write_text(_toml(overlay) + "\n")
    cfg = load_sensor_config(path)
    # configured = true + error = 15 cm / 4 cm, as the tracker is told
    assert cfg.imu.imu_to_elbow_m + cfg.calibration.imu_to_elbow_error_m == pytest.approx(0.15)
    assert cfg.imu.lateral_offset_m + cfg.calibration.imu_lateral_offset_error_m == pytest.approx(0.04)
    assert cfg.imu.imu_to_elbow_m in (0.05, 0.25) and cfg.imu.lateral_offset_m in (0.0, 0.06)


def test_the_tape_and_bias_cases():
    for name, field, value in (("upper_arm+3cm", "upper_arm_length_error_m", 0.03),
                               ("upper_arm-3cm", "upper_arm_length_error_m", -0.03)):
        overlay = CASES["tape"][name][0]
        assert overlay["calibration"][field] == value
    assert "[imu.gyro_bias]\nmin_dps = 0.8\nmax_dps = 1.0" in _toml(CASES["bias"]["gyro_bias_0.8-1.0"][0])
