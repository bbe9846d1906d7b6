"""Implausible device metadata and configuration is refused naming the field, the value
and the expected range (issue 11, cases 7 and 10): SourceInfo from any source (recording
header, LSL desc, simulated set-up), sensor files, fault files."""
import json
import math

import pytest

from tracking.device_ranges import MAX_RATE_HZ
from tracking.hal import SourceInfo
from tracking.sources.faults import Fault, load_faults
from tracking.sources.recorder import record
from tracking.sources.replay import ReplaySource
from tracking.sources.synthetic import SyntheticSource, synthetic_info
from tracking.sim.sensor_config import load_sensor_config


@pytest.mark.parametrize("kw, match", [
    (dict(params={"cuff_to_elbow_m": 1e9}), r"'cuff_to_elbow_m': 1e\+09 is implausible, expected \[0, 0\.3\] m"),
    (dict(params={"upper_arm_length_m": 3.0}), r"'upper_arm_length_m': 3 is implausible, expected \[0\.15, 0\.45\] m"),
    (dict(params={"imu_to_elbow_m": math.nan}), r"'imu_to_elbow_m': expected a finite number"),
    (dict(rates={"imu": 1e6}), r"rates\['imu'\]: 1e\+06 Hz is implausible, expected \(0, 2000\] Hz"),
    (dict(nominal_shoulder=(0.0, 0.3, 1e3)), r"'nominal_shoulder'.*1000.* m from the robot frame's origin"),
    (dict(nominal_shoulder=(0.0, math.inf, 1.0)), r"'nominal_shoulder': expected three finite numbers"),
])
def test_implausible_source_info_is_refused_naming_the_field(kw, match):
    base = dict(rates={"imu": 100.0, "robot": 25.0}, params={"cuff_to_elbow_m": 0.07},
                nominal_shoulder=(0.1, 0.2, 1.2))
    with pytest.raises(ValueError, match=match):
        SourceInfo("end-effector", "right", **{**base, **kw})


def test_recording_with_implausible_header_is_refused_naming_the_file(tmp_path):
    info = synthetic_info("end-effector")
    path = tmp_path / "rec"
    record(SyntheticSource(0.5, info), path)
    header = json.loads((path / "header.json").read_text())
    header["source"]["params"]["cuff_to_elbow_m"] = 1e9
    (path / "header.json").write_text(json.dumps(header))
    with pytest.raises(ValueError, match=r"header\.json: SourceInfo\.params: field 'cuff_to_elbow_m': 1e\+09"):
        ReplaySource(path)


@pytest.mark.parametrize("table, field, value", [
    ("imu", "rate_hz", 1e6), ("robot", "rate_hz", 5e4), ("robot", "cuff_to_elbow_m", 1e9),
    ("imu", "imu_to_elbow_m", 2.0),
])
def test_sensor_file_bounds_rates_and_lengths(tmp_path, table, field, value):
    """1e6 Hz would allocate gigabytes and hang the simulation: refused before."""
    f = tmp_path / "s.toml"
    f.write_text(f"[{table}]\n{field} = {value!r}\n")
    with pytest.raises(ValueError, match=rf"s\.toml: field '{table}\.{field}': expected .*allowed range"):
        load_sensor_config(f)
    f.write_text(f"[{table}]\n{field} = {min(value, MAX_RATE_HZ) if field == 'rate_hz' else 0.1!r}\n")
    load_sensor_config(f)  # the bound itself is accepted


@pytest.mark.parametrize("entry, match", [
    ('kind = "stall"\nstream = "imuu"', r"fault\[0\]: .*field 'stream': expected one of '\*', 'imu', 'robot'.*got 'imuu'"),
    ('kind = "drop"\nstart = nan', r"fault\[0\]: .*field 'start': expected a number >= 0 s, got nan"),
    ('kind = "drop"\nstart = -2.0', r"fault\[0\]: .*field 'start': expected a number >= 0 s"),
    ('kind = "stall"\nstart = 1.0\nduration = -3.0', r"fault\[0\]: field 'duration': expected a number > 0 s"),
    ('kind = "drop"\nprobability = nan', r"fault\[0\]: .*field 'probability': expected a number in \[0, 1\]"),
    ('kind = "rope_slack"\nstream = "robot"\nvalue = -0.05', r"fault\[0\]: .*field 'value'.*\[0, 1\] m"),
    ('kind = "rope_slack"\nstream = "imu"\nvalue = 0.05', r"fault\[0\]: .*field 'stream': expected 'robot' or '\*'"),
    ('kind = "nan"\nvalue = nan', r"fault\[0\]: .*field 'value': expected a number"),
])
def test_fault_file_with_misspelt_stream_or_bad_numbers_is_refused(tmp_path, entry, match):
    f = tmp_path / "faults.toml"
    f.write_text(f'[[fault]]\nkind = "drop"\nstream = "robot"\n[[fault]]\n{entry}\n'.replace(
        '[[fault]]\nkind = "drop"\nstream = "robot"\n', '', 1))
    with pytest.raises(ValueError, match=r"faults\.toml: " + match):
        load_faults(f)


def test_fault_streams_that_exist_are_accepted():
    for stream in ("*", "imu", "robot", "exo", "camera", "camera_r0"):
        assert Fault("drop", stream).stream == stream
